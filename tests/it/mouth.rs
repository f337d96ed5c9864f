//! Inside the mouth: the tongue found in both faces, tongue sensors tied
//! to it, moving it and never the skin, the tongue staying in the mouth
//! over real takes, and the cut-away render.

use crate::common;

use std::path::Path;

use talkface::animate::{Animator, DeformMode, Pose};
use talkface::corpus::{Corpus, tracks};
use talkface::animate::deform::{Mouth, tongue};
use talkface::mesh::io::landmarks::Landmarks;
use talkface::animate::rig::{MarkerLayout, RigOptions};
use talkface::corpus::sites::Site;
use talkface::mesh::io::gltf;
use talkface::mesh::CpuMesh;
use talkface::synth::default_face;

fn ict(test: &str) -> Option<(CpuMesh, Landmarks)> {
    let dir = common::shared_dir(test)?.join("meshes/ict-face");
    Some((gltf::load(&dir.join("face.glb")).unwrap(), Landmarks::load(&dir.join("landmarks.toml")).unwrap()))
}

fn faces(test: &str) -> Vec<(&'static str, CpuMesh, Landmarks)> {
    let (m, l) = default_face::load().unwrap();
    let mut out = vec![("built-in", m, l)];
    if let Some((m, l)) = ict(test) {
        out.push(("ict", m, l));
    }
    out
}

/// A take's animator (neutral = the take's mean, as `render` places it) and its track.
fn rigged(corpus_dir: &Path, id: &str, mesh: CpuMesh, lm: &Landmarks) -> (Animator, talkface::corpus::Track) {
    let corpus = Corpus::open(corpus_dir).unwrap();
    let track = tracks::read_csv(&corpus_dir.join(format!("tracks/{id}.csv"))).unwrap();
    let full = MarkerLayout::from_track(&track, Some(corpus.units.as_str())).unwrap();
    let (layout, _) = full.without_absent(&track.data).unwrap();
    let neutral = layout.mean_frame(&track.data).unwrap();
    let a = Animator::with_options(mesh, &layout, &neutral, Some(lm), DeformMode::Markers, &RigOptions::for_corpus(&corpus)).unwrap();
    (a, track)
}

fn mm(p: [f32; 3]) -> String {
    format!("({:.1}, {:.1}, {:.1}) mm", p[0] * 1e3, p[1] * 1e3, p[2] * 1e3)
}

/// The mean y of the lip-corner landmarks: the deformer's mouth line for these faces.
fn mouth_line(lm: &Landmarks) -> f64 {
    let ys: Vec<f64> = ["lip_corner_left", "lip_corner_right"].iter().filter_map(|n| lm.marker(n)).map(|m| f64::from(m.position_m[1])).collect();
    ys.iter().sum::<f64>() / ys.len() as f64
}

