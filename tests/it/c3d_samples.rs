//! The C3D reader (src/corpus/c3d.rs) on c3d.org's sample files
//! (`$TALKFACE_SHARED/c3d-samples`, see its README.md) against ezc3d and
//! py-c3d (tests/reference/c3d_ref.py): every file a reference reads is read
//! with the same frames, points, point rate, missing points and
//! coordinates, unless the reference itself misreads it (REFERENCE_WRONG,
//! with the evidence), or talkface refuses it for a reason its readme gives
//! (REFUSED). No file panics.

use crate::common;

use std::path::{Path, PathBuf};

use talkface::corpus::c3d::read_c3d;

/// Files talkface refuses: (file, part of its error, why, from the readme).
const REFUSED: &[(&str, &str, &str)] = &[
    (
        "sample_06/MACsample.c3d",
        "POINT:SCALE is 0.021541154012084007 but the header says 0.05511364",
        "readme: \"a very early implementation of the C3D format by Motion Analysis Corporation system. Note the odd group \
         and parameter names that deviate from the C3D standard\"; the two scale factors (a factor of 2.56 apart) cannot both \
         be right, py-c3d refuses it for the same disagreement and ezc3d reads no SGI file",
    ),
    (
        "sample_18/bad_parameter_section.c3d",
        "runs past its end",
        "readme: \"This C3D file contains a corrupted parameter section\"; ezc3d and py-c3d refuse it too",
    ),
];

/// Readings of a reference that are wrong, with the evidence: (file,
/// reader, how many leading frames it still reads right, why). talkface
/// must then match the other reference where it reads the file, else the
/// pinned counts in NO_REFERENCE.
const REFERENCE_WRONG: &[(&str, &str, usize, &str)] = &[
    (
        "sample_11/evart.c3d",
        "ezc3d",
        1,
        "ezc3d takes 28 channels × 16 analog samples per frame (1000 Hz / 60 Hz rounded down); the header says 476 = \
         28 × 17, which fills the data section to its last block (243 frames, 328 bytes spare) where 448 leaves 13,936 \
         bytes: from frame 1 on ezc3d reads analog samples as coordinates (py-c3d refuses the file for the same rates)",
    ),
    (
        "sample_20/phasespace_sample.c3d",
        "ezc3d",
        0,
        "ezc3d reads 0 frames of 0 points: the file has no POINT parameters (readme: \"a 3D data block but no parameters \
         to describe the data\"); py-c3d reads the header's 701 frames of 40 points, which fill the data section exactly",
    ),
    (
        "sample_28/dynamic.C3D",
        "ezc3d",
        1,
        "ezc3d follows ANALOG:USED 0 and skips the header's 6 analog samples per frame, which are there (the data \
         section is exactly 296 frames of 34 points and 6 samples); py-c3d reads them (readme: \"missing several important \
         parameters\")",
    ),
    (
        "sample_28/standing.C3D",
        "ezc3d",
        1,
        "as dynamic.C3D: ANALOG:USED 0 against the header's 6 samples per frame, which fill the data section exactly (200 frames)",
    ),
    (
        "sample_28/type1.C3D",
        "ezc3d",
        1,
        "as dynamic.C3D: ANALOG:USED 0 against the header's 6 samples per frame, which fill the data section to its last block (296 frames, 64 bytes spare)",
    ),
];

/// Files no reference reads right that talkface reads: (file, frames,
/// points, missing points, why).
const NO_REFERENCE: &[(&str, usize, usize, usize, &str)] = &[
    (
        "sample_11/evart.c3d",
        243,
        22,
        677,
        "ezc3d misreads it (REFERENCE_WRONG), py-c3d refuses its rates, lenient py-c3d fails on its analog layout; \
         frame 0, which ezc3d reads right, is compared",
    ),
    (
        "sample_29/Facial-Sing.c3d",
        3000,
        38,
        3716,
        "readme: \"poorly formatted as they lack both the ANALOG and FORCE_PLATFORM groups ... provided to allow \
         programmers to test that their applications function correctly when C3D files contain minor errors\"; ezc3d and \
         py-c3d both fail on its parameter section; the header's 3000 frames fill the data section to its last block",
    ),
];

/// Coordinates: f32 storage (float files), or int16 × a float32 scale that
/// py-c3d multiplies in float32 and ezc3d and talkface in double: the
/// readers agree to float32 precision, 1e-5 relative (or 1e-5 absolute
/// below 1).
fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-5 * b.abs().max(1.0)
}

fn c3d_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            c3d_files(&p, out);
        } else if p.extension().is_some_and(|x| x.eq_ignore_ascii_case("c3d")) {
            out.push(p);
        }
    }
}

/// The reference script's output, or None (skipped) without ezc3d and c3d.
fn reference(dir: &Path) -> Option<serde_json::Value> {
    // ezc3d==1.7.2 and c3d==0.6.0 (py-c3d), which ./run installs with pip.
    if !common::python_modules("c3d_samples", &["numpy", "ezc3d", "c3d"]) {
        return None;
    }
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/reference/c3d_ref.py");
    let out = std::process::Command::new("python3").arg(&script).arg(dir).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    Some(serde_json::from_slice(&out.stdout).unwrap())
}

