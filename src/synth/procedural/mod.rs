//! The project's own default face: a procedural human head.
//!
//! Everything here is computed, nothing is loaded: a signed-distance sculpt
//! (module `sdf`) of skull, face, nose, lips, chin, ears and neck is meshed along
//! meridians (fine at the lips and eyes), the mouth is cut open along the
//! lip contact line with the lip edges rolled in, and a mouth cavity, teeth
//! and eyeballs are added. Twelve ARKit-named mouth morph targets are
//! displacement fields (jawOpen rotates the lower face about a hinge in
//! front of the ears, with the lips attached). All arithmetic avoids
//! platform libm (module `detmath`: sin, exp, atan from + - * / and sqrt),
//! so the output is the same bytes on every machine.
//!
//! Frame: metres, +Y up, facing +Z, origin inside the head at about eye
//! height; the marker sites sit within a few millimetres of those of the ICT
//! face in `../shared/meshes/ict-face` ([`MARKER_SITES`]).
//!
//! Primitives: 0 `skin` (vertex colours for lips, brows, lash lines and
//! baked ambient occlusion), 1 `eyes`, 2 `mouth` (cavity, double-sided),
//! 3 `teeth`.

mod detmath;
mod morphs;
mod parts;
mod sdf;
mod skin;

use std::path::Path;

use crate::mesh::io::landmarks::{Landmark, Landmarks, Marker};
use crate::mesh::{CpuMesh, Material, MeshError, MorphTarget, Primitive};
use morphs::Kind;
use sdf::{V3, v3};
use skin::Side;

pub use morphs::TARGETS;

/// The 12 marker sites (name, region, target position in metres), the
/// ICT face's marker layout: chin, lips, lip corners, cheeks.
pub const MARKER_SITES: [(&str, &str, [f32; 3]); 12] = [
    ("chin_lower", "chin", [0.0, -0.0757, 0.1043]),
    ("chin_upper", "chin", [0.0, -0.0647, 0.1104]),
    ("upper_lip_center", "upper_lip", [0.0, -0.0248, 0.1184]),
    ("upper_lip_right", "upper_lip", [-0.0119, -0.0263, 0.1154]),
    ("upper_lip_left", "upper_lip", [0.0119, -0.0263, 0.1154]),
    ("lower_lip_center", "lower_lip", [0.0, -0.0438, 0.1155]),
    ("lower_lip_right", "lower_lip", [-0.0144, -0.0421, 0.1118]),
    ("lower_lip_left", "lower_lip", [0.0144, -0.0421, 0.1118]),
    ("lip_corner_right", "lip_corner", [-0.0254, -0.0352, 0.1019]),
    ("lip_corner_left", "lip_corner", [0.0254, -0.0352, 0.1019]),
    ("cheek_right", "cheek", [-0.0441, -0.0362, 0.0888]),
    ("cheek_left", "cheek", [0.0441, -0.0362, 0.0888]),
];

/// The generated head with its marker sites.
#[derive(Debug, Clone)]
pub struct Head {
    pub mesh: CpuMesh,
    /// Marker sites (snapped to skin vertices) and a few landmarks.
    pub landmarks: Landmarks,
}

/// Position deltas below this are stored as zero (keeps sparse targets small).
const DELTA_FLOOR_M: f64 = 1e-5;

struct Assembled {
    prim: Primitive,
    /// Per vertex: (neutral position, side, kind) for the morph fields.
    info: Vec<(V3, Side, Kind)>,
}

fn primitive(name: &str, pos: &[V3], colors: Vec<[f32; 4]>, tris: &[[u32; 3]], material: Material) -> Primitive {
    let mut p = Primitive {
        name: name.into(),
        positions_m: pos.iter().map(|v| v.to_f32()).collect(),
        colors: Some(colors),
        indices: tris.iter().flatten().copied().collect(),
        material,
        ..Default::default()
    };
    p.compute_normals();
    p
}

fn material(name: &str, base: [f32; 3], roughness: f32, double_sided: bool) -> Material {
    Material { name: name.into(), base_color: [base[0], base[1], base[2], 1.0], roughness, metallic: 0.0, double_sided }
}

/// Ambient occlusion from the skin field along the normal (1 = open).
fn ambient_occlusion(p: V3, n: V3) -> f64 {
    let mut occ = 0.0;
    let mut wsum = 0.0;
    for i in 1..=5 {
        let h = 0.0016 * i as f64;
        let d = sdf::skin(p + n * h);
        let w = 0.6f64.powi(i);
        occ += w * ((h - d) / h).clamp(0.0, 1.0);
        wsum += w;
    }
    1.0 - 0.55 * occ / wsum
}

