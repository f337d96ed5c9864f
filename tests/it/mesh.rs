//! The mesh module: CpuMesh, glTF import / export / structural check, OBJ
//! import, landmarks, the preview renderer and the procedural head.

use crate::common;

use std::ffi::OsStr;
use std::path::{Path, PathBuf};

use serde_json::{Value, json};
use talkface::mesh::io::gltf::{self, ExportOptions, ImportLimits};
use talkface::mesh::io::landmarks::Landmarks;
use talkface::mesh::io::{gltf_check, obj};
use talkface::mesh::{CpuMesh, Material, MorphTarget, Primitive};
use talkface::preview;
use talkface::synth::procedural;

fn manifest() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn ict_dir(test: &str) -> Option<PathBuf> {
    let shared = common::shared_dir(test)?;
    let dir = shared.join("meshes/ict-face");
    if !dir.join("face.glb").is_file() {
        if std::env::var("TALKFACE_REQUIRE_SHARED").is_ok_and(|v| v == "1") {
            panic!("{test}: TALKFACE_REQUIRE_SHARED=1 but {} is missing", dir.join("face.glb").display());
        }
        eprintln!("{test}: SKIPPED: no {}", dir.join("face.glb").display());
        return None;
    }
    Some(dir)
}

fn dist(a: [f32; 3], b: [f32; 3]) -> f32 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// A small two-primitive mesh with UVs, colours and two morph targets.
fn sample_mesh() -> CpuMesh {
    let quad = Primitive {
        name: "skin".into(),
        positions_m: vec![[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.1, 0.1, 0.0], [0.0, 0.1, 0.0]],
        normals: vec![],
        uvs: Some(vec![[0.0, 1.0], [1.0, 1.0], [1.0, 0.0], [0.0, 0.0]]),
        colors: Some(vec![[1.0, 0.0, 0.0, 1.0], [0.0, 1.0, 0.0, 1.0], [0.0, 0.0, 1.0, 1.0], [1.0, 1.0, 1.0, 1.0]]),
        indices: vec![0, 1, 2, 0, 2, 3],
        material: Material { name: "M_skin".into(), base_color: [0.8, 0.6, 0.5, 1.0], roughness: 0.6, metallic: 0.0, double_sided: false },
        targets: vec![
            MorphTarget { position_deltas_m: vec![[0.0; 3], [0.0; 3], [0.0, 0.0, 0.02], [0.0; 3]], normal_deltas: None },
            MorphTarget { position_deltas_m: vec![[0.0; 3]; 4], normal_deltas: None },
        ],
    };
    let tri = Primitive {
        name: "teeth".into(),
        positions_m: vec![[0.0, 0.0, 0.05], [0.02, 0.0, 0.05], [0.0, 0.02, 0.05]],
        normals: vec![],
        uvs: None,
        colors: None,
        indices: vec![0, 1, 2],
        material: Material { name: "M_teeth".into(), base_color: [0.9, 0.9, 0.8, 1.0], roughness: 0.3, metallic: 0.0, double_sided: true },
        targets: vec![
            MorphTarget { position_deltas_m: vec![[0.0, -0.01, 0.0]; 3], normal_deltas: None },
            MorphTarget { position_deltas_m: vec![[0.0; 3]; 3], normal_deltas: None },
        ],
    };
    let mut m = CpuMesh {
        name: "sample".into(),
        primitives: vec![quad, tri],
        target_names: vec!["jawOpen".into(), "mouthClose".into()],
        default_weights: vec![0.0, 0.25],
    };
    m.compute_target_normal_deltas();
    m
}

fn assert_close(a: &CpuMesh, b: &CpuMesh, tol: f32) {
    assert_eq!(a.primitives.len(), b.primitives.len());
    assert_eq!(a.target_names, b.target_names);
    for (pa, pb) in a.primitives.iter().zip(&b.primitives) {
        assert_eq!(pa.name, pb.name);
        assert_eq!(pa.indices, pb.indices);
        assert_eq!(pa.positions_m.len(), pb.positions_m.len());
        for (x, y) in pa.positions_m.iter().zip(&pb.positions_m) {
            assert!(dist(*x, *y) <= tol, "{x:?} vs {y:?}");
        }
        for (x, y) in pa.normals.iter().zip(&pb.normals) {
            assert!(dist(*x, *y) <= 1e-4, "normal {x:?} vs {y:?}");
        }
        for (ta, tb) in pa.targets.iter().zip(&pb.targets) {
            for (x, y) in ta.position_deltas_m.iter().zip(&tb.position_deltas_m) {
                assert!(dist(*x, *y) <= tol, "delta {x:?} vs {y:?}");
            }
        }
        assert_eq!(pa.uvs.is_some(), pb.uvs.is_some());
        assert_eq!(pa.colors.is_some(), pb.colors.is_some());
        if let (Some(ca), Some(cb)) = (&pa.colors, &pb.colors) {
            for (x, y) in ca.iter().zip(cb) {
                assert!((0..4).all(|k| (x[k] - y[k]).abs() <= 0.5 / 255.0 + 1e-6), "colour {x:?} vs {y:?}");
            }
        }
        assert_eq!(pa.material.base_color, pb.material.base_color);
    }
}