/// Both faces have a tongue: its count, and every vertex inside the mouth
/// (behind the incisors' front, between the cheeks' inner walls, below the
/// palate, above the chin).
#[test]
fn tongue_found_in_both_faces() {
    for (name, mesh, lm) in faces("tongue_found_in_both_faces") {
        let split = mouth_line(&lm);
        let t = tongue::find_tongue(&mesh, 0, split, &Default::default()).unwrap_or_else(|| panic!("{name}: no tongue"));
        let p = &mesh.primitives[t.primitive];
        let teeth = mesh.primitives.iter().find(|p| p.name.contains("teeth")).unwrap().bounds().unwrap();
        let b = talkface::mesh::Bounds::of_points(t.vertices.iter().map(|&v| &p.positions_m[v as usize])).unwrap();
        let tip = t.profile[0].0;
        eprintln!(
            "{name}: tongue in primitive {} `{}`: {} of its {} vertices, x {:.1}..{:.1}, y {:.1}..{:.1}, z {:.1}..{:.1} mm; tip {}; upper midline {:.1} mm long ({} points); teeth z {:.1}..{:.1}, mouth line y {:.1} mm",
            t.primitive,
            p.name,
            t.vertices.len(),
            p.vertex_count(),
            b.min[0] * 1e3,
            b.max[0] * 1e3,
            b.min[1] * 1e3,
            b.max[1] * 1e3,
            b.min[2] * 1e3,
            b.max[2] * 1e3,
            mm(tip),
            t.profile.last().unwrap().1 * 1e3,
            t.profile.len(),
            teeth.min[2] * 1e3,
            teeth.max[2] * 1e3,
            split * 1e3
        );
        // The built-in face's cavity is coarse (24 segments a loop): its floor behind the teeth is its tongue.
        let least = if name == "ict" { 500 } else { 60 };
        assert!(t.vertices.len() >= least, "{name}: only {} tongue vertices", t.vertices.len());
        // Inside the mouth: within the dental arch's width, behind its front, below the mouth line + 5 mm.
        assert!(b.min[0] >= teeth.min[0] && b.max[0] <= teeth.max[0], "{name}: tongue wider than the teeth");
        assert!(b.max[2] < teeth.max[2], "{name}: the tongue reaches past the incisors");
        assert!(f64::from(b.max[1]) < split + 0.005 + 1e-6, "{name}: tongue above the mouth line");
        let chin = lm.marker("chin_upper").unwrap().position_m;
        assert!(b.min[1] > chin[1], "{name}: tongue bottom {:.1} mm below the chin skin marker {:.1} mm", b.min[1] * 1e3, chin[1] * 1e3);
        // The tip is on the midline, the profile runs backwards from it, and
        // it is the upper surface: no tongue vertex near the midline lies
        // more than 1 mm above it (a vertex 1 mm from the midline may, on a curved top).
        assert_eq!(tip[0], 0.0);
        assert!(t.profile.windows(2).all(|w| w[1].0[2] < w[0].0[2] && w[1].1 > w[0].1));
        for &v in &t.vertices {
            let q = p.positions_m[v as usize];
            if q[0].abs() > 0.0005 {
                continue;
            }
            if let Some((s, _)) = t.profile.iter().find(|(s, _)| (s[2] - q[2]).abs() < 0.00025) {
                assert!(q[1] <= s[1] + 0.001, "{name}: vertex {v} at {} above the profile {}", mm(q), mm(*s));
            }
        }
    }
}

fn mouth_of(a: &Animator) -> &Mouth {
    a.deformer.mouth()
}

/// A +5 mm forward (anterior) displacement of the tongue-tip sensor moves
/// the tongue tip 5 mm forward, the rest of the tongue less, and leaves
/// every skin vertex exactly where a still frame puts it.
#[test]
fn tongue_tip_sensor_moves_the_tip_and_never_the_skin() {
    let Some(dir) = common::shared_dir("tongue_tip_sensor_moves_the_tip_and_never_the_skin") else { return };
    for (name, mesh, lm) in faces("tongue_tip_sensor_moves_the_tip_and_never_the_skin") {
        let (mut a, track) = rigged(&dir.join("data/haskins-ieee"), "F01_B01_S01_R01_N", mesh, &lm);
        let m = mouth_of(&a).clone();
        for tie in &m.ties {
            eprintln!("{name}: {} ({}) tied to vertex {} at {}", tie.name, tie.site, tie.vertex, mm(tie.point_m));
        }
        assert_eq!(m.ties.len(), 3, "{name}: TT, TB, TR tied");
        let tt = m.ties.iter().find(|t| t.site == Site::TongueTip).unwrap();
        let tongue = m.tongue.as_ref().unwrap();
        // The neutral row (the take's mean), then TT moved 5 mm anterior (haskins +x).
        let mut still: Vec<f64> = (0..track.columns.len()).map(|c| {
            let col: Vec<f64> = (0..track.frames()).map(|f| track.row(f)[c]).filter(|v| v.is_finite()).collect();
            if col.is_empty() { f64::NAN } else { col.iter().sum::<f64>() / col.len() as f64 }
        }).collect();
        let layout_cols = &m.sensors[tt.sensor].columns;
        // The layout's columns index the track's columns here (no columns were dropped before TT).
        let tt_x = track.columns.iter().position(|c| c == "TT_x").unwrap();
        assert_eq!(layout_cols[0], tt_x);
        let mut st = a.state();
        let mut p0 = Pose::default();
        a.pose_into(&still, &mut st, &mut p0).unwrap();
        still[tt_x] += 5.0;
        let mut p1 = Pose::default();
        a.pose_into(&still, &mut st, &mut p1).unwrap();
        let skin = a.rig.skin_primitive;
        assert_eq!(p0.positions[skin], p1.positions[skin], "{name}: a tongue sensor moved the skin");
        for (pi, (x, y)) in p0.positions.iter().zip(&p1.positions).enumerate() {
            if pi != tongue.primitive {
                assert_eq!(x, y, "{name}: a tongue sensor moved primitive {pi}");
            }
        }
        let v = tt.vertex as usize;
        let d: Vec<f32> = (0..3).map(|k| p1.positions[tongue.primitive][v][k] - p0.positions[tongue.primitive][v][k]).collect();
        eprintln!("{name}: tip moved ({:.3}, {:.3}, {:.3}) mm", d[0] * 1e3, d[1] * 1e3, d[2] * 1e3);
        assert!((d[2] - 0.005).abs() < 1e-5 && d[0].abs() < 1e-5 && d[1].abs() < 1e-5, "{name}: tip moved {d:?}");
        // Every other tongue vertex moves forward by less (and by no more than 5 mm).
        let mut moved = 0;
        for &u in &tongue.vertices {
            let dz = p1.positions[tongue.primitive][u as usize][2] - p0.positions[tongue.primitive][u as usize][2];
            assert!(dz <= 0.005 + 1e-5, "{name}: vertex {u} moved {dz} m");
            moved += usize::from(dz.abs() > 1e-4);
        }
        eprintln!("{name}: {moved} of {} tongue vertices moved more than 0.1 mm", tongue.vertices.len());
        // The drawn sensor sits on the moved tip.
        assert_eq!(p1.intraoral_m[tt.sensor], p1.positions[tongue.primitive][v]);
    }
}

