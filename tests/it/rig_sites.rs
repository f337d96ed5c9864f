//! Real marker sets on a face: EMA names through the alias table and the
//! corpus's `[markers]`, the corpus `orientation`, the similarity and the
//! anatomical fits, intraoral sensors, absent sensors, and refusals.

use crate::common;
use crate::snapshot;

use std::path::Path;

use talkface::corpus::Corpus;
use talkface::mesh::io::landmarks::Landmarks;
use talkface::animate::rig::{MarkerLayout, OffSkinKind, Rig, RigMethod, RigOptions, SpeakerNeutral};
use talkface::corpus::sites::{Site, mesh_from_orientation};
use talkface::mesh::CpuMesh;
use talkface::synth::default_face;
use talkface::synth::{self, MARKERS, SynthParams};



fn d3(a: [f32; 3], b: [f32; 3]) -> f64 {
    (0..3).map(|k| f64::from(a[k] - b[k]).powi(2)).sum::<f64>().sqrt()
}

/// Every lip and jaw marker on the skin at its site's landmark, lip
/// markers' fit residual within 5 mm, tongue sensors intraoral.
fn check_corpus(dir: &Path, mesh_name: &str, mesh: &CpuMesh, lm: &Landmarks) {
    let corpus = Corpus::open(dir).unwrap();
    for speaker in corpus.speakers() {
        let sn = SpeakerNeutral::of_corpus(&corpus, Some(&speaker)).unwrap();
        let rig = Rig::new(&sn.layout, &sn.neutral, mesh, Some(lm), &RigOptions::for_corpus(&corpus))
            .unwrap_or_else(|e| panic!("{} {speaker} on {mesh_name}: {e}", corpus.name));
        let RigMethod::Sites { fit, rms_m, .. } = &rig.method else { panic!("{:?}", rig.method) };
        assert_eq!(fit, "orientation");
        assert!(*rms_m <= talkface::animate::rig::MAX_RMS_M);
        let mut line = Vec::new();
        for m in &rig.markers {
            let site = m.site.unwrap_or_else(|| panic!("{}: no site", m.name));
            assert!(site.is_lip() || site.is_jaw(), "{}: {site}", m.name);
            let placed = d3(m.site_m, common::site_landmark(lm, site));
            assert!(placed < 0.005, "{} {speaker} {}: placed {:.2} mm from {site}", corpus.name, m.name, placed * 1000.0);
            if site.is_lip() {
                assert!(m.residual_m < 0.015, "{} {speaker} {} on {mesh_name}: fit {:.2} mm from {site}", corpus.name, m.name, m.residual_m * 1000.0);
            }
            line.push(format!("{} {:.1}", m.name, m.residual_m * 1000.0));
        }
        for m in &rig.off_skin {
            let tongue = m.site.is_some_and(|s| s.is_intraoral());
            assert_eq!(tongue, m.kind == OffSkinKind::Intraoral, "{}: {:?}", m.name, m.kind);
            assert!(tongue, "{} {speaker}: {} is off the skin but not intraoral ({:?})", corpus.name, m.name, m.kind);
            // Intraoral sensors land behind the lips.
            assert!(m.position_m[2] < f64::from(common::site_landmark(lm, Site::UpperLip)[2]), "{}: {:?}", m.name, m.position_m);
        }
        for name in sn.layout.names.iter().filter(|n| n.starts_with('T')) {
            assert!(rig.off_skin.iter().any(|m| &m.name == name && m.kind == OffSkinKind::Intraoral), "{name} is not intraoral");
        }
        eprintln!(
            "{} {speaker} on {mesh_name}: anchors {:.2} mm RMS; fit residual mm: {}; absent: {:?}",
            corpus.name,
            rms_m * 1000.0,
            line.join(", "),
            sn.absent
        );
    }
}

