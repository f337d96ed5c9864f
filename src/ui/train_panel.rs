//! The training panel: a corpus whose speakers have no model is offered the
//! paper's models (neural + linear, `talkface train`'s defaults), trained
//! on a background thread with a progress bar and a Cancel button, saved
//! next to the corpus as `<corpus>/models/<speaker>.tfmodel` and handed to
//! the app to load as each is saved. The work itself is the core's
//! ([`pipeline::train_into_corpus`], a [`Watch`] for progress and cancel);
//! this is egui only.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::mpsc::{self, Receiver};

use crate::corpus::Corpus;
use crate::model::{TrainParams, Watch};
use crate::pipeline;

/// What the app is told to do after a frame of the panel.
#[derive(Debug, Clone, PartialEq)]
pub enum TrainEvent {
    /// A model was saved here: load it (`warnings` from loading its data).
    Saved { speaker: String, path: PathBuf, warnings: Vec<String> },
    /// Training failed: show the message as an error.
    Failed(String),
}

enum Msg {
    Saved(TrainEvent),
    Done,
    Cancelled,
    Failed(String),
}

/// A run on its thread.
struct Job {
    watch: Arc<Watch>,
    rx: Receiver<Msg>,
    speakers: Vec<String>,
    saved: Vec<String>,
    cancelling: bool,
}

impl Drop for Job {
    /// A run whose panel goes away (the window closes, another corpus is
    /// opened) is cancelled: it writes nothing more.
    fn drop(&mut self) {
        self.watch.cancel();
    }
}

/// The panel (a small type with `ui`, like the others).
#[derive(Default)]
pub struct TrainPanel {
    /// The corpus offered and its speakers without a model, in the order
    /// they will be trained.
    offer: Option<(Corpus, Vec<String>)>,
    job: Option<Job>,
    /// How the last run ended, until dismissed.
    outcome: Option<String>,
    /// What a run trains with: [`TrainParams::default`], the paper's
    /// settings and `talkface train`'s defaults (a test may give a longer
    /// budget, to have a run to cancel).
    pub params: TrainParams,
}

impl TrainPanel {
    /// Offers training for `speakers` of `corpus` (none: no offer). A run
    /// in progress for another corpus is cancelled.
    pub fn set_offer(&mut self, corpus: &Corpus, speakers: Vec<String>) {
        if self.job.is_some() && self.offer.as_ref().is_some_and(|(c, _)| c.root != corpus.root) {
            self.job = None;
            self.outcome = None;
        }
        self.offer = (!speakers.is_empty()).then(|| (corpus.clone(), speakers));
    }

    /// True while a run is on its thread.
    pub fn is_training(&self) -> bool {
        self.job.is_some()
    }

    /// True when the panel has something to show.
    pub fn shown(&self) -> bool {
        self.offer.is_some() || self.job.is_some() || self.outcome.is_some()
    }

    /// Starts training every offered speaker, in turn, on a thread.
    pub fn start(&mut self, ctx: &egui::Context) {
        let Some((corpus, speakers)) = self.offer.clone() else { return };
        if self.job.is_some() {
            return;
        }
        let watch = Arc::new(Watch::new());
        let (tx, rx) = mpsc::channel();
        let (w, ctx, list, params) = (watch.clone(), ctx.clone(), speakers.clone(), self.params.clone());
        let spawned = std::thread::Builder::new().name("talkface-train".into()).spawn(move || {
            let mut saved = |speaker: &str, path: &std::path::Path, warnings: &[String]| {
                let event = TrainEvent::Saved { speaker: speaker.to_string(), path: path.to_owned(), warnings: warnings.to_vec() };
                let _ = tx.send(Msg::Saved(event));
                ctx.request_repaint();
            };
            let end = match pipeline::train_into_corpus(&corpus, &list, &params, &*w, &mut saved) {
                Ok(()) => Msg::Done,
                Err(e) if e.is_cancelled() => Msg::Cancelled,
                Err(e) => Msg::Failed(e.to_string()),
            };
            let _ = tx.send(end);
            ctx.request_repaint();
        });
        match spawned {
            Ok(_) => {
                self.outcome = None;
                self.job = Some(Job { watch, rx, speakers, saved: Vec::new(), cancelling: false });
            }
            Err(e) => self.outcome = Some(format!("cannot start training: {e}")),
        }
    }

