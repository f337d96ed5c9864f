//! The marker rig (markers ↔ mesh sites, `mesh_from_markers`) and the
//! marker-driven deformation (geodesic RBF weights, jaw-following parts,
//! normals, GPU influences, NNLS morph fitting).

use crate::common;

use std::path::PathBuf;

use talkface::animate::deform::nnls::nnls;
use talkface::animate::deform::{DeformOptions, Deformer, MorphFitOptions, MorphFitter, PartMode, Polynomial};
use talkface::mesh::io::landmarks::Landmarks;
use talkface::animate::rig::{MarkerLayout, Rig, RigMethod, RigMode, RigOptions, RigState};
use talkface::mesh::io::gltf;
use talkface::mesh::CpuMesh;
use talkface::synth::{MARKERS, NEUTRAL_MM};

fn manifest() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn face() -> (CpuMesh, Landmarks) {
    let m = manifest();
    (gltf::load(&m.join("assets/default_face.glb")).unwrap(), Landmarks::load(&m.join("assets/default_face.landmarks.toml")).unwrap())
}

fn ict(test: &str) -> Option<(CpuMesh, Landmarks)> {
    let dir = common::shared_dir(test)?.join("meshes/ict-face");
    if !dir.join("face.glb").is_file() {
        if std::env::var("TALKFACE_REQUIRE_SHARED").is_ok_and(|v| v == "1") {
            panic!("{test}: TALKFACE_REQUIRE_SHARED=1 but {} is missing", dir.join("face.glb").display());
        }
        eprintln!("{test}: SKIPPED: no {}", dir.join("face.glb").display());
        return None;
    }
    Some((gltf::load(&dir.join("face.glb")).unwrap(), Landmarks::load(&dir.join("landmarks.toml")).unwrap()))
}

/// The synthetic corpus's layout: 12 markers, `NAME_x, NAME_y, NAME_z` in order, mm.
fn synth_layout(names: &[String]) -> MarkerLayout {
    let cols = (0..names.len()).map(|i| [3 * i, 3 * i + 1, 3 * i + 2]).collect();
    MarkerLayout::new(names.to_vec(), cols, 3 * names.len(), Some("mm")).unwrap()
}

fn synth_names() -> Vec<String> {
    MARKERS.iter().map(|s| s.to_string()).collect()
}

fn neutral() -> Vec<[f64; 3]> {
    NEUTRAL_MM.to_vec()
}

fn row_of(markers: &[[f64; 3]]) -> Vec<f64> {
    markers.iter().flatten().copied().collect()
}

fn dist(a: [f32; 3], b: [f32; 3]) -> f32 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

fn landmark_rig(mesh: &CpuMesh, lm: &Landmarks) -> Rig {
    let names = synth_names();
    Rig::from_landmarks(&synth_layout(&names), &neutral(), mesh, lm).unwrap()
}

/// The deformed skin positions for displacement `d` of marker `name` alone.
fn move_one(def: &Deformer, rig: &Rig, name: &str, d: [f32; 3]) -> Vec<Vec<[f32; 3]>> {
    let mut disp = vec![[0.0f32; 3]; rig.len()];
    disp[rig.marker_index(name).unwrap()] = d;
    let mut out = vec![Vec::new(); def.primitives()];
    def.apply(&disp, &mut out).unwrap();
    out
}

#[test]
fn synth_rig_on_the_default_face_is_mm_to_m_with_no_rotation() {
    let (mesh, lm) = face();
    let rig = landmark_rig(&mesh, &lm);
    assert!(matches!(rig.method, RigMethod::Landmarks { .. }));
    let t = rig.mesh_from_markers;
    eprintln!("landmarks rig: scale {:.6}, rotation {:.3}°, translation {:?} m", t.scale, t.rotation_angle_deg(), t.translation);
    assert!((t.scale / 0.001 - 1.0).abs() < 0.02, "scale {}", t.scale);
    assert!(t.rotation_angle_deg() < 1.0, "rotation {}°", t.rotation_angle_deg());
    assert!(t.translation.iter().all(|v| v.abs() < 0.002), "{:?}", t.translation);
    for m in &rig.markers {
        assert_eq!(m.vertex, lm.marker(&m.name).unwrap().vertex, "{}", m.name);
        assert!(m.named_site && m.residual_m < 0.003, "{} residual {}", m.name, m.residual_m);
    }
    // The rig is plain data: it survives JSON.
    let json = serde_json::to_string(&rig).unwrap();
    let back: Rig = serde_json::from_str(&json).unwrap();
    assert_eq!(back, rig);
}

