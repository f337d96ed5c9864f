//! Marker-driven mesh deformation: the displacements of the rig markers
//! from their neutral pose ([`crate::animate::rig`]) move the mesh by smooth
//! scattered-data interpolation, precomputed as a sparse vertex × marker
//! weight matrix, so that a frame costs `p = neutral + Σ w·d` per vertex
//! (on the CPU here, or in the renderer's vertex shader from
//! [`Deformer::gpu_influences`]).
//!
//! # The interpolant (skin)
//!
//! * **Distance**: graph geodesics on the skin surface: Dijkstra over the
//!   triangle edges, each weighted by its length, with vertices at
//!   bit-identical positions (UV-seam duplicates) welded into one node. On a
//!   mesh with a real mouth opening the upper and lower lip are far apart
//!   along the surface (around the lip corners) even where they nearly touch
//!   in space, so a lip marker does not drag the opposite lip. Edge paths
//!   overestimate the true geodesic a little (a few % on even meshes), which
//!   only narrows the effective support.
//! * **Kernel**: Wendland's C² function `φ(r) = (1 - r/R)⁴ (4 r/R + 1)` for
//!   `r < R`, 0 beyond; `R` is [`DeformOptions::support_radius_m`] (default
//!   35 mm: about twice the 12-20 mm spacing of the paper's lip and chin
//!   markers, short of the 50+ mm around the mouth from lip to lip). The jaw
//!   markers (names with `chin` or `jaw`) get
//!   [`DeformOptions::jaw_support_radius_m`] (default 60 mm) instead: with
//!   35 mm a jaw opening pulled the chin into a point while the jaw line
//!   stayed; at 60 mm the lower face follows, and the chin markers are still
//!   more than 60 mm from the upper lip along the surface. Vertices farther
//!   than its radius from every marker do not move at all.
//! * **Interpolation**: `u(v) = Σ_i c_i φ_i(D(v, i))` with `Φ c = d`, where
//!   `Φ_ij = φ_j(D(site_i, site_j))` (M × M, M markers; not symmetric when
//!   the radii differ): the sites move exactly by their displacements. Since
//!   `c = Φ⁻¹ d`, the weights are `W(v, ·) = φ(D(v, ·)) Φ⁻¹`, computed once
//!   (M ≤ 64 is the fast path; any M works); weights under
//!   [`DeformOptions::weight_threshold`] are dropped. An optional constant or
//!   linear polynomial part ([`Polynomial`]) adds the usual side conditions
//!   (it moves every vertex, so it is off by default), and
//!   [`DeformOptions::smoothing`] adds `λ I` to `Φ` (approximation instead of
//!   exact interpolation).
//!
//! # Other primitives ([`PartMode`])
//!
//! Teeth, gums and tongue **follow the jaw** ([`PartMode::Jaw`]): the
//! markers whose names contain `chin` or `jaw` stand for the mandible, and
//! the mouth line is the mean height of the lip-corner sites (else of the lip
//! sites). A connected part (a tooth, a row of teeth) whose centroid lies
//! more than 2.5 mm below that line translates rigidly with the mean
//! displacement of the jaw markers, one more than 2.5 mm above it (the upper
//! teeth, fixed to the skull) stays still, and a part that straddles it
//! (gums joined to the tongue) is split per vertex by a smoothstep over
//! ±2.5 mm. This is a translation: a real jaw rotates about its hinge, so
//! the back teeth move about half as far as the front ones (the ICT face's
//! `jawOpen`), which this ignores (they are mostly hidden). Without jaw
//! markers those parts fall back to [`PartMode::Rigid`] (the mean weights
//! of the nearest skin vertices). Eyes **stay still**. Anything else (a
//! mouth cavity) **follows** its nearest skin vertex, vertex by vertex. The
//! default is chosen by primitive name and can be overridden per primitive
//! ([`DeformOptions::parts`]).
//!
//! # Inside the mouth ([`tongue`])
//!
//! The rig's intraoral sensors never drive the skin: [`Deformer::apply_frame`]
//! moves the tongue found in the mesh by the tongue sensors (on top of its
//! jaw motion) and the lower teeth by a lower-incisor sensor, then the normals.
//!
//! # Normals
//!
//! Only vertices of triangles whose corners have different weight rows can
//! change normal; for those, `n = normalize(n_file + ñ - ñ₀)` where `ñ` is
//! the smooth area-weighted normal (welded, as [`crate::mesh::smooth_normals`])
//! of the deformed positions and `ñ₀` that of the neutral ones, so a zero
//! displacement gives back the file's normals exactly and the recomputed
//! region meets the untouched one without a seam.

pub mod morph;
pub mod nnls;
pub mod tongue;

use std::time::Instant;

use nalgebra::DMatrix;
use rayon::prelude::*;

use crate::geometry::nearest::KdTree;
use crate::animate::rig::Rig;
use crate::geometry::weld_representatives;
use crate::mesh::{CpuMesh, Primitive};
use crate::geometry::graph::SurfaceGraph;
pub use morph::{MorphFit, MorphFitOptions, MorphFitter};
pub use tongue::{Mouth, Tongue, TongueOptions, TongueTie};

/// Errors of the deformation; each names the marker, primitive or argument.
#[derive(Debug, thiserror::Error)]
pub enum DeformError {
    /// A mesh that does not fit (empty, invalid arrays, no morph targets, not the rig's mesh).
    #[error("mesh: {0}")]
    Mesh(String),
    /// A problem with one marker.
    #[error("marker `{name}`: {msg}")]
    Marker { name: String, msg: String },
    /// The interpolation system cannot be solved.
    #[error("deformation weights: {0}")]
    Solve(String),
    /// Bad arguments: lengths that do not match, non-finite displacements, bad options.
    #[error("{0}")]
    Usage(String),
}

/// The low-order part of the interpolant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Polynomial {
    /// Compact support only: vertices beyond the support radius stay still.
    #[default]
    None,
    /// Plus a constant (the mean motion, applied to every vertex).
    Constant,
    /// Plus an affine function of the neutral position (needs 4 markers not in a plane).
    Linear,
}

