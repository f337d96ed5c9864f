//! The viewer's marker labels and placement editor under egui_kittest on
//! lavapipe: labels toggled from the View menu (snapshot), a marker dragged
//! onto the skin and saved as the corpus's rig file (checked on disk),
//! Revert; and the camera's projection and ray against the renderer's own
//! math and the mesh pick.
#![cfg(feature = "viewer")]

use crate::common;

use std::path::{Path, PathBuf};
use std::time::Instant;

use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use talkface::synth::default_face;
use talkface::geometry::pick::ray_mesh;
use talkface::animate::rig::file::{self as rig_file, RigFile};
use talkface::render::Camera;
use talkface::synth::{self, SynthParams};
use talkface::ui::state::State;
use talkface::ui::ViewerOptions;

/// A one-speaker synthetic corpus (no model: the measured face alone).
fn corpus(dir: &Path) -> PathBuf {
    let params = SynthParams { speakers: 1, sentences: 1, takes: 2, ..SynthParams::default() };
    let c = dir.join("corpus");
    synth::write_corpus(&synth::generate(&params).unwrap(), &c, false).unwrap();
    c
}

fn harness<'a>(corpus: &Path) -> Harness<'a, common::viewer::AppUnderTest> {
    let options = ViewerOptions { corpus: Some(corpus.to_owned()), utterance: Some("spk1_s01_t2".into()), muted: true, ..Default::default() };
    let mut h = common::viewer::app_harness(options, true);
    h.state_mut().clock_mut().freeze(Instant::now());
    h.run();
    h
}

fn menu_toggle(h: &mut Harness<'_, common::viewer::AppUnderTest>, item: &str) {
    h.get_by_label("View").click();
    h.run();
    h.get_by_label(item).click();
    h.run();
    // Close the menu (it stays open after a checkbox).
    h.key_press(egui::Key::Escape);
    h.run();
}

#[test]
fn labels_toggle_from_the_view_menu() {
    if !common::gpu_available(1) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let c = corpus(dir.path());
    let mut h = harness(&c);
    assert!(h.state().errors().is_empty(), "{:?}", h.state().errors());
    assert!(h.query_by_label("upper_lip_center").is_none(), "labels shown before the toggle");
    menu_toggle(&mut h, "marker labels");
    assert!(h.state().state.show_marker_labels);
    let rig = h.state().face().rig().unwrap().clone();
    assert_eq!(rig.len(), 12);
    // Each name beside the face on its marker's side, no lower than needed,
    // and no two names overlapping.
    let mid = h.state().face().marker_screen_position("upper_lip_center", 0).unwrap().x;
    let mut rects = Vec::new();
    for m in &rig.markers {
        let r = h.get_by_label(&m.name).rect();
        let at = h.state().face().marker_screen_position(&m.name, 0).unwrap();
        let side_ok = if (at.x - mid).abs() <= 0.5 { r.max.x < at.x || r.min.x > at.x } else if at.x < mid { r.max.x < at.x } else { r.min.x > at.x };
        assert!(side_ok, "{} at {at:?}, label {r:?}", m.name);
        assert!((r.center().y - at.y).abs() < 100.0, "{} at {at:?}, label {r:?}", m.name);
        let face = h.state().face().view_rect().unwrap();
        assert!(face.contains_rect(r), "{}: label {r:?} outside the view {face:?}", m.name);
        rects.push((m.name.clone(), r));
    }
    for (i, (a, ra)) in rects.iter().enumerate() {
        for (b, rb) in &rects[i + 1..] {
            assert!(!ra.shrink(0.5).intersects(rb.shrink(0.5)), "labels {a} {ra:?} and {b} {rb:?} overlap");
        }
    }
    // Persisted, and an older state without the field reads as off.
    let json = serde_json::to_string(&h.state().state).unwrap();
    assert!(serde_json::from_str::<State>(&json).unwrap().show_marker_labels);
    assert!(!serde_json::from_str::<State>("{}").unwrap().show_marker_labels);
    // Tolerance as tests/viewer.rs: other Mesa builds round edges differently.
    let name = if common::gl_backend() { "viewer_marker_labels_gl" } else { "viewer_marker_labels" };
    h.snapshot_options(name, &egui_kittest::SnapshotOptions::new().max_failed_pixels(1000));
    menu_toggle(&mut h, "marker labels");
    assert!(h.query_by_label("upper_lip_center").is_none(), "labels still shown after the toggle");
}

