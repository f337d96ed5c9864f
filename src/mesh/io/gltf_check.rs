//! A structural validator for glTF 2.0 files, independent of the importer's
//! leniency: it reports every problem it finds instead of stopping at the
//! first, so that talkface's own exports can be checked in tests.
//!
//! Checked: the GLB container (magic, version, lengths, 4-byte chunk padding,
//! JSON chunk first, BIN size against buffer 0); every buffer view inside its
//! buffer, with a legal stride; every accessor's type, component type,
//! count, alignment (byte offsets multiples of the component size; vertex
//! attributes on 4-byte boundaries) and extent inside its buffer view;
//! sparse indices strictly increasing and in range; min/max of the right
//! length and true of the data (POSITION min/max present and tight);
//! primitives with POSITION, attributes of one count, legal types, indices
//! unsigned, in range, a multiple of 3 for triangles and never the restart
//! value; morph targets of one count per mesh, each as long as POSITION, with
//! `mesh.weights` and `mesh.extras.targetNames` of that length; nodes, scenes,
//! meshes and materials referenced by valid indices, without cycles;
//! animation channels' samplers and target nodes, and samplers' accessors.

use std::path::Path;

use serde_json::Value;

use crate::mesh::MeshError;
use crate::mesh::io::gltf::json::{self, Root};

/// What the check found.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CheckReport {
    /// Violations of the glTF 2.0 specification.
    pub errors: Vec<String>,
    /// Legal but questionable things.
    pub warnings: Vec<String>,
    pub meshes: usize,
    pub primitives: usize,
    /// Sum of POSITION counts over all primitives.
    pub vertices: usize,
    /// Morph targets of the first mesh.
    pub targets: usize,
}

impl CheckReport {
    pub fn is_ok(&self) -> bool {
        self.errors.is_empty()
    }
}

/// Checks a `.glb` or `.gltf` file (external buffers relative to it).
/// `Err` only when the file cannot be read or parsed at all.
pub fn check_file(path: &Path) -> Result<CheckReport, MeshError> {
    let bytes = crate::mesh::io::gltf::read_limited(path, crate::mesh::io::gltf::ImportLimits::default().max_file_bytes)?;
    let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
    check_bytes(&bytes, Some(&base), path)
}

/// [`check_file`] of bytes in memory.
pub fn check_bytes(bytes: &[u8], base_dir: Option<&Path>, path: &Path) -> Result<CheckReport, MeshError> {
    let err = |msg: String| MeshError::Gltf { path: path.to_path_buf(), msg };
    let mut r = CheckReport::default();
    let mut bin_len = None;
    let json_bytes: &[u8] = if bytes.starts_with(json::GLB_MAGIC) {
        let glb = json::parse_glb(bytes).map_err(err)?;
        // Bytes after the declared length are legal (the validator warns, GLB_EXTRA_DATA).
        for n in &glb.notes {
            if n.contains("differs from the file size") { r.warnings.push(n.clone()) } else { r.errors.push(n.clone()) }
        }
        if let Some(pos) = glb.json.iter().rposition(|&c| c == b'}') {
            if glb.json[pos + 1..].iter().any(|&c| c != b' ') {
                r.errors.push("GLB JSON chunk is padded with something other than spaces".into());
            }
        }
        bin_len = glb.bin.map(<[u8]>::len);
        glb.json
    } else {
        bytes
    };
    let value: Value = serde_json::from_slice(json_bytes).map_err(|e| err(format!("invalid glTF JSON: {e}")))?;
    let (root, buffers, failed) = crate::mesh::io::gltf::parse_document(bytes, base_dir, path, u64::MAX, crate::mesh::io::gltf::BufferUse::Accessors)?;
    if let (Some(b0), Some(n)) = (root.buffers.first(), bin_len) {
        if b0.uri.is_none() && (n as u64) >= b0.byte_length + 4 {
            // Legal but wasteful (the validator warns, BUFFER_GLB_CHUNK_TOO_BIG).
            r.warnings.push(format!("GLB BIN chunk has {n} bytes, more than 3 over buffer 0's byteLength {}", b0.byte_length));
        }
    }
    // A buffer that cannot be read is one error; accessors on it are checked structurally only.
    let mut unreadable = vec![false; root.buffers.len()];
    for (i, e) in failed {
        let prefix = format!("{}: ", path.display());
        let msg = e.strip_prefix(&prefix).unwrap_or(&e).to_string();
        // A .gltf buffer without a uri has no data to check; the validator does not flag it.
        if msg.contains("has no uri and there is no GLB BIN chunk") { r.warnings.push(msg) } else { r.errors.push(msg) }
        unreadable[i] = true;
    }
    Checker { root: &root, value: &value, buffers: &buffers, unreadable: &unreadable, r: &mut r, budget: CHECK_MAX_VALUES }.run();
    Ok(r)
}