/// How a primitive other than the skin moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PartMode {
    /// Does not move.
    Still,
    /// Each vertex takes the weights of its nearest skin vertex.
    Follow,
    /// Each connected part translates with the mean of its vertices' nearest-skin weights.
    Rigid,
    /// Parts below the mouth line translate with the mean displacement of
    /// the jaw markers, parts above it stay still (see the module documentation);
    /// [`PartMode::Rigid`] when the rig has no jaw markers.
    Jaw,
}

impl PartMode {
    /// The default by primitive name: `eye…` still; `teeth`, `tooth`, `gum`,
    /// `tongue`, `jaw` follow the jaw; anything else follows the skin.
    pub fn default_for(name: &str) -> PartMode {
        let n = name.to_ascii_lowercase();
        if n.contains("eye") {
            PartMode::Still
        } else if ["teeth", "tooth", "gum", "tongue", "jaw"].iter().any(|k| n.contains(k)) {
            PartMode::Jaw
        } else {
            PartMode::Follow
        }
    }
}

/// Options of [`Deformer::new`].
#[derive(Debug, Clone, PartialEq)]
pub struct DeformOptions {
    /// Wendland support radius R, metres of surface distance (default 0.035).
    pub support_radius_m: f64,
    /// The (larger) support radius of the jaw markers (default 0.06; see
    /// the module documentation); a value below `support_radius_m` means `support_radius_m`.
    pub jaw_support_radius_m: f64,
    /// The low-order part (default none).
    pub polynomial: Polynomial,
    /// λ added to the diagonal of Φ (default 0: exact interpolation).
    pub smoothing: f64,
    /// Weights with |w| below this are dropped (default 1e-4: a 10 mm
    /// marker motion then moves no vertex by less than 1 µm through it).
    pub weight_threshold: f32,
    /// Per primitive name, a mode other than [`PartMode::default_for`].
    pub parts: Vec<(String, PartMode)>,
    /// The markers [`PartMode::Jaw`] parts follow (default: those whose
    /// names, or sites, contain `chin` or `jaw`, any case).
    pub jaw_markers: Option<Vec<String>>,
    /// Height (mesh y, metres) of the line between upper and lower parts
    /// (default: the mean site height of the markers named `…corner…`, else
    /// `…lip…`, else of the markers that are not jaw markers).
    pub mouth_line_y_m: Option<f32>,
    /// How the tongue is found and how its sensors move it ([`tongue`]).
    pub tongue: TongueOptions,
}

impl Default for DeformOptions {
    fn default() -> Self {
        DeformOptions {
            support_radius_m: 0.035,
            jaw_support_radius_m: 0.06,
            polynomial: Polynomial::None,
            smoothing: 0.0,
            weight_threshold: 1e-4,
            parts: Vec::new(),
            jaw_markers: None,
            mouth_line_y_m: None,
            tongue: TongueOptions::default(),
        }
    }
}

/// Figures of a [`Deformer`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DeformStats {
    /// Wall time of [`Deformer::new`].
    pub precompute_secs: f64,
    /// Stored weights, all primitives.
    pub nonzeros: usize,
    /// The most weights of any vertex (the `per_vertex` that loses nothing on the GPU).
    pub max_per_vertex: usize,
    /// Vertices with at least one weight.
    pub moving_vertices: usize,
    /// Vertices whose normals are recomputed each frame.
    pub normal_vertices: usize,
    /// Condition number (2-norm) of the interpolation system.
    pub condition: f64,
}

/// Sparse per-vertex (marker, weight) tables for the GPU: for each
/// primitive, `vertex_count × per_vertex` pairs, unused ones `(0, 0.0)`.
/// The vertex shader computes `p = neutral + Σ w · d[marker]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Influences {
    pub markers: usize,
    pub per_vertex: usize,
    pub pairs: Vec<Vec<(u32, f32)>>,
}

#[derive(Debug, Clone)]
struct PrimDeform {
    name: String,
    mode: Option<PartMode>,
    neutral: Vec<[f32; 3]>,
    normals: Vec<[f32; 3]>,
    indices: Vec<u32>,
    /// CSR rows: vertex v's weights are pairs[row_start[v]..row_start[v + 1]].
    row_start: Vec<u32>,
    pairs: Vec<(u32, f32)>,
    /// Vertices whose normal can change, ascending.
    dirty: Vec<u32>,
    /// Per dirty vertex, the triangles around its welded group.
    dirty_tri_start: Vec<u32>,
    dirty_tris: Vec<u32>,
    /// Per dirty vertex, the recomputed smooth normal of the neutral positions.
    dirty_n0: Vec<[f32; 3]>,
}

impl PrimDeform {
    fn row(&self, v: usize) -> &[(u32, f32)] {
        &self.pairs[self.row_start[v] as usize..self.row_start[v + 1] as usize]
    }
}

/// The precomputed deformation of one mesh by one rig.
#[derive(Debug, Clone)]
pub struct Deformer {
    names: Vec<String>,
    skin: usize,
    prims: Vec<PrimDeform>,
    stats: DeformStats,
    mouth: Mouth,
}

const CHUNK: usize = 1024;

/// Wendland's C² kernel with support `radius`.
pub fn wendland_c2(r: f64, radius: f64) -> f64 {
    let q = r / radius;
    if q >= 1.0 || !q.is_finite() {
        0.0
    } else {
        let a = 1.0 - q;
        a * a * a * a * (4.0 * q + 1.0)
    }
}

/// What the jaw and mouth-line rules read of a marker: its anatomical site
/// when it has one (`chin`, `jaw_left`, `lip_corner_left`: EMA's `JAW`, `ML`),
/// else its name, in lower case.
fn semantic_name(mk: &crate::animate::rig::RigMarker) -> String {
    mk.site.map(|s| s.as_str().to_string()).unwrap_or_else(|| mk.name.to_ascii_lowercase())
}