#[test]
fn cloud_alignment_without_names() {
    let (mesh, lm) = face();
    let anon: Vec<String> = (1..=12).map(|i| format!("M{i}")).collect();
    let rig = Rig::new(&synth_layout(&anon), &neutral(), &mesh, Some(&lm), &RigOptions::default()).unwrap();
    assert_eq!(rig.method, RigMethod::Cloud);
    let t = rig.mesh_from_markers;
    assert_eq!(t.scale, 0.001);
    assert_eq!(t.rotation_angle_deg(), 0.0);
    assert!(t.translation.iter().all(|v| v.abs() < 0.002), "{:?}", t.translation);
    let skin = &mesh.primitives[rig.skin_primitive].positions_m;
    for (m, name) in rig.markers.iter().zip(MARKERS) {
        let named = lm.marker(name).unwrap();
        let d = dist(skin[m.vertex], named.position_m);
        assert!(d < 0.003, "{name} snapped {:.2} mm from its named site", d * 1000.0);
    }

    // Shifted by (20, -30, 15) mm with unknown units: the scale is guessed,
    // ICP finds the face again.
    let shifted: Vec<[f64; 3]> = neutral().iter().map(|p| [p[0] + 20.0, p[1] - 30.0, p[2] + 15.0]).collect();
    let mut layout = synth_layout(&anon);
    layout.metres_per_unit = None;
    let rig = Rig::new(&layout, &shifted, &mesh, None, &RigOptions::default()).unwrap();
    let t = rig.mesh_from_markers;
    eprintln!("shifted cloud: translation {:?} m, notes {:?}", t.translation, rig.notes);
    assert_eq!(t.scale, 0.001);
    let want = [-0.020, 0.030, -0.015];
    assert!((0..3).all(|k| (t.translation[k] - want[k]).abs() < 0.003), "{:?}", t.translation);
    for (m, name) in rig.markers.iter().zip(MARKERS) {
        let d = dist(skin[m.vertex], lm.marker(name).unwrap().position_m);
        assert!(d < 0.005, "{name} snapped {:.2} mm from its named site", d * 1000.0);
    }
}

#[test]
fn partial_names_fit_on_the_matches_and_snap_the_rest() {
    let (mesh, lm) = face();
    let mut names = synth_names();
    for n in names.iter_mut().skip(8) {
        n.insert_str(0, "x_"); // the corners and cheeks lose their names
    }
    let rig = Rig::new(&synth_layout(&names), &neutral(), &mesh, Some(&lm), &RigOptions::default()).unwrap();
    let RigMethod::Procrustes { matched, .. } = &rig.method else { panic!("{:?}", rig.method) };
    assert_eq!(matched.len(), 8);
    assert!((rig.mesh_from_markers.scale / 0.001 - 1.0).abs() < 0.03);
    let skin = &mesh.primitives[rig.skin_primitive].positions_m;
    for (m, name) in rig.markers.iter().zip(MARKERS) {
        assert_eq!(m.named_site, !m.name.starts_with("x_"));
        let d = dist(skin[m.vertex], lm.marker(name).unwrap().position_m);
        assert!(d < 0.003, "{name}: {:.2} mm", d * 1000.0);
    }
    // Align mode snaps every marker, named or not.
    let opts = RigOptions { mode: RigMode::Align, ..Default::default() };
    let rig = Rig::new(&synth_layout(&synth_names()), &neutral(), &mesh, Some(&lm), &opts).unwrap();
    assert!(rig.markers.iter().all(|m| !m.named_site));
}

#[test]
fn lower_lip_marker_moves_the_lower_lip_not_the_upper() {
    let (mesh, lm) = face();
    let rig = landmark_rig(&mesh, &lm);
    let def = Deformer::new(&mesh, &rig, &DeformOptions::default()).unwrap();
    eprintln!("face.glb deformer: {:?}", def.stats());
    check_lip_separation(&mesh, &rig, &def, "face.glb");
}

fn check_lip_separation(mesh: &CpuMesh, rig: &Rig, def: &Deformer, what: &str) {
    let skin = rig.skin_primitive;
    let pos = &mesh.primitives[skin].positions_m;
    let d = [0.0, -0.005, 0.0]; // 5 mm down
    let out = move_one(def, rig, "lower_lip_center", d);
    let moved = |v: usize| dist(out[skin][v], pos[v]);
    let ll = &rig.markers[rig.marker_index("lower_lip_center").unwrap()];
    let ul = &rig.markers[rig.marker_index("upper_lip_center").unwrap()];
    assert!((moved(ll.vertex) - 0.005).abs() < 1e-7, "{what}: the marker's own vertex moved {}", moved(ll.vertex));
    assert!(moved(ul.vertex) < 0.05 * 0.005, "{what}: upper_lip_center moved {} m", moved(ul.vertex));
    // The upper lip around its marker, and the lower lip around its marker.
    let near = |site: [f32; 3], r: f32| (0..pos.len()).filter(move |&v| dist(pos[v], site) < r);
    let upper_max = near(ul.site_m, 0.006).map(moved).fold(0.0f32, f32::max);
    let lower_min = near(ll.site_m, 0.003).map(moved).fold(f32::INFINITY, f32::min);
    eprintln!(
        "{what}: lower_lip_center 5 mm down: its vertex {:.3} mm, upper_lip_center vertex {:.4} mm, \
         upper lip within 6 mm of its marker at most {:.4} mm, lower lip within 3 mm at least {:.3} mm",
        moved(ll.vertex) * 1e3,
        moved(ul.vertex) * 1e3,
        upper_max * 1e3,
        lower_min * 1e3
    );
    assert!(upper_max < 0.05 * 0.005, "{what}: the upper lip moved {upper_max} m");
    // The chin markers (with their wider support) do not reach the upper lip either.
    for chin in ["chin_upper", "chin_lower"] {
        let out = move_one(def, rig, chin, d);
        let m = near(ul.site_m, 0.006).map(|v| dist(out[skin][v], pos[v])).fold(0.0f32, f32::max);
        assert!(m < 0.05 * 0.005, "{what}: {chin} moved the upper lip {m} m");
    }
    assert!(lower_min > 0.5 * 0.005, "{what}: the lower lip next to its marker moved only {lower_min} m");
}