/// Accessors longer than this are checked structurally but not decoded.
const CHECK_MAX_ELEMENTS: usize = 1 << 25;
/// Values (elements × components) decoded over the whole check: past it,
/// accessors are checked structurally only (a small file can declare many
/// long accessors without data, each decoded as zeros).
const CHECK_MAX_VALUES: usize = 1 << 25;

struct Checker<'a> {
    root: &'a Root,
    value: &'a Value,
    buffers: &'a [Vec<u8>],
    /// Buffers that could not be loaded (already reported).
    unreadable: &'a [bool],
    r: &'a mut CheckReport,
    /// Values left to decode (see [`CHECK_MAX_VALUES`]).
    budget: usize,
}

#[derive(Clone, Copy, PartialEq)]
enum Use {
    Vertex,
    Index,
}

impl Checker<'_> {
    fn error(&mut self, msg: String) {
        self.r.errors.push(msg);
    }
    fn warn(&mut self, msg: String) {
        self.r.warnings.push(msg);
    }

    /// Decodes accessor `i` within the decode budget: `None` (with a
    /// warning naming `what`) when it would overspend it.
    fn decode(&mut self, i: usize, what: &str) -> Option<Result<json::AccessorData, String>> {
        let root = self.root;
        let a = &root.accessors[i];
        let views = a.buffer_view.into_iter().chain(a.sparse.iter().flat_map(|s| [s.indices.buffer_view, s.values.buffer_view]));
        let on_unreadable = views.filter_map(|v| root.buffer_views.get(v)).any(|v| self.unreadable.get(v.buffer) == Some(&true));
        let comps = json::type_components(&a.type_).unwrap_or(1) as u64;
        let values = a.count.min(CHECK_MAX_ELEMENTS as u64 + 1).saturating_mul(comps);
        if values > self.budget as u64 {
            self.warn(format!("{what}: {} values past the checker's decoding budget; its values are not checked", values));
            return None;
        }
        // Without a bufferView or sparse values there is no data (all zeros),
        // and the reference validator does not hold min/max against it.
        if on_unreadable || (a.buffer_view.is_none() && a.sparse.is_none()) {
            return None;
        }
        // Raw values: min and max hold the stored integers, not normalised ones.
        let d = json::read_accessor_as(root, self.buffers, i, CHECK_MAX_ELEMENTS, false);
        if let Ok(d) = &d {
            self.budget -= d.values.len();
        }
        Some(d)
    }

    fn run(&mut self) {
        let root = self.root;
        for (i, b) in root.buffers.iter().enumerate() {
            if b.byte_length == 0 {
                self.error(format!("buffers[{i}].byteLength is 0"));
            }
        }
        for (i, v) in root.buffer_views.iter().enumerate() {
            match root.buffers.get(v.buffer) {
                None => self.error(format!("bufferViews[{i}].buffer {} does not exist", v.buffer)),
                Some(b) => {
                    if v.byte_offset.checked_add(v.byte_length).is_none_or(|e| e > b.byte_length) {
                        self.error(format!(
                            "bufferViews[{i}]: bytes {}..{} lie outside buffer {} (byteLength {})",
                            v.byte_offset,
                            v.byte_offset.saturating_add(v.byte_length),
                            v.buffer,
                            b.byte_length
                        ));
                    }
                }
            }
            if v.byte_length == 0 {
                self.error(format!("bufferViews[{i}].byteLength is 0"));
            }
            if let Some(s) = v.byte_stride {
                if !(4..=252).contains(&s) {
                    self.error(format!("bufferViews[{i}].byteStride {s} is outside 4..=252"));
                } else if s % 4 != 0 {
                    self.error(format!("bufferViews[{i}].byteStride {s} is not a multiple of 4"));
                }
            }
        }
        for i in 0..root.accessors.len() {
            self.accessor(i);
        }
        self.meshes();
        self.nodes();
        self.animations();
    }

    /// References of every animation (talkface reads its `weights`
    /// channels): channel samplers, target nodes, sampler accessors.
    fn animations(&mut self) {
        let (n_nodes, n_accessors) = (self.root.nodes.len(), self.root.accessors.len());
        let index = |v: &Value| v.as_u64().map(|i| i as usize);
        let mut missing = Vec::new();
        for (ai, anim) in self.value["animations"].as_array().into_iter().flatten().enumerate() {
            let n_samplers = anim["samplers"].as_array().map_or(0, Vec::len);
            for (ci, ch) in anim["channels"].as_array().into_iter().flatten().enumerate() {
                let what = format!("animations[{ai}].channels[{ci}]");
                if let Some(s) = index(&ch["sampler"]).filter(|&s| s >= n_samplers) {
                    missing.push(format!("{what}.sampler {s} does not exist"));
                }
                if let Some(n) = index(&ch["target"]["node"]).filter(|&n| n >= n_nodes) {
                    missing.push(format!("{what}.target.node {n} does not exist"));
                }
            }
            for (si, sampler) in anim["samplers"].as_array().into_iter().flatten().enumerate() {
                for key in ["input", "output"] {
                    if let Some(a) = index(&sampler[key]).filter(|&a| a >= n_accessors) {
                        missing.push(format!("animations[{ai}].samplers[{si}].{key}: accessor {a} does not exist"));
                    }
                }
            }
        }
        for m in missing {
            self.error(m);
        }
    }

    fn accessor(&mut self, i: usize) {
        let root = self.root;
        let a = &root.accessors[i];
        let what = format!("accessors[{i}]");
        let Some(csize) = json::component_size(a.component_type) else {
            self.error(format!("{what}.componentType {} is not valid", a.component_type));
            return;
        };
        let Some(comps) = json::type_components(&a.type_) else {
            // The validator warns (VALUE_NOT_IN_LIST): an unknown type may be a later version's.
            self.warn(format!("{what}.type `{}` is not valid; not checked", a.type_));
            return;
        };
        if a.count == 0 {
            self.error(format!("{what}.count is 0"));
            return;
        }
        if a.normalized && matches!(a.component_type, 5125 | 5126) {
            self.error(format!("{what}: normalized is not allowed for {}", json::component_name(a.component_type)));
        }
        for (k, mm) in [("min", &a.min), ("max", &a.max)] {
            if let Some(m) = mm {
                if m.len() != comps {
                    self.error(format!("{what}.{k} has {} values, the type {} has {comps}", m.len(), a.type_));
                }
            }
        }
        let elem = json::element_size(&a.type_, a.component_type).unwrap_or(comps * csize);
        if let Some(vi) = a.buffer_view {
            self.accessor_extent(a, &what, vi, csize, elem);
        }
        if let Some(sp) = &a.sparse {
            self.accessor_sparse(a, sp, &what);
        }
        // Decode to check extents, sparse indices and min/max against the data.
        let Some(decoded) = self.decode(i, &what) else { return };
        match decoded {
            Err(e) if e.contains("over the limit") => {
                self.warn(format!("{what}: {e}; its values are not checked"));
            }
            Err(e) => {
                if !e.contains("matrix") {
                    self.error(format!("{what}: cannot be read: {e}"));
                }
            }
            Ok(d) => self.accessor_values(a, &d, comps, &what),
        }
    }

    /// The accessor's elements lie, aligned, inside its buffer view.
    fn accessor_extent(&mut self, a: &json::Accessor, what: &str, vi: usize, csize: usize, elem: usize) {
        let root = self.root;
        let Some(v) = root.buffer_views.get(vi) else {
            self.error(format!("{what}.bufferView {vi} does not exist"));
            return;
        };
        if a.byte_offset % csize as u64 != 0 {
            self.error(format!("{what}.byteOffset {} is not a multiple of the component size {csize}", a.byte_offset));
        }
        if (v.byte_offset + a.byte_offset) % csize as u64 != 0 {
            self.error(format!("{what}: data starts at buffer byte {}, not aligned to {csize}", v.byte_offset + a.byte_offset));
        }
        let stride = v.byte_stride.unwrap_or(elem as u64);
        if stride < elem as u64 {
            self.error(format!("{what}: bufferView {vi} stride {stride} is smaller than an element ({elem} bytes)"));
        }
        let end = (a.count - 1).saturating_mul(stride).saturating_add(elem as u64).saturating_add(a.byte_offset);
        if end > v.byte_length {
            self.error(format!("{what}: {} elements end at byte {end} of bufferView {vi}, which has {} bytes", a.count, v.byte_length));
        }
    }

    /// A sparse accessor's count and buffer views.
    fn accessor_sparse(&mut self, a: &json::Accessor, sp: &json::Sparse, what: &str) {
        let root = self.root;
        if sp.count == 0 || sp.count > a.count {
            self.error(format!("{what}.sparse.count {} must be in 1..={}", sp.count, a.count));
        }
        for (k, vi) in [("indices", sp.indices.buffer_view), ("values", sp.values.buffer_view)] {
            match root.buffer_views.get(vi) {
                None => self.error(format!("{what}.sparse.{k}.bufferView {vi} does not exist")),
                Some(v) => {
                    if v.byte_stride.is_some() || v.target.is_some() {
                        self.error(format!("{what}.sparse.{k}: bufferView {vi} must have neither byteStride nor target"));
                    }
                }
            }
        }
    }

    /// The decoded values are finite and match the accessor's min and max
    /// (to f32 precision); stops at the first value that is not finite.
    fn accessor_values(&mut self, a: &json::Accessor, d: &json::AccessorData, comps: usize, what: &str) {
        let f32_tol = |x: f64| 1e-6 * x.abs().max(1e-3);
        for k in 0..comps {
            let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
            for e in 0..d.count() {
                let v = d.values[e * comps + k];
                if !v.is_finite() {
                    self.error(format!("{what}: element {e} component {k} is not finite"));
                    return;
                }
                lo = lo.min(v);
                hi = hi.max(v);
            }
            if let Some(m) = a.min.as_ref().and_then(|m| m.get(k)) {
                if lo < m - f32_tol(*m) {
                    self.error(format!("{what}: component {k} has value {lo} below min {m} (min must be the smallest value)"));
                } else if lo > m + f32_tol(*m) {
                    self.error(format!("{what}: min[{k}] = {m} but the smallest value is {lo}"));
                }
            }
            if let Some(m) = a.max.as_ref().and_then(|m| m.get(k)) {
                if hi > m + f32_tol(*m) {
                    self.error(format!("{what}: component {k} has value {hi} above max {m} (max must be the largest value)"));
                } else if hi < m - f32_tol(*m) {
                    self.error(format!("{what}: max[{k}] = {m} but the largest value is {hi}"));
                }
            }
        }
    }

    /// Checks an accessor used as a vertex attribute or as indices.
    fn attribute(&mut self, what: &str, index: usize, types: &[&str], components: &[u32], usage: Use) -> Option<u64> {
        let root = self.root;
        let Some(a) = root.accessors.get(index) else {
            self.error(format!("{what}: accessor {index} does not exist"));
            return None;
        };
        if !types.contains(&a.type_.as_str()) {
            self.error(format!("{what}: accessor {index} has type {}, must be {}", a.type_, types.join(" or ")));
        }
        if !components.contains(&a.component_type) {
            self.error(format!(
                "{what}: accessor {index} has componentType {}, must be one of {}",
                json::component_name(a.component_type),
                components.iter().map(|&c| json::component_name(c)).collect::<Vec<_>>().join(", ")
            ));
        }
        if let Some(v) = a.buffer_view.and_then(|vi| root.buffer_views.get(vi)) {
            let vi = a.buffer_view.unwrap_or(0);
            if usage == Use::Vertex {
                if a.byte_offset % 4 != 0 || v.byte_offset % 4 != 0 || v.byte_stride.is_some_and(|s| s % 4 != 0) {
                    self.error(format!("{what}: accessor {index} elements are not aligned to 4 bytes"));
                }
                if v.target.is_some_and(|t| t != 34962) {
                    self.error(format!("{what}: bufferView {vi} target {} is not ARRAY_BUFFER", v.target.unwrap_or(0)));
                }
            } else {
                if v.byte_stride.is_some() {
                    self.error(format!("{what}: bufferView {vi} of indices must not have byteStride"));
                }
                if v.target.is_some_and(|t| t != 34963) {
                    self.error(format!("{what}: bufferView {vi} target {} is not ELEMENT_ARRAY_BUFFER", v.target.unwrap_or(0)));
                }
            }
        }
        Some(a.count)
    }

    /// Whether the file uses KHR_mesh_quantization (integer vertex attributes).
    fn quantized(&self) -> bool {
        self.root.extensions_used.iter().chain(&self.root.extensions_required).any(|e| e == "KHR_mesh_quantization")
    }

    fn meshes(&mut self) {
        let root = self.root;
        self.r.meshes = root.meshes.len();
        for (mi, mesh) in root.meshes.iter().enumerate() {
            let n_targets = self.mesh_header(mi, mesh);
            for (pi, p) in mesh.primitives.iter().enumerate() {
                self.r.primitives += 1;
                self.primitive(&format!("meshes[{mi}].primitives[{pi}]"), p, n_targets);
            }
        }
    }

    /// A mesh's primitives, weights and target names; its morph target count (primitive 0's).
    fn mesh_header(&mut self, mi: usize, mesh: &json::Mesh) -> usize {
        if mesh.primitives.is_empty() {
            self.error(format!("meshes[{mi}] has no primitives"));
        }
        let n_targets = mesh.primitives.first().map_or(0, |p| p.targets.len());
        if mi == 0 {
            self.r.targets = n_targets;
        }
        if let Some(w) = &mesh.weights {
            if w.len() != n_targets {
                self.error(format!("meshes[{mi}].weights has {} values for {n_targets} morph targets", w.len()));
            }
        }
        match self.value["meshes"][mi].get("extras").and_then(|e| e.get("targetNames")) {
            None if n_targets > 0 => self.warn(format!("meshes[{mi}] has {n_targets} morph targets but no extras.targetNames")),
            None => {}
            Some(Value::Array(names)) => {
                if names.len() != n_targets {
                    self.error(format!("meshes[{mi}].extras.targetNames has {} names for {n_targets} targets", names.len()));
                }
                if names.iter().any(|n| !n.is_string()) {
                    self.error(format!("meshes[{mi}].extras.targetNames holds something other than strings"));
                }
            }
            Some(_) => self.error(format!("meshes[{mi}].extras.targetNames is not an array")),
        }
        n_targets
    }

    /// One primitive: mode, material, target count, then its accessors.
    fn primitive(&mut self, what: &str, p: &json::Primitive, n_targets: usize) {
        let root = self.root;
        let mode = p.mode.unwrap_or(4);
        if mode > 6 {
            self.error(format!("{what}.mode {mode} is not valid"));
        }
        if let Some(m) = p.material {
            if m >= root.materials.len() {
                self.error(format!("{what}.material {m} does not exist"));
            }
        }
        if p.targets.len() != n_targets {
            self.error(format!("{what} has {} morph targets, primitive 0 has {n_targets}", p.targets.len()));
        }
        let Some(&pos) = p.attributes.get("POSITION") else {
            // Legal: such a primitive is not drawn (the importer skips it).
            self.warn(format!("{what} has no POSITION and is skipped"));
            return;
        };
        let q = self.quantized();
        let position_types: &[u32] = if q { &[5126, 5120, 5121, 5122, 5123] } else { &[5126] };
        let Some(count) = self.attribute(&format!("{what}.POSITION"), pos, &["VEC3"], position_types, Use::Vertex) else {
            return;
        };
        self.r.vertices += count as usize;
        let a = &root.accessors[pos];
        if a.min.is_none() || a.max.is_none() {
            self.error(format!("{what}.POSITION: accessor {pos} must have min and max"));
        }
        for (name, &ai) in &p.attributes {
            self.vertex_attribute(what, name, ai, count);
        }
        match p.indices {
            Some(ii) => self.indices(what, ii, mode, count),
            // The validator warns (MESH_PRIMITIVE_INCOMPATIBLE_MODE); the importer refuses it.
            None if mode == 4 && count % 3 != 0 => self.warn(format!("{what}: {count} vertices without indices is not a multiple of 3")),
            None => {}
        }
        for (ti, t) in p.targets.iter().enumerate() {
            for (name, &ai) in t {
                let w = format!("{what}.targets[{ti}].{name}");
                if !p.attributes.contains_key(name) {
                    self.error(format!("{w}: a morph {name} without a base {name} attribute"));
                }
                self.target_attribute(&w, name, ai, count);
            }
        }
    }

    /// A vertex attribute other than POSITION: its types by semantic, its count, normalised integers.
    fn vertex_attribute(&mut self, what: &str, name: &str, ai: usize, count: u64) {
        let root = self.root;
        let w = format!("{what}.{name}");
        // KHR_mesh_quantization adds normalised (byte, short) normals and tangents, and (byte, short) UVs.
        let q = self.quantized();
        let dirs: &[u32] = if q { &[5126, 5120, 5122] } else { &[5126] };
        let uvs: &[u32] = if q { &[5126, 5120, 5121, 5122, 5123] } else { &[5126, 5121, 5123] };
        let c = match name {
            "POSITION" => return,
            "NORMAL" => self.attribute(&w, ai, &["VEC3"], dirs, Use::Vertex),
            "TANGENT" => self.attribute(&w, ai, &["VEC4"], dirs, Use::Vertex),
            n if n.starts_with("TEXCOORD_") => self.attribute(&w, ai, &["VEC2"], uvs, Use::Vertex),
            n if n.starts_with("COLOR_") => self.attribute(&w, ai, &["VEC3", "VEC4"], &[5126, 5121, 5123], Use::Vertex),
            n if n.starts_with("JOINTS_") => self.attribute(&w, ai, &["VEC4"], &[5121, 5123], Use::Vertex),
            n if n.starts_with("WEIGHTS_") => self.attribute(&w, ai, &["VEC4"], &[5126, 5121, 5123], Use::Vertex),
            n if n.starts_with('_') => self.attribute(&w, ai, &["SCALAR", "VEC2", "VEC3", "VEC4"], &[5120, 5121, 5122, 5123, 5125, 5126], Use::Vertex),
            _ => {
                self.error(format!("{w}: unknown attribute semantic (application ones start with `_`)"));
                None
            }
        };
        if let Some(c) = c {
            if c != count {
                self.error(format!("{w} has {c} elements, POSITION has {count}"));
            }
            let acc = &root.accessors[ai];
            let unnormalized_ok = q && name.starts_with("TEXCOORD_");
            if matches!(acc.component_type, 5121 | 5123) && !acc.normalized && !unnormalized_ok && (name.starts_with("TEXCOORD_") || name.starts_with("COLOR_")) {
                self.error(format!("{w}: integer {} must be normalized", name));
            }
        }
    }

    /// The indices: a multiple of 3 for triangles, each below the vertex count, no restart value.
    fn indices(&mut self, what: &str, ii: usize, mode: u32, count: u64) {
        let Some(c) = self.attribute(&format!("{what}.indices"), ii, &["SCALAR"], &[5121, 5123, 5125], Use::Index) else { return };
        if mode == 4 && c % 3 != 0 {
            self.warn(format!("{what}.indices: {c} is not a multiple of 3 for triangles"));
        }
        let ct = self.root.accessors[ii].component_type;
        if let Some(Ok(d)) = self.decode(ii, &format!("{what}.indices")) {
            let restart = match ct {
                5121 => 255.0,
                5123 => 65535.0,
                _ => 4294967295.0,
            };
            if let Some(k) = d.values.iter().position(|&v| v >= count as f64) {
                self.error(format!("{what}.indices[{k}] = {} is not below the vertex count {count}", d.values[k]));
            }
            if d.values.contains(&restart) {
                self.error(format!("{what}.indices holds the primitive-restart value {restart}"));
            }
        }
    }

    /// A morph target attribute (`w` names it): types, count, and min/max on POSITION.
    fn target_attribute(&mut self, w: &str, name: &str, ai: usize, count: u64) {
        let root = self.root;
        let types: &[&str] = if name == "TANGENT" { &["VEC3"] } else { &["VEC3", "VEC2", "VEC4"] };
        if let Some(c) = self.attribute(w, ai, types, &[5126, 5120, 5122], Use::Vertex) {
            if c != count {
                self.error(format!("{w} has {c} elements, POSITION has {count}"));
            }
        }
        if name == "POSITION" {
            let a = &root.accessors[ai.min(root.accessors.len().saturating_sub(1))];
            if ai < root.accessors.len() && (a.min.is_none() || a.max.is_none()) {
                self.error(format!("{w}: accessor {ai} must have min and max"));
            }
        }
    }

    fn nodes(&mut self) {
        let root = self.root;
        let n = root.nodes.len();
        let mut parent: Vec<Option<usize>> = vec![None; n];
        for (i, node) in root.nodes.iter().enumerate() {
            if let Some(m) = node.mesh {
                if m >= root.meshes.len() {
                    self.error(format!("nodes[{i}].mesh {m} does not exist"));
                }
            }
            if let (Some(w), Some(mesh)) = (&node.weights, node.mesh.and_then(|m| root.meshes.get(m))) {
                let targets = mesh.primitives.first().map_or(0, |p| p.targets.len());
                if w.len() != targets {
                    self.error(format!("nodes[{i}]: node weights has {} values for the {targets} morph targets of its mesh", w.len()));
                }
            }
            if node.matrix.is_some() && (node.translation.is_some() || node.rotation.is_some() || node.scale.is_some()) {
                self.error(format!("nodes[{i}] has both matrix and TRS"));
            }
            for &c in &node.children {
                if c >= n {
                    self.error(format!("nodes[{i}].children: node {c} does not exist"));
                } else if c == i {
                    self.error(format!("nodes[{i}] is its own child"));
                } else if let Some(p) = parent[c] {
                    self.error(format!("node {c} has two parents ({p} and {i})"));
                } else {
                    parent[c] = Some(i);
                }
            }
        }
        // Every node whose chain of parents runs into a cycle is reported.
        // Each node's verdict is kept, so the walk is linear in the nodes.
        const UNKNOWN: u8 = 0;
        const ON_PATH: u8 = 1;
        const REACHES_ROOT: u8 = 2;
        const REACHES_CYCLE: u8 = 3;
        let mut state = vec![UNKNOWN; n];
        let mut path = Vec::new();
        for start in 0..n {
            let mut at = start;
            let verdict = loop {
                match state[at] {
                    REACHES_ROOT => break REACHES_ROOT,
                    ON_PATH | REACHES_CYCLE => break REACHES_CYCLE,
                    _ => {}
                }
                state[at] = ON_PATH;
                path.push(at);
                match parent[at] {
                    Some(p) => at = p,
                    None => break REACHES_ROOT,
                }
            };
            for k in path.drain(..) {
                state[k] = verdict;
            }
            if verdict == REACHES_CYCLE {
                self.error(format!("node {start} is in a cycle of children"));
            }
        }
        if let Some(s) = root.scene {
            if s >= root.scenes.len() {
                self.error(format!("scene {s} does not exist"));
            }
        }
        for (si, s) in root.scenes.iter().enumerate() {
            for &ni in &s.nodes {
                if ni >= n {
                    self.error(format!("scenes[{si}].nodes: node {ni} does not exist"));
                } else if parent[ni].is_some() {
                    self.error(format!("scenes[{si}].nodes: node {ni} is not a root node"));
                }
            }
        }
    }
}
