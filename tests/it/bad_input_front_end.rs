//! Bad input to the front end and the corpus reader: every case is a
//! one-line error that names the file and the problem, with exit status 2.

use crate::common;

use std::ffi::OsStr;
use std::path::{Path, PathBuf};

fn pcm16(samples: usize) -> Vec<u8> {
    (0..samples).flat_map(|i| (((i as f64 * 0.1).sin() * 10000.0) as i16).to_le_bytes()).collect()
}

/// Runs `features` on `wav` (plus `extra` args) and checks the failure.
fn expect_features_error(wav: &Path, extra: &[&str], names: &Path, words: &[&str]) {
    let out = wav.with_extension("csv");
    let mut args: Vec<&OsStr> = vec![OsStr::new("features"), wav.as_os_str(), OsStr::new("--out"), out.as_os_str()];
    args.extend(extra.iter().map(OsStr::new));
    let (code, stdout, stderr) = common::run_talkface(&args);
    assert_eq!(code, 2, "{wav:?}: {stdout} {stderr}");
    let lines: Vec<&str> = stderr.lines().collect();
    assert_eq!(lines.len(), 1, "not one line: {stderr}");
    assert!(lines[0].contains(&names.display().to_string()), "does not name {names:?}: {stderr}");
    for w in words {
        assert!(lines[0].contains(w), "`{w}` missing from: {stderr}");
    }
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(!out.exists(), "an output was written for a failed run");
}

fn file(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

#[test]
fn bad_wav_files() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let p = file(d, "empty.wav", &common::wav_bytes(1, 1, 16000, 16, &[], None));
    expect_features_error(&p, &[], &p, &["no audio samples"]);
    let p = file(d, "short.wav", &common::wav_bytes(1, 1, 16000, 16, &pcm16(100), None));
    expect_features_error(&p, &[], &p, &["100 samples", "800"]);
    let p = file(d, "nan.wav", &common::wav_bytes(3, 1, 16000, 32, &common::f32_data(&[0.1, f32::NAN, 0.2]), None));
    expect_features_error(&p, &[], &p, &["sample 1", "NaN", "finite"]);
    let p = file(d, "inf.wav", &common::wav_bytes(3, 1, 16000, 32, &common::f32_data(&[0.1, 0.0, f32::INFINITY]), None));
    expect_features_error(&p, &[], &p, &["sample 2", "inf"]);
    let p = file(d, "zero_rate.wav", &common::wav_bytes(1, 1, 0, 16, &pcm16(2000), None));
    expect_features_error(&p, &[], &p, &["sample rate"]);
    let p = file(d, "mono.wav", &common::wav_bytes(1, 1, 16000, 16, &pcm16(2000), None));
    expect_features_error(&p, &["--channel", "1"], &p, &["channel 1", "1 channel"]);
    let mut bytes = common::wav_bytes(1, 1, 16000, 16, &pcm16(2000), None);
    bytes.truncate(44 + 1000);
    let p = file(d, "truncated.wav", &bytes);
    expect_features_error(&p, &[], &p, &["truncated", "2000", "500"]);
    let p = file(d, "text.wav", b"this is not a wav file at all");
    expect_features_error(&p, &[], &p, &["not a readable WAV"]);
    let p = d.join("missing.wav");
    expect_features_error(&p, &[], &p, &["cannot open"]);
}

#[test]
fn bad_times_csv() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let wav = file(d, "ok.wav", &common::wav_bytes(1, 1, 16000, 16, &pcm16(4000), None));
    let csv = file(d, "fields.csv", b"time_s,a_x,a_y,a_z\n0,1,2,3\n0.01,1,2\n");
    expect_features_error(&wav, &["--times", csv.to_str().unwrap()], &csv, &["line 3", "3 fields", "4"]);
    let csv = file(d, "order.csv", b"time_s,a\n0,1\n0.02,1\n0.01,1\n");
    expect_features_error(&wav, &["--times", csv.to_str().unwrap()], &csv, &["line 4", "does not increase"]);
    let csv = file(d, "number.csv", b"time_s,a\n0,1\n0.02,abc\n");
    expect_features_error(&wav, &["--times", csv.to_str().unwrap()], &csv, &["line 3", "not a number"]);
}

