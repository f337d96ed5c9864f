//! Blendshape corpora (`units = "weight"`) on a face's morph targets: a
//! name map from blendshape channel conventions to ARKit target names, the
//! map of one corpus's channels onto one mesh ([`BlendMap`]), and a poser
//! that turns a frame of channel values into morph weights and posed
//! positions ([`BlendPoser`]).
//!
//! # Which target a channel drives
//!
//! For a channel `c` of the tracks, the first rule that applies:
//!
//! 1. the corpus's `[blendshapes]` table (a talkface extension of
//!    FORMAT.md): `c = "target"`, `c = { target = "t", factor = 0.5 }`, or
//!    `c = ""` (drives nothing);
//! 2. `c` is the name of a morph target of the mesh (case-insensitive);
//! 3. `c` is an ARKit name: case-insensitive, the side written `_L`/`_R`,
//!    `_l`/`_r`, `Left`/`Right` or `_Left`/`_Right` (`mouthSmileLeft`,
//!    `mouthsmile_l` and `mouthSmile_L` are one target, and match a mesh
//!    target written in any of these forms);
//! 4. the FACEGOOD table below ([`FACEGOOD`]).
//!
//! A channel with no rule, or whose rule's target is not on the mesh, is
//! unmapped, with the reason.
//!
//! # The FACEGOOD table
//!
//! FACEGOOD's "shirley" rig (`../shared/data/facegood/SOURCE.md`) names its
//! shapes after FACS action units (AU), `_l`/`_r` the subject's side, `_u`/`_d`
//! upper/lower (lip, teeth), `_c` centre. The rows, with the reason for each:
//!
//! | channel | ARKit target | factor | why |
//! |---|---|---|---|
//! | `mouth_stretch_c` | `jawOpen` | 1 | FACS AU27 "mouth stretch" is the jaw pulled wide open; it is the channel that follows the speech: r = 0.71 with the audio's RMS dB over all 19,673 frames (the next best, `mouth_funnel_*`, 0.35); two public FACEGOOD-to-ARKit tables map it so |
//! | `mouth_funnel_dl`, `_dr`, `_ul`, `_ur` | `mouthFunnel` | 0.25 each | the four quarters (lower/upper × left/right) of one funnel |
//! | `mouth_pucker_l`, `_r` | `mouthPucker` | 0.5 each | halves of one pucker (AU18) |
//! | `mouth_lipCornerPull_l`, `_r` | `mouthSmile_L`, `_R` | 1 | AU12 lip corner puller |
//! | `mouth_lipStretch_l`, `_r` | `mouthStretch_L`, `_R` | 1 | AU20 lip stretcher |
//! | `mouth_lowerLipDepress_l`, `_r` | `mouthLowerDown_L`, `_R` | 1 | AU16 lower lip depressor |
//! | `mouth_upperLipRaise_l`, `_r` | `mouthUpperUp_L`, `_R` | 1 | AU10 upper lip raiser |
//! | `mouth_press_l`, `_r` | `mouthPress_L`, `_R` | 1 | AU24 lip presser |
//! | `mouth_suck_dl`, `_dr` | `mouthRollLower` | 0.5 each | AU28 lip suck, lower lip halves |
//! | `mouth_suck_ul`, `_ur` | `mouthRollUpper` | 0.5 each | AU28 lip suck, upper lip halves |
//! | `mouth_chinRaise_d` | `mouthShrugLower` | 1 | AU17 chin raiser, lower part |
//! | `mouth_chinRaise_u` | `mouthShrugUpper` | 1 | AU17 chin raiser, upper part |
//! | `mouth_dimple_l`, `_r` | `mouthDimple_L`, `_R` | 1 | AU14 dimpler |
//! | `mouth_lipCornerDepress_l`, `_r` | `mouthFrown_L`, `_R` | 1 | AU15 lip corner depressor |
//! | `mouth_sideways_l`, `_r` | `mouthLeft`, `mouthRight` | 1 | the mouth pulled sideways |
//! | `jaw_sideways_l`, `_r` | `jawLeft`, `jawRight` | 1 | AU30 jaw sideways |
//! | `jaw_thrust_c` | `jawForward` | 1 | AU29 jaw thrust |
//! | `nose_wrinkle_l`, `_r` | `noseSneer_L`, `_R` | 1 | AU9 nose wrinkler |
//! | `cheek_puff_l`, `_r` | `cheekPuff` | 0.5 each | halves of one puff |
//! | `cheek_raise_l`, `_r` | `cheekSquint_L`, `_R` | 1 | AU6 cheek raiser |
//! | `brow_lower_l`, `_r` | `browDown_L`, `_R` | 1 | AU4 brow lowerer |
//! | `brow_raise_c` | `browInnerUp` | 1 | AU1 inner brow raiser |
//! | `brow_raise_l`, `_r` | `browOuterUp_L`, `_R` | 1 | AU2 outer brow raiser |
//! | `mouth_oh_c`, `mouth_oo_c` | — | | viseme shapes ("oh", "oo": jaw and lip rounding together); ARKit has no single shape for them |
//! | `mouth_lipCornerPullOpen_l`, `_r` | — | | a corrective of the smile with the jaw open; ARKit has no combination shapes |
//! | `mouth_stretch_u` | — | | no FACS or ARKit counterpart known (at most 0.017 in the corpus) |
//! | `tooth_d_d`, `tooth_d_u`, `tooth_l`, `tooth_r` | — | | the lower teeth moved down / up, the teeth moved left / right: teeth geometry, not skin. `tooth_d_d` is not the jaw: it rises under `mouth_pucker_*` (r = 0.18) and barely with `mouth_stretch_c` (r < 0.09), a correction that keeps the teeth inside rounded lips; ARKit has no teeth shapes (its teeth follow `jawOpen`) |
//! | `tongue_u_u`, `tongue_u_d` | — | | tongue shapes; ARKit's only tongue shape is `tongueOut` |
//!
//! The correlations are measured on `../shared/data/facegood` (7 takes,
//! 30 Hz; RMS over a 100 ms window at each frame). Names are matched
//! case-insensitively.
//!
//! # How channels combine
//!
//! A target's weight is the **sum of factor × value** over the channels
//! that drive it, **clamped to [0, 1]**. The factors of the parts of one
//! shape add up to 1 (quarters 0.25, halves 0.5), so equal parts give the
//! part's value and the sum is the mean of the parts; distinct shapes that
//! a `[blendshapes]` table sends to one target add, as blendshapes add. The
//! clamp keeps a model's overshoot (a weight of −0.05 would invert a shape)
//! inside the range the targets were made for. A missing value (NaN)
//! contributes nothing (the neutral).