#[test]
fn markers_move_exactly_far_vertices_not_at_all_and_zero_is_neutral() {
    let (mesh, lm) = face();
    let rig = landmark_rig(&mesh, &lm);
    let def = Deformer::new(&mesh, &rig, &DeformOptions::default()).unwrap();
    check_interpolation(&mesh, &rig, &def, 0.035, 0.06);
}

fn check_interpolation(mesh: &CpuMesh, rig: &Rig, def: &Deformer, radius: f32, jaw_radius: f32) {
    let skin = rig.skin_primitive;
    let pos = &mesh.primitives[skin].positions_m;
    let n = mesh.primitives.len();
    // Zero displacement: the neutral mesh, bit for bit, normals included.
    let mut p = vec![Vec::new(); n];
    let mut nr = vec![Vec::new(); n];
    def.apply_with_normals(&vec![[0.0; 3]; rig.len()], &mut p, &mut nr).unwrap();
    for (i, prim) in mesh.primitives.iter().enumerate() {
        assert_eq!(p[i], prim.positions_m, "primitive {i} positions");
        assert_eq!(nr[i], prim.normals, "primitive {i} normals");
    }
    // Every marker at once, different directions.
    let disp: Vec<[f32; 3]> = (0..rig.len())
        .map(|j| {
            let a = j as f32 * 0.7;
            [0.003 * a.cos(), -0.004 + 0.001 * a.sin(), 0.002 * (a * 1.3).sin()]
        })
        .collect();
    def.apply_with_normals(&disp, &mut p, &mut nr).unwrap();
    for (j, m) in rig.markers.iter().enumerate() {
        for v in 0..pos.len() {
            if pos[v] == pos[m.vertex] {
                // The site and its seam duplicates.
                let got = [0, 1, 2].map(|k| p[skin][v][k] - pos[v][k]);
                assert!((0..3).all(|k| (got[k] - disp[j][k]).abs() < 1e-8), "{}: moved {got:?}, wanted {:?}", m.name, disp[j]);
            }
        }
    }
    // Farther than R (in space, so also along the surface) from every site: still.
    let sites = rig.sites_m();
    let radii: Vec<f32> = rig.markers.iter().map(|m| if m.name.starts_with("chin") { jaw_radius } else { radius }).collect();
    let mut far = 0;
    for v in 0..pos.len() {
        if sites.iter().zip(&radii).all(|(s, r)| dist(pos[v], *s) > *r) {
            assert_eq!(p[skin][v], pos[v], "vertex {v} is far from every marker but moved");
            far += 1;
        }
    }
    assert!(far > pos.len() / 2);
    // The forehead in particular.
    let forehead: Vec<usize> = (0..pos.len()).filter(|&v| pos[v][1] > 0.06 && pos[v][2] > 0.06).collect();
    assert!(!forehead.is_empty());
    assert!(forehead.iter().all(|&v| p[skin][v] == pos[v]));
    // Normals stay unit and turn where the skin deforms.
    assert!(nr[skin].iter().all(|q| ((q[0] * q[0] + q[1] * q[1] + q[2] * q[2]).sqrt() - 1.0).abs() < 1e-5));
    let turned = (0..pos.len()).filter(|&v| nr[skin][v] != mesh.primitives[skin].normals[v]).count();
    assert!(turned > 100, "{turned} normals changed");
    // Eyes stay still.
    for (i, prim) in mesh.primitives.iter().enumerate() {
        if def.part_mode(i) == Some(PartMode::Still) {
            assert_eq!(p[i], prim.positions_m);
        }
    }
}

