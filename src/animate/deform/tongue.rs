//! Inside the mouth: the tongue and incisor sensors ([`crate::animate::rig::Rig::off_skin`],
//! kind intraoral) drive the mesh's tongue and lower teeth, never the skin.
//!
//! # Finding the tongue ([`find_tongue`])
//!
//! A primitive named `…tongue…` is all tongue. Otherwise the tongue is
//! looked for in the primitives named `…tongue…` or `…mouth…` (the ICT
//! face's `gums_tongue`, gums and tongue in one connected part; the built-in
//! face's `mouth` cavity, whose floor is its tongue) as the vertices that
//!
//! 1. lie inside the lower dental arch seen from above (|x − x₀| below the
//!    half-width of the lower teeth at that depth z, the depth clamped to
//!    the teeth's range), behind the front of the lower incisors and no
//!    further back than [`TongueOptions::behind_teeth_m`] behind the last
//!    lower tooth;
//! 2. are more than [`TongueOptions::teeth_clearance_m`] from every tooth
//!    vertex (the gums hug the teeth; the tongue stands clear of them);
//! 3. lie below the mouth line plus [`TongueOptions::above_mouth_line_m`]
//!    (the palate is above it);
//! 4. are connected, through such vertices, to the highest of them on the
//!    midline (the tongue's dorsum).
//!
//! The lower teeth are the connected parts of the `…teeth…`/`…tooth…`
//! primitives whose centroid lies below the mouth line (as [`super::PartMode::Jaw`]).
//!
//! # Tying sensors to the tongue
//!
//! The midsagittal upper surface is, every 0.5 mm of depth z from the
//! front, the highest point where the vertical line on the midline x₀
//! meets a tongue triangle. The **tip** is its front-most point; the other
//! sites lie further back along it at fixed arc lengths
//! ([`TongueOptions::arc_m`]): blade 15 mm, dorsum 30 mm, root 45 mm
//! (clamped to the surface's length), about where EMA studies glue them.
//! Each sensor is tied to the tongue vertex nearest its surface point. A sensor moves its tongue point by its
//! displacement from its neutral, `s R (x − neutral)` (the rig's
//! `mesh_from_markers` without translation).
//!
//! # Moving the tongue
//!
//! The tongue part first moves as the deformer moves it (it follows the jaw).
//! Each tie point `t_i` then still lacks `r_i = d_i − (p(t_i) − p₀(t_i))`,
//! and every tongue vertex gets `Σ_i W(v, i) r_i`, with `W = φ(|v − t|) Φ⁻¹`
//! the exact Wendland C² interpolant on Euclidean distance (support
//! [`TongueOptions::support_radius_m`], 30 mm): the tie points move exactly
//! by their sensors, vertices beyond the support of every sensor keep
//! following the jaw. A missing (NaN) sensor value adds nothing (that point
//! follows the jaw). A `lower_incisor` sensor translates the lower teeth
//! rigidly by its displacement; an `upper_incisor` one is a head reference
//! and moves nothing. Only the tongue vertices and the lower teeth change:
//! the skin is never touched.
//!
//! **Contact.** The speaker's palate is not the mesh's: a tongue tip raised
//! 13 mm for a /t/ went 3.8 mm into the ICT face's alveolar ridge. So a
//! moved tongue vertex is kept [`PALATE_CLEARANCE_M`] (1 mm) below the
//! palate over it: the lowest neutral vertex of the tongue's primitive
//! above the neutral tongue's highest vertex, in its [`PALATE_CELL_M`]
//! (2 mm) cell of (x, z).

use nalgebra::DMatrix;

use crate::geometry::nearest::KdTree;
use crate::animate::rig::{OffSkinKind, Rig};
use crate::corpus::sites::Site;
use crate::mesh::{CpuMesh, Primitive};
use super::{DeformError, components, wendland_c2};

/// Settings of the tongue search and its interpolation.
#[derive(Debug, Clone, PartialEq)]
pub struct TongueOptions {
    /// Wendland support radius of the tongue sensors (Euclidean, metres; default 0.030).
    pub support_radius_m: f64,
    /// Tongue vertices are farther than this from every tooth vertex (default 0.002).
    pub teeth_clearance_m: f64,
    /// How far behind the last lower tooth the tongue may reach (default 0.015).
    pub behind_teeth_m: f64,
    /// How far above the mouth line the tongue may reach (default 0.005).
    pub above_mouth_line_m: f64,
    /// Arc length from the tip along the midsagittal upper surface of the
    /// tip, blade, dorsum and root (default 0, 15, 30, 45 mm).
    pub arc_m: [f64; 4],
}

