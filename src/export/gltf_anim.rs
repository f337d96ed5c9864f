//! The face with its motion as a glTF 2.0 animation: morph targets and one
//! `weights` channel (linear interpolation, one key per face frame), which
//! any glTF viewer plays with no talkface code.
//!
//! # Why morph targets hold the motion exactly
//!
//! In `markers` deformation the mesh moves linearly with the marker
//! displacements ([`crate::animate::deform`]: each vertex is its neutral
//! plus a fixed weighted sum of the displacements), and the rig's
//! displacements are an affine map of a frame row (rotation and scale of
//! `row − neutral`). So for an origin row `o` and basis rows `b_k`, the
//! posed mesh of `o + Σ_k c_k b_k` is exactly `pose(o) + Σ_k c_k D_k` with
//! `D_k = pose(o + b_k) − pose(o)`. [`from_row_basis`] exports `pose(o)` as
//! the mesh, the `D_k` as its targets and the `c_k(t)` as the animation.
//!
//! - A model's estimates are `x = U p + μ`, and the 8 Hz low-pass is
//!   linear and keeps constants, so the smoothed estimates stay in the PCA
//!   span: `o = μ`, `b_k` = component k × its standard deviation, `c_k` its
//!   coefficient in standard deviations (K targets).
//! - Measured tracks are not in a model's span: one target per marker
//!   coordinate, `o` the neutral (mean) frame, `b_k` one column's standard
//!   deviation (3 targets per marker).
//!
//! Two things are not linear and are stated where they apply: the tongue's
//! palate clamp (a tongue vertex pushed above the palate is held below it)
//! and the normals (each target carries the linearised normal change of its
//! basis row; viewers renormalise).
//!
//! In `morph` deformation the mesh is posed by its own targets with NNLS
//! weights per frame; [`from_target_weights`] exports those weights on the
//! mesh's own targets.

use serde_json::{Value, json};

use super::ExportError;
use crate::animate::{Animator, DeformMode, Pose};
use crate::mesh::io::gltf::{ExportOptions, glb_from_parts, to_gltf_parts};
use crate::mesh::{CpuMesh, MorphTarget};

/// Weights over time for every morph target of a mesh.
#[derive(Debug, Clone, PartialEq)]
pub struct WeightAnimation {
    /// Key times (seconds), strictly increasing.
    pub times_s: Vec<f32>,
    /// keys × targets, row-major.
    pub weights: Vec<f32>,
    pub targets: usize,
}

impl WeightAnimation {
    /// The weights of key `k`.
    pub fn key(&self, k: usize) -> &[f32] {
        &self.weights[k * self.targets..(k + 1) * self.targets]
    }
}

/// A mesh whose morph targets span a motion, and the weights that play it.
#[derive(Debug, Clone)]
pub struct AnimatedMesh {
    /// The mesh at the origin (its `target_names`, zero default weights).
    pub mesh: CpuMesh,
    pub animation: WeightAnimation,
    /// How the targets were made (written into `asset.extras`).
    pub how: String,
}

/// One basis row of [`from_row_basis`]: a target's name and the row
/// (a frame of the rig's width) it adds at weight 1.
pub struct BasisRow {
    pub name: String,
    pub row: Vec<f64>,
}

/// The mesh at `origin` with one target per basis row, animated by
/// `coefficients` (frames × basis rows) at `times_s` (see the module
/// documentation). The animator must deform by markers.
pub fn from_row_basis(
    animator: &mut Animator,
    origin: &[f64],
    basis: &[BasisRow],
    coefficients: &[f64],
    times_s: &[f64],
    how: &str,
) -> Result<AnimatedMesh, ExportError> {
    if animator.mode != DeformMode::Markers {
        return Err(ExportError::Usage("morph targets from marker motion need --deform markers".into()));
    }
    check_keys(times_s, coefficients.len(), basis.len())?;
    let base = pose_at(animator, origin)?;
    let mut mesh = animator.mesh.clone();
    for (p, prim) in mesh.primitives.iter_mut().enumerate() {
        prim.positions_m = base.positions[p].clone();
        prim.normals = base.normals[p].clone();
        prim.targets.clear();
    }
    let mut row = vec![0.0; origin.len()];
    for b in basis {
        if b.row.len() != origin.len() {
            return Err(ExportError::Usage(format!("basis row `{}` has {} values, the origin {}", b.name, b.row.len(), origin.len())));
        }
        for ((r, o), d) in row.iter_mut().zip(origin).zip(&b.row) {
            *r = o + d;
        }
        let moved = pose_at(animator, &row)?;
        for (p, prim) in mesh.primitives.iter_mut().enumerate() {
            prim.targets.push(MorphTarget {
                position_deltas_m: difference(&moved.positions[p], &base.positions[p]),
                normal_deltas: Some(difference(&moved.normals[p], &base.normals[p])),
            });
        }
    }
    mesh.target_names = basis.iter().map(|b| b.name.clone()).collect();
    mesh.default_weights = vec![0.0; basis.len()];
    let animation = WeightAnimation {
        times_s: times_s.iter().map(|&t| t as f32).collect(),
        weights: coefficients.iter().map(|&c| c as f32).collect(),
        targets: basis.len(),
    };
    Ok(AnimatedMesh { mesh, animation, how: how.into() })
}

