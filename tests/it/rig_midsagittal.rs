//! 2D midsagittal marker data (`NAME_x, NAME_y` only, as in MOCHA-TIMIT's
//! EMA) is placed in the face's midline plane: with the corpus's
//! `orientation` (x and y only) and with names alone, on both faces.

use crate::common;

use std::path::Path;

use talkface::corpus::Corpus;
use talkface::mesh::io::landmarks::Landmarks;
use talkface::animate::rig::{MIDLINE, MarkerLayout, OffSkinKind, Rig, RigMethod, RigOptions, RigState, SpeakerNeutral};
use talkface::corpus::sites::{Site, mesh_from_orientation};

use talkface::synth::{self, MARKERS, SynthParams};



fn d3(a: [f32; 3], b: [f32; 3]) -> f64 {
    (0..3).map(|k| f64::from(a[k] - b[k]).powi(2)).sum::<f64>().sqrt()
}

/// The mesh x of the face's midline: the lip centres' landmarks (both faces
/// are symmetric, so this is also their nose's and chin's x within a mm).
fn midline_x(lm: &Landmarks) -> f64 {
    (f64::from(common::site_landmark(lm, Site::UpperLip)[0]) + f64::from(common::site_landmark(lm, Site::LowerLip)[0])) / 2.0
}

/// Every marker, on the skin or inside the mouth, lies in the midline plane,
/// the lips' fit residual is under `lip_bound_m`, and a frame's motion stays in the plane.
fn check_midline(rig: &Rig, lm: &Landmarks, lip_bound_m: f64, what: &str) {
    let RigMethod::Sites { .. } = &rig.method else { panic!("{what}: {:?}", rig.method) };
    assert!(rig.notes.iter().any(|n| n.contains("midline")), "{what}: {:?}", rig.notes);
    let x0 = rig.mesh_from_markers.apply_point([0.0; 3])[0];
    for m in &rig.markers {
        let p = rig.mesh_from_markers.apply_point(m.neutral);
        assert!((p[0] - x0).abs() < 1e-9, "{what}: {} at x {} (plane at {x0})", m.name, p[0]);
        let site = m.site.unwrap_or_else(|| panic!("{what}: {} has no site", m.name));
        assert!(d3(m.site_m, common::site_landmark(lm, site)) < 1e-4, "{what}: {} not on {site}", m.name);
        if site.is_lip() {
            assert!(m.residual_m < lip_bound_m, "{what}: {} fit {:.2} mm from {site}", m.name, m.residual_m * 1000.0);
        }
    }
    assert!((x0 - midline_x(lm)).abs() < 0.002, "{what}: plane at x {:.1} mm, midline {:.1} mm", x0 * 1e3, midline_x(lm) * 1e3);
    for m in &rig.off_skin {
        assert!((m.position_m[0] - x0).abs() < 1e-9, "{what}: {} off the plane", m.name);
    }
    // Motion in the data plane stays in the mesh's midline plane.
    let width = rig.width;
    let mut row = vec![0.0; width];
    for m in &rig.markers {
        row[m.columns[0]] = m.neutral[0] + 3.0;
        row[m.columns[1]] = m.neutral[1] - 2.0;
        assert_eq!(m.columns[2], MIDLINE);
    }
    let d = rig.displacements_m(&row, &mut RigState::new(rig)).unwrap();
    for (m, d) in rig.markers.iter().zip(&d) {
        assert!(d[0].abs() < 1e-9, "{what}: {} moves {:.3} mm sideways", m.name, d[0] * 1000.0);
        assert!(d[1].abs() + d[2].abs() > 1e-4, "{what}: {} does not move", m.name);
    }
}

/// The synthetic corpus's mean markers in its mesh axes (x left, y up, z
/// forward, mm), seen from the side: (anterior, superior), turned by `deg`
/// in the plane and shifted, optionally mirrored (x = posterior).
fn sagittal(names: &[(&str, &str)], deg: f64, mirror: bool) -> (MarkerLayout, Vec<[f64; 3]>) {
    let c = synth::generate(&SynthParams { speakers: 1, sentences: 1, takes: 2, seed: 3, ..SynthParams::default() }).unwrap();
    let w = 3 * MARKERS.len();
    let (s, k) = deg.to_radians().sin_cos();
    let mut out = Vec::new();
    for &(from, _) in names {
        let m = MARKERS.iter().position(|n| *n == from).unwrap();
        let rows: Vec<&[f64]> = c.utterances.iter().flat_map(|u| u.markers_mm.chunks_exact(w)).collect();
        let mean = |a: usize| rows.iter().map(|r| r[3 * m + a]).sum::<f64>() / rows.len() as f64;
        let (ant, sup) = (if mirror { -mean(2) } else { mean(2) }, mean(1));
        out.push([k * ant - s * sup + 12.0, s * ant + k * sup - 40.0, 0.0]);
    }
    let n = names.len();
    let layout = MarkerLayout::new(
        names.iter().map(|p| p.1.to_string()).collect(),
        (0..n).map(|i| [2 * i, 2 * i + 1, MIDLINE]).collect(),
        2 * n,
        Some("mm"),
    )
    .unwrap();
    assert!(layout.is_midsagittal());
    (layout, out)
}

