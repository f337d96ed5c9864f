//! glTF 2.0 import into [`CpuMesh`] and export of a [`CpuMesh`] as GLB.
//!
//! **Import** reads `.glb` and `.gltf` (buffers from the GLB BIN chunk,
//! external files relative to the `.gltf`, or `data:` URIs) and flattens every
//! mesh primitive under the default scene (the first scene when none is
//! marked; every root node when there are no scenes; every mesh when there are
//! no nodes) into one [`CpuMesh`], with node transforms applied to positions,
//! normals and morph deltas (a mirroring transform flips the winding).
//! Attributes: POSITION (a primitive without it is skipped, as the spec
//! says), NORMAL (smooth normals are computed when
//! absent), TEXCOORD_0, COLOR_0 (RGB or RGBA, float or normalized integers);
//! indices are generated when absent; triangle strips and fans become
//! triangle lists; points and lines are an error. Sparse accessors and
//! accessors without a bufferView (all zeros) are supported. Morph target
//! names come from `mesh.extras.targetNames` (else `target0`, `target1`, ...);
//! targets of different meshes with the same name are merged. Materials give
//! the base colour factor, roughness, metallic and double-sidedness
//! (textures are ignored). A primitive is named by `extras.name`, else
//! `extras.part`, else its material's name, else `<mesh>_<index>`. Default
//! morph weights are the node's `weights`, else the mesh's. Only buffers that
//! a mesh accessor reads are loaded; an external URI (buffer or image) must
//! stay inside the glTF's folder, `..`, percent-encoding and symlinks
//! included ([`external_file`]). Integers written as `1.0` are accepted.
//!
//! **Export** ([`to_glb`], [`write_glb`], [`write_gltf`]) writes one mesh
//! with one node, one material per primitive, f32 positions (with min/max),
//! normals and UVs, u8-normalized colours, u16 or u32 indices, morph targets
//! as sparse accessors where smaller than dense ones (accessors without a
//! bufferView where a target moves nothing), `mesh.extras.targetNames` and
//! `mesh.weights`. The output passes [`crate::mesh::io::gltf_check`].

pub(crate) mod json;

mod anim;
mod export;

pub use anim::{WeightTrack, load_weight_animations};
pub use export::{ExportOptions, glb_from_parts, to_glb, to_gltf_parts, write_glb, write_gltf};

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde_json::Value;

use crate::mesh::{CpuMesh, Material, MeshError, MorphTarget, Primitive, normalize_or, smooth_normals};
use json::{AccessorData, Root};

/// Limits that keep a hostile or broken file from exhausting memory.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImportLimits {
    /// Largest `.glb` / `.gltf` / `.bin` file read (default 256 MiB).
    pub max_file_bytes: u64,
    /// Most vertices over all primitives (default 4,000,000).
    pub max_vertices: usize,
    /// Most triangles over all primitives (default 8,000,000).
    pub max_triangles: usize,
    /// Most morph targets of one mesh, and of the merged mesh (default 1,024).
    pub max_morph_targets: usize,
    /// Most morph-target deltas (vertices × targets, summed over all
    /// primitives of the merged mesh; default 8,000,000).
    pub max_morph_deltas: usize,
}

impl Default for ImportLimits {
    fn default() -> Self {
        ImportLimits {
            max_file_bytes: 256 << 20,
            max_vertices: 4_000_000,
            max_triangles: 8_000_000,
            max_morph_targets: 1024,
            max_morph_deltas: 8_000_000,
        }
    }
}

/// Most node visits while walking the scene: a node may be the child of
/// several others, so a small file can describe an exponential walk.
const MAX_NODE_VISITS: usize = 100_000;

/// Loads a `.glb` or `.gltf` file (told apart by the `glTF` magic) with the default limits.
pub fn load(path: &Path) -> Result<CpuMesh, MeshError> {
    load_with(path, &ImportLimits::default())
}

/// [`load`] with explicit limits.
pub fn load_with(path: &Path, limits: &ImportLimits) -> Result<CpuMesh, MeshError> {
    let bytes = read_limited(path, limits.max_file_bytes)?;
    let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
    from_bytes(&bytes, Some(&base), path, limits)
}

/// Reads a whole file, refusing one over `max_bytes`.
pub(crate) fn read_limited(path: &Path, max_bytes: u64) -> Result<Vec<u8>, MeshError> {
    let meta = std::fs::metadata(path).map_err(|e| MeshError::io(path, e))?;
    if meta.is_dir() {
        return Err(MeshError::Gltf { path: path.into(), msg: "is a folder, not a file".into() });
    }
    if meta.len() > max_bytes {
        return Err(MeshError::Gltf {
            path: path.into(),
            msg: format!("file is {} bytes, over the limit of {max_bytes}", meta.len()),
        });
    }
    std::fs::read(path).map_err(|e| MeshError::io(path, e))
}

/// Parses glTF or GLB bytes. External buffers are looked up relative to
/// `base_dir` (none: external buffers are an error); `path` names the file in errors.
pub fn from_bytes(bytes: &[u8], base_dir: Option<&Path>, path: &Path, limits: &ImportLimits) -> Result<CpuMesh, MeshError> {
    let err = |msg: String| MeshError::Gltf { path: path.to_path_buf(), msg };
    let (root, buffers, _) = parse_document(bytes, base_dir, path, limits.max_file_bytes, BufferUse::Meshes)?;
    let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    Importer { root: &root, buffers: &buffers, limits, vertices: 0, triangles: 0, deltas: 0 }.run(&stem).map_err(err)
}

/// Parses the container and JSON and loads the buffers `usage` names (shared
/// with the checker). For [`BufferUse::Meshes`] a buffer that cannot be
/// loaded is an error; for [`BufferUse::Accessors`] it stays empty and is
/// listed (index, message) so that the checker can go on with the rest.
pub(crate) fn parse_document(
    bytes: &[u8],
    base_dir: Option<&Path>,
    path: &Path,
    max_file_bytes: u64,
    usage: BufferUse,
) -> Result<(Root, Vec<Vec<u8>>, Vec<(usize, String)>), MeshError> {
    let err = |msg: String| MeshError::Gltf { path: path.to_path_buf(), msg };
    let (json_bytes, bin) = if bytes.starts_with(json::GLB_MAGIC) {
        let glb = json::parse_glb(bytes).map_err(err)?;
        (glb.json, glb.bin)
    } else {
        (bytes, None)
    };
    let json_bytes = json_bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(json_bytes);
    // glTF JSON is UTF-8; serde_json checks only the strings it keeps.
    let json_text = std::str::from_utf8(json_bytes)
        .map_err(|e| err(format!("invalid glTF JSON: {}", crate::io::not_utf8_message(json_bytes, &e))))?;
    let root: Root = json::parse_root(json_text).map_err(|e| err(format!("invalid glTF JSON: {e}")))?;
    match &root.asset {
        None => return Err(err("no `asset` object: not a glTF 2.0 file".into())),
        Some(a) if !a.version.starts_with("2.") => {
            return Err(err(format!("glTF version `{}` is not supported (only 2.x)", a.version)));
        }
        _ => {}
    }
    for ext in &root.extensions_required {
        if !matches!(ext.as_str(), "KHR_mesh_quantization" | "KHR_texture_transform" | "KHR_materials_unlit") {
            return Err(err(format!("the file requires extension {ext}, which talkface does not read")));
        }
    }
    for (i, im) in root.images.iter().enumerate() {
        if let (Some(uri), Some(base)) = (&im.uri, base_dir) {
            // Images are never read; a file path among them must still stay inside the folder.
            if !uri.starts_with("data:") && !uri.contains("://") {
                external_file(base, uri).map_err(|e| err(format!("image {i}: {e}")))?;
            }
        }
    }
    let (buffers, failed) = load_buffers(&root, bin, base_dir, path, max_file_bytes, usage)?;
    Ok((root, buffers, failed))
}

