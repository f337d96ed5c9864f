//! `talkface export`: the animated glTF played back through the project's
//! own importer equals talkface's own deformation frame by frame; the
//! Khronos glTF validator (npm `gltf-validator`, tests/reference) reports 0
//! errors; the C3D reads back through talkface's reader, ezc3d and py-c3d;
//! NPY through numpy; ARKit curves keep Live Link Face's layout; bad
//! requests are one line with exit status 2.

use crate::common;

use std::path::{Path, PathBuf};

use nalgebra::DMatrix;
use talkface::animate::rig::{MarkerLayout, RigOptions};
use talkface::animate::{Animator, DeformMode, Pose};
use talkface::features::FrameTimes;
use talkface::mesh::CpuMesh;
use talkface::mesh::io::gltf;
use talkface::model::{Estimator, FaceModel};

fn export(args: &[&str]) -> (i32, String, String) {
    let args: Vec<&std::ffi::OsStr> = std::iter::once("export").chain(args.iter().copied()).map(std::ffi::OsStr::new).collect();
    common::run_talkface(&args)
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The largest distance between the imported glb's vertices at each frame
/// (weights from its animation at the frame's time) and `poses`' positions,
/// over the primitives `skip` does not name, and the mesh size (bounds diagonal).
fn max_deviation_m(glb: &Path, times_s: &[f64], poses: &[Vec<Vec<[f32; 3]>>], skip: &[&str]) -> (f64, f64) {
    let mesh = gltf::load(glb).unwrap();
    let tracks = gltf::load_weight_animations(glb).unwrap();
    assert_eq!(tracks.len(), 1, "one weights channel");
    assert_eq!(tracks[0].targets, mesh.target_names.len());
    let b = mesh.bounds().unwrap();
    let size = (0..3).map(|k| ((b.max[k] - b.min[k]) as f64).powi(2)).sum::<f64>().sqrt();
    let mut worst = 0.0f64;
    let mut out = Vec::new();
    for (n, pose) in poses.iter().enumerate() {
        let w = tracks[0].weights_at(times_s[n]);
        for (p, prim) in mesh.primitives.iter().enumerate() {
            if skip.contains(&prim.name.as_str()) {
                continue;
            }
            prim.morph_positions_into(&w, &mut out);
            assert_eq!(out.len(), pose[p].len(), "{}: vertex count", prim.name);
            for (a, b) in out.iter().zip(&pose[p]) {
                let d = (0..3).map(|k| ((a[k] - b[k]) as f64).powi(2)).sum::<f64>().sqrt();
                worst = worst.max(d);
            }
        }
    }
    (worst, size)
}

/// talkface's own positions of every frame of `rows` (frames × width).
fn poses(animator: &mut Animator, rows: &[f64], width: usize) -> Vec<Vec<Vec<[f32; 3]>>> {
    let mut state = animator.state();
    let mut pose = Pose::default();
    rows.chunks(width)
        .map(|r| {
            animator.pose_into(r, &mut state, &mut pose).unwrap();
            pose.positions.clone()
        })
        .collect()
}

fn estimate(model: &Path, audio: &Path) -> (FaceModel, Vec<f64>, Vec<f64>) {
    let m = FaceModel::load(model).unwrap();
    let f = talkface::features::features_of_wav(audio, 0, &m.meta.features, &FrameTimes::Fixed).unwrap();
    let x = talkface::pipeline::estimate(&m, &DMatrix::from_row_slice(f.frames(), f.dims(), &f.data), Estimator::Neural).unwrap();
    let rows = (0..x.nrows()).flat_map(|r| x.row(r).iter().copied().collect::<Vec<_>>()).collect();
    (m, rows, f.times_s)
}

fn model_animator(m: &FaceModel, mesh: CpuMesh, lm: Option<&talkface::mesh::io::landmarks::Landmarks>, mode: DeformMode) -> Animator {
    let layout = MarkerLayout::from_model(m).unwrap();
    let neutral = layout.model_mean(m).unwrap();
    Animator::with_options(mesh, &layout, &neutral, lm, mode, &RigOptions::default()).unwrap()
}

/// The glTF of a model's estimate on the built-in face is K PCA targets and
/// plays back, through the project's importer, talkface's own vertices at
/// every frame to 1e-5 of the mesh size.
#[test]
fn glb_of_estimates_plays_back_talkfaces_vertices() {
    let dir = tempfile::tempdir().unwrap();
    let (corpus, model) = common::synth_corpus_and_model(dir.path(), "m.tfmodel");
    let audio = std::fs::read_dir(corpus.join("audio")).unwrap().next().unwrap().unwrap().path();
    let out = dir.path().join("face.glb");
    let (code, _, err) = export(&["--model", s(&model), "--audio", s(&audio), "--format", "glb", "--out", s(&out)]);
    assert_eq!(code, 0, "{err}");
    let (m, rows, times) = estimate(&model, &audio);
    let imported = gltf::load(&out).unwrap();
    assert_eq!(imported.target_names.len(), m.pca.k, "one target per PCA mode");
    let (mesh, lm) = talkface::synth::default_face::load().unwrap();
    let mut animator = model_animator(&m, mesh, Some(&lm), DeformMode::Markers);
    let want = poses(&mut animator, &rows, m.meta.columns.len());
    let (worst, size) = max_deviation_m(&out, &times, &want, &[]);
    eprintln!("glb of estimates: {} frames, largest deviation {worst:.3e} m of a {size:.3} m face", want.len());
    assert!(worst <= 1e-5 * size, "{worst} m");
    // The face moves (the test would pass on a still face otherwise).
    let still = max_deviation_m(&out, &times[..1], &want[want.len() / 2..want.len() / 2 + 1], &[]).0;
    assert!(still > 1e-4, "{still}");
    validate(&out);
}

/// Measured tracks: 3 targets per marker; morph mode: the NNLS weights of
/// the mesh's own targets. Both play back talkface's vertices.
#[test]
fn glb_of_tracks_and_of_morph_weights_play_back() {
    let dir = tempfile::tempdir().unwrap();
    let (corpus, model) = common::synth_corpus_and_model(dir.path(), "m.tfmodel");
    let tracks = std::fs::read_dir(corpus.join("tracks")).unwrap().next().unwrap().unwrap().path();
    let out = dir.path().join("measured.glb");
    let (code, _, err) = export(&["--tracks", s(&tracks), "--format", "glb", "--out", s(&out)]);
    assert_eq!(code, 0, "{err}");
    let t = talkface::corpus::tracks::read_csv(&tracks).unwrap();
    let c = talkface::corpus::Corpus::open(&corpus).unwrap();
    let layout = MarkerLayout::from_track(&t, Some(c.units.as_str())).unwrap();
    let neutral = layout.mean_frame(&t.data).unwrap();
    let (mesh, lm) = talkface::synth::default_face::load().unwrap();
    let markers = layout.names.len();
    let mut animator =
        Animator::with_options(mesh, &layout, &neutral, Some(&lm), DeformMode::Markers, &RigOptions::for_corpus(&c)).unwrap();
    assert_eq!(gltf::load(&out).unwrap().target_names.len(), 3 * markers);
    let want = poses(&mut animator, &t.data, t.width());
    let (worst, size) = max_deviation_m(&out, &t.times_s, &want, &[]);
    eprintln!("glb of tracks: {} frames, largest deviation {worst:.3e} m", want.len());
    assert!(worst <= 1e-5 * size, "{worst} m");
    validate(&out);

    let _ = model;
    let out = dir.path().join("morph.glb");
    let (code, _, err) = export(&["--tracks", s(&tracks), "--deform", "morph", "--format", "glb", "--out", s(&out)]);
    assert_eq!(code, 0, "{err}");
    let (mesh, lm) = talkface::synth::default_face::load().unwrap();
    let mut animator = Animator::with_options(mesh, &layout, &neutral, Some(&lm), DeformMode::Morph, &RigOptions::for_corpus(&c)).unwrap();
    let targets = animator.mesh.target_names.clone();
    assert_eq!(gltf::load(&out).unwrap().target_names, targets, "the mesh's own targets");
    let want = poses(&mut animator, &t.data, t.width());
    let (worst, size) = max_deviation_m(&out, &t.times_s, &want, &[]);
    assert!(worst <= 1e-5 * size, "morph: {worst} m");
    validate(&out);
}

/// The Khronos glTF validator's report on `glb`: 0 errors (warnings and
/// infos printed). Skipped without node and the validator
/// (tests/reference/gltf_validate.mjs says how to install it).
fn validate(glb: &Path) {
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/reference/gltf_validate.mjs");
    let out = std::process::Command::new("node").arg(&script).arg(glb).output();
    let report = match out {
        Ok(o) if o.status.success() => String::from_utf8_lossy(&o.stdout).into_owned(),
        other => {
            let why = match other {
                Ok(o) => String::from_utf8_lossy(&o.stderr).lines().last().unwrap_or("").to_string(),
                Err(e) => e.to_string(),
            };
            assert!(
                !std::env::var("TALKFACE_REQUIRE_REFERENCE").is_ok_and(|v| v == "1"),
                "TALKFACE_REQUIRE_REFERENCE=1 but the glTF validator did not run: {why}"
            );
            eprintln!("export: glTF validator SKIPPED: {why}");
            return;
        }
    };
    let v: serde_json::Value = serde_json::from_str(&report).unwrap();
    eprintln!("gltf-validator on {}: {report}", glb.display());
    assert_eq!(v["errors"], 0, "{report}");
}

/// C3D, TRC and NPY of an estimate hold the estimate: C3D through talkface's
/// reader and ezc3d and py-c3d (tests/reference/c3d_ref.py), NPY through numpy.
#[test]
fn marker_files_hold_the_estimate() {
    let dir = tempfile::tempdir().unwrap();
    let (corpus, model) = common::synth_corpus_and_model(dir.path(), "m.tfmodel");
    let audio = std::fs::read_dir(corpus.join("audio")).unwrap().next().unwrap().unwrap().path();
    let (m, rows, times) = estimate(&model, &audio);
    let files = dir.path().join("files");
    std::fs::create_dir(&files).unwrap();
    for f in ["c3d", "trc", "npy"] {
        let out = files.join(format!("est.{f}"));
        let (code, _, err) = export(&["--model", s(&model), "--audio", s(&audio), "--format", f, "--out", s(&out)]);
        assert_eq!(code, 0, "{f}: {err}");
    }
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-5 * b.abs().max(1.0);
    let (t, info) = talkface::corpus::c3d::read_c3d(&files.join("est.c3d")).unwrap();
    assert_eq!((t.columns.clone(), info.frame_rate_hz, info.units.as_str()), (m.meta.columns.clone(), 60.0, m.meta.units.as_str()));
    assert!(t.data.iter().zip(&rows).all(|(a, b)| close(*a, *b)), "C3D values");
    // TRC: the header's counts, then one line per frame with time and values.
    let trc = std::fs::read_to_string(files.join("est.trc")).unwrap();
    let lines: Vec<&str> = trc.lines().collect();
    let counts: Vec<&str> = lines[2].split('\t').collect();
    assert_eq!((counts[2], counts[3], counts[4]), (times.len().to_string().as_str(), (m.meta.columns.len() / 3).to_string().as_str(), m.meta.units.as_str()));
    let first: Vec<f64> = lines[6].split('\t').map(|v| v.parse().unwrap()).collect();
    assert_eq!(first[0], 1.0);
    assert!(close(first[1], times[0]) && first[2..].iter().zip(&rows).all(|(a, b)| close(*a, *b)), "TRC frame 1");
    if common::python_modules("export", &["numpy", "ezc3d", "c3d"]) {
        let py = format!(
            "import numpy, json; a = numpy.load('{0}/est.npy'); j = json.load(open('{0}/est.json')); print(json.dumps({{'shape': a.shape, 'dtype': str(a.dtype), 'sum': float(a.astype('f8').sum()), 'columns': j['columns']}}))",
            files.display()
        );
        let o = std::process::Command::new("python3").args(["-c", &py]).output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(v["shape"], serde_json::json!([times.len(), m.meta.columns.len()]));
        assert_eq!(v["dtype"], "float32");
        let want: f64 = rows.iter().map(|&x| x as f32 as f64).sum();
        assert!(close(v["sum"].as_f64().unwrap(), want), "{} vs {want}", v["sum"]);
        assert_eq!(v["columns"], serde_json::json!(m.meta.columns));
        let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/reference/c3d_ref.py");
        let o = std::process::Command::new("python3").arg(&script).arg(&files).output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        for reader in ["ezc3d", "py_c3d"] {
            let r = &r["files"]["est.c3d"][reader];
            assert!(r.get("error").is_none(), "{reader}: {r}");
            assert_eq!((r["frames"].as_u64(), r["points"].as_u64()), (Some(times.len() as u64), Some(m.meta.columns.len() as u64 / 3)), "{reader}");
            assert_eq!(r["rate"], 60.0, "{reader}");
            assert_eq!(r["missing_points"], 0, "{reader}");
            for smp in r["samples"].as_array().unwrap() {
                let (f, p) = (smp[0].as_u64().unwrap() as usize, smp[1].as_u64().unwrap() as usize);
                let w = m.meta.columns.len();
                for k in 0..3 {
                    assert!(close(smp[2 + k].as_f64().unwrap(), rows[f * w + 3 * p + k]), "{reader}: frame {f} point {p}");
                }
            }
        }
    }
}

/// ARKit curves: Live Link Face's header (Timecode, BlendShapeCount, the 52
/// shapes in Apple's order, 9 rotations), one row per frame from 00:00:00:00,
/// weights in [0, 1]; the JSON holds the same weights.
#[test]
fn arkit_curves_keep_live_link_faces_layout() {
    let dir = tempfile::tempdir().unwrap();
    let (corpus, model) = common::synth_corpus_and_model(dir.path(), "m.tfmodel");
    let audio = std::fs::read_dir(corpus.join("audio")).unwrap().next().unwrap().unwrap().path();
    let (csv, json) = (dir.path().join("a.csv"), dir.path().join("a.json"));
    for (f, out) in [("arkit-csv", &csv), ("arkit-json", &json)] {
        let (code, _, err) = export(&["--model", s(&model), "--audio", s(&audio), "--format", f, "--out", s(out)]);
        assert_eq!(code, 0, "{err}");
    }
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header.len(), 2 + 52 + 9);
    assert_eq!(&header[..4], ["Timecode", "BlendShapeCount", "EyeBlinkLeft", "EyeLookDownLeft"]);
    assert_eq!(header[2 + 17], "JawOpen");
    assert_eq!(&header[53..], ["TongueOut", "HeadYaw", "HeadPitch", "HeadRoll", "LeftEyeYaw", "LeftEyePitch", "LeftEyeRoll", "RightEyeYaw", "RightEyePitch", "RightEyeRoll"]);
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    let (_, _, times) = estimate(&model, &audio);
    assert_eq!(rows.len(), times.len());
    assert_eq!(rows[0][0], "00:00:00:00.000");
    assert_eq!(rows[61.min(rows.len() - 1)][0], if rows.len() > 61 { "00:00:01:01.000" } else { rows[rows.len() - 1][0] });
    let jaw: Vec<f64> = rows.iter().map(|r| r[2 + 17].parse().unwrap()).collect();
    assert!(rows.iter().all(|r| r[1] == "61" && r[2..].iter().all(|v| (0.0..=1.0).contains(&v.parse::<f64>().unwrap()))));
    assert!(jaw.iter().cloned().fold(0.0, f64::max) > 0.05, "the jaw opens: {jaw:?}");
    let j: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    assert_eq!(j["numPoses"], 52);
    assert_eq!(j["facsNames"][17], "jawOpen");
    assert_eq!(j["weightMat"].as_array().unwrap().len(), rows.len());
    assert!((j["weightMat"][5][17].as_f64().unwrap() - jaw[5]).abs() < 1e-6);
}

