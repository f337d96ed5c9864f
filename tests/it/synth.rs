//! The synthetic talking-face corpus: determinism, the FORMAT.md layout and
//! the corpus reader, realistic marker motion, acoustics that carry the
//! articulation (LSPs predict the chin linearly), spectra, bad parameters,
//! and --force.

use crate::common;

use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use talkface::corpus::{Corpus, HoldOut, Role};
use talkface::features::{self, FeatureConfig, FrameTimes};
use talkface::synth::{self, MARKERS, REGIONS, SynthCorpus, SynthError, SynthParams, SynthUtterance};

/// The default corpus, generated once per test run.
fn default_corpus() -> &'static SynthCorpus {
    static C: OnceLock<SynthCorpus> = OnceLock::new();
    C.get_or_init(|| synth::generate(&SynthParams::default()).expect("default corpus"))
}

/// The default corpus written under the test target's tmp folder.
fn default_dir() -> &'static Path {
    static D: OnceLock<PathBuf> = OnceLock::new();
    D.get_or_init(|| {
        let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("synth-default");
        synth::write_corpus(default_corpus(), &dir, true).expect("write default corpus");
        dir
    })
}

fn small(seed: u64) -> SynthParams {
    SynthParams { speakers: 2, sentences: 2, takes: 2, seed, ..SynthParams::default() }
}

/// Every file under `dir` (relative path -> bytes), sorted.
fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push((p.strip_prefix(dir).unwrap().display().to_string(), std::fs::read(&p).unwrap()));
            }
        }
    }
    out.sort();
    out
}

#[test]
fn same_seed_same_bytes_other_seed_differs() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b, c) = (tmp.path().join("a"), tmp.path().join("b"), tmp.path().join("c"));
    synth::write_corpus(&synth::generate(&small(7)).unwrap(), &a, false).unwrap();
    synth::write_corpus(&synth::generate(&small(7)).unwrap(), &b, false).unwrap();
    synth::write_corpus(&synth::generate(&small(8)).unwrap(), &c, false).unwrap();
    let (fa, fb, fc) = (files(&a), files(&b), files(&c));
    // audio, tracks and labels of 8 utterances, SOURCE.md and corpus.toml.
    assert_eq!(fa.len(), 3 * 8 + 2, "{:?}", fa.iter().map(|f| &f.0).collect::<Vec<_>>());
    assert!(fa == fb, "same seed, different bytes");
    assert_eq!(fa.iter().map(|f| &f.0).collect::<Vec<_>>(), fc.iter().map(|f| &f.0).collect::<Vec<_>>());
    for ((name, x), (_, y)) in fa.iter().zip(&fc) {
        if name.ends_with(".wav") || name.ends_with(".csv") || name.ends_with(".TextGrid") {
            assert_ne!(x, y, "{name}: same bytes for seeds 7 and 8");
        }
    }
    // An utterance does not depend on how many others are generated.
    let d = default_dir();
    let small1 = tmp.path().join("d");
    synth::write_corpus(&synth::generate(&small(1)).unwrap(), &small1, false).unwrap();
    for f in ["audio/spk2_s02_t2.wav", "tracks/spk2_s02_t2.csv"] {
        assert!(std::fs::read(small1.join(f)).unwrap() == std::fs::read(d.join(f)).unwrap(), "{f}");
    }
}