fn expect_corpus_error(dir: &Path, names: &Path, words: &[&str]) {
    let (code, stdout, stderr) = common::run_talkface(&[OsStr::new("corpus"), dir.as_os_str()]);
    assert_eq!(code, 2, "{stdout} {stderr}");
    let lines: Vec<&str> = stderr.lines().collect();
    assert_eq!(lines.len(), 1, "not one line: {stderr}");
    assert!(lines[0].contains(&names.display().to_string()), "does not name {names:?}: {stderr}");
    for w in words {
        assert!(lines[0].contains(w), "`{w}` missing from: {stderr}");
    }
}

/// A small valid corpus to break in one place at a time.
fn corpus(dir: &Path, manifest: &str) -> PathBuf {
    std::fs::create_dir_all(dir.join("audio")).unwrap();
    std::fs::create_dir_all(dir.join("tracks")).unwrap();
    for id in ["a1", "a2"] {
        std::fs::write(dir.join("audio").join(format!("{id}.wav")), common::wav_bytes(1, 1, 16000, 16, &pcm16(4000), None)).unwrap();
        std::fs::write(dir.join("tracks").join(format!("{id}.csv")), "time_s,UL_x,UL_y,UL_z,jaw\n0,1,2,3,0.5\n0.01,1,2,3,0.6\n").unwrap();
    }
    let p = dir.join("corpus.toml");
    std::fs::write(&p, manifest).unwrap();
    p
}

const GOOD: &str = r#"name = "t"
frame_rate_hz = 100.0
units = "mm"
[regions]
upper_lip = ["UL"]
chin = ["jaw"]
[[utterance]]
id = "a1"
speaker = "S"
sentence = "s1"
take = 1
[[utterance]]
id = "a2"
speaker = "S"
sentence = "s1"
take = 2
"#;

#[test]
fn bad_manifests() {
    let root = tempfile::tempdir().unwrap();
    let case = |name: &str, manifest: &str| {
        let d = root.path().join(name);
        let p = corpus(&d, manifest);
        (d, p)
    };
    let (d, _) = case("good", GOOD);
    let (code, out, err) = common::run_talkface(&[OsStr::new("corpus"), d.as_os_str()]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("speaker S: 1 train, 1 test"), "{out}");

    let (d, p) = case("syntax", &GOOD.replace("take = 2", "take = = 2"));
    expect_corpus_error(&d, &p, &["line 16"]);
    let (d, p) = case("dup", &GOOD.replace("id = \"a2\"", "id = \"a1\""));
    expect_corpus_error(&d, &p, &["line 13", "duplicate id `a1`", "line 8"]);
    let (d, p) = case("region", &GOOD.replace("chin = [\"jaw\"]", "chin = [\"JAW\"]"));
    expect_corpus_error(&d, &p, &["line 6", "`JAW`", "no track"]);
    let (d, p) = case("missing", &GOOD.replace("id = \"a2\"", "id = \"a3\""));
    expect_corpus_error(&d, &p, &["line 13", "missing audio", "a3.wav"]);
    let (d, p) = case("rate", &GOOD.replace("frame_rate_hz = 100.0", "frame_rate_hz = -5.0"));
    expect_corpus_error(&d, &p, &["line 2", "frame_rate_hz"]);
    let (d, p) = case("take", &GOOD.replace("take = 2", "take = 0"));
    expect_corpus_error(&d, &p, &["line 16", "take = 0"]);
    let (d, p) = case("split_mix", &GOOD.replace("take = 2\n", "take = 2\nsplit = \"test\"\n"));
    expect_corpus_error(&d, &p, &["`split` is given on 1 of 2"]);
    let (d, p) = case("split_value", &GOOD.replace("take = 1\n", "take = 1\nsplit = \"dev\"\n").replace("take = 2\n", "take = 2\nsplit = \"test\"\n"));
    expect_corpus_error(&d, &p, &["line 12", "\"dev\""]);
    let (d, p) = case("escape", &GOOD.replace("id = \"a2\"", "id = \"../a2\""));
    expect_corpus_error(&d, &p, &["line 13", "plain file name"]);
    let (d, p) = case("no_name", &GOOD.replace("name = \"t\"\n", ""));
    expect_corpus_error(&d, &p, &["name"]);
}