impl Default for TongueOptions {
    fn default() -> Self {
        TongueOptions {
            support_radius_m: 0.030,
            teeth_clearance_m: 0.002,
            behind_teeth_m: 0.015,
            above_mouth_line_m: 0.005,
            arc_m: [0.0, 0.015, 0.030, 0.045],
        }
    }
}

/// The tongue found in a mesh.
#[derive(Debug, Clone, PartialEq)]
pub struct Tongue {
    /// The primitive that holds it.
    pub primitive: usize,
    /// Its vertices, ascending.
    pub vertices: Vec<u32>,
    /// The midsagittal upper surface from the tip backwards: point and arc length (m).
    pub profile: Vec<([f32; 3], f64)>,
}

/// A tongue sensor tied to a tongue vertex.
#[derive(Debug, Clone, PartialEq)]
pub struct TongueTie {
    pub name: String,
    pub site: Site,
    /// Index of the sensor in [`Mouth::sensors`].
    pub sensor: usize,
    /// The tongue vertex (of [`Tongue::primitive`]).
    pub vertex: u32,
    /// Its neutral position (metres).
    pub point_m: [f32; 3],
}

/// One intraoral sensor of the rig.
#[derive(Debug, Clone, PartialEq)]
pub struct MouthSensor {
    pub name: String,
    pub site: Option<Site>,
    pub columns: [usize; 3],
    pub neutral: [f64; 3],
    /// Where the rig placed its neutral (mesh space, metres).
    pub position_m: [f64; 3],
}

/// The intraoral part of a deformation (see the module documentation).
#[derive(Debug, Clone, PartialEq)]
pub struct Mouth {
    pub sensors: Vec<MouthSensor>,
    pub tongue: Option<Tongue>,
    pub ties: Vec<TongueTie>,
    /// Per tongue vertex (in [`Tongue::vertices`] order), one weight per tie.
    weights: Vec<f32>,
    /// The lower incisor sensor, if any, and the lower-teeth vertices it moves.
    lower_incisor: Option<usize>,
    lower_teeth: Vec<(usize, Vec<u32>)>,
    /// `s R` of the rig's transform (row-major).
    linear: [[f64; 3]; 3],
    width: usize,
    /// What the builder decided (no tongue found, a sensor left untied, ...).
    pub notes: Vec<String>,
    /// The palate over the tongue: per [`PALATE_CELL_M`] cell of (x, z), the
    /// lowest neutral vertex of the tongue's primitive above the highest tongue vertex.
    palate: std::collections::HashMap<(i32, i32), f32>,
}

/// Cell size of the palate height map (metres).
pub const PALATE_CELL_M: f32 = 0.002;
/// How far below the palate the tongue is kept (metres).
pub const PALATE_CLEARANCE_M: f32 = 0.001;

fn palate_cell(q: [f32; 3]) -> (i32, i32) {
    ((q[0] / PALATE_CELL_M).floor() as i32, (q[2] / PALATE_CELL_M).floor() as i32)
}

fn is_teeth(name: &str) -> bool {
    let n = name.to_ascii_lowercase();
    n.contains("teeth") || n.contains("tooth")
}

/// Per teeth primitive, the vertices of its parts whose centroid is below `split_y`.
pub fn lower_teeth(mesh: &CpuMesh, split_y: f64) -> Vec<(usize, Vec<u32>)> {
    let mut out = Vec::new();
    for (pi, p) in mesh.primitives.iter().enumerate().filter(|(_, p)| is_teeth(&p.name)) {
        let comp = components(p);
        let n = comp.iter().max().map_or(0, |c| c + 1);
        let mut sum = vec![(0.0f64, 0usize); n];
        for (v, &c) in comp.iter().enumerate() {
            sum[c].0 += f64::from(p.positions_m[v][1]);
            sum[c].1 += 1;
        }
        let low: Vec<u32> = (0..p.vertex_count()).filter(|&v| sum[comp[v]].0 / (sum[comp[v]].1 as f64) < split_y).map(|v| v as u32).collect();
        if !low.is_empty() {
            out.push((pi, low));
        }
    }
    out
}