use std::collections::{BTreeMap, HashMap};

use crate::corpus::blendshapes::Override;
use crate::mesh::CpuMesh;

/// Errors of the blendshape path.
#[derive(Debug, thiserror::Error)]
pub enum BlendError {
    /// The mesh cannot be posed by morph weights.
    #[error("{mesh}: {msg}")]
    Mesh { mesh: String, msg: String },
    /// A frame of the wrong width.
    #[error("a frame of {got} values for {channels} channels")]
    Width { got: usize, channels: usize },
}

/// Sided ARKit shapes (written `name_L` / `name_R` here, as in the ICT face).
const ARKIT_SIDED: [&str; 18] = [
    "browDown", "browOuterUp", "cheekSquint", "eyeBlink", "eyeLookDown", "eyeLookIn", "eyeLookOut", "eyeLookUp",
    "eyeSquint", "eyeWide", "mouthDimple", "mouthFrown", "mouthLowerDown", "mouthPress", "mouthSmile", "mouthStretch",
    "mouthUpperUp", "noseSneer",
];
/// ARKit shapes without a side.
const ARKIT_CENTRE: [&str; 16] = [
    "browInnerUp", "cheekPuff", "jawForward", "jawLeft", "jawOpen", "jawRight", "mouthClose", "mouthFunnel", "mouthLeft",
    "mouthPucker", "mouthRight", "mouthRollLower", "mouthRollUpper", "mouthShrugLower", "mouthShrugUpper", "tongueOut",
];

