//! The bad-input matrix: malformed and hostile files for every loader (WAV,
//! corpus manifest, track CSV, C3D, model JSON, glTF/GLB, OBJ, landmarks
//! TOML). Each case checks the library's error variant and that its message
//! names the file, then runs the command line on the same file: exit status
//! 2, one line on stderr naming the file, no panic. Every file is written
//! here, into a temporary folder.

use crate::common;

use std::ffi::OsStr;
use std::fmt::{Debug, Display};
use std::path::{Path, PathBuf};

use talkface::audio::{self, AudioError};
use talkface::corpus::{self, Corpus, CorpusError};
use talkface::mesh::io::landmarks::Landmarks;
use talkface::mesh::io::{gltf, obj};
use talkface::mesh::{self, MeshError};
use talkface::model::{FaceModel, ModelError};

const PNG: &[u8] = b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR\0\0\0\x01\0\0\0\x01\x08\x06\0\0\0\x1f\x15\xc4\x89\0\0\0\rIDATx\x9cc\xf8\xff\xff?\0\x05\xfe\x02\xfe\xa7\x35\x81\x84\0\0\0\0IEND\xaeB`\x82";

/// Checks one case: the library error `e` is the expected variant
/// (`variant_ok`) and names `file`; then `talkface args` exits with 2 and one
/// stderr line that names `file`, without a panic. Returns that line.
fn check<E: Display + Debug>(case: &str, e: E, variant_ok: bool, file: &Path, args: &[&OsStr]) -> String {
    assert!(variant_ok, "{case}: wrong error variant: {e:?}");
    let shown = file.display().to_string();
    assert!(e.to_string().contains(&shown), "{case}: the message does not name {shown}: {e}");
    let (code, stdout, stderr) = common::run_talkface(args);
    assert!(!stderr.contains("panicked"), "{case}: the CLI panicked: {stderr}");
    assert_eq!(code, 2, "{case}: exit status {code}, stdout {stdout:?}, stderr {stderr:?}");
    let lines: Vec<&str> = stderr.lines().collect();
    assert_eq!(lines.len(), 1, "{case}: not one line on stderr: {stderr:?}");
    assert!(lines[0].contains(&shown), "{case}: stderr does not name {shown}: {stderr}");
    let parts: Vec<&str> = lines[0].split(": ").collect();
    assert!(parts.windows(2).all(|w| w[0] != w[1]), "{case}: a cause is printed twice: {stderr}");
    // Shown with --nocapture, to read the messages over.
    eprintln!("{case:<24} {}", lines[0].replace(&shown, "FILE"));
    lines[0].to_string()
}

fn os<'a>(args: &'a [&'a str]) -> Vec<&'a OsStr> {
    args.iter().map(OsStr::new).collect()
}

fn write(dir: &Path, name: &str, bytes: impl AsRef<[u8]>) -> PathBuf {
    let p = dir.join(name);
    if let Some(parent) = p.parent() {
        std::fs::create_dir_all(parent).unwrap();
    }
    std::fs::write(&p, bytes).unwrap();
    p
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// `text` with `byte` inserted after the first `after`.
fn with_byte(text: &str, after: &str, byte: u8) -> Vec<u8> {
    let at = text.find(after).unwrap_or_else(|| panic!("`{after}` not in the text")) + after.len();
    let mut v = text.as_bytes().to_vec();
    v.insert(at, byte);
    v
}

// ------------------------------------------------------------------ WAV

fn pcm16(samples: usize) -> Vec<u8> {
    (0..samples).flat_map(|i| (((i as f64 * 0.05).sin() * 12000.0) as i16).to_le_bytes()).collect()
}

/// A good 0.25 s 16 kHz WAV for commands that need audio beside the bad file.
fn good_wav(dir: &Path) -> PathBuf {
    write(dir, "good.wav", common::wav_bytes(1, 1, 16000, 16, &pcm16(4000), None))
}

fn wav_case(dir: &Path, name: &str, bytes: &[u8], variant: fn(&AudioError) -> bool) -> String {
    let p = write(dir, name, bytes);
    let e = audio::read_wav(&p, 0).unwrap_err();
    let out = dir.join(format!("{name}.csv"));
    let line = check(name, &e, variant(&e), &p, &os(&["features", s(&p), "--out", s(&out)]));
    assert!(!out.exists(), "{name}: an output was written");
    line
}

#[test]
fn wav_files() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let good = common::wav_bytes(1, 1, 16000, 16, &pcm16(2000), None);

    // Truncated: the header declares 2000 frames, the file holds 500.
    let l = wav_case(d, "truncated.wav", &good[..44 + 1000], |e| {
        matches!(e, AudioError::Truncated { declared: 2000, read: 500, .. })
    });
    assert!(l.contains("truncated"), "{l}");
    // Truncated inside the header.
    wav_case(d, "truncated_header.wav", &good[..30], |e| matches!(e, AudioError::Format { .. }));
    // Wrong file type: a PNG image.
    wav_case(d, "image.wav", PNG, |e| matches!(e, AudioError::Format { .. }));
    // A header declaring 4 GB of data over 1000 samples.
    wav_case(d, "huge_declared.wav", &common::wav_bytes(1, 1, 16000, 16, &pcm16(1000), Some(0xFFFF_FFFE)), |e| {
        matches!(e, AudioError::Truncated { declared: 0x7FFF_FFFF, read: 1000, .. })
    });
    // NaN and Inf float samples.
    let l = wav_case(d, "nan.wav", &common::wav_bytes(3, 1, 16000, 32, &common::f32_data(&[0.0, 0.5, f32::NAN, 0.1]), None), |e| {
        matches!(e, AudioError::NonFinite { index: 2, value, .. } if value.is_nan())
    });
    assert!(l.contains("sample 2"), "{l}");
    wav_case(d, "inf.wav", &common::wav_bytes(3, 1, 16000, 32, &common::f32_data(&[0.0, f32::NEG_INFINITY]), None), |e| {
        matches!(e, AudioError::NonFinite { index: 1, value, .. } if *value == f32::NEG_INFINITY)
    });
    // A sample rate of 0 Hz.
    wav_case(d, "rate0.wav", &common::wav_bytes(1, 1, 0, 16, &pcm16(2000), None), |e| matches!(e, AudioError::ZeroRate { .. }));
    // 40-bit integer PCM (5-byte containers) and 16-bit float: no such
    // decoders. (12 bits in 16-bit containers read: see wav_variants.rs.)
    let pcm40: Vec<u8> = (0..2000 * 5).map(|i| (i % 251) as u8).collect();
    let l = wav_case(d, "pcm40.wav", &common::wav_bytes(1, 1, 16000, 40, &pcm40, None), |e| {
        matches!(e, AudioError::Unsupported { bits: 40, kind: "integer", .. })
    });
    assert!(l.contains("40-bit integer"), "{l}");
    wav_case(d, "float16.wav", &common::wav_bytes(3, 1, 16000, 16, &pcm16(2000), None), |e| {
        matches!(e, AudioError::Unsupported { bits: 16, kind: "float", .. })
    });
    // A data chunk with no samples at all.
    wav_case(d, "empty.wav", &common::wav_bytes(1, 1, 16000, 16, &[], None), |e| matches!(e, AudioError::Empty { .. }));
    // An empty file.
    wav_case(d, "zero_bytes.wav", b"", |e| matches!(e, AudioError::Format { .. }));
}

// ------------------------------------------------------------------ corpus manifest

const MANIFEST: &str = r#"name = "bad-inputs"
frame_rate_hz = 100.0
units = "mm"
[regions]
upper_lip = ["UL"]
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

const TRACK: &str = "time_s,UL_x,UL_y,UL_z\n0,1,2,3\n0.01,1.5,2,3\n0.02,2,2,3\n";

/// A corpus folder with good audio and tracks for a1 and a2 and `manifest`.
fn corpus_dir(root: &Path, name: &str, manifest: &[u8]) -> (PathBuf, PathBuf) {
    let d = root.join(name);
    for id in ["a1", "a2"] {
        write(&d, &format!("audio/{id}.wav"), common::wav_bytes(1, 1, 16000, 16, &pcm16(800), None));
        write(&d, &format!("tracks/{id}.csv"), TRACK);
    }
    let m = write(&d, "corpus.toml", manifest);
    (d, m)
}

fn manifest_case(root: &Path, name: &str, manifest: &[u8], variant: fn(&CorpusError) -> bool) -> String {
    let (d, m) = corpus_dir(root, name, manifest);
    let e = Corpus::open(&d).unwrap_err();
    check(name, &e, variant(&e), &m, &os(&["corpus", s(&d)]))
}

#[test]
fn corpus_manifests() {
    let root = tempfile::tempdir().unwrap();
    let r = root.path();
    let (good, _) = corpus_dir(r, "good", MANIFEST.as_bytes());
    Corpus::open(&good).unwrap();

    // An id that climbs out of the corpus folder, to files that do exist there.
    write(r, "outside.wav", common::wav_bytes(1, 1, 16000, 16, &pcm16(800), None));
    write(r, "outside.csv", TRACK);
    let l = manifest_case(r, "escape", MANIFEST.replace("\"a2\"", "\"../../outside\"").as_bytes(), |e| {
        matches!(e, CorpusError::Manifest { line: 12, .. })
    });
    assert!(l.contains("plain file name"), "{l}");
    manifest_case(r, "escape_dotdot", MANIFEST.replace("\"a2\"", "\"..\"").as_bytes(), |e| {
        matches!(e, CorpusError::Manifest { line: 12, .. })
    });
    manifest_case(r, "absolute", MANIFEST.replace("\"a2\"", "\"/etc/passwd\"").as_bytes(), |e| {
        matches!(e, CorpusError::Manifest { line: 12, .. })
    });
    // Zero, negative and NaN frame rates.
    for (name, rate) in [("rate_zero", "0.0"), ("rate_negative", "-100"), ("rate_nan", "nan"), ("rate_inf", "inf")] {
        let l = manifest_case(r, name, MANIFEST.replace("100.0", rate).as_bytes(), |e| {
            matches!(e, CorpusError::Manifest { line: 2, .. })
        });
        assert!(l.contains("frame_rate_hz"), "{l}");
    }
    // Not UTF-8 (Latin-1 "é" in the name).
    let mut latin1 = MANIFEST.as_bytes().to_vec();
    latin1.splice(12..12, [0xE9]);
    let l = manifest_case(r, "latin1", &latin1, |e| matches!(e, CorpusError::Toml { .. }));
    assert!(l.contains("line 1: not UTF-8"), "{l}");
    // Truncated in the middle of a string.
    manifest_case(r, "truncated", &MANIFEST.as_bytes()[..MANIFEST.find("\"s1\"").unwrap() + 2], |e| {
        matches!(e, CorpusError::Toml { .. })
    });
    // Wrong file type: JSON.
    manifest_case(r, "json", br#"{"name": "x", "frame_rate_hz": 100}"#, |e| matches!(e, CorpusError::Toml { .. }));
    // A take number past u32.
    manifest_case(r, "huge_take", MANIFEST.replace("take = 2", "take = 99999999999").as_bytes(), |e| {
        matches!(e, CorpusError::Manifest { line: 15, .. })
    });
}

// ------------------------------------------------------------------ track CSV

fn csv_case(dir: &Path, wav: &Path, name: &str, bytes: &[u8], variant: fn(&CorpusError) -> bool) -> String {
    let p = write(dir, name, bytes);
    let e = corpus::tracks::read_csv(&p).unwrap_err();
    let out = dir.join(format!("{name}.out.csv"));
    check(name, &e, variant(&e), &p, &os(&["features", s(wav), "--times", s(&p), "--out", s(&out)]))
}

#[test]
fn track_csvs() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let wav = good_wav(d);

    // Not UTF-8: a Latin-1 column name, and a Latin-1 byte in a value.
    csv_case(d, &wav, "latin1_header.csv", b"time_s,l\xe8vre_x,l\xe8vre_y,l\xe8vre_z\n0,1,2,3\n", |e| {
        matches!(e, CorpusError::Csv { line: 1, .. })
    });
    csv_case(d, &wav, "latin1_value.csv", b"time_s,a\n0,1\n0.01,\xb5\n", |e| matches!(e, CorpusError::Csv { line: 3, .. }));
    // NaN and Inf: NaN is a missing value, but not as a time; Inf is never a value.
    let l = csv_case(d, &wav, "inf_cell.csv", b"time_s,a\n0,1\n0.01,inf\n", |e| matches!(e, CorpusError::Csv { line: 3, .. }));
    assert!(l.contains("inf"), "{l}");
    csv_case(d, &wav, "neg_inf_cell.csv", b"time_s,a\n0,1\n0.01,-1e999\n", |e| matches!(e, CorpusError::Csv { line: 3, .. }));
    csv_case(d, &wav, "nan_time.csv", b"time_s,a\n0,1\nNaN,2\n", |e| matches!(e, CorpusError::Csv { line: 3, .. }));
    // Truncated in the middle of a row.
    csv_case(d, &wav, "truncated.csv", &TRACK.as_bytes()[..TRACK.len() - 4], |e| {
        matches!(e, CorpusError::Csv { line: 4, .. })
    });
    // Wrong file type: a PNG image.
    csv_case(d, &wav, "image.csv", PNG, |e| matches!(e, CorpusError::Csv { line: 1, .. }));
    // A header and no frames.
    csv_case(d, &wav, "no_frames.csv", b"time_s,a_x,a_y,a_z\n", |e| matches!(e, CorpusError::Csv { line: 1, .. }));
}

// ------------------------------------------------------------------ C3D

/// A one-marker float C3D by the specification (Intel order), 4 frames at 100 Hz.
fn c3d_bytes(frames: u16, rate: f32) -> Vec<u8> {
    // Records: name length, group id (negative for a group), name, offset to
    // the next record, then a parameter's type, dimensions and data (a
    // group has only a description), then a description length.
    let record = |id: i8, name: &str, body: &[u8]| {
        let mut v = vec![name.len() as u8, id as u8];
        v.extend_from_slice(name.as_bytes());
        v.extend_from_slice(&(2 + body.len() as i16 + 1).to_le_bytes());
        v.extend_from_slice(body);
        v.push(0);
        v
    };
    let param = |name: &str, kind: i8, dims: &[u8], data: &[u8]| {
        let body = [&[kind as u8, dims.len() as u8], dims, data].concat();
        record(1, name, &body)
    };
    let mut params = vec![1u8, 0x50, 1, 84];
    params.extend(record(-1, "POINT", &[]));
    params.extend(param("USED", 2, &[], &1i16.to_le_bytes()));
    params.extend(param("RATE", 4, &[], &rate.to_le_bytes()));
    params.extend(param("LABELS", -1, &[4, 1], b"UL  "));
    params.extend(param("UNITS", -1, &[2], b"mm"));
    params.resize(512, 0);
    let mut h = vec![0u8; 512];
    h[0] = 2;
    h[1] = 0x50;
    for (w, v) in [(1usize, 1u16), (3, 1), (4, frames), (8, 3)] {
        h[2 * w..2 * w + 2].copy_from_slice(&v.to_le_bytes());
    }
    h[12..16].copy_from_slice(&(-1.0f32).to_le_bytes());
    h[20..24].copy_from_slice(&rate.to_le_bytes());
    let mut data = Vec::new();
    for f in 0..4 {
        for v in [1.0f32, 2.0, f as f32, 0.0] {
            data.extend_from_slice(&v.to_le_bytes());
        }
    }
    data.resize(512, 0);
    [h, params, data].concat()
}

fn c3d_case(root: &Path, name: &str, bytes: &[u8], variant: fn(&CorpusError) -> bool) -> String {
    let (d, _) = corpus_dir(root, name, MANIFEST.as_bytes());
    std::fs::remove_file(d.join("tracks/a2.csv")).unwrap();
    let p = write(&d, "tracks/a2.c3d", bytes);
    let e = corpus::c3d::read_c3d(&p).unwrap_err();
    check(name, &e, variant(&e), &p, &os(&["corpus", s(&d)]))
}

#[test]
fn c3d_files() {
    let root = tempfile::tempdir().unwrap();
    let r = root.path();
    let (t, _) = corpus::c3d::read_c3d_bytes(&c3d_bytes(4, 100.0), Path::new("ok.c3d")).unwrap();
    assert_eq!(t.frames(), 4);

    // An absurd frame count: the header says 65535 frames, the file holds 4.
    let l = c3d_case(r, "absurd_frames", &c3d_bytes(65535, 100.0), |e| matches!(e, CorpusError::C3d { .. }));
    assert!(l.contains("65535 frames"), "{l}");
    // Truncated inside the header, and inside the data.
    c3d_case(r, "truncated_header", &c3d_bytes(4, 100.0)[..300], |e| matches!(e, CorpusError::C3d { .. }));
    c3d_case(r, "truncated_params", &c3d_bytes(4, 100.0)[..520], |e| matches!(e, CorpusError::C3d { .. }));
    // Wrong file type: a PNG image (padded to a C3D's minimal size).
    let mut png = PNG.to_vec();
    png.resize(2048, 0);
    // (Its second byte, `P`, is the C3D key 0x50: the parameter block it names is past the end.)
    let l = c3d_case(r, "image", &png, |e| matches!(e, CorpusError::C3d { .. }));
    assert!(l.contains("past the end of the file"), "{l}");
    let l = c3d_case(r, "text", b"time_s,UL_x,UL_y,UL_z\n0,1,2,3\n", |e| matches!(e, CorpusError::C3d { .. }));
    assert!(l.contains("not a C3D file"), "{l}");
    // Zero, negative and NaN frame rates.
    for (name, rate) in [("rate_zero", 0.0f32), ("rate_negative", -100.0), ("rate_nan", f32::NAN)] {
        let l = c3d_case(r, name, &c3d_bytes(4, rate), |e| matches!(e, CorpusError::C3d { .. }));
        assert!(l.contains("frame rate"), "{l}");
    }
}

// ------------------------------------------------------------------ model JSON

/// A small model trained by the project on a tiny synthetic corpus (CLI),
/// with that corpus.
fn trained_model(dir: &Path) -> (PathBuf, PathBuf) {
    let corpus = dir.join("synth");
    let model = dir.join("good.tfmodel");
    for args in [
        vec!["synth", "--out", s(&corpus), "--speakers", "1", "--sentences", "2", "--takes", "2"],
        vec!["train", "--corpus", s(&corpus), "--out", s(&model), "--epochs", "2", "--hidden", "2", "--components", "2"],
    ] {
        let (code, _, err) = common::run_talkface(&os(&args));
        assert_eq!(code, 0, "{args:?}: {err}");
    }
    (model, corpus)
}

fn model_case(dir: &Path, wav: &Path, name: &str, bytes: &[u8], want: &str) -> String {
    let p = write(dir, name, bytes);
    let e = FaceModel::load(&p).unwrap_err();
    let out = dir.join(format!("{name}.csv"));
    let l = check(name, &e, matches!(e, ModelError::File { .. }), &p, &os(&["predict", "--model", s(&p), "--audio", s(wav), "--out", s(&out)]));
    assert!(e.to_string().contains(want), "{name}: `{want}` not in: {e}");
    l
}

#[test]
fn model_files() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let wav = good_wav(d);
    let (good, corpus) = trained_model(d);
    let text = std::fs::read_to_string(&good).unwrap();
    FaceModel::load(&good).unwrap();
    let json: serde_json::Value = serde_json::from_str(&text).unwrap();
    let with = |pointer: &str, v: serde_json::Value| {
        let mut j = json.clone();
        *j.pointer_mut(pointer).unwrap_or_else(|| panic!("{pointer}")) = v;
        serde_json::to_string(&j).unwrap()
    };
    let weight = "/linear/weights/0";

    // NaN and Inf weights: JSON has no NaN, so a writer gives NaN, null or an overflowing number.
    model_case(d, &wav, "nan_literal.tfmodel", text.replacen(&json.pointer(weight).unwrap().to_string(), "NaN", 1).as_bytes(), "invalid JSON");
    model_case(d, &wav, "null_weight.tfmodel", with(weight, serde_json::Value::Null).as_bytes(), "malformed model");
    model_case(d, &wav, "inf_weight.tfmodel", text.replacen(&json.pointer(weight).unwrap().to_string(), "1e999", 1).as_bytes(), "invalid JSON");
    // Truncated.
    model_case(d, &wav, "truncated.tfmodel", &text.as_bytes()[..text.len() / 2], "invalid JSON");
    // Wrong file type: a WAV file.
    model_case(d, &wav, "audio.tfmodel", &std::fs::read(&wav).unwrap(), "not a talkface model");
    // Not UTF-8.
    model_case(d, &wav, "latin1.tfmodel", &with_byte(&text, "\"speaker\": \"", 0xE9), "invalid JSON");
    // Shapes that do not match: a missing PCA component, an absurd hidden size.
    let mut short = json.clone();
    short.pointer_mut("/pca/components").unwrap().as_array_mut().unwrap().pop();
    model_case(d, &wav, "short_pca.tfmodel", serde_json::to_string(&short).unwrap().as_bytes(), "inconsistent model");
    model_case(d, &wav, "huge_hidden.tfmodel", with("/neural/hidden", serde_json::json!(usize::MAX / 2)).as_bytes(), "inconsistent model");
    // Another format and another version.
    model_case(d, &wav, "other_format.tfmodel", with("/format", "gltf".into()).as_bytes(), "format `gltf`");
    model_case(d, &wav, "version.tfmodel", with("/version", 99.into()).as_bytes(), "version 99");

    // `eval --model` reports a bad model the same way.
    let p = d.join("truncated.tfmodel");
    let (code, _, err) = common::run_talkface(&os(&["eval", "--corpus", s(&corpus), "--model", s(&p)]));
    assert_eq!(code, 2, "{err}");
    assert!(err.lines().count() == 1 && err.contains(s(&p)) && !err.contains("panicked"), "{err}");
}

/// Found by review and confirmed with the `model` fuzz target built with
/// overflow checks (`cargo fuzz run -O -a`): an absurd `neural.hidden`
/// overflowed `hidden × inputs` in the shape check (a panic wherever
/// overflow checks are on, as in `cargo test` without `--release`).
#[test]
fn model_hidden_size_overflow() {
    let dir = tempfile::tempdir().unwrap();
    let (good, _) = trained_model(dir.path());
    let mut json: serde_json::Value = serde_json::from_slice(&std::fs::read(&good).unwrap()).unwrap();
    for hidden in [usize::MAX, usize::MAX / 2, 1 << 63, (1 << 62) + 1] {
        json["neural"]["hidden"] = hidden.into();
        let e = FaceModel::from_json(&serde_json::to_vec(&json).unwrap(), Path::new("big.tfmodel")).unwrap_err();
        assert!(matches!(e, ModelError::File { .. }), "{e:?}");
        assert!(e.to_string().starts_with("big.tfmodel: inconsistent model"), "{e}");
    }
}

// ------------------------------------------------------------------ glTF / GLB

/// A GLB of one quad with one morph target, from the project's exporter.
fn good_glb() -> Vec<u8> {
    let positions_m = vec![[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.1, 0.1, 0.0], [0.0, 0.1, 0.0]];
    let prim = mesh::Primitive {
        name: "skin".into(),
        normals: vec![[0.0, 0.0, 1.0]; 4],
        indices: vec![0, 1, 2, 0, 2, 3],
        targets: vec![mesh::MorphTarget { position_deltas_m: vec![[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.02, 0.0], [0.0, 0.02, 0.0]], normal_deltas: None }],
        positions_m,
        ..Default::default()
    };
    let m = mesh::CpuMesh {
        name: "quad".into(),
        primitives: vec![prim],
        target_names: vec!["jawOpen".into()],
        default_weights: vec![0.0],
        ..Default::default()
    };
    gltf::to_glb(&m, &gltf::ExportOptions::default()).unwrap()
}

/// Splits a GLB into (JSON, BIN).
fn glb_parts(glb: &[u8]) -> (serde_json::Value, Vec<u8>) {
    let jlen = u32::from_le_bytes(glb[12..16].try_into().unwrap()) as usize;
    let json = serde_json::from_slice(&glb[20..20 + jlen]).unwrap();
    let blen = u32::from_le_bytes(glb[20 + jlen..24 + jlen].try_into().unwrap()) as usize;
    (json, glb[28 + jlen..28 + jlen + blen].to_vec())
}

fn glb_from(json: &serde_json::Value, bin: &[u8]) -> Vec<u8> {
    let mut j = serde_json::to_vec(json).unwrap();
    j.resize(j.len().div_ceil(4) * 4, b' ');
    let mut b = bin.to_vec();
    b.resize(b.len().div_ceil(4) * 4, 0);
    let mut out = b"glTF".to_vec();
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(12 + 8 + j.len() as u32 + 8 + b.len() as u32).to_le_bytes());
    out.extend_from_slice(&(j.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend(j);
    out.extend_from_slice(&(b.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend(b);
    out
}

fn gltf_case(dir: &Path, name: &str, bytes: &[u8], want: &str) -> String {
    let p = write(dir, name, bytes);
    let e = gltf::load(&p).unwrap_err();
    let l = check(name, &e, matches!(e, MeshError::Gltf { .. }), &p, &os(&["mesh", "info", s(&p)]));
    assert!(l.contains(want), "{name}: `{want}` not in: {l}");
    l
}

#[test]
fn gltf_files() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let glb = good_glb();
    gltf::from_bytes(&glb, None, Path::new("good.glb"), &gltf::ImportLimits::default()).unwrap();
    let (json, bin) = glb_parts(&glb);

    // A GLB whose JSON chunk claims 2 GB.
    let mut huge = glb.clone();
    huge[12..16].copy_from_slice(&0x7FFF_FFF0u32.to_le_bytes());
    gltf_case(d, "huge_chunk.glb", &huge, "past the end of the file");
    // A GLB header claiming 4 GB in all.
    let mut huge_total = glb.clone();
    huge_total[8..12].copy_from_slice(&u32::MAX.to_le_bytes());
    gltf_case(d, "huge_total.glb", &huge_total, "GLB header says");
    // Truncated (the header still gives the full length).
    gltf_case(d, "truncated.glb", &glb[..glb.len() / 2], "GLB header says");
    // Wrong file type: a PNG image.
    gltf_case(d, "image.glb", PNG, "invalid glTF JSON");
    // An accessor that declares 4 billion vertices.
    let mut j = json.clone();
    j["accessors"][0]["count"] = 4_000_000_000u64.into();
    gltf_case(d, "huge_count.glb", &glb_from(&j, &bin), "over the limit");
    // 100,000 morph targets, all the same accessor.
    let mut j = json.clone();
    let t = j["meshes"][0]["primitives"][0]["targets"][0].clone();
    j["meshes"][0]["primitives"][0]["targets"] = serde_json::Value::Array(vec![t; 100_000]);
    gltf_case(d, "many_targets.glb", &glb_from(&j, &bin), "morph target");
    // NaN and Inf positions.
    let pos = &json["accessors"][json["meshes"][0]["primitives"][0]["attributes"]["POSITION"].as_u64().unwrap() as usize];
    let view = &json["bufferViews"][pos["bufferView"].as_u64().unwrap() as usize];
    let pos_at = (view["byteOffset"].as_u64().unwrap_or(0) + pos["byteOffset"].as_u64().unwrap_or(0)) as usize;
    let mut b = bin.clone();
    b[pos_at + 4..pos_at + 8].copy_from_slice(&f32::NAN.to_le_bytes());
    gltf_case(d, "nan_position.glb", &glb_from(&json, &b), "not finite");
    let mut b = bin.clone();
    b[pos_at..pos_at + 4].copy_from_slice(&f32::INFINITY.to_le_bytes());
    gltf_case(d, "inf_position.glb", &glb_from(&json, &b), "not finite");
    // Not UTF-8 JSON.
    let mut text = serde_json::to_vec(&json).unwrap();
    let at = text.windows(6).position(|w| w == b"\"quad\"").unwrap();
    text[at + 1] = 0xE9;
    gltf_case(d, "latin1.gltf", &text, "not UTF-8");
    // A buffer the file does not hold.
    let mut j = json.clone();
    j["buffers"][0]["byteLength"] = 1_000_000_000u64.into();
    gltf_case(d, "short_buffer.glb", &glb_from(&j, &bin), "byteLength");
}

// ------------------------------------------------------------------ OBJ

fn obj_case(dir: &Path, name: &str, text: &[u8], variant: fn(&MeshError) -> bool) -> String {
    let p = write(dir, name, text);
    let e = obj::import_obj(&p, &[], obj::Units::M).unwrap_err();
    let out = dir.join(format!("{name}.glb"));
    let l = check(name, &e, variant(&e), &p, &os(&["mesh", "import", "--obj", s(&p), "--out", s(&out)]));
    assert!(!out.exists(), "{name}: an output was written");
    l
}

#[test]
fn obj_files() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let quad = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n";
    obj::parse_obj(quad, Path::new("quad.obj")).unwrap();

    obj_case(d, "nan.obj", quad.replace("v 1 0 0", "v nan 0 0").as_bytes(), |e| matches!(e, MeshError::Obj { line: 2, .. }));
    obj_case(d, "inf.obj", quad.replace("v 1 1 0", "v 1 inf 0").as_bytes(), |e| matches!(e, MeshError::Obj { line: 3, .. }));
    obj_case(d, "index.obj", format!("{quad}f 1 2 99\n").as_bytes(), |e| matches!(e, MeshError::Obj { line: 6, .. }));
    obj_case(d, "huge_index.obj", format!("{quad}f 1 2 99999999999999999999\n").as_bytes(), |e| {
        matches!(e, MeshError::Obj { line: 6, .. })
    });
    // Truncated in the middle of a vertex line.
    obj_case(d, "truncated.obj", &quad.as_bytes()[..12], |e| matches!(e, MeshError::Obj { line: 2, .. }));
    // Wrong file type: a PNG image (no faces in it).
    obj_case(d, "image.obj", PNG, |e| matches!(e, MeshError::ObjFile { .. }));
    // A Latin-1 byte inside a number.
    obj_case(d, "latin1.obj", b"v 0 0 0\nv 1\xb50 0\n", |e| matches!(e, MeshError::Obj { line: 2, .. }));
}

// ------------------------------------------------------------------ landmarks TOML

const LANDMARKS: &str = "[meta]\nunits = \"m\"\n\n[[marker]]\nname = \"chin\"\nregion = \"chin\"\nvertex = 0\nposition = [0.0, 0.0, 0.0]\n";

fn landmarks_case(dir: &Path, name: &str, text: &[u8], want: &str) -> String {
    let case = dir.join(name);
    let glb = write(&case, "face.glb", good_glb());
    let p = write(&case, "face.landmarks.toml", text);
    let e = Landmarks::load(&p).unwrap_err();
    // `rig` reads the mesh and the landmarks beside it before the corpus.
    let corpus = case.join("no-corpus");
    let l = check(name, &e, matches!(e, MeshError::Landmarks { .. }), &p, &os(&["rig", "--corpus", s(&corpus), "--mesh", s(&glb)]));
    assert!(l.contains(want), "{name}: `{want}` not in: {l}");
    l
}

#[test]
fn landmarks_files() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    Landmarks::parse(LANDMARKS, Path::new("ok.toml")).unwrap();

    landmarks_case(d, "latin1", &with_byte(LANDMARKS, "name = \"c", 0xE9), "line 5: not UTF-8");
    landmarks_case(d, "nan", LANDMARKS.replace("[0.0, 0.0, 0.0]", "[nan, 0.0, 0.0]").as_bytes(), "finite");
    landmarks_case(d, "inf", LANDMARKS.replace("[0.0, 0.0, 0.0]", "[0.0, -inf, 0.0]").as_bytes(), "finite");
    landmarks_case(d, "truncated", &LANDMARKS.as_bytes()[..LANDMARKS.len() - 10], "line 8");
    landmarks_case(d, "units", LANDMARKS.replace("\"m\"", "\"furlong\"").as_bytes(), "furlong");
    landmarks_case(d, "image", PNG, "line 1");
    landmarks_case(d, "negative_vertex", LANDMARKS.replace("vertex = 0", "vertex = -1").as_bytes(), "line 7");
}

/// A file that is not there: each loader's I/O variant, the file named, the
/// operating system's reason given once (an error that both shows its cause
/// and returns it as `source()` prints it twice through `{:#}`).
#[test]
fn missing_files() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let wav = good_wav(d);
    let gone = |name: &str| d.join(name);
    let out = d.join("out.csv");
    let reason = std::io::Error::from_raw_os_error(2).to_string();
    let mut lines = Vec::new();

    let p = gone("missing.wav");
    let e = audio::read_wav(&p, 0).unwrap_err();
    lines.push(check("missing.wav", &e, matches!(e, AudioError::Open { .. }), &p, &os(&["features", s(&p), "--out", s(&out)])));

    let p = gone("missing.csv");
    let e = corpus::tracks::read_csv(&p).unwrap_err();
    lines.push(check("missing.csv", &e, matches!(e, CorpusError::Io { .. }), &p, &os(&["features", s(&wav), "--times", s(&p), "--out", s(&out)])));

    let p = gone("missing.tfmodel");
    let e = FaceModel::load(&p).unwrap_err();
    lines.push(check("missing.tfmodel", &e, matches!(e, ModelError::Io { .. }), &p, &os(&["predict", "--model", s(&p), "--audio", s(&wav), "--out", s(&out)])));

    let p = gone("missing.glb");
    let e = gltf::load(&p).unwrap_err();
    lines.push(check("missing.glb", &e, matches!(e, MeshError::Io { .. }), &p, &os(&["mesh", "info", s(&p)])));

    let empty = d.join("empty_corpus");
    std::fs::create_dir(&empty).unwrap();
    let p = empty.join("corpus.toml");
    let e = Corpus::open(&empty).unwrap_err();
    lines.push(check("missing corpus.toml", &e, matches!(e, CorpusError::Io { .. }), &p, &os(&["corpus", s(&empty)])));

    for l in lines {
        assert_eq!(l.matches(&reason).count(), 1, "the reason `{reason}` is not there exactly once: {l}");
    }
}