impl Deformer {
    /// Precomputes the weights of `mesh` for `rig` (the rig must have been
    /// built on this mesh: its sites are checked against the skin).
    pub fn new(mesh: &CpuMesh, rig: &Rig, opts: &DeformOptions) -> Result<Deformer, DeformError> {
        let t0 = Instant::now();
        check_options(opts)?;
        check_mesh(mesh, rig, opts)?;
        let skin_i = rig.skin_primitive;
        let skin = rig_skin(mesh, rig)?;
        // Skin weights by geodesic RBF interpolation.
        let graph = SurfaceGraph::new(&skin.positions_m, &skin.indices);
        let sites = distinct_sites(rig, &graph)?;
        // The jaw: its markers and the mouth line (see PartMode::Jaw).
        let jaw_ids = jaw_marker_ids(rig, opts)?;
        let split = mouth_line_y_m(rig, opts);
        let jaw = (!jaw_ids.is_empty()).then(|| (jaw_ids.clone(), split));
        let mouth = tongue::Mouth::new(mesh, rig, split, &opts.tongue)?;
        let radii = support_radii_m(rig.len(), &jaw_ids, opts);
        let phi = NodePhi::new(&graph, &sites, &radii);
        let system = Solved::new(&graph, &sites, &phi, opts)?;
        let node_rows = system.node_rows(&graph, &sites, &phi, opts);
        let skin_rows = SkinRows { tree: KdTree::new(&skin.positions_m, 0..skin.positions_m.len() as u32), graph: &graph, rows: &node_rows };
        let jaw_ref = jaw.as_ref().map(|(i, s)| (i.as_slice(), *s));
        let mut prims = Vec::with_capacity(mesh.primitives.len());
        for (pi, p) in mesh.primitives.iter().enumerate() {
            let (mode, rows) = if pi == skin_i {
                (None, graph.node_of.iter().map(|&n| node_rows[n as usize].clone()).collect())
            } else {
                let mode = opts.parts.iter().find(|(n, _)| *n == p.name).map(|(_, m)| *m).unwrap_or_else(|| PartMode::default_for(&p.name));
                (Some(mode), part_rows(p, mode, &skin_rows, jaw_ref, rig.len(), opts.weight_threshold))
            };
            let forced: &[u32] = match &mouth.tongue {
                Some(t) if t.primitive == pi && !mouth.ties.is_empty() => &t.vertices,
                _ => &[],
            };
            prims.push(prim_deform(p, mode, rows, forced));
        }
        let mut stats = deform_stats(&prims, system.condition);
        stats.precompute_secs = t0.elapsed().as_secs_f64();
        Ok(Deformer { names: rig.markers.iter().map(|mk| mk.name.clone()).collect(), skin: skin_i, prims, stats, mouth })
    }

    /// Number of markers (length of a displacement slice).
    pub fn markers(&self) -> usize {
        self.names.len()
    }

    /// The marker names, in displacement order (the rig's).
    pub fn marker_names(&self) -> &[String] {
        &self.names
    }

    /// Number of primitives (of position and normal buffers).
    pub fn primitives(&self) -> usize {
        self.prims.len()
    }

    /// The skin primitive.
    pub fn skin_primitive(&self) -> usize {
        self.skin
    }

    /// Figures: precompute time, nonzeros, influences per vertex, ...
    pub fn stats(&self) -> DeformStats {
        self.stats
    }

    /// How primitive `p` moves (`None` for the skin, or a primitive that does not exist).
    pub fn part_mode(&self, p: usize) -> Option<PartMode> {
        self.prims.get(p).and_then(|d| d.mode)
    }

    /// The (marker, weight) pairs of one vertex (empty when out of range).
    pub fn weights(&self, primitive: usize, vertex: usize) -> &[(u32, f32)] {
        match self.prims.get(primitive) {
            Some(p) if vertex < p.neutral.len() => p.row(vertex),
            _ => &[],
        }
    }

    fn check_displacements(&self, d: &[[f32; 3]]) -> Result<(), DeformError> {
        if d.len() != self.markers() {
            return Err(DeformError::Usage(format!("{} displacements for {} markers", d.len(), self.markers())));
        }
        if let Some(j) = d.iter().position(|v| v.iter().any(|x| !x.is_finite())) {
            return Err(DeformError::Marker { name: self.names[j].clone(), msg: "its displacement is not finite".into() });
        }
        Ok(())
    }

    fn check_buffers(&self, what: &str, n: usize) -> Result<(), DeformError> {
        if n != self.prims.len() {
            return Err(DeformError::Usage(format!("{n} {what} buffers for {} primitives", self.prims.len())));
        }
        Ok(())
    }

    /// Deformed positions, one buffer per primitive (resized to the vertex
    /// counts; no allocation once they have the right size), in parallel
    /// over vertices on the current rayon pool. `displacements_m[j]` is the
    /// mesh-space displacement of rig marker j ([`Rig::displacements_m`]).
    pub fn apply(&self, displacements_m: &[[f32; 3]], out_positions: &mut [Vec<[f32; 3]>]) -> Result<(), DeformError> {
        self.check_displacements(displacements_m)?;
        self.check_buffers("position", out_positions.len())?;
        for (p, out) in self.prims.iter().zip(out_positions.iter_mut()) {
            out.resize(p.neutral.len(), [0.0; 3]);
            if p.pairs.is_empty() {
                out.copy_from_slice(&p.neutral);
                continue;
            }
            out.par_chunks_mut(CHUNK).enumerate().for_each(|(c, chunk)| {
                let base = c * CHUNK;
                for (k, o) in chunk.iter_mut().enumerate() {
                    let v = base + k;
                    let mut q = p.neutral[v];
                    for &(j, w) in p.row(v) {
                        let d = displacements_m[j as usize];
                        q[0] += w * d[0];
                        q[1] += w * d[1];
                        q[2] += w * d[2];
                    }
                    *o = q;
                }
            });
        }
        Ok(())
    }

