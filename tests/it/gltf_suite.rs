//! The importer and the structural checker over the Khronos glTF-Validator's
//! own test suite (`$TALKFACE_SHARED/gltf-validator-tests`, 372 files, each
//! with the reference validator's report beside it).
//!
//! Asserted: no file panics; every file the validator finds no error in that
//! holds a triangle mesh imports, or is refused for a reason listed in
//! [`REFUSED`]; every checker error that claims a validator rule (mapped
//! by [`validator_codes`]) is one the validator reports for the same file,
//! while on a file without validator errors the checker finds none at all;
//! and, the converse, every error the validator reports under a rule the
//! checker claims (outside the parts talkface does not read, [`unclaimed`])
//! the checker reports too, but for those listed in [`MISSED`].

use crate::common;

use std::collections::BTreeMap;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};

use serde_json::Value;
use talkface::mesh::io::{gltf, gltf_check};

/// Valid files (no validator error) with a mesh that talkface refuses on
/// purpose, with the reason (a substring of the import error).
const REFUSED: &[(&str, &str, &str)] = &[
    ("base/data/mesh/invalid_tangent.gltf", "points", "mode 0 (points)"),
    // 4 indices for TRIANGLES: the validator warns; talkface does not guess which to drop.
    ("base/data/mesh/primitive_incompatible_mode.gltf", "triangle indices not a multiple of 3", "is not a multiple of 3"),
    // Its only primitive has no POSITION: skipped, as the spec says, which leaves nothing.
    ("base/data/mesh/primitive_no_position.gltf", "no primitive with POSITION", "no mesh primitive in the scene has a POSITION"),
    // Buffers without a uri in a .gltf (no GLB): the suite's JSON-only tests hold no vertex data.
    ("base/data/root/named_objects.gltf", "buffer without data", "has no uri and there is no GLB BIN chunk"),
    ("base/data/root/unused_objects.gltf", "buffer without data", "has no uri and there is no GLB BIN chunk"),
];

/// The validator code of a checker error, where the checker claims the
/// validator's rule (substring of the message -> code). Errors that map to no
/// code are structural findings with no one-to-one validator rule.
const CODES: &[(&str, &str)] = &[
    ("below min", "ACCESSOR_ELEMENT_OUT_OF_MIN_BOUND"),
    ("min must be the smallest value", "ACCESSOR_MIN_MISMATCH"),
    ("but the smallest value is", "ACCESSOR_MIN_MISMATCH"),
    ("above max", "ACCESSOR_ELEMENT_OUT_OF_MAX_BOUND"),
    ("max must be the largest value", "ACCESSOR_MAX_MISMATCH"),
    ("but the largest value is", "ACCESSOR_MAX_MISMATCH"),
    ("is not finite", "ACCESSOR_INVALID_FLOAT"),
    ("must have min and max", "MESH_PRIMITIVE_POSITION_ACCESSOR_WITHOUT_BOUNDS"),
    ("primitive-restart value", "ACCESSOR_INDEX_PRIMITIVE_RESTART"),
    ("is not below the vertex count", "ACCESSOR_INDEX_OOB"),
    ("is in a cycle of children", "NODE_LOOP"),
    ("is its own child", "NODE_LOOP"),
    ("has two parents", "NODE_PARENT_OVERRIDE"),
    ("is not a root node", "SCENE_NON_ROOT_NODE"),
    ("has both matrix and TRS", "NODE_MATRIX_TRS"),
    ("].weights has", "MESH_INVALID_WEIGHTS_COUNT"),
    ("node weights", "NODE_WEIGHTS_INVALID"),
    ("morph targets, primitive 0 has", "MESH_PRIMITIVES_UNEQUAL_TARGETS_COUNT"),
    ("without a base", "MESH_PRIMITIVE_MORPH_TARGET_NO_BASE_ACCESSOR"),
    ("does not exist", "UNRESOLVED_REFERENCE"),
    ("unknown attribute semantic", "MESH_PRIMITIVE_INVALID_ATTRIBUTE"),
    ("not a multiple of 3 for triangles", "MESH_PRIMITIVE_INCOMPATIBLE_MODE"),
    ("lie outside buffer", "BUFFER_VIEW_TOO_LONG"),
    ("elements end at byte", "ACCESSOR_TOO_LONG"),
    ("is outside 4..=252", "VALUE_NOT_IN_RANGE"),
    ("].byteLength is 0", "VALUE_NOT_IN_RANGE"),
    ("].byteStride", "VALUE_MULTIPLE_OF"),
    ("is not a multiple of the component size", "ACCESSOR_OFFSET_ALIGNMENT"),
    ("elements are not aligned to 4 bytes", "MESH_PRIMITIVE_ACCESSOR_UNALIGNED"),
    ("data starts at buffer byte", "ACCESSOR_TOTAL_OFFSET_ALIGNMENT"),
    ("normalized is not allowed", "ACCESSOR_NORMALIZED_INVALID"),
];

