//! The rig file (`<corpus>/rig/<mesh stem>.toml`): round trip, every
//! validation error, the override of the automatic placement, and the
//! commands that use it (`talkface rig`, `render`).

use crate::common;

use std::path::{Path, PathBuf};

use talkface::corpus::Corpus;
use talkface::mesh::CpuMesh;
use talkface::synth::default_face;
use talkface::mesh::io::landmarks::Landmarks;
use talkface::animate::rig::{OffSkinKind, Rig, RigMethod, RigOptions, SpeakerNeutral};
use talkface::animate::rig::file::{self as rig_file, RigFile, RigFileError};
use talkface::synth::{self, SynthParams};

/// A one-speaker synthetic corpus in a temporary folder.
fn corpus(dir: &Path) -> PathBuf {
    let params = SynthParams { speakers: 1, sentences: 1, takes: 2, ..SynthParams::default() };
    let c = dir.join("corpus");
    synth::write_corpus(&synth::generate(&params).unwrap(), &c, false).unwrap();
    c
}

fn automatic_rig(c: &Path, mesh: &CpuMesh, lm: &Landmarks) -> (Rig, SpeakerNeutral, RigOptions) {
    let corpus = Corpus::open(c).unwrap();
    let sn = SpeakerNeutral::of_corpus(&corpus, None).unwrap();
    let opts = RigOptions::for_corpus(&corpus);
    let rig = Rig::new(&sn.layout, &sn.neutral, mesh, Some(lm), &opts).unwrap();
    (rig, sn, opts)
}

/// The skin vertex nearest `want_m` away from `from` (and not another marker's).
fn vertex_about(mesh: &CpuMesh, rig: &Rig, from: usize, want_m: f32) -> usize {
    let pos = &mesh.primitives[rig.skin_primitive].positions_m;
    let d = |a: [f32; 3], b: [f32; 3]| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
    let taken: Vec<[f32; 3]> = rig.markers.iter().map(|m| m.site_m).collect();
    (0..pos.len())
        .filter(|&v| taken.iter().all(|t| d(*t, pos[v]) > 1e-4))
        .min_by(|&a, &b| (d(pos[a], pos[from]) - want_m).abs().total_cmp(&(d(pos[b], pos[from]) - want_m).abs()))
        .unwrap()
}

#[test]
fn round_trip_through_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let c = corpus(dir.path());
    let (mesh, lm) = default_face::load().unwrap();
    let (rig, _, _) = automatic_rig(&c, &mesh, &lm);
    let path = rig_file::rig_file_path(&c, default_face::NAME);
    assert_eq!(path, c.join("rig/default_face.toml"));
    let file = RigFile::from_rig(&rig, &mesh, default_face::NAME, &path);
    assert_eq!(file.mesh, "default_face.glb");
    assert_eq!(file.markers.len(), rig.markers.len() + rig.off_skin.len());
    file.save().unwrap();
    // Written through a temporary file that is gone.
    let names: Vec<String> = std::fs::read_dir(c.join("rig")).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    assert_eq!(names, ["default_face.toml"]);
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.starts_with("# talkface rig file") && text.contains("[[marker]]") && text.contains("version = 1"), "{text}");
    let back = RigFile::load(&path, &mesh, default_face::NAME).unwrap();
    assert_eq!(back, file);
    // A rig built with its own placement as the file is the same rig.
    let corpus = Corpus::open(&c).unwrap();
    let sn = SpeakerNeutral::of_corpus(&corpus, None).unwrap();
    let opts = RigOptions::for_corpus(&corpus).with_rig_file(&mesh, default_face::NAME, true).unwrap();
    assert_eq!(opts.rig_file.as_ref(), Some(&file));
    let again = Rig::new(&sn.layout, &sn.neutral, &mesh, Some(&lm), &opts).unwrap();
    assert_eq!(again.markers, rig.markers);
    assert_eq!(again.mesh_from_markers, rig.mesh_from_markers);
    let RigMethod::RigFile { path: p, markers, automatic } = &again.method else { panic!("{:?}", again.method) };
    assert_eq!((p, markers.len(), automatic.as_ref()), (&path, rig.markers.len(), &rig.method));
    // Without the file (or with use_file false) the options carry none.
    assert!(RigOptions::for_corpus(&corpus).with_rig_file(&mesh, default_face::NAME, false).unwrap().rig_file.is_none());
    let other = rig_file::rig_file_path(&c, "/some/where/ict.glb");
    assert_eq!(other, c.join("rig/ict.toml"));
}