#[test]
fn lower_teeth_follow_the_jaw_upper_teeth_stay() {
    let (mesh, lm) = face();
    let rig = landmark_rig(&mesh, &lm);
    let def = Deformer::new(&mesh, &rig, &DeformOptions::default()).unwrap();
    let teeth = mesh.primitive_index("teeth").unwrap();
    assert_eq!(def.part_mode(teeth), Some(PartMode::Jaw));
    // A jaw opening: chin 10 mm down and 4 mm back, lower lip 9 mm down.
    let mut disp = vec![[0.0f32; 3]; rig.len()];
    for (j, m) in rig.markers.iter().enumerate() {
        if m.name.starts_with("chin") {
            disp[j] = [0.0, -0.010, -0.004];
        } else if m.name.starts_with("lower_lip") {
            disp[j] = [0.0, -0.009, -0.002];
        }
    }
    let mut out = vec![Vec::new(); mesh.primitives.len()];
    def.apply(&disp, &mut out).unwrap();
    let p = &mesh.primitives[teeth];
    let (mut lower, mut upper) = (0, 0);
    for (v, (q, q0)) in out[teeth].iter().zip(&p.positions_m).enumerate() {
        let d = [0, 1, 2].map(|k| q[k] - q0[k]);
        if q0[1] < -0.039 {
            assert!((d[1] + 0.010).abs() < 1e-6 && (d[2] + 0.004).abs() < 1e-6, "lower tooth vertex {v} moved {d:?}");
            lower += 1;
        } else if q0[1] > -0.028 {
            assert_eq!(d, [0.0; 3], "upper tooth vertex {v}");
            upper += 1;
        }
    }
    assert!(lower > 50 && upper > 50);
}

#[test]
fn gpu_influences_reproduce_the_cpu_path() {
    let (mesh, lm) = face();
    let rig = landmark_rig(&mesh, &lm);
    let def = Deformer::new(&mesh, &rig, &DeformOptions::default()).unwrap();
    let stats = def.stats();
    let disp: Vec<[f32; 3]> = (0..rig.len()).map(|j| [0.001 * j as f32, -0.002, 0.0005 * (j % 3) as f32]).collect();
    let mut cpu = vec![Vec::new(); mesh.primitives.len()];
    def.apply(&disp, &mut cpu).unwrap();
    let shade = |inf: &talkface::animate::deform::Influences, pi: usize, v: usize| {
        let mut q = mesh.primitives[pi].positions_m[v];
        for &(j, w) in &inf.pairs[pi][v * inf.per_vertex..(v + 1) * inf.per_vertex] {
            for k in 0..3 {
                q[k] += w * disp[j as usize][k];
            }
        }
        q
    };
    // All weights: the same result (up to summation order).
    let full = def.gpu_influences(stats.max_per_vertex);
    assert_eq!(full.markers, rig.len());
    for (pi, p) in mesh.primitives.iter().enumerate() {
        assert_eq!(full.pairs[pi].len(), p.vertex_count() * stats.max_per_vertex);
        for (v, q) in cpu[pi].iter().enumerate() {
            assert!(dist(shade(&full, pi, v), *q) < 1e-7);
        }
    }
    // Four per vertex: marker sites still exact, the rest close.
    let four = def.gpu_influences(4);
    assert_eq!(four.per_vertex, 4);
    let skin = rig.skin_primitive;
    for (j, m) in rig.markers.iter().enumerate() {
        let q = shade(&four, skin, m.vertex);
        let want = [0, 1, 2].map(|k| mesh.primitives[skin].positions_m[m.vertex][k] + disp[j][k]);
        assert!(dist(q, want) < 1e-8);
    }
    let worst = (0..mesh.primitives[skin].vertex_count()).map(|v| dist(shade(&four, skin, v), cpu[skin][v])).fold(0.0f32, f32::max);
    eprintln!("4 influences per vertex: worst skin error {:.3} mm for ~2-3 mm marker motions", worst * 1e3);
    assert!(worst < 0.001);
    let eight = def.gpu_influences(8);
    let worst8 = (0..mesh.primitives[skin].vertex_count()).map(|v| dist(shade(&eight, skin, v), cpu[skin][v])).fold(0.0f32, f32::max);
    eprintln!("8 influences per vertex: worst skin error {:.4} mm", worst8 * 1e3);
    assert!(worst8 <= worst);
}

