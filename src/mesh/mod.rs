//! Face meshes: [`CpuMesh`] (plain vertex arrays with morph targets, no GPU),
//! glTF import and export ([`gltf`]), a structural glTF validator
//! ([`gltf_check`]), Wavefront OBJ import with blendshapes ([`obj`]), the
//! marker-site file format ([`landmarks`]), a CPU preview rasteriser
//! ([`preview`]), the project's own procedural head ([`procedural`]) and the
//! blendshape-corpus name map ([`blendshapes`]).
//!
//! Frame: metres, +Y up, the face looking along +Z, the subject's right at
//! -X (the frame of the ICT-FaceKit face in `../shared/meshes/ict-face`).
//! Morph targets follow glTF: a target is a list of per-vertex deltas, and a
//! mesh with weights `w` has positions `p + sum_t w[t] * dp[t]`.

pub mod io;

use std::collections::HashMap;
use std::path::PathBuf;

/// Errors of the mesh module; each names the file (and line where known).
#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    #[error("{path}: {error}")]
    Io { path: PathBuf, error: std::io::Error },
    /// A glTF / GLB file that cannot be read (syntax, references, bounds, limits).
    #[error("{path}: {msg}")]
    Gltf { path: PathBuf, msg: String },
    /// A Wavefront OBJ file that cannot be read.
    #[error("{path}, line {line}: {msg}")]
    Obj { path: PathBuf, line: usize, msg: String },
    /// An OBJ problem that belongs to no single line (vertex counts, empty files).
    #[error("{path}: {msg}")]
    ObjFile { path: PathBuf, msg: String },
    /// A landmarks TOML file that cannot be read (line given in the message where known).
    #[error("{path}: {msg}")]
    Landmarks { path: PathBuf, msg: String },
    /// A mesh whose arrays are inconsistent (see [`CpuMesh::validate`]).
    #[error("invalid mesh: {0}")]
    Invalid(String),
    /// Bad arguments: an unknown morph target name, a weight count that does not match.
    #[error("{0}")]
    Usage(String),
}

impl MeshError {
    pub(crate) fn io(path: impl Into<PathBuf>, error: std::io::Error) -> Self {
        MeshError::Io { path: path.into(), error }
    }
}

/// Axis-aligned bounds in mesh space (metres).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    pub min: [f32; 3],
    pub max: [f32; 3],
}

impl Bounds {
    /// Bounds of a point set; `None` when empty.
    pub fn of_points<'a>(points: impl IntoIterator<Item = &'a [f32; 3]>) -> Option<Bounds> {
        let mut it = points.into_iter();
        let first = *it.next()?;
        let mut b = Bounds { min: first, max: first };
        for p in it {
            b.include(*p);
        }
        Some(b)
    }
    /// Grows the bounds to contain `p`.
    pub fn include(&mut self, p: [f32; 3]) {
        self.min = [0, 1, 2].map(|k| self.min[k].min(p[k]));
        self.max = [0, 1, 2].map(|k| self.max[k].max(p[k]));
    }
    /// The union of two bounds.
    pub fn union(self, other: Bounds) -> Bounds {
        let mut b = self;
        b.include(other.min);
        b.include(other.max);
        b
    }
    pub fn center(&self) -> [f32; 3] {
        [0, 1, 2].map(|k| 0.5 * (self.min[k] + self.max[k]))
    }
    pub fn size(&self) -> [f32; 3] {
        [0, 1, 2].map(|k| self.max[k] - self.min[k])
    }
}

/// Surface appearance of a primitive (glTF metallic-roughness, factors only).
#[derive(Debug, Clone, PartialEq)]
pub struct Material {
    pub name: String,
    /// Linear RGBA, multiplied by the vertex colours when the primitive has them.
    pub base_color: [f32; 4],
    /// Perceptual roughness in [0, 1].
    pub roughness: f32,
    pub metallic: f32,
    /// Render both faces (glTF `doubleSided`).
    pub double_sided: bool,
}

impl Default for Material {
    fn default() -> Self {
        // glTF's default material.
        Material { name: String::new(), base_color: [1.0; 4], roughness: 1.0, metallic: 1.0, double_sided: false }
    }
}