/// Builds the head (deterministic: the same result on every run and machine).
pub fn generate() -> Head {
    let skin = skin::build();
    let slit_pos: Vec<(V3, V3)> = skin.slit.iter().map(|&(u, l)| (skin.verts[u as usize].p, skin.verts[l as usize].p)).collect();
    let centre = slit_pos[slit_pos.len() / 2];
    let lips_mid = centre.0.lerp(centre.1, 0.5);
    let mut parts_list = vec![skin_part(&skin), eyes_part(), cavity_part(&slit_pos), teeth_part(lips_mid)];
    for a in &mut parts_list {
        add_targets(a);
    }
    let mut mesh = CpuMesh {
        name: "talkface_head".into(),
        primitives: parts_list.into_iter().map(|a| a.prim).collect(),
        target_names: TARGETS.iter().map(|s| s.to_string()).collect(),
        default_weights: vec![0.0; TARGETS.len()],
    };
    mesh.compute_target_normal_deltas();
    let landmarks = head_landmarks(&mesh.primitives[0].positions_m);
    Head { mesh, landmarks }
}

/// The skin, coloured per vertex and darkened by its ambient occlusion.
fn skin_part(skin: &skin::Skin) -> Assembled {
    let skin_pos: Vec<V3> = skin.verts.iter().map(|v| v.p).collect();
    let mut prim =
        primitive("skin", &skin_pos, vec![[1.0; 4]; skin_pos.len()], &skin.tris, material("skin", [0.74, 0.50, 0.39], 0.55, false));
    let colors: Vec<[f32; 4]> = skin
        .verts
        .iter()
        .zip(&prim.normals)
        .map(|(v, n)| {
            let c = parts::skin_color(v.p, v.s_from_lips, v.mouth_column);
            let ao = ambient_occlusion(v.p, v3(n[0] as f64, n[1] as f64, n[2] as f64)) as f32;
            [c[0] * ao, c[1] * ao, c[2] * ao, 1.0]
        })
        .collect();
    prim.colors = Some(colors);
    Assembled { prim, info: skin.verts.iter().map(|v| (v.p, v.side, Kind::Skin)).collect() }
}

fn eyes_part() -> Assembled {
    let eyes = parts::eyes();
    let prim = primitive("eyes", &eyes.positions, eyes.colors.clone(), &eyes.tris, material("eyes", [1.0; 3], 0.12, false));
    Assembled { prim, info: eyes.positions.iter().map(|&p| (p, Side::Upper, Kind::Fixed)).collect() }
}

/// The mouth cavity behind the lip slit.
fn cavity_part(slit_pos: &[(V3, V3)]) -> Assembled {
    let cav = parts::cavity(slit_pos);
    let prim = primitive("mouth", &cav.positions, cav.colors.clone(), &cav.tris, material("mouth", [1.0; 3], 0.45, true));
    let info = (0..cav.positions.len()).map(|i| (cav.positions[i], cav.side[i], Kind::Cavity { jaw: cav.jaw[i], rim: cav.rim[i] })).collect();
    Assembled { prim, info }
}

fn teeth_part(lips_mid: V3) -> Assembled {
    let teeth = parts::teeth(lips_mid);
    let prim = primitive("teeth", &teeth.positions, teeth.colors.clone(), &teeth.tris, material("teeth", [1.0; 3], 0.3, false));
    let info = (0..teeth.positions.len()).map(|i| (teeth.positions[i], teeth.side[i], Kind::Teeth { jaw: teeth.jaw[i] })).collect();
    Assembled { prim, info }
}

/// The morph targets of a part from the morph fields (deltas under [`DELTA_FLOOR_M`] are zero).
fn add_targets(a: &mut Assembled) {
    a.prim.targets = (0..TARGETS.len())
        .map(|t| MorphTarget {
            position_deltas_m: a
                .info
                .iter()
                .map(|&(p, side, kind)| {
                    let d = morphs::displacement(t, p, side, kind);
                    if d.len() < DELTA_FLOOR_M { [0.0; 3] } else { d.to_f32() }
                })
                .collect(),
            normal_deltas: None,
        })
        .collect();
}

/// The skin vertex nearest to `target` (the first of equals) and its position.
fn snap_to_skin(skin_m: &[[f32; 3]], target: [f32; 3]) -> (usize, [f32; 3]) {
    let mut best = (0usize, f32::INFINITY);
    for (i, q) in skin_m.iter().enumerate() {
        let d = (q[0] - target[0]).powi(2) + (q[1] - target[1]).powi(2) + (q[2] - target[2]).powi(2);
        if d < best.1 {
            best = (i, d);
        }
    }
    (best.0, skin_m[best.0])
}

