//! The viewer's Live source: a microphone (device picker) or a WAV played
//! at real-time pace through the live pipeline (src/live), a level meter,
//! the overrun count, the latency so far, and a Record button that saves
//! the session as a corpus folder. The app shows the frames as they come
//! ([`LivePanel::view`]): the face, the waveform and the trajectories grow
//! and the playhead follows the newest frame.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::live::{self, FaceFrame, FramePipeline, InputSource, LatencyMode, Output, Pace, Session, WavSource};
use crate::model::{Estimator, FaceModel};
use crate::session::{Estimate, UtteranceView};
use crate::smooth::SmoothMode;

/// What the panel asks the app to do.
#[derive(Debug, Clone, PartialEq)]
pub enum LiveEvent {
    /// New frames: show [`LivePanel::view`].
    Frames,
    Error(String),
    Recorded(PathBuf),
}

/// One live session and the frames it gave.
struct LiveRun {
    session: Session,
    model: Arc<FaceModel>,
    model_path: PathBuf,
    faces: Vec<FaceFrame>,
    out: Output,
}

/// The Live panel (a top panel of the viewer).
#[derive(Default)]
pub struct LivePanel {
    pub shown: bool,
    /// Input devices (key, description), listed when the panel first shows.
    devices: Option<Result<Vec<(String, String)>, String>>,
    /// The picked device (None: the default input device).
    pub device: Option<String>,
    /// `view --live-from-wav`: this WAV instead of a device.
    pub from_wav: Option<PathBuf>,
    /// Tests: the WAV as fast as the pipeline takes it.
    pub fast: bool,
    /// Where Record saves (None: a folder dialog).
    pub record_dir: Option<PathBuf>,
    /// Low latency: context estimators without their look-ahead (`live --latency low`).
    pub low_latency: bool,
    /// No smoothing (`live --smooth none`): 49 ms less latency with the
    /// paper's 8 Hz filter, unsmoothed motion.
    pub unsmoothed: bool,
    run: Option<LiveRun>,
    pub message: Option<String>,
}

impl LivePanel {
    pub fn is_running(&self) -> bool {
        self.run.as_ref().is_some_and(|r| !r.session.is_finished())
    }

    /// Face frames of the current (or last) session.
    pub fn frames(&self) -> usize {
        self.run.as_ref().map_or(0, |r| r.faces.len())
    }

    fn list_devices(&mut self) {
        if self.devices.is_none() {
            #[cfg(feature = "playback")]
            let list = live::device::list_input_devices().map_err(|e| e.to_string());
            #[cfg(not(feature = "playback"))]
            let list = Err("built without audio devices".to_string());
            self.devices = Some(list);
        }
    }

    /// Starts a session of `estimator` of the model at `model_path`.
    pub fn start(&mut self, model_path: &Path, model: &FaceModel, estimator: Estimator) -> Result<(), String> {
        let source: Box<dyn InputSource> = match &self.from_wav {
            Some(wav) => Box::new(WavSource::open(wav, if self.fast { Pace::Fast } else { Pace::RealTime }).map_err(|e| e.to_string())?),
            None => open_device(self.device.as_deref())?,
        };
        let model = Arc::new(model.clone());
        let rate = source.format().sample_rate_hz;
        let latency = if self.low_latency { LatencyMode::Low } else { LatencyMode::Quality };
        let smooth = if self.unsmoothed { SmoothMode::None } else { SmoothMode::Causal };
        let pipeline = FramePipeline::new(model.clone(), estimator, latency, smooth, rate).map_err(|e| e.to_string())?;
        let session = Session::start(source, pipeline, 0, true).map_err(|e| e.to_string())?;
        self.run = Some(LiveRun { session, model, model_path: model_path.to_owned(), faces: Vec::new(), out: Output::default() });
        self.message = None;
        Ok(())
    }

    pub fn stop(&mut self) {
        if let Some(r) = &mut self.run {
            r.session.stop();
        }
    }

