//! The subset of the glTF 2.0 JSON schema that talkface reads, as lenient
//! serde structs, the GLB container, and bounds-checked accessor decoding
//! shared by the importer and [`crate::mesh::io::gltf_check`].

use std::collections::BTreeMap;

use serde::Deserialize;
use serde_json::Value;

#[derive(Debug, Default, Deserialize)]
#[serde(rename_all = "camelCase")]
pub(crate) struct Root {
    pub asset: Option<Asset>,
    pub scene: Option<usize>,
    #[serde(default)]
    pub scenes: Vec<Scene>,
    #[serde(default)]
    pub nodes: Vec<Node>,
    #[serde(default)]
    pub meshes: Vec<Mesh>,
    #[serde(default)]
    pub materials: Vec<Material>,
    #[serde(default)]
    pub accessors: Vec<Accessor>,
    #[serde(default)]
    pub buffer_views: Vec<BufferView>,
    #[serde(default)]
    pub buffers: Vec<Buffer>,
    #[serde(default)]
    pub extensions_required: Vec<String>,
    #[serde(default)]
    pub images: Vec<Image>,
    #[serde(default)]
    pub extensions_used: Vec<String>,
}

#[derive(Debug, Default, Deserialize)]
pub(crate) struct Image {
    pub uri: Option<String>,
}

#[derive(Debug, Default, Deserialize)]
pub(crate) struct Asset {
    #[serde(default)]
    pub version: String,
}

#[derive(Debug, Default, Deserialize)]
pub(crate) struct Scene {
    #[serde(default)]
    pub nodes: Vec<usize>,
}

#[derive(Debug, Default, Deserialize)]
pub(crate) struct Node {
    pub mesh: Option<usize>,
    #[serde(default)]
    pub children: Vec<usize>,
    pub matrix: Option<[f64; 16]>,
    pub translation: Option<[f64; 3]>,
    pub rotation: Option<[f64; 4]>,
    pub scale: Option<[f64; 3]>,
    pub weights: Option<Vec<f32>>,
}

#[derive(Debug, Default, Deserialize)]
pub(crate) struct Mesh {
    pub name: Option<String>,
    #[serde(default)]
    pub primitives: Vec<Primitive>,
    pub weights: Option<Vec<f32>>,
    pub extras: Option<Value>,
}

#[derive(Debug, Default, Deserialize)]
pub(crate) struct Primitive {
    #[serde(default)]
    pub attributes: BTreeMap<String, usize>,
    pub indices: Option<usize>,
    pub material: Option<usize>,
    pub mode: Option<u32>,
    #[serde(default)]
    pub targets: Vec<BTreeMap<String, usize>>,
    pub extras: Option<Value>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(rename_all = "camelCase")]
pub(crate) struct Material {
    pub name: Option<String>,
    pub pbr_metallic_roughness: Option<Pbr>,
    #[serde(default)]
    pub double_sided: bool,
}

#[derive(Debug, Default, Deserialize)]
#[serde(rename_all = "camelCase")]
pub(crate) struct Pbr {
    pub base_color_factor: Option<[f32; 4]>,
    pub metallic_factor: Option<f32>,
    pub roughness_factor: Option<f32>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(rename_all = "camelCase")]
pub(crate) struct Accessor {
    pub buffer_view: Option<usize>,
    #[serde(default)]
    pub byte_offset: u64,
    pub component_type: u32,
    pub count: u64,
    #[serde(rename = "type")]
    pub type_: String,
    #[serde(default)]
    pub normalized: bool,
    pub min: Option<Vec<f64>>,
    pub max: Option<Vec<f64>>,
    pub sparse: Option<Sparse>,
}

#[derive(Debug, Default, Deserialize)]
pub(crate) struct Sparse {
    pub count: u64,
    pub indices: SparseIndices,
    pub values: SparseValues,
}