    /// Normals of deformed `positions` (from [`Deformer::apply`]) into
    /// `out_normals`, one buffer per primitive (see the module documentation).
    pub fn normals_into(&self, positions: &[Vec<[f32; 3]>], out_normals: &mut [Vec<[f32; 3]>]) -> Result<(), DeformError> {
        self.check_buffers("position", positions.len())?;
        self.check_buffers("normal", out_normals.len())?;
        for (pi, ((p, pos), out)) in self.prims.iter().zip(positions).zip(out_normals.iter_mut()).enumerate() {
            if pos.len() != p.neutral.len() {
                return Err(DeformError::Usage(format!(
                    "{} positions for the {} vertices of primitive {pi} ({})",
                    pos.len(),
                    p.neutral.len(),
                    p.name
                )));
            }
            out.resize(p.neutral.len(), [0.0; 3]);
            if p.dirty.is_empty() {
                out.copy_from_slice(&p.normals);
                continue;
            }
            out.par_chunks_mut(CHUNK).enumerate().for_each(|(c, chunk)| {
                let base = c * CHUNK;
                chunk.copy_from_slice(&p.normals[base..base + chunk.len()]);
                let a = p.dirty.partition_point(|&v| (v as usize) < base);
                let b = p.dirty.partition_point(|&v| (v as usize) < base + chunk.len());
                for k in a..b {
                    let v = p.dirty[k] as usize;
                    let tris = &p.dirty_tris[p.dirty_tri_start[k] as usize..p.dirty_tri_start[k + 1] as usize];
                    let n0 = p.dirty_n0[k];
                    let now = group_normal(pos, &p.indices, tris, n0);
                    if now != n0 {
                        let nn = p.normals[v];
                        let moved = [nn[0] + (now[0] - n0[0]), nn[1] + (now[1] - n0[1]), nn[2] + (now[2] - n0[2])];
                        chunk[v - base] = crate::mesh::normalize_or(moved, nn);
                    }
                }
            });
        }
        Ok(())
    }

    /// [`Deformer::apply`] then [`Deformer::normals_into`].
    pub fn apply_with_normals(
        &self,
        displacements_m: &[[f32; 3]],
        out_positions: &mut [Vec<[f32; 3]>],
        out_normals: &mut [Vec<[f32; 3]>],
    ) -> Result<(), DeformError> {
        self.apply(displacements_m, out_positions)?;
        self.normals_into(out_positions, out_normals)
    }

    /// The intraoral sensors, the tongue found and the ties ([`tongue`]).
    pub fn mouth(&self) -> &Mouth {
        &self.mouth
    }

    /// One frame with the mouth: the skin markers' `displacements_m` move
    /// the mesh ([`Deformer::apply`]), then the intraoral sensors'
    /// `intraoral_m` ([`Mouth::displacements_m_into`]) move the tongue and
    /// the lower teeth ([`Mouth::apply`]; never the skin), then the normals.
    pub fn apply_frame(
        &self,
        displacements_m: &[[f32; 3]],
        intraoral_m: &[[f32; 3]],
        out_positions: &mut [Vec<[f32; 3]>],
        out_normals: &mut [Vec<[f32; 3]>],
    ) -> Result<(), DeformError> {
        self.apply(displacements_m, out_positions)?;
        self.mouth.apply(intraoral_m, &|p| &self.prims[p].neutral, out_positions)?;
        self.normals_into(out_positions, out_normals)
    }

    /// A copy of `mesh` (the mesh the deformer was built on) deformed by
    /// `displacements_m`, normals included, without morph targets.
    pub fn deformed_mesh(&self, mesh: &CpuMesh, displacements_m: &[[f32; 3]]) -> Result<CpuMesh, DeformError> {
        let fits = mesh.primitives.len() == self.prims.len()
            && mesh.primitives.iter().zip(&self.prims).all(|(a, b)| a.positions_m.len() == b.neutral.len());
        if !fits {
            return Err(DeformError::Mesh("not the mesh this deformer was built on (primitive or vertex counts differ)".into()));
        }
        let mut pos = vec![Vec::new(); self.prims.len()];
        let mut nrm = vec![Vec::new(); self.prims.len()];
        self.apply_with_normals(displacements_m, &mut pos, &mut nrm)?;
        let mut out = CpuMesh { name: mesh.name.clone(), primitives: Vec::new(), target_names: vec![], default_weights: vec![] };
        for ((p, positions_m), normals) in mesh.primitives.iter().zip(pos).zip(nrm) {
            out.primitives.push(Primitive { positions_m, normals, targets: Vec::new(), ..p.clone() });
        }
        Ok(out)
    }

    /// The weights for the GPU: per vertex the `per_vertex` largest |w|
    /// (at least 1). Where weights were cut, the kept ones are rescaled so
    /// that their sum equals the full row's sum (a uniform marker motion
    /// still moves the vertex by the same amount), unless that would scale
    /// them by less than 0.5 or more than 2 (rows of mixed sign), where they
    /// are kept as they are. Rows of at most `per_vertex` weights are exact.
    pub fn gpu_influences(&self, per_vertex: usize) -> Influences {
        let k = per_vertex.max(1);
        let mut pairs = Vec::with_capacity(self.prims.len());
        let mut row: Vec<(u32, f32)> = Vec::new();
        for p in &self.prims {
            let n = p.neutral.len();
            let mut table = vec![(0u32, 0.0f32); n * k];
            for v in 0..n {
                row.clear();
                row.extend_from_slice(p.row(v));
                if row.len() > k {
                    let full: f32 = row.iter().map(|x| x.1).sum();
                    row.sort_by(|a, b| b.1.abs().total_cmp(&a.1.abs()).then(a.0.cmp(&b.0)));
                    row.truncate(k);
                    let kept: f32 = row.iter().map(|x| x.1).sum();
                    let r = full / kept;
                    if kept.abs() > 1e-6 && (0.5..=2.0).contains(&r) {
                        for x in row.iter_mut() {
                            x.1 *= r;
                        }
                    }
                }
                table[v * k..v * k + row.len()].copy_from_slice(&row);
            }
            pairs.push(table);
        }
        Influences { markers: self.markers(), per_vertex: k, pairs }
    }
}

/// Half-width of the band around the mouth line where [`PartMode::Jaw`]
/// ramps from still to following the jaw.
const JAW_RAMP_M: f64 = 0.0025;