#[test]
fn ict_face_imports_with_its_morphs_and_landmarks() {
    let Some(dir) = ict_dir("ict_face_imports") else { return };
    let mesh = gltf::load(&dir.join("face.glb")).unwrap();
    mesh.validate().unwrap();
    assert_eq!(mesh.primitives.len(), 4);
    assert_eq!(mesh.vertex_count(), 24_947);
    let names: Vec<&str> = mesh.primitives.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(names, ["skin", "gums_tongue", "teeth", "eyeballs"]);
    assert_eq!(mesh.primitives[0].vertex_count(), 14_629);
    assert_eq!(mesh.target_names.len(), 12);
    for n in ["jawOpen", "mouthClose", "mouthFunnel", "mouthPucker", "mouthSmile_L", "mouthSmile_R", "mouthStretch_L", "mouthUpperUp_R"] {
        assert!(mesh.target_index(n).is_some(), "{n}");
    }
    assert!(mesh.primitives[0].colors.is_some() && mesh.primitives[0].uvs.is_some());
    assert!(mesh.primitives[0].targets[0].normal_deltas.is_some());
    let report = gltf_check::check_file(&dir.join("face.glb")).unwrap();
    assert!(report.is_ok(), "{:?}", report.errors);
    assert_eq!(report.vertices, 24_947);

    let lm = Landmarks::load(&dir.join("landmarks.toml")).unwrap();
    assert_eq!(lm.markers.len(), 12);
    assert_eq!(lm.landmarks.len(), 68);
    assert_eq!(lm.marker("chin_lower").unwrap().region, "chin");
    lm.check_against(&mesh, 2e-5).unwrap();
    // jawOpen moves the chin down (and back), the upper lip hardly.
    let w = mesh.weights_from_pairs(&[("jawOpen".into(), 1.0)]).unwrap();
    let open = mesh.apply_morph_weights(&w).unwrap();
    let chin = lm.marker("chin_lower").unwrap();
    let moved = open.primitives[0].positions_m[chin.vertex];
    assert!(moved[1] < chin.position_m[1] - 0.02, "chin {:?} -> {moved:?}", chin.position_m);
    let ul = lm.marker("upper_lip_center").unwrap();
    assert!(dist(open.primitives[0].positions_m[ul.vertex], ul.position_m) < 0.005);
}

#[test]
fn glb_export_round_trips_and_passes_the_check() {
    let mesh = sample_mesh();
    let bytes = gltf::to_glb(&mesh, &ExportOptions::default()).unwrap();
    let report = gltf_check::check_bytes(&bytes, None, Path::new("mem.glb")).unwrap();
    assert!(report.is_ok(), "{:?}", report.errors);
    assert_eq!((report.meshes, report.primitives, report.vertices, report.targets), (1, 2, 7, 2));
    let back = gltf::from_bytes(&bytes, None, Path::new("mem.glb"), &ImportLimits::default()).unwrap();
    assert_close(&mesh, &back, 0.0);
    assert_eq!(back.default_weights, vec![0.0, 0.25]);
    assert!(back.primitives[1].material.double_sided);
    // The all-zero target is an accessor without a bufferView; re-export is byte-identical.
    assert_eq!(gltf::to_glb(&back, &ExportOptions::default()).unwrap(), bytes);
    // JSON: min/max on POSITION, targetNames, weights.
    let json = glb_json(&bytes);
    assert_eq!(json["meshes"][0]["extras"]["targetNames"], json!(["jawOpen", "mouthClose"]));
    let pos = &json["accessors"][json["meshes"][0]["primitives"][0]["attributes"]["POSITION"].as_u64().unwrap() as usize];
    assert_eq!(pos["max"], json!([0.1, 0.1, 0.0]));
}