#[test]
fn default_corpus_opens_with_the_reader() {
    let dir = default_dir();
    let corpus = Corpus::open(dir).unwrap();
    let p = SynthParams::default();
    assert_eq!(corpus.utterances.len(), p.speakers * p.sentences * p.takes);
    assert_eq!(corpus.speakers().len(), p.speakers);
    assert_eq!(corpus.frame_rate_hz, 60.0);
    assert_eq!(corpus.units, "mm");
    assert!(corpus.description.to_lowercase().contains("synthetic stand-in for real recordings"));
    assert!(!corpus.has_manifest_split());
    let roles = corpus.split(HoldOut::Largest);
    assert_eq!(roles.iter().filter(|r| **r == Role::Test).count(), p.speakers * p.sentences);
    for (u, r) in corpus.utterances.iter().zip(&roles) {
        assert_eq!(*r == Role::Test, u.take == p.takes as u32, "{}", u.id);
    }
    // Regions: the paper's five, with exactly these markers.
    let regions: Vec<(String, Vec<String>)> = corpus.regions.iter().map(|r| (r.name.clone(), r.members.clone())).collect();
    let want: Vec<(String, Vec<String>)> =
        REGIONS.iter().map(|(n, m)| (n.to_string(), m.iter().map(|s| s.to_string()).collect())).collect();
    assert_eq!(regions, want);
    let names = [
        "chin_lower", "chin_upper", "upper_lip_center", "upper_lip_right", "upper_lip_left", "lower_lip_center",
        "lower_lip_right", "lower_lip_left", "lip_corner_right", "lip_corner_left", "cheek_right", "cheek_left",
    ];
    assert_eq!(MARKERS, names);
    let frame = 1.0 / corpus.frame_rate_hz;
    for u in &corpus.utterances {
        let audio = corpus.load_audio(u, 0).unwrap();
        let track = corpus.load_track(u).unwrap();
        assert_eq!(audio.sample_rate_hz, 16_000);
        assert_eq!(track.sources.iter().map(|s| s.name.as_str()).collect::<Vec<_>>(), names, "{}", u.id);
        assert!(track.sources.iter().all(|s| s.is_marker()));
        assert!(track.data.iter().all(|v| v.is_finite()));
        assert_eq!(track.times_s[0], 0.0);
        let span = track.frames() as f64 * frame;
        assert!((span - audio.duration_secs()).abs() <= frame + 1e-9, "{}: track {span} s, audio {} s", u.id, audio.duration_secs());
        assert!(*track.times_s.last().unwrap() < audio.duration_secs());
        // The in-memory corpus is what the files hold.
        let m = default_corpus().utterances.iter().find(|m| m.id == u.id).unwrap();
        assert!(m.audio == audio, "{}", u.id);
        assert_eq!(m.frames(), track.frames());
    }
}

#[test]
fn cli_corpus_full_accepts_it() {
    let dir = default_dir();
    let (code, out, err) = common::run_talkface(&[OsStr::new("corpus"), dir.as_os_str(), OsStr::new("--full")]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("speaker spk1: 32 train, 8 test"), "{out}");
}

fn range(v: &[f64]) -> f64 {
    v.iter().cloned().fold(f64::MIN, f64::max) - v.iter().cloned().fold(f64::MAX, f64::min)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn pearson(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len() as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma) * (x - ma);
        sbb += (y - mb) * (y - mb);
    }
    sab / (saa * sbb).sqrt()
}

fn coord(u: &SynthUtterance, m: &str, axis: usize) -> Vec<f64> {
    u.marker_coordinate(m, axis).unwrap()
}

#[test]
fn marker_motion_has_realistic_magnitude() {
    let c = default_corpus();
    let med = |m: &str, axis: usize| median(c.utterances.iter().map(|u| range(&coord(u, m, axis))).collect());
    let chin = med("chin_lower", 1);
    let chin_z = med("chin_lower", 2);
    let ll = med("lower_lip_center", 1);
    let ul = med("upper_lip_center", 1);
    let ul_z = med("upper_lip_center", 2);
    let corner = med("lip_corner_left", 0);
    let cheek = med("cheek_left", 1).max(med("cheek_left", 0));
    eprintln!(
        "median ranges (mm): chin_lower y {chin:.1} z {chin_z:.1}, lower lip y {ll:.1}, upper lip y {ul:.1} z {ul_z:.1}, corner x {corner:.1}, cheek {cheek:.1}"
    );
    assert!((5.0..=15.0).contains(&chin), "chin {chin}");
    assert!((2.0..=10.0).contains(&chin_z), "chin z {chin_z}");
    assert!((5.0..=18.0).contains(&ll), "lower lip {ll}");
    assert!((1.0..=8.0).contains(&ul), "upper lip {ul}");
    assert!((2.0..=12.0).contains(&ul_z), "upper lip protrusion {ul_z}");
    assert!((3.0..=15.0).contains(&corner), "corner {corner}");
    assert!(cheek < corner && cheek < ll && cheek > 0.5, "cheek {cheek}");
    for u in &c.utterances {
        // The jaw arc: opening moves the chin down and back together.
        let r = pearson(&coord(u, "chin_lower", 1), &coord(u, "chin_lower", 2));
        assert!(r > 0.8, "{}: chin y/z r = {r}", u.id);
        // Left and right mirror each other in x.
        let l = coord(u, "lip_corner_left", 0);
        let rt = coord(u, "lip_corner_right", 0);
        assert!(pearson(&l, &rt.iter().map(|v| -v).collect::<Vec<_>>()) > 0.9, "{}", u.id);
        // Speeds stay below ~300 mm/s (frames are 1/60 s apart; noise included).
        let y = coord(u, "chin_lower", 1);
        let vmax = y.windows(2).map(|w| (w[1] - w[0]).abs() * 60.0).fold(0.0, f64::max);
        assert!(vmax < 300.0, "{}: chin speed {vmax} mm/s", u.id);
    }
    // Neutral positions near the reference face (the silence at the start).
    let u = &c.utterances[0];
    for (m, name) in MARKERS.iter().enumerate() {
        for a in 0..3 {
            let d = coord(u, name, a)[0] - synth::NEUTRAL_MM[m][a];
            assert!(d.abs() < 8.0, "{name} axis {a}: {d} mm from the reference");
        }
    }
}