/// Over whole real takes (haskins-ieee F01, vtl-synth JD3) the tongue stays
/// inside the mouth on both faces: every tongue vertex, every frame, behind
/// the front of the (moved) teeth, within 3 mm of the dental arch's width,
/// below the palate (mouth line + 12 mm) and above the chin skin marker.
#[test]
fn tongue_stays_inside_the_mouth_over_real_takes() {
    let Some(dir) = common::shared_dir("tongue_stays_inside_the_mouth_over_real_takes") else { return };
    for (corpus, id) in [("haskins-ieee", "F01_B01_S01_R01_N"), ("vtl-synth", "JD3_S01_T1")] {
        for (name, mesh, lm) in faces("tongue_stays_inside_the_mouth_over_real_takes") {
            let split = mouth_line(&lm);
            let chin_y = lm.marker("chin_upper").unwrap().position_m[1];
            let (mut a, track) = rigged(&dir.join("data").join(corpus), id, mesh, &lm);
            let m = mouth_of(&a).clone();
            assert!(!m.ties.is_empty(), "{corpus} on {name}: no tongue sensor tied");
            let t = m.tongue.clone().unwrap();
            let teeth = a.mesh.primitives.iter().position(|p| p.name.contains("teeth")).unwrap();
            let mut st = a.state();
            let mut pose = Pose::default();
            let (mut worst_front, mut worst_side, mut worst_top, mut worst_bottom) = (f32::MIN, f32::MIN, f32::MIN, f32::MAX);
            let mut most_m = 0.0f32;
            let mut worst_palate = f32::MIN;
            let in_tongue: std::collections::HashSet<u32> = t.vertices.iter().copied().collect();
            let top = t.vertices.iter().map(|&v| a.mesh.primitives[t.primitive].positions_m[v as usize][1]).fold(f32::MIN, f32::max);
            for f in 0..track.frames() {
                a.pose_into(track.row(f), &mut st, &mut pose).unwrap();
                let tb = talkface::mesh::Bounds::of_points(&pose.positions[teeth]).unwrap();
                // The palate: per 2 mm cell of (x, z), the lowest vertex of the tongue's
                // primitive that stood above the whole tongue in the neutral mesh.
                let mut palate: std::collections::HashMap<(i32, i32), f32> = std::collections::HashMap::new();
                let cell = |q: [f32; 3]| ((q[0] / 0.002).floor() as i32, (q[2] / 0.002).floor() as i32);
                for (v, q) in pose.positions[t.primitive].iter().enumerate() {
                    if !in_tongue.contains(&(v as u32)) && a.mesh.primitives[t.primitive].positions_m[v][1] > top {
                        let e = palate.entry(cell(*q)).or_insert(f32::MAX);
                        *e = e.min(q[1]);
                    }
                }
                for &v in &t.vertices {
                    let q = pose.positions[t.primitive][v as usize];
                    if let Some(&py) = palate.get(&cell(q)) {
                        worst_palate = worst_palate.max(q[1] - py);
                    }
                }
                for (&v, q0) in t.vertices.iter().zip(t.vertices.iter().map(|&v| a.mesh.primitives[t.primitive].positions_m[v as usize])) {
                    let q = pose.positions[t.primitive][v as usize];
                    most_m = most_m.max((0..3).map(|k| (q[k] - q0[k]).powi(2)).sum::<f32>().sqrt());
                    worst_front = worst_front.max(q[2] - tb.max[2]);
                    worst_side = worst_side.max(q[0].abs() - tb.max[0].min(-tb.min[0]));
                    worst_top = worst_top.max(q[1] - split as f32);
                    worst_bottom = worst_bottom.min(q[1] - chin_y);
                }
            }
            eprintln!(
                "{corpus} {id} on {name}: {} frames; tongue vertices moved up to {:.1} mm; margins: palate {:.1} mm, front of the teeth {:.1} mm, arch side {:.1} mm, mouth line {:.1} mm, chin {:.1} mm",
                track.frames(),
                most_m * 1e3,
                -worst_palate * 1e3,
                -worst_front * 1e3,
                -worst_side * 1e3,
                -worst_top * 1e3,
                worst_bottom * 1e3
            );
            assert!(most_m > 0.002, "{corpus} on {name}: the tongue hardly moved");
            // Kept 1 mm below the palate (Mouth's contact rule), to rounding.
            assert!(worst_palate <= -0.001 + 1e-5, "{corpus} on {name}: the tongue went {:.1} mm into the palate", (worst_palate + 0.001) * 1e3);
            assert!(worst_front < 0.0, "{corpus} on {name}: the tongue passed the front teeth by {:.1} mm", worst_front * 1e3);
            // The cheeks' inner walls lie outside the teeth; the palate is
            // more than 12 mm above the mouth line on both faces (ICT: 21 mm at the midline).
            assert!(worst_side < 0.003, "{corpus} on {name}: the tongue left the arch by {:.1} mm", worst_side * 1e3);
            assert!(worst_top < 0.020, "{corpus} on {name}: the tongue rose {:.1} mm above the mouth line", worst_top * 1e3);
            assert!(worst_bottom > 0.0, "{corpus} on {name}: the tongue fell below the chin");
        }
    }
}