    /// Takes the frames that have arrived; true when there are new ones.
    pub fn poll(&mut self) -> Result<bool, String> {
        let Some(r) = &mut self.run else { return Ok(false) };
        if r.session.is_finished() {
            return Ok(false);
        }
        r.out.clear();
        r.session.poll(&mut r.out).map_err(|e| e.to_string())?;
        r.faces.extend(r.out.faces.drain(..));
        if let Some(why) = &r.session.report().failed {
            return Err(format!("{}: {why}", r.session.name()));
        }
        Ok(!r.out.features.is_empty() || r.session.is_finished())
    }

    /// Saves the session so far (audio and the frames shown) as a corpus.
    pub fn record(&mut self, dir: &Path) -> Result<PathBuf, String> {
        let r = self.run.as_ref().ok_or("nothing to record: start the live input first")?;
        let audio = r.session.kept_audio.as_deref().unwrap_or(&[]);
        let rate = r.session.format().sample_rate_hz;
        let info = live::record::RecordInfo {
            id: "live",
            model_path: &r.model_path,
            estimator: r.session.pipeline().estimator(),
            smoothing: "causal".into(),
            source: r.session.name().to_string(),
        };
        live::record::write_recording(dir, &info, &r.model, rate, audio, &r.faces, false).map_err(|e| e.to_string())
    }

    /// The session as an utterance: its audio so far and one estimate, the
    /// frames shown.
    pub fn view(&self) -> Option<UtteranceView> {
        let r = self.run.as_ref()?;
        let meta = &r.model.meta;
        let audio = crate::audio::Signal::new(r.session.kept_audio.clone().unwrap_or_default(), r.session.format().sample_rate_hz);
        let data = nalgebra::DMatrix::from_fn(r.faces.len(), meta.columns.len(), |f, c| r.faces[f].values[c]);
        let estimate = Estimate { estimator: r.session.pipeline().estimator(), data, score: None };
        Some(UtteranceView {
            id: "live".into(),
            speaker: Some(meta.speaker.clone()),
            role: None,
            audio_path: PathBuf::from(r.session.name()),
            audio,
            frame_rate_hz: meta.features.frame_rate_hz,
            times_s: r.faces.iter().map(|f| f.time_s).collect(),
            columns: meta.columns.clone(),
            sources: meta.sources.clone(),
            regions: meta.regions.clone(),
            measured: None,
            estimates: vec![estimate],
            marker_units: None,
            rig_options: Default::default(),
            blendshapes: Default::default(),
        })
    }

    /// The panel: source, start/stop, level, overruns, latency, record.
    /// `model` is the model the estimates come from (None: Start is off).
    pub fn ui(&mut self, ui: &mut egui::Ui, model: Option<(&Path, &FaceModel)>) -> Vec<LiveEvent> {
        self.list_devices();
        let mut events = Vec::new();
        match self.poll() {
            Ok(true) => events.push(LiveEvent::Frames),
            Ok(false) => {}
            Err(e) => events.push(LiveEvent::Error(e)),
        }
        ui.horizontal(|ui| {
            ui.label(egui::RichText::new("Live").strong());
            self.source_picker(ui);
            ui.add_enabled_ui(!self.is_running(), |ui| {
                ui.checkbox(&mut self.low_latency, "low latency").on_hover_text("context estimators without their look-ahead frames");
                ui.checkbox(&mut self.unsmoothed, "unsmoothed").on_hover_text("no causal low-pass: less latency, rougher motion");
            });
            self.start_stop(ui, model, &mut events);
            self.meters(ui);
            let can_record = self.run.is_some();
            if ui.add_enabled(can_record, egui::Button::new("Record")).on_hover_text("save the audio and the frames shown as a corpus folder").clicked() {
                let dir = self.record_dir.clone().or_else(|| rfd::FileDialog::new().set_title("Save the live session in a folder").pick_folder());
                if let Some(dir) = dir {
                    match self.record(&dir) {
                        Ok(p) => events.push(LiveEvent::Recorded(p)),
                        Err(e) => events.push(LiveEvent::Error(e)),
                    }
                }
            }
            if let Some(m) = &self.message {
                ui.label(egui::RichText::new(m).weak());
            }
        });
        if self.is_running() {
            ui.ctx().request_repaint();
        }
        events
    }