/// Fraction of the jaw motion at height `y`: 1 below the mouth line, 0
/// above, a smoothstep over ±[`JAW_RAMP_M`].
fn jaw_fraction(y: f64, split: f64) -> f64 {
    let t = ((split + JAW_RAMP_M - y) / (2.0 * JAW_RAMP_M)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// `(b - a) × (c - a)` of a triangle (zero when an index is out of range).
fn cross_of(pos: &[[f32; 3]], a: u32, b: u32, c: u32) -> [f32; 3] {
    let (Some(pa), Some(pb), Some(pc)) = (pos.get(a as usize), pos.get(b as usize), pos.get(c as usize)) else {
        return [0.0; 3];
    };
    let u = [pb[0] - pa[0], pb[1] - pa[1], pb[2] - pa[2]];
    let v = [pc[0] - pa[0], pc[1] - pa[1], pc[2] - pa[2]];
    [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]]
}

/// The unit area-weighted normal of triangles `tris` at `pos` (`fallback`
/// when degenerate); the same f32 arithmetic at precompute and per frame,
/// so that an undeformed mesh gives back its normals bit for bit.
fn group_normal(pos: &[[f32; 3]], indices: &[u32], tris: &[u32], fallback: [f32; 3]) -> [f32; 3] {
    let mut s = [0.0f32; 3];
    for &t in tris {
        let t = t as usize * 3;
        let cr = cross_of(pos, indices[t], indices[t + 1], indices[t + 2]);
        s[0] += cr[0];
        s[1] += cr[1];
        s[2] += cr[2];
    }
    crate::mesh::normalize_or(s, fallback)
}

/// Connected parts of a primitive (welded), numbered from 0.
fn components(p: &Primitive) -> Vec<usize> {
    let n = p.vertex_count();
    let reps = weld_representatives(&p.positions_m);
    let mut parent: Vec<usize> = reps.clone();
    fn find(parent: &mut [usize], mut x: usize) -> usize {
        while parent[x] != x {
            parent[x] = parent[parent[x]];
            x = parent[x];
        }
        x
    }
    for t in p.triangles() {
        let [a, b, c] = t.map(|i| i as usize);
        if a >= n || b >= n || c >= n {
            continue;
        }
        for (x, y) in [(a, b), (b, c)] {
            let (rx, ry) = (find(&mut parent, x), find(&mut parent, y));
            if rx != ry {
                parent[rx.max(ry)] = rx.min(ry);
            }
        }
    }
    let mut label = vec![usize::MAX; n];
    let mut next = 0;
    (0..n)
        .map(|v| {
            let r = find(&mut parent, v);
            if label[r] == usize::MAX {
                label[r] = next;
                next += 1;
            }
            label[r]
        })
        .collect()
}

/// The options' own checks (radii, smoothing, threshold).
fn check_options(opts: &DeformOptions) -> Result<(), DeformError> {
    if !(opts.support_radius_m > 0.0 && opts.support_radius_m.is_finite()) {
        return Err(DeformError::Usage(format!("support radius {} m must be positive", opts.support_radius_m)));
    }
    if !(opts.smoothing >= 0.0 && opts.smoothing.is_finite()) {
        return Err(DeformError::Usage(format!("smoothing {} must be ≥ 0", opts.smoothing)));
    }
    if !opts.jaw_support_radius_m.is_finite() {
        return Err(DeformError::Usage(format!("jaw support radius {} m is not finite", opts.jaw_support_radius_m)));
    }
    if !(opts.weight_threshold >= 0.0 && opts.weight_threshold.is_finite()) {
        return Err(DeformError::Usage(format!("weight threshold {} must be ≥ 0", opts.weight_threshold)));
    }
    Ok(())
}

/// A rig with markers, a valid mesh with vertices, and every part mode naming one of its primitives.
fn check_mesh(mesh: &CpuMesh, rig: &Rig, opts: &DeformOptions) -> Result<(), DeformError> {
    if rig.is_empty() {
        return Err(DeformError::Usage("the rig has no markers".into()));
    }
    if mesh.primitives.iter().all(|p| p.positions_m.is_empty()) {
        return Err(DeformError::Mesh("the mesh has no vertices".into()));
    }
    mesh.validate().map_err(|e| DeformError::Mesh(e.to_string()))?;
    for (name, _) in &opts.parts {
        if mesh.primitive(name).is_none() {
            let have: Vec<&str> = mesh.primitives.iter().map(|p| p.name.as_str()).collect();
            return Err(DeformError::Usage(format!("no primitive `{name}` for a part mode (the mesh has: {})", have.join(", "))));
        }
    }
    Ok(())
}

/// The rig's skin primitive, once every marker's site is checked to be its vertex.
fn rig_skin<'m>(mesh: &'m CpuMesh, rig: &Rig) -> Result<&'m Primitive, DeformError> {
    let skin_i = rig.skin_primitive;
    let skin = mesh.primitives.get(skin_i).ok_or_else(|| DeformError::Mesh(format!("the rig's skin primitive {skin_i} does not exist")))?;
    for mk in &rig.markers {
        let ok = skin.positions_m.get(mk.vertex).is_some_and(|p| *p == mk.site_m);
        if !ok {
            return Err(DeformError::Marker {
                name: mk.name.clone(),
                msg: format!("its site (vertex {} of primitive {skin_i}) is not on this mesh: the rig was built on another mesh", mk.vertex),
            });
        }
    }
    Ok(skin)
}

/// The graph node of each marker's site; two markers on one (welded) vertex are an error.
fn distinct_sites(rig: &Rig, graph: &SurfaceGraph) -> Result<Vec<u32>, DeformError> {
    let sites: Vec<u32> = rig.markers.iter().map(|mk| graph.node_of[mk.vertex]).collect();
    for i in 0..sites.len() {
        if let Some(j) = (0..i).find(|&j| sites[j] == sites[i]) {
            return Err(DeformError::Marker {
                name: rig.markers[i].name.clone(),
                msg: format!("it sits on the same vertex as marker `{}`", rig.markers[j].name),
            });
        }
    }
    Ok(sites)
}

/// The markers [`PartMode::Jaw`] parts follow: the options' list, else
/// every [`RigMarker::is_jaw`](super::rig::RigMarker::is_jaw) marker.
fn jaw_marker_ids(rig: &Rig, opts: &DeformOptions) -> Result<Vec<usize>, DeformError> {
    match &opts.jaw_markers {
        Some(list) => list
            .iter()
            .map(|n| rig.marker_index(n).ok_or_else(|| DeformError::Marker { name: n.clone(), msg: "is a jaw marker but not in the rig".into() }))
            .collect(),
        None => Ok((0..rig.len()).filter(|&j| rig.markers[j].is_jaw()).collect()),
    }
}

