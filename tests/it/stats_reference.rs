//! The paired statistics (src/stats.rs) against scipy on fixed data: the
//! Wilcoxon signed-rank p in each of its regimes (exact, exact with ties by
//! permutation, normal approximation) and the bootstrap interval.

use crate::common;

use talkface::rng::SplitMix64;
use talkface::eval::stats;

/// Fixed cases: (a, b) pairs of per-take r values.
fn cases() -> Vec<(Vec<f64>, Vec<f64>)> {
    let mut rng = SplitMix64::new(42);
    let mut out = Vec::new();
    // Exact, no ties: 5, 8 and 20 takes.
    for n in [5usize, 8, 20] {
        let b: Vec<f64> = (0..n).map(|_| 0.5 + 0.2 * rng.uniform_pm1()).collect();
        let a: Vec<f64> = b.iter().map(|v| v + 0.03 + 0.05 * rng.uniform_pm1()).collect();
        out.push((a, b));
    }
    // Ties and a zero difference (the permutation regime).
    out.push((vec![0.6, 0.7, 0.5, 0.8, 0.55, 0.9], vec![0.5, 0.6, 0.55, 0.6, 0.55, 0.6]));
    // Normal approximation: 60 takes, then 30 with ties (rounded).
    let b: Vec<f64> = (0..60).map(|_| 0.4 + 0.2 * rng.uniform_pm1()).collect();
    let a: Vec<f64> = b.iter().map(|v| v + 0.01 + 0.05 * rng.uniform_pm1()).collect();
    out.push((a, b));
    let b: Vec<f64> = (0..30).map(|_| ((0.4 + 0.2 * rng.uniform_pm1()) * 50.0).round() / 50.0).collect();
    let a: Vec<f64> = b.iter().map(|v| ((v + 0.02 * rng.uniform_pm1()) * 50.0).round() / 50.0).collect();
    out.push((a, b));
    out
}

#[test]
fn paired_statistics_match_scipy() {
    if !common::python_reference("paired_statistics_match_scipy") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let cases = cases();
    let json: Vec<serde_json::Value> = cases.iter().map(|(a, b)| serde_json::json!({"a": a, "b": b})).collect();
    let path = dir.path().join("cases.json");
    std::fs::write(&path, serde_json::to_string(&json).unwrap()).unwrap();
    let script = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/reference/stats_ref.py");
    let out = std::process::Command::new("python3").arg(&script).arg(&path).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let want: Vec<serde_json::Value> = serde_json::from_slice(&out.stdout).unwrap();
    for (i, ((a, b), w)) in cases.iter().zip(&want).enumerate() {
        let got = stats::paired(a, b).unwrap();
        let p = w["p"].as_f64().unwrap();
        eprintln!("case {i} (n {}): p {:.6} (scipy {p:.6}), ci [{:.4}, {:.4}] (scipy [{:.4}, {:.4}])", got.n, got.wilcoxon_p, got.ci95[0], got.ci95[1], w["ci95"][0], w["ci95"][1]);
        assert!((got.wilcoxon_p - p).abs() <= 1e-9 * p.max(1e-12), "case {i}: p {} vs scipy {p}", got.wilcoxon_p);
        assert!((got.mean_diff - w["mean_diff"].as_f64().unwrap()).abs() < 1e-12);
        // Two bootstraps with other random streams: the ends agree within
        // Monte Carlo error (10,000 resamples: well under a tenth of the width).
        let (lo, hi) = (w["ci95"][0].as_f64().unwrap(), w["ci95"][1].as_f64().unwrap());
        let tol = 0.1 * (hi - lo) + 1e-12;
        assert!((got.ci95[0] - lo).abs() < tol && (got.ci95[1] - hi).abs() < tol, "case {i}: {:?} vs [{lo}, {hi}]", got.ci95);
    }
}