/// One morph target of one primitive: per-vertex deltas.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MorphTarget {
    /// Position deltas in metres, one per vertex.
    pub position_deltas_m: Vec<[f32; 3]>,
    /// Normal deltas, one per vertex, when the file gives them.
    pub normal_deltas: Option<Vec<[f32; 3]>>,
}

impl MorphTarget {
    /// A target that moves nothing.
    pub fn zeros(vertices: usize) -> Self {
        MorphTarget { position_deltas_m: vec![[0.0; 3]; vertices], normal_deltas: None }
    }
    /// True when every position delta is exactly zero.
    pub fn is_zero(&self) -> bool {
        self.position_deltas_m.iter().all(|d| *d == [0.0; 3])
    }
}

/// A triangle list with one material: the unit a renderer draws in one call.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Primitive {
    /// Part name ("skin", "eyes", "mouth", "teeth", ...).
    pub name: String,
    /// Vertex positions in metres.
    pub positions_m: Vec<[f32; 3]>,
    /// Unit vertex normals, one per vertex.
    pub normals: Vec<[f32; 3]>,
    /// Texture coordinates (glTF convention: v runs down), one per vertex.
    pub uvs: Option<Vec<[f32; 2]>>,
    /// Linear RGBA vertex colours, one per vertex.
    pub colors: Option<Vec<[f32; 4]>>,
    /// Triangle list: 3 indices per triangle, counter-clockwise = front.
    pub indices: Vec<u32>,
    pub material: Material,
    /// One entry per name in [`CpuMesh::target_names`].
    pub targets: Vec<MorphTarget>,
}

impl Primitive {
    pub fn vertex_count(&self) -> usize {
        self.positions_m.len()
    }
    pub fn triangle_count(&self) -> usize {
        self.indices.len() / 3
    }
    /// Bounds of the neutral positions; `None` for an empty primitive.
    pub fn bounds(&self) -> Option<Bounds> {
        Bounds::of_points(&self.positions_m)
    }
    /// The triangles as index triples.
    pub fn triangles(&self) -> impl Iterator<Item = [u32; 3]> + '_ {
        self.indices.chunks_exact(3).map(|t| [t[0], t[1], t[2]])
    }

    /// Smooth, area-weighted vertex normals of the current positions.
    /// Vertices at bit-identical positions (UV-seam duplicates) share one
    /// normal, so seams do not show. Indices out of range are skipped (see
    /// [`CpuMesh::validate`]); a vertex on no triangle gets +Z.
    pub fn compute_normals(&mut self) {
        self.normals = smooth_normals(&self.positions_m, &self.indices);
    }

    /// Positions with morph `weights` applied, written into `out` (resized).
    /// Weights beyond the number of targets are ignored; missing ones are 0.
    pub fn morph_positions_into(&self, weights: &[f32], out: &mut Vec<[f32; 3]>) {
        out.clear();
        out.extend_from_slice(&self.positions_m);
        for (t, &w) in self.targets.iter().zip(weights) {
            if w == 0.0 {
                continue;
            }
            for (p, d) in out.iter_mut().zip(&t.position_deltas_m) {
                for k in 0..3 {
                    p[k] += w * d[k];
                }
            }
        }
    }

    /// Normals with morph `weights` applied, into `out`: the targets' normal
    /// deltas when every weighted target has them (renormalised), otherwise
    /// smooth normals recomputed from `morphed_positions`.
    pub fn morph_normals_into(&self, weights: &[f32], morphed_positions: &[[f32; 3]], out: &mut Vec<[f32; 3]>) {
        let active: Vec<(&MorphTarget, f32)> =
            self.targets.iter().zip(weights).filter(|(_, w)| **w != 0.0).map(|(t, w)| (t, *w)).collect();
        if active.iter().all(|(t, _)| t.normal_deltas.is_some()) {
            out.clear();
            out.extend_from_slice(&self.normals);
            for (t, w) in &active {
                let deltas = t.normal_deltas.as_ref().expect("checked above");
                for (n, d) in out.iter_mut().zip(deltas) {
                    for k in 0..3 {
                        n[k] += w * d[k];
                    }
                }
            }
            for n in out.iter_mut() {
                *n = normalize_or(*n, [0.0, 0.0, 1.0]);
            }
        } else {
            *out = smooth_normals(morphed_positions, &self.indices);
        }
    }
}

