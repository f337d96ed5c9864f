//! `talkface bench`: speed figures printed as ratios against a baseline run
//! in the same process (real time, and the numpy/scipy reference when
//! python3 has numpy and scipy).

use std::path::Path;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context;
use clap::{Args, Subcommand};

use talkface::audio;
use talkface::features::{self, FeatureConfig, FrameTimes};

#[derive(Debug, Args)]
pub struct BenchArgs {
    #[command(subcommand)]
    pub what: BenchWhat,
}

#[derive(Debug, Subcommand)]
pub enum BenchWhat {
    /// LSP extraction from 44.1 kHz audio, resampling included, on one core.
    Features {
        /// Seconds of test audio.
        #[arg(long, default_value_t = 60.0)]
        secs: f64,
        /// Runs of each side (the best is kept).
        #[arg(long, default_value_t = 5)]
        repeat: usize,
        /// Analyse this WAV instead of the built-in 44.1 kHz test signal.
        #[arg(long)]
        audio: Option<std::path::PathBuf>,
        /// Skip the numpy/scipy reference.
        #[arg(long)]
        no_reference: bool,
    },
    /// Generating the default synthetic demo corpus, on one core.
    Synth,
    /// Marker-driven deformation of a mesh on the CPU (precompute and per frame).
    Deform {
        /// A .glb/.gltf face with a landmarks file beside it.
        #[arg(long)]
        mesh: std::path::PathBuf,
    },
    /// Frame time at 1280x720 with 18 markers: CPU against GPU deformation.
    #[cfg(feature = "viewer")]
    Render {
        /// A .glb/.gltf face with a landmarks file beside it (default: the built-in face).
        #[arg(long)]
        mesh: Option<std::path::PathBuf>,
        #[arg(long, default_value_t = 60)]
        frames: usize,
    },
    /// Audio/picture sync: plays SECS of audio and compares the frame shown
    /// (the viewer's clock) with the audio device's position throughout.
    #[cfg(feature = "viewer")]
    Playback {
        #[arg(long, default_value_t = 60.0)]
        secs: f64,
    },
    /// Training on a paper-size corpus (3,180 frames, P = 10, K = 7) and
    /// predicting 60 s of audio, against the numpy reference.
    Model {
        /// Training frames.
        #[arg(long, default_value_t = 3180)]
        frames: usize,
        /// Epochs of the matched run (no early stopping on either side).
        #[arg(long, default_value_t = 50)]
        epochs: usize,
        /// Runs of each side (the best is kept).
        #[arg(long, default_value_t = 3)]
        repeat: usize,
        /// Skip the numpy/scipy reference.
        #[arg(long)]
        no_reference: bool,
    },
    /// A long recording through `features` and `predict` (child processes):
    /// peak memory and speed against a whole-file-in-memory baseline.
    Long {
        /// Minutes of audio.
        #[arg(long, default_value_t = 60.0)]
        minutes: f64,
        /// Keep the WAV, model and outputs in this folder.
        #[arg(long)]
        keep: Option<std::path::PathBuf>,
    },
    /// The paper's whole experiment at real size (3 speakers of ~20,000
    /// training frames at 60/s) against the numpy version on the same corpus.
    Experiment(super::experiment_bench::ExperimentBenchArgs),
    /// Which validation split serves the nets best, judged on training takes
    /// only (inner cross-validation; the test takes are dropped).
    ValSplit(super::split_bench::SplitBenchArgs),
    /// (bench long's baseline child: whole file in memory.)
    #[command(hide = true)]
    LongBatchChild { audio: std::path::PathBuf },
}

