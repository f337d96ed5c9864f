//! The Figure 2 and Table 3 panels, the offscreen egui renderer and
//! `talkface figure`, on a small synthetic corpus with a trained model.
//!
//! They need a GPU adapter (lavapipe will do); without one they print
//! SKIPPED, unless TALKFACE_REQUIRE_RENDER=1. The kittest snapshots live in
//! tests/snapshots/ (`UPDATE_SNAPSHOTS=1` rewrites them).
#![cfg(feature = "viewer")]

use crate::common;

use std::ffi::OsStr;
use std::path::{Path, PathBuf};

use egui_kittest::kittest::Queryable;
use egui_kittest::Harness;
use talkface::corpus::{Corpus, HoldOut};
use talkface::model::{Estimator, FaceModel};
use talkface::image::Image;
use talkface::session::figure::r_text;
use talkface::ui::figure::{Figure2, Figure2Settings, Table3Bars};
use talkface::session::{test_set_scores, UtteranceView};

const ID: &str = "spk1_s01_t3";

fn setup(dir: &Path) -> (PathBuf, PathBuf) {
    common::synth_corpus_and_model(dir, "m.tfmodel")
}

fn load_view(c: &Path, m: &Path) -> (UtteranceView, Vec<talkface::eval::EstimatorResult>) {
    let corpus = Corpus::open(c).unwrap();
    let model = FaceModel::load(m).unwrap();
    let view = UtteranceView::from_corpus(&corpus, ID, Some(&model), HoldOut::Largest).unwrap();
    let test = test_set_scores(&corpus, &model, HoldOut::Largest).unwrap();
    (view, test)
}

fn luma(p: &[u8]) -> u32 {
    (p[0] as u32 * 3 + p[1] as u32 * 6 + p[2] as u32) / 10
}

/// Non-white and dark pixels in rows `y0..y1` of `img`.
fn ink(img: &Image, y0: u32, y1: u32) -> (usize, usize) {
    let (mut any, mut dark) = (0, 0);
    for y in y0..y1 {
        for x in 0..img.width {
            let p = &img.rgba[((y * img.width + x) * 4) as usize..][..4];
            let l = luma(p);
            if l < 245 {
                any += 1;
            }
            if l < 60 {
                dark += 1;
            }
        }
    }
    (any, dark)
}

