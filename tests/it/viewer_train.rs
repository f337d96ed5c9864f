//! Training a corpus's models from the viewer (issue 15, item 5).
//!
//! Core: `pipeline::train_into_corpus` (what the viewer's panel runs on
//! its thread) writes `<corpus>/models/<speaker>.tfmodel` byte for byte as
//! `talkface train` writes it; a cancel stops the nets within one epoch of
//! each and leaves no file; a model file there is never replaced.
//! Viewer (egui_kittest): a corpus with no model offers training (a
//! snapshot of the panel), Train runs it in the background and the view
//! then holds neural and linear estimates; Cancel leaves no file; a model
//! saved next to the corpus is loaded when the corpus is opened.

use crate::common;

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use talkface::corpus::Corpus;
use talkface::model::neural::TrainReport;
use talkface::model::{Progress, Step, TrainParams, Watch};
use talkface::pipeline;
use talkface::synth::{self, SynthParams};

/// A synthetic corpus of `speakers` × 2 sentences × 3 takes in `dir/corpus`.
fn synth_corpus(dir: &Path, speakers: usize) -> PathBuf {
    let params = SynthParams { speakers, sentences: 2, takes: 3, ..SynthParams::default() };
    let c = dir.join("corpus");
    synth::write_corpus(&synth::generate(&params).unwrap(), &c, false).unwrap();
    c
}

/// Every file under `dir` (none when it does not exist).
fn files_under(dir: &Path) -> Vec<PathBuf> {
    std::fs::read_dir(dir).map(|r| r.filter_map(|e| e.ok().map(|e| e.path())).collect()).unwrap_or_default()
}

/// Cancels once `after` LM epochs (of any net) have been reported, and
/// counts the epochs reported after that.
struct CancelAfter {
    after: usize,
    epochs: AtomicUsize,
    cancel: AtomicBool,
    nets: AtomicUsize,
}

impl CancelAfter {
    fn new(after: usize) -> Self {
        Self { after, epochs: AtomicUsize::new(0), cancel: AtomicBool::new(after == 0), nets: AtomicUsize::new(0) }
    }
}

impl Progress for CancelAfter {
    fn epoch(&self, _net: usize, _epoch: usize, _mse: f64, _mu: f64) {
        if self.epochs.fetch_add(1, Ordering::SeqCst) + 1 == self.after {
            self.cancel.store(true, Ordering::SeqCst);
        }
    }
    fn done(&self, _: usize, _: &TrainReport) {}
    fn step(&self, step: Step) {
        if let Step::Nets { nets, .. } = step {
            self.nets.store(nets, Ordering::SeqCst);
        }
    }
    fn cancelled(&self) -> bool {
        self.cancel.load(Ordering::SeqCst)
    }
}

#[test]
fn models_trained_for_the_viewer_are_those_of_talkface_train() {
    let dir = tempfile::tempdir().unwrap();
    let c = synth_corpus(dir.path(), 2);
    let corpus = Corpus::open(&c).unwrap();
    let watch = Watch::new();
    let mut saved = Vec::new();
    pipeline::train_into_corpus(&corpus, &corpus.speakers(), &TrainParams::default(), &watch, &mut |s, p, _| {
        saved.push((s.to_string(), p.to_owned()))
    })
    .unwrap();
    assert_eq!(saved, [("spk1".to_string(), c.join("models/spk1.tfmodel")), ("spk2".to_string(), c.join("models/spk2.tfmodel"))]);
    let status = watch.status();
    assert_eq!(status.fraction, 1.0, "{status:?}");
    assert!(status.text.starts_with("speaker spk2 (2 of 2): nets: "), "{status:?}");
    // `talkface train --corpus C --out D` with its defaults: the same bytes.
    let out = dir.path().join("cli");
    let st = common::talkface().args(["train", "--corpus"]).arg(&c).arg("--out").arg(&out).output().unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    for s in ["spk1", "spk2"] {
        let ours = std::fs::read(c.join(format!("models/{s}.tfmodel"))).unwrap();
        let cli = std::fs::read(out.join(format!("{s}.tfmodel"))).unwrap();
        assert!(ours == cli, "speaker {s}: the viewer's model differs from talkface train's");
        // And it was trained with the core's defaults (the CLI's too).
        let m = talkface::model::FaceModel::load(&c.join(format!("models/{s}.tfmodel"))).unwrap();
        assert_eq!(m.params, TrainParams::default());
        assert_eq!(m.meta.features, pipeline::paper_features(&corpus));
    }
    assert_eq!(files_under(&c.join("models")).len(), 2, "only the two models in models/");
}