#[derive(Debug, Default, Deserialize)]
#[serde(rename_all = "camelCase")]
pub(crate) struct SparseIndices {
    pub buffer_view: usize,
    #[serde(default)]
    pub byte_offset: u64,
    pub component_type: u32,
}

#[derive(Debug, Default, Deserialize)]
#[serde(rename_all = "camelCase")]
pub(crate) struct SparseValues {
    pub buffer_view: usize,
    #[serde(default)]
    pub byte_offset: u64,
}

#[derive(Debug, Default, Deserialize)]
#[serde(rename_all = "camelCase")]
pub(crate) struct BufferView {
    pub buffer: usize,
    #[serde(default)]
    pub byte_offset: u64,
    pub byte_length: u64,
    pub byte_stride: Option<u64>,
    pub target: Option<u32>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(rename_all = "camelCase")]
pub(crate) struct Buffer {
    pub byte_length: u64,
    pub uri: Option<String>,
}

/// Parses the glTF JSON into [`Root`]. JSON allows integers written as
/// `1.0` or `1e0`, which serde refuses for integer fields: when the strict
/// parse fails, integral numbers are rewritten as integers and the parse
/// retried (the first error is kept when that fails too).
pub(crate) fn parse_root(text: &str) -> Result<Root, serde_json::Error> {
    let first = match serde_json::from_str::<Root>(text) {
        Ok(root) => return Ok(root),
        Err(e) => e,
    };
    let Ok(mut value) = serde_json::from_str::<Value>(text) else { return Err(first) };
    integral_floats_as_integers(&mut value);
    serde_json::from_value(value).map_err(|_| first)
}

/// Rewrites every float that is an exact integer (within 2^53) as an integer.
fn integral_floats_as_integers(v: &mut Value) {
    match v {
        Value::Number(n) if n.is_f64() => {
            let x = n.as_f64().unwrap_or(f64::NAN);
            if x.fract() == 0.0 && x.abs() <= 9_007_199_254_740_992.0 {
                *v = if x >= 0.0 { Value::from(x as u64) } else { Value::from(x as i64) };
            }
        }
        Value::Array(a) => a.iter_mut().for_each(integral_floats_as_integers),
        Value::Object(o) => o.values_mut().for_each(integral_floats_as_integers),
        _ => {}
    }
}

pub(crate) const GLB_MAGIC: &[u8; 4] = b"glTF";
pub(crate) const CHUNK_JSON: u32 = 0x4E4F_534A;
pub(crate) const CHUNK_BIN: u32 = 0x004E_4942;

/// A parsed GLB container: the JSON chunk, the BIN chunk, and notes on
/// anything irregular that still allowed reading (for the checker).
pub(crate) struct Glb<'a> {
    pub json: &'a [u8],
    pub bin: Option<&'a [u8]>,
    pub notes: Vec<String>,
}

fn u32_at(b: &[u8], at: usize) -> Option<u32> {
    b.get(at..at + 4).map(|s| u32::from_le_bytes([s[0], s[1], s[2], s[3]]))
}

