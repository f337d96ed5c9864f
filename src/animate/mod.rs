//! Face vectors to a posed mesh: the rig turns a frame of marker
//! coordinates (a model's or corpus's columns) into mesh-space
//! displacements and marker positions, and the deformer moves the mesh
//! (or, in morph mode, fitted non-negative blendshape weights do).

pub mod blendshapes;
pub mod deform;
pub mod rig;

use crate::animate::deform::{DeformError, DeformOptions, Deformer, MorphFitOptions, MorphFitter};
use crate::mesh::io::landmarks::Landmarks;
use crate::animate::rig::{MarkerLayout, Rig, RigError, RigOptions, RigState};
use crate::mesh::CpuMesh;

/// How markers move the mesh.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DeformMode {
    /// Scattered-data interpolation of the marker displacements (any mesh).
    #[default]
    Markers,
    /// Non-negative blendshape weights fitted to the markers (meshes with morph targets).
    Morph,
}

#[derive(Debug, thiserror::Error)]
pub enum AnimateError {
    #[error(transparent)]
    Rig(#[from] RigError),
    #[error(transparent)]
    Deform(#[from] DeformError),
    #[error("morph mode needs a mesh with morph targets; this one has none")]
    NoTargets,
}

/// One posed frame: per-primitive positions and normals, and the markers.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Pose {
    pub positions: Vec<Vec<[f32; 3]>>,
    pub normals: Vec<Vec<[f32; 3]>>,
    pub markers_m: Vec<[f32; 3]>,
    pub displacements_m: Vec<[f32; 3]>,
    /// The intraoral sensors (tongue, incisors), as the deformer's
    /// [`crate::animate::deform::Mouth::sensors`]: their displacements and
    /// where they are drawn (on the tongue where tied to it).
    pub intraoral_displacements_m: Vec<[f32; 3]>,
    pub intraoral_m: Vec<[f32; 3]>,
}

/// A mesh rigged to a marker layout.
pub struct Animator {
    pub mesh: CpuMesh,
    pub rig: Rig,
    pub deformer: Deformer,
    morph: Option<MorphFitter>,
    pub mode: DeformMode,
    weights: Vec<f32>,
}

impl Animator {
    /// Rigs `mesh` to `layout` (neutral positions `neutral`, marker units)
    /// with `landmarks` when given (see [`Rig::new`]).
    pub fn new(mesh: CpuMesh, layout: &MarkerLayout, neutral: &[[f64; 3]], landmarks: Option<&Landmarks>, mode: DeformMode) -> Result<Self, AnimateError> {
        Self::with_options(mesh, layout, neutral, landmarks, mode, &RigOptions::default())
    }

    /// [`Animator::new`] with rig options (a corpus's `orientation` and
    /// `[markers]`: [`RigOptions::for_corpus`]).
    pub fn with_options(
        mesh: CpuMesh,
        layout: &MarkerLayout,
        neutral: &[[f64; 3]],
        landmarks: Option<&Landmarks>,
        mode: DeformMode,
        rig_options: &RigOptions,
    ) -> Result<Self, AnimateError> {
        let rig = Rig::new(layout, neutral, &mesh, landmarks, rig_options)?;
        Self::from_rig(mesh, rig, mode)
    }

    /// An animator for a rig built already (for `mesh`).
    pub fn from_rig(mesh: CpuMesh, rig: Rig, mode: DeformMode) -> Result<Self, AnimateError> {
        let deformer = Deformer::new(&mesh, &rig, &DeformOptions::default())?;
        let morph = match mode {
            DeformMode::Morph => {
                if mesh.target_names.is_empty() {
                    return Err(AnimateError::NoTargets);
                }
                Some(MorphFitter::new(&mesh, &rig, &MorphFitOptions::default())?)
            }
            DeformMode::Markers => None,
        };
        let weights = vec![0.0; mesh.target_names.len()];
        Ok(Self { mesh, rig, deformer, morph, mode, weights })
    }

    /// A fresh per-stream state (NaN fallback) for [`Animator::pose_into`].
    pub fn state(&self) -> RigState {
        RigState::new(&self.rig)
    }

    /// Poses the mesh for one frame row (the layout's width).
    pub fn pose_into(&mut self, row: &[f64], state: &mut RigState, pose: &mut Pose) -> Result<(), AnimateError> {
        let n = self.rig.len();
        pose.markers_m.resize(n, [0.0; 3]);
        pose.displacements_m.resize(n, [0.0; 3]);
        self.rig.pose_m_into(row, state, Some(&mut pose.displacements_m), Some(&mut pose.markers_m))?;
        let prims = self.mesh.primitives.len();
        pose.positions.resize(prims, Vec::new());
        pose.normals.resize(prims, Vec::new());
        match &mut self.morph {
            None => {
                let mouth = self.deformer.mouth();
                mouth.displacements_m_into(row, &mut pose.intraoral_displacements_m)?;
                self.deformer.apply_frame(&pose.displacements_m, &pose.intraoral_displacements_m, &mut pose.positions, &mut pose.normals)?;
                pose.intraoral_m = mouth.sensors_m(&pose.intraoral_displacements_m, &pose.positions);
            }
            Some(fitter) => {
                fitter.fit(&pose.displacements_m, &mut self.weights)?;
                for (i, p) in self.mesh.primitives.iter().enumerate() {
                    p.morph_positions_into(&self.weights, &mut pose.positions[i]);
                    p.morph_normals_into(&self.weights, &pose.positions[i], &mut pose.normals[i]);
                }
                // Morph targets have no tongue: the sensors are drawn where placed.
                let mouth = self.deformer.mouth();
                mouth.displacements_m_into(row, &mut pose.intraoral_displacements_m)?;
                pose.intraoral_m = mouth.sensors_m(&pose.intraoral_displacements_m, &[]);
            }
        }
        Ok(())
    }

    /// The morph weights of the last morph-mode frame.
    pub fn morph_weights(&self) -> &[f32] {
        &self.weights
    }
}