pub fn run(args: BenchArgs) -> anyhow::Result<ExitCode> {
    match args.what {
        BenchWhat::Features { secs, repeat, audio, no_reference } => {
            // "On one core": the front end's frame loop would otherwise use every thread.
            let one = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
            one.install(|| bench_features(secs, repeat, audio.as_deref(), no_reference))
        }
        BenchWhat::Synth => super::synth_cmd::bench(),
        BenchWhat::Deform { mesh } => super::deform_bench::bench_deform(&mesh).map(|_| ExitCode::SUCCESS),
        #[cfg(feature = "viewer")]
        BenchWhat::Render { mesh, frames } => super::render_bench::bench_render(mesh.as_deref(), frames).map(|_| ExitCode::SUCCESS),
        BenchWhat::Model { frames, epochs, repeat, no_reference } => bench_model(frames, epochs, repeat, no_reference),
        #[cfg(feature = "viewer")]
        BenchWhat::Playback { secs } => bench_playback(secs),
        BenchWhat::Long { minutes, keep } => super::long_bench::bench_long(minutes, keep.as_deref()),
        BenchWhat::LongBatchChild { audio } => super::long_bench::batch_child(&audio),
        BenchWhat::ValSplit(args) => super::split_bench::run(args),
        BenchWhat::Experiment(args) => super::experiment_bench::run(args),
    }
}

pub(crate) fn python_has_scipy() -> bool {
    std::process::Command::new("python3")
        .args(["-c", "import numpy, scipy"])
        .output()
        .is_ok_and(|o| o.status.success())
}

/// The reference script, embedded so that the binary works from anywhere.
pub const REFERENCE_PY: &str = include_str!("../../tests/reference/features_ref.py");

fn bench_features(secs: f64, repeat: usize, audio_path: Option<&Path>, no_reference: bool) -> anyhow::Result<ExitCode> {
    let signal = match audio_path {
        Some(p) => audio::read_wav(p, 0)?,
        None => audio::speechlike(secs, 44_100),
    };
    let config = FeatureConfig::default();
    let dur = signal.duration_secs();
    let repeat = repeat.max(1);
    println!(
        "bench features: {:.1} s of {} Hz audio -> {} Hz, P = {}, {} Hz frames; best of {repeat} runs, one thread",
        dur, signal.sample_rate_hz, config.analysis_rate_hz, config.lpc_order, config.frame_rate_hz
    );
    let mut best = f64::INFINITY;
    let mut frames = 0;
    for _ in 0..repeat {
        let t0 = Instant::now();
        let f = features::features_of(&signal, &config, &FrameTimes::Fixed)?;
        best = best.min(t0.elapsed().as_secs_f64());
        frames = f.frames();
        std::hint::black_box(&f);
    }
    // The two stages separately, to show where the time goes.
    let t0 = Instant::now();
    let resampled = audio::resample(&signal, config.analysis_rate_hz)?;
    let resample_secs = t0.elapsed().as_secs_f64();
    let times = config.fixed_times(dur);
    let mut ex = features::FeatureExtractor::new(&config)?;
    let t0 = Instant::now();
    std::hint::black_box(ex.extract(&resampled, &times)?);
    let lsp_secs = t0.elapsed().as_secs_f64();
    println!(
        "talkface:  {:8.2} ms for {frames} frames = {:8.0}x real time  (resample {:.2} ms, LPC+LSP {:.2} ms)",
        best * 1e3,
        dur / best,
        resample_secs * 1e3,
        lsp_secs * 1e3
    );
    println!("target: >= 2000x real time on one core: {}", if dur / best >= 2000.0 { "met" } else { "NOT met" });

    if no_reference {
        return Ok(ExitCode::SUCCESS);
    }
    if !python_has_scipy() {
        println!("reference: skipped (python3 with numpy and scipy not found)");
        return Ok(ExitCode::SUCCESS);
    }
    let dir = tempfile::tempdir()?;
    let wav = dir.path().join("bench.wav");
    let script = dir.path().join("features_ref.py");
    audio::write_wav_f32(&wav, &signal).context("writing the benchmark WAV")?;
    std::fs::write(&script, REFERENCE_PY)?;
    let out = std::process::Command::new("python3")
        .arg(&script)
        .arg(&wav)
        .arg("-")
        .args(["--repeat", &repeat.min(3).to_string()])
        .env("OMP_NUM_THREADS", "1")
        .env("OPENBLAS_NUM_THREADS", "1")
        .env("MKL_NUM_THREADS", "1")
        .output()
        .context("running python3")?;
    if !out.status.success() {
        anyhow::bail!("the numpy reference failed: {}", String::from_utf8_lossy(&out.stderr).trim());
    }
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).context("reading the reference's timing")?;
    let ref_secs = v["secs"].as_f64().context("reference printed no time")?;
    println!(
        "numpy ref: {:8.2} ms for {} frames = {:8.0}x real time  (scipy resample_poly, solve_toeplitz, numpy.roots)",
        ref_secs * 1e3,
        v["frames"],
        dur / ref_secs
    );
    println!(
        "ratio: talkface is {:.1}x the numpy reference (target >= 50x): {}",
        ref_secs / best,
        if ref_secs / best >= 50.0 { "met" } else { "NOT met" }
    );
    Ok(ExitCode::SUCCESS)
}

