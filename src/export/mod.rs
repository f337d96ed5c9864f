//! Motion out of talkface, for the tools of animators, mocap researchers
//! and Python users (`talkface export`):
//!
//! - [`gltf_anim`]: the face with its motion as a glTF 2.0 animation
//!   (morph targets and a `weights` channel) that any glTF viewer plays;
//! - [`arkit`]: ARKit blendshape curves, as Live Link Face's CSV and as
//!   Audio2Face's JSON;
//! - [`markers`]: marker trajectories as C3D, OpenSim's TRC and NPY.
//!
//! The video (mp4) is rendered, so it lives above the renderer
//! (`src/cli/render_cmd.rs` with [`crate::video`]), not here.

pub mod arkit;
pub mod gltf_anim;
pub mod job;
pub mod markers;

use std::path::PathBuf;

/// Errors of the exports.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    #[error("{}: {error}", path.display())]
    Io { path: PathBuf, error: std::io::Error },
    /// What was asked cannot be exported (the message says why).
    #[error("{0}")]
    Usage(String),
    #[error(transparent)]
    Mesh(#[from] crate::mesh::MeshError),
    #[error(transparent)]
    Animate(#[from] crate::animate::AnimateError),
    #[error(transparent)]
    Deform(#[from] crate::animate::deform::DeformError),
    #[error(transparent)]
    Rig(#[from] crate::animate::rig::RigError),
}

/// Face vectors over time, as a tracks CSV holds them: frames × columns in
/// the corpus's units and axes.
#[derive(Debug, Clone, PartialEq)]
pub struct Motion {
    pub columns: Vec<String>,
    /// The corpus's units (`mm`, `m`, `weight`, …).
    pub units: String,
    pub frame_rate_hz: f64,
    pub times_s: Vec<f64>,
    /// frames × columns, row-major.
    pub data: Vec<f64>,
    /// Where the motion came from (for the files' metadata).
    pub source: String,
}

impl Motion {
    pub fn frames(&self) -> usize {
        self.times_s.len()
    }
    pub fn row(&self, frame: usize) -> &[f64] {
        let w = self.columns.len();
        &self.data[frame * w..(frame + 1) * w]
    }
    /// Checks the shape: a whole number of rows, at least one frame, a
    /// positive finite rate.
    pub fn check(&self) -> Result<(), ExportError> {
        if self.frames() == 0 {
            return Err(ExportError::Usage("no frames to export".into()));
        }
        if self.data.len() != self.frames() * self.columns.len() {
            return Err(ExportError::Usage(format!(
                "{} values for {} frames of {} columns",
                self.data.len(),
                self.frames(),
                self.columns.len()
            )));
        }
        if !(self.frame_rate_hz.is_finite() && self.frame_rate_hz > 0.0) {
            return Err(ExportError::Usage(format!("frame rate {} Hz", self.frame_rate_hz)));
        }
        Ok(())
    }
}
