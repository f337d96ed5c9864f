//! GLB / glTF writing (see the module docs of [`crate::mesh::io::gltf`]).

use std::path::Path;

use serde_json::{Value, json};

use crate::mesh::{CpuMesh, MeshError};

/// Export settings.
#[derive(Debug, Clone, PartialEq)]
pub struct ExportOptions {
    /// `asset.generator`.
    pub generator: String,
    /// Store morph targets as sparse accessors when that is smaller (default true).
    pub sparse_targets: bool,
    /// Store vertex colours as normalized u8 (default true) instead of f32.
    pub colors_u8: bool,
    /// Write the targets' NORMAL deltas when the mesh has them (default true).
    pub target_normals: bool,
    /// Extra JSON put into `asset.extras` (e.g. how the file was made).
    pub asset_extras: Option<Value>,
}

impl Default for ExportOptions {
    fn default() -> Self {
        ExportOptions {
            generator: format!("talkface {}", env!("CARGO_PKG_VERSION")),
            sparse_targets: true,
            colors_u8: true,
            target_normals: true,
            asset_extras: None,
        }
    }
}

/// Accumulates the BIN chunk and the JSON arrays that describe it.
struct Builder {
    bin: Vec<u8>,
    views: Vec<Value>,
    accessors: Vec<Value>,
}

/// An f32 as the shortest JSON number that reads back as the same f32.
fn jf(x: f32) -> Value {
    let v: f64 = x.to_string().parse().unwrap_or(0.0);
    json!(v)
}

impl Builder {
    fn align(&mut self) {
        while self.bin.len() % 4 != 0 {
            self.bin.push(0);
        }
    }
    fn view(&mut self, bytes: &[u8], target: Option<u32>) -> usize {
        self.align();
        let mut v = json!({ "buffer": 0, "byteOffset": self.bin.len(), "byteLength": bytes.len() });
        if let Some(t) = target {
            v["target"] = json!(t);
        }
        self.bin.extend_from_slice(bytes);
        self.views.push(v);
        self.views.len() - 1
    }
    fn push_accessor(&mut self, a: Value) -> usize {
        self.accessors.push(a);
        self.accessors.len() - 1
    }
    fn vec3(&mut self, data: &[[f32; 3]], with_bounds: bool) -> usize {
        let bytes: Vec<u8> = data.iter().flatten().flat_map(|v| v.to_le_bytes()).collect();
        let view = self.view(&bytes, Some(34962));
        let mut a = json!({ "bufferView": view, "componentType": 5126, "count": data.len(), "type": "VEC3" });
        if with_bounds {
            let (min, max) = bounds3(data.iter().copied());
            a["min"] = Value::Array(min.iter().map(|&v| jf(v)).collect());
            a["max"] = Value::Array(max.iter().map(|&v| jf(v)).collect());
        }
        self.push_accessor(a)
    }
    /// Morph deltas: no bufferView when all zero, sparse when smaller, dense otherwise.
    fn deltas(&mut self, data: &[[f32; 3]], sparse_ok: bool, with_bounds: bool) -> usize {
        let n = data.len();
        let nonzero: Vec<usize> = (0..n).filter(|&i| data[i] != [0.0; 3]).collect();
        let index_size = if n <= 256 { 1 } else if n <= 65536 { 2 } else { 4 };
        let mut a = json!({ "componentType": 5126, "count": n, "type": "VEC3" });
        if with_bounds {
            let (min, max) = bounds3(data.iter().copied());
            a["min"] = Value::Array(min.iter().map(|&v| jf(v)).collect());
            a["max"] = Value::Array(max.iter().map(|&v| jf(v)).collect());
        }
        if nonzero.is_empty() {
            return self.push_accessor(a);
        }
        if sparse_ok && nonzero.len() * (index_size + 12) < n * 12 {
            let idx: Vec<u8> = match index_size {
                1 => nonzero.iter().map(|&i| i as u8).collect(),
                2 => nonzero.iter().flat_map(|&i| (i as u16).to_le_bytes()).collect(),
                _ => nonzero.iter().flat_map(|&i| (i as u32).to_le_bytes()).collect(),
            };
            let vals: Vec<u8> = nonzero.iter().flat_map(|&i| data[i]).flat_map(|v| v.to_le_bytes()).collect();
            let iv = self.view(&idx, None);
            let vv = self.view(&vals, None);
            let ct = match index_size {
                1 => 5121,
                2 => 5123,
                _ => 5125,
            };
            a["sparse"] = json!({
                "count": nonzero.len(),
                "indices": { "bufferView": iv, "componentType": ct },
                "values": { "bufferView": vv }
            });
            return self.push_accessor(a);
        }
        let bytes: Vec<u8> = data.iter().flatten().flat_map(|v| v.to_le_bytes()).collect();
        a["bufferView"] = json!(self.view(&bytes, Some(34962)));
        self.push_accessor(a)
    }
}

