//! The per-frame pipeline: samples in (one channel, at the source rate),
//! features and face frames out, one frame at a time.
//!
//! 1. [`StreamFrontEnd`]: the streaming resampler, pre-emphasis and each
//!    frame analysed as soon as its window is complete — the code of
//!    `talkface features` and `predict`, so the features are theirs bit
//!    for bit.
//! 2. The estimator on a window of feature frames around the frame: the
//!    frame alone (the paper's nets, the linear map), ±k frames (ridge,
//!    MLP: indices clamped at the stream's ends, as `features::context`
//!    stacks a whole utterance), or the TCN's ±R receptive field. With
//!    [`LatencyMode::Quality`] the frame waits for its k (R) future frames,
//!    so every estimate is the offline one; with [`LatencyMode::Low`] it is
//!    made at once, the future frames replaced by the current one (as at
//!    the end of an utterance).
//! 3. The causal low-pass ([`CausalLowpass`], the model's cut-off and
//!    order), or none.

use std::collections::VecDeque;
use std::sync::Arc;

use nalgebra::DMatrix;

use super::{LatencyMode, LiveError};
use crate::features::{FrameTimes, StreamFrontEnd};
use crate::model::{Estimator, FaceModel};
use crate::smooth::{CausalLowpass, CausalState, SmoothMode};

/// One frame's features.
#[derive(Debug, Clone, PartialEq)]
pub struct FeatureFrame {
    pub index: usize,
    pub time_s: f64,
    pub values: Vec<f64>,
}

/// One face frame: the model's columns (markers, channels) at `time_s`.
#[derive(Debug, Clone, PartialEq)]
pub struct FaceFrame {
    pub index: usize,
    pub time_s: f64,
    pub values: Vec<f64>,
}

/// What a push produced.
#[derive(Debug, Default)]
pub struct Output {
    pub features: Vec<FeatureFrame>,
    pub faces: Vec<FaceFrame>,
}

impl Output {
    pub fn clear(&mut self) {
        self.features.clear();
        self.faces.clear();
    }
}

/// Which window of feature frames an estimate reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Window {
    /// Frames t−k..t+k, indices clamped to the frames there are (always
    /// 2k + 1 rows: what `features::context::stack` sees).
    Clamped(usize),
    /// Frames max(0, t−R)..min(last, t+R): the TCN pads at the ends itself.
    Truncated(usize),
}

impl Window {
    fn half(self) -> usize {
        match self {
            Window::Clamped(k) | Window::Truncated(k) => k,
        }
    }
}

/// Samples → features → estimates → smoothed face frames.
pub struct FramePipeline {
    model: Arc<FaceModel>,
    estimator: Estimator,
    window: Window,
    latency: LatencyMode,
    front: Option<StreamFrontEnd>,
    /// Feature rows from frame `first` on.
    history: VecDeque<FeatureFrame>,
    /// Next feature frame and next face frame.
    next_feature: usize,
    next_face: usize,
    smoother: Option<CausalLowpass>,
    states: Vec<CausalState>,
    fresh: Vec<(f64, Vec<f64>)>,
}

impl FramePipeline {
    /// A pipeline for `estimator` of `model` on samples at `source_rate_hz`.
    pub fn new(model: Arc<FaceModel>, estimator: Estimator, latency: LatencyMode, smooth: SmoothMode, source_rate_hz: u32) -> Result<Self, LiveError> {
        let features = &model.meta.features;
        if features.deltas {
            return Err(LiveError::Unsupported(format!(
                "the model's features ({}) have deltas, which need 2 frames of look-ahead; live does not compute them",
                features.label()
            )));
        }
        if !model.estimators().contains(&estimator) {
            return Err(LiveError::Unsupported(format!(
                "the model has no `{}` estimator (it has: {})",
                estimator.name(),
                Estimator::names(&model.estimators())
            )));
        }
        let window = match estimator {
            Estimator::Tcn => Window::Truncated(estimator.context_frames(&model.params)),
            e if e.uses_context() => Window::Clamped(model.params.context),
            _ => Window::Clamped(0),
        };
        let smoother = match (smooth, model.params.smoothing.cutoff_hz) {
            (SmoothMode::ZeroPhase, _) => {
                return Err(LiveError::Unsupported("the zero-phase smoother needs the whole utterance: live smooths causally (or not)".into()));
            }
            (SmoothMode::Causal, Some(hz)) => Some(CausalLowpass::butterworth(model.params.smoothing.order, hz, features.frame_rate_hz)?),
            _ => None,
        };
        let front = StreamFrontEnd::new(features, source_rate_hz, FrameTimes::Fixed)?;
        let columns = model.meta.columns.len();
        Ok(FramePipeline {
            model,
            estimator,
            window,
            latency,
            front: Some(front),
            history: VecDeque::new(),
            next_feature: 0,
            next_face: 0,
            smoother,
            states: vec![CausalState::default(); columns],
            fresh: Vec::new(),
        })
    }

