//! What the viewer shows, computed by the core: one utterance's audio, its
//! measured trajectories (when there are tracks), every estimator's
//! trajectories and scores, and the test set's Table 3.

pub mod figure;
pub mod notices;

use std::path::{Path, PathBuf};

use nalgebra::DMatrix;

use crate::audio::Signal;
use crate::corpus::{Corpus, HoldOut, Role, Track};
use crate::eval::{self, EstimatorResult, UtteranceScore};
use crate::features::FrameTimes;
use crate::model::{Estimator, FaceModel, RegionInfo, SourceInfo};
use crate::pipeline;

/// One estimator's trajectories and (with measured tracks) scores.
#[derive(Debug, Clone, PartialEq)]
pub struct Estimate {
    pub estimator: Estimator,
    /// frames × columns.
    pub data: DMatrix<f64>,
    pub score: Option<UtteranceScore>,
}

/// One utterance ready to show.
#[derive(Debug, Clone)]
pub struct UtteranceView {
    pub id: String,
    pub speaker: Option<String>,
    pub role: Option<Role>,
    pub audio_path: PathBuf,
    pub audio: Signal,
    /// Frame rate (Hz) and centres (s) of the trajectories.
    pub frame_rate_hz: f64,
    pub times_s: Vec<f64>,
    pub columns: Vec<String>,
    pub sources: Vec<SourceInfo>,
    pub regions: Vec<RegionInfo>,
    /// frames × columns, NaN where not measured.
    pub measured: Option<DMatrix<f64>>,
    pub estimates: Vec<Estimate>,
    /// How the face view places the markers: a corpus's `units`,
    /// `orientation` and `[markers]` (FORMAT.md v1.1); default without one.
    pub marker_units: Option<String>,
    pub rig_options: crate::animate::rig::RigOptions,
    /// A blendshape corpus's `[blendshapes]` table (channel -> morph target).
    pub blendshapes: std::collections::BTreeMap<String, crate::corpus::blendshapes::Override>,
}

#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    #[error(transparent)]
    Pipeline(#[from] pipeline::PipelineError),
    #[error(transparent)]
    Corpus(#[from] crate::corpus::CorpusError),
    #[error(transparent)]
    Feature(#[from] crate::features::FeatureError),
    #[error("{0}")]
    Other(String),
}

fn track_matrix(track: &Track, columns: &[String]) -> Result<DMatrix<f64>, SessionError> {
    let idx: Vec<usize> = columns
        .iter()
        .map(|c| {
            track.columns.iter().position(|d| d == c).ok_or_else(|| {
                SessionError::Other(format!("{}: has no column `{c}` that the model needs", track.path.display()))
            })
        })
        .collect::<Result<_, _>>()?;
    Ok(DMatrix::from_fn(track.frames(), columns.len(), |r, j| track.row(r)[idx[j]]))
}

impl UtteranceView {
    /// Estimates of `model` from `audio` (and, when given, the measured
    /// `track` interpolated to the model's frames, with scores).
    pub fn build(
        id: &str,
        audio_path: &Path,
        audio: Signal,
        model: Option<&FaceModel>,
        track: Option<&Track>,
        speaker: Option<String>,
        role: Option<Role>,
    ) -> Result<Self, SessionError> {
        let (frame_rate_hz, times_s, columns, sources, regions) = match (model, track) {
            (Some(m), _) => {
                let times = m.meta.features.fixed_times(audio.duration_secs());
                (m.meta.features.frame_rate_hz, times, m.meta.columns.clone(), m.meta.sources.clone(), m.meta.regions.clone())
            }
            (None, Some(t)) => {
                let sources = t.sources.iter().map(|s| SourceInfo { name: s.name.clone(), columns: s.columns.clone() }).collect();
                let n = t.frames();
                let rate = if n > 1 { (n - 1) as f64 / (t.times_s[n - 1] - t.times_s[0]) } else { 60.0 };
                (rate, t.times_s.clone(), t.columns.clone(), sources, Vec::new())
            }
            (None, None) => return Err(SessionError::Other(format!("{}: nothing to show without a model or tracks", audio_path.display()))),
        };
        let measured = match track {
            Some(t) => Some(track_matrix(&t.resample_at(&times_s), &columns)?),
            None => None,
        };
        let mut estimates = Vec::new();
        if let Some(m) = model {
            let f = crate::features::features_of(&audio, &m.meta.features, &FrameTimes::Given(times_s.clone()))
                .map_err(|error| pipeline::PipelineError::Feature { path: audio_path.to_owned(), error })?;
            let inputs = DMatrix::from_row_slice(f.frames(), f.dims(), &f.data);
            for est in m.estimators() {
                let data = pipeline::estimate(m, &inputs, est)?;
                let score = measured.as_ref().map(|meas| eval::score_utterance(id, meas, &data, &regions));
                estimates.push(Estimate { estimator: est, data, score });
            }
        }
        Ok(Self {
            id: id.to_string(),
            speaker,
            role,
            audio_path: audio_path.to_owned(),
            audio,
            frame_rate_hz,
            times_s,
            columns,
            sources,
            regions,
            measured,
            estimates,
            marker_units: None,
            rig_options: crate::animate::rig::RigOptions::default(),
            blendshapes: Default::default(),
        })
    }

    /// An utterance of a corpus, with the model's estimates.
    pub fn from_corpus(corpus: &Corpus, id: &str, model: Option<&FaceModel>, hold_out: HoldOut) -> Result<Self, SessionError> {
        let (i, u) = corpus
            .utterances
            .iter()
            .enumerate()
            .find(|(_, u)| u.id == id)
            .ok_or_else(|| SessionError::Other(format!("{}: no utterance `{id}`", corpus.manifest_path.display())))?;
        let role = corpus.split(hold_out)[i];
        let audio = corpus.load_audio(u, 0)?;
        let track = corpus.load_track(u)?;
        let mut view = Self::build(id, &u.audio_path, audio, model, Some(&track), Some(u.speaker.clone()), Some(role))?;
        view.marker_units = Some(corpus.units.clone());
        view.rig_options = crate::animate::rig::RigOptions::for_corpus(corpus);
        view.blendshapes = corpus.blendshapes.clone();
        Ok(view)
    }

    /// Audio alone: the estimates only.
    pub fn from_audio(path: &Path, model: &FaceModel) -> Result<Self, SessionError> {
        let audio = crate::audio::read_wav(path, 0).map_err(crate::features::FeatureError::from)?;
        let id = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        Self::build(&id, path, audio, Some(model), None, None, None)
    }

    pub fn duration_secs(&self) -> f64 {
        self.audio.duration_secs()
    }

    pub fn frames(&self) -> usize {
        self.times_s.len()
    }

    /// The frame shown at `t` seconds (nearest, clamped).
    pub fn frame_at(&self, t: f64) -> usize {
        if self.times_s.is_empty() {
            return 0;
        }
        let k = (t * self.frame_rate_hz).round();
        (k.max(0.0) as usize).min(self.times_s.len() - 1)
    }

    pub fn estimate(&self, est: Estimator) -> Option<&Estimate> {
        self.estimates.iter().find(|e| e.estimator == est)
    }

    pub fn column(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c == name)
    }
}

/// Table 3 over a speaker's held-out takes (for the "whole test set" bars).
pub fn test_set_scores(corpus: &Corpus, model: &FaceModel, hold_out: HoldOut) -> Result<Vec<EstimatorResult>, SessionError> {
    let (report, _) = pipeline::evaluate_model(model, &corpus.manifest_path, corpus, hold_out)?;
    Ok(report.results)
}