/// A face mesh on the CPU: named primitives sharing one set of morph target
/// names. This is what the renderer draws and what the marker rig deforms.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CpuMesh {
    pub name: String,
    pub primitives: Vec<Primitive>,
    /// Morph target names (ARKit-style: "jawOpen", "mouthSmile_L", ...).
    pub target_names: Vec<String>,
    /// Default morph weights (glTF `mesh.weights`), one per target name.
    pub default_weights: Vec<f32>,
}

impl CpuMesh {
    pub fn vertex_count(&self) -> usize {
        self.primitives.iter().map(Primitive::vertex_count).sum()
    }
    pub fn triangle_count(&self) -> usize {
        self.primitives.iter().map(Primitive::triangle_count).sum()
    }
    /// Bounds of all neutral positions; `None` when the mesh has no vertices.
    pub fn bounds(&self) -> Option<Bounds> {
        self.primitives.iter().filter_map(Primitive::bounds).reduce(Bounds::union)
    }
    /// Index of a morph target by name.
    pub fn target_index(&self, name: &str) -> Option<usize> {
        self.target_names.iter().position(|n| n == name)
    }
    /// A primitive by name (the first with that name).
    pub fn primitive(&self, name: &str) -> Option<&Primitive> {
        self.primitives.iter().find(|p| p.name == name)
    }
    /// Index of a primitive by name.
    pub fn primitive_index(&self, name: &str) -> Option<usize> {
        self.primitives.iter().position(|p| p.name == name)
    }

    /// Recomputes smooth area-weighted normals of every primitive (see
    /// [`Primitive::compute_normals`]). Morph normal deltas are left as they are.
    pub fn compute_normals(&mut self) {
        for p in &mut self.primitives {
            p.compute_normals();
        }
    }

    /// Sets every target's normal deltas to (smooth normals of the fully
    /// applied target) − (neutral normals), after recomputing the neutral
    /// normals. Deltas under `1e-3` are stored as 0 (as in the ICT face).
    pub fn compute_target_normal_deltas(&mut self) {
        for p in &mut self.primitives {
            p.compute_normals();
            let mut moved = Vec::new();
            for t in 0..p.targets.len() {
                moved.clear();
                moved.extend(p.positions_m.iter().zip(&p.targets[t].position_deltas_m).map(|(a, d)| add3(*a, *d)));
                let n = smooth_normals(&moved, &p.indices);
                let deltas = n
                    .iter()
                    .zip(&p.normals)
                    .map(|(a, b)| {
                        let d = sub3(*a, *b);
                        if d.iter().all(|x| x.abs() < 1e-3) { [0.0; 3] } else { d }
                    })
                    .collect();
                p.targets[t].normal_deltas = Some(deltas);
            }
        }
    }

    /// Weights vector (one per target) from `name=weight` pairs; other targets 0.
    pub fn weights_from_pairs(&self, pairs: &[(String, f32)]) -> Result<Vec<f32>, MeshError> {
        let mut w = vec![0.0; self.target_names.len()];
        for (name, value) in pairs {
            let i = self.target_index(name).ok_or_else(|| {
                MeshError::Usage(format!(
                    "no morph target `{name}` (the mesh has: {})",
                    if self.target_names.is_empty() { "none".to_string() } else { self.target_names.join(", ") }
                ))
            })?;
            if !value.is_finite() {
                return Err(MeshError::Usage(format!("morph weight of `{name}` is not finite")));
            }
            w[i] = *value;
        }
        Ok(w)
    }

    /// The mesh with morph `weights` applied (one per target name): positions
    /// moved, normals from the normal deltas or recomputed (see
    /// [`Primitive::morph_normals_into`]). The result has no morph targets.
    pub fn apply_morph_weights(&self, weights: &[f32]) -> Result<CpuMesh, MeshError> {
        if weights.len() != self.target_names.len() {
            return Err(MeshError::Usage(format!(
                "{} morph weights given for {} targets",
                weights.len(),
                self.target_names.len()
            )));
        }
        let mut out = CpuMesh { name: self.name.clone(), primitives: Vec::new(), target_names: vec![], default_weights: vec![] };
        for p in &self.primitives {
            let mut positions = Vec::new();
            p.morph_positions_into(weights, &mut positions);
            let mut normals = Vec::new();
            p.morph_normals_into(weights, &positions, &mut normals);
            out.primitives.push(Primitive {
                name: p.name.clone(),
                positions_m: positions,
                normals,
                uvs: p.uvs.clone(),
                colors: p.colors.clone(),
                indices: p.indices.clone(),
                material: p.material.clone(),
                targets: Vec::new(),
            });
        }
        Ok(out)
    }

