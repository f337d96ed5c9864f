//! The MFCC front end and its deltas against the independent numpy reference
//! (tests/reference/mfcc_reference.py: numpy.fft.rfft, numpy.interp
//! filters, an explicit DCT matrix, numpy.pad deltas), on identical samples
//! at the analysis rate. Without python3 and numpy it prints that it
//! skipped, unless `TALKFACE_REQUIRE_REFERENCE=1`, where it fails.

use crate::common;

use std::path::Path;

use nalgebra::DMatrix;
use talkface::audio::{self, Signal};
use talkface::features::FeatureConfig;
use talkface::features::mfcc::{self, MfccConfig, MfccExtractor};

/// True when python3 can import numpy (all this reference needs); otherwise
/// skip, or fail under `TALKFACE_REQUIRE_REFERENCE=1` (as
/// `common::python_reference` does for the numpy + scipy references).
fn numpy_reference(test: &str) -> bool {
    let ok = std::process::Command::new("python3")
        .args(["-c", "import numpy"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        if std::env::var("TALKFACE_REQUIRE_REFERENCE").is_ok_and(|v| v == "1") {
            panic!("{test}: TALKFACE_REQUIRE_REFERENCE=1 but python3 cannot import numpy");
        }
        eprintln!("{test}: SKIPPED: python3 with numpy not found");
    }
    ok
}

fn write_f32(path: &Path, s: &Signal) {
    let bytes: Vec<u8> = s.samples.iter().flat_map(|v| v.to_le_bytes()).collect();
    std::fs::write(path, bytes).unwrap();
}

/// Runs both on `signal` and returns the worst absolute difference of the
/// MFCCs and of the deltas, and the frame count.
fn compare(dir: &Path, signal: &Signal, front: &FeatureConfig, config: &MfccConfig, times: Option<&[f64]>, args: &[&str]) -> (f64, f64, usize) {
    let raw = dir.join("x.f32");
    let out = dir.join("ref.csv");
    write_f32(&raw, signal);
    let mut cmd = std::process::Command::new("python3");
    cmd.arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/reference/mfcc_reference.py")).arg(&raw).arg(&out).args(args);
    let times_s: Vec<f64> = match times {
        Some(t) => {
            let list: Vec<String> = t.iter().map(|v| format!("{v:?}")).collect();
            // `--times=` so that a leading minus sign is not taken for an option.
            cmd.arg(format!("--times={}", list.join(",")));
            t.to_vec()
        }
        None => front.fixed_times(signal.duration_secs()),
    };
    let status = cmd.status().unwrap();
    assert!(status.success(), "reference failed");
    let f = MfccExtractor::new(front, config).unwrap().extract(signal, &times_s).unwrap();
    let c = mfcc::features_matrix(&f);
    let d = mfcc::deltas(&c, mfcc::DEFAULT_DELTA_WINDOW);
    let (header, rows) = common::read_numeric_csv(&out);
    let n = config.n_coeffs;
    assert_eq!(header.len(), 1 + 2 * n);
    assert_eq!(&header[1..=n], &f.names[..]);
    assert_eq!(rows.len(), f.frames(), "frame counts differ");
    let theirs = DMatrix::from_fn(rows.len(), 2 * n, |r, col| rows[r][1 + col]);
    for (r, row) in rows.iter().enumerate() {
        assert_eq!(row[0], f.times_s[r], "frame times differ");
    }
    let worst_c = (&c - theirs.columns(0, n)).abs().max();
    let worst_d = (&d - theirs.columns(n, n)).abs().max();
    (worst_c, worst_d, rows.len())
}

#[test]
fn mfcc_and_deltas_match_numpy_reference() {
    if !numpy_reference("mfcc_and_deltas_match_numpy_reference") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    // 3 s of a speech-like signal taken to 8040 Hz, with 0.2 s of digital
    // silence (floored filter energies) at the start.
    let mut s = audio::resample(&audio::speechlike(3.0, 16_000), 8040).unwrap();
    for v in &mut s.samples[..1608] {
        *v = 0.0;
    }
    let tol = 1e-9;
    let front = FeatureConfig::default();
    let (wc, wd, n) = compare(dir.path(), &s, &front, &MfccConfig::default(), None, &[]);
    eprintln!("defaults: {n} frames, worst |ΔC| {wc:.2e}, worst |Δdelta| {wd:.2e}");
    assert_eq!(n, 180); // k / 60 < 3 s
    assert!(wc < tol && wd < tol, "worst MFCC difference {wc}, delta difference {wd}");

    // Another filterbank, frame length and pre-emphasis.
    let front2 = FeatureConfig { frame_secs: 0.03, pre_emphasis: 0.97, ..FeatureConfig::default() };
    let config2 = MfccConfig { n_filters: 20, n_coeffs: 10, low_hz: 100.0, high_hz: Some(3500.0) };
    let (wc, wd, _) = compare(
        dir.path(),
        &s,
        &front2,
        &config2,
        None,
        &["--frame-secs", "0.03", "--pre-emphasis", "0.97", "--n-filters", "20", "--n-coeffs", "10", "--low", "100", "--high", "3500"],
    );
    eprintln!("20 filters 100-3500 Hz, 30 ms, pre-emphasis: worst |ΔC| {wc:.2e}, worst |Δdelta| {wd:.2e}");
    assert!(wc < tol && wd < tol, "worst MFCC difference {wc}, delta difference {wd}");

    // Frames at given times, including ones hanging over either end.
    let times = [-0.02, 0.0, 0.0123, 0.5, 1.00001, 2.2, 2.99, 3.01];
    let (wc, wd, n) = compare(dir.path(), &s, &front, &MfccConfig::default(), Some(&times), &[]);
    eprintln!("given times: {n} frames, worst |ΔC| {wc:.2e}, worst |Δdelta| {wd:.2e}");
    assert!(wc < tol && wd < tol, "worst MFCC difference {wc}, delta difference {wd}");
}