/// Splits a GLB file into its chunks (header and chunk bounds checked).
pub(crate) fn parse_glb(bytes: &[u8]) -> Result<Glb<'_>, String> {
    if bytes.len() < 20 || &bytes[..4] != GLB_MAGIC {
        return Err("not a GLB file (too short or no `glTF` magic)".into());
    }
    let version = u32_at(bytes, 4).unwrap_or(0);
    if version != 2 {
        return Err(format!("GLB version {version} is not supported (only 2)"));
    }
    let mut notes = Vec::new();
    let declared = u32_at(bytes, 8).unwrap_or(0) as usize;
    if declared > bytes.len() {
        return Err(format!("GLB header says {declared} bytes but the file has {}", bytes.len()));
    }
    if declared < 12 {
        return Err(format!("GLB header says {declared} bytes, less than the 12-byte header itself"));
    }
    if declared != bytes.len() {
        notes.push(format!("GLB header length {declared} differs from the file size {}", bytes.len()));
    }
    if declared % 4 != 0 {
        notes.push(format!("GLB length {declared} is not a multiple of 4"));
    }
    let body = &bytes[..declared];
    let mut at = 12usize;
    let mut json = None;
    let mut bin = None;
    let mut index = 0;
    while at + 8 <= body.len() {
        let len = u32_at(body, at).unwrap_or(0) as usize;
        let kind = u32_at(body, at + 4).unwrap_or(0);
        let start = at + 8;
        let end = start.checked_add(len).filter(|&e| e <= body.len()).ok_or_else(|| {
            format!("GLB chunk {index} at byte {at} claims {len} bytes, past the end of the file")
        })?;
        if len % 4 != 0 {
            notes.push(format!("GLB chunk {index} length {len} is not a multiple of 4"));
        }
        match (index, kind) {
            (0, CHUNK_JSON) => json = Some(&body[start..end]),
            (0, _) => return Err(format!("GLB chunk 0 has type 0x{kind:08x}, expected JSON")),
            (1, CHUNK_BIN) => bin = Some(&body[start..end]),
            (_, CHUNK_BIN) => notes.push(format!("GLB chunk {index}: a BIN chunk that is not chunk 1 is ignored")),
            (_, CHUNK_JSON) => return Err(format!("GLB chunk {index}: a second JSON chunk")),
            _ => notes.push(format!("GLB chunk {index}: unknown type 0x{kind:08x} ignored")),
        }
        at = end;
        index += 1;
    }
    if at != body.len() {
        notes.push(format!("{} stray bytes after the last GLB chunk", body.len() - at));
    }
    let json = json.ok_or("GLB file has no JSON chunk")?;
    Ok(Glb { json, bin, notes })
}

/// Bytes per component of a glTF component type.
pub(crate) fn component_size(component_type: u32) -> Option<usize> {
    match component_type {
        5120 | 5121 => Some(1),
        5122 | 5123 => Some(2),
        5125 | 5126 => Some(4),
        _ => None,
    }
}

pub(crate) fn component_name(component_type: u32) -> &'static str {
    match component_type {
        5120 => "BYTE",
        5121 => "UNSIGNED_BYTE",
        5122 => "SHORT",
        5123 => "UNSIGNED_SHORT",
        5125 => "UNSIGNED_INT",
        5126 => "FLOAT",
        _ => "unknown",
    }
}

/// Components per element of an accessor type.
pub(crate) fn type_components(type_: &str) -> Option<usize> {
    match type_ {
        "SCALAR" => Some(1),
        "VEC2" => Some(2),
        "VEC3" => Some(3),
        "VEC4" => Some(4),
        "MAT2" => Some(4),
        "MAT3" => Some(9),
        "MAT4" => Some(16),
        _ => None,
    }
}

/// Bytes of one element, with the column padding matrices of 1- and 2-byte
/// components need (glTF 2.0, 3.6.2.4).
pub(crate) fn element_size(type_: &str, component_type: u32) -> Option<usize> {
    let c = component_size(component_type)?;
    Some(match (type_, c) {
        ("MAT2", 1) => 8,
        ("MAT3", 1) => 12,
        ("MAT3", 2) => 24,
        _ => type_components(type_)? * c,
    })
}

fn read_component(bytes: &[u8], component_type: u32, normalized: bool) -> f64 {
    match component_type {
        5120 => {
            let v = bytes[0] as i8 as f64;
            if normalized { (v / 127.0).max(-1.0) } else { v }
        }
        5121 => {
            let v = bytes[0] as f64;
            if normalized { v / 255.0 } else { v }
        }
        5122 => {
            let v = i16::from_le_bytes([bytes[0], bytes[1]]) as f64;
            if normalized { (v / 32767.0).max(-1.0) } else { v }
        }
        5123 => {
            let v = u16::from_le_bytes([bytes[0], bytes[1]]) as f64;
            if normalized { v / 65535.0 } else { v }
        }
        5125 => u32::from_le_bytes([bytes[0], bytes[1], bytes[2], bytes[3]]) as f64,
        _ => f32::from_le_bytes([bytes[0], bytes[1], bytes[2], bytes[3]]) as f64,
    }
}