/// Solves the normal equations (A^T A + tiny ridge) w = A^T y by Gaussian
/// elimination with partial pivoting.
fn least_squares(rows: &[Vec<f64>], y: &[f64]) -> Vec<f64> {
    let d = rows[0].len();
    let mut m = vec![vec![0.0; d + 1]; d];
    for (r, &t) in rows.iter().zip(y) {
        for i in 0..d {
            for j in 0..d {
                m[i][j] += r[i] * r[j];
            }
            m[i][d] += r[i] * t;
        }
    }
    for (i, row) in m.iter_mut().enumerate() {
        row[i] += 1e-9 * (1.0 + row[i]);
    }
    for c in 0..d {
        let p = (c..d).max_by(|&a, &b| m[a][c].abs().total_cmp(&m[b][c].abs())).unwrap();
        m.swap(c, p);
        let pivot = m[c].clone();
        for (r, row) in m.iter_mut().enumerate() {
            if r != c {
                let f = row[c] / pivot[c];
                for (v, p) in row.iter_mut().zip(&pivot).skip(c) {
                    *v -= f * p;
                }
            }
        }
    }
    (0..d).map(|i| m[i][d] / m[i][i]).collect()
}

#[test]
fn lsp_features_predict_the_chin_linearly() {
    let c = default_corpus();
    let config = FeatureConfig::default();
    let mut rs = Vec::new();
    for spk in &c.speakers {
        let (mut train_x, mut train_y) = (Vec::new(), Vec::new());
        let mut test = Vec::new();
        for u in c.utterances.iter().filter(|u| u.speaker == spk.id) {
            let f = features::features_of(&u.audio, &config, &FrameTimes::Given(u.times_s.clone())).unwrap();
            let rows: Vec<Vec<f64>> = (0..f.frames()).map(|i| [f.row(i), &[1.0]].concat()).collect();
            let y = coord(u, "chin_lower", 1);
            if u.take == c.params.takes as u32 {
                test.push((rows, y));
            } else {
                train_x.extend(rows);
                train_y.extend(y);
            }
        }
        let w = least_squares(&train_x, &train_y);
        for (rows, y) in &test {
            let pred: Vec<f64> = rows.iter().map(|r| r.iter().zip(&w).map(|(a, b)| a * b).sum()).collect();
            rs.push(pearson(&pred, y));
        }
    }
    let mean = rs.iter().sum::<f64>() / rs.len() as f64;
    let min = rs.iter().cloned().fold(f64::MAX, f64::min);
    eprintln!("LSP -> chin_lower_y, linear, held-out takes: mean r = {mean:.3}, min {min:.3} over {} utterances", rs.len());
    assert!(mean > 0.5, "mean r = {mean}");
}

/// Frames (indices) of `u` whose phoneme is in `set` and satisfy `ok`.
fn frames_of(u: &SynthUtterance, set: &[&str], ok: impl Fn(usize) -> bool) -> Vec<usize> {
    (0..u.frames()).filter(|&i| set.contains(&u.controls.phoneme[i]) && ok(i)).collect()
}