fn bounds3(it: impl Iterator<Item = [f32; 3]>) -> ([f32; 3], [f32; 3]) {
    let mut min = [f32::INFINITY; 3];
    let mut max = [f32::NEG_INFINITY; 3];
    for p in it {
        for k in 0..3 {
            min[k] = min[k].min(p[k]);
            max[k] = max[k].max(p[k]);
        }
    }
    (min, max)
}

/// The glTF JSON (buffer 0 without a `uri`) and the binary buffer of `mesh`.
/// The mesh must pass [`CpuMesh::validate`].
pub fn to_gltf_parts(mesh: &CpuMesh, opts: &ExportOptions) -> Result<(Value, Vec<u8>), MeshError> {
    mesh.validate()?;
    if mesh.primitives.is_empty() {
        return Err(MeshError::Invalid("mesh has no primitives to export".into()));
    }
    let mut b = Builder { bin: Vec::new(), views: Vec::new(), accessors: Vec::new() };
    let mut prims = Vec::new();
    let mut materials = Vec::new();
    for p in &mesh.primitives {
        let attrs = b.attributes(p, opts);
        let indices = b.indices(p);
        let targets: Vec<Value> = p.targets.iter().map(|t| b.target(t, opts)).collect();
        materials.push(material_json(p));
        let mut pj = json!({
            "attributes": Value::Object(attrs),
            "indices": indices,
            "material": materials.len() - 1,
            "mode": 4,
            "extras": { "name": p.name },
        });
        if !targets.is_empty() {
            pj["targets"] = Value::Array(targets);
        }
        prims.push(pj);
    }
    b.align();
    let mut mesh_json = json!({ "name": mesh.name, "primitives": prims });
    if !mesh.target_names.is_empty() {
        mesh_json["weights"] = Value::Array(mesh.default_weights.iter().map(|&w| jf(w)).collect());
        mesh_json["extras"] = json!({ "targetNames": mesh.target_names });
    }
    let mut asset = json!({ "version": "2.0", "generator": opts.generator });
    if let Some(e) = &opts.asset_extras {
        asset["extras"] = e.clone();
    }
    let root = json!({
        "asset": asset,
        "scene": 0,
        "scenes": [{ "nodes": [0] }],
        "nodes": [{ "name": mesh.name, "mesh": 0 }],
        "meshes": [mesh_json],
        "materials": materials,
        "accessors": b.accessors,
        "bufferViews": b.views,
        "buffers": [{ "byteLength": b.bin.len() }],
    });
    Ok((root, b.bin))
}

/// A primitive's material: PBR factors, named after the primitive when it has no name.
fn material_json(p: &crate::mesh::Primitive) -> Value {
    let m = &p.material;
    json!({
        "name": if m.name.is_empty() { p.name.clone() } else { m.name.clone() },
        "pbrMetallicRoughness": {
            "baseColorFactor": m.base_color.iter().map(|&v| jf(v)).collect::<Vec<_>>(),
            "metallicFactor": jf(m.metallic),
            "roughnessFactor": jf(m.roughness),
        },
        "doubleSided": m.double_sided,
    })
}

impl Builder {
    /// POSITION (with bounds), NORMAL, TEXCOORD_0 and COLOR_0 (floats, or
    /// normalised bytes with `colors_u8`), written in that order.
    fn attributes(&mut self, p: &crate::mesh::Primitive, opts: &ExportOptions) -> serde_json::Map<String, Value> {
        let n = p.positions_m.len();
        let mut attrs = serde_json::Map::new();
        attrs.insert("POSITION".into(), json!(self.vec3(&p.positions_m, true)));
        attrs.insert("NORMAL".into(), json!(self.vec3(&p.normals, false)));
        if let Some(uv) = &p.uvs {
            let bytes: Vec<u8> = uv.iter().flatten().flat_map(|v| v.to_le_bytes()).collect();
            let view = self.view(&bytes, Some(34962));
            let a = self.push_accessor(json!({ "bufferView": view, "componentType": 5126, "count": n, "type": "VEC2" }));
            attrs.insert("TEXCOORD_0".into(), json!(a));
        }
        if let Some(c) = &p.colors {
            let a = if opts.colors_u8 {
                let bytes: Vec<u8> = c.iter().flatten().map(|v| (v.clamp(0.0, 1.0) * 255.0 + 0.5).floor() as u8).collect();
                let view = self.view(&bytes, Some(34962));
                self.push_accessor(json!({ "bufferView": view, "componentType": 5121, "normalized": true, "count": n, "type": "VEC4" }))
            } else {
                let bytes: Vec<u8> = c.iter().flatten().flat_map(|v| v.to_le_bytes()).collect();
                let view = self.view(&bytes, Some(34962));
                self.push_accessor(json!({ "bufferView": view, "componentType": 5126, "count": n, "type": "VEC4" }))
            };
            attrs.insert("COLOR_0".into(), json!(a));
        }
        attrs
    }

