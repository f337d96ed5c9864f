//! The front end against the independent numpy/scipy reference
//! (tests/reference/features_ref.py: scipy's solve_toeplitz and numpy.roots
//! instead of Levinson-Durbin and the Chebyshev search), on identical input
//! at the analysis rate, so that framing, window, LPC and LSP are compared
//! exactly.

use crate::common;

use std::ffi::OsStr;
use std::path::Path;

use talkface::audio::{self, Signal};

fn compare(dir: &Path, wav: &Path, extra_ours: &[&str], extra_ref: &[&str], tol: f64) -> usize {
    let ours = dir.join("ours.csv");
    let theirs = dir.join("ref.csv");
    // The same output file is reused for every case.
    let mut args: Vec<&OsStr> = vec![OsStr::new("features"), wav.as_os_str(), OsStr::new("--force"), OsStr::new("--out"), ours.as_os_str()];
    args.extend(extra_ours.iter().map(OsStr::new));
    let (code, _, err) = common::run_talkface(&args);
    assert_eq!(code, 0, "{err}");
    let status = std::process::Command::new("python3")
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/reference/features_ref.py"))
        .arg(wav)
        .arg(&theirs)
        .args(extra_ref)
        .status()
        .unwrap();
    assert!(status.success());
    let (h1, a) = common::read_numeric_csv(&ours);
    let (h2, b) = common::read_numeric_csv(&theirs);
    assert_eq!(h1, h2);
    assert_eq!(a.len(), b.len(), "frame counts differ");
    let mut worst: f64 = 0.0;
    for (ra, rb) in a.iter().zip(&b) {
        assert_eq!(ra[0], rb[0], "frame times differ");
        for (x, y) in ra.iter().zip(rb) {
            worst = worst.max((x - y).abs());
        }
    }
    assert!(worst < tol, "worst LSP difference {worst} rad");
    a.len()
}

#[test]
fn lsp_match_numpy_reference_at_analysis_rate() {
    if !common::python_reference("lsp_match_numpy_reference_at_analysis_rate") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    // 3.3 s of a speech-like signal made at 44.1 kHz and taken to 8040 Hz,
    // with 0.2 s of digital silence at the start (degenerate frames).
    let mut s = audio::resample(&audio::speechlike(3.3, 44_100), 8040).unwrap();
    for v in &mut s.samples[..1608] {
        *v = 0.0;
    }
    let wav = dir.path().join("x.wav");
    audio::write_wav_f32(&wav, &s).unwrap();
    let n = compare(dir.path(), &wav, &[], &[], 1e-9);
    // t = k/60 while t < 3.3 s: k = 0..=197.
    assert_eq!(n, 198);
    // Odd order, another frame length.
    compare(dir.path(), &wav, &["--lpc-order", "9", "--frame-secs", "0.03"], &["--order", "9", "--frame-secs", "0.03"], 1e-9);
    // Frames at given times, including ones hanging over either end.
    let times = dir.path().join("t.csv");
    let mut text = String::from("time_s,a\n");
    for t in [-0.02, 0.0, 0.0123, 0.5, 1.00001, 2.2, 3.29, 3.31] {
        text.push_str(&format!("{t},0\n"));
    }
    std::fs::write(&times, text).unwrap();
    let t = times.to_str().unwrap();
    compare(dir.path(), &wav, &["--times", t], &["--times", t], 1e-9);
}

#[test]
fn integer_wav_matches_reference_too() {
    if !common::python_reference("integer_wav_matches_reference_too") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let s = audio::resample(&audio::speechlike(1.0, 16_000), 8040).unwrap();
    let wav = dir.path().join("x16.wav");
    audio::write_wav_i16(&wav, &Signal::new(s.samples, 8040)).unwrap();
    compare(dir.path(), &wav, &[], &[], 1e-9);
}