/// Checker findings that differ from the validator on purpose: (file, code, reason).
const DIFFERENT: &[(&str, &str, &str)] = &[
    // The checker counts the column padding of a matrix's last element as
    // part of the accessor; the validator does not. talkface reads no matrices.
    ("base/data/accessor_data/get_elements_matrix.gltf", "ACCESSOR_TOO_LONG", "matrix padding of the last element"),
];

/// Validator errors of a claimed rule that the checker does not report on
/// purpose: (file, code, reason).
const MISSED: &[(&str, &str, &str)] = &[];

/// The validator codes a checker error claims (none for a structural finding).
fn validator_codes(msg: &str) -> Vec<&'static str> {
    CODES.iter().filter(|(pat, _)| msg.contains(pat)).map(|&(_, code)| code).collect()
}

/// Where the checker claims no rule at all: the parts of a glTF talkface
/// does not read (materials, textures, images, samplers, skins, cameras and
/// extensions), by the validator's JSON pointer. A code such as
/// UNRESOLVED_REFERENCE is claimed everywhere else.
fn unclaimed(pointer: &str) -> bool {
    const PARTS: &[&str] = &["/materials", "/textures", "/images", "/samplers", "/skins", "/cameras", "/extensions"];
    PARTS.iter().any(|p| pointer.starts_with(p))
        || pointer.contains("/extensions/")
        || pointer.ends_with("/camera")
        || pointer.ends_with("/skin")
}

fn suite_dir() -> Option<PathBuf> {
    let shared = common::shared_dir("gltf_suite")?;
    let dir = shared.join("gltf-validator-tests/test");
    if !dir.is_dir() {
        if std::env::var("TALKFACE_REQUIRE_SHARED").is_ok_and(|v| v == "1") {
            panic!("gltf_suite: TALKFACE_REQUIRE_SHARED=1 but {} is missing", dir.display());
        }
        eprintln!("gltf_suite: SKIPPED: no {}", dir.display());
        return None;
    }
    Some(dir)
}

fn files(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().path()).collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            files(&p, out);
        } else if p.extension().is_some_and(|e| e == "gltf" || e == "glb") {
            out.push(p);
        }
    }
}

/// The validator's report: its error count and every message's code,
/// severity (0 = error) and JSON pointer.
fn report(file: &Path) -> (u64, Vec<(String, u64, String)>) {
    let name = format!("{}.report.json", file.file_name().unwrap().to_string_lossy());
    let r: Value = serde_json::from_slice(&std::fs::read(file.with_file_name(name)).unwrap()).unwrap();
    let codes = r["issues"]["messages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| {
            let pointer = m["pointer"].as_str().unwrap_or("").to_string();
            (m["code"].as_str().unwrap().to_string(), m["severity"].as_u64().unwrap(), pointer)
        })
        .collect();
    (r["issues"]["numErrors"].as_u64().unwrap(), codes)
}

/// Whether the file's JSON (a `.gltf`, or a GLB's JSON chunk) holds a mesh primitive.
fn has_mesh(file: &Path) -> bool {
    let bytes = std::fs::read(file).unwrap();
    let json = if bytes.starts_with(b"glTF") && bytes.len() >= 20 {
        let n = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
        bytes.get(20..20 + n).unwrap_or(&[]).to_vec()
    } else {
        bytes
    };
    let v: Value = serde_json::from_slice(&json).unwrap_or(Value::Null);
    v["meshes"].as_array().is_some_and(|m| m.iter().any(|m| m["primitives"].as_array().is_some_and(|p| !p.is_empty())))
}

struct Outcome {
    name: String,
    valid: bool,
    mesh: bool,
    import: Result<(), String>,
    check: Result<Vec<String>, String>,
    codes: Vec<(String, u64, String)>,
}

fn run_file(dir: &Path, file: &Path) -> Result<Outcome, String> {
    let name = file.strip_prefix(dir).unwrap().to_string_lossy().replace('\\', "/");
    let (errors, codes) = report(file);
    let import = catch_unwind(AssertUnwindSafe(|| gltf::load(file).map(|_| ()).map_err(|e| e.to_string())))
        .map_err(|_| format!("{name}: the importer panicked"))?;
    let check = catch_unwind(AssertUnwindSafe(|| gltf_check::check_file(file).map(|r| r.errors).map_err(|e| e.to_string())))
        .map_err(|_| format!("{name}: the checker panicked"))?;
    Ok(Outcome { valid: errors == 0, mesh: has_mesh(file), name, import, check, codes })
}

/// Checker errors that claim a validator rule the validator does not report for that file.
fn disagreements(o: &Outcome) -> Vec<String> {
    let Ok(errors) = &o.check else { return vec![] };
    let mut out = Vec::new();
    for e in errors {
        let codes = validator_codes(e);
        if codes.is_empty() && o.valid {
            out.push(format!("{}: checker error `{e}` on a file the validator finds valid", o.name));
        }
        for c in codes {
            let different = DIFFERENT.iter().any(|&(f, d, _)| f == o.name && d == c);
            if !different && !o.codes.iter().any(|(k, _, _)| k == c) {
                out.push(format!("{}: checker says {c} (`{e}`), the validator does not", o.name));
            }
        }
    }
    out
}

