//! What the `cargo bench` targets and the `talkface-bench` binary share:
//! the paper-size training set and the timed runs whose figures both print
//! (the binary then times the numpy reference against the same figure).
//! Included with `#[path]` (benches cannot import a binary, nor it them).

#![allow(dead_code)]

use std::time::Instant;

use talkface::audio::{self, Signal};
use talkface::features::{self, FeatureConfig, FrameTimes};
use talkface::model::{FaceModel, PcaParams, Quiet, TrainParams, TrainSet};

/// A paper-size training set: LSPs of the speech-like signal and 18 face
/// coordinates (6 markers) that depend smoothly and nonlinearly on them.
pub fn paper_size_set(frames: usize) -> anyhow::Result<TrainSet> {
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
    Ok(TrainSet {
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

/// LSP extraction of `signal` (resampling included), best of `repeat`,
/// on the calling thread's rayon pool; prints the figures against real
/// time and returns the best seconds.
pub fn features_report(signal: &Signal, repeat: usize) -> anyhow::Result<f64> {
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
        let f = features::features_of(signal, &config, &FrameTimes::Fixed)?;
        best = best.min(t0.elapsed().as_secs_f64());
        frames = f.frames();
        std::hint::black_box(&f);
    }
    // The two stages separately, to show where the time goes.
    let t0 = Instant::now();
    let resampled = audio::resample(signal, config.analysis_rate_hz)?;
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
    Ok(best)
}

/// What [`model_report`] measured, for the numpy comparison.
pub struct ModelTimes {
    /// The model of the paper's defaults (early stopping).
    pub model: FaceModel,
    /// Training with `epochs` per net and no validation (the numpy run's work).
    pub matched_secs: f64,
    /// Predicting 60 s of 16 kHz audio (features, nets, smoothing).
    pub predict_secs: f64,
    /// The 60 s signal predicted.
    pub signal: Signal,
}

/// Trains the paper's estimators on `set` (paper defaults, then `epochs`
/// per net without validation) and predicts 60 s of audio, best of
/// `repeat`; prints the figures against their targets.
pub fn model_report(set: &TrainSet, epochs: usize, repeat: usize) -> anyhow::Result<ModelTimes> {
    let threads = rayon::current_num_threads();
    let repeat = repeat.max(1);
    println!("bench model: {} frames, P = {}, K = 7, {threads} threads; best of {repeat} runs", set.inputs.nrows(), set.inputs.ncols());
    let paper = TrainParams { pca: PcaParams { components: Some(7), ..Default::default() }, ..Default::default() };
    let time_fit = |params: &TrainParams| -> anyhow::Result<(f64, FaceModel)> {
        let mut best = f64::INFINITY;
        let mut model = None;
        for _ in 0..repeat {
            let t0 = Instant::now();
            let m = params.fit(set, &Quiet)?;
            best = best.min(t0.elapsed().as_secs_f64());
            model = Some(m);
        }
        Ok((best, model.expect("repeat >= 1")))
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

    let signal = audio::speechlike(60.0, 16_000);
    let mut best = f64::INFINITY;
    for _ in 0..repeat.max(5) {
        let t0 = Instant::now();
        std::hint::black_box(predict(&model, &signal)?);
        best = best.min(t0.elapsed().as_secs_f64());
    }
    println!("predict 60 s of 16 kHz audio (features + nets + 8 Hz smoothing): {:6.2} ms; target < 20 ms: {}", best * 1e3, if best < 0.020 { "met" } else { "NOT met" });
    Ok(ModelTimes { model, matched_secs, predict_secs: best, signal })
}

/// The nets' trajectories of `signal` (features, nets, smoothing).
pub fn predict(model: &FaceModel, signal: &Signal) -> anyhow::Result<nalgebra::DMatrix<f64>> {
    let f = talkface::pipeline::signal_features(signal, &model.meta.features)?;
    let inputs = nalgebra::DMatrix::from_row_slice(f.frames(), f.dims(), &f.data);
    Ok(talkface::pipeline::estimate(model, &inputs, talkface::model::Estimator::Neural)?)
}

/// The face the mesh benches deform: `$TALKFACE_BENCH_MESH`, else the ICT
/// face of the shared data (`$TALKFACE_SHARED`, default `../shared`), else
/// the built-in face; with its landmarks and a name to print.
pub fn bench_face() -> anyhow::Result<(talkface::mesh::CpuMesh, Option<talkface::mesh::io::landmarks::Landmarks>, String)> {
    use std::path::PathBuf;
    use talkface::synth::default_face;
    let shared = std::env::var_os("TALKFACE_SHARED").map(PathBuf::from).unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared"));
    let path = match std::env::var_os("TALKFACE_BENCH_MESH") {
        Some(p) => Some(PathBuf::from(p)),
        None => Some(shared.join("meshes/ict-face/face.glb")).filter(|p| p.is_file()),
    };
    Ok(match path {
        Some(p) => {
            let (mesh, landmarks) = default_face::load_mesh(&p, None)?;
            (mesh, landmarks, p.display().to_string())
        }
        None => {
            let (mesh, landmarks) = default_face::load()?;
            (mesh, Some(landmarks), default_face::NAME.to_string())
        }
    })
}

/// Runs a bench's report; an error is one line and exit status 2.
pub fn report(what: &str, f: impl FnOnce() -> anyhow::Result<()>) {
    if let Err(e) = f() {
        eprintln!("{what}: error: {e:#}");
        std::process::exit(2);
    }
}

/// A rayon pool of one thread ("on one core").
pub fn one_thread() -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new().num_threads(1).build().expect("a one-thread pool")
}