    /// Checks that the arrays are consistent: every value finite, per-vertex
    /// arrays as long as `positions_m`, indices a multiple of 3 and in range,
    /// one target per target name, default weights one per name.
    pub fn validate(&self) -> Result<(), MeshError> {
        self.validate_targets_names().map_err(MeshError::Invalid)?;
        for (pi, p) in self.primitives.iter().enumerate() {
            let name = format!("primitive {pi} ({})", p.name);
            validate_vertices(&name, p).map_err(MeshError::Invalid)?;
            validate_targets(&name, p, &self.target_names).map_err(MeshError::Invalid)?;
        }
        Ok(())
    }

    /// Default weights one per target name, finite; no name twice.
    fn validate_targets_names(&self) -> Result<(), String> {
        if self.default_weights.len() != self.target_names.len() {
            return Err(format!("{} default weights for {} morph targets", self.default_weights.len(), self.target_names.len()));
        }
        if let Some((i, w)) = self.default_weights.iter().enumerate().find(|(_, w)| !w.is_finite()) {
            return Err(format!("default weight {i} is {w}"));
        }
        let mut seen = std::collections::BTreeSet::new();
        for n in &self.target_names {
            if !seen.insert(n) {
                return Err(format!("morph target name `{n}` appears twice"));
            }
        }
        Ok(())
    }
}

/// A primitive's vertex arrays (as many as positions, finite), indices and material factors.
fn validate_vertices(name: &str, p: &Primitive) -> Result<(), String> {
    let n = p.positions_m.len();
    if n == 0 {
        return Err(format!("{name} has no vertices"));
    }
    if n > u32::MAX as usize {
        return Err(format!("{name} has more than 2^32 vertices"));
    }
    if p.normals.len() != n {
        return Err(format!("{name}: {} normals for {n} vertices", p.normals.len()));
    }
    if let Some(uv) = &p.uvs {
        if uv.len() != n {
            return Err(format!("{name}: {} UVs for {n} vertices", uv.len()));
        }
        if uv.iter().flatten().any(|v| !v.is_finite()) {
            return Err(format!("{name}: a UV is not finite"));
        }
    }
    if let Some(c) = &p.colors {
        if c.len() != n {
            return Err(format!("{name}: {} colours for {n} vertices", c.len()));
        }
        if c.iter().flatten().any(|v| !v.is_finite()) {
            return Err(format!("{name}: a colour is not finite"));
        }
    }
    if let Some(v) = p.positions_m.iter().position(|q| q.iter().any(|x| !x.is_finite())) {
        return Err(format!("{name}: position of vertex {v} is not finite"));
    }
    if let Some(v) = p.normals.iter().position(|q| q.iter().any(|x| !x.is_finite())) {
        return Err(format!("{name}: normal of vertex {v} is not finite"));
    }
    if p.indices.len() % 3 != 0 {
        return Err(format!("{name}: {} indices is not a multiple of 3", p.indices.len()));
    }
    if let Some(i) = p.indices.iter().position(|&i| i as usize >= n) {
        return Err(format!("{name}: index {i} = {} is out of range ({n} vertices)", p.indices[i]));
    }
    let m = [p.material.roughness, p.material.metallic];
    if p.material.base_color.iter().chain(&m).any(|v| !v.is_finite()) {
        return Err(format!("{name}: material factors are not finite"));
    }
    Ok(())
}

