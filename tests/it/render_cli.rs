//! `talkface render` end to end: a model and audio and measured tracks of
//! the synthetic corpus drawn side by side, one frame and a whole sequence;
//! and its bad inputs.
#![cfg(feature = "viewer")]

use crate::common;

use std::ffi::OsStr;
use std::path::{Path, PathBuf};

fn setup(dir: &Path) -> (PathBuf, PathBuf) {
    common::synth_corpus_and_model(dir, "m.tfmodel")
}

fn run(args: &[&OsStr]) -> (i32, String, String) {
    common::run_talkface(args)
}

#[test]
fn renders_frames_and_sequences() {
    if !common::gpu_available(4) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let (c, m) = setup(dir.path());
    let id = "spk1_s01_t3";
    let wav = c.join(format!("audio/{id}.wav"));
    let csv = c.join(format!("tracks/{id}.csv"));
    let png = dir.path().join("one.png");
    let (code, out, err) = run(&[
        "render".as_ref(), "--model".as_ref(), m.as_os_str(), "--audio".as_ref(), wav.as_os_str(),
        "--tracks".as_ref(), csv.as_os_str(), "--frame".as_ref(), "20".as_ref(), "--size".as_ref(), "480x200".as_ref(),
        "--out".as_ref(), png.as_os_str(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("measured | neural | linear"), "{out}");
    let img = talkface::image::Image::read_png(&png).unwrap();
    assert_eq!((img.width, img.height), (480, 200));
    // Three faces: skin-coloured pixels in each third.
    for third in 0..3 {
        let skin = (0..200u32)
            .flat_map(|y| (third * 160..third * 160 + 160).map(move |x| (x, y)))
            .filter(|&(x, y)| {
                let p = &img.rgba[((y * 480 + x) * 4) as usize..][..3];
                p[0] > p[2] + 20 && p[0] > 120
            })
            .count();
        assert!(skin > 2000, "pane {third} has {skin} skin pixels");
    }
    // A whole utterance as a 60 fps sequence, overlaid.
    let seq = dir.path().join("seq");
    let (code, out, err) = run(&[
        "render".as_ref(), "--model".as_ref(), m.as_os_str(), "--audio".as_ref(), wav.as_os_str(), "--all".as_ref(),
        "--layout".as_ref(), "overlay".as_ref(), "--size".as_ref(), "64x64".as_ref(), "--out".as_ref(), seq.as_os_str(),
    ]);
    assert_eq!(code, 0, "{err}");
    let n = std::fs::read_dir(&seq).unwrap().count();
    let secs = hound::WavReader::open(&wav).unwrap().duration() as f64 / 16_000.0;
    assert!((n as f64 - secs * 60.0).abs() <= 2.0, "{n} frames for {secs} s: {out}");
    assert!(seq.join("frame_00000.png").is_file() && seq.join(format!("frame_{:05}.png", n - 1)).is_file());
}

#[test]
fn bad_render_inputs() {
    if !common::gpu_available(4) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let (c, m) = setup(dir.path());
    let wav = c.join("audio/spk1_s01_t1.wav");
    let out = dir.path().join("x.png");
    // Tracks that lack the model's markers.
    let csv = dir.path().join("other.csv");
    std::fs::write(&csv, "time_s,UL_x,UL_y,UL_z\n0,1,2,3\n0.1,1,2,3\n").unwrap();
    let (code, _, err) = run(&["render".as_ref(), "--model".as_ref(), m.as_os_str(), "--tracks".as_ref(), csv.as_os_str(), "--out".as_ref(), out.as_os_str()]);
    assert_eq!(code, 2);
    assert!(err.contains("other.csv") && err.contains("`chin_lower_x`"), "{err}");
    assert!(!out.exists());
    // NaN markers: drawn at their last good position, and said so.
    let text = std::fs::read_to_string(c.join("tracks/spk1_s01_t1.csv")).unwrap();
    let holed: String = text
        .lines()
        .enumerate()
        .map(|(i, l)| if (5..15).contains(&i) { let mut f: Vec<&str> = l.split(',').collect(); f[1] = "nan"; f[2] = ""; f.join(",") } else { l.to_string() })
        .collect::<Vec<_>>()
        .join("\n");
    let holes = dir.path().join("holes.csv");
    std::fs::write(&holes, holed + "\n").unwrap();
    let (code, _, err) = run(&[
        "render".as_ref(), "--model".as_ref(), m.as_os_str(), "--audio".as_ref(), wav.as_os_str(), "--tracks".as_ref(), holes.as_os_str(),
        "--time".as_ref(), "0.15".as_ref(), "--size".as_ref(), "64x64".as_ref(), "--out".as_ref(), out.as_os_str(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("missing (NaN)"), "{err}");
    // A broken mesh file.
    let bad = dir.path().join("bad.glb");
    std::fs::write(&bad, b"glTF\x02\0\0\0").unwrap();
    let (code, _, err) = run(&["render".as_ref(), "--mesh".as_ref(), bad.as_os_str(), "--model".as_ref(), m.as_os_str(), "--audio".as_ref(), wav.as_os_str(), "--out".as_ref(), out.as_os_str()]);
    assert_eq!(code, 2);
    assert!(err.contains("bad.glb"), "{err}");
    // Audio without a model; nothing at all.
    let (code, _, err) = run(&["render".as_ref(), "--audio".as_ref(), wav.as_os_str(), "--out".as_ref(), out.as_os_str()]);
    assert_eq!(code, 2, "{err}");
    let (code, _, _) = run(&["render".as_ref(), "--size".as_ref(), "1x1".as_ref(), "--tracks".as_ref(), holes.as_os_str(), "--out".as_ref(), out.as_os_str()]);
    assert_eq!(code, 2);
}

/// Runs talkface with no adapter at all (Vulkan only, and no Vulkan driver).
fn run_without_adapter(args: &[&OsStr]) -> (i32, String, String) {
    let out = common::talkface()
        .args(args)
        .env("WGPU_BACKEND", "vulkan")
        .env("VK_ICD_FILENAMES", "/nonexistent")
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .output()
        .expect("run talkface");
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned())
}

/// The stderr of a command that found no adapter: one line that says what
/// to install, no panic.
fn assert_no_adapter_line(what: &str, code: i32, err: &str) {
    assert_eq!(code, 2, "{what}: exit status {code}: {err}");
    assert!(!err.contains("panicked"), "{what}: {err}");
    let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "{what}: not one line: {err}");
    assert!(lines[0].starts_with("talkface: error: ") && lines[0].contains("no GPU adapter"), "{what}: {err}");
    assert!(lines[0].contains("mesa-vulkan-drivers") && lines[0].contains("WGPU_BACKEND=vulkan"), "{what}: says nothing of what to install: {err}");
}

#[test]
fn no_adapter_is_one_line_and_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let (c, m) = setup(dir.path());
    let id = "spk1_s01_t3";
    let wav = c.join(format!("audio/{id}.wav"));
    let png = dir.path().join("x.png");
    let cases: Vec<(&str, Vec<&OsStr>)> = vec![
        ("render", vec!["render".as_ref(), "--model".as_ref(), m.as_os_str(), "--audio".as_ref(), wav.as_os_str(), "--out".as_ref(), png.as_os_str()]),
        (
            "figure",
            vec!["figure".as_ref(), "--corpus".as_ref(), c.as_os_str(), "--utterance".as_ref(), id.as_ref(), "--model".as_ref(), m.as_os_str(), "--out".as_ref(), png.as_os_str()],
        ),
        ("gpu", vec!["gpu".as_ref()]),
    ];
    for (what, args) in cases {
        let (code, _, err) = run_without_adapter(&args);
        assert_no_adapter_line(what, code, &err);
        assert!(!png.exists(), "{what} wrote an image without an adapter");
    }
    // The demo writes what needs no GPU (models, Table 3, estimates) first.
    let demo = dir.path().join("demo");
    let (code, out, err) = run_without_adapter(&["demo".as_ref(), "--dir".as_ref(), demo.as_os_str()]);
    assert_no_adapter_line("demo", code, &err);
    assert!(out.contains("Table 3 and the estimates"), "{out}");
    for f in ["headless/table3.txt", "headless/table3.json", "models/spk1.tfmodel"] {
        assert!(demo.join(f).is_file(), "demo without an adapter did not write {f}");
    }
    let estimates = std::fs::read_dir(demo.join("headless")).unwrap().filter(|e| e.as_ref().unwrap().path().extension().is_some_and(|x| x == "csv")).count();
    assert!(estimates >= 2, "demo wrote {estimates} estimate CSVs");
}