/// Which buffers [`parse_document`] loads: those the mesh primitives' accessors
/// read (the importer), or those any accessor reads (the checker). Other
/// buffers (images, unused ones, even `http://` ones) are not loaded and stay empty.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum BufferUse {
    Meshes,
    Accessors,
}

/// One flag per buffer: read by an accessor (of a mesh primitive, for [`BufferUse::Meshes`]).
fn used_buffers(root: &Root, usage: BufferUse) -> Vec<bool> {
    let accessors: Vec<usize> = match usage {
        BufferUse::Accessors => (0..root.accessors.len()).collect(),
        BufferUse::Meshes => {
            let prims = root.meshes.iter().flat_map(|m| &m.primitives);
            prims
                .flat_map(|p| p.attributes.values().chain(p.indices.as_ref()).chain(p.targets.iter().flat_map(|t| t.values())))
                .copied()
                .collect()
        }
    };
    let mut used = vec![false; root.buffers.len()];
    let mut mark = |view: usize| {
        if let Some(f) = root.buffer_views.get(view).and_then(|v| used.get_mut(v.buffer)) {
            *f = true;
        }
    };
    for a in accessors.iter().filter_map(|&a| root.accessors.get(a)) {
        a.buffer_view.into_iter().for_each(&mut mark);
        if let Some(sp) = &a.sparse {
            mark(sp.indices.buffer_view);
            mark(sp.values.buffer_view);
        }
    }
    used
}

type Buffers = (Vec<Vec<u8>>, Vec<(usize, String)>);

fn load_buffers(root: &Root, bin: Option<&[u8]>, base_dir: Option<&Path>, path: &Path, max_bytes: u64, usage: BufferUse) -> Result<Buffers, MeshError> {
    let used = used_buffers(root, usage);
    let mut out = Vec::with_capacity(root.buffers.len());
    let mut failed = Vec::new();
    for (i, b) in root.buffers.iter().enumerate() {
        let data = if used[i] { load_buffer(i, b, bin, base_dir, path, max_bytes) } else { Ok(Vec::new()) };
        match data {
            Ok(d) => out.push(d),
            Err(e) if usage == BufferUse::Accessors => {
                failed.push((i, e.to_string()));
                out.push(Vec::new());
            }
            Err(e) => return Err(e),
        }
    }
    Ok((out, failed))
}

fn load_buffer(i: usize, b: &json::Buffer, bin: Option<&[u8]>, base_dir: Option<&Path>, path: &Path, max_bytes: u64) -> Result<Vec<u8>, MeshError> {
    let err = |msg: String| MeshError::Gltf { path: path.to_path_buf(), msg };
    {
        let data = match &b.uri {
            None => {
                let bin = bin.ok_or_else(|| err(format!("buffer {i} has no uri and there is no GLB BIN chunk")))?;
                if i != 0 {
                    return Err(err(format!("buffer {i} has no uri; only buffer 0 may use the GLB BIN chunk")));
                }
                bin.to_vec()
            }
            Some(uri) if uri.starts_with("data:") => decode_data_uri(uri).map_err(|e| err(format!("buffer {i}: {e}")))?,
            Some(uri) => {
                let base = base_dir.ok_or_else(|| err(format!("buffer {i}: external uri `{uri}` but no folder to look in")))?;
                let file = external_file(base, uri).map_err(|e| err(format!("buffer {i}: {e}")))?;
                read_limited(&file, max_bytes).map_err(|e| match e {
                    MeshError::Io { error, .. } => err(format!("buffer {i}: cannot read `{}`: {error}", file.display())),
                    other => other,
                })?
            }
        };
        if (data.len() as u64) < b.byte_length {
            return Err(err(format!("buffer {i}: byteLength {} but only {} bytes of data", b.byte_length, data.len())));
        }
        Ok(data)
    }
}

/// The file an external (not `data:`) URI names under `base`, the glTF's
/// folder: percent-decoded, relative, and inside `base` both as written (no
/// `..` climbing above it) and once symlinks are resolved (when it exists).
pub(crate) fn external_file(base: &Path, uri: &str) -> Result<PathBuf, String> {
    use std::path::Component;
    let rel = percent_decode(uri);
    let drive = rel.as_bytes().get(1) == Some(&b':') && rel.as_bytes()[0].is_ascii_alphabetic();
    if rel.contains("://") || rel.starts_with('/') || rel.starts_with('\\') || drive {
        return Err(format!("uri `{uri}` is not a relative file path"));
    }
    let outside = || format!("uri `{uri}` resolves outside the glTF file's folder");
    let mut depth = 0i64;
    for c in Path::new(&rel).components() {
        match c {
            Component::ParentDir => depth -= 1,
            Component::Normal(_) => depth += 1,
            Component::CurDir => {}
            Component::RootDir | Component::Prefix(_) => return Err(outside()),
        }
        if depth < 0 {
            return Err(outside());
        }
    }
    let file = base.join(&rel);
    if let (Ok(real), Ok(real_base)) = (file.canonicalize(), base.canonicalize()) {
        if !real.starts_with(&real_base) {
            return Err(outside());
        }
    }
    Ok(file)
}

/// Decodes a `data:[<mime>][;base64],<payload>` URI.
fn decode_data_uri(uri: &str) -> Result<Vec<u8>, String> {
    let rest = &uri[5..];
    let comma = rest.find(',').ok_or("data: URI without a comma")?;
    let (head, payload) = (&rest[..comma], &rest[comma + 1..]);
    if head.ends_with(";base64") {
        crate::mesh::io::base64::decode(payload)
    } else {
        Ok(percent_decode(payload).into_bytes())
    }
}