/// The mouth line (mesh y, metres), between the upper and lower parts (and
/// below the palate): the options' value, else the mean site height of the
/// lip corners, else of the lips, else of the markers that are not the jaw's, else of all.
fn mouth_line_y_m(rig: &Rig, opts: &DeformOptions) -> f64 {
    let mean_y = |f: &dyn Fn(&super::rig::RigMarker) -> bool| {
        let ys: Vec<f64> = rig.markers.iter().filter(|mk| f(mk)).map(|mk| f64::from(mk.site_m[1])).collect();
        (!ys.is_empty()).then(|| ys.iter().sum::<f64>() / ys.len() as f64)
    };
    opts.mouth_line_y_m
        .map(f64::from)
        .or_else(|| mean_y(&|mk| semantic_name(mk).contains("corner")))
        .or_else(|| mean_y(&|mk| semantic_name(mk).contains("lip")))
        .or_else(|| mean_y(&|mk| !mk.is_jaw()))
        .or_else(|| mean_y(&|_| true))
        .unwrap_or(0.0)
}

/// Per marker, its Wendland support radius: the jaw markers' is the larger of the two.
fn support_radii_m(markers: usize, jaw_ids: &[usize], opts: &DeformOptions) -> Vec<f64> {
    let radius = opts.support_radius_m;
    (0..markers).map(|j| if jaw_ids.contains(&j) { radius.max(opts.jaw_support_radius_m) } else { radius }).collect()
}

/// Per graph node, (marker, φ) for the markers whose support holds it (CSR).
struct NodePhi {
    start: Vec<u32>,
    phi: Vec<(u32, f64)>,
}

impl NodePhi {
    fn new(graph: &SurfaceGraph, sites: &[u32], radii: &[f64]) -> NodePhi {
        let mut start = vec![0u32; graph.nodes + 1];
        let balls: Vec<Vec<(u32, f64)>> = sites.par_iter().zip(radii).map(|(&s, &r)| graph.within(s, r)).collect();
        for ball in &balls {
            for &(node, _) in ball {
                start[node as usize + 1] += 1;
            }
        }
        for i in 0..graph.nodes {
            start[i + 1] += start[i];
        }
        let mut fill = start.clone();
        let mut phi = vec![(0u32, 0.0f64); start[graph.nodes] as usize];
        for (j, ball) in balls.iter().enumerate() {
            for &(node, d) in ball {
                phi[fill[node as usize] as usize] = (j as u32, wendland_c2(d, radii[j]));
                fill[node as usize] += 1;
            }
        }
        NodePhi { start, phi }
    }

    fn of(&self, node: u32) -> &[(u32, f64)] {
        &self.phi[self.start[node as usize] as usize..self.start[node as usize + 1] as usize]
    }
}

/// The solved (augmented) interpolation system, in coordinates centred on
/// the sites and scaled by R: `g` = A⁻¹[:, ..m], whose row r holds the
/// coefficient of basis r (m kernels, then q polynomial terms) per marker displacement.
struct Solved {
    g: Vec<f64>,
    m: usize,
    q: usize,
    centre: [f64; 3],
    radius: f64,
    condition: f64,
}

impl Solved {
    fn new(graph: &SurfaceGraph, sites: &[u32], phi: &NodePhi, opts: &DeformOptions) -> Result<Solved, DeformError> {
        let m = sites.len();
        let mut centre = [0.0; 3];
        for &s in sites {
            for (ck, pk) in centre.iter_mut().zip(graph.node_pos[s as usize]) {
                *ck += pk / m as f64;
            }
        }
        let q = match opts.polynomial {
            Polynomial::None => 0,
            Polynomial::Constant => 1,
            Polynomial::Linear => 4,
        };
        let mut solved = Solved { g: Vec::new(), m, q, centre, radius: opts.support_radius_m, condition: 0.0 };
        let size = m + q;
        let mut a = DMatrix::<f64>::zeros(size, size);
        for (i, &s) in sites.iter().enumerate() {
            for &(j, f) in phi.of(s) {
                a[(i, j as usize)] = f;
            }
            a[(i, i)] += opts.smoothing;
            let p = solved.poly(graph, s);
            for k in 0..q {
                a[(i, m + k)] = p[k];
                a[(m + k, i)] = p[k];
            }
        }
        let svd = a.clone().svd(true, true);
        let condition = svd.singular_values.max() / svd.singular_values.min();
        if !(condition.is_finite() && condition < 1e12) {
            let why = if q == 4 { " (a linear part needs 4 or more markers not in one plane)" } else { "" };
            return Err(DeformError::Solve(format!("the interpolation system is singular (condition {condition:.3e}){why}")));
        }
        let inv = svd.pseudo_inverse(0.0).map_err(|e| DeformError::Solve(e.to_string()))?;
        solved.g = (0..size).flat_map(|r| (0..m).map(move |c| (r, c))).map(|(r, c)| inv[(r, c)]).collect();
        solved.condition = condition;
        Ok(solved)
    }

    /// The polynomial basis `[1, x, y, z]` at a node (centred, scaled by R).
    fn poly(&self, graph: &SurfaceGraph, node: u32) -> [f64; 4] {
        let (p, c, r) = (graph.node_pos[node as usize], self.centre, self.radius);
        [1.0, (p[0] - c[0]) / r, (p[1] - c[1]) / r, (p[2] - c[2]) / r]
    }

    /// The weights of every node: a site's own row is exactly its marker
    /// when the interpolation is exact, else `φ(node) G + poly(node) G_poly`.
    fn node_rows(&self, graph: &SurfaceGraph, sites: &[u32], phi: &NodePhi, opts: &DeformOptions) -> Vec<Vec<(u32, f32)>> {
        let exact_sites = opts.smoothing == 0.0;
        (0..graph.nodes as u32)
            .into_par_iter()
            .map(|node| match sites.iter().position(|&s| s == node).filter(|_| exact_sites) {
                Some(i) => vec![(i as u32, 1.0)],
                None => self.node_row(graph, phi, node, opts.weight_threshold),
            })
            .collect()
    }

    /// One node's weights by the formula, those with |w| under `thr` dropped.
    fn node_row(&self, graph: &SurfaceGraph, phi: &NodePhi, node: u32, thr: f32) -> Vec<(u32, f32)> {
        let (m, q) = (self.m, self.q);
        let phis = phi.of(node);
        if phis.is_empty() && q == 0 {
            return Vec::new();
        }
        let mut w = [0.0f64; 64];
        let mut wv = Vec::new();
        let w: &mut [f64] = if m <= 64 {
            &mut w[..m]
        } else {
            wv.resize(m, 0.0);
            &mut wv
        };
        for &(i, f) in phis {
            let row = &self.g[i as usize * m..(i as usize + 1) * m];
            for (acc, c) in w.iter_mut().zip(row) {
                *acc += f * c;
            }
        }
        let p = self.poly(graph, node);
        for k in 0..q {
            let row = &self.g[(m + k) * m..(m + k + 1) * m];
            for (acc, c) in w.iter_mut().zip(row) {
                *acc += p[k] * c;
            }
        }
        w.iter().enumerate().filter(|(_, v)| v.abs() as f32 >= thr && **v != 0.0).map(|(j, v)| (j as u32, *v as f32)).collect()
    }
}