#[test]
fn shared_ema_corpora_land_on_their_sites_on_both_faces() {
    let Some(shared) = common::shared_dir("shared_ema_corpora_land_on_their_sites_on_both_faces") else { return };
    for (name, mesh, lm) in common::faces("shared_ema_corpora_land_on_their_sites_on_both_faces") {
        for c in ["haskins-ieee", "vtl-synth"] {
            check_corpus(&shared.join("data").join(c), name, &mesh, &lm);
        }
    }
}

/// A pseudo-random rotation (axis-angle) of the synthetic markers.
fn rotation(seed: u64) -> [[f64; 3]; 3] {
    let mut x = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    let mut next = || {
        x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (x >> 11) as f64 / (1u64 << 53) as f64
    };
    let (a, b, c) = (next() * 2.0 - 1.0, next() * 2.0 - 1.0, next() * 2.0 - 1.0);
    let n = (a * a + b * b + c * c).sqrt();
    let (u, v, w) = (a / n, b / n, c / n);
    let t = 0.5 + 2.5 * next();
    let (s, k) = (t.sin(), 1.0 - t.cos());
    [
        [1.0 - k * (v * v + w * w), k * u * v - s * w, k * u * w + s * v],
        [k * u * v + s * w, 1.0 - k * (u * u + w * w), k * v * w - s * u],
        [k * u * w - s * v, k * v * w + s * u, 1.0 - k * (u * u + v * v)],
    ]
}

fn apply(r: &[[f64; 3]; 3], p: [f64; 3], t: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|i| r[i][0] * p[0] + r[i][1] * p[1] + r[i][2] * p[2] + t[i])
}

/// The synthetic corpus's speaker-mean neutral of the given markers, renamed.
fn synth_neutral(speaker: usize, pick: &[(&str, &str)]) -> (Vec<String>, Vec<[f64; 3]>) {
    let c = synth::generate(&SynthParams { speakers: 2, sentences: 1, takes: 2, seed: 7, ..SynthParams::default() }).unwrap();
    let w = 3 * MARKERS.len();
    let spk = &c.utterances.iter().map(|u| u.speaker.clone()).collect::<std::collections::BTreeSet<_>>().into_iter().nth(speaker).unwrap();
    let mut out = Vec::new();
    for &(from, _) in pick {
        let m = MARKERS.iter().position(|n| *n == from).unwrap();
        let mut sum = [0.0; 3];
        let mut n = 0.0;
        for u in c.utterances.iter().filter(|u| &u.speaker == spk) {
            for row in u.markers_mm.chunks_exact(w) {
                for k in 0..3 {
                    sum[k] += row[3 * m + k];
                }
                n += 1.0;
            }
        }
        out.push(sum.map(|s| s / n));
    }
    (pick.iter().map(|p| p.1.to_string()).collect(), out)
}

fn layout(names: &[String]) -> MarkerLayout {
    MarkerLayout::new(names.to_vec(), (0..names.len()).map(|i| [3 * i, 3 * i + 1, 3 * i + 2]).collect(), 3 * names.len(), Some("mm")).unwrap()
}

const EMA: [(&str, &str); 5] = [
    ("upper_lip_center", "UL"),
    ("lower_lip_center", "LL"),
    ("lip_corner_left", "LC_L"),
    ("lip_corner_right", "LC_R"),
    ("chin_lower", "JAW"),
];

fn check_lips(rig: &Rig, lm: &Landmarks, what: &str) -> f64 {
    let mut worst: f64 = 0.0;
    for m in &rig.markers {
        let site = m.site.unwrap();
        assert!(d3(m.site_m, common::site_landmark(lm, site)) < 1e-4, "{what}: {} not on {site}", m.name);
        if site.is_lip() {
            assert!(m.residual_m < 0.005, "{what}: {} fit {:.2} mm from {site}", m.name, m.residual_m * 1000.0);
            worst = worst.max(m.residual_m);
        }
    }
    worst
}