/// The cut-away render (from the speaker's left, haskins-ieee F01 on the
/// ICT face and the built-in face) against the same frame uncut: where the
/// tongue's midline surface projects, the uncut image shows the cheek's
/// skin and the cut-away shows the tongue (red, not skin), and the tongue-tip
/// sensor is drawn there in the intraoral teal. Thresholds by hue, since the
/// lighting scales all three channels: skin (0.80, 0.58, 0.48 linear) lit
/// has green above 0.78 of red in sRGB (0.86 measured), the ICT gums and
/// tongue (0.62, 0.20, 0.22) and the built-in cavity's tongue band, dark
/// red with grey ambient light, below 0.70 of it (0.66 measured at most);
/// teal (0, 0.62, 0.70) has green and blue far above red.
#[test]
fn cutaway_render_shows_the_tongue() {
    let Some(dir) = common::shared_dir("cutaway_render_shows_the_tongue") else { return };
    let r = match talkface::render::Renderer::headless(4) {
        Ok(r) => r,
        Err(e) => {
            assert!(!std::env::var("TALKFACE_REQUIRE_RENDER").is_ok_and(|v| v == "1"), "{e}");
            eprintln!("cutaway_render_shows_the_tongue: SKIPPED: {e}");
            return;
        }
    };
    use talkface::render::{Camera, CutAway, MarkerCloud, MeshPose, Palette, Pane, Scene};
    for (name, mesh, lm) in faces("cutaway_render_shows_the_tongue") {
        let (mut a, track) = rigged(&dir.join("data/haskins-ieee"), "F01_B01_S01_R01_N", mesh, &lm);
        let m = mouth_of(&a).clone();
        let t = m.tongue.clone().unwrap();
        let mut st = a.state();
        let mut pose = Pose::default();
        a.pose_into(track.row(100), &mut st, &mut pose).unwrap();
        let sites = a.rig.sites_m();
        let n = sites.len() as f32;
        let c = |k: usize| sites.iter().map(|p| p[k]).sum::<f32>() / n;
        let camera = Camera { target_m: [c(0), c(1) + 0.01, c(2) - 0.035], distance_m: 0.32, yaw: std::f32::consts::FRAC_PI_2, pitch: 0.0, fov_y: 30f32.to_radians() };
        let gpu = r.upload(&a.mesh, 1, None).unwrap();
        let (w, h) = (480u32, 360u32);
        let target = r.target(w, h).unwrap();
        let scene = |cut: bool| Scene {
            panes: vec![Pane {
                pose: MeshPose::Cpu { positions: pose.positions.clone(), normals: pose.normals.clone() },
                markers: vec![
                    MarkerCloud { positions_m: pose.markers_m.clone(), style: Palette::MEASURED },
                    MarkerCloud { positions_m: pose.intraoral_m.clone(), style: Palette::intraoral(Palette::MEASURED) },
                ],
            }],
            camera,
            show_mesh: true,
            show_wireframe: false,
            show_markers: true,
            background: [0.92, 0.92, 0.92],
            cutaway: cut.then(|| CutAway::midsagittal(&a.mesh)),
        };
        let whole = r.render_image(Some(&gpu), &scene(false), &target).unwrap();
        let cut = r.render_image(Some(&gpu), &scene(true), &target).unwrap();
        let out = std::env::temp_dir().join(format!("talkface_mouth_cutaway_{name}.png"));
        cut.write_png(&out).unwrap();
        let vp = camera.view_proj(w as f32 / h as f32);
        let pixel = |img: &talkface::image::Image, p: [f32; 3]| {
            let q = vp.project_point3(glam::Vec3::from(p));
            let (x, y) = (((q.x + 1.0) * 0.5 * w as f32) as u32, ((1.0 - q.y) * 0.5 * h as f32) as u32);
            let i = ((y * w + x) * 4) as usize;
            [img.rgba[i] as i32, img.rgba[i + 1] as i32, img.rgba[i + 2] as i32]
        };
        // Points on the chord between the tip's and the blade's tie vertices,
        // as moved in this frame (a quarter, half and three quarters along).
        // The ICT tongue is a closed body: look 1.5 mm inside it. The
        // built-in face's is the cavity's floor: look 1.5 mm above it, at the
        // far half's inner wall (below it is the chin).
        let mut checked = 0;
        let at = |s: Site| pose.positions[t.primitive][m.ties.iter().find(|x| x.site == s).unwrap().vertex as usize];
        let (tip, tb) = (at(Site::TongueTip), at(Site::TongueBlade));
        let dy = if name == "ict" { -0.0015 } else { 0.0015 };
        for f in [0.25f32, 0.5, 0.75] {
            let p = [tip[0] + f * (tb[0] - tip[0]), tip[1] + f * (tb[1] - tip[1]) + dy, tip[2] + f * (tb[2] - tip[2])];
            let (u, v) = (pixel(&whole, p), pixel(&cut, p));
            eprintln!("{name}: at {}: uncut {u:?}, cut-away {v:?}", mm(p));
            // Skin: green above 0.78 of red; tongue and gums below 0.70 of it.
            assert!(u[1] * 100 > 78 * u[0], "{name}: uncut pixel {u:?} at {} is not skin", mm(p));
            assert!(v[1] * 100 < 70 * v[0], "{name}: cut-away pixel {v:?} at {} is not tongue", mm(p));
            checked += 1;
        }
        assert!(checked >= 1, "{name}: {checked} tongue points checked");
        let tt = m.ties.iter().find(|x| x.site == Site::TongueTip).unwrap();
        let teal = pixel(&cut, pose.intraoral_m[tt.sensor]);
        assert!(teal[1] > teal[0] + 60 && teal[2] > teal[0] + 60, "{name}: the tongue-tip sensor is drawn {teal:?}, not teal");
        let mean = whole.rgba.iter().zip(&cut.rgba).map(|(a, b)| (f64::from(*a) - f64::from(*b)).abs()).sum::<f64>() / whole.rgba.len() as f64;
        // Half the head is gone: 18.9 (built-in) and 21.2 (ICT) levels measured; a cut that does nothing gives 0.
        assert!(mean > 5.0, "{name}: the cut-away differs from the uncut render by only {mean:.1} levels");
        eprintln!("{name}: {checked} tongue pixels checked; tip sensor {teal:?}; mean difference {mean:.1} levels; {}", out.display());
    }
}

