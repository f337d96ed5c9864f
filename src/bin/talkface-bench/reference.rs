//! `talkface-bench features` and `model`: talkface's figures (the same
//! runs as `cargo bench --bench features` / `model`, from benches/support)
//! and the numpy/scipy reference timed on the same input, as ratios.

use std::path::Path;
use std::process::ExitCode;

use anyhow::Context;

use talkface::audio;

use crate::support;

pub(crate) fn python_has_scipy() -> bool {
    std::process::Command::new("python3")
        .args(["-c", "import numpy, scipy"])
        .output()
        .is_ok_and(|o| o.status.success())
}

/// The reference scripts, embedded so that the binary works from anywhere.
pub const REFERENCE_PY: &str = include_str!("../../../tests/reference/features_ref.py");
pub const MODEL_REFERENCE_PY: &str = include_str!("../../../tests/reference/model_ref.py");

/// Runs `python3 script args` with `threads` BLAS threads; its JSON stdout.
pub fn python_json(script: &Path, args: &[&std::ffi::OsStr], threads: usize) -> anyhow::Result<serde_json::Value> {
    let threads = threads.to_string();
    let out = std::process::Command::new("python3")
        .arg(script)
        .args(args)
        .env("OMP_NUM_THREADS", &threads)
        .env("OPENBLAS_NUM_THREADS", &threads)
        .env("MKL_NUM_THREADS", &threads)
        .output()
        .context("running python3")?;
    if !out.status.success() {
        anyhow::bail!("the numpy reference failed: {}", String::from_utf8_lossy(&out.stderr).trim());
    }
    serde_json::from_slice(&out.stdout).context("reading the reference's output")
}

pub fn bench_features(secs: f64, repeat: usize, audio_path: Option<&Path>, no_reference: bool) -> anyhow::Result<ExitCode> {
    let signal = match audio_path {
        Some(p) => audio::read_wav(p, 0)?,
        None => audio::speechlike(secs, 44_100),
    };
    let dur = signal.duration_secs();
    let best = support::features_report(&signal, repeat)?;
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
    let repeat = repeat.max(1).min(3).to_string();
    let v = python_json(&script, &[wav.as_os_str(), "-".as_ref(), "--repeat".as_ref(), repeat.as_ref()], 1)?;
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

/// The training set as the reference's CSV: f0.. then t0.. columns.
fn write_set_csv(set: &talkface::model::TrainSet, path: &Path) -> anyhow::Result<()> {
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
    Ok(std::fs::write(path, text)?)
}

pub fn bench_model(frames: usize, epochs: usize, repeat: usize, no_reference: bool) -> anyhow::Result<ExitCode> {
    let set = support::paper_size_set(frames)?;
    let ours = support::model_report(&set, epochs, repeat)?;
    if no_reference {
        return Ok(ExitCode::SUCCESS);
    }
    if !python_has_scipy() {
        println!("reference: skipped (python3 with numpy and scipy not found)");
        return Ok(ExitCode::SUCCESS);
    }
    let threads = rayon::current_num_threads();
    let dir = tempfile::tempdir()?;
    let data = dir.path().join("data.csv");
    write_set_csv(&set, &data)?;
    let script = dir.path().join("model_ref.py");
    std::fs::write(&script, MODEL_REFERENCE_PY)?;
    std::fs::write(dir.path().join("features_ref.py"), REFERENCE_PY)?;
    let e = epochs.to_string();
    let v = python_json(&script, &[data.as_os_str(), "7".as_ref(), e.as_ref(), "--repeat".as_ref(), "1".as_ref()], threads)?;
    let ref_secs = v["train_secs"].as_f64().context("no time from the reference")?;
    println!(
        "numpy ref, {epochs} epochs per net: {:7.1} ms  -> talkface is {:.1}x faster",
        ref_secs * 1e3,
        ref_secs / ours.matched_secs
    );
    let wav = dir.path().join("speech.wav");
    audio::write_wav_i16(&wav, &ours.signal)?;
    let v = python_json(&script, &["predict".as_ref(), wav.as_os_str(), "--repeat".as_ref(), "3".as_ref()], threads)?;
    let ref_pred = v["predict_secs"].as_f64().context("no time from the reference")?;
    println!("numpy ref, predict 60 s: {:7.1} ms  -> talkface is {:.1}x faster", ref_pred * 1e3, ref_pred / ours.predict_secs);
    Ok(ExitCode::SUCCESS)
}