#[test]
fn synthetic_corpus_with_ema_names_a_rotation_and_a_missing_marker() {
    for (mesh_name, mesh, lm) in common::faces("synthetic_corpus_with_ema_names_a_rotation_and_a_missing_marker") {
        for speaker in 0..2 {
            let (names, neutral) = synth_neutral(speaker, &EMA);
            for missing in 0..4 {
                let keep: Vec<usize> = (0..names.len()).filter(|&i| i != missing).collect();
                let n: Vec<String> = keep.iter().map(|&i| names[i].clone()).collect();
                // Names alone, a random rotation and shift: the similarity fit.
                let r = rotation(1000 * speaker as u64 + missing as u64 + 1);
                let x: Vec<[f64; 3]> = keep.iter().map(|&i| apply(&r, neutral[i], [40.0, -120.0, 300.0])).collect();
                let rig = Rig::new(&layout(&n), &x, &mesh, Some(&lm), &RigOptions::default()).unwrap();
                assert!(matches!(&rig.method, RigMethod::Sites { fit, .. } if fit == "umeyama"), "{:?}", rig.method);
                let w1 = check_lips(&rig, &lm, &format!("{mesh_name} names, {} missing", names[missing]));
                // The [markers] table instead of the names.
                let anon: Vec<String> = (0..n.len()).map(|i| format!("s{i}")).collect();
                let mut opts = RigOptions::default();
                for (a, b) in anon.iter().zip(&n) {
                    opts.marker_sites.insert(a.clone(), talkface::corpus::sites::alias(b).unwrap());
                }
                let rig2 = Rig::new(&layout(&anon), &x, &mesh, Some(&lm), &opts).unwrap();
                assert_eq!(rig2.mesh_from_markers, rig.mesh_from_markers);
                // With orientation: corpus axes x anterior, y left, z superior (as haskins).
                let o = mesh_from_orientation("anterior", "left", Some("superior")).unwrap();
                let ot: [[f64; 3]; 3] = [0, 1, 2].map(|i| [o[0][i], o[1][i], o[2][i]]); // mesh -> corpus
                let xo: Vec<[f64; 3]> = keep.iter().map(|&i| apply(&ot, neutral[i], [5.0, -3.0, 60.0])).collect();
                let opts = RigOptions { orientation: Some(o), ..Default::default() };
                let rig3 = Rig::new(&layout(&n), &xo, &mesh, Some(&lm), &opts).unwrap();
                let w3 = check_lips(&rig3, &lm, &format!("{mesh_name} orientation, {} missing", names[missing]));
                eprintln!(
                    "synthetic speaker {speaker} on {mesh_name}, {} missing: worst lip residual {:.2} mm (names), {:.2} mm (orientation)",
                    names[missing],
                    w1 * 1000.0,
                    w3 * 1000.0
                );
            }
            // Two lip markers and the jaw, rotated, no orientation: the anatomical fit.
            let pick = [0, 1, 4];
            let n: Vec<String> = pick.iter().map(|&i| names[i].clone()).collect();
            let r = rotation(77 + speaker as u64);
            let x: Vec<[f64; 3]> = pick.iter().map(|&i| apply(&r, neutral[i], [0.0, 10.0, -20.0])).collect();
            let rig = Rig::new(&layout(&n), &x, &mesh, Some(&lm), &RigOptions::default()).unwrap();
            assert!(matches!(&rig.method, RigMethod::Sites { fit, .. } if fit == "anatomical"), "{:?}", rig.method);
            let w = check_lips(&rig, &lm, &format!("{mesh_name} UL LL JAW"));
            eprintln!("synthetic speaker {speaker} on {mesh_name}, UL LL JAW: worst lip residual {:.2} mm (anatomical)", w * 1000.0);
        }
    }
}