    /// Future feature frames a face frame waits for (0 with low latency).
    pub fn look_ahead_frames(&self) -> usize {
        match self.latency {
            LatencyMode::Quality => self.window.half(),
            LatencyMode::Low => 0,
        }
    }

    /// Frames the estimator would look ahead with [`LatencyMode::Quality`].
    pub fn estimator_look_ahead_frames(&self) -> usize {
        self.window.half()
    }

    /// The smoother's group delay at 0 Hz (seconds; 0 without one).
    pub fn smoother_delay_secs(&self) -> f64 {
        let rate = self.model.meta.features.frame_rate_hz;
        self.smoother.as_ref().map_or(0.0, |s| s.group_delay_samples(0.0, rate) / rate)
    }

    pub fn model(&self) -> &FaceModel {
        &self.model
    }

    pub fn estimator(&self) -> Estimator {
        self.estimator
    }

    /// Takes the next samples; the features and face frames they complete
    /// are appended to `out`.
    pub fn push(&mut self, samples: &[f32], out: &mut Output) -> Result<(), LiveError> {
        let front = self.front.as_mut().ok_or_else(|| LiveError::Source("samples pushed after the end".into()))?;
        let fresh = &mut self.fresh;
        front.push::<LiveError, _>(samples, &mut |t, row| {
            fresh.push((t, row.to_vec()));
            Ok(())
        })?;
        self.take_fresh(out, false)
    }

    /// Ends the stream: the last frames (zero-padded past the end, as
    /// offline) and every face frame still waiting for look-ahead.
    pub fn finish(&mut self, out: &mut Output) -> Result<(), LiveError> {
        if let Some(front) = self.front.take() {
            let fresh = &mut self.fresh;
            front.finish::<LiveError, _>(&mut |t, row| {
                fresh.push((t, row.to_vec()));
                Ok(())
            })?;
        }
        self.take_fresh(out, true)
    }

    fn take_fresh(&mut self, out: &mut Output, ended: bool) -> Result<(), LiveError> {
        let fresh = std::mem::take(&mut self.fresh);
        for (time_s, values) in fresh {
            let index = self.next_feature;
            self.next_feature += 1;
            let frame = FeatureFrame { index, time_s, values };
            out.features.push(frame.clone());
            self.history.push_back(frame);
            while self.next_face + self.look_ahead_frames() <= index {
                self.emit_face(index, out)?;
            }
        }
        if ended {
            while self.next_face < self.next_feature {
                self.emit_face(self.next_feature - 1, out)?;
            }
        }
        Ok(())
    }

    /// Estimates face frame `next_face` with the feature frames up to
    /// `last`, smooths it and drops the history no later frame needs.
    fn emit_face(&mut self, last: usize, out: &mut Output) -> Result<(), LiveError> {
        let t = self.next_face;
        let half = self.window.half();
        // Low latency: the future is the current frame.
        let last = if self.latency == LatencyMode::Low { last.min(t) } else { last };
        let first = self.history.front().map_or(0, |f| f.index);
        let row_of = |i: usize| &self.history[i - first];
        let (indices, pick): (Vec<usize>, usize) = match self.window {
            Window::Clamped(k) => ((0..=2 * k).map(|j| (t + j).saturating_sub(k).min(last)).collect(), k),
            Window::Truncated(r) => {
                let lo = t.saturating_sub(r);
                ((lo..=(t + r).min(last)).collect(), t - lo)
            }
        };
        let dims = row_of(t).values.len();
        let inputs = DMatrix::from_fn(indices.len(), dims, |r, c| row_of(indices[r]).values[c]);
        let x = self.model.recover(&inputs, self.estimator)?;
        let mut values: Vec<f64> = x.row(pick).iter().copied().collect();
        if let Some(s) = &self.smoother {
            for (v, state) in values.iter_mut().zip(&mut self.states) {
                *v = s.step(state, *v);
            }
        }
        out.faces.push(FaceFrame { index: t, time_s: row_of(t).time_s, values });
        self.next_face += 1;
        while self.history.front().is_some_and(|f| f.index + half < self.next_face) {
            self.history.pop_front();
        }
        Ok(())
    }
}
