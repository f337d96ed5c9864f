//! The live path (src/live) against the offline commands: a WAV fed
//! through the same code as a device callback gives the features of
//! `talkface features` bit for bit and the estimates of `talkface predict
//! --smooth causal` to 1e-9, for every estimator (context ones with their
//! look-ahead), from a stereo 44.1 kHz file on a chosen channel.
//! `talkface live --headless` at real-time pace: the latency line, the
//! recording as a corpus; the no-device paths: one line, exit 2.

use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use talkface::live::{FramePipeline, LatencyMode, Output, Pace, Session, WavSource};
use talkface::model::{Estimator, FaceModel, TrainParams};
use talkface::smooth::SmoothMode;

use crate::common::{read_numeric_csv, run_talkface};

/// A synthetic corpus and a model with the paper's estimators, ridge and
/// the TCN (±2 frames of context for ridge): (model path, one utterance's WAV).
fn model_with_context(dir: &Path) -> (PathBuf, PathBuf) {
    let train = TrainParams { extra: vec![Estimator::Ridge, Estimator::Tcn], context: 2, ..TrainParams::default() };
    let (c, m) = crate::common::synth_corpus_and_model_with(dir, "m.tfmodel", &train);
    let corpus = talkface::corpus::Corpus::open(&c).unwrap();
    (m, corpus.utterances[0].audio_path.clone())
}

/// The utterance at 44.1 kHz on channel 1 of a stereo float WAV, with
/// other sound (a 300 Hz tone) on channel 0.
fn stereo_44k(mono: &Path, out: &Path) {
    let sig = talkface::audio::resample(&talkface::audio::read_wav(mono, 0).unwrap(), 44_100).unwrap();
    let spec = hound::WavSpec { channels: 2, sample_rate: 44_100, bits_per_sample: 32, sample_format: hound::SampleFormat::Float };
    let mut w = hound::WavWriter::create(out, spec).unwrap();
    for (i, &v) in sig.samples.iter().enumerate() {
        w.write_sample((0.3 * (i as f64 * 2.0 * std::f64::consts::PI * 300.0 / 44_100.0).sin()) as f32).unwrap();
        w.write_sample(v).unwrap();
    }
    w.finalize().unwrap();
}

/// Runs the live pipeline over `wav` (fast source, odd block size): (features, faces).
fn live_run(model: &Arc<FaceModel>, wav: &Path, channel: usize, est: Estimator, latency: LatencyMode) -> (Vec<(f64, Vec<f64>)>, Vec<(f64, Vec<f64>)>) {
    let source = WavSource::open(wav, Pace::Fast).unwrap().with_block_frames(441 + 7);
    let rate = talkface::live::InputSource::format(&source).sample_rate_hz;
    let pipeline = FramePipeline::new(model.clone(), est, latency, SmoothMode::Causal, rate).unwrap();
    let mut session = Session::start(Box::new(source), pipeline, channel, false).unwrap();
    let (mut features, mut faces) = (Vec::new(), Vec::new());
    let report = session
        .run_to_end(|out: &Output| {
            features.extend(out.features.iter().map(|f| (f.time_s, f.values.clone())));
            faces.extend(out.faces.iter().map(|f| (f.time_s, f.values.clone())));
            Ok(())
        })
        .unwrap();
    assert_eq!((report.overruns, report.dropped_samples), (0, 0), "the fast source waits for room");
    assert_eq!(report.frames(), faces.len());
    (features, faces)
}

fn osv(v: &[&str]) -> Vec<std::ffi::OsString> {
    v.iter().map(|s| s.into()).collect()
}

fn run(args: Vec<std::ffi::OsString>) -> (i32, String, String) {
    let refs: Vec<&OsStr> = args.iter().map(|a| a.as_os_str()).collect();
    run_talkface(&refs)
}

