//! Morph-weight animations read back from a glTF (`animations[*]` channels
//! whose target path is `weights`): what `talkface export --format glb`
//! writes, evaluated the way glTF viewers evaluate it (LINEAR or STEP
//! interpolation, held at the first and last keys). Other channels
//! (translation, rotation, scale) are skipped.

use std::path::Path;

use serde_json::Value;

use super::json;
use crate::mesh::MeshError;

/// One `weights` channel: the node it drives and its keys.
#[derive(Debug, Clone, PartialEq)]
pub struct WeightTrack {
    pub node: usize,
    pub interpolation: String,
    /// Key times, seconds, increasing.
    pub times_s: Vec<f64>,
    /// keys × targets, row-major.
    pub weights: Vec<f64>,
    pub targets: usize,
}

impl WeightTrack {
    /// The weights at time `t_s`: linear between keys (STEP: the key
    /// before), the first key's before it, the last's after.
    pub fn weights_at(&self, t_s: f64) -> Vec<f32> {
        let key = |k: usize| &self.weights[k * self.targets..(k + 1) * self.targets];
        let n = self.times_s.len();
        let after = self.times_s.partition_point(|&t| t <= t_s);
        let out: Vec<f64> = if after == 0 {
            key(0).to_vec()
        } else if after == n || self.interpolation == "STEP" {
            key(after - 1).to_vec()
        } else {
            let (t0, t1) = (self.times_s[after - 1], self.times_s[after]);
            let a = (t_s - t0) / (t1 - t0);
            key(after - 1).iter().zip(key(after)).map(|(w0, w1)| w0 + a * (w1 - w0)).collect()
        };
        out.into_iter().map(|w| w as f32).collect()
    }
}

/// Every `weights` channel of the glTF or GLB at `path`.
pub fn load_weight_animations(path: &Path) -> Result<Vec<WeightTrack>, MeshError> {
    let err = |msg: String| MeshError::Gltf { path: path.to_path_buf(), msg };
    let bytes = super::read_limited(path, super::ImportLimits::default().max_file_bytes)?;
    let (root, buffers, _) =
        super::parse_document(&bytes, path.parent(), path, super::ImportLimits::default().max_file_bytes, super::BufferUse::Accessors)?;
    let json_bytes = if bytes.starts_with(json::GLB_MAGIC) { json::parse_glb(&bytes).map_err(err)?.json } else { &bytes[..] };
    let doc: Value = serde_json::from_slice(json_bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(json_bytes))
        .map_err(|e| err(format!("invalid glTF JSON: {e}")))?;
    let mut out = Vec::new();
    for (ai, anim) in doc["animations"].as_array().into_iter().flatten().enumerate() {
        for (ci, ch) in anim["channels"].as_array().into_iter().flatten().enumerate() {
            if ch["target"]["path"] != "weights" {
                continue;
            }
            let what = format!("animation {ai} channel {ci}");
            let index = |v: &Value, name: &str| v.as_u64().map(|i| i as usize).ok_or_else(|| err(format!("{what}: no {name}")));
            let node = index(&ch["target"]["node"], "target node")?;
            let sampler = &anim["samplers"][index(&ch["sampler"], "sampler")?];
            let limit = 1 << 26;
            let input = json::read_accessor(&root, &buffers, index(&sampler["input"], "sampler input")?, limit).map_err(err)?;
            let output = json::read_accessor(&root, &buffers, index(&sampler["output"], "sampler output")?, limit).map_err(err)?;
            let interpolation = sampler["interpolation"].as_str().unwrap_or("LINEAR").to_string();
            let keys = input.count();
            if interpolation == "CUBICSPLINE" || keys == 0 || output.count() % keys != 0 {
                return Err(err(format!("{what}: {} weights for {keys} keys ({interpolation}) are not read here", output.count())));
            }
            let times_s = input.values;
            if times_s.windows(2).any(|w| !(w[1] > w[0])) {
                return Err(err(format!("{what}: key times are not increasing")));
            }
            out.push(WeightTrack { node, interpolation, targets: output.count() / keys, times_s, weights: output.values });
        }
    }
    Ok(out)
}