/// `mesh` (its own targets, default weights zeroed) animated by per-frame
/// `weights` (frames × its targets) at `times_s`.
pub fn from_target_weights(mesh: &CpuMesh, weights: &[f32], times_s: &[f64], how: &str) -> Result<AnimatedMesh, ExportError> {
    let k = mesh.target_names.len();
    if k == 0 {
        return Err(ExportError::Usage(format!("{}: the mesh has no morph targets to animate", mesh.name)));
    }
    check_keys(times_s, weights.len(), k)?;
    let mut mesh = mesh.clone();
    mesh.default_weights = vec![0.0; k];
    let animation = WeightAnimation { times_s: times_s.iter().map(|&t| t as f32).collect(), weights: weights.to_vec(), targets: k };
    Ok(AnimatedMesh { mesh, animation, how: how.into() })
}

fn check_keys(times_s: &[f64], values: usize, targets: usize) -> Result<(), ExportError> {
    if times_s.is_empty() || values != times_s.len() * targets {
        return Err(ExportError::Usage(format!("{values} weights for {} frames of {targets} targets", times_s.len())));
    }
    // glTF wants strictly increasing key times, as float32.
    if let Some(k) = (1..times_s.len()).find(|&k| !((times_s[k] as f32) > (times_s[k - 1] as f32)) || !times_s[k].is_finite()) {
        return Err(ExportError::Usage(format!("frame times are not increasing at frame {k} ({} s)", times_s[k])));
    }
    Ok(())
}

fn pose_at(animator: &mut Animator, row: &[f64]) -> Result<Pose, ExportError> {
    let mut state = animator.state();
    let mut pose = Pose::default();
    animator.pose_into(row, &mut state, &mut pose)?;
    Ok(pose)
}

fn difference(a: &[[f32; 3]], b: &[[f32; 3]]) -> Vec<[f32; 3]> {
    a.iter().zip(b).map(|(a, b)| [a[0] - b[0], a[1] - b[1], a[2] - b[2]]).collect()
}

/// The GLB: the mesh (its targets sparse where that is smaller) and one
/// animation, `weights` of node 0, LINEAR, a key per frame.
pub fn to_glb(a: &AnimatedMesh, opts: &ExportOptions) -> Result<Vec<u8>, ExportError> {
    let mut opts = opts.clone();
    let extras = json!({ "talkface": { "motion": a.how, "frames": a.animation.times_s.len(), "targets": a.animation.targets } });
    opts.asset_extras = Some(match opts.asset_extras.take() {
        Some(Value::Object(mut m)) => {
            m.extend(extras.as_object().cloned().unwrap_or_default());
            Value::Object(m)
        }
        _ => extras,
    });
    let (mut root, mut bin) = to_gltf_parts(&a.mesh, &opts)?;
    add_animation(&mut root, &mut bin, &a.animation);
    Ok(glb_from_parts(&root, &bin)?)
}

/// Appends the key times and weights to `bin` and the animation to `root`.
fn add_animation(root: &mut Value, bin: &mut Vec<u8>, anim: &WeightAnimation) {
    let view = |root: &mut Value, bin: &mut Vec<u8>, data: &[f32]| -> usize {
        while bin.len() % 4 != 0 {
            bin.push(0);
        }
        let offset = bin.len();
        bin.extend(data.iter().flat_map(|v| v.to_le_bytes()));
        let views = root["bufferViews"].as_array_mut().expect("to_gltf_parts writes bufferViews");
        views.push(json!({ "buffer": 0, "byteOffset": offset, "byteLength": data.len() * 4 }));
        views.len() - 1
    };
    let times = view(root, bin, &anim.times_s);
    let weights = view(root, bin, &anim.weights);
    let (t0, t1) = (anim.times_s[0], *anim.times_s.last().unwrap_or(&anim.times_s[0]));
    let accessors = root["accessors"].as_array_mut().expect("to_gltf_parts writes accessors");
    accessors.push(json!({ "bufferView": times, "componentType": 5126, "count": anim.times_s.len(), "type": "SCALAR",
        "min": [f32_json(t0)], "max": [f32_json(t1)] }));
    accessors.push(json!({ "bufferView": weights, "componentType": 5126, "count": anim.weights.len(), "type": "SCALAR" }));
    let (input, output) = (accessors.len() - 2, accessors.len() - 1);
    root["animations"] = json!([{
        "name": "talkface",
        "samplers": [{ "input": input, "output": output, "interpolation": "LINEAR" }],
        "channels": [{ "sampler": 0, "target": { "node": 0, "path": "weights" } }],
    }]);
    root["buffers"][0]["byteLength"] = json!(bin.len());
}

/// An f32 as the shortest JSON number that reads back as the same f32.
fn f32_json(x: f32) -> Value {
    json!(x.to_string().parse::<f64>().unwrap_or(0.0))
}

/// Per primitive, the largest distance over the frames `rows` (frames ×
/// the rig's width, the rows the animation was made from) between the
/// animated mesh at each key and `animator`'s own pose of that row: 0 up to
/// float rounding where the deformation is linear (see the module docs).
pub fn deviation_m(a: &AnimatedMesh, animator: &mut Animator, rows: &[f64], width: usize) -> Result<Vec<f64>, ExportError> {
    let mut worst = vec![0.0f64; a.mesh.primitives.len()];
    let mut state = animator.state();
    let mut pose = Pose::default();
    let mut linear = Vec::new();
    for (k, row) in rows.chunks(width.max(1)).enumerate().take(a.animation.times_s.len()) {
        animator.pose_into(row, &mut state, &mut pose)?;
        for (p, prim) in a.mesh.primitives.iter().enumerate() {
            prim.morph_positions_into(a.animation.key(k), &mut linear);
            for (x, y) in linear.iter().zip(&pose.positions[p]) {
                let d = ((x[0] - y[0]).powi(2) + (x[1] - y[1]).powi(2) + (x[2] - y[2]).powi(2)).sqrt() as f64;
                worst[p] = worst[p].max(d);
            }
        }
    }
    Ok(worst)
}