/// 40 ms of audio centred on frame `i`.
fn window(u: &SynthUtterance, i: usize) -> Option<&[f32]> {
    let fs = u.audio.sample_rate_hz as f64;
    let c = (u.times_s[i] * fs) as usize;
    let h = (0.02 * fs) as usize;
    (c >= h && c + h <= u.audio.samples.len()).then(|| &u.audio.samples[c - h..c + h])
}

/// Power in [lo, hi) Hz of a Hann-windowed block (plain DFT on a coarse grid).
fn band_power(x: &[f32], fs: f64, lo: f64, hi: f64) -> f64 {
    let n = x.len();
    let mut p = 0.0;
    let mut f = lo;
    while f < hi {
        let (mut re, mut im) = (0.0, 0.0);
        for (k, &v) in x.iter().enumerate() {
            let w = 0.5 - 0.5 * (std::f64::consts::TAU * k as f64 / n as f64).cos();
            let ph = std::f64::consts::TAU * f * k as f64 / fs;
            re += w * v as f64 * ph.cos();
            im += w * v as f64 * ph.sin();
        }
        p += re * re + im * im;
        f += 50.0;
    }
    p
}

#[test]
fn spectra_look_like_speech() {
    let c = default_corpus();
    let fs = 16_000.0;
    let vowels = ["aa", "ae", "eh", "iy", "ao", "uw", "ih", "ey", "ay", "ow"];
    let (mut periodic, mut vowel_frames) = (0, 0);
    let (mut s_hf, mut v_hf) = (Vec::new(), Vec::new());
    let (mut closure_db, mut vowel_db, mut nasal_low) = (Vec::new(), Vec::new(), Vec::new());
    for u in c.utterances.iter().step_by(7) {
        let db = |x: &[f32]| 10.0 * (x.iter().map(|v| (*v as f64).powi(2)).sum::<f64>() / x.len() as f64).log10();
        for i in frames_of(u, &vowels, |i| u.controls.voicing[i] > 0.95 && u.controls.oral_gain[i] > 0.6) {
            let Some(x) = window(u, i) else { continue };
            vowel_frames += 1;
            vowel_db.push(db(x));
            // Voiced: the autocorrelation peaks at the pitch period.
            let f0 = u.controls.f0_hz[i];
            let ac = |lag: usize| x.iter().zip(&x[lag..]).map(|(a, b)| (*a as f64) * (*b as f64)).sum::<f64>();
            let r0 = ac(0);
            let lo = (fs / (f0 * 1.5)) as usize;
            let hi = (fs / (f0 * 0.7)) as usize;
            let (best, val) = (lo..hi).map(|l| (l, ac(l))).max_by(|a, b| a.1.total_cmp(&b.1)).unwrap();
            let period = fs / f0;
            if val > 0.3 * r0 && (best as f64 - period).abs() < 0.06 * period {
                periodic += 1;
            }
            v_hf.push(band_power(x, fs, 3500.0, 7500.0) / band_power(x, fs, 100.0, 1500.0));
        }
        for i in frames_of(u, &["s", "sh"], |i| u.controls.frication[i] > 0.7) {
            if let Some(x) = window(u, i) {
                s_hf.push(band_power(x, fs, 2500.0, 7500.0) / band_power(x, fs, 100.0, 1500.0));
            }
        }
        for i in frames_of(u, &["p", "t", "k"], |i| u.controls.oral_gain[i] < 0.01 && u.controls.frication[i] < 0.05) {
            // Only the middle of a closure (the 40 ms window must stay in it).
            if i > 0 && i + 1 < u.frames() && u.controls.oral_gain[i - 1] < 0.01 && u.controls.oral_gain[i + 1] < 0.01 {
                if let Some(x) = window(u, i) {
                    closure_db.push(db(x));
                }
            }
        }
        for i in frames_of(u, &["m", "n"], |i| u.controls.oral_gain[i] < 0.05 && u.controls.nasal[i] > 0.9) {
            if let Some(x) = window(u, i) {
                nasal_low.push(band_power(x, fs, 100.0, 500.0) / band_power(x, fs, 500.0, 4000.0));
            }
        }
    }
    let share = periodic as f64 / vowel_frames as f64;
    eprintln!(
        "vowel frames {vowel_frames}, periodic at F0: {:.0}%; HF/LF: /s,sh/ {:.1}, vowels {:.3}; closures {:.1} dB vs vowels {:.1} dB; nasal LF/HF {:.1} ({} frames)",
        100.0 * share,
        median(s_hf.clone()),
        median(v_hf.clone()),
        median(closure_db.clone()),
        median(vowel_db.clone()),
        median(nasal_low.clone()),
        nasal_low.len()
    );
    assert!(vowel_frames > 200 && share > 0.9, "{periodic} of {vowel_frames}");
    assert!(s_hf.len() > 20 && median(s_hf) > 3.0);
    assert!(median(v_hf) < 0.1);
    assert!(closure_db.len() > 10 && median(closure_db) < median(vowel_db.clone()) - 25.0);
    assert!(nasal_low.len() > 10 && median(nasal_low) > 3.0);
}