/// Presses at `from`, moves in steps to `to`, releases there.
fn drag(h: &mut Harness<'_, common::viewer::AppUnderTest>, from: egui::Pos2, to: egui::Pos2) {
    h.hover_at(from);
    h.run();
    h.drag_at(from);
    h.run();
    for k in 1..=4 {
        h.hover_at(from + (to - from) * (k as f32 / 4.0));
        h.run();
    }
    h.drop_at(to);
    h.run();
    h.run();
}

#[test]
fn drag_a_marker_onto_the_skin_and_save_the_rig_file() {
    if !common::gpu_available(1) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let c = corpus(dir.path());
    let path = rig_file::rig_file_path(&c, default_face::NAME);
    let mut h = harness(&c);
    menu_toggle(&mut h, "edit placement");
    assert!(h.query_by_label_contains("Edit placement: drag a marker").is_some());
    let before = h.state().face().rig().unwrap().clone();
    let ul = &before.markers[before.marker_index("upper_lip_center").unwrap()];
    let from = h.state().face().marker_screen_position("upper_lip_center", 0).unwrap();
    // Up towards the nose: the skin above the upper lip.
    let to = from + egui::vec2(3.0, -10.0);
    drag(&mut h, from, to);
    let after = h.state().face().rig().unwrap().clone();
    let moved = &after.markers[after.marker_index("upper_lip_center").unwrap()];
    assert_ne!(moved.vertex, ul.vertex, "the marker did not move");
    // It went to a vertex drawn where it was dropped (a corner of the
    // triangle under the pointer: the lip's triangles are about 1 mm, a few points).
    let at = h.state().face().screen_position_of(moved.site_m, 0).unwrap();
    assert!(at.distance(to) < 4.0, "dropped at {to:?}, vertex drawn at {at:?}");
    // The others stayed.
    for m in after.markers.iter().filter(|m| m.name != "upper_lip_center") {
        assert_eq!(m.vertex, before.markers[before.marker_index(&m.name).unwrap()].vertex, "{}", m.name);
    }
    assert!(h.query_by_label_contains("(not saved)").is_some());
    // The editor as it looks: the neutral face, the bar with the notice.
    let name = if common::gl_backend() { "viewer_placement_edit_gl" } else { "viewer_placement_edit" };
    h.snapshot_options(name, &egui_kittest::SnapshotOptions::new().max_failed_pixels(1000));
    assert!(!path.exists(), "written before Save");
    // Dropped off the face: nothing changes.
    let ll = h.state().face().marker_screen_position("lower_lip_center", 0).unwrap();
    let rect = h.get_by_label_contains("Edit placement: drag a marker").rect();
    drag(&mut h, ll, egui::pos2(rect.min.x + 4.0, ll.y - 150.0).max(egui::pos2(rect.min.x, 40.0)));
    let still = h.state().face().rig().unwrap().clone();
    assert_eq!(still.markers, after.markers);
    // Save: the file on disk holds the new vertex, and says where it was written.
    h.get_by_label("Save placement").click();
    h.run();
    h.run();
    let notice = h.state().face().edit.notice.clone();
    assert_eq!(notice, Some(format!("saved placement to {}", path.display())));
    assert!(h.query_by_label_contains("saved placement to").is_some(), "the notice is not shown");
    let (mesh, _) = default_face::load().unwrap();
    let file = RigFile::load(&path, &mesh, default_face::NAME).unwrap();
    let entry = file.markers.iter().find(|m| m.name == "upper_lip_center").unwrap();
    assert_eq!(entry.vertex, Some(moved.vertex));
    assert_eq!(file.markers.len(), 12);
    assert!(matches!(h.state().face().rig().unwrap().method, talkface::animate::rig::RigMethod::RigFile { .. }));
    // Another drag, then Revert: back to the file on disk, which is unchanged.
    let saved = std::fs::read_to_string(&path).unwrap();
    let cl = h.state().face().marker_screen_position("chin_lower", 0).unwrap();
    drag(&mut h, cl, cl + egui::vec2(6.0, 6.0));
    assert!(h.state().face().edit.pending.is_some());
    h.get_by_label("Revert").click();
    h.run();
    h.run();
    assert!(h.state().face().edit.pending.is_none());
    let reverted = h.state().face().rig().unwrap().clone();
    assert_eq!(reverted.markers, after.markers);
    assert_eq!(std::fs::read_to_string(&path).unwrap(), saved);
    assert!(h.state().errors().is_empty(), "{:?}", h.state().errors());
}