#[test]
fn options_change_the_weights_as_documented() {
    let (mesh, lm) = face();
    let rig = landmark_rig(&mesh, &lm);
    let narrow = Deformer::new(&mesh, &rig, &DeformOptions { support_radius_m: 0.02, ..Default::default() }).unwrap();
    let wide = Deformer::new(&mesh, &rig, &DeformOptions::default()).unwrap();
    assert!(narrow.stats().moving_vertices < wide.stats().moving_vertices);
    // A constant part moves every vertex with the mean motion.
    let konst = Deformer::new(&mesh, &rig, &DeformOptions { polynomial: Polynomial::Constant, ..Default::default() }).unwrap();
    let out = move_one(&konst, &rig, "chin_lower", [0.0, 0.0, 0.012]);
    let skin = rig.skin_primitive;
    let pos = &mesh.primitives[skin].positions_m;
    let by = |k: usize| (0..pos.len()).max_by(|&a, &b| pos[a][k].total_cmp(&pos[b][k])).unwrap();
    let (top, side) = (by(1), by(0));
    let moved = |v: usize| [0, 1, 2].map(|k| out[skin][v][k] - pos[v][k]);
    // Far from every marker, the constant: the same everywhere, in the
    // direction of the motion, a fraction of it.
    assert!((0..3).all(|k| (moved(top)[k] - moved(side)[k]).abs() < 1e-9));
    let dz = moved(top)[2];
    assert!(dz > 0.0001 && dz < 0.006, "top of the head moved {dz}");
    let linear = Deformer::new(&mesh, &rig, &DeformOptions { polynomial: Polynomial::Linear, ..Default::default() });
    assert!(linear.is_ok());
    // Override: teeth still.
    let still = DeformOptions { parts: vec![("teeth".into(), PartMode::Still)], ..Default::default() };
    let d = Deformer::new(&mesh, &rig, &still).unwrap();
    let teeth = mesh.primitive_index("teeth").unwrap();
    assert_eq!(d.part_mode(teeth), Some(PartMode::Still));
    assert!((0..mesh.primitives[teeth].vertex_count()).all(|v| d.weights(teeth, v).is_empty()));
}

/// Target deltas at the rig sites, for known weights.
fn displacements_from_weights(mesh: &CpuMesh, rig: &Rig, weights: &[f32]) -> Vec<[f32; 3]> {
    let skin = &mesh.primitives[rig.skin_primitive];
    rig.markers
        .iter()
        .map(|m| {
            let mut d = [0.0f64; 3];
            for (t, w) in skin.targets.iter().zip(weights) {
                for (dk, tk) in d.iter_mut().zip(t.position_deltas_m[m.vertex]) {
                    *dk += f64::from(*w) * f64::from(tk);
                }
            }
            d.map(|x| x as f32)
        })
        .collect()
}

fn check_nnls(mesh: &CpuMesh, rig: &Rig, what: &str) {
    let w_true = mesh.weights_from_pairs(&[("jawOpen".into(), 0.6), ("mouthSmile_L".into(), 0.3)]).unwrap();
    let disp = displacements_from_weights(mesh, rig, &w_true);
    let mut fitter = MorphFitter::new(mesh, rig, &MorphFitOptions::default()).unwrap();
    let mut w = vec![0.0f32; fitter.targets()];
    let fit = fitter.fit(&disp, &mut w).unwrap();
    eprintln!("{what}: NNLS {:?}, weights {w:?}", fit);
    assert!(fit.converged);
    for (t, (a, b)) in w.iter().zip(&w_true).enumerate() {
        assert!((a - b).abs() < 1e-6, "{what}: {}: {a} vs {b}", mesh.target_names[t]);
    }
    // The same through the rig: frame rows in marker units back to displacements.
    let inv = rig.mesh_from_markers.inverse().unwrap();
    let markers: Vec<[f64; 3]> = rig
        .markers
        .iter()
        .zip(&disp)
        .map(|(m, d)| {
            let dx = inv.apply_vector(d.map(f64::from));
            [m.neutral[0] + dx[0], m.neutral[1] + dx[1], m.neutral[2] + dx[2]]
        })
        .collect();
    let mut state = RigState::new(rig);
    let via = rig.displacements_m(&row_of(&markers), &mut state).unwrap();
    fitter.fit(&via, &mut w).unwrap();
    assert!(w.iter().zip(&w_true).all(|(a, b)| (a - b).abs() < 1e-5), "{what}: {w:?}");
    // Arbitrary motions: never negative, at most 1 (clipped).
    for s in 0..20 {
        let d: Vec<[f32; 3]> = (0..rig.len())
            .map(|j| {
                let a = (s * 13 + j * 7) as f32;
                [0.004 * a.sin(), 0.006 * (a * 0.37).cos(), 0.003 * (a * 1.7).sin()]
            })
            .collect();
        fitter.fit(&d, &mut w).unwrap();
        assert!(w.iter().all(|&x| (0.0..=1.0).contains(&x)), "{what}: {w:?}");
    }
    // Blending the fitted weights moves the marker vertices where the targets do.
    let mut out = vec![Vec::new(); mesh.primitives.len()];
    fitter.fit(&disp, &mut w).unwrap();
    MorphFitter::apply(mesh, &w, &mut out).unwrap();
    for (m, d) in rig.markers.iter().zip(&disp) {
        let p = out[rig.skin_primitive][m.vertex];
        let q = mesh.primitives[rig.skin_primitive].positions_m[m.vertex];
        assert!((0..3).all(|k| (p[k] - q[k] - d[k]).abs() < 1e-6));
    }
}

