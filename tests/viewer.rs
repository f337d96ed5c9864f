//! The viewer under egui_kittest on lavapipe: the whole app with a fixed
//! clock (synthetic corpus loaded, mid-utterance) as a snapshot, and
//! interactions: play, scrub the timeline, switch the face layout, switch
//! utterance, step frames.
#![cfg(feature = "viewer")]

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use egui_kittest::kittest::Queryable;
use egui_kittest::Harness;
use talkface::corpus::{Corpus, HoldOut};
use talkface::model::{Quiet, TrainParams};
use talkface::synth::{self, SynthParams};
use talkface::ui::state::FaceLayout;
use talkface::ui::{TalkfaceApp, ViewerOptions};

fn gpu_ok() -> bool {
    match talkface::render::Renderer::headless(1) {
        Ok(_) => true,
        Err(e) => {
            assert!(!std::env::var("TALKFACE_REQUIRE_RENDER").is_ok_and(|v| v == "1"), "{e}");
            eprintln!("SKIPPED: {e}");
            false
        }
    }
}

/// A small synthetic corpus with one trained model.
fn setup(dir: &Path) -> (PathBuf, PathBuf) {
    let params = SynthParams { speakers: 1, sentences: 2, takes: 3, ..SynthParams::default() };
    let c = dir.join("corpus");
    synth::write_corpus(&synth::generate(&params).unwrap(), &c, false).unwrap();
    let corpus = Corpus::open(&c).unwrap();
    let mut f = talkface::features::FeatureConfig::default();
    f.frame_rate_hz = corpus.frame_rate_hz;
    let data = talkface::pipeline::SpeakerData::load(&corpus, "spk1", &f, HoldOut::Largest).unwrap();
    let model = TrainParams::default().fit(&data.train_set().unwrap(), &Quiet).unwrap();
    let m = dir.join("spk1.tfmodel");
    model.save(&m).unwrap();
    (c, m)
}

fn harness<'a>(corpus: &Path, model: &Path) -> Harness<'a, TalkfaceApp> {
    let options = ViewerOptions {
        corpus: Some(corpus.to_owned()),
        utterance: Some("spk1_s01_t3".into()),
        models: vec![model.to_owned()],
        muted: true,
        ..Default::default()
    };
    let mut h = Harness::builder()
        .with_size(egui::vec2(1280.0, 800.0))
        .wgpu()
        .build_eframe(move |cc| TalkfaceApp::new(cc, options));
    h.state_mut().clock_mut().freeze(Instant::now());
    h.run();
    h
}

#[test]
fn app_snapshot_mid_utterance() {
    if !gpu_ok() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let (c, m) = setup(dir.path());
    let mut h = harness(&c, &m);
    assert!(h.state().errors().is_empty(), "{:?}", h.state().errors());
    let mid = h.state().view().unwrap().duration_secs() / 2.0;
    h.state_mut().seek(mid);
    h.run();
    // The default per-pixel threshold, and up to 0.1% of the 1280×800 pixels
    // allowed to differ: lavapipe builds of other Mesa versions round the
    // faces' and plot lines' antialiased edges differently; a real change
    // (a panel missing, another frame, another layout) moves far more.
    h.snapshot_options("viewer_mid_utterance", &egui_kittest::SnapshotOptions::new().max_failed_pixels(1000));
}

#[test]
fn play_scrub_layout_utterance_and_step() {
    if !gpu_ok() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let (c, m) = setup(dir.path());
    let mut h = harness(&c, &m);
    assert_eq!(h.state().view().unwrap().id, "spk1_s01_t3");
    // Play with the button; the (frozen, muted) clock advances 0.5 s.
    h.get_by_label("Play").click();
    h.run_steps(2);
    assert!(h.state().is_playing());
    h.state_mut().clock_mut().advance_frozen(Duration::from_millis(500));
    h.run_steps(2);
    let t = h.state().position();
    assert!((t - 0.5).abs() < 1e-6, "position {t}");
    // Space pauses.
    h.key_press(egui::Key::Space);
    h.run_steps(2);
    assert!(!h.state().is_playing());
    // Step one frame forward and back with the arrow keys.
    let before = h.state().position();
    h.key_press(egui::Key::ArrowRight);
    h.run_steps(2);
    let rate = h.state().view().unwrap().frame_rate_hz;
    assert!((h.state().position() - (before * rate).round() / rate - 1.0 / rate).abs() < 1e-9);
    h.key_press(egui::Key::ArrowLeft);
    h.run_steps(2);
    assert!((h.state().position() - (before * rate).round() / rate).abs() < 1e-9);
    // Drag the timeline to its far right: the end of the utterance.
    let sliders: Vec<egui::Rect> = h.get_all_by_role(egui::accesskit::Role::Slider).map(|n| n.rect()).collect();
    let timeline = sliders.iter().copied().max_by(|a, b| a.width().total_cmp(&b.width())).unwrap();
    h.drag_at(timeline.left_center() + egui::vec2(4.0, 0.0));
    h.run_steps(2);
    h.drop_at(timeline.right_center());
    h.run_steps(2);
    let end = h.state().view().unwrap().duration_secs();
    assert!(h.state().position() > 0.9 * end, "{} of {end}", h.state().position());
    // Switch the face layout.
    h.get_by_label("overlay").click();
    h.run_steps(2);
    assert_eq!(h.state().state.layout, FaceLayout::Overlay);
    // Switch utterance in the browser.
    h.get_by_label_contains("spk1_s02_t1").click();
    h.run_steps(3);
    assert_eq!(h.state().view().unwrap().id, "spk1_s02_t1");
    assert_eq!(h.state().position(), 0.0);
    assert!(h.state().errors().is_empty(), "{:?}", h.state().errors());
}