/// Each broken file is refused with the error naming the file.
#[test]
fn every_validation_error_names_the_file() {
    let (mesh, _) = default_face::load().unwrap();
    let n = mesh.primitives[0].vertex_count();
    let p = mesh.primitives[0].positions_m[10].map(f64::from);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("default_face.toml");
    let head = format!("version = 1\nmesh = \"default_face.glb\"\nskin_primitive = 0\nskin_vertices = {n}\n");
    let good = format!("{head}[[marker]]\nname = \"UL\"\nvertex = 10\nposition_m = [{}, {}, {}]\n[[marker]]\nname = \"TT\"\nplacement = \"intraoral\"\n", p[0], p[1], p[2]);
    let load = |text: &str| {
        std::fs::write(&path, text).unwrap();
        RigFile::load(&path, &mesh, default_face::NAME)
    };
    let ok = load(&good).unwrap();
    assert_eq!(ok.markers[1].placement, Some(OffSkinKind::Intraoral));
    let cases: Vec<(String, &str)> = vec![
        (good.replace("version = 1", "version = 2"), "version 2"),
        (good.replace("default_face.glb", "face.glb"), "written for mesh `face.glb`"),
        (good.replace(&format!("skin_vertices = {n}"), &format!("skin_vertices = {}", n + 1)), "another mesh"),
        (good.replace("skin_primitive = 0", "skin_primitive = 7"), "skin primitive 7 does not exist"),
        (format!("{head}[[marker]]\nname = \"UL\"\nvertex = {n}\n"), "out of range"),
        (format!("{head}[[marker]]\nname = \"UL\"\nvertex = 1\n[[marker]]\nname = \"UL\"\nvertex = 2\n"), "appears twice"),
        (format!("{head}[[marker]]\nname = \"UL\"\nvertex = 1\nplacement = \"unplaced\"\n"), "both a vertex and placement"),
        (format!("{head}[[marker]]\nname = \"UL\"\n"), "neither a vertex nor a placement"),
        (format!("{head}[[marker]]\nname = \"\"\nvertex = 1\n"), "an empty name"),
        (good.replace(&format!("[{}, ", p[0]), &format!("[{}, ", p[0] + 0.005)), "5.00 mm from the file's position_m"),
        (format!("{head}[[marker]]\nname = \"UL\"\nvertex = 3\n[[marker]]\nname = \"LL\"\nvertex = 3\n"), "two markers on one vertex"),
        (format!("{head}[[marker]]\nname = \"UL\"\nvertex = 3\ncolour = \"red\"\n"), "line 8"),
        (format!("{head}[[marker]]\nname = \"UL\"\nplacement = \"tongue\"\n"), "line 7"),
        (good.replace("version = 1\n", ""), "version"),
        ("version = [1\n".to_string(), "line 1"),
    ];
    for (text, want) in &cases {
        let e = load(text).unwrap_err();
        let msg = e.to_string();
        assert!(msg.starts_with(&path.display().to_string()), "{msg}");
        assert!(msg.contains(want), "`{want}` not in: {msg}");
        eprintln!("{}", msg.replace(&path.display().to_string(), "FILE"));
    }
    // The kinds, for the ones a caller may want to tell apart.
    assert!(matches!(load(&cases[0].0), Err(RigFileError::Version { found: 2, .. })));
    assert!(matches!(load(&cases[2].0), Err(RigFileError::WrongMesh { .. })));
    assert!(matches!(load(&cases[4].0), Err(RigFileError::Marker { name, .. }) if name == "UL"));
    assert!(matches!(load(&cases[11].0), Err(RigFileError::Syntax { .. })));
    // Not UTF-8; not there.
    std::fs::write(&path, b"version = 1\nmesh = \"\xff\"\n").unwrap();
    let e = RigFile::load(&path, &mesh, default_face::NAME).unwrap_err().to_string();
    assert!(e.contains("not UTF-8") && e.contains("line 2"), "{e}");
    let gone = dir.path().join("none.toml");
    assert!(matches!(RigFile::load(&gone, &mesh, default_face::NAME), Err(RigFileError::Read { .. })));
}