/// `name`'s reading of `file` against talkface's: frames, points, rate,
/// labels, missing points and the sampled coordinates (those of the first
/// `frames_ok` frames only, when given).
fn compare(file: &str, name: &str, r: &serde_json::Value, t: &talkface::corpus::tracks::Track, rate: f64, frames_ok: Option<usize>) {
    let what = format!("{file} against {name}");
    if frames_ok == Some(0) {
        eprintln!("{what}: not compared (REFERENCE_WRONG)");
        return;
    }
    if frames_ok.is_none() {
        assert_eq!(t.frames() as u64, r["frames"].as_u64().unwrap(), "{what}: frames");
        let missing = (0..t.frames()).map(|f| t.row(f).iter().step_by(3).filter(|v| v.is_nan()).count()).sum::<usize>();
        assert_eq!(missing as u64, r["missing_points"].as_u64().unwrap(), "{what}: missing points");
    }
    assert_eq!(t.columns.len() as u64, 3 * r["points"].as_u64().unwrap(), "{what}: points");
    let want_rate = r["rate"].as_f64().unwrap();
    assert!((rate - want_rate).abs() <= 1e-6 * want_rate, "{what}: rate {rate} vs {want_rate}");
    // Labels: the reference's, where it has one; a repeated one renamed LABEL_k.
    for (p, label) in r["labels"].as_array().unwrap().iter().enumerate().take(t.columns.len() / 3) {
        let label = label.as_str().unwrap().trim();
        let got = t.columns[3 * p].strip_suffix("_x").unwrap();
        if !label.is_empty() {
            let renamed = got.strip_prefix(label).and_then(|s| s.strip_prefix('_')).is_some_and(|k| k.parse::<u32>().is_ok_and(|k| k >= 2));
            assert!(got == label || renamed, "{what}: point {p} is `{got}`, the reference says `{label}`");
        }
    }
    let mut n = 0;
    for s in r["samples"].as_array().unwrap() {
        let (f, p) = (s[0].as_u64().unwrap() as usize, s[1].as_u64().unwrap() as usize);
        if frames_ok.is_some_and(|k| f >= k) {
            continue;
        }
        let got = &t.row(f)[3 * p..3 * p + 3];
        for (axis, (g, w)) in got.iter().zip(&s.as_array().unwrap()[2..]).enumerate() {
            match w.as_f64() {
                Some(w) => assert!(close(*g, w), "{what}: frame {f} point {p} axis {axis}: {g} vs {w}"),
                None => assert!(g.is_nan(), "{what}: frame {f} point {p} axis {axis}: {g}, the reference has it missing"),
            }
        }
        n += 1;
    }
    eprintln!("{what}: {} frames, {} points, {n} samples agree", t.frames(), t.columns.len() / 3);
}

#[test]
fn c3d_org_samples_match_ezc3d_and_py_c3d() {
    let shared = std::env::var_os("TALKFACE_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared"));
    let dir = shared.join("c3d-samples");
    if !dir.is_dir() {
        if std::env::var("TALKFACE_REQUIRE_SHARED").is_ok_and(|v| v == "1") {
            panic!("c3d_samples: TALKFACE_REQUIRE_SHARED=1 but {} is missing", dir.display());
        }
        eprintln!("c3d_samples: SKIPPED: no {} (set TALKFACE_SHARED)", dir.display());
        return;
    }
    let Some(reference) = reference(&dir) else { return };
    let mut files = Vec::new();
    c3d_files(&dir, &mut files);
    files.sort();
    assert!(!files.is_empty(), "{}: no .c3d files", dir.display());
    let (mut agree, mut refused, mut unreferenced) = (0, 0, 0);
    for path in &files {
        let file = path.strip_prefix(&dir).unwrap().to_string_lossy().replace('\\', "/");
        let read = std::panic::catch_unwind(|| read_c3d(path));
        let Ok(read) = read else { panic!("{file}: the reader panicked") };
        let refs = &reference["files"][&file];
        assert!(refs.is_object(), "{file}: not in the reference's output");
        if let Some((_, want, why)) = REFUSED.iter().find(|r| r.0 == file) {
            let e = read.err().unwrap_or_else(|| panic!("{file}: read, but expected refused ({why})")).to_string();
            assert!(e.contains(want) && e.starts_with(path.to_str().unwrap()) && !e.contains('\n'), "{file}: {e}");
            eprintln!("{file}: refused as expected: {e}");
            refused += 1;
            continue;
        }
        let (t, info) = read.unwrap_or_else(|e| panic!("{file}: refused: {e}"));
        let mut trusted = 0;
        for name in ["ezc3d", "py_c3d", "py_c3d_lenient"] {
            let r = &refs[name];
            if !r.is_object() || r.get("error").is_some() {
                continue;
            }
            // The lenient py-c3d only where no strict reader is trusted.
            if name == "py_c3d_lenient" && trusted > 0 {
                continue;
            }
            match REFERENCE_WRONG.iter().find(|w| w.0 == file && w.1 == name) {
                Some(&(_, _, frames_ok, _)) => compare(&file, name, r, &t, info.frame_rate_hz, Some(frames_ok)),
                None => {
                    compare(&file, name, r, &t, info.frame_rate_hz, None);
                    trusted += 1;
                }
            }
        }
        match NO_REFERENCE.iter().find(|n| n.0 == file) {
            Some(&(_, frames, points, missing, why)) => {
                assert_eq!(trusted, 0, "{file}: in NO_REFERENCE ({why}) but a reference reads it");
                let got_missing = (0..t.frames()).map(|f| t.row(f).iter().step_by(3).filter(|v| v.is_nan()).count()).sum::<usize>();
                assert_eq!((t.frames(), t.columns.len() / 3, got_missing), (frames, points, missing), "{file}");
                unreferenced += 1;
            }
            None => {
                assert!(trusted > 0, "{file}: read ({} frames) but no reference reads it: list it in NO_REFERENCE with why", t.frames());
                agree += 1;
            }
        }
    }
    eprintln!("c3d_samples: of {} files, {agree} agree with a reference, {refused} refused, {unreferenced} read without one", files.len());
    assert_eq!(agree + refused + unreferenced, files.len());
}