/// The model reference, embedded like the features one.
pub const MODEL_REFERENCE_PY: &str = include_str!("../../tests/reference/model_ref.py");

/// A paper-size training set: LSPs of the speech-like signal and 18 face
/// coordinates (6 markers) that depend smoothly and nonlinearly on them.
pub fn paper_size_set(frames: usize) -> anyhow::Result<talkface::model::TrainSet> {
    use nalgebra::DMatrix;
    let config = FeatureConfig::default();
    let secs = frames as f64 / config.frame_rate_hz;
    let signal = audio::speechlike(secs + 0.01, 16_000);
    let f = features::features_of(&signal, &config, &FrameTimes::Given(config.fixed_times(secs)))?;
    let n = f.frames();
    let inputs = DMatrix::from_row_slice(n, f.dims(), &f.data);
    let mut rng = talkface::rng::SplitMix64::new(7);
    let hidden: Vec<(Vec<f64>, f64)> =
        (0..6).map(|_| ((0..f.dims()).map(|_| 2.0 * rng.uniform_pm1()).collect(), rng.uniform_pm1())).collect();
    let mix: Vec<f64> = (0..18 * 6).map(|_| 3.0 * rng.uniform_pm1()).collect();
    let targets = DMatrix::from_fn(n, 18, |r, c| {
        let mut v = 0.0;
        for (j, (w, b)) in hidden.iter().enumerate() {
            let a: f64 = w.iter().enumerate().map(|(i, wi)| wi * (inputs[(r, i)] - 1.5)).sum::<f64>() + b;
            v += mix[c * 6 + j] * a.tanh();
        }
        v + 0.05 * ((r * 31 + c * 17) as f64).sin()
    });
    let columns: Vec<String> = (0..6).flat_map(|m| ["x", "y", "z"].map(|a| format!("M{m}_{a}"))).collect();
    Ok(talkface::model::TrainSet {
        meta: talkface::model::DataMeta {
            corpus: "bench".into(),
            speaker: "bench".into(),
            features: config,
            units: "mm".into(),
            sources: (0..6).map(|m| talkface::model::SourceInfo { name: format!("M{m}"), columns: vec![3 * m, 3 * m + 1, 3 * m + 2] }).collect(),
            regions: vec![talkface::model::RegionInfo { name: "all".into(), columns: (0..18).collect() }],
            columns,
        },
        sequences: vec![talkface::model::Sequence { id: "bench".into(), inputs: inputs.clone(), targets: targets.clone() }],
        inputs,
        targets,
        utterances: vec!["bench".into()],
        takes: vec![talkface::model::TakeFrames { id: "bench".into(), sentence: "bench".into(), take: 1, frames: n }],
    })
}