fn glb_json(bytes: &[u8]) -> Value {
    let len = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
    serde_json::from_slice(&bytes[20..20 + len]).unwrap()
}

fn glb_from_json(json: &Value, bin: &[u8]) -> Vec<u8> {
    let mut j = serde_json::to_vec(json).unwrap();
    while j.len() % 4 != 0 {
        j.push(b' ');
    }
    let mut b = bin.to_vec();
    while b.len() % 4 != 0 {
        b.push(0);
    }
    let total = 12 + 8 + j.len() + if b.is_empty() { 0 } else { 8 + b.len() };
    let mut out = Vec::new();
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(j.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&j);
    if !b.is_empty() {
        out.extend_from_slice(&(b.len() as u32).to_le_bytes());
        out.extend_from_slice(b"BIN\0");
        out.extend_from_slice(&b);
    }
    out
}

#[test]
fn gltf_with_external_bin_and_data_uri_read_alike() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = sample_mesh();
    let glb = dir.path().join("m.glb");
    gltf::write_glb(&mesh, &glb, &ExportOptions::default()).unwrap();
    let sep = dir.path().join("sep.gltf");
    gltf::write_gltf(&mesh, &sep, &ExportOptions::default(), false).unwrap();
    assert!(dir.path().join("sep.bin").is_file());
    let emb = dir.path().join("emb.gltf");
    gltf::write_gltf(&mesh, &emb, &ExportOptions::default(), true).unwrap();
    let a = gltf::load(&glb).unwrap();
    for p in [&sep, &emb] {
        let report = gltf_check::check_file(p).unwrap();
        assert!(report.is_ok(), "{}: {:?}", p.display(), report.errors);
        assert_close(&a, &gltf::load(p).unwrap(), 0.0);
    }
    // A missing external buffer names both files.
    std::fs::remove_file(dir.path().join("sep.bin")).unwrap();
    let e = gltf::load(&sep).unwrap_err().to_string();
    assert!(e.contains("sep.gltf") && e.contains("sep.bin"), "{e}");
}

/// f32 little-endian bytes.
fn f32s(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

#[test]
fn import_flattens_nodes_and_reads_strips_sparse_and_zero_accessors() {
    // Buffer: positions of a unit right triangle (3 x VEC3) at 0, a strip of 4 vertices at 36,
    // sparse indices (u16) at 84, sparse values at 88, colours (u8 normalized RGBA) at 100.
    let mut bin = f32s(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
    bin.extend(f32s(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0, 1.0, 0.0]));
    bin.extend(1u16.to_le_bytes());
    bin.extend([0, 0]);
    bin.extend(f32s(&[0.0, 0.0, 0.5]));
    bin.extend([255, 0, 0, 255, 0, 255, 0, 255, 0, 0, 255, 255]);
    let uri = format!("data:application/octet-stream;base64,{}", talkface::mesh::io::base64::encode(&bin));
    let doc = json!({
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0, 2]}],
        "nodes": [
            {"name": "parent", "translation": [0.0, 1.0, 0.0], "children": [1]},
            {"name": "child", "mesh": 0, "scale": [2.0, 2.0, 2.0]},
            {"name": "mirror", "mesh": 1, "scale": [-1.0, 1.0, 1.0], "rotation": [0.0, 0.0, 0.0, 1.0]}
        ],
        "meshes": [
            {"name": "tri", "primitives": [{
                "attributes": {"POSITION": 0, "COLOR_0": 5},
                "targets": [{"POSITION": 2}, {"POSITION": 3}]
            }], "extras": {"targetNames": ["lift", "still"]}},
            {"name": "strip", "primitives": [{"attributes": {"POSITION": 1}, "mode": 5}]}
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0,0,0], "max": [1,1,0]},
            {"bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC3", "min": [0,0,0], "max": [1,1,0]},
            {"componentType": 5126, "count": 3, "type": "VEC3", "min": [0,0,0], "max": [0,0,0.5],
             "sparse": {"count": 1, "indices": {"bufferView": 2, "componentType": 5123}, "values": {"bufferView": 3}}},
            {"componentType": 5126, "count": 3, "type": "VEC3", "min": [0,0,0], "max": [0,0,0]},
            {"bufferView": 4, "componentType": 5121, "normalized": true, "count": 3, "type": "VEC4"},
            {"bufferView": 4, "componentType": 5121, "normalized": true, "count": 3, "type": "VEC4"}
        ],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 36},
            {"buffer": 0, "byteOffset": 36, "byteLength": 48},
            {"buffer": 0, "byteOffset": 84, "byteLength": 2},
            {"buffer": 0, "byteOffset": 88, "byteLength": 12},
            {"buffer": 0, "byteOffset": 100, "byteLength": 12}
        ],
        "buffers": [{"byteLength": bin.len(), "uri": uri}]
    });
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("scene.gltf");
    std::fs::write(&path, serde_json::to_vec_pretty(&doc).unwrap()).unwrap();
    let m = gltf::load(&path).unwrap();
    assert_eq!(m.primitives.len(), 2);
    assert_eq!(m.target_names, ["lift", "still"]);
    let tri = &m.primitives[0];
    // Node transforms: scale 2 then translate by +1 in y.
    assert_eq!(tri.positions_m, vec![[0.0, 1.0, 0.0], [2.0, 1.0, 0.0], [0.0, 3.0, 0.0]]);
    assert_eq!(tri.indices, vec![0, 1, 2]);
    assert!(dist(tri.normals[0], [0.0, 0.0, 1.0]) < 1e-6, "computed normals");
    // Sparse target: only vertex 1 moves, by 0.5 * scale 2 in z; the other target is zeros.
    assert_eq!(tri.targets[0].position_deltas_m, vec![[0.0; 3], [0.0, 0.0, 1.0], [0.0; 3]]);
    assert!(tri.targets[1].is_zero());
    assert_eq!(tri.colors.as_ref().unwrap()[1], [0.0, 1.0, 0.0, 1.0]);
    // The strip became two triangles; the mirror flipped x and the winding, so
    // the normals still face +z.
    let strip = &m.primitives[1];
    assert_eq!(strip.triangle_count(), 2);
    assert_eq!(strip.positions_m[1], [-1.0, 0.0, 0.0]);
    assert!(strip.normals.iter().all(|n| dist(*n, [0.0, 0.0, 1.0]) < 1e-6), "{:?}", strip.normals);
    assert_eq!(strip.targets.len(), 2, "targets of other meshes are zero here");
    // The checker agrees that the file is sound.
    let report = gltf_check::check_file(&path).unwrap();
    assert!(report.is_ok(), "{:?}", report.errors);
}