/// The camera's projection is the renderer's `view_proj`; its ray through
/// a pixel projects back to that pixel and hits the built-in face's skin at
/// the vertex whose projection it passes through.
#[test]
fn camera_rays_hit_the_vertex_they_pass_through() {
    let (mesh, lm) = default_face::load().unwrap();
    let sites: Vec<[f32; 3]> = lm.markers.iter().map(|m| m.position_m).collect();
    let mut cam = Camera::framing_face(&mesh, &sites);
    let size = [400.0f32, 300.0];
    // The target projects to the centre, and the centre's ray points at it.
    let c = cam.project(cam.target_m, size).unwrap();
    assert!((c[0] - 200.0).abs() < 1e-3 && (c[1] - 150.0).abs() < 1e-3, "{c:?}");
    let (o, d) = cam.ray([200.0, 150.0], size);
    let want = glam::Vec3::from(cam.target_m) - glam::Vec3::from(o);
    assert!(glam::Vec3::from(d).angle_between(want) < 1e-5);
    // Up is up: a point above the target projects above the centre.
    let above = cam.project([cam.target_m[0], cam.target_m[1] + 0.01, cam.target_m[2]], size).unwrap();
    assert!(above[1] < 150.0);
    let skin = &mesh.primitives[lm.primitive];
    for yaw_deg in [0.0f32, 30.0] {
        cam.yaw = yaw_deg.to_radians();
        for m in lm.markers.iter().filter(|m| yaw_deg == 0.0 || m.position_m[0] >= 0.0) {
            let v = skin.positions_m[m.vertex];
            let px = cam.project(v, size).unwrap();
            let (o, d) = cam.ray(px, size);
            // A point along the ray projects back to the same pixel.
            let q = [0, 1, 2].map(|k| o[k] + 0.3 * d[k]);
            let back = cam.project(q, size).unwrap();
            assert!((back[0] - px[0]).abs() < 0.01 && (back[1] - px[1]).abs() < 0.01, "{back:?} vs {px:?}");
            let hit = ray_mesh(&skin.positions_m, &skin.indices, o, d).unwrap_or_else(|| panic!("{} missed", m.name));
            let gap_mm = 1000.0 * glam::Vec3::from(hit.point_m).distance(glam::Vec3::from(v));
            assert!(gap_mm < 0.05, "{} at yaw {yaw_deg}: hit {gap_mm:.3} mm from the vertex", m.name);
            // The hit triangle has the vertex (or its UV-seam twin) as a corner, and snaps to it.
            let corners = &skin.indices[3 * hit.triangle..3 * hit.triangle + 3];
            assert!(corners.iter().any(|&k| skin.positions_m[k as usize] == v), "{}: the hit triangle {corners:?} lacks vertex {}", m.name, m.vertex);
            assert_eq!(skin.positions_m[hit.nearest_vertex], v, "{}", m.name);
        }
    }
}
