//! The viewer under egui_kittest on lavapipe: the whole app with a fixed
//! clock (synthetic corpus loaded, mid-utterance) as a snapshot, and
//! interactions: play, scrub the timeline, switch the face layout, switch
//! utterance, step frames.
#![cfg(feature = "viewer")]

use crate::common;

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use egui_kittest::kittest::Queryable;
use egui_kittest::Harness;
use talkface::corpus::{Corpus, HoldOut};
use talkface::model::{Quiet, TrainParams};
use talkface::synth::{self, SynthParams};
use talkface::ui::state::FaceLayout;
use talkface::ui::ViewerOptions;

fn setup(dir: &Path) -> (PathBuf, PathBuf) {
    common::synth_corpus_and_model(dir, "spk1.tfmodel")
}

fn harness<'a>(corpus: &Path, model: &Path) -> Harness<'a, common::viewer::AppUnderTest> {
    let options = ViewerOptions {
        corpus: Some(corpus.to_owned()),
        utterance: Some("spk1_s01_t3".into()),
        models: vec![model.to_owned()],
        muted: true,
        ..Default::default()
    };
    let mut h = common::viewer::app_harness(options, true);
    h.state_mut().clock_mut().freeze(Instant::now());
    h.run();
    h
}

#[test]
fn app_snapshot_mid_utterance() {
    if !common::gpu_available(1) {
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
    //
    // On llvmpipe through wgpu's GL backend (CI's second pass) the faces
    // shade a little differently from lavapipe's: measured on the three face
    // panes, a mean absolute difference of 0.4–1.7 levels of 255, with
    // 0.3–1.9% of their pixels off by more than 5% (kittest's perceptual
    // threshold counts 18,689 pixels at 0.6); the rest of the window is the
    // same. So that pass has its own golden, at the same tolerance; that GL
    // draws the faces as lavapipe does is tested on raw renders
    // (tests/render.rs, within the golden-image tolerance).
    let name = if common::gl_backend() { "viewer_mid_utterance_gl" } else { "viewer_mid_utterance" };
    h.snapshot_options(name, &egui_kittest::SnapshotOptions::new().max_failed_pixels(1000));
}

#[test]
fn play_scrub_layout_utterance_and_step() {
    if !common::gpu_available(1) {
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

/// The pane pickers offer every estimator the model holds (here the
/// paper's two and ridge, mlp, tcn), and the chosen one is drawn.
#[test]
fn panes_can_show_any_trained_estimator() {
    if !common::gpu_available(1) {
        return;
    }
    use talkface::model::Estimator;
    let dir = tempfile::tempdir().unwrap();
    let params = SynthParams { speakers: 1, sentences: 2, takes: 3, ..SynthParams::default() };
    let c = dir.path().join("corpus");
    synth::write_corpus(&synth::generate(&params).unwrap(), &c, false).unwrap();
    let corpus = Corpus::open(&c).unwrap();
    let mut f = talkface::features::FeatureConfig::default();
    f.frame_rate_hz = corpus.frame_rate_hz;
    let data = talkface::pipeline::SpeakerData::load(&corpus, "spk1", &f, HoldOut::Largest).unwrap();
    let train = TrainParams {
        extra: vec![Estimator::Ridge, Estimator::Mlp, Estimator::Tcn],
        context: 3,
        settings: talkface::model::ExtraSettings {
            mlp: Some(talkface::model::mlp::MlpParams { width: 16, epochs: 20, ..Default::default() }),
            tcn: Some(talkface::model::tcn::TcnParams { channels: 8, epochs: 20, ..Default::default() }),
            ..Default::default()
        },
        ..TrainParams::default()
    };
    let model = train.fit(&data.train_set().unwrap(), &Quiet).unwrap();
    let m = dir.path().join("spk1.tfmodel");
    model.save(&m).unwrap();
    let mut h = harness(&c, &m);
    assert!(h.state().errors().is_empty(), "{:?}", h.state().errors());
    let view = h.state().view().unwrap();
    assert_eq!(talkface::ui::panes::choices(view), ["measured", "neural", "linear", "ridge", "mlp", "tcn"]);
    // Pane 2 (neural by default) → tcn.
    let combo = h.get_by_label("#2").rect();
    h.get_by_label("#2").click();
    h.run();
    // The option in the open list under the box (Figure 2 and the bars also
    // name tcn).
    let option = h
        .get_all_by_label("tcn")
        .find(|n| {
            let r = n.rect();
            r.min.y >= combo.max.y - 1.0 && r.min.y < combo.max.y + 200.0 && (r.min.x - combo.min.x).abs() < 150.0
        })
        .expect("tcn in the pane's list");
    option.click();
    h.run();
    assert_eq!(h.state().panes(), ["measured", "tcn", "linear"]);
    // "+ pane" adds the first source not shown yet.
    h.get_by_label("+ pane").click();
    h.run();
    assert_eq!(h.state().panes(), ["measured", "tcn", "linear", "neural"]);
    // × removes a pane; Figure 2 still labels every estimator's r.
    h.get_all_by_label("×").next().unwrap().click();
    h.run();
    assert_eq!(h.state().panes(), ["tcn", "linear", "neural"]);
    for e in ["neural", "linear", "ridge", "mlp", "tcn"] {
        assert!(h.query_all_by_label_contains(&format!("{e} r = ")).count() > 0, "Figure 2 has no `{e} r =` label");
    }
}

/// A face view that cannot be drawn (here: eframe without wgpu, so no
/// device at all) says why in its pane, and the rest of the app works: the
/// Figure 2 plots with their r, Table 3, playing.
#[test]
fn a_face_view_that_cannot_draw_says_why_and_the_rest_works() {
    let dir = tempfile::tempdir().unwrap();
    let (c, m) = setup(dir.path());
    let options = ViewerOptions {
        corpus: Some(c.clone()),
        utterance: Some("spk1_s01_t3".into()),
        models: vec![m.clone()],
        muted: true,
        ..Default::default()
    };
    let mut h = common::viewer::app_harness(options, false);
    h.state_mut().clock_mut().freeze(Instant::now());
    h.run();
    assert!(h.query_by_label_contains("face view: no GPU").is_some(), "the face pane does not say why it is empty");
    assert!(h.query_all_by_label_contains("neural r =").count() >= 3, "Figure 2 lost its r labels");
    assert!(h.query_all_by_label_contains("Table 3").next().is_some(), "no Table 3 panel");
    h.get_by_label("Play").click();
    h.run_steps(2);
    h.state_mut().clock_mut().advance_frozen(Duration::from_millis(250));
    h.run_steps(2);
    assert!((h.state().position() - 0.25).abs() < 1e-6, "position {}", h.state().position());
}

/// A real EMA corpus without a model (haskins-ieee, speaker M04, whose lip
/// corner and jaw-left sensors are absent: all-NaN columns) on the ICT
/// face: the view carries the corpus's `orientation` and `[markers]` to the
/// face view, the faces are drawn (no error in the pane), and the absent
/// sensors are named over the face instead of ending the view.
#[test]
fn a_real_corpus_without_a_model_is_placed_with_its_orientation() {
    if !common::gpu_available(1) {
        return;
    }
    let Some(shared) = common::shared_dir("viewer") else { return };
    let options = ViewerOptions {
        corpus: Some(shared.join("data/haskins-ieee")),
        utterance: Some("M04_B02_S44_R01_N".into()),
        mesh: Some(shared.join("meshes/ict-face/face.glb")),
        muted: true,
        ..Default::default()
    };
    let mut h = common::viewer::app_harness(options, true);
    h.state_mut().clock_mut().freeze(Instant::now());
    h.run();
    assert!(h.state().errors().is_empty(), "{:?}", h.state().errors());
    let view = h.state().view().expect("the utterance is open");
    assert!(view.rig_options.orientation.is_some(), "the corpus's orientation did not reach the view");
    assert_eq!(view.marker_units.as_deref(), Some("mm"));
    assert!(!view.rig_options.marker_sites.is_empty(), "the corpus's [markers] did not reach the view");
    assert!(h.query_by_label_contains("face view:").is_none(), "the face pane shows an error instead of the faces");
    assert!(h.query_all_by_label_contains("left out of the face").next().is_some(), "the absent sensors are not named");
}