/// The named points of the landmarks file besides the markers (subject's left = +X).
const LANDMARK_SITES: [(&str, [f32; 3]); 11] = [
    ("nose_tip", [0.0, 0.004, 0.135]),
    ("subnasale", [0.0, -0.0125, 0.118]),
    ("mouth_right_corner", [-0.0254, -0.0352, 0.1019]),
    ("mouth_left_corner", [0.0254, -0.0352, 0.1019]),
    ("eye_right_inner_corner", [-0.0186, 0.0327, 0.093]),
    ("eye_right_outer_corner", [-0.0444, 0.0345, 0.087]),
    ("eye_left_inner_corner", [0.0186, 0.0327, 0.093]),
    ("eye_left_outer_corner", [0.0444, 0.0345, 0.087]),
    ("menton_chin", [0.0, -0.0757, 0.1043]),
    // The mandible's sides below the canines: the ICT face's iBUG 10 and 6
    // (`jaw_10_left`, `jaw_06_right`), for EMA's JAWL/JAWR sensors.
    ("jaw_left", [0.03051, -0.06912, 0.08771]),
    ("jaw_right", [-0.03051, -0.06912, 0.08771]),
];

/// The head's landmarks file: [`MARKER_SITES`] and [`LANDMARK_SITES`] snapped to the skin.
fn head_landmarks(skin_m: &[[f32; 3]]) -> Landmarks {
    let markers = MARKER_SITES
        .iter()
        .map(|&(name, region, target)| {
            let (vertex, position_m) = snap_to_skin(skin_m, target);
            Marker { name: name.into(), region: region.into(), primitive: 0, vertex, position_m, aliases: Vec::new() }
        })
        .collect();
    let landmarks = LANDMARK_SITES
        .iter()
        .map(|&(name, target)| {
            let (vertex, position_m) = snap_to_skin(skin_m, target);
            Landmark { name: name.into(), ibug: None, primitive: 0, vertex, position_m, aliases: Vec::new() }
        })
        .collect();
    Landmarks {
        path: "default_face.landmarks.toml".into(),
        glb: Some("default_face.glb".into()),
        mesh: 0,
        primitive: 0,
        primitive_part: Some("skin".into()),
        units: "m".into(),
        markers,
        landmarks,
    }
}

/// The comment at the top of the landmarks file.
pub const LANDMARKS_HEADER: &str = "\
Marker sites on the procedural head (talkface mesh procedural), in the format of
../shared/meshes/ict-face/landmarks.toml. vertex = index into mesh 0, primitive 0 (\"skin\");
position = its neutral POSITION in metres (+Y up, the face looks along +Z). 'right'/'left'
are the subject's: subject right = -X. Each site is the skin vertex nearest to the ICT
face's marker site of the same name, so markers rig nearly one-to-one on either face.
Landmarks: a few named points, snapped the same way (no iBUG numbering).";

/// Generates the head and writes the GLB and the landmarks TOML (atomically);
/// the TOML's `meta.glb` names the GLB by its file name.
pub fn write(glb_path: &Path, landmarks_path: &Path) -> Result<Head, MeshError> {
    let mut head = generate();
    let opts = crate::mesh::io::gltf::ExportOptions {
        generator: "talkface mesh procedural".into(),
        asset_extras: Some(serde_json::json!({
            "description": "talkface procedural head: metres, +Y up, facing +Z; ARKit-named mouth morph targets",
        })),
        ..Default::default()
    };
    let bytes = crate::mesh::io::gltf::to_glb(&head.mesh, &opts)?;
    head.landmarks.glb = glb_path.file_name().map(|n| n.to_string_lossy().into_owned());
    head.landmarks.path = landmarks_path.to_path_buf();
    let toml = head.landmarks.to_toml_string(LANDMARKS_HEADER, false);
    crate::io::write_bytes_atomic(glb_path, &bytes).map_err(|e| MeshError::io(glb_path, e))?;
    crate::io::write_bytes_atomic(landmarks_path, toml.as_bytes()).map_err(|e| MeshError::io(landmarks_path, e))?;
    Ok(head)
}

/// The GLB bytes of the head as `talkface mesh procedural` writes them.
pub fn glb_bytes() -> Result<Vec<u8>, MeshError> {
    let head = generate();
    let opts = crate::mesh::io::gltf::ExportOptions {
        generator: "talkface mesh procedural".into(),
        asset_extras: Some(serde_json::json!({
            "description": "talkface procedural head: metres, +Y up, facing +Z; ARKit-named mouth morph targets",
        })),
        ..Default::default()
    };
    crate::mesh::io::gltf::to_glb(&head.mesh, &opts)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The nearest vertex wins, the first of two equally near.
    #[test]
    fn snap_to_the_nearest_skin_vertex() {
        let skin = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]];
        assert_eq!(snap_to_skin(&skin, [0.9, 0.1, 0.0]), (1, [1.0, 0.0, 0.0]));
        // Equally near vertices 0, 1 and 2 (and 3, a copy of 1): the first.
        assert_eq!(snap_to_skin(&skin, [0.5, 0.5, 0.0]).0, 0);
        assert_eq!(snap_to_skin(&skin, [-1.0, 0.0, 0.0]).0, 0);
    }
}