/// `talkface train --out DIR` on a one-speaker corpus, DIR an existing
/// folder: DIR/<speaker>.tfmodel (it was "Is a directory"), the file the
/// viewer's models/ folder holds too.
#[test]
fn train_into_an_existing_folder_names_the_file_by_speaker() {
    let dir = tempfile::tempdir().unwrap();
    let c = synth_corpus(dir.path(), 1);
    let out = dir.path().join("models");
    std::fs::create_dir(&out).unwrap();
    let st = common::talkface().args(["train", "--corpus"]).arg(&c).arg("--out").arg(&out).output().unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    assert_eq!(files_under(&out), [out.join("spk1.tfmodel")]);
}

#[test]
fn cancel_stops_the_nets_within_an_epoch_and_writes_no_file() {
    let dir = tempfile::tempdir().unwrap();
    let c = synth_corpus(dir.path(), 1);
    let corpus = Corpus::open(&c).unwrap();
    // The defaults would stop these nets early; a long budget makes a run
    // that would take many epochs without the cancel.
    let mut params = TrainParams::default();
    params.neural.epochs = 100_000;
    params.neural.max_fail = 100_000;
    params.neural.min_grad = 0.0;
    let sink = CancelAfter::new(20);
    let r = pipeline::train_into_corpus(&corpus, &corpus.speakers(), &params, &sink, &mut |_, p, _| panic!("saved {}", p.display()));
    let e = r.unwrap_err();
    assert!(e.is_cancelled(), "{e}");
    assert_eq!(e.to_string(), "training cancelled");
    // Each net reads the flag before each epoch: after the cancel, at most
    // the epoch each other net had begun is reported.
    let nets = sink.nets.load(Ordering::SeqCst);
    let after = sink.epochs.load(Ordering::SeqCst) - 20;
    assert!(nets >= 2, "{nets} nets");
    assert!(after < nets, "{after} epochs reported after the cancel, {nets} nets");
    assert!(files_under(&c.join("models")).is_empty(), "{:?}", files_under(&c.join("models")));
    assert!(files_under(&c).iter().all(|p| !p.to_string_lossy().ends_with(".tmp")));
}

#[test]
fn cancel_before_the_nets_stops_the_front_end_and_keeps_earlier_models() {
    let dir = tempfile::tempdir().unwrap();
    let c = synth_corpus(dir.path(), 2);
    let corpus = Corpus::open(&c).unwrap();
    // Cancelled from the start: not one utterance is analysed, nothing written.
    let sink = CancelAfter::new(0);
    let e = pipeline::train_into_corpus(&corpus, &corpus.speakers(), &TrainParams::default(), &sink, &mut |_, _, _| panic!("saved")).unwrap_err();
    assert!(e.is_cancelled(), "{e}");
    assert_eq!(sink.epochs.load(Ordering::SeqCst), 0);
    assert_eq!(sink.nets.load(Ordering::SeqCst), 0, "the nets started");
    assert!(!c.join("models").exists());
    // Cancelled while the second speaker trains: the first model stays.
    struct SecondStage(AtomicBool);
    impl Progress for SecondStage {
        fn epoch(&self, _: usize, _: usize, _: f64, _: f64) {}
        fn done(&self, _: usize, _: &TrainReport) {}
        fn stage(&self, _: &str, done: usize, _: usize) {
            if done == 1 {
                self.0.store(true, Ordering::SeqCst);
            }
        }
        fn cancelled(&self) -> bool {
            self.0.load(Ordering::SeqCst)
        }
    }
    let mut saved = Vec::new();
    let e = pipeline::train_into_corpus(&corpus, &corpus.speakers(), &TrainParams::default(), &SecondStage(AtomicBool::new(false)), &mut |s, _, _| {
        saved.push(s.to_string())
    })
    .unwrap_err();
    assert!(e.is_cancelled(), "{e}");
    assert_eq!(saved, ["spk1"]);
    assert_eq!(files_under(&c.join("models")), [c.join("models/spk1.tfmodel")]);
}