/// Bad requests: one line naming the file or the option, exit status 2,
/// nothing written.
#[test]
fn bad_exports_are_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let (corpus, model) = common::synth_corpus_and_model(dir.path(), "m.tfmodel");
    let audio = std::fs::read_dir(corpus.join("audio")).unwrap().next().unwrap().unwrap().path();
    // A mesh whose targets carry no ARKit name.
    let (mut mesh, _) = talkface::synth::default_face::load().unwrap();
    for (i, n) in mesh.target_names.iter_mut().enumerate() {
        *n = format!("shape{i}");
    }
    let plain = dir.path().join("plain.glb");
    gltf::write_glb(&mesh, &plain, &gltf::ExportOptions::default()).unwrap();
    let short = dir.path().join("short.wav");
    std::fs::write(&short, common::wav_bytes(1, 1, 16000, 16, &[0u8; 640], None)).unwrap();
    let existing = dir.path().join("exists.c3d");
    std::fs::write(&existing, b"keep").unwrap();
    let out = dir.path().join("out.csv");
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["--model", s(&model), "--audio", s(&audio), "--mesh", s(&plain), "--format", "arkit-csv", "--out", s(&out)], "no morph target carries an ARKit name"),
        (vec!["--model", s(&model), "--audio", s(&short), "--format", "c3d", "--out", s(&out)], "short.wav"),
        (vec!["--model", s(&model), "--audio", s(&audio), "--format", "c3d", "--out", s(&existing)], "already exists"),
        (vec!["--audio", s(&audio), "--format", "c3d", "--out", s(&out)], "--audio needs --model"),
        (vec!["--model", s(&model), "--audio", s(&audio), "--estimator", "tcn", "--format", "c3d", "--out", s(&out)], "no such estimator"),
        (vec!["--model", s(&model), "--audio", s(&audio), "--format", "mp4", "--out", s(&out)], "writes an .mp4 file"),
    ];
    for (args, want) in cases {
        let (code, _, err) = export(&args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(err.contains(want) && err.trim().lines().count() == 1, "{args:?}: {err}");
    }
    assert!(!out.exists(), "nothing written");
    assert_eq!(std::fs::read(&existing).unwrap(), b"keep");
}