fn bench_model(frames: usize, epochs: usize, repeat: usize, no_reference: bool) -> anyhow::Result<ExitCode> {
    use talkface::model::{PcaParams, Quiet, TrainParams};
    let set = paper_size_set(frames)?;
    let threads = rayon::current_num_threads();
    let repeat = repeat.max(1);
    println!("bench model: {} frames, P = {}, K = 7, {threads} threads; best of {repeat} runs", set.inputs.nrows(), set.inputs.ncols());
    let paper = TrainParams { pca: PcaParams { components: Some(7), ..Default::default() }, ..Default::default() };
    let time_fit = |params: &TrainParams| -> anyhow::Result<(f64, talkface::model::FaceModel)> {
        let mut best = f64::INFINITY;
        let mut model = None;
        for _ in 0..repeat {
            let t0 = Instant::now();
            let m = params.fit(&set, &Quiet)?;
            best = best.min(t0.elapsed().as_secs_f64());
            model = Some(m);
        }
        Ok((best, model.unwrap()))
    };
    let (secs, model) = time_fit(&paper)?;
    let epochs_run: Vec<usize> = model.neural().nets.iter().map(|n| n.report.epochs).collect();
    println!(
        "train, paper defaults (early stopping): {:7.1} ms  (epochs per net {:?}); target < 1000 ms: {}",
        secs * 1e3,
        epochs_run,
        if secs < 1.0 { "met" } else { "NOT met" }
    );
    let mut matched = paper.clone();
    matched.neural.val_fraction = 0.0;
    matched.split.fraction = 0.0;
    matched.neural.epochs = epochs;
    matched.neural.min_grad = 0.0;
    let (matched_secs, matched_model) = time_fit(&matched)?;
    let matched_epochs: Vec<usize> = matched_model.neural().nets.iter().map(|n| n.report.epochs).collect();
    println!("train, {epochs} epochs per net, no validation: {:7.1} ms  (epochs {:?})", matched_secs * 1e3, matched_epochs);

    // Prediction of 60 s of 16 kHz audio: features, nets, smoothing.
    let signal = audio::speechlike(60.0, 16_000);
    let mut best = f64::INFINITY;
    for _ in 0..repeat.max(5) {
        let t0 = Instant::now();
        let f = talkface::pipeline::signal_features(&signal, &model.meta.features)?;
        let inputs = nalgebra::DMatrix::from_row_slice(f.frames(), f.dims(), &f.data);
        let x = talkface::pipeline::estimate(&model, &inputs, talkface::model::Estimator::Neural)?;
        std::hint::black_box(&x);
        best = best.min(t0.elapsed().as_secs_f64());
    }
    println!("predict 60 s of 16 kHz audio (features + nets + 8 Hz smoothing): {:6.2} ms; target < 20 ms: {}", best * 1e3, if best < 0.020 { "met" } else { "NOT met" });

    if no_reference {
        return Ok(ExitCode::SUCCESS);
    }
    if !python_has_scipy() {
        println!("reference: skipped (python3 with numpy and scipy not found)");
        return Ok(ExitCode::SUCCESS);
    }
    let dir = tempfile::tempdir()?;
    let data = dir.path().join("data.csv");
    let mut text = String::new();
    let (n, d, c) = (set.inputs.nrows(), set.inputs.ncols(), set.targets.ncols());
    let names: Vec<String> = (0..d).map(|i| format!("f{i}")).chain((0..c).map(|i| format!("t{i}"))).collect();
    text.push_str(&names.join(","));
    text.push('\n');
    for r in 0..n {
        let row: Vec<String> = set.inputs.row(r).iter().chain(set.targets.row(r).iter()).map(|v| v.to_string()).collect();
        text.push_str(&row.join(","));
        text.push('\n');
    }
    std::fs::write(&data, text)?;
    let script = dir.path().join("model_ref.py");
    std::fs::write(&script, MODEL_REFERENCE_PY)?;
    std::fs::write(dir.path().join("features_ref.py"), REFERENCE_PY)?;
    let run = |args: &[&std::ffi::OsStr]| -> anyhow::Result<serde_json::Value> {
        let out = std::process::Command::new("python3")
            .arg(&script)
            .args(args)
            .env("OMP_NUM_THREADS", threads.to_string())
            .env("OPENBLAS_NUM_THREADS", threads.to_string())
            .env("MKL_NUM_THREADS", threads.to_string())
            .output()
            .context("running python3")?;
        if !out.status.success() {
            anyhow::bail!("the numpy reference failed: {}", String::from_utf8_lossy(&out.stderr).trim());
        }
        Ok(serde_json::from_slice(&out.stdout)?)
    };
    let e = epochs.to_string();
    let v = run(&[data.as_os_str(), "7".as_ref(), e.as_ref(), "--repeat".as_ref(), "1".as_ref()])?;
    let ref_secs = v["train_secs"].as_f64().context("no time from the reference")?;
    println!(
        "numpy ref, {epochs} epochs per net: {:7.1} ms  -> talkface is {:.1}x faster",
        ref_secs * 1e3,
        ref_secs / matched_secs
    );
    let wav = dir.path().join("speech.wav");
    audio::write_wav_i16(&wav, &signal)?;
    let v = run(&["predict".as_ref(), wav.as_os_str(), "--repeat".as_ref(), "3".as_ref()])?;
    let ref_pred = v["predict_secs"].as_f64().context("no time from the reference")?;
    println!("numpy ref, predict 60 s: {:7.1} ms  -> talkface is {:.1}x faster", ref_pred * 1e3, ref_pred / best);
    Ok(ExitCode::SUCCESS)
}