fn percent_decode(s: &str) -> String {
    let b = s.as_bytes();
    let hex = |c: u8| (c as char).to_digit(16).map(|d| d as u8);
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' && i + 2 < b.len() {
            if let (Some(h), Some(l)) = (hex(b[i + 1]), hex(b[i + 2])) {
                out.push(h * 16 + l);
                i += 3;
                continue;
            }
        }
        out.push(b[i]);
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// Column-major 4x4 affine transform in f64.
type Mat4 = [f64; 16];

const IDENTITY: Mat4 = [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0];

fn mat_mul(a: &Mat4, b: &Mat4) -> Mat4 {
    let mut m = [0.0; 16];
    for c in 0..4 {
        for r in 0..4 {
            m[c * 4 + r] = (0..4).map(|k| a[k * 4 + r] * b[c * 4 + k]).sum();
        }
    }
    m
}

fn node_matrix(n: &json::Node) -> Mat4 {
    if let Some(m) = n.matrix {
        return m;
    }
    let t = n.translation.unwrap_or([0.0; 3]);
    let [x, y, z, w] = n.rotation.unwrap_or([0.0, 0.0, 0.0, 1.0]);
    let len = (x * x + y * y + z * z + w * w).sqrt();
    let (x, y, z, w) = if len > 0.0 { (x / len, y / len, z / len, w / len) } else { (0.0, 0.0, 0.0, 1.0) };
    let s = n.scale.unwrap_or([1.0; 3]);
    // Columns of R * S.
    let r = [
        [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + z * w), 2.0 * (x * z - y * w)],
        [2.0 * (x * y - z * w), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z + x * w)],
        [2.0 * (x * z + y * w), 2.0 * (y * z - x * w), 1.0 - 2.0 * (x * x + y * y)],
    ];
    let mut m = IDENTITY;
    for c in 0..3 {
        for k in 0..3 {
            m[c * 4 + k] = r[c][k] * s[c];
        }
    }
    m[12] = t[0];
    m[13] = t[1];
    m[14] = t[2];
    m
}

/// A mesh placed in the scene by a node.
struct Instance {
    mesh: usize,
    world: Mat4,
    /// The node's morph weights, which override the mesh's.
    weights: Option<Vec<f32>>,
}

struct Importer<'a> {
    root: &'a Root,
    buffers: &'a [Vec<u8>],
    limits: &'a ImportLimits,
    vertices: usize,
    triangles: usize,
    /// Morph-target deltas read so far (vertices × targets).
    deltas: usize,
}

