//! Morph mode: where the mesh has morph targets (ARKit-style blendshapes),
//! fit non-negative target weights to the markers each frame and blend the
//! targets, instead of interpolating the marker motion over the surface.
//!
//! The design matrix `A` (3M × T) holds each target's position delta at the
//! rig's M marker sites; a frame's weights minimise `|A w - d|²` over
//! `w ≥ 0` (Lawson–Hanson NNLS, [`super::nnls`]), `d` being the markers'
//! mesh-space displacements from their neutral positions. With
//! [`MorphFitOptions::clamp_to_unit`] the weights are then clipped to
//! `[0, 1]` (a clip after the fit, not a bounded fit). A small
//! [`MorphFitOptions::ridge`] (`λ |w|²`) steadies the fit when targets look
//! alike at the markers.

use super::DeformError;
use super::nnls::{NnlsSolver, normal_equations};
use crate::mesh::CpuMesh;
use crate::animate::rig::Rig;

/// Options of [`MorphFitter::new`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MorphFitOptions {
    /// Clip weights to at most 1 after the fit (default true).
    pub clamp_to_unit: bool,
    /// Ridge λ added to AᵀA, in m² (default 0).
    pub ridge: f64,
}

impl Default for MorphFitOptions {
    fn default() -> Self {
        MorphFitOptions { clamp_to_unit: true, ridge: 0.0 }
    }
}

/// One frame's fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MorphFit {
    /// RMS over markers of |A w - d| (metres), after any clipping.
    pub residual_rms_m: f64,
    /// NNLS subproblem solves.
    pub iterations: usize,
    /// False when the NNLS iteration limit stopped it.
    pub converged: bool,
}

/// Fits morph weights to marker displacements (see the module documentation).
#[derive(Debug, Clone)]
pub struct MorphFitter {
    markers: usize,
    targets: usize,
    /// 3M × T, column-major.
    design: Vec<f64>,
    gram: Vec<f64>,
    opts: MorphFitOptions,
    solver: NnlsSolver,
    b: Vec<f64>,
    atb: Vec<f64>,
    x: Vec<f64>,
}

impl MorphFitter {
    /// The design matrix of `mesh`'s targets at `rig`'s sites.
    pub fn new(mesh: &CpuMesh, rig: &Rig, opts: &MorphFitOptions) -> Result<MorphFitter, DeformError> {
        if !(opts.ridge >= 0.0 && opts.ridge.is_finite()) {
            return Err(DeformError::Usage(format!("ridge {} must be ≥ 0", opts.ridge)));
        }
        let skin = mesh
            .primitives
            .get(rig.skin_primitive)
            .ok_or_else(|| DeformError::Mesh(format!("the rig's skin primitive {} does not exist", rig.skin_primitive)))?;
        let t = mesh.target_names.len();
        if t == 0 || skin.targets.len() != t {
            return Err(DeformError::Mesh(format!(
                "morph mode needs morph targets on the skin primitive ({} names, {} on primitive {})",
                t,
                skin.targets.len(),
                rig.skin_primitive
            )));
        }
        if rig.is_empty() {
            return Err(DeformError::Usage("the rig has no markers".into()));
        }
        let m = rig.len();
        let rows = 3 * m;
        let mut design = vec![0.0; rows * t];
        for (ti, target) in skin.targets.iter().enumerate() {
            for (j, mk) in rig.markers.iter().enumerate() {
                let d = target.position_deltas_m.get(mk.vertex).ok_or_else(|| DeformError::Marker {
                    name: mk.name.clone(),
                    msg: format!(
                        "vertex {} has no delta in target `{}`: the rig was built on another mesh",
                        mk.vertex, mesh.target_names[ti]
                    ),
                })?;
                if d.iter().any(|v| !v.is_finite()) {
                    return Err(DeformError::Mesh(format!("target `{}` has a non-finite delta", mesh.target_names[ti])));
                }
                for k in 0..3 {
                    design[ti * rows + 3 * j + k] = f64::from(d[k]);
                }
            }
        }
        let (mut gram, _) = normal_equations(&design, rows, t, &vec![0.0; rows]);
        for i in 0..t {
            gram[i * t + i] += opts.ridge;
        }
        Ok(MorphFitter {
            markers: m,
            targets: t,
            design,
            gram,
            opts: *opts,
            solver: NnlsSolver::new(t),
            b: vec![0.0; rows],
            atb: vec![0.0; t],
            x: vec![0.0; t],
        })
    }

    /// Number of morph targets (length of a weights slice).
    pub fn targets(&self) -> usize {
        self.targets
    }

    /// The design matrix, 3M × T column-major: entry `(3 j + k, t)` is
    /// coordinate k of target t's delta at marker j's site.
    pub fn design_matrix(&self) -> &[f64] {
        &self.design
    }

    /// Fits the weights of one frame into `weights_out` (one per target),
    /// allocation-free.
    pub fn fit(&mut self, displacements_m: &[[f32; 3]], weights_out: &mut [f32]) -> Result<MorphFit, DeformError> {
        if displacements_m.len() != self.markers {
            return Err(DeformError::Usage(format!("{} displacements for {} markers", displacements_m.len(), self.markers)));
        }
        if weights_out.len() != self.targets {
            return Err(DeformError::Usage(format!("{} weights for {} morph targets", weights_out.len(), self.targets)));
        }
        if displacements_m.iter().flatten().any(|v| !v.is_finite()) {
            return Err(DeformError::Usage("a displacement is not finite".into()));
        }
        let rows = 3 * self.markers;
        for (b, d) in self.b.chunks_exact_mut(3).zip(displacements_m) {
            for (bk, dk) in b.iter_mut().zip(d) {
                *bk = f64::from(*dk);
            }
        }
        for t in 0..self.targets {
            self.atb[t] = self.design[t * rows..(t + 1) * rows].iter().zip(&self.b).map(|(a, b)| a * b).sum();
        }
        let report = self
            .solver
            .solve_normal(&self.gram, &self.atb, &mut self.x)
            .ok_or_else(|| DeformError::Usage("NNLS buffers do not match".into()))?;
        if self.opts.clamp_to_unit {
            for x in &mut self.x {
                *x = x.min(1.0);
            }
        }
        let mut sq = 0.0;
        for r in 0..rows {
            let fit: f64 = (0..self.targets).map(|t| self.design[t * rows + r] * self.x[t]).sum();
            sq += (fit - self.b[r]).powi(2);
        }
        for (o, x) in weights_out.iter_mut().zip(&self.x) {
            *o = *x as f32;
        }
        Ok(MorphFit { residual_rms_m: (sq / self.markers as f64).sqrt(), iterations: report.iterations, converged: report.converged })
    }

    /// Blends `mesh`'s targets with `weights` into one position buffer per
    /// primitive ([`crate::mesh::Primitive::morph_positions_into`]).
    pub fn apply(mesh: &CpuMesh, weights: &[f32], out_positions: &mut [Vec<[f32; 3]>]) -> Result<(), DeformError> {
        if weights.len() != mesh.target_names.len() {
            return Err(DeformError::Usage(format!("{} weights for {} morph targets", weights.len(), mesh.target_names.len())));
        }
        if out_positions.len() != mesh.primitives.len() {
            return Err(DeformError::Usage(format!("{} position buffers for {} primitives", out_positions.len(), mesh.primitives.len())));
        }
        for (p, out) in mesh.primitives.iter().zip(out_positions.iter_mut()) {
            p.morph_positions_into(weights, out);
        }
        Ok(())
    }
}