/// Plays `secs` of the speech-like signal through the default output and
/// samples, every 20 ms, the viewer clock's position (the frame shown)
/// against the audio device's position and against the wall clock. Reports
/// the drift of the device against the wall clock (after its start-up buffer
/// fill) and the worst gap, in frames, between the frame shown and the frame
/// the device is playing.
#[cfg(feature = "viewer")]
fn bench_playback(secs: f64) -> anyhow::Result<ExitCode> {
    use talkface::audio::clock::{Clock, TimeSource};
    use talkface::audio::playback::Playback;
    let mut playback = Playback::open();
    if let Some(reason) = &playback.muted_reason {
        println!("bench playback: {reason}; nothing to measure (no audio device)");
        return Ok(ExitCode::SUCCESS);
    }
    let signal = audio::speechlike(secs, 16_000);
    playback.load(&signal);
    let mut clock = Clock::new(signal.duration_secs());
    clock.play();
    playback.play_from(0.0, 1.0);
    let t0 = Instant::now();
    let rate = 60.0;
    let mut worst_frames = 0i64;
    let mut samples: Vec<(f64, f64)> = Vec::new();
    while t0.elapsed().as_secs_f64() < secs - 0.2 {
        std::thread::sleep(std::time::Duration::from_millis(20));
        let wall = t0.elapsed().as_secs_f64();
        let shown = clock.position(Some(&playback as &dyn TimeSource));
        let device = playback.played_secs().unwrap_or(0.0);
        let gap = ((shown * rate).round() as i64 - (device * rate).round() as i64).abs();
        worst_frames = worst_frames.max(gap);
        samples.push((wall, device));
    }
    playback.stop();
    let offset = |from: f64, to: f64| {
        let pick: Vec<f64> = samples.iter().filter(|(w, _)| *w >= from && *w < to).map(|(w, d)| d - w).collect();
        pick.iter().sum::<f64>() / pick.len().max(1) as f64
    };
    let end = samples.last().map(|s| s.0).unwrap_or(0.0);
    let (early, late) = (offset(1.0, 2.0), offset(end - 1.0, end + 1.0));
    println!("bench playback: {secs:.0} s of 16 kHz audio on the default output device, {} clock samples", samples.len());
    println!("frame shown vs frame the device plays: worst {worst_frames} frame(s) at 60 Hz");
    println!(
        "device ahead of the wall clock: {:+.1} ms at 1-2 s (its start-up buffer fill), {:+.1} ms in the last second: drift {:+.1} ms over {:.0} s",
        early * 1e3,
        late * 1e3,
        (late - early) * 1e3,
        end - 1.5
    );
    Ok(ExitCode::SUCCESS)
}