/// Finds the tongue of `mesh` (see the module documentation); `split_y` is
/// the mouth line (mesh y, metres), `skin` the skin primitive.
pub fn find_tongue(mesh: &CpuMesh, skin: usize, split_y: f64, opts: &TongueOptions) -> Option<Tongue> {
    let named = |p: &Primitive, k: &str| p.name.to_ascii_lowercase().contains(k);
    if let Some(pi) = mesh.primitives.iter().enumerate().position(|(i, p)| i != skin && named(p, "tongue") && !named(p, "gum") && p.vertex_count() > 0) {
        let p = &mesh.primitives[pi];
        let vertices: Vec<u32> = (0..p.vertex_count() as u32).collect();
        let profile = midline_profile(p, &vertices, midline_x(mesh, skin));
        return Some(Tongue { primitive: pi, vertices, profile });
    }
    let lower: Vec<[f32; 3]> =
        lower_teeth(mesh, split_y).iter().flat_map(|(pi, vs)| vs.iter().map(|&v| mesh.primitives[*pi].positions_m[v as usize])).collect();
    if lower.is_empty() {
        return None;
    }
    let all_teeth: Vec<[f32; 3]> = mesh.primitives.iter().filter(|p| is_teeth(&p.name)).flat_map(|p| p.positions_m.iter().copied()).collect();
    let teeth_tree = KdTree::new(&all_teeth, 0..all_teeth.len() as u32);
    let x0 = midline_x(mesh, skin);
    let (zmin, zmax) = lower.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), p| (a.min(p[2]), b.max(p[2])));
    // Half-width of the lower arch per 1 mm of depth.
    let bins = ((zmax - zmin) / 0.001).ceil().max(1.0) as usize + 1;
    let mut half = vec![0.0f32; bins];
    for p in &lower {
        let b = (((p[2] - zmin) / 0.001) as usize).min(bins - 1);
        half[b] = half[b].max((p[0] - x0).abs());
    }
    let half_at = |z: f32| {
        let b = (((z.clamp(zmin, zmax) - zmin) / 0.001) as usize).min(bins - 1);
        half[b.saturating_sub(1)..(b + 2).min(bins)].iter().copied().fold(0.0f32, f32::max)
    };
    let mut best: Option<(usize, Vec<u32>)> = None;
    for (pi, p) in mesh.primitives.iter().enumerate() {
        if pi == skin || !(named(p, "tongue") || named(p, "mouth")) {
            continue;
        }
        let cand: Vec<bool> = p
            .positions_m
            .iter()
            .map(|q| {
                let clear = teeth_tree.nearest(*q).is_some_and(|(_, d2)| f64::from(d2).sqrt() > opts.teeth_clearance_m);
                (q[0] - x0).abs() < half_at(q[2])
                    && q[2] < zmax
                    && f64::from(q[2]) > f64::from(zmin) - opts.behind_teeth_m
                    && f64::from(q[1]) < split_y + opts.above_mouth_line_m
                    && clear
            })
            .collect();
        let seed = (0..p.vertex_count())
            .filter(|&v| cand[v] && (p.positions_m[v][0] - x0).abs() < 0.0025)
            .max_by(|&a, &b| p.positions_m[a][1].total_cmp(&p.positions_m[b][1]));
        let Some(seed) = seed else { continue };
        let vertices = grow(p, &cand, seed);
        if best.as_ref().is_none_or(|(_, b)| vertices.len() > b.len()) {
            best = Some((pi, vertices));
        }
    }
    let (pi, vertices) = best?;
    let profile = midline_profile(&mesh.primitives[pi], &vertices, x0);
    Some(Tongue { primitive: pi, vertices, profile })
}

/// The x of the face's midline: the centre of the skin's bounds.
fn midline_x(mesh: &CpuMesh, skin: usize) -> f32 {
    mesh.primitives.get(skin).and_then(|p| p.bounds()).map_or(0.0, |b| b.center()[0])
}