/// The 52 ARKit names in this module's spelling (`mouthSmile_L`).
pub fn arkit_names() -> Vec<String> {
    let mut v: Vec<String> = ARKIT_CENTRE.iter().map(|s| s.to_string()).collect();
    for s in ARKIT_SIDED {
        v.push(format!("{s}_L"));
        v.push(format!("{s}_R"));
    }
    v
}

/// The ARKit name `name` spells, in this module's spelling (`mouthSmileLeft`
/// → `mouthSmile_L`); `None` when it is not one.
pub fn arkit_name(name: &str) -> Option<String> {
    let lower = name.trim().to_ascii_lowercase();
    if let Some(c) = ARKIT_CENTRE.iter().find(|c| c.to_ascii_lowercase() == lower) {
        return Some(c.to_string());
    }
    for (suffix, side) in [("_left", "L"), ("_right", "R"), ("left", "L"), ("right", "R"), ("_l", "L"), ("_r", "R")] {
        if let Some(stem) = lower.strip_suffix(suffix) {
            if let Some(s) = ARKIT_SIDED.iter().find(|s| s.to_ascii_lowercase() == stem) {
                return Some(format!("{s}_{side}"));
            }
        }
    }
    None
}

/// One row of a convention table: channel, target (`None`: no ARKit
/// equivalent), factor, why.
pub type Rule = (&'static str, Option<&'static str>, f32, &'static str);

/// FACEGOOD's channel names (see the module documentation for the reasons).
pub const FACEGOOD: &[Rule] = &[
    ("mouth_stretch_c", Some("jawOpen"), 1.0, "AU27 mouth stretch: the jaw opening"),
    ("mouth_funnel_dl", Some("mouthFunnel"), 0.25, "a quarter of the funnel"),
    ("mouth_funnel_dr", Some("mouthFunnel"), 0.25, "a quarter of the funnel"),
    ("mouth_funnel_ul", Some("mouthFunnel"), 0.25, "a quarter of the funnel"),
    ("mouth_funnel_ur", Some("mouthFunnel"), 0.25, "a quarter of the funnel"),
    ("mouth_pucker_l", Some("mouthPucker"), 0.5, "half of the pucker"),
    ("mouth_pucker_r", Some("mouthPucker"), 0.5, "half of the pucker"),
    ("mouth_lipCornerPull_l", Some("mouthSmile_L"), 1.0, "AU12 lip corner puller"),
    ("mouth_lipCornerPull_r", Some("mouthSmile_R"), 1.0, "AU12 lip corner puller"),
    ("mouth_lipStretch_l", Some("mouthStretch_L"), 1.0, "AU20 lip stretcher"),
    ("mouth_lipStretch_r", Some("mouthStretch_R"), 1.0, "AU20 lip stretcher"),
    ("mouth_lowerLipDepress_l", Some("mouthLowerDown_L"), 1.0, "AU16 lower lip depressor"),
    ("mouth_lowerLipDepress_r", Some("mouthLowerDown_R"), 1.0, "AU16 lower lip depressor"),
    ("mouth_upperLipRaise_l", Some("mouthUpperUp_L"), 1.0, "AU10 upper lip raiser"),
    ("mouth_upperLipRaise_r", Some("mouthUpperUp_R"), 1.0, "AU10 upper lip raiser"),
    ("mouth_press_l", Some("mouthPress_L"), 1.0, "AU24 lip presser"),
    ("mouth_press_r", Some("mouthPress_R"), 1.0, "AU24 lip presser"),
    ("mouth_suck_dl", Some("mouthRollLower"), 0.5, "AU28 lip suck, half of the lower lip"),
    ("mouth_suck_dr", Some("mouthRollLower"), 0.5, "AU28 lip suck, half of the lower lip"),
    ("mouth_suck_ul", Some("mouthRollUpper"), 0.5, "AU28 lip suck, half of the upper lip"),
    ("mouth_suck_ur", Some("mouthRollUpper"), 0.5, "AU28 lip suck, half of the upper lip"),
    ("mouth_chinRaise_d", Some("mouthShrugLower"), 1.0, "AU17 chin raiser, lower part"),
    ("mouth_chinRaise_u", Some("mouthShrugUpper"), 1.0, "AU17 chin raiser, upper part"),
    ("mouth_dimple_l", Some("mouthDimple_L"), 1.0, "AU14 dimpler"),
    ("mouth_dimple_r", Some("mouthDimple_R"), 1.0, "AU14 dimpler"),
    ("mouth_lipCornerDepress_l", Some("mouthFrown_L"), 1.0, "AU15 lip corner depressor"),
    ("mouth_lipCornerDepress_r", Some("mouthFrown_R"), 1.0, "AU15 lip corner depressor"),
    ("mouth_sideways_l", Some("mouthLeft"), 1.0, "mouth pulled to the left"),
    ("mouth_sideways_r", Some("mouthRight"), 1.0, "mouth pulled to the right"),
    ("jaw_sideways_l", Some("jawLeft"), 1.0, "AU30 jaw sideways"),
    ("jaw_sideways_r", Some("jawRight"), 1.0, "AU30 jaw sideways"),
    ("jaw_thrust_c", Some("jawForward"), 1.0, "AU29 jaw thrust"),
    ("nose_wrinkle_l", Some("noseSneer_L"), 1.0, "AU9 nose wrinkler"),
    ("nose_wrinkle_r", Some("noseSneer_R"), 1.0, "AU9 nose wrinkler"),
    ("cheek_puff_l", Some("cheekPuff"), 0.5, "half of the puff"),
    ("cheek_puff_r", Some("cheekPuff"), 0.5, "half of the puff"),
    ("cheek_raise_l", Some("cheekSquint_L"), 1.0, "AU6 cheek raiser"),
    ("cheek_raise_r", Some("cheekSquint_R"), 1.0, "AU6 cheek raiser"),
    ("brow_lower_l", Some("browDown_L"), 1.0, "AU4 brow lowerer"),
    ("brow_lower_r", Some("browDown_R"), 1.0, "AU4 brow lowerer"),
    ("brow_raise_c", Some("browInnerUp"), 1.0, "AU1 inner brow raiser"),
    ("brow_raise_l", Some("browOuterUp_L"), 1.0, "AU2 outer brow raiser"),
    ("brow_raise_r", Some("browOuterUp_R"), 1.0, "AU2 outer brow raiser"),
    ("mouth_oh_c", None, 0.0, "a viseme shape (jaw and lip rounding together) with no single ARKit shape"),
    ("mouth_oo_c", None, 0.0, "a viseme shape (jaw and lip rounding together) with no single ARKit shape"),
    ("mouth_lipCornerPullOpen_l", None, 0.0, "a smile-with-open-jaw corrective; ARKit has no combination shapes"),
    ("mouth_lipCornerPullOpen_r", None, 0.0, "a smile-with-open-jaw corrective; ARKit has no combination shapes"),
    ("mouth_stretch_u", None, 0.0, "no FACS or ARKit counterpart known"),
    ("tooth_d_d", None, 0.0, "teeth geometry (lower teeth down), not skin; ARKit has no teeth shapes"),
    ("tooth_d_u", None, 0.0, "teeth geometry (lower teeth up), not skin; ARKit has no teeth shapes"),
    ("tooth_l", None, 0.0, "teeth geometry (teeth left), not skin; ARKit has no teeth shapes"),
    ("tooth_r", None, 0.0, "teeth geometry (teeth right), not skin; ARKit has no teeth shapes"),
    ("tongue_u_u", None, 0.0, "a tongue shape; ARKit's only tongue shape is tongueOut"),
    ("tongue_u_d", None, 0.0, "a tongue shape; ARKit's only tongue shape is tongueOut"),
];

/// A channel that drives a morph target.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Mapped {
    pub channel: String,
    /// Index of the channel in the frame rows.
    pub column: usize,
    /// Index into the mesh's `target_names`.
    pub target: usize,
    pub target_name: String,
    pub factor: f32,
    /// Which rule: `[blendshapes]`, `mesh target`, `ARKit name` or `FACEGOOD: <why>`.
    pub rule: String,
}