/// The converse: validator errors (severity 0) of a rule the checker claims
/// that the checker does not report for the same file.
fn misses(o: &Outcome) -> Vec<String> {
    let found: Vec<&str> = match &o.check {
        Ok(errors) => errors.iter().flat_map(|e| validator_codes(e)).collect(),
        Err(_) => return vec![],
    };
    let mut out = Vec::new();
    for (code, severity, pointer) in &o.codes {
        let claimed = CODES.iter().any(|&(_, c)| c == code) && !unclaimed(pointer);
        if *severity != 0 || !claimed || found.contains(&code.as_str()) {
            continue;
        }
        if MISSED.iter().any(|&(f, c, _)| f == o.name && c == code) {
            continue;
        }
        out.push(format!("{}: the validator reports {code}, the checker does not", o.name));
    }
    out.sort();
    out.dedup();
    out
}

#[test]
fn validator_suite() {
    let Some(dir) = suite_dir() else { return };
    let mut all = Vec::new();
    files(&dir, &mut all);
    assert!(all.len() >= 372, "{} files under {}", all.len(), dir.display());
    let mut problems = Vec::new();
    let mut outcomes = Vec::new();
    for f in &all {
        match run_file(&dir, f) {
            Ok(o) => outcomes.push(o),
            Err(e) => problems.push(e),
        }
    }
    let mut refused: BTreeMap<&str, usize> = BTreeMap::new();
    let (mut imported, mut invalid_refused) = (0, 0);
    for o in &outcomes {
        match (&o.import, o.valid && o.mesh) {
            (Ok(()), _) => imported += 1,
            (Err(e), true) => match REFUSED.iter().find(|(f, _, _)| *f == o.name) {
                Some((_, reason, why)) if e.contains(why) => *refused.entry(reason).or_default() += 1,
                _ => problems.push(format!("{}: valid file with a mesh refused: {e}", o.name)),
            },
            (Err(_), false) if !o.valid => invalid_refused += 1,
            (Err(_), false) => *refused.entry("no mesh").or_default() += 1,
        }
        problems.extend(disagreements(o));
        problems.extend(misses(o));
    }
    let valid_mesh = outcomes.iter().filter(|o| o.valid && o.mesh).count();
    let valid_mesh_ok = outcomes.iter().filter(|o| o.valid && o.mesh && o.import.is_ok()).count();
    println!(
        "gltf_suite: {} files, {imported} imported ({valid_mesh_ok} of {valid_mesh} valid with a mesh), refused by reason {refused:?}, {invalid_refused} invalid refused",
        outcomes.len()
    );
    assert!(problems.is_empty(), "{} problems:\n{}", problems.len(), problems.join("\n"));
}

/// Issue 17: `mesh preview` poses the mesh with its default weights
/// (`mesh.weights`); `--morph NAME=0` sets one back. Before, the default
/// weights were ignored, so the first two images were the same.
#[test]
fn preview_uses_default_weights() {
    use talkface::mesh::{CpuMesh, MorphTarget, Primitive};
    let dir = tempfile::tempdir().unwrap();
    let quad = |w: f32| CpuMesh {
        name: "quad".into(),
        primitives: vec![Primitive {
            name: "skin".into(),
            positions_m: vec![[-0.1, -0.1, 0.0], [0.1, -0.1, 0.0], [0.1, 0.1, 0.0], [-0.1, 0.1, 0.0]],
            normals: vec![[0.0, 0.0, 1.0]; 4],
            indices: vec![0, 1, 2, 0, 2, 3],
            targets: vec![MorphTarget { position_deltas_m: vec![[0.0; 3], [0.0; 3], [0.1, 0.1, 0.0], [0.0; 3]], normal_deltas: None }],
            ..Default::default()
        }],
        target_names: vec!["pull".into()],
        default_weights: vec![w],
        ..Default::default()
    };
    let png = |w: f32, morph: Option<&str>| {
        let glb = dir.path().join(format!("w{w}.glb"));
        if !glb.exists() {
            gltf::write_glb(&quad(w), &glb, &gltf::ExportOptions::default()).unwrap();
        }
        let out = dir.path().join(format!("w{w}_{}.png", morph.is_some()));
        let mut args = vec!["mesh", "preview", glb.to_str().unwrap(), "--out", out.to_str().unwrap(), "--width", "64", "--height", "64"];
        if let Some(m) = morph {
            args.extend(["--morph", m]);
        }
        let (code, _, stderr) = common::run_talkface(&args.iter().map(std::ffi::OsStr::new).collect::<Vec<_>>());
        assert_eq!(code, 0, "{stderr}");
        std::fs::read(out).unwrap()
    };
    let rest = png(0.0, None);
    assert_ne!(png(1.0, None), rest, "the default weight 1 must pull the corner out");
    assert_eq!(png(1.0, Some("pull=0")), rest, "--morph pull=0 sets the default weight back");
}