/// A file that moves one marker a few mm puts exactly that marker on exactly
/// that vertex, takes another off the skin, and notes a name the rig lacks;
/// the transform stays the automatic fit.
#[test]
fn the_file_overrides_the_automatic_placement() {
    let dir = tempfile::tempdir().unwrap();
    let c = corpus(dir.path());
    let (mesh, lm) = default_face::load().unwrap();
    let (rig, sn, opts) = automatic_rig(&c, &mesh, &lm);
    let ul = rig.marker_index("upper_lip_center").unwrap();
    let v = vertex_about(&mesh, &rig, rig.markers[ul].vertex, 0.003);
    let path = rig_file::rig_file_path(&c, default_face::NAME);
    let mut file = RigFile::from_rig(&rig, &mesh, default_face::NAME, &path);
    file.markers.retain(|m| m.name == "upper_lip_center");
    file.set_vertex("upper_lip_center", v, &mesh);
    file.markers.push(rig_file::FileMarker { name: "cheek_left".into(), vertex: None, position_m: None, placement: Some(OffSkinKind::Unplaced) });
    file.markers.push(rig_file::FileMarker { name: "NOT_A_MARKER".into(), vertex: None, position_m: None, placement: Some(OffSkinKind::Reference) });
    file.save().unwrap();
    let opts = opts.with_rig_file(&mesh, default_face::NAME, true).unwrap();
    let moved = Rig::new(&sn.layout, &sn.neutral, &mesh, Some(&lm), &opts).unwrap();
    let m = &moved.markers[moved.marker_index("upper_lip_center").unwrap()];
    assert_eq!(m.vertex, v);
    assert_eq!(m.site_m, mesh.primitives[moved.skin_primitive].positions_m[v]);
    let shift_mm = 1000.0 * ((0..3).map(|k| (m.site_m[k] - rig.markers[ul].site_m[k]).powi(2)).sum::<f32>()).sqrt();
    assert!((shift_mm - 3.0).abs() < 0.5, "{shift_mm} mm");
    assert_eq!(moved.mesh_from_markers, rig.mesh_from_markers);
    assert!(moved.marker_index("cheek_left").is_none());
    assert!(moved.off_skin.iter().any(|o| o.name == "cheek_left" && o.kind == OffSkinKind::Unplaced));
    assert_eq!(moved.len(), rig.len() - 1);
    // The others are where the automatic placement put them.
    for a in rig.markers.iter().filter(|a| a.name != "upper_lip_center" && a.name != "cheek_left") {
        assert_eq!(moved.markers[moved.marker_index(&a.name).unwrap()].vertex, a.vertex, "{}", a.name);
    }
    let RigMethod::RigFile { markers, .. } = &moved.method else { panic!("{:?}", moved.method) };
    assert_eq!(markers, &["upper_lip_center", "cheek_left"]);
    assert!(moved.notes.iter().any(|n| n.contains("`NOT_A_MARKER` is not among the rigged markers")), "{:?}", moved.notes);
    assert!(moved.notes.iter().any(|n| n.contains("2 placed from it (upper_lip_center, cheek_left)")), "{:?}", moved.notes);
    // A file vertex that the automatic placement gave another marker is refused, naming both.
    let ll = rig.markers[rig.marker_index("lower_lip_center").unwrap()].vertex;
    file.set_vertex("upper_lip_center", ll, &mesh);
    file.save().unwrap();
    let opts = RigOptions::for_corpus(&Corpus::open(&c).unwrap()).with_rig_file(&mesh, default_face::NAME, true).unwrap();
    let e = Rig::new(&sn.layout, &sn.neutral, &mesh, Some(&lm), &opts).unwrap_err().to_string();
    assert!(e.contains(&path.display().to_string()) && e.contains("lower_lip_center") && e.contains("upper_lip_center"), "{e}");
}

fn os(s: &str) -> &std::ffi::OsStr {
    s.as_ref()
}

/// `talkface rig --json` reports the file's vertex for the moved marker,
/// exactly, and says it used the file; `--no-rig-file` shows the automatic
/// one; a broken file is one line naming it, exit 2.
#[test]
fn rig_command_uses_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let c = corpus(dir.path());
    let (mesh, lm) = default_face::load().unwrap();
    let (rig, _, _) = automatic_rig(&c, &mesh, &lm);
    let ul = rig.marker_index("upper_lip_center").unwrap();
    let v = vertex_about(&mesh, &rig, rig.markers[ul].vertex, 0.004);
    let path = rig_file::rig_file_path(&c, default_face::NAME);
    let mut file = RigFile::from_rig(&rig, &mesh, default_face::NAME, &path);
    file.set_vertex("upper_lip_center", v, &mesh);
    file.save().unwrap();
    let ul_of = |json: &Path, extra: &[&str]| {
        let mut args = vec![os("rig"), os("--corpus"), c.as_os_str(), os("--json"), json.as_os_str()];
        args.extend(extra.iter().map(|s| os(s)));
        let (code, out, err) = common::run_talkface(&args);
        assert_eq!(code, 0, "{out}\n{err}");
        let doc: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(json).unwrap()).unwrap();
        let m = doc["markers"].as_array().unwrap().iter().find(|m| m["name"] == "upper_lip_center").unwrap().clone();
        let p: Vec<f64> = m["mesh_position"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
        (out, p)
    };
    let (out, p) = ul_of(&dir.path().join("a.json"), &[]);
    let want = mesh.primitives[rig.skin_primitive].positions_m[v].map(f64::from);
    assert_eq!(p, want, "upper_lip_center is not on the file's vertex");
    let n = rig.markers.len() + rig.off_skin.len();
    assert!(out.contains(&format!("rig file: {} ({n} markers)", path.display())), "{out}");
    let (out, p) = ul_of(&dir.path().join("b.json"), &["--no-rig-file"]);
    assert_eq!(p, rig.markers[ul].site_m.map(f64::from));
    assert!(!out.contains("rig file:"), "{out}");
    // A broken file: one line naming it, exit 2, no JSON.
    std::fs::write(&path, std::fs::read_to_string(&path).unwrap().replace("version = 1", "version = 9")).unwrap();
    let json = dir.path().join("c.json");
    let (code, _, err) = common::run_talkface(&[os("rig"), os("--corpus"), c.as_os_str(), os("--json"), json.as_os_str()]);
    assert_eq!(code, 2, "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains(&path.display().to_string()) && err.contains("version 9") && !err.contains("panicked"), "{err}");
    assert!(!json.exists());
}