/// The skin's weights, looked up by nearest skin vertex.
struct SkinRows<'a> {
    tree: KdTree,
    graph: &'a SurfaceGraph,
    rows: &'a [Vec<(u32, f32)>],
}

impl SkinRows<'_> {
    fn nearest(&self, p: [f32; 3]) -> &Vec<(u32, f32)> {
        let (s, _) = self.tree.nearest(p).unwrap_or((0, 0.0));
        &self.rows[self.graph.node_of[s as usize] as usize]
    }
}

/// The weight rows of a primitive other than the skin, by its mode;
/// `jaw` is (jaw marker ids, mouth line y) when the rig has jaw markers.
fn part_rows(p: &Primitive, mode: PartMode, skin: &SkinRows, jaw: Option<(&[usize], f64)>, m: usize, thr: f32) -> Vec<Vec<(u32, f32)>> {
    match (mode, jaw) {
        (PartMode::Still, _) => vec![Vec::new(); p.vertex_count()],
        (PartMode::Follow, _) => p.positions_m.iter().map(|&q| skin.nearest(q).clone()).collect(),
        (PartMode::Jaw, Some((ids, split))) => jaw_rows(p, ids, split, thr),
        (PartMode::Rigid | PartMode::Jaw, _) => rigid_rows(p, skin, m, thr),
    }
}

/// [`PartMode::Jaw`]: per vertex, an equal share of `jaw_fraction` of its
/// component's centroid height (of its own height when the centroid is within the ramp).
fn jaw_rows(p: &Primitive, ids: &[usize], split: f64, thr: f32) -> Vec<Vec<(u32, f32)>> {
    let comp = components(p);
    let ncomp = comp.iter().max().map_or(0, |c| c + 1);
    let mut cy = vec![0.0f64; ncomp];
    let mut count = vec![0usize; ncomp];
    for v in 0..p.vertex_count() {
        cy[comp[v]] += f64::from(p.positions_m[v][1]);
        count[comp[v]] += 1;
    }
    for c in 0..ncomp {
        cy[c] /= count[c].max(1) as f64;
    }
    let share = 1.0 / ids.len() as f32;
    (0..p.vertex_count())
        .map(|v| {
            let c = comp[v];
            let y = if (cy[c] - split).abs() >= JAW_RAMP_M { cy[c] } else { f64::from(p.positions_m[v][1]) };
            let alpha = jaw_fraction(y, split) as f32;
            if alpha * share < thr {
                return Vec::new();
            }
            ids.iter().map(|&j| (j as u32, alpha * share)).collect()
        })
        .collect()
}

/// [`PartMode::Rigid`]: each component takes the mean of its vertices' nearest-skin rows.
fn rigid_rows(p: &Primitive, skin: &SkinRows, m: usize, thr: f32) -> Vec<Vec<(u32, f32)>> {
    let comp = components(p);
    let ncomp = comp.iter().max().map_or(0, |c| c + 1);
    let mut sum = vec![0.0f64; ncomp * m];
    let mut count = vec![0usize; ncomp];
    for v in 0..p.vertex_count() {
        count[comp[v]] += 1;
        for &(j, w) in skin.nearest(p.positions_m[v]) {
            sum[comp[v] * m + j as usize] += f64::from(w);
        }
    }
    let comp_rows: Vec<Vec<(u32, f32)>> = (0..ncomp)
        .map(|c| {
            (0..m)
                .map(|j| (j as u32, (sum[c * m + j] / count[c].max(1) as f64) as f32))
                .filter(|(_, w)| w.abs() >= thr && *w != 0.0)
                .collect()
        })
        .collect();
    comp.iter().map(|&c| comp_rows[c].clone()).collect()
}

/// Nonzeros, influences per vertex, moving and normal vertices of the primitives.
fn deform_stats(prims: &[PrimDeform], condition: f64) -> DeformStats {
    let mut stats = DeformStats { condition, ..Default::default() };
    for p in prims {
        stats.nonzeros += p.pairs.len();
        for v in 0..p.neutral.len() {
            let k = p.row(v).len();
            stats.max_per_vertex = stats.max_per_vertex.max(k);
            stats.moving_vertices += usize::from(k > 0);
        }
        stats.normal_vertices += p.dirty.len();
    }
    stats
}