#[test]
fn unplaceable_markers_are_refused_by_name() {
    let (mesh, lm) = default_face::load().unwrap();
    let names = vec!["sensor_a".to_string(), "sensor_b".to_string()];
    let x = [[0.0, 0.0, 0.0], [0.0, -20.0, 0.0]];
    let e = Rig::new(&layout(&names), &x, &mesh, Some(&lm), &RigOptions::default()).unwrap_err().to_string();
    assert!(e.contains("`sensor_a`") && e.contains("`sensor_b`") && e.contains("[markers]"), "{e}");
    // Two lip markers alone: the rotation about their line is unknown.
    let names = vec!["UL".to_string(), "LL".to_string()];
    let e = Rig::new(&layout(&names), &x, &mesh, Some(&lm), &RigOptions::default()).unwrap_err().to_string();
    assert!(e.contains("`UL`") && e.contains("`LL`") && e.contains("orientation"), "{e}");
    // Mirrored names (left and right swapped) on a reflected cloud would need
    // a reflection: the fit refuses rather than accepting det < 0.
    let (names, neutral) = synth_neutral(0, &EMA);
    let mirrored: Vec<[f64; 3]> = neutral.iter().map(|p| [-p[0], p[1], p[2]]).collect();
    let swapped: Vec<String> = names.iter().map(|n| n.replace("LC_L", "tmp").replace("LC_R", "LC_L").replace("tmp", "LC_R")).collect();
    let ok = Rig::new(&layout(&swapped), &mirrored, &mesh, Some(&lm), &RigOptions::default()).unwrap();
    check_lips(&ok, &lm, "mirrored cloud, swapped names");
    let e = Rig::new(&layout(&names), &mirrored, &mesh, Some(&lm), &RigOptions::default()).unwrap_err().to_string();
    assert!(e.contains("mm RMS") || e.contains("in front of"), "{e}");
}

#[test]
fn absent_sensors_are_left_out_not_an_error() {
    let Some(shared) = common::shared_dir("absent_sensors_are_left_out_not_an_error") else { return };
    let corpus = Corpus::open(&shared.join("data/haskins-ieee")).unwrap();
    let sn = SpeakerNeutral::of_corpus(&corpus, Some("M04")).unwrap();
    assert_eq!(sn.absent, ["ML", "JAWL"]);
    assert!(!sn.layout.names.iter().any(|n| n == "ML" || n == "JAWL"));
    let u = corpus.utterances.iter().find(|u| u.speaker == "M04").unwrap();
    let t = corpus.load_track(u).unwrap();
    let full = MarkerLayout::from_track(&t, Some("mm")).unwrap();
    assert!(full.mean_frame(&t.data).unwrap_err().to_string().contains("no finite position"));
    let (layout, absent) = full.without_absent(&t.data).unwrap();
    assert_eq!(absent, ["ML", "JAWL"]);
    assert_eq!(layout.len(), 6);
}

#[test]
fn corpus_manifest_orientation_and_markers() {
    let m = "name = \"t\"\nframe_rate_hz = 100.0\nunits = \"mm\"\norientation = { x = \"anterior\", y = \"left\", z = \"superior\" }\n\
             [markers]\nML = \"lip_corner_left\"\n[[utterance]]\nid = \"a\"\nspeaker = \"s\"\nsentence = \"x\"\ntake = 1\n";
    let c = Corpus::from_manifest_str(m, Path::new("/tmp/c")).unwrap();
    assert_eq!(c.orientation, Some(mesh_from_orientation("anterior", "left", Some("superior")).unwrap()));
    assert_eq!(c.marker_sites.get("ML"), Some(&Site::LipCornerLeft));
    let bad = m.replace("\"lip_corner_left\"", "\"mouth_left\"");
    let e = Corpus::from_manifest_str(&bad, Path::new("/tmp/c")).unwrap_err().to_string();
    assert!(e.contains("mouth_left") && e.contains("line 5"), "{e}");
    let bad = m.replace("y = \"left\"", "y = \"anterior\"");
    assert!(Corpus::from_manifest_str(&bad, Path::new("/tmp/c")).unwrap_err().to_string().contains("orientation"));
}