/// A channel that drives nothing, and why.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Unmapped {
    pub channel: String,
    pub column: usize,
    pub reason: String,
}

/// The channels of a corpus mapped onto the morph targets of one mesh.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct BlendMap {
    pub mapped: Vec<Mapped>,
    pub unmapped: Vec<Unmapped>,
    /// The mesh's target count (the length of a weights vector).
    pub targets: usize,
    /// The channel count (the width of a frame row).
    pub channels: usize,
    /// `[blendshapes]` entries that name no channel of the rows (ignored).
    pub unused_overrides: Vec<String>,
}

/// Finds a target by name on a mesh: exact (case-insensitive), else by ARKit identity.
struct TargetIndex {
    exact: HashMap<String, usize>,
    arkit: HashMap<String, usize>,
}

impl TargetIndex {
    fn new(target_names: &[String]) -> TargetIndex {
        let mut exact = HashMap::new();
        let mut arkit = HashMap::new();
        for (i, n) in target_names.iter().enumerate() {
            exact.entry(n.to_ascii_lowercase()).or_insert(i);
            if let Some(a) = arkit_name(n) {
                arkit.entry(a).or_insert(i);
            }
        }
        TargetIndex { exact, arkit }
    }
    fn find(&self, name: &str) -> Option<usize> {
        self.exact.get(&name.to_ascii_lowercase()).copied().or_else(|| arkit_name(name).and_then(|a| self.arkit.get(&a).copied()))
    }
}