    /// Asks the run to stop; it ends at its next check (between LM epochs)
    /// and writes no file of the model it was training.
    pub fn cancel(&mut self) {
        if let Some(job) = &mut self.job {
            job.watch.cancel();
            job.cancelling = true;
        }
    }

    /// Takes the thread's news: saved models, the end of the run.
    fn poll(&mut self) -> Vec<TrainEvent> {
        let mut events = Vec::new();
        let Some(job) = &mut self.job else { return events };
        let mut end = None;
        while let Ok(msg) = job.rx.try_recv() {
            match msg {
                Msg::Saved(e) => {
                    if let TrainEvent::Saved { speaker, .. } = &e {
                        job.saved.push(speaker.clone());
                    }
                    events.push(e);
                }
                other => end = Some(other),
            }
        }
        let Some(end) = end else { return events };
        let saved = job.saved.join(", ");
        let rest: Vec<&str> = job.speakers.iter().filter(|s| !job.saved.contains(s)).map(String::as_str).collect();
        self.outcome = match end {
            Msg::Done => Some(format!("trained and saved the paper's models for speaker {saved}")),
            Msg::Cancelled => Some(format!(
                "training cancelled: no model file written for speaker {}{}",
                rest.join(", "),
                if saved.is_empty() { String::new() } else { format!(" (speaker {saved} saved before)") }
            )),
            Msg::Failed(e) => {
                events.push(TrainEvent::Failed(format!("training failed: {e}")));
                None
            }
            Msg::Saved(_) => unreachable!("taken above"),
        };
        self.job = None;
        events
    }

    /// The offer, or the run's progress with Cancel, or how it ended.
    pub fn ui(&mut self, ui: &mut egui::Ui) -> Vec<TrainEvent> {
        let events = self.poll();
        let (mut start, mut cancel) = (false, false);
        if let Some(job) = &self.job {
            let status = job.watch.status();
            ui.horizontal(|ui| {
                ui.label(egui::RichText::new("Training the paper's models (neural + linear)").strong());
                let button = ui.add_enabled(!job.cancelling, egui::Button::new("Cancel"));
                cancel = button.on_hover_text("stop; no file is written for the model in training").clicked();
            });
            let percent = (100.0 * status.fraction).floor();
            let text = if job.cancelling { format!("cancelling… {}", status.text) } else { format!("{} · {percent}%", status.text) };
            ui.add(egui::ProgressBar::new(status.fraction as f32).text(text));
            // The thread asks for a repaint when it ends; between, the bar
            // moves ten times a second.
            ui.ctx().request_repaint_after(std::time::Duration::from_millis(100));
        } else if let Some((corpus, speakers)) = &self.offer {
            let folder = corpus.root.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| corpus.root.display().to_string());
            ui.horizontal_wrapped(|ui| {
                ui.label(format!("No model for speaker {}.", speakers.join(", ")));
                start = ui.button("Train the paper's models (neural + linear)").on_hover_text(settings_text()).clicked();
            });
            let files: Vec<String> = speakers.iter().map(|s| format!("{s}.tfmodel")).collect();
            let full: Vec<String> = speakers.iter().map(|s| pipeline::corpus_model_path(corpus, s).display().to_string()).collect();
            ui.label(egui::RichText::new(format!("saved next to the corpus, in {folder}/models/: {}", files.join(", "))).weak())
                .on_hover_text(full.join("\n"));
            ui.label(egui::RichText::new(settings_text()).weak().small());
        }
        if let Some(o) = self.outcome.clone() {
            ui.horizontal(|ui| {
                ui.label(o);
                if ui.small_button("dismiss").clicked() {
                    self.outcome = None;
                }
            });
        }
        if start {
            self.start(ui.ctx());
        }
        if cancel {
            self.cancel();
        }
        events
    }
}

/// The settings trained with, from the core's defaults (`talkface train`'s).
fn settings_text() -> String {
    let p = TrainParams::default();
    let smooth = p.smoothing.cutoff_hz.map(|hz| format!("{hz} Hz smoothing")).unwrap_or_else(|| "no smoothing".into());
    format!(
        "`talkface train` defaults: PCA to {}% of the variance, a linear map and nets of {} tanh units (at most {} LM epochs), validation split: {}, {smooth}",
        100.0 * p.pca.variance_fraction,
        p.neural.hidden,
        p.neural.epochs,
        format!("{:?}", p.split.method).to_lowercase()
    )
}