#[test]
fn nnls_recovers_known_morph_weights() {
    let (mesh, lm) = face();
    let rig = landmark_rig(&mesh, &lm);
    check_nnls(&mesh, &rig, "face.glb");
    // And the bare solver on its own, with dependent columns.
    let a = [1.0, 0.0, 1.0, 0.0, 1.0, 1.0, 1.0, 1.0, 2.0];
    let x = nnls(&a, 3, 3, &[1.0, 2.0, 3.0]).unwrap();
    assert!(x.iter().all(|&v| v >= 0.0));
    let r: Vec<f64> = (0..3).map(|i| (0..3).map(|j| a[j * 3 + i] * x[j]).sum::<f64>() - [1.0, 2.0, 3.0][i]).collect();
    assert!(r.iter().all(|v| v.abs() < 1e-12), "{x:?}");
}

#[test]
fn missing_marker_values_use_the_last_good_position() {
    let (mesh, lm) = face();
    let rig = landmark_rig(&mesh, &lm);
    let mut state = RigState::new(&rig);
    let ll = rig.marker_index("lower_lip_center").unwrap();
    let mut m = neutral();
    // First frame: lower_lip_center missing before any good value: neutral (0).
    m[ll] = [f64::NAN, 1.0, 2.0];
    let d = rig.displacements_m(&row_of(&m), &mut state).unwrap();
    assert_eq!(d[ll], [0.0; 3]);
    assert_eq!(state.filled_total(), 1);
    // A good frame 4 mm down, then a gap.
    m[ll] = [NEUTRAL_MM[ll][0], NEUTRAL_MM[ll][1] - 4.0, NEUTRAL_MM[ll][2]];
    let good = rig.displacements_m(&row_of(&m), &mut state).unwrap();
    assert!((good[ll][1] + 0.004 * rig.mesh_from_markers.scale as f32 / 0.001).abs() < 1e-6);
    m[ll] = [f64::NAN; 3];
    let mut disp = vec![[0.0f32; 3]; rig.len()];
    let mut drawn = vec![[0.0f32; 3]; rig.len()];
    rig.pose_m_into(&row_of(&m), &mut state, Some(&mut disp), Some(&mut drawn)).unwrap();
    assert_eq!(disp[ll], good[ll]);
    assert_eq!(state.filled_total(), 2);
    assert_eq!(state.filled_per_marker()[ll], 2);
    assert_eq!(state.frames(), 3);
    let site = rig.markers[ll].site_m;
    assert_eq!(drawn[ll], [site[0] + disp[ll][0], site[1] + disp[ll][1], site[2] + disp[ll][2]]);
    let drawn2 = rig.markers_m(&row_of(&m), &mut state).unwrap();
    assert_eq!(drawn2, drawn);
    // The neutral from frames ignores NaN frames.
    let layout = synth_layout(&synth_names());
    let mut rows = row_of(&neutral());
    rows.extend(row_of(&m));
    let mean = layout.mean_frame(&rows).unwrap();
    assert_eq!(mean[ll], NEUTRAL_MM[ll]);
}