#[test]
fn live_matches_features_and_causal_predict() {
    let dir = tempfile::tempdir().unwrap();
    let (m, mono) = model_with_context(dir.path());
    let wav = dir.path().join("stereo44k.wav");
    stereo_44k(&mono, &wav);
    let model = Arc::new(FaceModel::load(&m).unwrap());
    let rate = model.meta.features.frame_rate_hz.to_string();
    // Offline features of channel 1.
    let fcsv = dir.path().join("f.csv");
    let mut a = osv(&["features", "--channel", "1", "--rate", &rate, "--out"]);
    a.push(fcsv.clone().into());
    a.push(wav.clone().into());
    let (code, _, err) = run(a);
    assert_eq!(code, 0, "{err}");
    let (_, offline_f) = read_numeric_csv(&fcsv);
    for est in [Estimator::Neural, Estimator::Linear, Estimator::Ridge, Estimator::Tcn] {
        let (features, faces) = live_run(&model, &wav, 1, est, LatencyMode::Quality);
        if est == Estimator::Neural {
            assert_eq!(features.len(), offline_f.len());
            for (i, ((t, row), off)) in features.iter().zip(&offline_f).enumerate() {
                assert_eq!(t.to_bits(), off[0].to_bits(), "frame {i} time");
                assert!(row.iter().zip(&off[1..]).all(|(a, b)| a.to_bits() == b.to_bits()), "frame {i}: {row:?} vs {:?}", &off[1..]);
            }
        }
        let pcsv = dir.path().join(format!("p_{}.csv", est.name()));
        let mut a = osv(&["predict", "--smooth", "causal", "--channel", "1", "--estimator", est.name(), "--model"]);
        a.extend([m.clone().into(), "--audio".into(), wav.clone().into(), "--out".into(), pcsv.clone().into()]);
        let (code, _, err) = run(a);
        assert_eq!(code, 0, "{err}");
        let (header, offline) = read_numeric_csv(&pcsv);
        assert_eq!(header[1..], model.meta.columns[..]);
        assert_eq!(faces.len(), offline.len(), "{}", est.name());
        let mut worst = 0.0f64;
        for ((t, row), off) in faces.iter().zip(&offline) {
            assert_eq!(*t, off[0]);
            for (a, b) in row.iter().zip(&off[1..]) {
                worst = worst.max((a - b).abs());
            }
        }
        assert!(worst <= 1e-9, "{}: live vs predict --smooth causal differ by {worst:e}", est.name());
        // The zero-phase default is not what live gives (the check can fail).
        if est == Estimator::Neural {
            let zcsv = dir.path().join("z.csv");
            let mut a = osv(&["predict", "--channel", "1", "--model"]);
            a.extend([m.clone().into(), "--audio".into(), wav.clone().into(), "--out".into(), zcsv.clone().into()]);
            assert_eq!(run(a).0, 0);
            let (_, zero_phase) = read_numeric_csv(&zcsv);
            let diff = faces.iter().zip(&zero_phase).flat_map(|((_, r), z)| r.iter().zip(&z[1..]).map(|(a, b)| (a - b).abs())).fold(0.0, f64::max);
            assert!(diff > 1e-3, "causal and zero-phase smoothing should differ: {diff}");
        }
    }
    // Low latency: the frame-wise nets need no look-ahead (the same
    // estimates); ridge estimates at once, with the future frames replaced.
    let (_, quality) = live_run(&model, &wav, 1, Estimator::Neural, LatencyMode::Quality);
    let (_, low) = live_run(&model, &wav, 1, Estimator::Neural, LatencyMode::Low);
    assert_eq!(quality, low);
    let (_, ridge_q) = live_run(&model, &wav, 1, Estimator::Ridge, LatencyMode::Quality);
    let (_, ridge_low) = live_run(&model, &wav, 1, Estimator::Ridge, LatencyMode::Low);
    assert_eq!(ridge_q.len(), ridge_low.len());
    assert_ne!(ridge_q, ridge_low);
}

/// The latency line's numbers: (p50, p99, max, compute) in ms.
fn parse_latency(line: &str) -> (f64, f64, f64, f64) {
    let words: Vec<&str> = line.split_whitespace().collect();
    let shape: Vec<&str> = words.iter().enumerate().filter(|(i, _)| ![2, 5, 8, 13].contains(i)).map(|(_, w)| *w).collect();
    assert_eq!(shape, ["latency", "p50", "ms", "p99", "ms", "max", "ms;", "compute", "per", "frame", "ms"], "{line}");
    let n = |i: usize| words[i].parse::<f64>().unwrap();
    (n(2), n(5), n(8), n(13))
}