/// What one channel's rule says: (target name, factor, rule), or why there is none.
fn rule_for(channel: &str, overrides: &BTreeMap<String, Override>, index: &TargetIndex) -> Result<(String, f32, String), String> {
    if let Some(o) = overrides.get(channel) {
        return match &o.target {
            Some(t) => Ok((t.clone(), o.factor, "[blendshapes]".into())),
            None => Err("[blendshapes] maps it to nothing".into()),
        };
    }
    if index.exact.contains_key(&channel.to_ascii_lowercase()) {
        return Ok((channel.to_string(), 1.0, "mesh target".into()));
    }
    if let Some(a) = arkit_name(channel) {
        return Ok((a, 1.0, "ARKit name".into()));
    }
    match FACEGOOD.iter().find(|r| r.0.eq_ignore_ascii_case(channel)) {
        Some((_, Some(t), f, why)) => Ok((t.to_string(), *f, format!("FACEGOOD: {why}"))),
        Some((_, None, _, why)) => Err(format!("no ARKit equivalent: {why}")),
        None => Err("no rule: not an ARKit, FACEGOOD or mesh target name (map it in [blendshapes])".into()),
    }
}

impl BlendMap {
    /// `channels` (the columns of a frame row) onto a mesh's `target_names`.
    pub fn for_mesh(channels: &[String], target_names: &[String]) -> BlendMap {
        Self::for_mesh_with(channels, target_names, &BTreeMap::new())
    }

    /// [`BlendMap::for_mesh`] with a corpus's `[blendshapes]` table first.
    pub fn for_mesh_with(channels: &[String], target_names: &[String], overrides: &BTreeMap<String, Override>) -> BlendMap {
        let index = TargetIndex::new(target_names);
        let mut map = BlendMap { targets: target_names.len(), channels: channels.len(), ..Default::default() };
        for (column, channel) in channels.iter().enumerate() {
            let unmapped = |reason: String| Unmapped { channel: channel.clone(), column, reason };
            match rule_for(channel, overrides, &index) {
                Ok((name, factor, rule)) => match index.find(&name) {
                    Some(target) => map.mapped.push(Mapped {
                        channel: channel.clone(),
                        column,
                        target,
                        target_name: target_names[target].clone(),
                        factor,
                        rule,
                    }),
                    None => map.unmapped.push(unmapped(format!("its target `{name}` is not on this mesh"))),
                },
                Err(reason) => map.unmapped.push(unmapped(reason)),
            }
        }
        map.unused_overrides = overrides.keys().filter(|k| !channels.contains(k)).cloned().collect();
        map
    }