/// The candidates connected to `seed` through candidate-only edges (vertices at one position welded).
fn grow(p: &Primitive, cand: &[bool], seed: usize) -> Vec<u32> {
    let n = p.vertex_count();
    let reps = crate::geometry::weld_representatives(&p.positions_m);
    let mut adj: Vec<Vec<u32>> = vec![Vec::new(); n];
    for t in p.triangles() {
        let t = t.map(|i| i as usize);
        if t.iter().any(|&i| i >= n) {
            continue;
        }
        for (a, b) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
            if cand[a] && cand[b] {
                adj[reps[a]].push(reps[b] as u32);
                adj[reps[b]].push(reps[a] as u32);
            }
        }
    }
    let mut seen = vec![false; n];
    let mut stack = vec![reps[seed]];
    seen[reps[seed]] = true;
    while let Some(v) = stack.pop() {
        for &w in &adj[v] {
            if !seen[w as usize] {
                seen[w as usize] = true;
                stack.push(w as usize);
            }
        }
    }
    (0..n).filter(|&v| cand[v] && seen[reps[v]]).map(|v| v as u32).collect()
}

/// The midsagittal upper surface (see the module documentation): every
/// 0.5 mm of depth from the front, the highest point where the vertical
/// line at `x0` meets a tongue triangle, with its arc length from the tip.
fn midline_profile(p: &Primitive, vertices: &[u32], x0: f32) -> Vec<([f32; 3], f64)> {
    let mut is_tongue = vec![false; p.vertex_count()];
    for &v in vertices {
        is_tongue[v as usize] = true;
    }
    let tris: Vec<[[f32; 3]; 3]> = p
        .triangles()
        .filter(|t| t.iter().all(|&i| is_tongue.get(i as usize).copied().unwrap_or(false)))
        .map(|t| t.map(|i| p.positions_m[i as usize]))
        .collect();
    let (zmin, zmax) = vertices.iter().map(|&v| p.positions_m[v as usize][2]).fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), z| (a.min(z), b.max(z)));
    let top_at = |z: f32| -> Option<f32> {
        let mut best: Option<f32> = None;
        for t in &tris {
            // Barycentric coordinates of (x0, z) in the triangle's xz projection.
            let (ax, az, bx, bz, cx, cz) = (t[0][0], t[0][2], t[1][0], t[1][2], t[2][0], t[2][2]);
            let det = (bx - ax) * (cz - az) - (cx - ax) * (bz - az);
            if det.abs() < 1e-12 {
                continue;
            }
            let u = ((x0 - ax) * (cz - az) - (cx - ax) * (z - az)) / det;
            let w = ((bx - ax) * (z - az) - (x0 - ax) * (bz - az)) / det;
            if u < 0.0 || w < 0.0 || u + w > 1.0 {
                continue;
            }
            let y = t[0][1] + u * (t[1][1] - t[0][1]) + w * (t[2][1] - t[0][1]);
            best = Some(best.map_or(y, |b: f32| b.max(y)));
        }
        best
    };
    let steps = ((zmax - zmin) / 0.0005).floor() as usize;
    let mut out: Vec<([f32; 3], f64)> = Vec::new();
    for k in 0..=steps {
        let z = zmax - k as f32 * 0.0005;
        let Some(y) = top_at(z) else { continue };
        let q = [x0, y, z];
        let s = out.last().map_or(0.0, |(a, s)| s + f64::from(((a[1] - y).powi(2) + (a[2] - z).powi(2)).sqrt()));
        out.push((q, s));
    }
    out
}

fn tongue_rank(site: Site) -> Option<usize> {
    match site {
        Site::TongueTip => Some(0),
        Site::TongueBlade => Some(1),
        Site::TongueDorsum => Some(2),
        Site::TongueRoot => Some(3),
        _ => None,
    }
}