const MIDSAGITTAL: [(&str, &str); 3] = [("upper_lip_center", "UL"), ("lower_lip_center", "LL"), ("chin_lower", "JAW")];

#[test]
fn synthetic_midsagittal_markers_land_in_the_midline_plane() {
    for (face, mesh, lm) in common::faces("synthetic_midsagittal_markers_land_in_the_midline_plane") {
        // With the orientation (x anterior, y superior; no z): no rotation to find.
        let (layout, x) = sagittal(&MIDSAGITTAL, 0.0, false);
        let opts = RigOptions { orientation: Some(mesh_from_orientation("anterior", "superior", None).unwrap()), ..Default::default() };
        let rig = Rig::new(&layout, &x, &mesh, Some(&lm), &opts).unwrap();
        assert!(matches!(&rig.method, RigMethod::Sites { fit, .. } if fit == "orientation"), "{:?}", rig.method);
        check_midline(&rig, &lm, 0.005, &format!("{face}, orientation"));
        // x/y data in another plane (frontal: x left, y superior) is refused, naming the markers.
        let opts = RigOptions { orientation: Some(mesh_from_orientation("left", "superior", None).unwrap()), ..Default::default() };
        let e = Rig::new(&layout, &x, &mesh, Some(&lm), &opts).unwrap_err().to_string();
        assert!(e.contains("`UL`") && e.contains("midsagittal"), "{e}");
        // Names alone, the plane turned and mirrored: the anatomical fit (two
        // lip anchors and the jaw behind them) finds it.
        for (deg, mirror) in [(25.0, false), (-40.0, true), (170.0, false)] {
            let (layout, x) = sagittal(&MIDSAGITTAL, deg, mirror);
            let rig = Rig::new(&layout, &x, &mesh, Some(&lm), &RigOptions::default()).unwrap();
            check_midline(&rig, &lm, 0.005, &format!("{face}, names, {deg}° mirror {mirror}"));
        }
    }
}

/// A MOCHA-style copy of haskins-ieee in `dir`: each sensor's anterior and
/// superior coordinates only (`_x`, `_y`), the orientation without z when
/// `orientation`, and a region that names a 2D marker's columns.
fn write_2d_corpus(shared: &Path, dir: &Path, orientation: bool) {
    let src = shared.join("data/haskins-ieee");
    let manifest = std::fs::read_to_string(src.join("corpus.toml")).unwrap();
    let o = if orientation { "orientation = { x = \"anterior\", y = \"superior\" }" } else { "" };
    let manifest = manifest
        .replace("orientation = { x = \"anterior\", y = \"left\", z = \"superior\" }", o)
        .replace("tongue = [\"TT\", \"TB\", \"TR\"]", "tongue = [\"TT_x\", \"TT_y\", \"TB\", \"TR\"]");
    std::fs::write(dir.join("corpus.toml"), manifest).unwrap();
    std::os::unix::fs::symlink(src.join("audio"), dir.join("audio")).unwrap();
    std::fs::create_dir(dir.join("tracks")).unwrap();
    for e in std::fs::read_dir(src.join("tracks")).unwrap() {
        let p = e.unwrap().path();
        let text = std::fs::read_to_string(&p).unwrap();
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        // Keep time, every `_x` (anterior) and `_z` (superior, renamed `_y`).
        let keep: Vec<usize> = (0..header.len()).filter(|&i| i == 0 || header[i].ends_with("_x") || header[i].ends_with("_z")).collect();
        let mut out = keep.iter().map(|&i| header[i].replace("_z", "_y")).collect::<Vec<_>>().join(",") + "\n";
        for l in lines {
            let f: Vec<&str> = l.split(',').collect();
            out += &(keep.iter().map(|&i| f[i]).collect::<Vec<_>>().join(",") + "\n");
        }
        std::fs::write(dir.join("tracks").join(p.file_name().unwrap()), out).unwrap();
    }
}

