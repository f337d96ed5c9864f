//! The front end does not depend on the input's sample rate (issue 13,
//! item 6): one sound at 16, 22.05, 32, 44.1, 48 and 96 kHz gives the same
//! LSPs at the 8040 Hz analysis rate, to a stated tolerance.
//!
//! Two sounds, each 3 s with 0.1 s raised-cosine fades (so that the cut at
//! either end adds nothing that differs between rates):
//! - a voiced one synthesised here analytically at each rate: harmonics of a
//!   wandering F0 under four moving formant resonances, with syllable-rate
//!   amplitude modulation, every component below 3.65 kHz (inside the
//!   resampler's 3799 Hz passband), so the six inputs are samples of one
//!   continuous signal;
//! - a noisy one from tests/reference/rate_invariance_ref.py: a 96 kHz
//!   master with broadband noise bursts and harmonics up to 12 kHz, taken to
//!   the other rates by scipy's resample_poly, so the inputs agree below
//!   8 kHz up to resample_poly's own aliases: with its default Kaiser window
//!   (β = 5) as the users did, and with β = 12, which aliases far less and
//!   so shows what the front end itself adds (skipped without python3,
//!   numpy and scipy unless TALKFACE_REQUIRE_REFERENCE=1).
//!
//! For each LSP index, the spread is max − min over the six rates of that
//! frame's LSP, on loud frames (RMS of the 96 kHz input over the 50 ms frame
//! above −25 dB re full scale); its median and maximum over those frames are
//! printed and the maximum is checked. Measured with the resampler of
//! src/audio/mod.rs (rubato's, before it, gave 0.09–0.15 rad median in LSPs
//! 8–10 of the voiced sound and up to 0.39 rad in the noisy one):
//!
//! | sound | medians (10 LSPs) | largest max | tolerance |
//! |---|---|---|---|
//! | voiced | 5e-8 – 1.8e-7 rad | 1.4e-6 rad | 1e-5 rad |
//! | noisy, resample_poly β = 5 | 3.0e-5 – 2.7e-4 rad | 5.1e-4 rad | 2e-3 rad |
//! | noisy, resample_poly β = 12 | 6e-8 – 8.7e-7 rad | 3.8e-6 rad | 2e-5 rad |

use crate::common;

use std::f64::consts::PI;

use talkface::audio::{self, Signal};
use talkface::features::{self, FeatureConfig, FrameTimes};

const RATES: [u32; 6] = [16_000, 22_050, 32_000, 44_100, 48_000, 96_000];
const SECS: f64 = 3.0;
const LOUD_DB: f64 = -25.0;

/// Largest spread (rad) allowed on any loud frame and index, voiced sound
/// (1.4e-6 measured).
const VOICED_TOL: f64 = 1e-5;
/// The same for the noisy sound, by resample_poly's β: its default (5.1e-4
/// measured, mostly resample_poly's aliases) and β = 12 (3.8e-6 measured).
const NOISY_TOL: [(f64, f64); 2] = [(5.0, 2e-3), (12.0, 2e-5)];

/// 0.1 s raised-cosine fade in and out.
fn fade(t: f64) -> f64 {
    let ramp = |u: f64| if u >= 0.1 { 1.0 } else { 0.5 - 0.5 * (PI * u.max(0.0) / 0.1).cos() };
    ramp(t) * ramp(SECS - t)
}

/// The voiced sound at time t (s). F0(t) = 118 + 22 sin(2π 0.9 t) Hz; the
/// phase of harmonic k is k ∫F0; harmonic k's amplitude is the formant
/// envelope at its instantaneous frequency f = k F0(t), tapered by a raised
/// cosine from 3.3 to 3.65 kHz, so nothing reaches 3.65 kHz (the slow
/// modulations widen the lines by a few Hz only).
fn voiced(t: f64) -> f64 {
    let f0 = 118.0 + 22.0 * (2.0 * PI * 0.9 * t).sin();
    let phase = 2.0 * PI * (118.0 * t - 22.0 / (2.0 * PI * 0.9) * ((2.0 * PI * 0.9 * t).cos() - 1.0));
    let formants = [
        (600.0 + 220.0 * (2.0 * PI * 1.3 * t).sin(), 80.0),
        (1500.0 + 450.0 * (2.0 * PI * 0.9 * t + 1.0).sin(), 110.0),
        (2500.0 + 280.0 * (2.0 * PI * 0.5 * t + 2.0).sin(), 160.0),
        (3300.0 + 100.0 * (2.0 * PI * 0.3 * t).sin(), 220.0),
    ];
    let mut x = 0.0;
    for k in 1.. {
        let f = k as f64 * f0;
        if f >= 3650.0 {
            break;
        }
        let taper = if f <= 3300.0 { 1.0 } else { 0.5 + 0.5 * (PI * (f - 3300.0) / 350.0).cos() };
        let env: f64 = formants.iter().map(|&(fc, bw)| 1.0 / (1.0 + ((f - fc) / bw).powi(2))).sum::<f64>() * 800.0 / (800.0 + f);
        x += taper * env * (k as f64 * phase + 0.37 * (k * k) as f64).sin();
    }
    let am = 0.55 + 0.45 * (2.0 * PI * 3.0 * t).sin();
    0.12 * am * fade(t) * x
}