    /// The index accessor: u16 when every vertex fits, else u32.
    fn indices(&mut self, p: &crate::mesh::Primitive) -> usize {
        let count = p.indices.len();
        if p.positions_m.len() <= 65535 {
            let bytes: Vec<u8> = p.indices.iter().flat_map(|&i| (i as u16).to_le_bytes()).collect();
            let view = self.view(&bytes, Some(34963));
            self.push_accessor(json!({ "bufferView": view, "componentType": 5123, "count": count, "type": "SCALAR" }))
        } else {
            let bytes: Vec<u8> = p.indices.iter().flat_map(|&i| i.to_le_bytes()).collect();
            let view = self.view(&bytes, Some(34963));
            self.push_accessor(json!({ "bufferView": view, "componentType": 5125, "count": count, "type": "SCALAR" }))
        }
    }

    /// One morph target: POSITION deltas, and NORMAL deltas when it has them and `target_normals`.
    fn target(&mut self, t: &crate::mesh::MorphTarget, opts: &ExportOptions) -> Value {
        let mut tj = serde_json::Map::new();
        tj.insert("POSITION".into(), json!(self.deltas(&t.position_deltas_m, opts.sparse_targets, true)));
        if let (Some(nd), true) = (&t.normal_deltas, opts.target_normals) {
            tj.insert("NORMAL".into(), json!(self.deltas(nd, opts.sparse_targets, false)));
        }
        Value::Object(tj)
    }
}

/// The mesh as GLB bytes (JSON chunk padded with spaces, BIN chunk with zeros).
pub fn to_glb(mesh: &CpuMesh, opts: &ExportOptions) -> Result<Vec<u8>, MeshError> {
    let (root, bin) = to_gltf_parts(mesh, opts)?;
    glb_from_parts(&root, &bin)
}

/// GLB bytes of a glTF JSON document and its binary buffer 0 (as
/// [`to_gltf_parts`] gives them, perhaps with more added to both).
pub fn glb_from_parts(root: &Value, bin: &[u8]) -> Result<Vec<u8>, MeshError> {
    let mut json_bytes = serde_json::to_vec(root).map_err(|e| MeshError::Invalid(format!("JSON: {e}")))?;
    while json_bytes.len() % 4 != 0 {
        json_bytes.push(b' ');
    }
    let total = 12 + 8 + json_bytes.len() + 8 + bin.len();
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(json_bytes.len() as u32).to_le_bytes());
    out.extend_from_slice(&super::json::CHUNK_JSON.to_le_bytes());
    out.extend_from_slice(&json_bytes);
    out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
    out.extend_from_slice(&super::json::CHUNK_BIN.to_le_bytes());
    out.extend_from_slice(bin);
    Ok(out)
}

/// Writes `mesh` as a GLB file, atomically.
pub fn write_glb(mesh: &CpuMesh, path: &Path, opts: &ExportOptions) -> Result<(), MeshError> {
    let bytes = to_glb(mesh, opts)?;
    crate::io::write_bytes_atomic(path, &bytes).map_err(|e| MeshError::io(path, e))
}

/// Writes `mesh` as a `.gltf` JSON file with its buffer in a `.bin` file
/// beside it (same stem), or, with `embed`, as a base64 `data:` URI.
pub fn write_gltf(mesh: &CpuMesh, path: &Path, opts: &ExportOptions, embed: bool) -> Result<(), MeshError> {
    let (mut root, bin) = to_gltf_parts(mesh, opts)?;
    if embed {
        root["buffers"][0]["uri"] =
            json!(format!("data:application/octet-stream;base64,{}", crate::mesh::io::base64::encode(&bin)));
    } else {
        let bin_path = super::bin_path_for(path);
        let name = bin_path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        root["buffers"][0]["uri"] = json!(name);
        crate::io::write_bytes_atomic(&bin_path, &bin).map_err(|e| MeshError::io(&bin_path, e))?;
    }
    let text = serde_json::to_string_pretty(&root).map_err(|e| MeshError::Invalid(format!("JSON: {e}")))?;
    crate::io::write_bytes_atomic(path, text.as_bytes()).map_err(|e| MeshError::io(path, e))
}
