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
}

pub fn run(args: BenchArgs) -> anyhow::Result<ExitCode> {
    match args.what {
        BenchWhat::Features { secs, repeat, audio, no_reference } => bench_features(secs, repeat, audio.as_deref(), no_reference),
        BenchWhat::Synth => super::synth_cmd::bench(),
    }
}

fn python_has_scipy() -> bool {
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