    /// One line per unmapped channel: "channel `c`: reason".
    pub fn notes(&self) -> Vec<String> {
        let unused = self.unused_overrides.iter().map(|k| format!("[blendshapes]: `{k}` is not a channel of the tracks: ignored"));
        self.unmapped.iter().map(|u| format!("channel `{}` is not shown on the face: {}", u.channel, u.reason)).chain(unused).collect()
    }

    /// The morph weights of one frame row (see "How channels combine").
    pub fn weights_into(&self, row: &[f64], out: &mut [f32]) -> Result<(), BlendError> {
        if row.len() != self.channels {
            return Err(BlendError::Width { got: row.len(), channels: self.channels });
        }
        if out.len() != self.targets {
            return Err(BlendError::Width { got: out.len(), channels: self.targets });
        }
        out.fill(0.0);
        for m in &self.mapped {
            let v = row[m.column];
            if v.is_finite() {
                out[m.target] += m.factor * v as f32;
            }
        }
        for w in out.iter_mut() {
            *w = w.clamp(0.0, 1.0);
        }
        Ok(())
    }

    /// [`BlendMap::weights_into`] into a new vector.
    pub fn weights(&self, row: &[f64]) -> Result<Vec<f32>, BlendError> {
        let mut w = vec![0.0; self.targets];
        self.weights_into(row, &mut w)?;
        Ok(w)
    }
}

/// A mesh posed by the channels of a blendshape corpus.
#[derive(Debug, Clone)]
pub struct BlendPoser {
    pub mesh: CpuMesh,
    pub map: BlendMap,
    weights: Vec<f32>,
}

impl BlendPoser {
    /// Maps `channels` onto `mesh`; an error when the mesh has no morph
    /// targets or no channel drives one.
    pub fn new(mesh: CpuMesh, channels: &[String], overrides: &BTreeMap<String, Override>) -> Result<BlendPoser, BlendError> {
        let err = |msg: String| BlendError::Mesh { mesh: mesh.name.clone(), msg };
        if mesh.target_names.is_empty() || mesh.primitives.iter().any(|p| p.targets.len() != mesh.target_names.len()) {
            return Err(err("a blendshape corpus needs a mesh with morph targets; this one has none".into()));
        }
        let map = BlendMap::for_mesh_with(channels, &mesh.target_names, overrides);
        if map.mapped.is_empty() {
            return Err(err(format!(
                "none of the {} channels drives one of its morph targets ({})",
                channels.len(),
                mesh.target_names.join(", ")
            )));
        }
        let weights = vec![0.0; mesh.target_names.len()];
        Ok(BlendPoser { mesh, map, weights })
    }

    /// Poses the mesh for one frame row: positions and normals per primitive.
    pub fn pose_into(&mut self, row: &[f64], positions: &mut Vec<Vec<[f32; 3]>>, normals: &mut Vec<Vec<[f32; 3]>>) -> Result<(), BlendError> {
        self.map.weights_into(row, &mut self.weights)?;
        let n = self.mesh.primitives.len();
        positions.resize(n, Vec::new());
        normals.resize(n, Vec::new());
        for (i, p) in self.mesh.primitives.iter().enumerate() {
            p.morph_positions_into(&self.weights, &mut positions[i]);
            p.morph_normals_into(&self.weights, &positions[i], &mut normals[i]);
        }
        Ok(())
    }

    /// The morph weights of the last posed frame.
    pub fn weights(&self) -> &[f32] {
        &self.weights
    }

