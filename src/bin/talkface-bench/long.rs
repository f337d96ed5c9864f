//! `talkface-bench long`: a long recording (default 60 minutes) through
//! `talkface features` and `talkface predict`, each run as a child process whose peak resident
//! memory (the kernel's ru_maxrss) and wall time are measured, against a
//! baseline child in the same run that holds the whole recording in memory
//! (read, resampled and framed at once: the front end before streaming).

use std::path::Path;
use std::process::{Command, ExitCode, Stdio};
use std::time::Instant;

use anyhow::{Context, bail};

use talkface::audio;
use talkface::features::{self, FeatureConfig, FrameTimes};

/// Writes `minutes` of 16 kHz 16-bit speech-like audio (one minute of
/// [`audio::speechlike`] repeated), streaming, so the bench itself stays small.
fn write_long_wav(path: &Path, minutes: f64) -> anyhow::Result<u64> {
    let rate = 16_000u32;
    let minute = audio::speechlike(60.0, rate);
    let spec = hound::WavSpec { channels: 1, sample_rate: rate, bits_per_sample: 16, sample_format: hound::SampleFormat::Int };
    let mut w = hound::WavWriter::create(path, spec).with_context(|| format!("{}: cannot create", path.display()))?;
    let total = (minutes * 60.0 * rate as f64) as u64;
    for i in 0..total {
        let s = minute.samples[(i % minute.samples.len() as u64) as usize];
        w.write_sample((s.clamp(-1.0, 1.0) * 32767.0).round() as i16)?;
    }
    w.finalize()?;
    Ok(total)
}

/// Runs `cmd` to its end; returns (wall seconds, peak RSS in bytes).
#[cfg(unix)]
fn measure(mut cmd: Command) -> anyhow::Result<(f64, u64)> {
    let t0 = Instant::now();
    let child = cmd.stdout(Stdio::null()).stderr(Stdio::piped()).spawn().context("cannot start talkface")?;
    let pid = child.id() as libc::pid_t;
    let mut status = 0;
    // SAFETY: a zeroed rusage is a valid out-parameter; wait4 reaps our own child.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    let r = unsafe { libc::wait4(pid, &mut status, 0, &mut usage) };
    let secs = t0.elapsed().as_secs_f64();
    if r != pid {
        bail!("wait4 failed: {}", std::io::Error::last_os_error());
    }
    let mut stderr = String::new();
    if let Some(mut e) = child.stderr {
        use std::io::Read;
        let _ = e.read_to_string(&mut stderr);
    }
    if !(libc::WIFEXITED(status) && libc::WEXITSTATUS(status) == 0) {
        bail!("{cmd:?} failed: {stderr}");
    }
    // ru_maxrss is in kilobytes on Linux.
    Ok((secs, usage.ru_maxrss as u64 * 1024))
}

#[cfg(not(unix))]
fn measure(_: Command) -> anyhow::Result<(f64, u64)> {
    bail!("bench long measures peak memory with wait4, which needs a Unix system")
}

/// The baseline child: the whole recording in memory, as before streaming.
pub fn batch_child(audio_path: &Path) -> anyhow::Result<ExitCode> {
    let config = FeatureConfig::default();
    let signal = audio::read_wav(audio_path, 0)?;
    let f = features::features_of(&signal, &config, &FrameTimes::Fixed)?;
    println!("{} frames", f.frames());
    Ok(ExitCode::SUCCESS)
}

pub fn bench_long(minutes: f64, keep: Option<&Path>) -> anyhow::Result<ExitCode> {
    if !(minutes.is_finite() && minutes > 0.0) {
        bail!("--minutes {minutes}: must be positive");
    }
    let tmp = tempfile::tempdir()?;
    let dir = keep.unwrap_or(tmp.path());
    std::fs::create_dir_all(dir)?;
    // This binary for the baseline child; `talkface` beside it for the rest.
    let exe = std::env::current_exe()?;
    let talkface = exe.with_file_name(format!("talkface{}", std::env::consts::EXE_SUFFIX));
    if !talkface.is_file() {
        bail!("{}: not found (talkface-bench runs the talkface binary beside it; build both)", talkface.display());
    }
    let wav = dir.join("long.wav");
    let t0 = Instant::now();
    let samples = write_long_wav(&wav, minutes)?;
    let wav_bytes = std::fs::metadata(&wav)?.len();
    println!(
        "bench long: {minutes} min of 16 kHz 16-bit audio, {} MiB on disk, {} MiB as f32 in memory (written in {:.1} s); {} threads",
        wav_bytes >> 20,
        (samples * 4) >> 20,
        t0.elapsed().as_secs_f64(),
        rayon::current_num_threads()
    );
    // A model to predict with: the paper's estimators on a paper-size set.
    let set = crate::support::paper_size_set(3180)?;
    let model = talkface::model::TrainParams::default().fit(&set, &talkface::model::Quiet)?;
    let model_path = dir.join("bench.tfmodel");
    model.save(&model_path)?;
    let secs = minutes * 60.0;

    let mut base = Command::new(&exe);
    base.arg("long-batch-child").arg(&wav);
    let (b_secs, b_rss) = measure(base)?;

    let mut feat = Command::new(&talkface);
    feat.arg("features").arg(&wav).arg("--force").arg("--out").arg(dir.join("long.lsp.csv"));
    let (f_secs, f_rss) = measure(feat)?;

    let mut pred = Command::new(&talkface);
    pred.args(["predict", "--estimator", "both", "--force", "--model"]).arg(&model_path).arg("--audio").arg(&wav);
    pred.arg("--out").arg(dir.join("long.pred.csv"));
    let (p_secs, p_rss) = measure(pred)?;

    let mib = |b: u64| b as f64 / (1u64 << 20) as f64;
    println!("{:<46} {:>9} {:>9} {:>11} {:>9}", "", "wall s", "x real", "peak MiB", "vs batch");
    println!("{:<46} {:>9.1} {:>9.0} {:>11.1} {:>9}", "baseline: whole file in memory, LSP only", b_secs, secs / b_secs, mib(b_rss), "1.00");
    println!(
        "{:<46} {:>9.1} {:>9.0} {:>11.1} {:>9.2}",
        "talkface features (streaming, CSV out)",
        f_secs,
        secs / f_secs,
        mib(f_rss),
        f_rss as f64 / b_rss as f64
    );
    println!(
        "{:<46} {:>9.1} {:>9.0} {:>11.1} {:>9.2}",
        "talkface predict --estimator both",
        p_secs,
        secs / p_secs,
        mib(p_rss),
        p_rss as f64 / b_rss as f64
    );
    let frames = (secs * model.meta.features.frame_rate_hz).ceil();
    println!(
        "predict holds the features and one estimator's trajectories: {:.0} frames x ({} + {}) values = {:.1} MiB",
        frames,
        model.meta.features.dims(),
        model.meta.columns.len(),
        frames * (model.meta.features.dims() + model.meta.columns.len()) as f64 * 8.0 / (1u64 << 20) as f64
    );
    Ok(ExitCode::SUCCESS)
}