/// The bytes of buffer view `index`, with its stride.
pub(crate) fn view_bytes<'a>(root: &Root, buffers: &'a [Vec<u8>], index: usize) -> Result<(&'a [u8], Option<usize>), String> {
    let view = root.buffer_views.get(index).ok_or_else(|| format!("bufferView {index} does not exist"))?;
    let buffer = buffers
        .get(view.buffer)
        .ok_or_else(|| format!("bufferView {index}: buffer {} does not exist", view.buffer))?;
    let start = view.byte_offset as usize;
    let end = view
        .byte_offset
        .checked_add(view.byte_length)
        .filter(|&e| e <= buffer.len() as u64)
        .ok_or_else(|| {
            format!(
                "bufferView {index}: bytes {}..{} lie outside buffer {} ({} bytes)",
                view.byte_offset,
                view.byte_offset.saturating_add(view.byte_length),
                view.buffer,
                buffer.len()
            )
        })? as usize;
    let stride = match view.byte_stride {
        None => None,
        Some(s) if (4..=252).contains(&s) => Some(s as usize),
        Some(s) => return Err(format!("bufferView {index}: byteStride {s} is outside 4..=252")),
    };
    Ok((&buffer[start..end], stride))
}

/// Reads `count` elements of `elem` bytes from a view slice; the element's
/// components are decoded with `decode`. Bounds are checked first.
fn read_elements(
    view: &[u8],
    stride: Option<usize>,
    offset: u64,
    count: usize,
    elem_size: usize,
    what: &str,
    mut decode: impl FnMut(usize, &[u8]),
) -> Result<(), String> {
    let stride = stride.unwrap_or(elem_size);
    if stride < elem_size {
        return Err(format!("{what}: byteStride {stride} is smaller than an element ({elem_size} bytes)"));
    }
    if count == 0 {
        return Ok(());
    }
    let need = (count as u64 - 1)
        .checked_mul(stride as u64)
        .and_then(|v| v.checked_add(elem_size as u64))
        .and_then(|v| v.checked_add(offset));
    match need {
        Some(n) if n <= view.len() as u64 => {}
        _ => {
            return Err(format!(
                "{what}: {count} elements of {elem_size} bytes (stride {stride}) from byte {offset} need more than the {} bytes of its bufferView",
                view.len()
            ));
        }
    }
    let offset = offset as usize;
    for i in 0..count {
        let at = offset + i * stride;
        decode(i, &view[at..at + elem_size]);
    }
    Ok(())
}

/// Decoded accessor: `count` elements of `components` values each, row-major.
#[derive(Debug, Clone)]
pub(crate) struct AccessorData {
    pub components: usize,
    pub values: Vec<f64>,
}

impl AccessorData {
    pub fn count(&self) -> usize {
        self.values.len() / self.components.max(1)
    }
    pub fn element(&self, i: usize) -> &[f64] {
        &self.values[i * self.components..(i + 1) * self.components]
    }
}

/// Reads accessor `index` (sparse substitution applied, no bufferView =
/// zeros) as f64, checking every bound. `max_count` bounds the allocation.
pub(crate) fn read_accessor(root: &Root, buffers: &[Vec<u8>], index: usize, max_count: usize) -> Result<AccessorData, String> {
    read_accessor_as(root, buffers, index, max_count, true)
}