#[test]
fn formants_follow_the_articulators() {
    let c = default_corpus();
    let (mut jaw, mut f1, mut front, mut f2, mut round, mut f3) = (vec![], vec![], vec![], vec![], vec![], vec![]);
    for u in c.utterances.iter().filter(|u| u.speaker == "spk1") {
        for i in 0..u.frames() {
            if u.controls.voicing[i] > 0.9 && u.controls.oral_gain[i] > 0.8 {
                let a = &u.controls.articulators[i];
                let f = &u.controls.formants_hz[i];
                jaw.push(a[0]);
                f1.push(f[0]);
                front.push(a[5]);
                f2.push(f[1]);
                round.push(a[1]);
                f3.push(f[2]);
            }
        }
    }
    let (r1, r2, r3) = (pearson(&jaw, &f1), pearson(&front, &f2), pearson(&round, &f3));
    eprintln!("r(jaw, F1) {r1:.2}, r(front, F2) {r2:.2}, r(rounding, F3) {r3:.2}");
    assert!(r1 > 0.6 && r2 > 0.7 && r3 < -0.3);
}

#[test]
fn takes_and_speakers_differ() {
    let c = default_corpus();
    let s1: Vec<&SynthUtterance> = c.utterances.iter().filter(|u| u.speaker == "spk1" && u.sentence == "s01").collect();
    let durs: Vec<f64> = s1.iter().map(|u| u.audio.duration_secs()).collect();
    assert!(range(&durs) > 0.1 * median(durs.clone()), "{durs:?}");
    let rates: Vec<f64> = s1.iter().map(|u| u.style.rate).collect();
    assert!(rates.iter().all(|r| (0.8..=1.25).contains(r)) && range(&rates) > 0.1, "{rates:?}");
    let f0 = |spk: &str| median(c.utterances.iter().filter(|u| u.speaker == spk).map(|u| u.f0_base_hz).collect());
    assert!(f0("spk2") > 1.4 * f0("spk1"));
    // Faces differ: neutral chin height (first frame, silence).
    let chin0 = |spk: &str| coord(c.utterances.iter().find(|u| u.speaker == spk).unwrap(), "chin_lower", 1)[0];
    assert!((chin0("spk1") - chin0("spk2")).abs() > 3.0);
}

#[test]
fn bad_params_are_errors() {
    let d = SynthParams::default;
    let cases = [
        (SynthParams { speakers: 0, ..d() }, "speakers"),
        (SynthParams { speakers: 17, ..d() }, "speakers"),
        (SynthParams { sentences: 0, ..d() }, "sentences"),
        (SynthParams { sentences: synth::SENTENCES.len() + 1, ..d() }, "sentences"),
        (SynthParams { takes: 0, ..d() }, "takes"),
        (SynthParams { takes: 21, ..d() }, "takes"),
        (SynthParams { sample_rate_hz: 8000, ..d() }, "sample rate"),
        (SynthParams { frame_rate_hz: 0.0, ..d() }, "frame rate"),
        (SynthParams { frame_rate_hz: f64::NAN, ..d() }, "frame rate"),
        (SynthParams { snr_db: f64::INFINITY, ..d() }, "SNR"),
        (SynthParams { marker_noise_mm: -1.0, ..d() }, "marker noise"),
        (SynthParams { head_motion_deg: 90.0, ..d() }, "head motion"),
    ];
    for (p, what) in cases {
        let e = p.validate().unwrap_err();
        assert!(matches!(e, SynthError::Params(_)) && e.to_string().contains(what), "{e}");
        assert!(synth::generate(&p).is_err());
    }
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("x");
    let (code, _, err) =
        common::run_talkface(&[OsStr::new("synth"), OsStr::new("--out"), out.as_os_str(), OsStr::new("--speakers"), OsStr::new("0")]);
    assert_eq!(code, 2);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains("speakers"), "{err}");
    assert!(!out.exists());
}