fn synthesise(rate: u32) -> Signal {
    let n = (SECS * rate as f64).round() as usize;
    Signal::new((0..n).map(|i| voiced(i as f64 / rate as f64) as f32).collect(), rate)
}

/// RMS (dB re full scale) of `s` over each frame, on the analysis's
/// framing convention at the input's rate.
fn frame_db(s: &Signal, config: &FeatureConfig, times: &[f64]) -> Vec<f64> {
    let fs = s.sample_rate_hz as f64;
    let len = (config.frame_secs * fs).round() as i64;
    times
        .iter()
        .map(|&t| {
            let start = (t * fs).round() as i64 - len / 2;
            let sum: f64 =
                (start..start + len).filter_map(|i| s.samples.get(usize::try_from(i).ok()?)).map(|&v| (v as f64).powi(2)).sum();
            10.0 * (sum / len as f64).max(1e-20).log10()
        })
        .collect()
}

/// Per LSP index: (median, max) over loud frames of the spread across the
/// inputs. Prints the table; returns the overall max.
fn spread(name: &str, inputs: &[Signal]) -> f64 {
    let config = FeatureConfig::default();
    let feats: Vec<_> =
        inputs.iter().map(|s| features::features_of(s, &config, &FrameTimes::Fixed).expect("features")).collect();
    for f in &feats[1..] {
        assert_eq!(f.times_s, feats[0].times_s, "frame times differ between rates");
    }
    let master = inputs.iter().max_by_key(|s| s.sample_rate_hz).unwrap();
    let db = frame_db(master, &config, &feats[0].times_s);
    let loud: Vec<usize> = (0..feats[0].frames()).filter(|&k| db[k] > LOUD_DB).collect();
    assert!(loud.len() > 60, "{name}: only {} loud frames", loud.len());
    let rates: Vec<String> = inputs.iter().map(|s| format!("{}", s.sample_rate_hz)).collect();
    eprintln!("{name}: LSP spread (rad, max - min over {} Hz) on {} loud frames of {}:", rates.join("/"), loud.len(), db.len());
    eprintln!("{name}:   index   median      max");
    let mut worst: f64 = 0.0;
    for (i, col) in feats[0].names.iter().enumerate() {
        let mut s: Vec<f64> = loud
            .iter()
            .map(|&k| {
                let v = feats.iter().map(|f| f.row(k)[i]);
                v.clone().fold(f64::NEG_INFINITY, f64::max) - v.fold(f64::INFINITY, f64::min)
            })
            .collect();
        s.sort_by(f64::total_cmp);
        let (median, max) = (s[s.len() / 2], s[s.len() - 1]);
        eprintln!("{name}: {col:>7} {median:8.2e} {max:8.2e}");
        worst = worst.max(max);
    }
    // Which input strays: the largest difference from the highest rate's LSPs.
    for (s, f) in inputs.iter().zip(&feats) {
        let d = loud
            .iter()
            .flat_map(|&k| f.row(k).iter().zip(feats[feats.len() - 1].row(k)).map(|(a, b)| (a - b).abs()))
            .fold(0.0, f64::max);
        eprintln!("{name}: {} Hz: up to {d:.2e} rad from {} Hz", s.sample_rate_hz, master.sample_rate_hz);
    }
    worst
}

#[test]
fn voiced_sound_gives_the_same_lsps_at_six_input_rates() {
    let inputs: Vec<Signal> = RATES.iter().map(|&r| synthesise(r)).collect();
    let worst = spread("voiced", &inputs);
    assert!(worst < VOICED_TOL, "voiced: LSPs differ by up to {worst:.2e} rad between input rates (tolerance {VOICED_TOL})");
}

#[test]
fn noisy_sound_gives_the_same_lsps_at_six_input_rates() {
    if !common::python_reference("noisy_sound_gives_the_same_lsps_at_six_input_rates") {
        return;
    }
    for (beta, tol) in NOISY_TOL {
        let dir = tempfile::tempdir().unwrap();
        let status = std::process::Command::new("python3")
            .arg(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/reference/rate_invariance_ref.py"))
            .arg(dir.path())
            .arg(format!("{beta}"))
            .status()
            .unwrap();
        assert!(status.success());
        let inputs: Vec<Signal> =
            RATES.iter().map(|r| audio::read_wav(&dir.path().join(format!("noisy_{r}.wav")), 0).unwrap()).collect();
        for (s, &r) in inputs.iter().zip(&RATES) {
            assert_eq!(s.sample_rate_hz, r);
            assert_eq!(s.samples.len(), (SECS * r as f64) as usize);
        }
        let name = format!("noisy (resample_poly beta {beta})");
        let worst = spread(&name, &inputs);
        assert!(worst < tol, "{name}: LSPs differ by up to {worst:.2e} rad between input rates (tolerance {tol})");
    }
}
