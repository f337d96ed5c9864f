//! Live input: speech in, face frames out, one frame at a time, with the
//! latency measured.
//!
//! ```text
//! source callback ──BlockSink──▶ lock-free rings (samples, block stamps)
//!   ──Session::poll──▶ FramePipeline: StreamFrontEnd (resampler, frames as
//!   their 50 ms window completes) → estimator → causal low-pass → FaceFrame
//! ```
//!
//! * [`source`]: the [`InputSource`] trait (blocks of interleaved f32 from
//!   the source's own thread), [`WavSource`] (a WAV at real-time pace or as
//!   fast as the pipeline takes it) and the callback side [`BlockSink`]
//!   (chosen channel into the ring, no allocation, no lock; overruns counted).
//! * [`ring`]: the single-producer single-consumer ring.
//! * [`pipeline`]: [`FramePipeline`], the same front end as `talkface
//!   features` / `predict`, the estimator per frame, the causal smoother.
//! * [`session`]: a running source and pipeline, with per-frame timing
//!   ([`LiveReport`]).
//! * [`record`]: a session saved as a corpus folder.
//! * `device` (feature `playback`): audio input devices through cpal.
//!
//! # Latency
//! The face frame at time t shows the sound at t. Its latency is the time
//! from the arrival of the sample at t (the wall-clock instant its block
//! reached the program) to the frame being ready to draw, plus the
//! smoother's delay (the smoothed motion at t is the motion of t − τ, τ its
//! group delay at low frequencies). Its parts: algorithmic, half the
//! analysis frame (the window's second half must arrive: 25 ms), the
//! estimator's look-ahead (k frames of context, k / rate; 0 with
//! [`LatencyMode::Low`]) and τ; and what the implementation adds: waiting
//! for the block holding the window's last sample (up to one block), the
//! resampler's half kernel, polling, and the compute of the frame.

pub mod pipeline;
pub mod record;
pub mod ring;
pub mod session;
pub mod source;

#[cfg(feature = "playback")]
pub mod device;

use nalgebra::DMatrix;

use crate::model::{Estimator, FaceModel, ModelError};
use crate::smooth::{CausalLowpass, SmoothError, SmoothMode};
pub use pipeline::{FaceFrame, FeatureFrame, FramePipeline, Output};
pub use session::{LiveReport, Session};
pub use source::{BlockSink, InputFormat, InputSource, Pace, Running, SourceStatus, WavSource};

/// Errors of the live path.
#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    #[error(transparent)]
    Audio(#[from] crate::audio::AudioError),
    #[error(transparent)]
    Feature(#[from] crate::features::FeatureError),
    #[error(transparent)]
    Model(#[from] ModelError),
    #[error(transparent)]
    Smooth(#[from] SmoothError),
    #[error(transparent)]
    Pipeline(#[from] crate::pipeline::PipelineError),
    /// What the live path cannot do with this model or setting.
    #[error("{0}")]
    Unsupported(String),
    /// No input device, a device that failed, a source that cannot start.
    #[error("{0}")]
    Source(String),
    #[error("{path}: {msg}")]
    Record { path: std::path::PathBuf, msg: String },
}

/// Look-ahead of the context estimators.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LatencyMode {
    /// Wait for the estimator's k future frames: the offline estimates.
    #[default]
    Quality,
    /// No look-ahead: the future frames are taken equal to the current one
    /// (as at the end of an utterance), estimates made at once.
    Low,
}

/// The offline estimates the live path reproduces: the model's recovered
/// trajectories of the whole utterance, then the causal low-pass
/// ([`SmoothMode::Causal`], at the model's cut-off and order) or none. For
/// [`SmoothMode::ZeroPhase`] this is [`crate::pipeline::estimate`].
pub fn estimate_offline(model: &FaceModel, inputs: &DMatrix<f64>, estimator: Estimator, mode: SmoothMode) -> Result<DMatrix<f64>, LiveError> {
    if mode == SmoothMode::ZeroPhase {
        return Ok(crate::pipeline::estimate(model, inputs, estimator)?);
    }
    let mut x = model.recover(inputs, estimator)?;
    if let (SmoothMode::Causal, Some(hz)) = (mode, model.params.smoothing.cutoff_hz) {
        let f = CausalLowpass::butterworth(model.params.smoothing.order, hz, model.meta.features.frame_rate_hz)?;
        let mut out = vec![0.0; x.nrows()];
        for mut col in x.column_iter_mut() {
            let input: Vec<f64> = col.iter().copied().collect();
            f.apply(&input, &mut out);
            col.copy_from_slice(&out);
        }
    }
    Ok(x)
}