#[test]
fn figure_command_writes_the_papers_figure() {
    if !common::gpu_available(1) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let (c, m) = setup(dir.path());
    let png = dir.path().join("fig2.png");
    let start = std::time::Instant::now();
    let (code, out, err) = common::run_talkface(&[
        "figure".as_ref(), "--corpus".as_ref(), c.as_os_str(), "--utterance".as_ref(), ID.as_ref(), "--model".as_ref(), m.as_os_str(),
        "--size".as_ref(), "1200x900".as_ref(), "--out".as_ref(), png.as_os_str(),
    ]);
    println!("talkface figure 1200x900: {:.2} s in all; {out}", start.elapsed().as_secs_f64());
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("Figure 2 of spk1_s01_t3") && out.contains("chin_lower_"), "{out}");
    let img = Image::read_png(&png).unwrap();
    assert_eq!((img.width, img.height), (1200, 900));
    // White paper: most pixels are background.
    let (any, _) = ink(&img, 0, img.height);
    let total = (img.width * img.height) as usize;
    assert!(any < total / 2 && any > total / 50, "{any} of {total} pixels are not white");
    // Below the title: the waveform and the 5 default trajectories in 6
    // about equal bands, each with ink and black lines in its middle.
    let top = 45;
    let band = (img.height - top) / 6;
    for k in 0..6 {
        let y0 = top + k * band + band / 4;
        let (any, dark) = ink(&img, y0, y0 + band / 2);
        assert!(any > 2000 && dark > 300, "band {k}: {any} non-white, {dark} dark pixels");
    }
    // Gray pixels: the linear estimate.
    let gray = img.rgba.chunks_exact(4).filter(|p| {
        let l = luma(p);
        (130..190).contains(&l) && p[0].abs_diff(p[2]) < 12
    });
    assert!(gray.count() > 1500);

    // The same through a folder of per-speaker models, with chosen columns and a range.
    let models = dir.path().join("models");
    std::fs::create_dir_all(&models).unwrap();
    std::fs::copy(&m, models.join("spk1.tfmodel")).unwrap();
    let png2 = dir.path().join("fig2b.png");
    let (code, out, err) = common::run_talkface(&[
        "figure".as_ref(), "--corpus".as_ref(), c.as_os_str(), "--utterance".as_ref(), ID.as_ref(), "--model".as_ref(), models.as_os_str(),
        "--columns".as_ref(), "lower_lip_center_y,lip_corner_left_x".as_ref(), "--range".as_ref(), "0.2:1.0".as_ref(),
        "--size".as_ref(), "800x500".as_ref(), "--scale".as_ref(), "1".as_ref(), "--out".as_ref(), png2.as_os_str(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("lower_lip_center_y, lip_corner_left_x"), "{out}");
    assert_eq!(Image::read_png(&png2).unwrap().width, 800);
}

#[test]
fn figure_command_errors_name_the_file() {
    if !common::gpu_available(1) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let (c, m) = setup(dir.path());
    let png = dir.path().join("x.png");
    let run = |extra: &[&OsStr]| {
        let mut args: Vec<&OsStr> = vec!["figure".as_ref(), "--corpus".as_ref(), c.as_os_str(), "--out".as_ref(), png.as_os_str()];
        args.extend_from_slice(extra);
        common::run_talkface(&args)
    };
    let (code, _, err) = run(&["--utterance".as_ref(), "nope".as_ref(), "--model".as_ref(), m.as_os_str()]);
    assert_eq!(code, 2);
    assert!(err.contains("corpus.toml") && err.contains("`nope`") && err.lines().count() == 1, "{err}");
    let bad = dir.path().join("bad.tfmodel");
    std::fs::write(&bad, "{}").unwrap();
    let (code, _, err) = run(&["--utterance".as_ref(), ID.as_ref(), "--model".as_ref(), bad.as_os_str()]);
    assert_eq!(code, 2);
    assert!(err.contains("bad.tfmodel"), "{err}");
    let (code, _, err) = run(&["--utterance".as_ref(), ID.as_ref(), "--model".as_ref(), m.as_os_str(), "--columns".as_ref(), "UL_q".as_ref()]);
    assert_eq!(code, 2);
    assert!(err.contains("`UL_q`") && err.contains("m.tfmodel"), "{err}");
    let (code, _, err) = run(&["--utterance".as_ref(), ID.as_ref(), "--model".as_ref(), dir.path().as_os_str()]);
    assert_eq!(code, 2);
    assert!(err.contains("spk1.tfmodel"), "{err}");
    let (code, _, _) = run(&["--utterance".as_ref(), ID.as_ref(), "--model".as_ref(), m.as_os_str(), "--size".as_ref(), "10x10".as_ref()]);
    assert_eq!(code, 2);
    assert!(!png.exists());
    let blocked = dir.path().join("no/such/dir/fig.png");
    let (code, _, err) = common::run_talkface(&[
        "figure".as_ref(), "--corpus".as_ref(), c.as_os_str(), "--utterance".as_ref(), ID.as_ref(), "--model".as_ref(), m.as_os_str(),
        "--size".as_ref(), "200x200".as_ref(), "--out".as_ref(), blocked.as_os_str(),
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("fig.png"), "{err}");
}

#[test]
fn offscreen_egui_keeps_srgb_colours() {
    if !common::gpu_available(1) {
        return;
    }
    let gpu = talkface::render::GpuContext::new_headless().unwrap();
    let colour = egui::Color32::from_rgb(200, 100, 30);
    let img = talkface::ui::offscreen::render_ui(&gpu, 120, 80, 2.0, |ui| {
        let r = egui::Rect::from_min_size(egui::pos2(20.0, 10.0), egui::vec2(20.0, 20.0));
        ui.painter().rect_filled(r, 0.0, colour);
        ui.label("talkface");
    })
    .unwrap();
    assert_eq!((img.width, img.height), (120, 80));
    let px = |x: u32, y: u32| img.rgba[((y * 120 + x) * 4) as usize..][..4].to_vec();
    // 20..40 points at 2 px per point: pixels 40..80 across, 20..60 down.
    assert_eq!(px(60, 40), vec![200, 100, 30, 255]);
    assert_eq!(px(118, 78), vec![255, 255, 255, 255]);
    let dark = img.rgba.chunks_exact(4).filter(|p| luma(p) < 120).count();
    assert!(dark > 30, "the label's text: {dark} dark pixels");
    assert!(talkface::ui::offscreen::render_ui(&gpu, 0, 10, 1.0, |_| {}).is_err());
}

/// kittest's per-pixel threshold, with a few pixels of slack for other
/// lavapipe builds (a real change moves thousands). The goldens are
/// lavapipe (Vulkan) renders; on llvmpipe through wgpu's GL backend
/// (`WGPU_BACKEND=gl`, CI's second pass) the edges of egui's filled
/// rectangles rasterise a little differently: table3_bars measured 240
/// pixels off by 0.6–3 (kittest's difference scale), none by more, so the
/// GL pass compares at a threshold of 3.
fn snapshot_options() -> egui_kittest::SnapshotOptions {
    let options = egui_kittest::SnapshotOptions::new().max_failed_pixels(24);
    if common::gl_backend() { options.threshold(3.0) } else { options }
}

struct PanelState {
    fig: Figure2,
    view: UtteranceView,
    playhead: f64,
    seeks: Vec<f64>,
}

fn panel_harness(view: UtteranceView) -> Harness<'static, PanelState> {
    let state = PanelState { fig: Figure2::new(Figure2Settings::default()), view, playhead: 0.4, seeks: Vec::new() };
    Harness::builder().with_size(egui::vec2(900.0, 760.0)).with_pixels_per_point(1.0).build_ui_state(
        |ui, s: &mut PanelState| {
            if let Some(t) = s.fig.ui(ui, &s.view, s.playhead) {
                s.seeks.push(t);
                s.playhead = t;
            }
        },
        state,
    )
}

#[test]
fn figure2_panel_labels_drag_and_snapshot() {
    if !common::gpu_available(1) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let (c, m) = setup(dir.path());
    let (view, _) = load_view(&c, &m);
    let duration = view.duration_secs();
    let chin = view.column("chin_lower_y").unwrap();
    let neural_r = view.estimate(Estimator::Neural).unwrap().score.as_ref().unwrap().columns[chin];
    let mut h = panel_harness(view);
    h.run();
    // One r label per estimator on each of the 5 default panels.
    assert_eq!(h.query_all_by_label_contains("neural r = ").count(), 5);
    assert_eq!(h.query_all_by_label_contains("linear r = ").count(), 5);
    h.get_by_label(&format!("neural r = {}", r_text(neural_r)));
    h.get_by_label("chin · chin_lower_y");
    assert!(h.state().seeks.is_empty());

    // Drag along the chin plot from 20% to 70% of its width: seeks follow.
    let rect = h.get_by_label("trajectory chin_lower_y").rect();
    let at = |f: f32| egui::pos2(rect.left() + f * rect.width(), rect.center().y);
    h.hover_at(at(0.2));
    h.drag_at(at(0.2));
    h.run();
    let first = *h.state().seeks.last().expect("a press seeks");
    assert!((first - 0.2 * duration).abs() < 0.01 * duration, "{first} of {duration}");
    h.hover_at(at(0.45));
    h.run();
    h.hover_at(at(0.7));
    h.run();
    h.drop_at(at(0.7));
    h.run();
    let last = *h.state().seeks.last().unwrap();
    assert!((last - 0.7 * duration).abs() < 0.01 * duration, "{last} of {duration}");
    assert!(h.state().seeks.len() >= 3);
    // Secondary-button drags and the wheel do not seek (they pan).
    let n = h.state().seeks.len();
    h.hover_at(at(0.5));
    h.event(egui::Event::MouseWheel { unit: egui::MouseWheelUnit::Point, delta: egui::vec2(0.0, -40.0), phase: egui::TouchPhase::Move, source: egui::MouseWheelSource::Unknown, modifiers: egui::Modifiers::NONE });
    h.run();
    assert_eq!(h.state().seeks.len(), n);
    h.state_mut().fig.reset_view();
    h.state_mut().playhead = 0.7 * duration;
    h.remove_cursor();
    h.run();
    h.snapshot_options("figure2_panel", &snapshot_options());
}

#[test]
fn clicking_the_middle_of_the_waveform_seeks_to_half_the_duration() {
    if !common::gpu_available(1) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let (c, m) = setup(dir.path());
    let (view, _) = load_view(&c, &m);
    let duration = view.duration_secs();
    let mut h = panel_harness(view);
    h.run();
    h.get_by_role_and_label(egui::Role::Slider, "waveform").click();
    h.run();
    let t = *h.state().seeks.last().expect("a click seeks");
    assert!((t - 0.5 * duration).abs() < 0.005 * duration, "{t} of {duration}");
    // Zoom in (ctrl + wheel) about the middle: the range narrows around it.
    let rect = h.get_by_role_and_label(egui::Role::Slider, "waveform").rect();
    h.hover_at(rect.center());
    h.event_modifiers(
        egui::Event::MouseWheel { unit: egui::MouseWheelUnit::Point, delta: egui::vec2(0.0, 120.0), phase: egui::TouchPhase::Move, source: egui::MouseWheelSource::Unknown, modifiers: egui::Modifiers::CTRL },
        egui::Modifiers::CTRL,
    );
    h.run();
    let view_s = h.state().fig.settings.view_s;
    let [a, b] = view_s.expect("zoomed in");
    assert!(b - a < duration * 0.95 && a < 0.5 * duration && b > 0.5 * duration, "{a}..{b}");
}

#[test]
fn the_column_picker_adds_and_removes_trajectories() {
    if !common::gpu_available(1) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let (c, m) = setup(dir.path());
    let (view, _) = load_view(&c, &m);
    let mut h = panel_harness(view);
    h.run();
    h.get_by_label("Trajectories (5)").click();
    h.run();
    // The first marker's x (chin_lower_x) joins the five defaults.
    h.get_all_by_role_and_label(egui::Role::CheckBox, "x").next().unwrap().click();
    h.run();
    let cols = h.state().fig.settings.columns.clone();
    assert_eq!(cols.len(), 6, "{cols:?}");
    assert_eq!(cols.last().unwrap(), "chin_lower_x");
    h.get_by_role_and_label(egui::Role::Slider, "trajectory chin_lower_x");
    // Unticking the chin's y leaves the others.
    h.get_all_by_role_and_label(egui::Role::CheckBox, "y").next().unwrap().click();
    h.run();
    assert!(!h.state().fig.settings.columns.contains(&"chin_lower_y".to_string()));
    h.get_by_label("Defaults (one per region)").click();
    h.run();
    assert!(h.state().fig.settings.columns.is_empty());
}

#[test]
fn table3_bars_panel() {
    if !common::gpu_available(1) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let (c, m) = setup(dir.path());
    let (view, test) = load_view(&c, &m);
    let global = view.estimate(Estimator::Neural).unwrap().score.as_ref().unwrap().global;
    let mut h = Harness::builder().with_size(egui::vec2(900.0, 340.0)).with_pixels_per_point(1.0).build_ui_state(
        |ui, (bars, view, test): &mut (Table3Bars, UtteranceView, Vec<talkface::eval::EstimatorResult>)| bars.ui(ui, view, Some(test)),
        (Table3Bars::default(), view, test),
    );
    h.run();
    h.get_by_label_contains(&format!("Global: neural {}", r_text(global)));
    h.get_by_label_contains("test set: mean ± s.d. over 2 held-out takes");
    h.snapshot_options("table3_bars", &snapshot_options());
}

/// A 10-minute utterance (16 kHz audio, 60 Hz trajectories of 12 markers)
/// made up in memory.
fn long_view() -> UtteranceView {
    use nalgebra::DMatrix;
    use talkface::model::{RegionInfo, SourceInfo};
    use talkface::session::Estimate;
    let rate = 16_000u32;
    let secs = 600.0;
    let n = (secs * rate as f64) as usize;
    let samples: Vec<f32> = (0..n).map(|i| {
        let t = i as f32 / rate as f32;
        0.4 * (t * 2.0).sin().abs() * (t * 900.0).sin() + 0.01 * ((i * 7919) % 101) as f32 / 101.0
    }).collect();
    let frames = (secs * 60.0) as usize;
    let times: Vec<f64> = (0..frames).map(|k| k as f64 / 60.0).collect();
    let markers = ["chin_lower", "chin_upper", "upper_lip_center", "lower_lip_center", "lip_corner_right", "cheek_right"];
    let columns: Vec<String> = markers.iter().flat_map(|m| ["x", "y", "z"].map(|a| format!("{m}_{a}"))).collect();
    let sources: Vec<SourceInfo> = markers.iter().enumerate().map(|(i, m)| SourceInfo { name: m.to_string(), columns: vec![3 * i, 3 * i + 1, 3 * i + 2] }).collect();
    let regions = vec![
        RegionInfo { name: "chin".into(), columns: (0..6).collect() },
        RegionInfo { name: "upper_lip".into(), columns: (6..9).collect() },
        RegionInfo { name: "lower_lip".into(), columns: (9..12).collect() },
        RegionInfo { name: "lip_corner".into(), columns: (12..15).collect() },
        RegionInfo { name: "cheek".into(), columns: (15..18).collect() },
    ];
    let wave = |r: usize, c: usize, phase: f64| {
        let t = r as f64 / 60.0;
        let amp = if c % 3 == 1 { 5.0 } else { 1.0 };
        amp * (t * (2.0 + c as f64 * 0.1) + phase).sin() + c as f64
    };
    let measured = DMatrix::from_fn(frames, columns.len(), |r, c| if r % 997 < 5 { f64::NAN } else { wave(r, c, 0.0) });
    let estimates: Vec<Estimate> = [(Estimator::Neural, 0.1), (Estimator::Linear, 0.3)]
        .into_iter()
        .map(|(e, p)| {
            let data = DMatrix::from_fn(frames, columns.len(), |r, c| wave(r, c, p));
            let score = Some(talkface::eval::score_utterance("long", &measured, &data, &regions));
            Estimate { estimator: e, data, score }
        })
        .collect();
    UtteranceView {
        id: "long".into(),
        speaker: None,
        role: None,
        audio_path: "long.wav".into(),
        audio: talkface::audio::Signal::new(samples, rate),
        frame_rate_hz: 60.0,
        times_s: times,
        columns,
        sources,
        regions,
        measured: Some(measured),
        estimates,
        marker_units: None,
        rig_options: Default::default(),
        blendshapes: Default::default(),
    }
}

/// Frame times of the panel on 10 minutes of audio and trajectories (the
/// egui side only; printed, not asserted), and the offscreen figure.
#[test]
fn ten_minute_utterance_stays_interactive() {
    let view = long_view();
    let start = std::time::Instant::now();
    let mut h = panel_harness(view);
    let first = start.elapsed();
    let mut report = format!("harness with its first frames (waveform pyramid built) {:.1} ms", first.as_secs_f64() * 1e3);
    for (label, range) in [("whole 600 s", None), ("10 s", Some([300.0, 310.0])), ("0.05 s", Some([300.0, 300.05]))] {
        h.state_mut().fig.settings.view_s = range;
        h.step();
        let start = std::time::Instant::now();
        let steps = 10;
        for k in 0..steps {
            h.state_mut().playhead = 300.0 + k as f64 * 0.01;
            h.step();
        }
        report.push_str(&format!(", {label}: {:.1} ms", start.elapsed().as_secs_f64() * 1e3 / steps as f64));
    }
    println!("Figure 2 panel, 900x760 points, 10 min utterance: {report} per frame");
    h.state_mut().fig.settings.view_s = None;
    if !common::gpu_available(1) {
        return;
    }
    let gpu = talkface::render::GpuContext::new_headless().unwrap();
    let start = std::time::Instant::now();
    let img = talkface::ui::figure::figure2_image(&gpu, &h.state().view, &Figure2Settings::default(), 1600, 1000, 1.5).unwrap();
    println!("figure2_image 1600x1000 of the 10 min utterance: {:.0} ms on {}", start.elapsed().as_secs_f64() * 1e3, gpu.adapter_name());
    let (any, dark) = ink(&img, 0, img.height);
    assert!(any > 10_000 && dark > 5_000);
}