#[test]
fn a_midsagittal_copy_of_haskins_is_placed_on_the_midline() {
    let test = "a_midsagittal_copy_of_haskins_is_placed_on_the_midline";
    let Some(shared) = common::shared_dir(test) else { return };
    for orientation in [true, false] {
        let tmp = tempfile::tempdir().unwrap();
        write_2d_corpus(&shared, tmp.path(), orientation);
        let corpus = Corpus::open(tmp.path()).unwrap();
        for speaker in corpus.speakers() {
            let sn = SpeakerNeutral::of_corpus(&corpus, Some(&speaker)).unwrap();
            assert!(sn.layout.is_midsagittal(), "{speaker}");
            for (face, mesh, lm) in common::faces(test) {
                let what = format!("haskins 2D {speaker} on {face}, orientation {orientation}");
                let rig = Rig::new(&sn.layout, &sn.neutral, &mesh, Some(&lm), &RigOptions::for_corpus(&corpus))
                    .unwrap_or_else(|e| panic!("{what}: {e}"));
                // ML and JAWL (a lip corner, the jaw's side) are off the midline: in 2D
                // they drive their sites' sagittal motion; the midline sites are checked.
                // A speaker's lips are not the mesh's: the bound of rig_sites.rs's real corpora.
                let mid: Vec<_> = rig.markers.iter().filter(|m| !["ML", "JAWL"].contains(&m.name.as_str())).cloned().collect();
                check_midline(&Rig { markers: mid, ..rig.clone() }, &lm, 0.015, &what);
                // The whole deformation (skin and tongue) runs on 2D rows.
                let mut anim = talkface::animate::Animator::from_rig(mesh.clone(), rig.clone(), Default::default()).unwrap();
                let take = corpus.utterances.iter().find(|u| u.speaker == speaker).unwrap();
                let t = corpus.load_track(take).unwrap();
                let mut pose = talkface::animate::Pose::default();
                let mut state = anim.state();
                for f in (0..t.frames()).step_by(25) {
                    anim.pose_into(t.row(f), &mut state, &mut pose).unwrap();
                    assert!(pose.positions.iter().flatten().flatten().all(|v| v.is_finite()), "{what}: frame {f}");
                }
                for m in rig.off_skin.iter().filter(|m| m.name.starts_with('T')) {
                    assert_eq!(m.kind, OffSkinKind::Intraoral, "{what}: {}", m.name);
                    assert!(m.position_m[2] < f64::from(common::site_landmark(&lm, Site::UpperLip)[2]), "{what}: {} in front of the lips", m.name);
                }
            }
        }
        // The region naming `TT_x`, `TT_y` (a 2D marker's columns) is scored on those columns.
        let d = talkface::pipeline::SpeakerData::load(&corpus, "F01", &Default::default(), talkface::corpus::HoldOut::Largest).unwrap();
        let tongue = d.meta.regions.iter().find(|r| r.name == "tongue").unwrap();
        let names: Vec<&str> = tongue.columns.iter().map(|&c| d.meta.columns[c].as_str()).collect();
        assert_eq!(names, ["TT_x", "TT_y", "TB_x", "TB_y", "TR_x", "TR_y"]);
    }
}

#[test]
fn rig_command_places_midsagittal_data_on_the_midline() {
    let test = "rig_command_places_midsagittal_data_on_the_midline";
    let Some(shared) = common::shared_dir(test) else { return };
    let tmp = tempfile::tempdir().unwrap();
    let corpus = tmp.path().join("c");
    std::fs::create_dir(&corpus).unwrap();
    write_2d_corpus(&shared, &corpus, true);
    let json = tmp.path().join("rig.json");
    let (code, out, err) = common::run_talkface(&["rig".as_ref(), "--corpus".as_ref(), corpus.as_os_str(), "--json".as_ref(), json.as_os_str()]);
    assert_eq!(code, 0, "{out}\n{err}");
    assert!(out.contains("midline"), "{out}");
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    // The midline sites and the tongue sensors share one x (ML's site is the lip corner's vertex).
    let xs: Vec<f64> = v["markers"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|m| ["UL", "LL", "TT", "TB", "TR"].contains(&m["name"].as_str().unwrap()))
        .map(|m| m["mesh_position"][0].as_f64().unwrap())
        .collect();
    assert!(xs.len() == 5 && xs.iter().all(|x| (x - xs[0]).abs() < 0.002), "{xs:?}");
}