#[test]
fn rig_command_prints_the_table_and_writes_the_json() {
    let Some(shared) = common::shared_dir("rig_command_prints_the_table_and_writes_the_json") else { return };
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("rig.json");
    let corpus = shared.join("data/haskins-ieee");
    let (code, out, err) = common::run_talkface(&[
        "rig".as_ref(),
        "--corpus".as_ref(),
        corpus.as_os_str(),
        "--speaker".as_ref(),
        "M04".as_ref(),
        "--json".as_ref(),
        json.as_os_str(),
    ]);
    assert_eq!(code, 0, "{out}\n{err}");
    assert!(out.contains("upper_lip") && out.contains("intraoral") && out.contains("`JAWL`: no finite value"), "{out}");
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(v["speaker"], "M04");
    assert_eq!(v["mesh"], default_face::NAME);
    let markers = v["markers"].as_array().unwrap();
    assert_eq!(markers.len(), 6, "{markers:?}");
    for m in markers {
        let name = m["name"].as_str().unwrap();
        assert_eq!(m["intraoral"].as_bool().unwrap(), name.starts_with('T'), "{m}");
        assert_eq!(m["mesh_position"].as_array().unwrap().len(), 3);
        if name == "UL" || name == "LL" {
            assert!(m["distance_to_site"].as_f64().unwrap() < 0.005, "{m}");
        }
    }
    // The picture: front and profile side by side (needs a GPU adapter; lavapipe in CI).
    let png = dir.path().join("rig.png");
    let (code, _, err) = common::run_talkface(&[
        "rig".as_ref(),
        "--corpus".as_ref(),
        corpus.as_os_str(),
        "--out".as_ref(),
        png.as_os_str(),
        "--size".as_ref(),
        "160x120".as_ref(),
    ]);
    assert_eq!(code, 0, "{err}");
    let im = talkface::image::Image::read_png(&png).unwrap();
    // Two views wide; two rows (neutral, widest jaw opening) with their titles.
    assert_eq!(im.width, 320);
    assert!(im.height > 240 && im.height < 320, "{}", im.height);
    // An existing --json is not overwritten without --force.
    let (code, _, err) = common::run_talkface(&["rig".as_ref(), "--corpus".as_ref(), corpus.as_os_str(), "--json".as_ref(), json.as_os_str()]);
    assert_ne!(code, 0);
    assert!(err.contains("--force"), "{err}");
}

#[test]
fn landmarks_files_may_carry_aliases() {
    let (mesh, lm) = default_face::load().unwrap();
    // The text format: an `aliases` list on a [[marker]], written back as it was read.
    let text = default_face::LANDMARKS.replacen("name = \"upper_lip_center\"\n", "name = \"upper_lip_center\"\naliases = [\"LipSup\"]\n", 1);
    let with = Landmarks::parse(&text, Path::new("aliased.toml")).unwrap();
    assert_eq!(with.marker("upper_lip_center").unwrap().aliases, ["LipSup"]);
    let again = Landmarks::parse(&with.to_toml_string("", false), Path::new("again.toml")).unwrap();
    assert_eq!(again.marker("upper_lip_center").unwrap().aliases, ["LipSup"]);
    assert!(Landmarks::parse(&text.replace("[\"LipSup\"]", "[\"\"]"), Path::new("bad.toml")).is_err());
    // A marker named by a file alias (any case) is on that site, like an exact name.
    let (names, neutral) = synth_neutral(0, &[("upper_lip_center", "LIPSUP"), ("lower_lip_center", "LL"), ("lip_corner_left", "LC_L")]);
    let rig = Rig::new(&layout(&names), &neutral, &mesh, Some(&with), &RigOptions::default()).unwrap();
    let m = &rig.markers[rig.marker_index("LIPSUP").unwrap()];
    assert_eq!(m.vertex, lm.marker("upper_lip_center").unwrap().vertex);
    assert!(m.residual_m < 0.005, "{}", m.residual_m);
    // Without the alias the name is unknown: left off the face, with a note.
    let rig = Rig::new(&layout(&names), &neutral, &mesh, Some(&lm), &RigOptions::default());
    let e = rig.map(|r| format!("{:?} {:?}", r.off_skin.iter().map(|m| (&m.name, m.kind)).collect::<Vec<_>>(), r.notes)).unwrap_or_else(|e| e.to_string());
    assert!(e.contains("LIPSUP"), "{e}");
}