/// One target per name, each with a finite delta per vertex.
fn validate_targets(name: &str, p: &Primitive, target_names: &[String]) -> Result<(), String> {
    let n = p.positions_m.len();
    if p.targets.len() != target_names.len() {
        return Err(format!("{name}: {} morph targets, the mesh names {}", p.targets.len(), target_names.len()));
    }
    for (t, tn) in p.targets.iter().zip(target_names) {
        if t.position_deltas_m.len() != n {
            return Err(format!("{name}, target {tn}: {} position deltas for {n} vertices", t.position_deltas_m.len()));
        }
        if t.position_deltas_m.iter().flatten().any(|v| !v.is_finite()) {
            return Err(format!("{name}, target {tn}: a position delta is not finite"));
        }
        if let Some(nd) = &t.normal_deltas {
            if nd.len() != n {
                return Err(format!("{name}, target {tn}: {} normal deltas for {n} vertices", nd.len()));
            }
            if nd.iter().flatten().any(|v| !v.is_finite()) {
                return Err(format!("{name}, target {tn}: a normal delta is not finite"));
            }
        }
    }
    Ok(())
}

/// Smooth area-weighted normals of a triangle list (see [`Primitive::compute_normals`]).
pub fn smooth_normals(positions: &[[f32; 3]], indices: &[u32]) -> Vec<[f32; 3]> {
    let n = positions.len();
    // Weld bit-identical positions so that seam duplicates share a normal.
    let mut group = vec![0usize; n];
    let mut first: HashMap<[u32; 3], usize> = HashMap::with_capacity(n);
    for (i, p) in positions.iter().enumerate() {
        let key = p.map(|x| if x == 0.0 { 0 } else { x.to_bits() });
        group[i] = *first.entry(key).or_insert(i);
    }
    let mut acc = vec![[0f64; 3]; n];
    for t in indices.chunks_exact(3) {
        let [a, b, c] = [t[0] as usize, t[1] as usize, t[2] as usize];
        if a >= n || b >= n || c >= n {
            continue;
        }
        let pa = positions[a].map(f64::from);
        let pb = positions[b].map(f64::from);
        let pc = positions[c].map(f64::from);
        let u = [pb[0] - pa[0], pb[1] - pa[1], pb[2] - pa[2]];
        let v = [pc[0] - pa[0], pc[1] - pa[1], pc[2] - pa[2]];
        // |u x v| = twice the area: the sum is area-weighted.
        let cr = [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]];
        for i in [a, b, c] {
            let g = group[i];
            for k in 0..3 {
                acc[g][k] += cr[k];
            }
        }
    }
    (0..n)
        .map(|i| {
            let s = acc[group[i]];
            let len = (s[0] * s[0] + s[1] * s[1] + s[2] * s[2]).sqrt();
            if len > 1e-30 { [(s[0] / len) as f32, (s[1] / len) as f32, (s[2] / len) as f32] } else { [0.0, 0.0, 1.0] }
        })
        .collect()
}

pub(crate) fn add3(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
pub(crate) fn sub3(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
pub(crate) fn normalize_or(v: [f32; 3], fallback: [f32; 3]) -> [f32; 3] {
    let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    if l > 1e-20 && l.is_finite() { [v[0] / l, v[1] / l, v[2] / l] } else { fallback }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quad() -> CpuMesh {
        CpuMesh {
            name: "q".into(),
            primitives: vec![Primitive {
                name: "skin".into(),
                positions_m: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]],
                normals: vec![[0.0; 3]; 4],
                indices: vec![0, 1, 2, 0, 2, 3],
                targets: vec![MorphTarget {
                    position_deltas_m: vec![[0.0; 3], [0.0; 3], [0.0, 0.0, 1.0], [0.0; 3]],
                    normal_deltas: None,
                }],
                ..Default::default()
            }],
            target_names: vec!["up".into()],
            default_weights: vec![0.0],
        }
    }

    #[test]
    fn normals_and_morphs() {
        let mut m = quad();
        m.compute_normals();
        assert_eq!(m.primitives[0].normals[0], [0.0, 0.0, 1.0]);
        m.validate().unwrap();
        let w = m.weights_from_pairs(&[("up".into(), 0.5)]).unwrap();
        let d = m.apply_morph_weights(&w).unwrap();
        assert_eq!(d.primitives[0].positions_m[2], [1.0, 1.0, 0.5]);
        assert!(m.weights_from_pairs(&[("nope".into(), 1.0)]).is_err());
        m.primitives[0].indices[4] = 9;
        assert!(m.validate().unwrap_err().to_string().contains("out of range"));
    }
}