/// Real tracks on the scanned face (haskins-ieee on the ICT face, tongue
/// sensors included): every primitive but the tongue plays back exactly;
/// the tongue differs only where talkface's palate clamp holds a vertex
/// below the palate, which linear morph targets cannot do (README).
#[test]
fn glb_of_real_tracks_on_the_scanned_face() {
    let Some(shared) = common::shared_dir("export") else { return };
    let dir = tempfile::tempdir().unwrap();
    let corpus_dir = shared.join("data/haskins-ieee");
    let tracks = corpus_dir.join("tracks/F01_B01_S01_R01_N.csv");
    let mesh_path = shared.join("meshes/ict-face/face.glb");
    let out = dir.path().join("ict.glb");
    let (code, _, err) = export(&["--mesh", s(&mesh_path), "--tracks", s(&tracks), "--format", "glb", "--out", s(&out)]);
    assert_eq!(code, 0, "{err}");
    let c = talkface::corpus::Corpus::open(&corpus_dir).unwrap();
    let t = talkface::corpus::tracks::read_csv(&tracks).unwrap();
    let layout = MarkerLayout::from_track(&t, Some(c.units.as_str())).unwrap();
    let neutral = layout.mean_frame(&t.data).unwrap();
    let (mesh, lm) = talkface::synth::default_face::load_mesh(&mesh_path, None).unwrap();
    let opts = RigOptions::for_corpus(&c).with_rig_file(&mesh, &mesh_path.display().to_string(), true).unwrap();
    let mut animator = Animator::with_options(mesh, &layout, &neutral, lm.as_ref(), DeformMode::Markers, &opts).unwrap();
    let tongue = animator.deformer.mouth().tongue.as_ref().map(|t| animator.mesh.primitives[t.primitive].name.clone());
    let want = poses(&mut animator, &t.data, t.width());
    let skip: Vec<&str> = tongue.iter().map(String::as_str).collect();
    let (worst, size) = max_deviation_m(&out, &t.times_s, &want, &skip);
    let (with_tongue, _) = max_deviation_m(&out, &t.times_s, &want, &[]);
    eprintln!("glb of haskins-ieee on the ICT face: {} frames; largest deviation {worst:.3e} m without the tongue ({tongue:?}), {with_tongue:.3e} m with it", want.len());
    assert!(worst <= 1e-5 * size, "{worst} m");
    // The exporter says so, naming the primitive and the size.
    assert!(with_tongue > 1e-5 * size, "the clamp acts on this take");
    let tongue = tongue.unwrap();
    assert!(err.contains(&format!("primitive `{tongue}` differs from talkface's own deformation by up to {:.1} mm", with_tongue * 1000.0)), "{err}");
    validate(&out);
}