/// CSR rows and the normal-update tables of one primitive.
/// `forced`: vertices whose normals are recomputed whatever their rows (the tongue).
fn prim_deform(p: &Primitive, mode: Option<PartMode>, rows: Vec<Vec<(u32, f32)>>, forced: &[u32]) -> PrimDeform {
    let n = p.vertex_count();
    let mut row_start = Vec::with_capacity(n + 1);
    row_start.push(0u32);
    let mut pairs = Vec::with_capacity(rows.iter().map(Vec::len).sum());
    for r in &rows {
        pairs.extend_from_slice(r);
        row_start.push(pairs.len() as u32);
    }
    // Triangles that deform (corners with different rows) make their
    // corners' (welded) groups dirty.
    let reps = weld_representatives(&p.positions_m);
    let mut group_dirty = vec![false; n];
    for t in p.triangles() {
        let [a, b, c] = t.map(|i| i as usize);
        if a >= n || b >= n || c >= n {
            continue;
        }
        if rows[a] != rows[b] || rows[b] != rows[c] {
            for v in [a, b, c] {
                group_dirty[reps[v]] = true;
            }
        }
    }
    for &v in forced {
        if let Some(&r) = reps.get(v as usize) {
            group_dirty[r] = true;
        }
    }
    let dirty: Vec<u32> = (0..n as u32).filter(|&v| group_dirty[reps[v as usize]]).collect();
    // Triangles around each welded group.
    let mut group_tris: std::collections::HashMap<usize, Vec<u32>> = std::collections::HashMap::new();
    for (ti, t) in p.triangles().enumerate() {
        let [a, b, c] = t.map(|i| i as usize);
        if a >= n || b >= n || c >= n {
            continue;
        }
        for v in [a, b, c] {
            if group_dirty[reps[v]] {
                let e = group_tris.entry(reps[v]).or_default();
                if e.last() != Some(&(ti as u32)) {
                    e.push(ti as u32);
                }
            }
        }
    }
    let mut dirty_tri_start = Vec::with_capacity(dirty.len() + 1);
    dirty_tri_start.push(0u32);
    let mut dirty_tris = Vec::new();
    let mut dirty_n0 = Vec::with_capacity(dirty.len());
    for &v in &dirty {
        let tris = group_tris.get(&reps[v as usize]).map(Vec::as_slice).unwrap_or(&[]);
        dirty_n0.push(group_normal(&p.positions_m, &p.indices, tris, p.normals[v as usize]));
        dirty_tris.extend_from_slice(tris);
        dirty_tri_start.push(dirty_tris.len() as u32);
    }
    PrimDeform {
        name: p.name.clone(),
        mode,
        neutral: p.positions_m.clone(),
        normals: p.normals.clone(),
        indices: p.indices.clone(),
        row_start,
        pairs,
        dirty,
        dirty_tri_start,
        dirty_tris,
        dirty_n0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::default_face;
    use crate::animate::rig::{MarkerLayout, RigOptions};

    /// A rig of the synthetic face on the named landmarks-file markers.
    fn face_rig(names: &[&str]) -> (CpuMesh, Rig) {
        let (mesh, lm) = default_face::load().unwrap();
        let names: Vec<String> = names.iter().map(|s| s.to_string()).collect();
        let neutral: Vec<[f64; 3]> = names.iter().map(|n| lm.marker(n).unwrap().position_m.map(|v| f64::from(v) * 1000.0)).collect();
        let columns = (0..names.len()).map(|k| [3 * k, 3 * k + 1, 3 * k + 2]).collect();
        let layout = MarkerLayout::new(names.clone(), columns, 3 * names.len(), Some("mm")).unwrap();
        let rig = Rig::new(&layout, &neutral, &mesh, Some(&lm), &RigOptions::default()).unwrap();
        (mesh, rig)
    }

    const NAMES: [&str; 5] = ["upper_lip_center", "lower_lip_center", "lip_corner_left", "lip_corner_right", "chin_lower"];

    /// The jaw markers are the chin's; the mouth line is the corners' mean
    /// height unless given; an unknown jaw marker is an error naming it.
    #[test]
    fn jaw_markers_and_mouth_line() {
        let (_, rig) = face_rig(&NAMES);
        let opts = DeformOptions::default();
        assert_eq!(jaw_marker_ids(&rig, &opts).unwrap(), vec![4]);
        let corners = (f64::from(rig.markers[2].site_m[1]) + f64::from(rig.markers[3].site_m[1])) / 2.0;
        assert!((mouth_line_y_m(&rig, &opts) - corners).abs() < 1e-12);
        let given = DeformOptions { mouth_line_y_m: Some(0.25), ..Default::default() };
        assert_eq!(mouth_line_y_m(&rig, &given), 0.25);
        let (_, lips) = face_rig(&NAMES[..2]);
        let lip_mean = (f64::from(lips.markers[0].site_m[1]) + f64::from(lips.markers[1].site_m[1])) / 2.0;
        assert!((mouth_line_y_m(&lips, &opts) - lip_mean).abs() < 1e-12);
        let unknown = DeformOptions { jaw_markers: Some(vec!["nope".into()]), ..Default::default() };
        assert!(matches!(jaw_marker_ids(&rig, &unknown), Err(DeformError::Marker { name, .. }) if name == "nope"));
        let radii = support_radii_m(5, &[4], &opts);
        assert_eq!(radii, vec![0.035, 0.035, 0.035, 0.035, 0.06]);
    }

    /// Analytic: the interpolant reproduces the displacements at the sites,
    /// so the formula's weights at site i are the unit vector e_i; and every
    /// site holds its own kernel at distance 0 (φ = 1).
    #[test]
    fn weights_at_the_sites_are_unit_vectors() {
        let (mesh, rig) = face_rig(&NAMES);
        let skin = &mesh.primitives[rig.skin_primitive];
        let graph = SurfaceGraph::new(&skin.positions_m, &skin.indices);
        let opts = DeformOptions::default();
        let sites = distinct_sites(&rig, &graph).unwrap();
        let phi = NodePhi::new(&graph, &sites, &support_radii_m(rig.len(), &[4], &opts));
        let solved = Solved::new(&graph, &sites, &phi, &opts).unwrap();
        for (i, &s) in sites.iter().enumerate() {
            assert!(phi.of(s).contains(&(i as u32, 1.0)));
            let row = solved.node_row(&graph, &phi, s, 0.0);
            for j in 0..rig.len() {
                let w = row.iter().find(|(k, _)| *k as usize == j).map_or(0.0, |p| p.1);
                let want = if i == j { 1.0 } else { 0.0 };
                assert!((w - want).abs() < 1e-4, "site {i}, marker {j}: {w}");
            }
        }
        assert!(solved.condition >= 1.0);
    }

    /// A part well below the mouth line follows the jaw markers in equal
    /// shares; one well above stays; one within the ramp goes per vertex.
    #[test]
    fn jaw_rows_split_at_the_mouth_line() {
        let tri = |y: f32| [[0.0, y, 0.0], [0.01, y, 0.0], [0.0, y + 0.001, 0.0]];
        let mut positions_m: Vec<[f32; 3]> = Vec::new();
        for y in [-0.02, 0.02] {
            positions_m.extend(tri(y));
        }
        let p = Primitive { positions_m, indices: vec![0, 1, 2, 3, 4, 5], ..Default::default() };
        let rows = jaw_rows(&p, &[1, 3], 0.0, 1e-4);
        for v in 0..3 {
            assert_eq!(rows[v], vec![(1, 0.5), (3, 0.5)]);
            assert!(rows[v + 3].is_empty());
        }
        assert_eq!(jaw_fraction(0.0, 0.0), 0.5);
    }
}