/// Issue 17: an external buffer URI that leaves the glTF's own folder (`..`,
/// percent-encoded `..`, an absolute path, a symlink out of it) is refused
/// with one line naming the file and the URI; the same data under the folder imports.
#[test]
fn gltf_uri_outside_folder() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (json, bin) = glb_parts(&good_glb());
    let secret = write(d, "secret.bin", &bin);
    let inner = d.join("inner");
    let with_uri = |name: &str, uri: &str| {
        let mut j = json.clone();
        j["buffers"][0]["uri"] = uri.into();
        write(&inner, name, serde_json::to_vec(&j).unwrap())
    };
    write(&inner, "inside.bin", &bin);
    std::fs::create_dir_all(inner.join("sub")).unwrap();
    gltf::load(&with_uri("inside.gltf", "inside.bin")).unwrap();
    gltf::load(&with_uri("dot_dot_inside.gltf", "./sub/../inside.bin")).unwrap();
    #[cfg(unix)]
    std::os::unix::fs::symlink(&secret, inner.join("link.bin")).unwrap();
    let mut cases = vec![
        ("dot_dot.gltf", "../secret.bin"),
        ("percent.gltf", "%2E%2E/secret.bin"),
        ("etc_passwd.gltf", "../../../../../../../../etc/passwd"),
        ("deep.gltf", "a/../../secret.bin"),
    ];
    if cfg!(unix) {
        cases.push(("symlink.gltf", "link.bin"));
    }
    for (name, uri) in cases {
        let p = with_uri(name, uri);
        let e = gltf::load(&p).unwrap_err();
        let l = check(name, &e, matches!(e, MeshError::Gltf { .. }), &p, &os(&["mesh", "info", s(&p)]));
        assert!(l.contains(&format!("uri `{uri}` resolves outside the glTF file's folder")), "{name}: {l}");
        let out = d.join(format!("{name}.glb"));
        let (code, _, stderr) = common::run_talkface(&os(&["mesh", "import", "--gltf", s(&p), "--out", s(&out)]));
        assert_eq!(code, 2, "{name}: mesh import: {stderr}");
        assert!(stderr.trim().lines().count() == 1 && stderr.contains(s(&p)) && stderr.contains(uri), "{name}: {stderr}");
        assert!(!out.exists(), "{name}: mesh import wrote {}", out.display());
        let png = d.join(format!("{name}.png"));
        let (code, _, stderr) = common::run_talkface(&os(&["render", "--mesh", s(&p), "--out", s(&png)]));
        assert_eq!(code, 2, "{name}: render: {stderr}");
        assert!(stderr.trim().lines().count() == 1 && stderr.contains(s(&p)) && stderr.contains(uri), "{name}: {stderr}");
    }
    let p = with_uri("absolute.gltf", s(&secret));
    let e = gltf::load(&p).unwrap_err().to_string();
    assert!(e.contains(s(&p)) && e.contains("is not a relative file path"), "{e}");
}