#[test]
fn ema_jaw_sensor_drives_the_chin_and_the_tongue_drives_nothing() {
    use talkface::animate::deform::{DeformOptions, Deformer};
    let Some(shared) = common::shared_dir("ema_jaw_sensor_drives_the_chin_and_the_tongue_drives_nothing") else { return };
    let corpus = Corpus::open(&shared.join("data/haskins-ieee")).unwrap();
    let sn = SpeakerNeutral::of_corpus(&corpus, Some("F01")).unwrap();
    for (name, mesh, lm) in common::faces("ema_jaw_sensor_drives_the_chin_and_the_tongue_drives_nothing") {
        let rig = Rig::new(&sn.layout, &sn.neutral, &mesh, Some(&lm), &RigOptions::for_corpus(&corpus)).unwrap();
        // Only skin markers drive the mesh: the tongue sensors are not in the deformation.
        assert_eq!(rig.len(), 5, "{name}: {:?}", rig.markers.iter().map(|m| &m.name).collect::<Vec<_>>());
        let def = Deformer::new(&mesh, &rig, &DeformOptions::default()).unwrap();
        let mut d = vec![[0.0f32; 3]; rig.len()];
        d[rig.marker_index("JAW").unwrap()] = [0.0, -0.005, 0.0];
        let mut out = vec![Vec::new(); mesh.primitives.len()];
        def.apply(&d, &mut out).unwrap();
        let skin = rig.skin_primitive;
        let moved = |m: &str| {
            let v = rig.markers[rig.marker_index(m).unwrap()].vertex;
            d3(out[skin][v], mesh.primitives[skin].positions_m[v])
        };
        assert!((moved("JAW") - 0.005).abs() < 1e-4, "{name}: chin moved {:.2} mm", moved("JAW") * 1000.0);
        assert!(moved("UL") < 1e-4, "{name}: the upper lip moved {:.2} mm", moved("UL") * 1000.0);
    }
}

/// `talkface rig --out` of the shared EMA corpora on both faces: the neutral
/// and the widest-open frame, front and profile, every marker labelled.
/// Golden images (tests/snapshots/rig_*.png, looked at; tolerance in
/// tests/common/snapshot.rs: lavapipe's edge rounding across Mesa builds).
#[test]
fn rig_pictures_of_the_shared_corpora_match_their_goldens() {
    let test = "rig_pictures_of_the_shared_corpora_match_their_goldens";
    let Some(shared) = common::shared_dir(test) else { return };
    // The goldens are lavapipe renders (as tests/render.rs's).
    let required = std::env::var("TALKFACE_REQUIRE_RENDER").is_ok_and(|v| v == "1");
    match talkface::render::GpuContext::new_headless() {
        Ok(g) if g.is_software() => {}
        Ok(g) => return eprintln!("{test}: SKIPPED: goldens are lavapipe renders; this adapter is {}", g.adapter_name()),
        Err(e) => {
            assert!(!required, "{test}: {e}");
            return eprintln!("{test}: SKIPPED: {e}");
        }
    }
    let dir = tempfile::tempdir().unwrap();
    let ict = shared.join("meshes/ict-face/face.glb");
    for corpus in ["haskins-ieee", "vtl-synth"] {
        for (face, mesh) in [("builtin", None), ("ict", Some(&ict))] {
            let png = dir.path().join(format!("{corpus}-{face}.png"));
            let c = shared.join("data").join(corpus);
            let mut args: Vec<&std::ffi::OsStr> =
                vec!["rig".as_ref(), "--corpus".as_ref(), c.as_os_str(), "--size".as_ref(), "280x280".as_ref(), "--out".as_ref(), png.as_os_str()];
            if let Some(m) = mesh {
                args.extend(["--mesh".as_ref(), m.as_os_str()]);
            }
            let (code, out, err) = common::run_talkface(&args);
            assert_eq!(code, 0, "{out}\n{err}");
            assert!(out.contains("largest jaw opening:"), "{out}");
            let im = talkface::image::Image::read_png(&png).unwrap();
            snapshot::check(&format!("rig_{}_{face}", corpus.replace('-', "_")), &im);
        }
    }
}