    fn source_picker(&mut self, ui: &mut egui::Ui) {
        let current = match (&self.from_wav, &self.device) {
            (Some(w), _) => format!("WAV {}", w.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default()),
            (None, Some(d)) => format!("mic: {d}"),
            (None, None) => "mic: default input".into(),
        };
        let running = self.is_running();
        ui.add_enabled_ui(!running, |ui| {
            egui::ComboBox::new("live_source", "input").selected_text(current).show_ui(ui, |ui| {
                if let Some(w) = self.from_wav.clone() {
                    ui.label(format!("WAV {}", w.display()));
                    ui.separator();
                }
                if ui.selectable_label(self.from_wav.is_none() && self.device.is_none(), "mic: default input").clicked() {
                    (self.from_wav, self.device) = (None, None);
                }
                match &self.devices {
                    Some(Ok(list)) if !list.is_empty() => {
                        for (key, label) in list.clone() {
                            if ui.selectable_label(self.device.as_deref() == Some(&key), format!("mic: {key}")).on_hover_text(label).clicked() {
                                (self.from_wav, self.device) = (None, Some(key));
                            }
                        }
                    }
                    Some(Ok(_)) => {
                        ui.label("no input devices");
                    }
                    Some(Err(e)) => {
                        ui.label(e.as_str());
                    }
                    None => {}
                }
            });
        });
    }

    fn start_stop(&mut self, ui: &mut egui::Ui, model: Option<(&Path, &FaceModel)>, events: &mut Vec<LiveEvent>) {
        if self.is_running() {
            if ui.button("Stop").clicked() {
                self.stop();
            }
            return;
        }
        let start = ui.add_enabled(model.is_some(), egui::Button::new("Start live")).on_disabled_hover_text("open a model first");
        if start.clicked() {
            if let Some((path, m)) = model {
                let est = if m.estimators().contains(&Estimator::Neural) { Estimator::Neural } else { m.estimators()[0] };
                if let Err(e) = self.start(path, m, est) {
                    self.message = Some(e.clone());
                    events.push(LiveEvent::Error(e));
                }
            }
        }
    }

    /// The level meter, overruns, frames and latency so far.
    fn meters(&self, ui: &mut egui::Ui) {
        let Some(r) = &self.run else {
            ui.label(egui::RichText::new("not running").weak());
            return;
        };
        let peak = r.session.status().peak();
        let db = if peak > 0.0 { 20.0 * peak.log10() } else { -120.0 };
        let level = ((db + 60.0) / 60.0).clamp(0.0, 1.0);
        ui.add(egui::ProgressBar::new(level).desired_width(120.0).text(format!("{db:.0} dBFS"))).on_hover_text("peak level of the last block");
        let (overruns, dropped) = r.session.overruns();
        let color = if overruns > 0 { egui::Color32::DARK_RED } else { ui.visuals().text_color() };
        ui.colored_label(color, format!("overruns {overruns} ({dropped} samples)"));
        let report = r.session.report();
        let mut lat: Vec<f64> = report.latencies_secs.clone();
        lat.sort_by(f64::total_cmp);
        let latency = match lat.is_empty() || self.fast {
            true => "latency –".to_string(),
            false => format!("latency p50 {:.0} ms", live::session::quantile(&lat, 0.5) * 1e3),
        };
        let state = if r.session.is_finished() { "ended" } else { "live" };
        ui.label(format!("{state} · {} frames · {latency}", r.faces.len()));
    }
}

#[cfg(feature = "playback")]
fn open_device(name: Option<&str>) -> Result<Box<dyn InputSource>, String> {
    Ok(Box::new(live::device::DeviceSource::open(name).map_err(|e| e.to_string())?))
}

#[cfg(not(feature = "playback"))]
fn open_device(_: Option<&str>) -> Result<Box<dyn InputSource>, String> {
    Err("built without audio devices: use view --live-from-wav".into())
}