/// A lower-incisor sensor (haskins-ieee's TR declared `lower_incisor` here;
/// no shared corpus has one) translates the lower teeth rigidly by its
/// displacement, and moves neither the upper teeth nor the skin.
#[test]
fn lower_incisor_moves_the_lower_teeth_rigidly() {
    let Some(dir) = common::shared_dir("lower_incisor_moves_the_lower_teeth_rigidly") else { return };
    let cdir = dir.join("data/haskins-ieee");
    for (name, mesh, lm) in faces("lower_incisor_moves_the_lower_teeth_rigidly") {
        let corpus = Corpus::open(&cdir).unwrap();
        let track = tracks::read_csv(&cdir.join("tracks/F01_B01_S01_R01_N.csv")).unwrap();
        let (layout, _) = MarkerLayout::from_track(&track, Some("mm")).unwrap().without_absent(&track.data).unwrap();
        let neutral = layout.mean_frame(&track.data).unwrap();
        let mut opts = RigOptions::for_corpus(&corpus);
        opts.marker_sites.insert("TR".into(), Site::LowerIncisor);
        let mut a = Animator::with_options(mesh, &layout, &neutral, Some(&lm), DeformMode::Markers, &opts).unwrap();
        let mut row: Vec<f64> = layout.names.iter().zip(&neutral).fold(vec![f64::NAN; track.columns.len()], |mut r, (n, p)| {
            let i = track.columns.iter().position(|c| *c == format!("{n}_x")).unwrap();
            r[i..i + 3].copy_from_slice(p);
            r
        });
        let mut st = a.state();
        let (mut p0, mut p1) = (Pose::default(), Pose::default());
        a.pose_into(&row, &mut st, &mut p0).unwrap();
        let tr_z = track.columns.iter().position(|c| c == "TR_z").unwrap();
        row[tr_z] += 3.0; // 3 mm superior
        a.pose_into(&row, &mut st, &mut p1).unwrap();
        let teeth = a.mesh.primitives.iter().position(|p| p.name.contains("teeth")).unwrap();
        let lower = tongue::lower_teeth(&a.mesh, mouth_line(&lm));
        let lower: std::collections::HashSet<u32> = lower.iter().filter(|(p, _)| *p == teeth).flat_map(|(_, v)| v.iter().copied()).collect();
        assert!(!lower.is_empty());
        let d = p1.intraoral_displacements_m[mouth_of(&a).sensors.iter().position(|s| s.name == "TR").unwrap()];
        assert!((d[1] - 0.003).abs() < 1e-6 && d[0].abs() < 1e-6 && d[2].abs() < 1e-6, "{name}: TR displacement {d:?}");
        for v in 0..a.mesh.primitives[teeth].vertex_count() {
            let (q0, q1, n) = (p0.positions[teeth][v], p1.positions[teeth][v], a.mesh.primitives[teeth].positions_m[v]);
            if lower.contains(&(v as u32)) {
                for k in 0..3 {
                    assert!((q1[k] - (n[k] + d[k])).abs() < 1e-6, "{name}: lower tooth vertex {v} not moved rigidly");
                }
            } else {
                assert_eq!(q0, q1, "{name}: upper tooth vertex {v} moved");
            }
        }
        assert_eq!(p0.positions[a.rig.skin_primitive], p1.positions[a.rig.skin_primitive], "{name}: the incisor moved the skin");
    }
}