impl Mouth {
    /// The intraoral sensors of `rig` tied to `mesh` (the rig's mesh);
    /// `split_y` is the mouth line (mesh y, metres).
    pub fn new(mesh: &CpuMesh, rig: &Rig, split_y: f64, opts: &TongueOptions) -> Result<Mouth, DeformError> {
        if !(opts.support_radius_m > 0.0 && opts.support_radius_m.is_finite()) {
            return Err(DeformError::Usage(format!("tongue support radius {} m must be positive", opts.support_radius_m)));
        }
        let sensors: Vec<MouthSensor> = rig
            .off_skin
            .iter()
            .filter(|m| m.kind == OffSkinKind::Intraoral)
            .map(|m| MouthSensor { name: m.name.clone(), site: m.site, columns: m.columns, neutral: m.neutral, position_m: m.position_m })
            .collect();
        let t = &rig.mesh_from_markers;
        let linear = [0, 1, 2].map(|i| [0, 1, 2].map(|j| t.scale * t.rotation[i][j]));
        let mut mouth = Mouth {
            sensors,
            tongue: None,
            ties: Vec::new(),
            weights: Vec::new(),
            lower_incisor: None,
            lower_teeth: Vec::new(),
            linear,
            width: rig.width,
            notes: Vec::new(),
            palate: Default::default(),
        };
        let wants_tongue = mouth.sensors.iter().any(|s| s.site.and_then(tongue_rank).is_some());
        mouth.lower_incisor = mouth.sensors.iter().position(|s| s.site == Some(Site::LowerIncisor));
        if mouth.lower_incisor.is_some() {
            mouth.lower_teeth = lower_teeth(mesh, split_y);
        }
        if !wants_tongue {
            return Ok(mouth);
        }
        let Some(tongue) = find_tongue(mesh, rig.skin_primitive, split_y, opts) else {
            mouth.notes.push("no tongue found in the mesh: the tongue sensors are drawn only".into());
            return Ok(mouth);
        };
        let p = &mesh.primitives[tongue.primitive];
        let length = tongue.profile.last().map_or(0.0, |x| x.1);
        for (si, s) in mouth.sensors.iter().enumerate() {
            let Some(rank) = s.site.and_then(tongue_rank) else { continue };
            let want = opts.arc_m[rank].min(length);
            let Some(&(at, _)) = tongue.profile.iter().min_by(|a, b| (a.1 - want).abs().total_cmp(&(b.1 - want).abs())) else { continue };
            // The tongue vertex nearest the surface point.
            let d2 = |v: u32| (0..3).map(|k| (p.positions_m[v as usize][k] - at[k]).powi(2)).sum::<f32>();
            let Some(vertex) = tongue.vertices.iter().copied().min_by(|&a, &b| d2(a).total_cmp(&d2(b))) else { continue };
            if let Some(other) = mouth.ties.iter().find(|t| t.vertex == vertex) {
                mouth.notes.push(format!("tongue sensor `{}` falls on the point of `{}`: drawn only", s.name, other.name));
                continue;
            }
            let site = s.site.expect("ranked");
            mouth.ties.push(TongueTie { name: s.name.clone(), site, sensor: si, vertex, point_m: p.positions_m[vertex as usize] });
        }
        mouth.weights = tongue_weights(p, &tongue.vertices, &mouth.ties, opts.support_radius_m)?;
        let mut in_tongue = vec![false; p.vertex_count()];
        for &v in &tongue.vertices {
            in_tongue[v as usize] = true;
        }
        let top = tongue.vertices.iter().map(|&v| p.positions_m[v as usize][1]).fold(f32::MIN, f32::max);
        for (v, q) in p.positions_m.iter().enumerate() {
            if !in_tongue[v] && q[1] > top {
                let e = mouth.palate.entry(palate_cell(*q)).or_insert(f32::MAX);
                *e = e.min(q[1]);
            }
        }
        mouth.tongue = Some(tongue);
        Ok(mouth)
    }

    /// The tongue vertices' weights per tie (one row of `ties.len()` per tongue vertex).
    pub fn weights(&self, tongue_index: usize) -> &[f32] {
        let k = self.ties.len();
        self.weights.get(tongue_index * k..(tongue_index + 1) * k).unwrap_or(&[])
    }

    /// Mesh-space displacement of every intraoral sensor in one frame row
    /// (NaN where the row has no value); `out` is resized.
    pub fn displacements_m_into(&self, row: &[f64], out: &mut Vec<[f32; 3]>) -> Result<(), DeformError> {
        if row.len() != self.width {
            return Err(DeformError::Usage(format!("a frame has {} values, the rig's rows have {}", row.len(), self.width)));
        }
        out.clear();
        for s in &self.sensors {
            let x = crate::animate::rig::marker_xyz(&s.columns, row);
            let d = [0, 1, 2].map(|k| x[k] - s.neutral[k]);
            let m = [0, 1, 2].map(|i| (self.linear[i][0] * d[0] + self.linear[i][1] * d[1] + self.linear[i][2] * d[2]) as f32);
            out.push(if m.iter().all(|v| v.is_finite()) { m } else { [f32::NAN; 3] });
        }
        Ok(())
    }