impl Importer<'_> {
    fn run(mut self, stem: &str) -> Result<CpuMesh, String> {
        let mut instances = self.instances()?;
        if instances.is_empty() && self.root.scenes.is_empty() {
            // Nodes without a mesh and no scene: the meshes are not placed, so take them as they are.
            instances = (0..self.root.meshes.len()).map(|mesh| Instance { mesh, world: IDENTITY, weights: None }).collect();
        }
        if instances.is_empty() {
            return Err("the scene holds no mesh".into());
        }
        let mut out = CpuMesh { name: String::new(), ..Default::default() };
        let max_targets = self.limits.max_morph_targets;
        // Target names per mesh, merged by name in order of appearance.
        let mut per_prim_targets: Vec<(usize, Vec<String>)> = Vec::new();
        let mut merged_names: std::collections::HashSet<String> = std::collections::HashSet::new();
        for inst in &instances {
            let mesh = &self.root.meshes[inst.mesh];
            let mesh_label = mesh.name.clone().unwrap_or_else(|| format!("mesh{}", inst.mesh));
            if out.name.is_empty() {
                out.name = mesh.name.clone().unwrap_or_else(|| stem.to_string());
            }
            let n_targets = mesh.primitives.first().map_or(0, |p| p.targets.len());
            if let Some((pi, p)) = mesh.primitives.iter().enumerate().find(|(_, p)| p.targets.len() != n_targets) {
                return Err(format!(
                    "mesh {} primitive {pi}: {} morph targets, primitive 0 has {n_targets}",
                    inst.mesh,
                    p.targets.len()
                ));
            }
            if n_targets > max_targets {
                return Err(format!("mesh {}: {n_targets} morph targets, over the limit of {max_targets}", inst.mesh));
            }
            let names = target_names(mesh, n_targets);
            for (ti, name) in names.iter().enumerate() {
                if merged_names.insert(name.clone()) {
                    if out.target_names.len() == max_targets {
                        return Err(format!("more than {max_targets} morph targets in all (merged by name over the meshes)"));
                    }
                    out.target_names.push(name.clone());
                    let weights = inst.weights.as_ref().filter(|w| w.len() == n_targets).or(mesh.weights.as_ref());
                    let w = weights.filter(|w| w.len() == n_targets).map_or(0.0, |w| w[ti]);
                    out.default_weights.push(if w.is_finite() { w } else { 0.0 });
                }
            }
            for (pi, p) in mesh.primitives.iter().enumerate() {
                // A primitive without POSITION is not drawn (glTF 2.0, 3.7.2.1).
                if !p.attributes.contains_key("POSITION") {
                    continue;
                }
                let label = format!("mesh {} ({mesh_label}) primitive {pi}", inst.mesh);
                let prim = self.primitive(p, &inst.world, &label).map_err(|e| format!("{label}: {e}"))?;
                let mut prim = prim;
                prim.name = primitive_name(p, self.root, &mesh_label, pi);
                per_prim_targets.push((out.primitives.len(), names.clone()));
                out.primitives.push(prim);
            }
        }
        if out.primitives.is_empty() {
            return Err("no mesh primitive in the scene has a POSITION attribute".into());
        }
        // Align every primitive's targets with the merged names (a primitive
        // gets zero deltas for the names its mesh lacks).
        let aligned: usize = out.primitives.iter().map(|p| p.positions_m.len().saturating_mul(out.target_names.len())).sum();
        if aligned > self.limits.max_morph_deltas {
            return Err(format!(
                "{} morph targets over {} vertices make {aligned} deltas, over the limit of {}",
                out.target_names.len(),
                out.primitives.iter().map(|p| p.positions_m.len()).sum::<usize>(),
                self.limits.max_morph_deltas
            ));
        }
        for (pi, names) in per_prim_targets {
            let prim = &mut out.primitives[pi];
            let n = prim.positions_m.len();
            let mut own: BTreeMap<&str, MorphTarget> = BTreeMap::new();
            for (name, t) in names.iter().zip(std::mem::take(&mut prim.targets)) {
                own.insert(name, t);
            }
            prim.targets = out.target_names.iter().map(|name| own.remove(name.as_str()).unwrap_or_else(|| MorphTarget::zeros(n))).collect();
        }
        out.validate().map_err(|e| e.to_string())?;
        Ok(out)
    }

    fn instances(&self) -> Result<Vec<Instance>, String> {
        let root = self.root;
        let roots: Vec<usize> = if !root.scenes.is_empty() {
            let s = root.scene.unwrap_or(0);
            root.scenes.get(s).ok_or_else(|| format!("scene {s} does not exist ({} scenes)", root.scenes.len()))?.nodes.clone()
        } else if !root.nodes.is_empty() {
            let mut is_child = vec![false; root.nodes.len()];
            for n in &root.nodes {
                for &c in &n.children {
                    if let Some(f) = is_child.get_mut(c) {
                        *f = true;
                    }
                }
            }
            (0..root.nodes.len()).filter(|&i| !is_child[i]).collect()
        } else {
            return (0..root.meshes.len()).map(|mesh| Ok(Instance { mesh, world: IDENTITY, weights: None })).collect();
        };
        let mut out = Vec::new();
        // Every node pushed counts (pushes, not pops, so that the stack is bounded too).
        let too_many = || format!("the scene walk visits more than {MAX_NODE_VISITS} nodes (nodes that are children of several others)");
        if roots.len() > MAX_NODE_VISITS {
            return Err(too_many());
        }
        let mut visits = roots.len();
        let mut stack: Vec<(usize, Mat4, usize)> = roots.iter().rev().map(|&n| (n, IDENTITY, 0)).collect();
        while let Some((ni, parent, depth)) = stack.pop() {
            let node = root.nodes.get(ni).ok_or_else(|| format!("node {ni} does not exist ({} nodes)", root.nodes.len()))?;
            if depth > root.nodes.len() {
                return Err(format!("node {ni}: the node hierarchy has a cycle"));
            }
            if out.len() > 10_000 {
                return Err("more than 10000 mesh instances in the scene".into());
            }
            let world = mat_mul(&parent, &node_matrix(node));
            if world.iter().any(|v| !v.is_finite()) {
                return Err(format!("node {ni}: transform is not finite"));
            }
            if let Some(m) = node.mesh {
                if m >= root.meshes.len() {
                    return Err(format!("node {ni}: mesh {m} does not exist ({} meshes)", root.meshes.len()));
                }
                out.push(Instance { mesh: m, world, weights: node.weights.clone() });
            }
            visits += node.children.len();
            if visits > MAX_NODE_VISITS {
                return Err(too_many());
            }
            for &c in node.children.iter().rev() {
                stack.push((c, world, depth + 1));
            }
        }
        Ok(out)
    }

    fn accessor(&self, index: usize, what: &str, types: &[&str]) -> Result<AccessorData, String> {
        let acc = self.root.accessors.get(index).ok_or_else(|| format!("{what}: accessor {index} does not exist"))?;
        if !types.contains(&acc.type_.as_str()) {
            return Err(format!("{what}: accessor {index} has type {}, expected {}", acc.type_, types.join(" or ")));
        }
        let max = if what == "indices" { self.limits.max_triangles.saturating_mul(3) } else { self.limits.max_vertices };
        json::read_accessor(self.root, self.buffers, index, max).map_err(|e| format!("{what}: {e}"))
    }

    fn primitive(&mut self, p: &json::Primitive, world: &Mat4, _label: &str) -> Result<Primitive, String> {
        let mode = p.mode.unwrap_or(4);
        check_mode(mode)?;
        let pos_index = *p.attributes.get("POSITION").ok_or("no POSITION attribute")?;
        let pos = self.accessor(pos_index, "POSITION", &["VEC3"])?;
        let n = pos.count();
        self.vertices += n;
        if self.vertices > self.limits.max_vertices {
            return Err(format!("more than {} vertices in all", self.limits.max_vertices));
        }
        let positions = vec3_elements(&pos);
        let normals = self.attribute(p, "NORMAL", &["VEC3"], n)?.map(|d| vec3_elements(&d));
        let uvs = self.attribute(p, "TEXCOORD_0", &["VEC2"], n)?.map(|d| (0..n).map(|i| [d.values[2 * i] as f32, d.values[2 * i + 1] as f32]).collect());
        let colors = self.attribute(p, "COLOR_0", &["VEC3", "VEC4"], n)?.map(|d| rgba_elements(&d));
        let mut indices = triangle_list(mode, self.raw_indices(p, n)?)?;
        self.triangles += indices.len() / 3;
        if self.triangles > self.limits.max_triangles {
            return Err(format!("more than {} triangles in all", self.limits.max_triangles));
        }
        let targets = self.targets(p, n, normals.is_some())?;
        // Apply the node transform.
        let node = NodeTransform::new(world)?;
        let positions_m: Vec<[f32; 3]> = positions.iter().map(|&v| to_f32(node.point(v))).collect();
        if let Some(k) = positions_m.iter().position(|v| v.iter().any(|x| !x.is_finite())) {
            return Err(format!("POSITION {k} is not finite"));
        }
        if node.det < 0.0 {
            for t in indices.chunks_exact_mut(3) {
                t.swap(1, 2);
            }
        }
        let out_normals = match &normals {
            Some(ns) => ns.iter().map(|&v| normalize_or(to_f32(node.normal(v)), [0.0, 0.0, 1.0])).collect(),
            None => smooth_normals(&positions_m, &indices),
        };
        let targets = targets.into_iter().map(|(dp, dn)| node.target(&dp, dn.as_deref(), normals.as_deref())).collect();
        let material = self.material(p.material)?;
        Ok(Primitive { name: String::new(), positions_m, normals: out_normals, uvs, colors, indices, material, targets })
    }

    /// An optional vertex attribute, checked to have one element per vertex.
    fn attribute(&self, p: &json::Primitive, what: &str, types: &[&str], n: usize) -> Result<Option<AccessorData>, String> {
        let Some(&i) = p.attributes.get(what) else { return Ok(None) };
        let d = self.accessor(i, what, types)?;
        check_count(&d, what, n)?;
        Ok(Some(d))
    }

    /// The primitive's indices (unsigned integers, each below `n`), or 0..n without an accessor.
    fn raw_indices(&self, p: &json::Primitive, n: usize) -> Result<Vec<u32>, String> {
        let raw: Vec<u32> = match p.indices {
            Some(i) => {
                let acc = self.root.accessors.get(i).ok_or_else(|| format!("indices: accessor {i} does not exist"))?;
                if !matches!(acc.component_type, 5121 | 5123 | 5125) || acc.normalized {
                    return Err(format!("indices: accessor {i} must be unsigned integers, not {}", json::component_name(acc.component_type)));
                }
                let d = self.accessor(i, "indices", &["SCALAR"])?;
                d.values.iter().map(|&v| v as u32).collect()
            }
            None => (0..n as u32).collect(),
        };
        if let Some(k) = raw.iter().position(|&v| v as usize >= n) {
            return Err(format!("index {k} = {} is out of range ({n} vertices)", raw[k]));
        }
        Ok(raw)
    }

    /// The morph targets' (position, normal) deltas, file space, within the delta budget.
    fn targets(&mut self, p: &json::Primitive, n: usize, has_normals: bool) -> Result<Vec<RawTarget>, String> {
        self.deltas = self.deltas.saturating_add(n.saturating_mul(p.targets.len()));
        if self.deltas > self.limits.max_morph_deltas {
            return Err(format!(
                "{} morph targets over {n} vertices: more than {} morph-target deltas in all",
                p.targets.len(),
                self.limits.max_morph_deltas
            ));
        }
        let mut targets = Vec::with_capacity(p.targets.len());
        for (ti, t) in p.targets.iter().enumerate() {
            let read = |i: usize, what: String| -> Result<Vec<[f64; 3]>, String> {
                let d = self.accessor(i, &what, &["VEC3"])?;
                check_count(&d, &what, n)?;
                Ok(vec3_elements(&d))
            };
            let dp = match t.get("POSITION") {
                Some(&i) => read(i, format!("target {ti} POSITION"))?,
                None => vec![[0.0; 3]; n],
            };
            let dn = match t.get("NORMAL").filter(|_| has_normals) {
                Some(&i) => Some(read(i, format!("target {ti} NORMAL"))?),
                None => None,
            };
            targets.push((dp, dn));
        }
        Ok(targets)
    }

    fn material(&self, index: Option<usize>) -> Result<Material, String> {
        let Some(i) = index else { return Ok(Material { name: "default".into(), ..Material::default() }) };
        let m = self.root.materials.get(i).ok_or_else(|| format!("material {i} does not exist"))?;
        let pbr = m.pbr_metallic_roughness.as_ref();
        Ok(Material {
            name: m.name.clone().unwrap_or_else(|| format!("material{i}")),
            base_color: pbr.and_then(|p| p.base_color_factor).unwrap_or([1.0; 4]),
            roughness: pbr.and_then(|p| p.roughness_factor).unwrap_or(1.0),
            metallic: pbr.and_then(|p| p.metallic_factor).unwrap_or(1.0),
            double_sided: m.double_sided,
        })
    }
}