#[test]
fn live_headless_at_real_time_pace_records_a_corpus() {
    let dir = tempfile::tempdir().unwrap();
    let (m, mono) = model_with_context(dir.path());
    // 0.6 s of the utterance: the one real-time run of the suite.
    let sig = talkface::audio::read_wav(&mono, 0).unwrap();
    let short = dir.path().join("short.wav");
    let n = (0.6 * sig.sample_rate_hz as f64) as usize;
    talkface::audio::write_wav_f32(&short, &talkface::audio::Signal::new(sig.samples[..n].to_vec(), sig.sample_rate_hz)).unwrap();
    let rec = dir.path().join("rec");
    let live_args = |force: bool| {
        let mut a = osv(&["live", "--headless", "--model"]);
        a.extend([m.clone().into(), "--from-wav".into(), short.clone().into(), "--record".into(), rec.clone().into()]);
        if force {
            a.push("--force".into());
        }
        a
    };
    let start = std::time::Instant::now();
    let (code, out, err) = run(live_args(false));
    assert_eq!(code, 0, "{err}");
    assert!(start.elapsed().as_secs_f64() >= 0.6, "real-time pace");
    let last = out.lines().last().unwrap();
    let (p50, p99, max, compute) = parse_latency(last);
    // No frame can be ready before the second half of its window and the
    // smoother's delay: 25 ms + τ(0) (48.9 ms for 8 Hz order 4 at 60 frames/s).
    let model = FaceModel::load(&m).unwrap();
    let tau = talkface::smooth::CausalLowpass::analytic_dc_delay_secs(4, 8.0, model.meta.features.frame_rate_hz) * 1e3;
    assert!(p50 >= 25.0 + tau - 0.5 && p50 <= p99 && p99 <= max, "{last}");
    assert!(compute > 0.0 && compute < 50.0, "{last}");
    // The recording opens as a corpus; its tracks are predict --smooth causal
    // of its audio, which is the WAV's samples.
    let corpus = talkface::corpus::Corpus::open(&rec).unwrap();
    assert_eq!(corpus.utterances.len(), 1);
    let u = &corpus.utterances[0];
    assert_eq!(talkface::audio::read_wav(&u.audio_path, 0).unwrap().samples, sig.samples[..n]);
    let pcsv = dir.path().join("p.csv");
    let mut a = osv(&["predict", "--smooth", "causal", "--model"]);
    a.extend([m.clone().into(), "--audio".into(), short.clone().into(), "--out".into(), pcsv.clone().into()]);
    assert_eq!(run(a).0, 0);
    let (_, offline) = read_numeric_csv(&pcsv);
    let (_, recorded) = read_numeric_csv(&u.track_path);
    assert_eq!(offline.len(), recorded.len());
    for (a, b) in offline.iter().zip(&recorded) {
        assert!(a.iter().zip(b).all(|(x, y)| (x - y).abs() <= 1e-9));
    }
    // An existing recording is kept unless --force.
    let (code, _, err) = run(live_args(false));
    assert_eq!(code, 2);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains("corpus.toml") && err.contains("--force"), "{err}");
}

#[test]
fn live_errors_are_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let (_, m) = crate::common::synth_corpus_and_model(dir.path(), "m.tfmodel");
    let wav = dir.path().join("corpus").join("audio");
    let wav = std::fs::read_dir(&wav).unwrap().next().unwrap().unwrap().path();
    let cases: Vec<(Vec<std::ffi::OsString>, &str)> = vec![
        (vec!["--input-device".into(), "no-such-device-here".into()], "no input device `no-such-device-here`"),
        (vec!["--from-wav".into(), wav.clone().into(), "--channel".into(), "3".into()], "channel 3"),
        (vec!["--from-wav".into(), wav.clone().into(), "--estimator".into(), "tcn".into()], "no `tcn` estimator"),
        (vec!["--from-wav".into(), dir.path().join("missing.wav").into()], "missing.wav"),
    ];
    for (extra, want) in cases {
        let mut a = osv(&["live", "--headless", "--model"]);
        a.push(m.clone().into());
        a.extend(extra);
        let (code, _, err) = run(a);
        assert_eq!(code, 2, "{want}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        assert!(err.contains(want) && !err.contains("panicked"), "{want}: {err}");
    }
    // Listing devices with none (or any): a list (or "no input devices"),
    // or, where the host cannot list at all, one line and status 2; no panic.
    let (code, out, err) = run(osv(&["live", "--list-devices"]));
    assert!(!err.contains("panicked"), "{err}");
    match code {
        0 => assert!(!out.is_empty()),
        2 => assert_eq!(err.trim().lines().count(), 1, "{err}"),
        _ => panic!("status {code}: {err}"),
    }
}