    /// Neutral positions of the vertices that a mapped target moves by more
    /// than `min_m` at weight 1 (the region a camera should frame).
    pub fn moving_vertices_m(&self, min_m: f32) -> Vec<[f32; 3]> {
        let targets: Vec<usize> = self.map.mapped.iter().map(|m| m.target).collect();
        let mut out = Vec::new();
        for p in &self.mesh.primitives {
            for (v, pos) in p.positions_m.iter().enumerate() {
                let moves = targets.iter().any(|&t| {
                    let d = p.targets[t].position_deltas_m[v];
                    d[0] * d[0] + d[1] * d[1] + d[2] * d[2] > min_m * min_m
                });
                if moves {
                    out.push(*pos);
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn arkit_spellings_are_one_name() {
        for n in ["mouthSmileLeft", "mouthsmile_l", "mouthSmile_L", "MOUTHSMILE_LEFT"] {
            assert_eq!(arkit_name(n).as_deref(), Some("mouthSmile_L"), "{n}");
        }
        assert_eq!(arkit_name("jawLeft").as_deref(), Some("jawLeft"));
        assert_eq!(arkit_name("mouthLeft").as_deref(), Some("mouthLeft"));
        assert_eq!(arkit_name("jaw_l"), None);
        assert_eq!(arkit_name("mouth_stretch_c"), None);
        assert_eq!(arkit_names().len(), 52);
        assert!(arkit_names().iter().all(|n| arkit_name(n).as_deref() == Some(n.as_str())));
    }

    #[test]
    fn every_facegood_target_is_arkit() {
        for (c, t, f, _) in FACEGOOD {
            if let Some(t) = t {
                assert_eq!(arkit_name(t).as_deref(), Some(*t), "{c}");
                assert!(*f > 0.0 && *f <= 1.0, "{c}");
            }
        }
        // The parts of one shape add up to 1.
        let mut sums: BTreeMap<&str, f32> = BTreeMap::new();
        for (_, t, f, _) in FACEGOOD {
            if let Some(t) = t {
                *sums.entry(t).or_default() += f;
            }
        }
        assert!(sums.values().all(|s| (s - 1.0).abs() < 1e-6), "{sums:?}");
    }

    #[test]
    fn halves_combine_as_their_mean_and_clamp() {
        let targets = names(&["mouthPucker", "jawOpen"]);
        let ch = names(&["mouth_pucker_l", "mouth_pucker_r", "mouth_stretch_c", "tooth_d_d", "zzz"]);
        let map = BlendMap::for_mesh(&ch, &targets);
        assert_eq!(map.mapped.len(), 3);
        assert_eq!(map.unmapped.iter().map(|u| u.channel.as_str()).collect::<Vec<_>>(), ["tooth_d_d", "zzz"]);
        assert_eq!(map.weights(&[0.2, 0.6, 0.3, 1.0, 1.0]).unwrap(), vec![0.4, 0.3]);
        assert_eq!(map.weights(&[1.0, 1.0, 1.7, 0.0, 0.0]).unwrap(), vec![1.0, 1.0]);
        assert_eq!(map.weights(&[f64::NAN, 0.5, -0.2, 0.0, 0.0]).unwrap(), vec![0.25, 0.0]);
        assert!(map.weights(&[0.0; 4]).is_err());
    }

    #[test]
    fn overrides_come_first_and_targets_match_any_spelling() {
        let targets = names(&["mouthSmileLeft", "jawOpen", "custom"]);
        let ch = names(&["mouth_lipCornerPull_l", "mouth_oh_c", "mouth_stretch_c", "custom", "mouthPress_L"]);
        let mut o = BTreeMap::new();
        o.insert("mouth_oh_c".to_string(), Override { target: Some("jaw_open_typo".into()), factor: 1.0 });
        o.insert("mouth_stretch_c".to_string(), Override { target: None, factor: 1.0 });
        let map = BlendMap::for_mesh_with(&ch, &targets, &o);
        let got: Vec<(&str, usize)> = map.mapped.iter().map(|m| (m.channel.as_str(), m.target)).collect();
        assert_eq!(got, [("mouth_lipCornerPull_l", 0), ("custom", 2)]);
        let why: Vec<&str> = map.unmapped.iter().map(|u| u.reason.as_str()).collect();
        assert!(why[0].contains("`jaw_open_typo`") && why[0].contains("not on this mesh"), "{why:?}");
        assert!(why[1].contains("maps it to nothing"), "{why:?}");
        assert!(why[2].contains("`mouthPress_L`") && why[2].contains("not on this mesh"), "{why:?}");
    }
}