#[test]
fn a_model_file_there_is_never_replaced() {
    let dir = tempfile::tempdir().unwrap();
    let c = synth_corpus(dir.path(), 2);
    let corpus = Corpus::open(&c).unwrap();
    std::fs::create_dir_all(c.join("models")).unwrap();
    std::fs::write(c.join("models/spk2.tfmodel"), b"mine").unwrap();
    let watch = Watch::new();
    let e = pipeline::train_into_corpus(&corpus, &corpus.speakers(), &TrainParams::default(), &watch, &mut |_, _, _| panic!("saved")).unwrap_err();
    let msg = e.to_string();
    assert!(msg.contains("spk2.tfmodel") && msg.contains("not replaced"), "{msg}");
    assert_eq!(std::fs::read(c.join("models/spk2.tfmodel")).unwrap(), b"mine");
    assert!(!c.join("models/spk1.tfmodel").exists(), "trained before refusing");
}

#[cfg(feature = "viewer")]
mod viewer {
    use std::path::Path;
    use std::time::{Duration, Instant};

    use egui_kittest::Harness;
    use egui_kittest::kittest::Queryable;
    use talkface::corpus::Corpus;
    use talkface::model::Estimator;
    use talkface::ui::train_panel::{TrainEvent, TrainPanel};
    use talkface::ui::ViewerOptions;

    use super::{files_under, synth_corpus};
    use crate::common;

    const TRAIN: &str = "Train the paper's models (neural + linear)";

    /// The whole viewer on `corpus`, no model given, muted; without wgpu
    /// (the face pane says so), so these run on any machine.
    fn app<'a>(corpus: &Path) -> Harness<'a, common::viewer::AppUnderTest> {
        let options = ViewerOptions { corpus: Some(corpus.to_owned()), muted: true, ..Default::default() };
        let mut h = common::viewer::app_harness(options, false);
        h.state_mut().clock_mut().freeze(Instant::now());
        h.run();
        h
    }