/// A morph target's position and (optional) normal deltas as read.
type RawTarget = (Vec<[f64; 3]>, Option<Vec<[f64; 3]>>);

/// Only the triangle modes (4 list, 5 strip, 6 fan) can be read.
fn check_mode(mode: u32) -> Result<(), String> {
    if mode < 4 {
        let name = ["points", "lines", "line loop", "line strip"][mode as usize];
        return Err(format!("mode {mode} ({name}) is not a triangle primitive; only triangle meshes can be read"));
    }
    if mode > 6 {
        return Err(format!("mode {mode} is not a glTF primitive mode"));
    }
    Ok(())
}

fn check_count(d: &AccessorData, what: &str, n: usize) -> Result<(), String> {
    if d.count() != n { Err(format!("{what} has {} elements, POSITION has {n}", d.count())) } else { Ok(()) }
}

fn vec3_elements(d: &AccessorData) -> Vec<[f64; 3]> {
    (0..d.count()).map(|i| [d.values[3 * i], d.values[3 * i + 1], d.values[3 * i + 2]]).collect()
}

/// RGB or RGBA colours as RGBA (alpha 1 for RGB).
fn rgba_elements(d: &AccessorData) -> Vec<[f32; 4]> {
    let c = d.components;
    (0..d.count())
        .map(|i| {
            let e = d.element(i);
            [e[0] as f32, e[1] as f32, e[2] as f32, if c == 4 { e[3] as f32 } else { 1.0 }]
        })
        .collect()
}

/// A triangle list from the indices of a list (a multiple of 3), strip or fan.
fn triangle_list(mode: u32, raw: Vec<u32>) -> Result<Vec<u32>, String> {
    match mode {
        4 => {
            if raw.len() % 3 != 0 {
                return Err(format!("{} triangle indices is not a multiple of 3", raw.len()));
            }
            Ok(raw)
        }
        5 => Ok(strip_to_list(&raw)),
        _ => Ok(fan_to_list(&raw)),
    }
}

fn to_f32(v: [f64; 3]) -> [f32; 3] {
    v.map(|x| x as f32)
}

/// A node's world matrix applied to points, directions and normals (by the
/// cofactor of its linear part: the inverse-transpose up to scale, its sign
/// kept so normals stay outward under a mirror).
struct NodeTransform {
    world: Mat4,
    identity: bool,
    cof: [[f64; 3]; 3],
    det: f64,
}

impl NodeTransform {
    fn new(world: &Mat4) -> Result<NodeTransform, String> {
        let m = |r: usize, c: usize| world[c * 4 + r];
        let cof = [
            [m(1, 1) * m(2, 2) - m(1, 2) * m(2, 1), m(1, 2) * m(2, 0) - m(1, 0) * m(2, 2), m(1, 0) * m(2, 1) - m(1, 1) * m(2, 0)],
            [m(0, 2) * m(2, 1) - m(0, 1) * m(2, 2), m(0, 0) * m(2, 2) - m(0, 2) * m(2, 0), m(0, 1) * m(2, 0) - m(0, 0) * m(2, 1)],
            [m(0, 1) * m(1, 2) - m(0, 2) * m(1, 1), m(0, 2) * m(1, 0) - m(0, 0) * m(1, 2), m(0, 0) * m(1, 1) - m(0, 1) * m(1, 0)],
        ];
        let det = m(0, 0) * cof[0][0] + m(0, 1) * cof[0][1] + m(0, 2) * cof[0][2];
        if det.abs() < 1e-30 {
            return Err("node transform is singular (zero scale)".into());
        }
        Ok(NodeTransform { world: *world, identity: *world == IDENTITY, cof, det })
    }

    /// The linear part (for directions and position deltas).
    fn linear(&self, v: [f64; 3]) -> [f64; 3] {
        if self.identity {
            return v;
        }
        let w = &self.world;
        [0, 1, 2].map(|r| w[r] * v[0] + w[4 + r] * v[1] + w[8 + r] * v[2])
    }

    fn point(&self, v: [f64; 3]) -> [f64; 3] {
        if self.identity {
            return v;
        }
        let l = self.linear(v);
        [l[0] + self.world[12], l[1] + self.world[13], l[2] + self.world[14]]
    }

    /// A transformed normal, unit length (+z for a zero one); as given for the identity.
    fn normal(&self, v: [f64; 3]) -> [f64; 3] {
        if self.identity {
            return v;
        }
        self.unit_normal(v)
    }

    fn unit_normal(&self, v: [f64; 3]) -> [f64; 3] {
        let (cof, sign) = (&self.cof, self.det.signum());
        let r = [0, 1, 2].map(|i| sign * (cof[i][0] * v[0] + cof[i][1] * v[1] + cof[i][2] * v[2]));
        let l = (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).sqrt();
        if l > 0.0 { r.map(|x| x / l) } else { [0.0, 0.0, 1.0] }
    }