#[test]
fn bad_inputs_are_errors_not_panics() {
    let (mesh, lm) = face();
    let names = synth_names();
    let layout = synth_layout(&names);
    let n = neutral();
    // A rig marker the tracks lack.
    let opts = RigOptions { markers: Some(vec!["upper_lip_center".into(), "nose_ring".into()]), ..Default::default() };
    let e = Rig::new(&layout, &n, &mesh, Some(&lm), &opts).unwrap_err().to_string();
    assert!(e.contains("nose_ring") && e.contains("chin_lower"), "{e}");
    // A marker the landmarks file lacks, in landmarks mode.
    let mut odd = names.clone();
    odd[3] = "UL".into();
    let e = Rig::from_landmarks(&synth_layout(&odd), &n, &mesh, &lm).unwrap_err().to_string();
    assert!(e.contains("`UL`") && e.contains("default_face.landmarks.toml") && e.contains("upper_lip_center"), "{e}");
    // A landmarks file for another mesh.
    let mut other = lm.clone();
    other.markers[0].vertex += 1;
    let e = Rig::from_landmarks(&layout, &n, &mesh, &other).unwrap_err().to_string();
    assert!(e.contains("chin_lower") && e.contains("another mesh"), "{e}");
    let auto = Rig::new(&layout, &n, &mesh, Some(&other), &RigOptions::default()).unwrap();
    assert!(auto.notes.iter().any(|s| s.contains("ignored")), "{:?}", auto.notes);
    // Non-finite neutral; wrong neutral count.
    let mut bad = n.clone();
    bad[5][2] = f64::NAN;
    assert!(Rig::new(&layout, &bad, &mesh, Some(&lm), &RigOptions::default()).unwrap_err().to_string().contains("lower_lip_center"));
    assert!(Rig::new(&layout, &n[..5], &mesh, Some(&lm), &RigOptions::default()).is_err());
    // A marker never seen.
    let rows = vec![f64::NAN; 36];
    assert!(layout.mean_frame(&rows).unwrap_err().to_string().contains("chin_lower"));
    assert!(layout.mean_frame(&rows[..35]).is_err());
    // Layout problems.
    assert!(MarkerLayout::new(vec!["a".into()], vec![[0, 1, 5]], 3, None).is_err());
    assert!(MarkerLayout::new(vec!["a".into(), "a".into()], vec![[0, 1, 2], [3, 4, 5]], 6, None).is_err());
    assert!(MarkerLayout::new(vec![], vec![], 0, None).is_err());
    // Empty and invalid meshes.
    let empty = CpuMesh::default();
    assert!(Rig::new(&layout, &n, &empty, None, &RigOptions::default()).unwrap_err().to_string().contains("no vertices"));
    let rig = Rig::from_landmarks(&layout, &n, &mesh, &lm).unwrap();
    assert!(Deformer::new(&empty, &rig, &DeformOptions::default()).is_err());
    let mut broken = mesh.clone();
    broken.primitives[0].indices[7] = u32::MAX;
    assert!(Rig::new(&layout, &n, &broken, Some(&lm), &RigOptions::default()).is_err());
    // A rig from another mesh.
    let mut moved = mesh.clone();
    for p in &mut moved.primitives[0].positions_m {
        p[2] += 0.01;
    }
    assert!(Deformer::new(&moved, &rig, &DeformOptions::default()).unwrap_err().to_string().contains("another mesh"));
    // Bad options.
    assert!(Deformer::new(&mesh, &rig, &DeformOptions { support_radius_m: 0.0, ..Default::default() }).is_err());
    assert!(Deformer::new(&mesh, &rig, &DeformOptions { support_radius_m: f64::NAN, ..Default::default() }).is_err());
    assert!(Deformer::new(&mesh, &rig, &DeformOptions { parts: vec![("wings".into(), PartMode::Still)], ..Default::default() }).is_err());
    assert!(Deformer::new(&mesh, &rig, &DeformOptions { jaw_markers: Some(vec!["ear".into()]), ..Default::default() }).is_err());
    let rot = RigOptions { mesh_from_marker_axes: [[2.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], ..Default::default() };
    assert!(Rig::new(&layout, &n, &mesh, None, &rot).is_err());
    // Mismatched lengths.
    let def = Deformer::new(&mesh, &rig, &DeformOptions::default()).unwrap();
    let mut state = RigState::new(&rig);
    assert!(rig.displacements_m(&[0.0; 35], &mut state).is_err());
    let mut short = [[0.0f32; 3]; 3];
    assert!(rig.displacements_m_into(&row_of(&n), &mut state, &mut short).is_err());
    let mut out = vec![Vec::new(); mesh.primitives.len()];
    assert!(def.apply(&[[0.0; 3]; 11], &mut out).is_err());
    assert!(def.apply(&[[0.0; 3]; 12], &mut out[..2]).is_err());
    let mut nanned = [[0.0f32; 3]; 12];
    nanned[4][1] = f32::NAN;
    assert!(def.apply(&nanned, &mut out).unwrap_err().to_string().contains("upper_lip_left"));
    def.apply(&[[0.0; 3]; 12], &mut out).unwrap();
    out[1].pop();
    let mut nrm = vec![Vec::new(); mesh.primitives.len()];
    assert!(def.normals_into(&out, &mut nrm).is_err());
    assert!(def.deformed_mesh(&empty, &[[0.0; 3]; 12]).is_err());
    assert_eq!(def.weights(99, 0), &[] as &[(u32, f32)]);
    // Morph fitting.
    let mut fitter = MorphFitter::new(&mesh, &rig, &MorphFitOptions::default()).unwrap();
    let mut w = vec![0.0f32; fitter.targets()];
    assert!(fitter.fit(&[[0.0; 3]; 11], &mut w).is_err());
    assert!(fitter.fit(&[[0.0; 3]; 12], &mut w[..3]).is_err());
    assert!(fitter.fit(&nanned, &mut w).is_err());
    assert!(MorphFitter::apply(&mesh, &w[..2], &mut out).is_err());
    let mut no_targets = mesh.apply_morph_weights(&vec![0.0; mesh.target_names.len()]).unwrap();
    no_targets.compute_normals();
    assert!(MorphFitter::new(&no_targets, &rig, &MorphFitOptions::default()).unwrap_err().to_string().contains("morph targets"));
    assert!(MorphFitter::new(&mesh, &rig, &MorphFitOptions { ridge: -1.0, ..Default::default() }).is_err());
    assert!(nnls(&[1.0, 2.0], 2, 2, &[1.0, 1.0]).is_none());
}

#[test]
fn deformed_mesh_is_a_valid_mesh() {
    let (mesh, lm) = face();
    let rig = landmark_rig(&mesh, &lm);
    let def = Deformer::new(&mesh, &rig, &DeformOptions::default()).unwrap();
    let mut disp = vec![[0.0f32; 3]; rig.len()];
    disp[rig.marker_index("chin_lower").unwrap()] = [0.0, -0.01, 0.0];
    let out = def.deformed_mesh(&mesh, &disp).unwrap();
    out.validate().unwrap();
    assert_eq!(out.vertex_count(), mesh.vertex_count());
}

#[test]
fn ict_face_rig_deformation_and_morph_fit() {
    let Some((mesh, lm)) = ict("ict_face_rig_deformation_and_morph_fit") else { return };
    assert_eq!(mesh.vertex_count(), 24_947);
    let rig = landmark_rig(&mesh, &lm);
    let t = rig.mesh_from_markers;
    eprintln!("ICT rig: scale {:.6}, rotation {:.3}°", t.scale, t.rotation_angle_deg());
    assert!((t.scale / 0.001 - 1.0).abs() < 0.02 && t.rotation_angle_deg() < 1.0);
    let def = Deformer::new(&mesh, &rig, &DeformOptions::default()).unwrap();
    eprintln!("ICT deformer: {:?}", def.stats());
    check_lip_separation(&mesh, &rig, &def, "ICT face");
    check_interpolation(&mesh, &rig, &def, 0.035, 0.06);
    check_nnls(&mesh, &rig, "ICT face");
    // The cloud alignment finds the same sites.
    let anon: Vec<String> = (1..=12).map(|i| format!("M{i}")).collect();
    let cloud = Rig::new(&synth_layout(&anon), &neutral(), &mesh, None, &RigOptions::default()).unwrap();
    let skin = &mesh.primitives[cloud.skin_primitive].positions_m;
    for (m, name) in cloud.markers.iter().zip(MARKERS) {
        assert!(dist(skin[m.vertex], lm.marker(name).unwrap().position_m) < 0.003, "{name}");
    }
}

#[test]
fn procedural_landmarks_do_not_fit_the_ict_face() {
    let Some((ict_mesh, _)) = ict("procedural_landmarks_do_not_fit_the_ict_face") else { return };
    let (_, lm) = face();
    let layout = synth_layout(&synth_names());
    assert!(Rig::from_landmarks(&layout, &neutral(), &ict_mesh, &lm).is_err());
    let rig = Rig::new(&layout, &neutral(), &ict_mesh, Some(&lm), &RigOptions::default()).unwrap();
    assert_eq!(rig.method, RigMethod::Cloud);
}

#[test]
fn layouts_from_tracks_and_a_subset_rig() {
    use talkface::corpus::Track;
    // Columns in a scrambled order with a scalar channel between them.
    let mut columns = vec!["rms_db".to_string()];
    for axis in ["z", "x", "y"] {
        for name in ["lower_lip_center", "upper_lip_center", "chin_lower"] {
            columns.push(format!("{name}_{axis}"));
        }
    }
    let pick = |name: &str| NEUTRAL_MM[MARKERS.iter().position(|m| *m == name).unwrap()];
    let mut row = vec![0.0; columns.len()];
    for (c, col) in columns.iter().enumerate().skip(1) {
        let (name, axis) = col.rsplit_once('_').unwrap();
        row[c] = pick(name)["xyz".find(axis).unwrap()];
    }
    let mut data = row.clone();
    data.extend(&row);
    let track = Track::from_columns(PathBuf::from("t.csv"), vec![0.0, 1.0 / 60.0], columns.clone(), data.clone());
    let layout = MarkerLayout::from_track(&track, Some("mm")).unwrap();
    assert_eq!(layout.names, ["lower_lip_center", "upper_lip_center", "chin_lower"]);
    assert_eq!(layout.width, 10);
    assert_eq!(layout.metres_per_unit, Some(0.001));
    assert_eq!(MarkerLayout::from_columns(&columns, Some("mm")).unwrap(), layout);
    let neutral = layout.mean_frame(&data).unwrap();
    assert_eq!(neutral[2], pick("chin_lower"));

    let (mesh, lm) = face();
    let opts = RigOptions { markers: Some(vec!["chin_lower".into(), "lower_lip_center".into()]), ..Default::default() };
    let rig = Rig::new(&layout, &neutral, &mesh, Some(&lm), &opts).unwrap();
    assert_eq!(rig.len(), 2);
    assert_eq!(rig.markers[0].name, "chin_lower");
    assert_eq!(rig.markers[0].vertex, lm.marker("chin_lower").unwrap().vertex);
    // Two named markers are too few for a similarity fit: scale from the units.
    assert_eq!(rig.mesh_from_markers.scale, 0.001);
    assert!(!rig.notes.is_empty());
    // Frames are read at the layout's columns.
    let mut moved = row.clone();
    let z = columns.iter().position(|c| c == "chin_lower_z").unwrap();
    moved[z] += 3.0;
    let mut state = RigState::new(&rig);
    let d = rig.displacements_m(&moved, &mut state).unwrap();
    assert!((d[0][2] - 0.003).abs() < 1e-7 && d[1] == [0.0; 3], "{d:?}");
    let def = Deformer::new(&mesh, &rig, &DeformOptions::default()).unwrap();
    assert_eq!(def.markers(), 2);
    assert_eq!(def.marker_names(), ["chin_lower", "lower_lip_center"]);
}