/// Expects `bytes` (written as `name`) to fail to load with an error naming the
/// file and containing `words`.
fn expect_load_error(dir: &Path, name: &str, bytes: &[u8], words: &[&str]) {
    let path = dir.join(name);
    std::fs::write(&path, bytes).unwrap();
    let e = gltf::load(&path).expect_err(name).to_string();
    assert!(e.contains(name), "{name}: error does not name the file: {e}");
    for w in words {
        assert!(e.contains(w), "{name}: `{w}` not in: {e}");
    }
}

#[test]
fn bad_gltf_files_give_errors_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let good = gltf::to_glb(&sample_mesh(), &ExportOptions::default()).unwrap();
    expect_load_error(d, "syntax.gltf", b"{ \"asset\": ", &["invalid glTF JSON"]);
    expect_load_error(d, "v1.gltf", br#"{"asset": {"version": "1.0"}}"#, &["version"]);
    expect_load_error(d, "truncated.glb", &good[..good.len() / 2], &["GLB header says"]);
    expect_load_error(d, "short.glb", b"glTF", &["GLB"]);
    expect_load_error(d, "empty.gltf", br#"{"asset": {"version": "2.0"}}"#, &["no mesh"]);

    let (json, bin) = gltf::to_gltf_parts(&sample_mesh(), &ExportOptions::default()).unwrap();
    let with = |f: &dyn Fn(&mut Value)| {
        let mut j = json.clone();
        f(&mut j);
        glb_from_json(&j, &bin)
    };
    let pos0 = json["meshes"][0]["primitives"][0]["attributes"]["POSITION"].as_u64().unwrap() as usize;
    let idx0 = json["meshes"][0]["primitives"][0]["indices"].as_u64().unwrap() as usize;
    expect_load_error(d, "oob.glb", &with(&|j| j["accessors"][pos0]["count"] = json!(1000)), &["accessor", "bufferView"]);
    expect_load_error(d, "badview.glb", &with(&|j| j["accessors"][pos0]["bufferView"] = json!(999)), &["bufferView 999"]);
    expect_load_error(d, "lines.glb", &with(&|j| j["meshes"][0]["primitives"][0]["mode"] = json!(1)), &["lines"]);
    expect_load_error(d, "node.glb", &with(&|j| j["scenes"][0]["nodes"] = json!([7])), &["node 7"]);
    expect_load_error(d, "draco.glb", &with(&|j| j["extensionsRequired"] = json!(["KHR_draco_mesh_compression"])), &["KHR_draco"]);
    // An index past the vertex count.
    let mut bad_index = good.clone();
    let view = json["accessors"][idx0]["bufferView"].as_u64().unwrap() as usize;
    let at = json["bufferViews"][view]["byteOffset"].as_u64().unwrap() as usize;
    let bin_start = good.len() - bin.len();
    bad_index[bin_start + at..bin_start + at + 2].copy_from_slice(&9u16.to_le_bytes());
    expect_load_error(d, "index.glb", &bad_index, &["out of range"]);
    // Size limit.
    let big = d.join("big.glb");
    std::fs::write(&big, &good).unwrap();
    let limits = ImportLimits { max_file_bytes: 100, ..Default::default() };
    let e = gltf::load_with(&big, &limits).unwrap_err().to_string();
    assert!(e.contains("big.glb") && e.contains("limit"), "{e}");
    let limits = ImportLimits { max_vertices: 5, ..Default::default() };
    let e = gltf::load_with(&big, &limits).unwrap_err().to_string();
    assert!(e.contains("big.glb") && e.contains("vertices"), "{e}");
    // A missing file.
    let e = gltf::load(&d.join("nope.glb")).unwrap_err().to_string();
    assert!(e.contains("nope.glb"), "{e}");
}

#[test]
fn the_structural_check_finds_what_is_wrong() {
    let (json, bin) = gltf::to_gltf_parts(&sample_mesh(), &ExportOptions::default()).unwrap();
    let pos0 = json["meshes"][0]["primitives"][0]["attributes"]["POSITION"].as_u64().unwrap() as usize;
    let check = |f: &dyn Fn(&mut Value)| {
        let mut j = json.clone();
        f(&mut j);
        gltf_check::check_bytes(&glb_from_json(&j, &bin), None, Path::new("t.glb")).unwrap()
    };
    assert!(check(&|_| {}).is_ok());
    let r = check(&|j| j["accessors"][pos0]["max"] = json!([0.5, 0.1, 0.0]));
    assert!(r.errors.iter().any(|e| e.contains("max")), "{:?}", r.errors);
    let r = check(&|j| {
        j["accessors"][pos0].as_object_mut().unwrap().remove("min");
    });
    assert!(r.errors.iter().any(|e| e.contains("min and max")), "{:?}", r.errors);
    let r = check(&|j| j["accessors"][pos0]["byteOffset"] = json!(2));
    assert!(r.errors.iter().any(|e| e.contains("multiple")), "{:?}", r.errors);
    let r = check(&|j| j["accessors"][pos0]["count"] = json!(100));
    assert!(r.errors.iter().any(|e| e.contains("bufferView")), "{:?}", r.errors);
    let r = check(&|j| j["meshes"][0]["weights"] = json!([0.0]));
    assert!(r.errors.iter().any(|e| e.contains("weights")), "{:?}", r.errors);
    let r = check(&|j| j["meshes"][0]["extras"]["targetNames"] = json!(["a"]));
    assert!(r.errors.iter().any(|e| e.contains("targetNames")), "{:?}", r.errors);
    let r = check(&|j| j["bufferViews"][0]["byteLength"] = json!(1_000_000));
    assert!(r.errors.iter().any(|e| e.contains("outside buffer")), "{:?}", r.errors);
}

fn write(path: &Path, text: &str) {
    std::fs::write(path, text).unwrap();
}

/// A unit cube (cm) with quads, per-face UVs (so corners split), no normals.
fn cube_obj(scale_top: f32) -> String {
    let mut s = String::from("# cube\nmtllib cube.mtl\no cube\n");
    for (x, y, z) in [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (0, 0, 1), (1, 0, 1), (1, 1, 1), (0, 1, 1)] {
        let yy = if y == 1 { scale_top } else { 0.0 };
        s.push_str(&format!("v {x} {yy} {z}\n"));
    }
    s.push_str("vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nusemtl skin\ns 1\n");
    // Faces, counter-clockwise from outside; the last one with negative indices.
    s.push_str("f 1/1 4/2 3/3 2/4\nf 5/1 6/2 7/3 8/4\nf 1/1 2/2 6/3 5/4\nf 4/1 8/2 7/3 3/4\nf 1/1 5/2 8/3 4/4\n");
    s.push_str("f -7/-4 -6/-3 -2/-2 -3/-1\n");
    s
}

#[test]
fn obj_import_with_blendshapes() {
    let dir = tempfile::tempdir().unwrap();
    let neutral = dir.path().join("neutral.obj");
    let tall = dir.path().join("tall.obj");
    write(&neutral, &cube_obj(1.0));
    write(&tall, &cube_obj(2.0));
    let m = obj::import_obj(&neutral, &[("stretch".into(), tall.clone())], obj::Units::Cm).unwrap();
    m.validate().unwrap();
    let p = &m.primitives[0];
    assert_eq!(p.name, "skin");
    assert_eq!(p.triangle_count(), 12);
    // 24 corners, 20 distinct (position, uv) pairs: split where UVs differ, shared where equal.
    assert_eq!(p.vertex_count(), 20);
    assert!(p.uvs.is_some());
    // Units: 1 cm; the top moves up by 1 cm.
    let b = m.bounds().unwrap();
    assert!(dist(b.max, [0.01, 0.01, 0.01]) < 1e-7);
    for (q, d) in p.positions_m.iter().zip(&p.targets[0].position_deltas_m) {
        let want = if q[1] > 0.005 { 0.01 } else { 0.0 };
        assert!((d[1] - want).abs() < 1e-7 && d[0] == 0.0 && d[2] == 0.0, "{q:?} {d:?}");
    }
    // Smooth normals shared across the UV seams point outwards.
    let c = [0.005, 0.005, 0.005];
    for (q, n) in p.positions_m.iter().zip(&p.normals) {
        let out = [q[0] - c[0], q[1] - c[1], q[2] - c[2]];
        assert!(out[0] * n[0] + out[1] * n[1] + out[2] * n[2] > 0.0);
    }
    // Through the CLI: GLB that passes the check and re-imports with the deltas.
    let out = dir.path().join("cube.glb");
    let morph_arg = format!("stretch={}", tall.display());
    let args: Vec<&OsStr> = vec![
        "mesh".as_ref(),
        "import".as_ref(),
        "--obj".as_ref(),
        neutral.as_os_str(),
        "--morph".as_ref(),
        morph_arg.as_ref(),
        "--units".as_ref(),
        "cm".as_ref(),
        "--out".as_ref(),
        out.as_os_str(),
    ];
    let (code, _, err) = common::run_talkface(&args);
    assert_eq!(code, 0, "{err}");
    assert!(gltf_check::check_file(&out).unwrap().is_ok());
    let back = gltf::load(&out).unwrap();
    assert_eq!(back.target_names, ["stretch"]);
    assert_close(&m, &back, 0.0);
}

#[test]
fn bad_obj_files_name_the_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let cases: [(&str, &str, &str); 6] = [
        ("num.obj", "v 0 0 0\nv 1 x 0\n", "line 2"),
        ("idx.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n", "line 4"),
        ("zero.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n", "index 0"),
        ("two.obj", "v 0 0 0\nv 1 0 0\nf 1 2\n", "at least 3"),
        ("vt.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/5 2 3\n", "texture index"),
        ("nofaces.obj", "v 0 0 0\n", "no faces"),
    ];
    for (name, text, word) in cases {
        let p = d.join(name);
        write(&p, text);
        let e = obj::import_obj(&p, &[], obj::Units::M).unwrap_err().to_string();
        assert!(e.contains(name) && e.contains(word), "{name}: {e}");
    }
    let neutral = d.join("n.obj");
    write(&neutral, &cube_obj(1.0));
    let other = d.join("other.obj");
    write(&other, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
    let e = obj::import_obj(&neutral, &[("x".into(), other)], obj::Units::M).unwrap_err().to_string();
    assert!(e.contains("other.obj") && e.contains("3 vertices") && e.contains("8"), "{e}");
    let (code, _, err) = common::run_talkface(&[
        "mesh".as_ref(),
        "import".as_ref(),
        "--obj".as_ref(),
        d.join("missing.obj").as_os_str(),
        "--out".as_ref(),
        d.join("o.glb").as_os_str(),
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("missing.obj"), "{err}");
}

#[test]
fn landmarks_errors_name_the_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("lm.toml");
    let cases = [
        ("[meta]\nunits = \"m\"\n[[marker]]\nname = \"a\"\nregion = \"chin\"\nvertex = 1\nposition = [0, 0]\n", "position"),
        ("[meta]\nunits = \"ft\"\n", "units"),
        ("[meta]\nunits = \"m\"\n[[marker]]\nname = \"a\"\nvertex = 1\nposition = [0, 0, 0]\n", "no region"),
        ("[meta\n", "line 1"),
        ("[[marker]]\nname = \"a\"\nregion = \"chin\"\nvertex = 1\nposition = [0, 0, 0]\n", "meta"),
        ("[meta]\nunits = \"m\"\n[[marker]]\nname = \"a\"\nregion = \"chin\"\nposition = [0, 0, 0]\n", "vertex"),
    ];
    for (text, word) in cases {
        write(&p, text);
        let e = Landmarks::load(&p).unwrap_err().to_string();
        assert!(e.contains("lm.toml") && e.contains(word), "{text:?}: {e}");
    }
    write(&p, "[meta]\nunits = \"mm\"\n[[marker]]\nname = \"a\"\nregion = \"chin\"\nvertex = 2\nposition = [10, 0, 0]\n");
    let lm = Landmarks::load(&p).unwrap();
    assert_eq!(lm.markers[0].position_m, [0.01, 0.0, 0.0]);
    let e = lm.check_against(&sample_mesh(), 1e-3).unwrap_err().to_string();
    assert!(e.contains("lm.toml") && e.contains("mm from"), "{e}");
}

#[test]
fn preview_renders_a_face_and_the_cli_writes_png() {
    let head = gltf::load(&manifest().join("assets/default_face.glb")).unwrap();
    let opts = preview::PreviewOptions { width: 96, height: 96, ..Default::default() };
    let img = preview::render(&head, &opts);
    assert_eq!((img.width, img.height, img.rgba.len()), (96, 96, 96 * 96 * 4));
    let bg = img.pixel(0, 0);
    let centre = img.pixel(48, 40);
    assert_ne!(bg, centre, "the head covers the middle of the image");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("v.png");
    let glb = manifest().join("assets/default_face.glb");
    let (code, _, err) = common::run_talkface(&[
        "mesh".as_ref(),
        "preview".as_ref(),
        glb.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
        "--morph".as_ref(),
        "jawOpen=1".as_ref(),
        "--yaw".as_ref(),
        "0,-35".as_ref(),
        "--width".as_ref(),
        "64".as_ref(),
        "--height".as_ref(),
        "64".as_ref(),
    ]);
    assert_eq!(code, 0, "{err}");
    let png = std::fs::read(&out).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    let (code, _, err) = common::run_talkface(&[
        "mesh".as_ref(),
        "preview".as_ref(),
        glb.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
        "--force".as_ref(),
        "--morph".as_ref(),
        "smirk=1".as_ref(),
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("smirk") && err.contains("jawOpen"), "{err}");
}

#[test]
fn procedural_head_is_deterministic_and_matches_the_committed_assets() {
    let assets = manifest().join("assets");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("default_face.glb");
    let (code, _, err) = common::run_talkface(&["mesh".as_ref(), "procedural".as_ref(), "--out".as_ref(), out.as_os_str()]);
    assert_eq!(code, 0, "{err}");
    let generated = std::fs::read(&out).unwrap();
    // The committed bytes came from an earlier process, so this also checks
    // that generation is deterministic (it once ran a second time in this
    // process as well: 7 s of CI for nothing the comparison misses).
    let committed = std::fs::read(assets.join("default_face.glb")).expect("assets/default_face.glb");
    assert!(
        committed == generated,
        "assets/default_face.glb differs from `talkface mesh procedural` output: regenerate it \
         (or generation is not deterministic: run it twice and compare)"
    );
    let lm_generated = std::fs::read_to_string(dir.path().join("default_face.landmarks.toml")).unwrap();
    let lm_committed = std::fs::read_to_string(assets.join("default_face.landmarks.toml")).unwrap();
    assert_eq!(lm_generated, lm_committed, "assets/default_face.landmarks.toml differs: regenerate it");
    assert!(generated.len() < 2_000_000, "{} bytes", generated.len());
}

#[test]
fn procedural_head_has_parts_markers_and_working_morphs() {
    let path = manifest().join("assets/default_face.glb");
    let report = gltf_check::check_file(&path).unwrap();
    assert!(report.is_ok(), "{:?}", report.errors);
    let mesh = gltf::load(&path).unwrap();
    mesh.validate().unwrap();
    let names: Vec<&str> = mesh.primitives.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(names, ["skin", "eyes", "mouth", "teeth"]);
    assert!((8_000..=25_000).contains(&mesh.vertex_count()), "{}", mesh.vertex_count());
    for t in procedural::TARGETS {
        assert!(mesh.target_index(t).is_some(), "{t}");
    }
    // Same frame as the ICT face: metres, +Y up, facing +Z, origin near eye height.
    let b = mesh.bounds().unwrap();
    assert!(b.max[1] > 0.12 && b.max[1] < 0.17 && b.min[1] < -0.15, "{b:?}");
    assert!(b.max[2] > 0.12 && b.max[2] < 0.145, "nose tip forward: {b:?}");
    let lm = Landmarks::load(&manifest().join("assets/default_face.landmarks.toml")).unwrap();
    assert_eq!(lm.markers.len(), 12);
    lm.check_against(&mesh, 1e-5).unwrap();
    for (name, region, target) in procedural::MARKER_SITES {
        let m = lm.marker(name).unwrap();
        assert_eq!(m.region, region);
        assert!(dist(m.position_m, target) < 0.004, "{name}: {:?} vs {target:?}", m.position_m);
    }
    let skin = &mesh.primitives[0];
    let at = |mesh: &CpuMesh, name: &str| mesh.primitives[0].positions_m[lm.marker(name).unwrap().vertex];
    let pose = |pairs: &[(&str, f32)]| {
        let pairs: Vec<(String, f32)> = pairs.iter().map(|(n, w)| (n.to_string(), *w)).collect();
        mesh.apply_morph_weights(&mesh.weights_from_pairs(&pairs).unwrap()).unwrap()
    };
    // jawOpen: the chin goes down by centimetres, the lips part, the upper lip stays.
    let open = pose(&[("jawOpen", 1.0)]);
    let chin0 = at(&mesh, "chin_lower");
    let chin1 = at(&open, "chin_lower");
    assert!(chin1[1] < chin0[1] - 0.015 && chin1[2] < chin0[2], "{chin0:?} -> {chin1:?}");
    let gap0 = at(&mesh, "upper_lip_center")[1] - at(&mesh, "lower_lip_center")[1];
    let gap1 = at(&open, "upper_lip_center")[1] - at(&open, "lower_lip_center")[1];
    assert!(gap1 > gap0 + 0.015, "lips part: {gap0} -> {gap1}");
    assert!(dist(at(&open, "upper_lip_center"), at(&mesh, "upper_lip_center")) < 0.003);
    // Smiles move the own corner up and out, not the other one.
    let smile = pose(&[("mouthSmile_L", 1.0)]);
    let l0 = at(&mesh, "lip_corner_left");
    let l1 = at(&smile, "lip_corner_left");
    assert!(l1[0] > l0[0] + 0.004 && l1[1] > l0[1] + 0.006, "{l0:?} -> {l1:?}");
    assert!(dist(at(&smile, "lip_corner_right"), at(&mesh, "lip_corner_right")) < 0.0005);
    // Pucker and funnel push the lips forward.
    for t in ["mouthPucker", "mouthFunnel"] {
        let p = pose(&[(t, 1.0)]);
        assert!(at(&p, "upper_lip_center")[2] > at(&mesh, "upper_lip_center")[2] + 0.005, "{t}");
    }
    // Mirror symmetry: _L and _R are mirror images.
    let r = pose(&[("mouthSmile_R", 1.0)]);
    let r1 = at(&r, "lip_corner_right");
    assert!((r1[0] + l1[0]).abs() < 1e-6 && (r1[1] - l1[1]).abs() < 1e-6);
    // The lips stay attached to the mouth cavity in every pose: cavity vertices
    // that coincide with skin vertices move with them.
    let mouth = mesh.primitive_index("mouth").unwrap();
    let mut rim = Vec::new();
    for (i, q) in mesh.primitives[mouth].positions_m.iter().enumerate() {
        if let Some(j) = skin.positions_m.iter().position(|s| s == q) {
            rim.push((i, j));
        }
    }
    assert!(rim.len() > 20, "cavity shares its rim with the lips: {}", rim.len());
    let all: Vec<(&str, f32)> = procedural::TARGETS.iter().map(|t| (*t, 1.0)).collect();
    for posed in [open, pose(&all), pose(&[("mouthFunnel", 1.0), ("jawOpen", 0.5)])] {
        for &(i, j) in &rim {
            let d = dist(posed.primitives[mouth].positions_m[i], posed.primitives[0].positions_m[j]);
            assert!(d < 1e-6, "cavity vertex {i} leaves skin vertex {j} by {d}");
        }
    }
}