    /// A morph target in world space: position deltas by the linear part,
    /// normal deltas as the change of the transformed (unit) normal.
    fn target(&self, dp: &[[f64; 3]], dn: Option<&[[f64; 3]]>, normals: Option<&[[f64; 3]]>) -> MorphTarget {
        let position_deltas_m = dp.iter().map(|&d| to_f32(self.linear(d))).collect();
        let normal_deltas = match (dn, normals) {
            (Some(dn), Some(ns)) => Some(
                dn.iter()
                    .zip(ns)
                    .map(|(&d, &n0)| {
                        if self.identity {
                            to_f32(d)
                        } else {
                            let a = self.unit_normal(n0);
                            let b = self.unit_normal([n0[0] + d[0], n0[1] + d[1], n0[2] + d[2]]);
                            to_f32([b[0] - a[0], b[1] - a[1], b[2] - a[2]])
                        }
                    })
                    .collect(),
            ),
            _ => None,
        };
        MorphTarget { position_deltas_m, normal_deltas }
    }
}

fn target_names(mesh: &json::Mesh, n: usize) -> Vec<String> {
    let from_extras: Option<Vec<String>> = mesh
        .extras
        .as_ref()
        .and_then(|e| e.get("targetNames"))
        .and_then(Value::as_array)
        .and_then(|a| a.iter().map(|v| v.as_str().map(str::to_string)).collect());
    match from_extras {
        Some(names) if names.len() == n => {
            // Duplicate names would merge two targets: keep them apart.
            let mut out: Vec<String> = Vec::with_capacity(n);
            for (i, name) in names.into_iter().enumerate() {
                out.push(if out.contains(&name) { format!("{name}_{i}") } else { name });
            }
            out
        }
        _ => (0..n).map(|i| format!("target{i}")).collect(),
    }
}

fn primitive_name(p: &json::Primitive, root: &Root, mesh_label: &str, index: usize) -> String {
    let extra = |k: &str| p.extras.as_ref().and_then(|e| e.get(k)).and_then(Value::as_str).map(str::to_string);
    extra("name")
        .or_else(|| extra("part"))
        .or_else(|| p.material.and_then(|m| root.materials.get(m)).and_then(|m| m.name.clone()))
        .unwrap_or_else(|| format!("{mesh_label}_{index}"))
}

fn strip_to_list(s: &[u32]) -> Vec<u32> {
    let mut out = Vec::new();
    for i in 2..s.len() {
        let (a, b, c) = if i % 2 == 0 { (s[i - 2], s[i - 1], s[i]) } else { (s[i - 1], s[i - 2], s[i]) };
        if a != b && b != c && a != c {
            out.extend_from_slice(&[a, b, c]);
        }
    }
    out
}

fn fan_to_list(s: &[u32]) -> Vec<u32> {
    let mut out = Vec::new();
    for i in 2..s.len() {
        let (a, b, c) = (s[0], s[i - 1], s[i]);
        if a != b && b != c && a != c {
            out.extend_from_slice(&[a, b, c]);
        }
    }
    out
}