/// The viewer's Live panel driven by the WAV source (fast): Start, the
/// frames of `predict --smooth causal`, Record as a corpus; a snapshot.
#[cfg(feature = "viewer")]
mod panel {
    use super::*;
    use egui_kittest::Harness;
    use egui_kittest::kittest::Queryable;
    use talkface::ui::live_panel::{LiveEvent, LivePanel};

    fn step_until<S>(h: &mut Harness<'_, S>, done: impl Fn(&Harness<'_, S>) -> bool) {
        for _ in 0..2000 {
            if done(h) {
                return;
            }
            std::thread::sleep(std::time::Duration::from_millis(2));
            h.step();
        }
        panic!("the live panel never got there");
    }

    #[test]
    fn live_panel_plays_a_wav_and_records_it() {
        let gpu = talkface::render::Renderer::headless(1).is_ok();
        let dir = tempfile::tempdir().unwrap();
        let (_, m) = crate::common::synth_corpus_and_model(dir.path(), "m.tfmodel");
        let wav = dir.path().join("corpus").join("audio").join("spk1_s01_t3.wav");
        let model = FaceModel::load(&m).unwrap();
        let rec = dir.path().join("rec");
        let mut panel = LivePanel::default();
        (panel.shown, panel.from_wav, panel.fast, panel.record_dir) = (true, Some(wav.clone()), true, Some(rec.clone()));
        let b = Harness::builder().with_size(egui::vec2(1100.0, 40.0));
        let b = if gpu { b.wgpu() } else { b };
        let mp = m.clone();
        let mut h = b.build_ui_state(
            move |ui, (p, events): &mut (LivePanel, Vec<LiveEvent>)| {
                egui::Frame::side_top_panel(ui.style()).show(ui, |ui| {
                    ui.set_min_size(ui.available_size());
                    events.extend(p.ui(ui, Some((mp.as_path(), &model))))
                });
            },
            (panel, Vec::new()),
        );
        h.run_steps(2);
        assert!(h.query_by_label_contains("not running").is_some());
        h.get_by_label("Start live").click();
        h.step();
        step_until(&mut h, |h| h.state().0.frames() > 0 && !h.state().0.is_running());
        h.run_steps(2);
        // The frames are those of predict --smooth causal.
        let pcsv = dir.path().join("p.csv");
        let mut a = osv(&["predict", "--smooth", "causal", "--model"]);
        a.extend([m.clone().into(), "--audio".into(), wav.clone().into(), "--out".into(), pcsv.clone().into()]);
        assert_eq!(run(a).0, 0);
        let (_, offline) = read_numeric_csv(&pcsv);
        let view = h.state().0.view().unwrap();
        assert_eq!(view.times_s.len(), offline.len());
        let est = &view.estimates[0].data;
        for (r, row) in offline.iter().enumerate() {
            assert!(row[1..].iter().enumerate().all(|(c, v)| (est[(r, c)] - v).abs() <= 1e-9), "frame {r}");
        }
        assert!(h.state().1.contains(&LiveEvent::Frames), "{:?}", h.state().1);
        assert!(h.query_by_label_contains("overruns 0 (0 samples)").is_some());
        assert!(h.query_by_label_contains(&format!("ended · {} frames", offline.len())).is_some());
        if gpu {
            h.snapshot_options("live_panel_ended", &egui_kittest::SnapshotOptions::new().max_failed_pixels(100));
        } else {
            eprintln!("SKIPPED the snapshot: no renderer");
        }
        h.get_by_label("Record").click();
        h.run_steps(2);
        assert!(h.state().1.iter().any(|e| matches!(e, LiveEvent::Recorded(p) if p == &rec.join("corpus.toml"))), "{:?}", h.state().1);
        let corpus = talkface::corpus::Corpus::open(&rec).unwrap();
        assert_eq!(talkface::corpus::tracks::read_csv(&corpus.utterances[0].track_path).unwrap().times_s.len(), offline.len());
    }
}

/// A source that delivers `blocks` (interleaved; the first pushed at once,
/// as a device callback would, without waiting for room), then fails with
/// `fail` or ends.
struct ScriptedSource {
    format: talkface::live::InputFormat,
    blocks: Vec<Vec<f32>>,
    fail: Option<String>,
}

struct Done;
impl talkface::live::Running for Done {
    fn stop(&mut self) {}
}