/// `render` draws the measured marker where the file puts it: the frames
/// with and without the file differ, and only near the moved marker.
#[cfg(feature = "viewer")]
#[test]
fn render_uses_the_file() {
    if let Err(e) = talkface::render::Renderer::headless(1) {
        assert!(!std::env::var("TALKFACE_REQUIRE_RENDER").is_ok_and(|v| v == "1"), "{e}");
        eprintln!("SKIPPED: {e}");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let c = corpus(dir.path());
    let (mesh, lm) = default_face::load().unwrap();
    let (rig, _, _) = automatic_rig(&c, &mesh, &lm);
    let ul = rig.marker_index("upper_lip_center").unwrap();
    let v = vertex_about(&mesh, &rig, rig.markers[ul].vertex, 0.004);
    let path = rig_file::rig_file_path(&c, default_face::NAME);
    let mut file = RigFile::from_rig(&rig, &mesh, default_face::NAME, &path);
    file.markers.retain(|m| m.name == "upper_lip_center");
    file.set_vertex("upper_lip_center", v, &mesh);
    file.save().unwrap();
    let corpus = Corpus::open(&c).unwrap();
    let tracks = corpus.utterances[0].track_path.clone();
    let render = |out: &Path, extra: &[&str]| {
        let mut args = vec![os("render"), os("--tracks"), tracks.as_os_str(), os("--frame"), os("0"), os("--size"), os("320x320"), os("--out"), out.as_os_str()];
        args.extend(extra.iter().map(|s| os(s)));
        let (code, out_text, err) = common::run_talkface(&args);
        assert_eq!(code, 0, "{out_text}\n{err}");
        (talkface::image::Image::read_png(out).unwrap(), err)
    };
    let (with, err) = render(&dir.path().join("with.png"), &[]);
    assert!(err.contains(&format!("rig file: {} (1 markers)", path.display())), "{err}");
    let (without, err) = render(&dir.path().join("without.png"), &["--no-rig-file"]);
    assert!(!err.contains("rig file:"), "{err}");
    let changed: Vec<(usize, usize)> = (0..320 * 320)
        .filter(|&i| (0..3).any(|k| with.rgba[4 * i + k].abs_diff(without.rgba[4 * i + k]) > 40))
        .map(|i| (i % 320, i / 320))
        .collect();
    assert!(!changed.is_empty(), "the rig file changed nothing in the picture");
    // Only around the mouth: the moved marker, and the lips, which its
    // displacement of frame 0 now spreads from another vertex (35 mm support).
    // Measured: x 103..234, y 206..254 of 320×320; the nose tip is at y ≈ 185.
    // Since back faces are culled (issue 17's faster render) one pixel on
    // the head's silhouette, (234, 109), also changes, by 41 levels
    // (measured): an edge pixel's blend, not a marker's effect. Isolated
    // pixels (at most 3) are allowed outside the mouth.
    let mouth: Vec<&(usize, usize)> = changed.iter().filter(|p| p.1 > 195).collect();
    let outside = changed.len() - mouth.len();
    assert!(outside <= 3, "{outside} changed pixels above the mouth: {:?}", changed.iter().filter(|p| p.1 <= 195).collect::<Vec<_>>());
    let (x0, x1) = (mouth.iter().map(|p| p.0).min().unwrap(), mouth.iter().map(|p| p.0).max().unwrap());
    let (y0, y1) = (mouth.iter().map(|p| p.1).min().unwrap(), mouth.iter().map(|p| p.1).max().unwrap());
    assert!(y0 > 195 && y1 < 270 && x1 - x0 < 160, "changes span {x0}..{x1} × {y0}..{y1}");
}