    /// Steps frames until `done` (a liveness bound of 5 minutes, far above
    /// the seconds these runs take: not a timing check).
    fn step_until<S>(h: &mut Harness<'_, S>, mut done: impl FnMut(&Harness<'_, S>) -> bool) {
        let start = Instant::now();
        while !done(h) {
            assert!(start.elapsed() < Duration::from_secs(300), "the training thread never ended");
            std::thread::sleep(Duration::from_millis(20));
            h.run_steps(1);
        }
        h.run_steps(2);
    }

    #[test]
    fn train_from_the_viewer_then_neural_and_linear_are_shown() {
        let dir = tempfile::tempdir().unwrap();
        let c = synth_corpus(dir.path(), 1);
        let mut h = app(&c);
        assert!(h.state().errors().is_empty(), "{:?}", h.state().errors());
        assert!(h.state().view().unwrap().estimates.is_empty(), "estimates without a model");
        assert!(h.query_by_label_contains("corpus/models/: spk1.tfmodel").is_some(), "the panel does not say where the model goes");
        h.get_by_label(TRAIN).click();
        h.run_steps(1);
        assert!(h.state().is_training(), "Train did not start a run");
        step_until(&mut h, |h| !h.state().is_training());
        assert!(h.state().errors().is_empty(), "{:?}", h.state().errors());
        let model = c.join("models/spk1.tfmodel");
        assert!(model.is_file(), "no model next to the corpus");
        let view = h.state().view().unwrap();
        let names: Vec<Estimator> = view.estimates.iter().map(|e| e.estimator).collect();
        assert_eq!(names, [Estimator::Neural, Estimator::Linear]);
        assert!(view.estimates.iter().all(|e| e.score.is_some()), "no scores against the measured tracks");
        assert!(h.query_all_by_label_contains("neural r =").count() > 0, "Figure 2 has no neural r");
        assert!(h.query_all_by_label_contains("linear r =").count() > 0, "Figure 2 has no linear r");
        assert!(h.query_by_label(TRAIN).is_none(), "still offering training");
        assert!(h.query_by_label_contains("trained and saved the paper's models for speaker spk1").is_some());
        // Opened again, the viewer loads the saved model by itself.
        drop(h);
        let h = app(&c);
        assert!(h.state().errors().is_empty(), "{:?}", h.state().errors());
        assert_eq!(h.state().view().unwrap().estimates.len(), 2, "the saved model was not loaded");
        assert!(h.query_by_label(TRAIN).is_none(), "offers training with a model next to the corpus");
    }

    /// The panel alone on a corpus, with the events it returns.
    fn panel<'a>(corpus: &Path, gpu: bool) -> Harness<'a, (TrainPanel, Vec<TrainEvent>)> {
        let corpus = Corpus::open(corpus).unwrap();
        let mut p = TrainPanel::default();
        p.set_offer(&corpus, corpus.speakers());
        let b = Harness::builder().with_size(egui::vec2(900.0, 84.0));
        let b = if gpu { b.wgpu() } else { b };
        // In a frame like the app's top panel.
        let mut h = b.build_ui_state(
            |ui, (p, events): &mut (TrainPanel, Vec<TrainEvent>)| {
                egui::Frame::side_top_panel(ui.style()).show(ui, |ui| {
                    ui.set_min_size(ui.available_size());
                    events.extend(p.ui(ui))
                });
            },
            (p, Vec::new()),
        );
        h.run();
        h
    }

    #[test]
    fn cancel_from_the_panel_leaves_no_file() {
        let dir = tempfile::tempdir().unwrap();
        let c = synth_corpus(dir.path(), 1);
        let mut h = panel(&c, false);
        // A budget that the cancel has to cut short (the defaults' nets stop
        // within a few tenths of a second here).
        let params = &mut h.state_mut().0.params;
        params.neural.epochs = 100_000;
        params.neural.max_fail = 100_000;
        params.neural.min_grad = 0.0;
        h.get_by_label(TRAIN).click();
        h.run_steps(2);
        assert!(h.state().0.is_training());
        // The thread's first report may come a few frames later (it was a race under GL).
        step_until(&mut h, |h| h.query_by_label_contains("speaker spk1").is_some());
        h.get_by_label("Cancel").click();
        step_until(&mut h, |h| !h.state().0.is_training());
        assert!(h.state().1.is_empty(), "events after a cancel: {:?}", h.state().1);
        assert!(h.query_by_label_contains("training cancelled: no model file written for speaker spk1").is_some());
        assert!(files_under(&c.join("models")).is_empty(), "{:?}", files_under(&c.join("models")));
        // The offer stands: training can be started again.
        assert!(h.query_by_label(TRAIN).is_some());
    }

    #[test]
    fn panel_offering_training_snapshot() {
        if let Err(e) = talkface::render::Renderer::headless(1) {
            assert!(!std::env::var("TALKFACE_REQUIRE_RENDER").is_ok_and(|v| v == "1"), "{e}");
            eprintln!("SKIPPED: {e}");
            return;
        }
        let dir = tempfile::tempdir().unwrap();
        let c = synth_corpus(dir.path(), 2);
        let mut h = panel(&c, true);
        // Text and one button only: the same pixels on lavapipe and on GL
        // but for glyph edges, which the small allowance covers.
        h.snapshot_options("train_panel_offer", &egui_kittest::SnapshotOptions::new().max_failed_pixels(100));
    }
}