#[test]
fn existing_output_needs_force() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("c");
    std::fs::create_dir(&dir).unwrap();
    // An empty folder is fine.
    let corpus = synth::generate(&SynthParams { speakers: 1, sentences: 1, takes: 2, ..SynthParams::default() }).unwrap();
    synth::write_corpus(&corpus, &dir, false).unwrap();
    Corpus::open(&dir).unwrap();
    // Now it is not empty.
    let e = synth::write_corpus(&corpus, &dir, false).unwrap_err();
    assert!(matches!(e, SynthError::NotEmpty { .. }) && e.to_string().contains("--force"), "{e}");
    std::fs::write(dir.join("keep.txt"), "mine").unwrap();
    synth::write_corpus(&corpus, &dir, true).unwrap();
    assert_eq!(std::fs::read_to_string(dir.join("keep.txt")).unwrap(), "mine");
    Corpus::open(&dir).unwrap();
    // A file in the way.
    let file = tmp.path().join("f");
    std::fs::write(&file, "x").unwrap();
    assert!(matches!(synth::write_corpus(&corpus, &file, true), Err(SynthError::NotADir { .. })));

    // The CLI: refused (exit 2, one line), then --force.
    let args = |force: bool| {
        let mut a = vec![
            OsStr::new("synth"),
            OsStr::new("--out"),
            dir.as_os_str(),
            OsStr::new("--speakers"),
            OsStr::new("1"),
            OsStr::new("--sentences"),
            OsStr::new("1"),
            OsStr::new("--takes"),
            OsStr::new("2"),
        ];
        if force {
            a.push(OsStr::new("--force"));
        }
        a
    };
    let (code, _, err) = common::run_talkface(&args(false));
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--force") && err.trim().lines().count() == 1, "{err}");
    let (code, out, err) = common::run_talkface(&args(true));
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("synthetic"), "{out}");
    // Same arguments as the library call above: the same bytes.
    let wav = std::fs::read(dir.join("audio/spk1_s01_t2.wav")).unwrap();
    assert!(wav == SynthCorpus::wav_bytes(&corpus.utterances[1]).unwrap());
}

/// Not a check: writes per-frame controls of a few utterances as CSV for
/// plotting (`TALKFACE_SYNTH_DUMP=dir cargo test --release --test synth -- --ignored dump`).
#[test]
#[ignore]
fn dump() {
    let Some(out) = std::env::var_os("TALKFACE_SYNTH_DUMP") else { return };
    let out = PathBuf::from(out);
    std::fs::create_dir_all(&out).unwrap();
    let c = default_corpus();
    for u in &c.utterances {
        let mut t = String::from("time_s,phoneme,f0_hz,voicing,frication,aspiration,oral_gain,nasal,f1,f2,f3,f4,f5");
        for a in synth::ARTICULATORS {
            t.push(',');
            t.push_str(a);
        }
        t.push('\n');
        let k = &u.controls;
        for i in 0..u.frames() {
            let f = k.formants_hz[i];
            t.push_str(&format!(
                "{},{},{:.1},{:.3},{:.3},{:.3},{:.3},{:.3},{:.0},{:.0},{:.0},{:.0},{:.0}",
                u.times_s[i], k.phoneme[i], k.f0_hz[i], k.voicing[i], k.frication[i], k.aspiration[i], k.oral_gain[i], k.nasal[i], f[0], f[1], f[2], f[3], f[4]
            ));
            for a in k.articulators[i] {
                t.push_str(&format!(",{a:.3}"));
            }
            t.push('\n');
        }
        std::fs::write(out.join(format!("{}.csv", u.id)), t).unwrap();
    }
    synth::write_corpus(c, &out.join("corpus"), true).unwrap();
}