impl talkface::live::InputSource for ScriptedSource {
    fn format(&self) -> talkface::live::InputFormat {
        self.format
    }
    fn name(&self) -> String {
        "scripted device".into()
    }
    fn start(self: Box<Self>, mut sink: talkface::live::BlockSink) -> Result<Box<dyn talkface::live::Running>, talkface::live::LiveError> {
        std::thread::spawn(move || {
            for (i, b) in self.blocks.iter().enumerate() {
                // After the first block, wait for room: only the first overruns.
                while i > 0 && sink.free() < b.len() / self.format.channels {
                    std::thread::sleep(std::time::Duration::from_millis(1));
                }
                sink.push_interleaved(b);
            }
            match &self.fail {
                Some(why) => sink.status.fail(why.clone()),
                None => sink.end(),
            }
        });
        Ok(Box::new(Done))
    }
}

#[test]
fn overruns_are_counted_and_a_lost_device_ends_the_session() {
    let dir = tempfile::tempdir().unwrap();
    let (_, m) = crate::common::synth_corpus_and_model(dir.path(), "m.tfmodel");
    let model = Arc::new(FaceModel::load(&m).unwrap());
    let rate = 16_000u32;
    let speech = talkface::audio::speechlike(3.0, rate).samples;
    // Stereo at 16 kHz: a 3 s block into a ring of 2 s (rounded up to
    // 32768 samples) overruns once, dropping the rest; then 0.5 s more.
    let stereo = |x: &[f32]| x.iter().flat_map(|&v| [v, 0.0]).collect::<Vec<f32>>();
    let blocks = vec![stereo(&speech), stereo(&speech[..8000])];
    let format = talkface::live::InputFormat { sample_rate_hz: rate, channels: 2 };
    let source = ScriptedSource { format, blocks: blocks.clone(), fail: Some("the input device failed: unplugged".into()) };
    let pipeline = FramePipeline::new(model.clone(), Estimator::Neural, LatencyMode::Quality, SmoothMode::Causal, rate).unwrap();
    let mut session = Session::start(Box::new(source), pipeline, 0, true).unwrap();
    let mut frames = 0;
    let report = session.run_to_end(|o| Ok(frames += o.faces.len())).unwrap();
    assert_eq!(report.overruns, 1);
    assert_eq!(report.dropped_samples, 48_000 - 32_768);
    assert_eq!(report.source_samples, 32_768 + 8000);
    assert_eq!(session.kept_audio.as_ref().unwrap().len(), 32_768 + 8000);
    assert_eq!(report.failed.as_deref(), Some("the input device failed: unplugged"));
    // The frames of what arrived (the pipeline saw 2.548 s): ended cleanly.
    assert_eq!(frames, report.frames());
    let rate_hz = model.meta.features.frame_rate_hz;
    assert_eq!(frames, ((32_768.0 + 8000.0) / rate as f64 * rate_hz).ceil() as usize);
}

/// The whole viewer with `view --live-from-wav` (fast): Start in its Live
/// panel fills the view with the frames of predict --smooth causal, the
/// playhead on the newest; a snapshot of the window.
#[cfg(feature = "viewer")]
#[test]
fn viewer_shows_the_live_session() {
    use egui_kittest::kittest::Queryable;
    use talkface::ui::ViewerOptions;
    if !crate::common::gpu_available(1) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let (c, m) = crate::common::synth_corpus_and_model(dir.path(), "m.tfmodel");
    let wav = c.join("audio").join("spk1_s01_t3.wav");
    let options = ViewerOptions { models: vec![m.clone()], live_from_wav: Some(wav.clone()), muted: true, ..Default::default() };
    let mut h = crate::common::viewer::app_harness(options, true);
    h.state_mut().live.fast = true;
    h.run_steps(2);
    assert!(h.state().view().is_none());
    h.get_by_label("Start live").click();
    for _ in 0..500 {
        h.step();
        if h.state().live.frames() > 0 && !h.state().live.is_running() {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    h.run_steps(3);
    assert!(h.state().errors().is_empty(), "{:?}", h.state().errors());
    let view = h.state().view().expect("the live session is shown");
    let n = view.times_s.len();
    assert_eq!(n, h.state().live.frames());
    assert!((h.state().position() - view.times_s[n - 1]).abs() < 1e-9, "the playhead is on the newest frame");
    assert!(h.query_by_label_contains(&format!("ended · {n} frames")).is_some());
    let name = if crate::common::gl_backend() { "viewer_live_ended_gl" } else { "viewer_live_ended" };
    h.snapshot_options(name, &egui_kittest::SnapshotOptions::new().max_failed_pixels(1000));
}