    /// Moves the tongue and the lower teeth in `positions` (one buffer per
    /// primitive, as the deformer left them) by the sensors' displacements
    /// `intraoral_m` (from [`Mouth::displacements_m_into`]); `neutral` gives
    /// each primitive's neutral positions.
    pub fn apply<'a>(&self, intraoral_m: &[[f32; 3]], neutral: &dyn Fn(usize) -> &'a [[f32; 3]], positions: &mut [Vec<[f32; 3]>]) -> Result<(), DeformError> {
        if intraoral_m.len() != self.sensors.len() {
            return Err(DeformError::Usage(format!("{} intraoral displacements for {} sensors", intraoral_m.len(), self.sensors.len())));
        }
        if let Some(li) = self.lower_incisor {
            let d = intraoral_m[li];
            if d.iter().all(|v| v.is_finite()) {
                for (pi, vs) in &self.lower_teeth {
                    let n0 = neutral(*pi);
                    for &v in vs {
                        let q = n0[v as usize];
                        positions[*pi][v as usize] = [q[0] + d[0], q[1] + d[1], q[2] + d[2]];
                    }
                }
            }
        }
        let Some(t) = &self.tongue else { return Ok(()) };
        if self.ties.is_empty() {
            return Ok(());
        }
        let n0 = neutral(t.primitive);
        let pos = &mut positions[t.primitive];
        let r: Vec<[f32; 3]> = self
            .ties
            .iter()
            .map(|tie| {
                let d = intraoral_m[tie.sensor];
                if !d.iter().all(|v| v.is_finite()) {
                    return [0.0; 3];
                }
                let (p, q) = (pos[tie.vertex as usize], n0[tie.vertex as usize]);
                [0, 1, 2].map(|k| d[k] - (p[k] - q[k]))
            })
            .collect();
        let k = self.ties.len();
        for (i, &v) in t.vertices.iter().enumerate() {
            let w = &self.weights[i * k..(i + 1) * k];
            let o = &mut pos[v as usize];
            for (wj, rj) in w.iter().zip(&r) {
                o[0] += wj * rj[0];
                o[1] += wj * rj[1];
                o[2] += wj * rj[2];
            }
            if let Some(&py) = self.palate.get(&palate_cell(*o)) {
                o[1] = o[1].min(py - PALATE_CLEARANCE_M);
            }
        }
        Ok(())
    }

    /// Where to draw each intraoral sensor: a tied one on its (moved)
    /// tongue point, the others at their placed neutral plus their
    /// displacement (their neutral where it is missing).
    pub fn sensors_m(&self, intraoral_m: &[[f32; 3]], positions: &[Vec<[f32; 3]>]) -> Vec<[f32; 3]> {
        (0..self.sensors.len())
            .map(|i| {
                if let (Some(t), Some(tie)) = (&self.tongue, self.ties.iter().find(|t| t.sensor == i)) {
                    if let Some(p) = positions.get(t.primitive).and_then(|p| p.get(tie.vertex as usize)) {
                        return *p;
                    }
                }
                let d = intraoral_m.get(i).copied().filter(|d| d.iter().all(|v| v.is_finite())).unwrap_or([0.0; 3]);
                let p = self.sensors[i].position_m;
                [p[0] as f32 + d[0], p[1] as f32 + d[1], p[2] as f32 + d[2]]
            })
            .collect()
    }
}

/// `W = φ(|v − t|) Φ⁻¹` per tongue vertex (exact at the ties).
fn tongue_weights(p: &Primitive, vertices: &[u32], ties: &[TongueTie], radius: f64) -> Result<Vec<f32>, DeformError> {
    let k = ties.len();
    if k == 0 {
        return Ok(Vec::new());
    }
    let dist = |a: [f32; 3], b: [f32; 3]| f64::from(((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt());
    let phi = DMatrix::from_fn(k, k, |i, j| wendland_c2(dist(ties[i].point_m, ties[j].point_m), radius));
    let inv = phi.try_inverse().ok_or_else(|| DeformError::Solve("the tongue interpolation system is singular".into()))?;
    let mut w = Vec::with_capacity(vertices.len() * k);
    for &v in vertices {
        let q = p.positions_m[v as usize];
        if let Some(i) = ties.iter().position(|t| t.vertex == v) {
            w.extend((0..k).map(|j| if j == i { 1.0f32 } else { 0.0 }));
            continue;
        }
        let f: Vec<f64> = ties.iter().map(|t| wendland_c2(dist(q, t.point_m), radius)).collect();
        w.extend((0..k).map(|j| (0..k).map(|i| f[i] * inv[(i, j)]).sum::<f64>() as f32));
    }
    Ok(w)
}