/// `talkface render --cutaway` writes the profile PNG (exit 0) on both faces.
#[test]
fn render_cli_cutaway() {
    let Some(dir) = common::shared_dir("render_cli_cutaway") else { return };
    if talkface::render::Renderer::headless(1).is_err() {
        eprintln!("render_cli_cutaway: SKIPPED: no GPU adapter");
        return;
    }
    let tmp = std::env::temp_dir().join(format!("talkface_mouth_cli_{}", std::process::id()));
    std::fs::create_dir_all(&tmp).unwrap();
    let tracks = dir.join("data/vtl-synth/tracks/JD3_S01_T1.csv");
    let ict = dir.join("meshes/ict-face/face.glb");
    for (tag, mesh) in [("ict", Some(ict.as_path())), ("built-in", None)] {
        let out = tmp.join(format!("{tag}.png"));
        let mut args: Vec<std::ffi::OsString> = vec!["render".into(), "--tracks".into(), tracks.clone().into(), "--time".into(), "1.0".into()];
        if let Some(m) = mesh {
            args.extend(["--mesh".into(), m.into()]);
        }
        args.extend(["--cutaway".into(), "--size".into(), "320x240".into(), "--out".into(), out.clone().into()]);
        let refs: Vec<&std::ffi::OsStr> = args.iter().map(|a| a.as_os_str()).collect();
        let (code, _, err) = common::run_talkface(&refs);
        assert_eq!(code, 0, "{tag}: {err}");
        let img = talkface::image::Image::read_png(&out).unwrap();
        assert_eq!((img.width, img.height), (320, 240));
    }
    std::fs::remove_dir_all(&tmp).ok();
}