/// The sibling `.bin` path for a `.gltf` output.
pub(crate) fn bin_path_for(gltf: &Path) -> PathBuf {
    gltf.with_extension("bin")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: [f64; 3], b: [f64; 3]) -> bool {
        (0..3).all(|k| (a[k] - b[k]).abs() < 1e-12)
    }

    /// Analytic: normals go by the inverse transpose (a stretch in x tilts
    /// a 45° normal towards y), stay outward under a mirror, and a zero scale is refused.
    #[test]
    fn node_transform_of_points_and_normals() {
        let mut m = IDENTITY;
        m[0] = 2.0;
        m[12] = 1.0;
        let t = NodeTransform::new(&m).unwrap();
        assert!(close(t.point([1.0, 1.0, 1.0]), [3.0, 1.0, 1.0]));
        assert!(close(t.linear([1.0, 1.0, 1.0]), [2.0, 1.0, 1.0]));
        let s = 1.0 / 2f64.sqrt();
        let r5 = 1.0 / 5f64.sqrt();
        assert!(close(t.normal([s, s, 0.0]), [r5, 2.0 * r5, 0.0]));
        let mut mirror = IDENTITY;
        mirror[0] = -1.0;
        let t = NodeTransform::new(&mirror).unwrap();
        assert!(t.det < 0.0);
        assert!(close(t.normal([1.0, 0.0, 0.0]), [-1.0, 0.0, 0.0]));
        assert!(close(t.normal([0.0, 0.0, 1.0]), [0.0, 0.0, 1.0]));
        let mut flat = IDENTITY;
        flat[10] = 0.0;
        assert!(NodeTransform::new(&flat).is_err());
        assert_eq!(triangle_list(5, vec![0, 1, 2, 3]).unwrap().len(), 6);
        assert!(triangle_list(4, vec![0, 1]).is_err());
        assert!(check_mode(1).unwrap_err().contains("lines"));
    }

    use serde_json::json;

    fn import(doc: &Value) -> Result<CpuMesh, String> {
        let bytes = serde_json::to_vec(doc).unwrap();
        from_bytes(&bytes, None, Path::new("t.gltf"), &ImportLimits::default()).map_err(|e| e.to_string())
    }

    /// A primitive over accessor `pos` with `targets` targets, each accessor `target`.
    fn prim(pos: usize, target: usize, targets: usize) -> Value {
        json!({ "attributes": { "POSITION": pos }, "targets": vec![json!({ "POSITION": target }); targets] })
    }

    /// An accessor of `count` VEC3 floats without a bufferView (all zeros).
    fn zeros(count: usize) -> Value {
        json!({ "componentType": 5126, "count": count, "type": "VEC3" })
    }

    fn timed(f: impl FnOnce() -> Result<CpuMesh, String>) -> String {
        let t0 = std::time::Instant::now();
        let e = f().unwrap_err();
        assert!(t0.elapsed().as_secs_f64() < 5.0, "{e}: {:?}", t0.elapsed());
        e
    }

    /// Found by review: the number of morph targets had no limit, and the
    /// merge of target names was quadratic in it.
    #[test]
    fn gltf_morph_target_count_is_bounded() {
        let doc = json!({ "asset": { "version": "2.0" }, "meshes": [{ "primitives": [prim(0, 0, 100_000)] }], "accessors": [zeros(3)] });
        let e = timed(|| import(&doc));
        assert_eq!(e, "t.gltf: mesh 0: 100000 morph targets, over the limit of 1024");
        let ok = json!({ "asset": { "version": "2.0" }, "meshes": [{ "primitives": [prim(0, 0, 1024)] }], "accessors": [zeros(3)] });
        assert_eq!(import(&ok).unwrap().target_names.len(), 1024);
    }

    /// Found by review: morph deltas were read without a limit, so a 1 KB
    /// file of 16 targets over a million zero vertices (accessors without a
    /// bufferView) would take about 800 MB; and a mesh with targets of its own merged
    /// with a big mesh gave it zero deltas for every name.
    #[test]
    fn gltf_morph_deltas_are_bounded() {
        let doc = json!({ "asset": { "version": "2.0" }, "meshes": [{ "primitives": [prim(0, 0, 16)] }], "accessors": [zeros(999_999)] });
        let e = timed(|| import(&doc));
        assert!(e.contains("16 morph targets over 999999 vertices: more than 8000000 morph-target deltas"), "{e}");
        let a = json!({ "primitives": [prim(0, 0, 600)], "extras": { "targetNames": (0..600).map(|i| format!("a{i}")).collect::<Vec<_>>() } });
        let b = json!({ "primitives": [prim(1, 1, 400)], "extras": { "targetNames": (0..400).map(|i| format!("b{i}")).collect::<Vec<_>>() } });
        let doc = json!({ "asset": { "version": "2.0" }, "meshes": [a, b], "accessors": [zeros(3), zeros(9999)] });
        let e = timed(|| import(&doc));
        assert!(e.contains("1000 morph targets over 10002 vertices make 10002000 deltas, over the limit of 8000000"), "{e}");
    }

    /// Found by review: a node may be the child of several nodes, so 40
    /// nodes, each listing the next twice, made a walk of 2^40 visits (a
    /// hang); and one node listing another a million times filled the stack.
    #[test]
    fn gltf_shared_children_walk_is_bounded() {
        let mut nodes: Vec<Value> = (0..40).map(|i| json!({ "children": [i + 1, i + 1] })).collect();
        nodes[0]["mesh"] = json!(0);
        nodes.push(json!({}));
        let doc = json!({
            "asset": { "version": "2.0" }, "scenes": [{ "nodes": [0] }], "nodes": nodes,
            "meshes": [{ "primitives": [prim(0, 0, 0)] }], "accessors": [zeros(3)]
        });
        let e = timed(|| import(&doc));
        assert!(e.contains("visits more than 100000 nodes"), "{e}");
        // One node listing another a million times.
        let doc = json!({
            "asset": { "version": "2.0" }, "nodes": [{ "mesh": 0, "children": vec![1; 1_000_000] }, {}],
            "meshes": [{ "primitives": [prim(0, 0, 0)] }], "accessors": [zeros(3)]
        });
        let e = timed(|| import(&doc));
        assert!(e.contains("visits more than 100000 nodes"), "{e}");
    }

    /// Found by review: the checker walked every node's chain of parents
    /// (quadratic in a long chain), and decoded every accessor of up to 2^25
    /// elements however many there were (each one, without a bufferView,
    /// 1 GB of zeros for VEC4).
    #[test]
    fn gltf_check_is_linear_and_bounded() {
        let n = 200_000;
        let nodes: Vec<Value> = (0..n).map(|i| if i + 1 < n { json!({ "children": [i + 1] }) } else { json!({ "mesh": 0 }) }).collect();
        let doc = json!({ "asset": { "version": "2.0" }, "nodes": nodes, "meshes": [{ "primitives": [prim(0, 0, 0)] }], "accessors": [zeros(3)] });
        let t0 = std::time::Instant::now();
        let r = crate::mesh::io::gltf_check::check_bytes(&serde_json::to_vec(&doc).unwrap(), None, Path::new("t.gltf")).unwrap();
        assert!(t0.elapsed().as_secs_f64() < 5.0, "{:?}", t0.elapsed());
        assert!(!r.errors.iter().any(|e| e.contains("cycle")), "{:?}", r.errors);
        // A cycle 0 -> 1 -> 0, node 2 below it and node 3 apart: 0, 1 and 2 are reported.
        let doc = json!({ "asset": { "version": "2.0" }, "nodes": [{ "children": [1] }, { "children": [0, 2] }, {}, { "children": [] }] });
        let r = crate::mesh::io::gltf_check::check_bytes(&serde_json::to_vec(&doc).unwrap(), None, Path::new("t.gltf")).unwrap();
        let cycles: Vec<&String> = r.errors.iter().filter(|e| e.contains("cycle")).collect();
        assert_eq!(cycles, ["node 0 is in a cycle of children", "node 1 is in a cycle of children", "node 2 is in a cycle of children"]);
        let big = json!({ "componentType": 5126, "count": 1 << 24, "type": "VEC4" });
        let doc = json!({ "asset": { "version": "2.0" }, "accessors": vec![big; 100] });
        let t0 = std::time::Instant::now();
        let r = crate::mesh::io::gltf_check::check_bytes(&serde_json::to_vec(&doc).unwrap(), None, Path::new("t.gltf")).unwrap();
        assert!(t0.elapsed().as_secs_f64() < 5.0, "{:?}", t0.elapsed());
        assert!(r.warnings.iter().filter(|w| w.contains("decoding budget")).count() >= 99, "{:?}", r.warnings);
    }

    /// Found by the bad-input matrix: a byte that is not UTF-8 inside a
    /// string the importer ignores (a name) was accepted.
    #[test]
    fn gltf_json_must_be_utf8() {
        let doc = json!({ "asset": { "version": "2.0", "generator": "gen" }, "meshes": [{ "primitives": [prim(0, 0, 0)] }], "accessors": [zeros(3)] });
        let mut bytes = serde_json::to_vec(&doc).unwrap();
        import(&doc).unwrap();
        let at = bytes.windows(5).position(|w| w == b"\"gen\"").unwrap() + 1;
        bytes[at] = 0xE9;
        let e = from_bytes(&bytes, None, Path::new("t.gltf"), &ImportLimits::default()).unwrap_err().to_string();
        assert_eq!(e, format!("t.gltf: invalid glTF JSON: line 1: not UTF-8 text (byte {} is 0xe9)", at + 1));
    }

    /// Found by the `gltf` fuzz target (with overflow checks): a GLB whose
    /// header gives a total length under 12 bytes made the count of stray
    /// bytes after the chunks underflow.
    #[test]
    fn glb_declared_length_below_header() {
        let mut glb = b"glTF".to_vec();
        glb.extend_from_slice(&2u32.to_le_bytes());
        glb.extend_from_slice(&8u32.to_le_bytes());
        glb.extend_from_slice(&[0; 20]);
        let e = from_bytes(&glb, None, Path::new("t.glb"), &ImportLimits::default()).unwrap_err().to_string();
        assert_eq!(e, "t.glb: GLB header says 8 bytes, less than the 12-byte header itself");
        let e = crate::mesh::io::gltf_check::check_bytes(&glb, None, Path::new("t.glb")).unwrap_err().to_string();
        assert!(e.contains("less than the 12-byte header"), "{e}");
    }

    fn check(doc: &Value) -> crate::mesh::io::gltf_check::CheckReport {
        crate::mesh::io::gltf_check::check_bytes(&serde_json::to_vec(doc).unwrap(), None, Path::new("t.gltf")).unwrap()
    }

    /// Issue 17: JSON allows integers written as `1.0` or `3e0`; a 1.5 stays an error.
    #[test]
    fn gltf_integers_written_as_floats() {
        let text = r#"{ "asset": { "version": "2.0" }, "meshes": [{ "primitives": [{ "attributes": { "POSITION": 0.0 }, "mode": 4.0 }] }],
            "accessors": [{ "componentType": 5126.0, "count": 3e0, "type": "VEC3" }] }"#;
        let m = from_bytes(text.as_bytes(), None, Path::new("t.gltf"), &ImportLimits::default()).unwrap();
        assert_eq!(m.primitives[0].positions_m.len(), 3);
        let bad = text.replace("3e0", "3.5");
        let e = from_bytes(bad.as_bytes(), None, Path::new("t.gltf"), &ImportLimits::default()).unwrap_err().to_string();
        assert!(e.contains("invalid glTF JSON") && e.contains("expected"), "{e}");
    }

    /// Issue 17: a primitive without POSITION is skipped (the spec: not drawn),
    /// a warning for the checker; a scene of only such primitives is an error.
    #[test]
    fn gltf_primitive_without_position_is_skipped() {
        let doc = json!({ "asset": { "version": "2.0" }, "meshes": [{ "primitives": [{ "attributes": {} }, prim(0, 0, 0)] }], "accessors": [zeros(3)] });
        assert_eq!(import(&doc).unwrap().primitives.len(), 1);
        let r = check(&doc);
        assert!(r.warnings.iter().any(|w| w.contains("has no POSITION and is skipped")), "{r:?}");
        assert!(!r.errors.iter().any(|e| e.contains("no POSITION")), "{r:?}");
        let doc = json!({ "asset": { "version": "2.0" }, "meshes": [{ "primitives": [{ "attributes": {} }] }] });
        assert!(import(&doc).unwrap_err().contains("no mesh primitive in the scene has a POSITION"));
    }

    /// Issue 17: a buffer no mesh accessor reads is not loaded, whatever its URI.
    #[test]
    fn gltf_unused_buffers_are_not_loaded() {
        let doc = json!({ "asset": { "version": "2.0" }, "meshes": [{ "primitives": [prim(0, 0, 0)] }], "accessors": [zeros(3)],
            "buffers": [{ "byteLength": 4, "uri": "http://example.com/b.bin" }, { "byteLength": 4 }, { "byteLength": 4, "uri": "../../x.bin" }] });
        import(&doc).unwrap();
        let mut used = doc.clone();
        used["bufferViews"] = json!([{ "buffer": 0, "byteLength": 4 }]);
        used["accessors"].as_array_mut().unwrap().push(json!({ "bufferView": 0, "componentType": 5126, "count": 1, "type": "SCALAR" }));
        used["meshes"][0]["primitives"][0]["attributes"]["_X"] = json!(1);
        let e = import(&used).unwrap_err();
        assert!(e.contains("buffer 0: external uri `http://example.com/b.bin`"), "{e}");
    }

    /// Issue 17: KHR_mesh_quantization's integer POSITION passes the checker,
    /// whose min/max are the raw integers (here normalised shorts up to 32767).
    #[test]
    fn gltf_check_quantized_positions_raw_min_max() {
        let bin: Vec<u8> = [0i16, 0, 0, 0, 32767, 0, 0, 0, 0, 32767, 0, 0].iter().flat_map(|v| v.to_le_bytes()).collect();
        let uri = format!("data:application/octet-stream;base64,{}", crate::mesh::io::base64::encode(&bin));
        let doc = json!({ "asset": { "version": "2.0" }, "extensionsUsed": ["KHR_mesh_quantization"], "extensionsRequired": ["KHR_mesh_quantization"],
            "meshes": [{ "primitives": [{ "attributes": { "POSITION": 0 } }] }],
            "accessors": [{ "bufferView": 0, "componentType": 5122, "normalized": true, "count": 3, "type": "VEC3", "min": [0, 0, 0], "max": [32767, 32767, 0] }],
            "bufferViews": [{ "buffer": 0, "byteLength": 24, "byteStride": 8 }], "buffers": [{ "byteLength": 24, "uri": uri }] });
        assert_eq!(import(&doc).unwrap().primitives[0].positions_m[1], [1.0, 0.0, 0.0]);
        let r = check(&doc);
        assert!(r.errors.is_empty(), "{:?}", r.errors);
        let mut plain = doc.clone();
        plain["extensionsUsed"] = json!([]);
        plain["extensionsRequired"] = json!([]);
        assert!(check(&plain).errors.iter().any(|e| e.contains("componentType SHORT")), "{:?}", check(&plain).errors);
    }

    /// Issue 17: a morph NORMAL without a base NORMAL, and node weights of the
    /// wrong length, are errors (as the reference validator says).
    #[test]
    fn gltf_check_morph_base_and_node_weights() {
        let p = json!({ "attributes": { "POSITION": 0 }, "targets": [{ "POSITION": 0, "NORMAL": 0 }] });
        let doc = json!({ "asset": { "version": "2.0" }, "meshes": [{ "primitives": [p], "weights": [0.5] }], "accessors": [zeros(3)],
            "nodes": [{ "mesh": 0, "weights": [0.25, 1.0] }] });
        let r = check(&doc);
        assert!(r.errors.iter().any(|e| e.contains("targets[0].NORMAL: a morph NORMAL without a base NORMAL attribute")), "{:?}", r.errors);
        assert!(r.errors.iter().any(|e| e.contains("nodes[0]: node weights has 2 values for the 1 morph targets")), "{:?}", r.errors);
        let mut ok = doc.clone();
        ok["nodes"][0]["weights"] = json!([0.25]);
        assert_eq!(import(&ok).unwrap().default_weights, [0.25], "node weights override the mesh's");
        ok["nodes"][0]["weights"] = Value::Null;
        assert_eq!(import(&ok).unwrap().default_weights, [0.5]);
    }

    #[test]
    fn strips_and_fans() {
        assert_eq!(strip_to_list(&[0, 1, 2, 3]), vec![0, 1, 2, 2, 1, 3]);
        assert_eq!(fan_to_list(&[0, 1, 2, 3]), vec![0, 1, 2, 0, 2, 3]);
        assert_eq!(percent_decode("a%20b.bin"), "a b.bin");
        assert_eq!(percent_decode("100%"), "100%");
    }
}