/// [`read_accessor`], with normalized integers mapped to [0, 1] / [-1, 1]
/// (`normalize`) or kept as the raw integers (what min and max describe).
pub(crate) fn read_accessor_as(root: &Root, buffers: &[Vec<u8>], index: usize, max_count: usize, normalize: bool) -> Result<AccessorData, String> {
    let what = format!("accessor {index}");
    let acc = root.accessors.get(index).ok_or_else(|| format!("{what} does not exist"))?;
    let csize = component_size(acc.component_type)
        .ok_or_else(|| format!("{what}: componentType {} is not a glTF component type", acc.component_type))?;
    let comps = type_components(&acc.type_).ok_or_else(|| format!("{what}: type `{}` is not a glTF accessor type", acc.type_))?;
    if acc.type_.starts_with("MAT") {
        return Err(format!("{what}: matrix accessors are not supported here"));
    }
    if acc.normalized && matches!(acc.component_type, 5125 | 5126) {
        return Err(format!("{what}: normalized {} is not allowed", component_name(acc.component_type)));
    }
    if acc.count == 0 {
        return Err(format!("{what}: count is 0"));
    }
    if acc.count > max_count as u64 {
        return Err(format!("{what}: count {} is over the limit of {max_count}", acc.count));
    }
    let count = acc.count as usize;
    let elem = comps * csize;
    let base = match acc.buffer_view {
        Some(v) => {
            let (bytes, stride) = view_bytes(root, buffers, v).map_err(|e| format!("{what}: {e}"))?;
            // Bound the element count by the view before allocating.
            let step = stride.unwrap_or(elem).max(1) as u64;
            if (acc.count - 1).saturating_mul(step) > bytes.len() as u64 {
                return Err(format!(
                    "{what}: {count} elements (stride {step}) do not fit in its bufferView of {} bytes",
                    bytes.len()
                ));
            }
            Some((bytes, stride))
        }
        None => None,
    };
    let mut values = vec![0f64; count * comps];
    if let Some((bytes, stride)) = base {
        if acc.byte_offset % csize as u64 != 0 {
            return Err(format!("{what}: byteOffset {} is not a multiple of the component size {csize}", acc.byte_offset));
        }
        read_elements(bytes, stride, acc.byte_offset, count, elem, &what, |i, e| {
            for k in 0..comps {
                values[i * comps + k] = read_component(&e[k * csize..], acc.component_type, acc.normalized && normalize);
            }
        })?;
    }
    if let Some(sp) = &acc.sparse {
        let what = format!("{what}.sparse");
        if sp.count == 0 || sp.count > acc.count {
            return Err(format!("{what}: count {} must be 1..={}", sp.count, acc.count));
        }
        let n = sp.count as usize;
        let isize = match sp.indices.component_type {
            5121 => 1,
            5123 => 2,
            5125 => 4,
            t => return Err(format!("{what}.indices: componentType {t} is not an unsigned integer type")),
        };
        let (ibytes, _) = view_bytes(root, buffers, sp.indices.buffer_view).map_err(|e| format!("{what}.indices: {e}"))?;
        let mut idx = vec![0usize; n];
        read_elements(ibytes, None, sp.indices.byte_offset, n, isize, &format!("{what}.indices"), |i, e| {
            idx[i] = read_component(e, sp.indices.component_type, false) as usize;
        })?;
        for w in 0..n {
            if idx[w] >= count {
                return Err(format!("{what}: index {} is out of range (count {count})", idx[w]));
            }
            if w > 0 && idx[w] <= idx[w - 1] {
                return Err(format!("{what}: indices are not strictly increasing ({} after {})", idx[w], idx[w - 1]));
            }
        }
        let (vbytes, _) = view_bytes(root, buffers, sp.values.buffer_view).map_err(|e| format!("{what}.values: {e}"))?;
        read_elements(vbytes, None, sp.values.byte_offset, n, elem, &format!("{what}.values"), |i, e| {
            let at = idx[i] * comps;
            for k in 0..comps {
                values[at + k] = read_component(&e[k * csize..], acc.component_type, acc.normalized && normalize);
            }
        })?;
    }
    Ok(AccessorData { components: comps, values })
}
