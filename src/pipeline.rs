//! The paper's experiment, end to end: corpus + front end → per-speaker
//! training sets → models → recovered, smoothed trajectories → Table 3.
//!
//! Frames: features at the fixed rate of the feature settings
//! (t = k / rate while t < the audio's duration); tracks are linearly
//! interpolated to those times (see [`Track::resample_at`]). The CLI's
//! `train` and `eval` set that rate to the corpus frame rate unless told
//! otherwise: one feature frame per face frame, as in the paper (whose face
//! ran at 60 Hz).
//!
//! Per speaker: a face-vector column with no value in any of the speaker's
//! training utterances (a sensor that speaker did not wear), or constant over
//! all of them, is dropped for that speaker (with a warning); a region left
//! without columns is not scored. Training uses the frames of the training
//! utterances where every kept column has a value; scoring uses, per
//! coordinate, the frames where it was measured.

use std::path::Path;

use nalgebra::DMatrix;
use rayon::prelude::*;

use crate::audio::Signal;
use crate::corpus::{Corpus, CorpusError, Folds, HoldOut, Role, Track, Utterance};
use crate::eval::{self, EstimatorResult, FoldDetail, Report, UtteranceScore};
use crate::features::{self, FeatureConfig, FeatureError, Features, FrameTimes};
use crate::model::{DataMeta, Estimator, FaceModel, ModelError, Progress, RegionInfo, Sequence, Smoothing, SourceInfo, Step, TakeFrames, TrainParams, TrainSet};
use crate::smooth::{SmoothError, ZeroPhaseLowpass};

#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    #[error(transparent)]
    Corpus(#[from] CorpusError),
    #[error("{path}: {error}")]
    Feature { path: std::path::PathBuf, error: FeatureError },
    #[error(transparent)]
    Model(#[from] ModelError),
    #[error(transparent)]
    Smooth(#[from] SmoothError),
    #[error("{0}")]
    Data(String),
}

/// One utterance at the feature frames.
#[derive(Debug, Clone)]
pub struct UtteranceData {
    pub id: String,
    pub sentence: String,
    pub take: u32,
    pub role: Role,
    pub times_s: Vec<f64>,
    /// frames × feature dims.
    pub inputs: DMatrix<f64>,
    /// frames × the speaker's kept columns, NaN = not measured.
    pub measured: DMatrix<f64>,
}

/// A speaker's utterances, restricted to the columns that speaker has.
#[derive(Debug, Clone)]
pub struct SpeakerData {
    /// Corpus, speaker, features and the face-vector layout.
    pub meta: DataMeta,
    pub utterances: Vec<UtteranceData>,
    /// Dropped columns and the like, for the user.
    pub warnings: Vec<String>,
}

fn to_matrix(f: &Features) -> DMatrix<f64> {
    DMatrix::from_row_slice(f.frames(), f.dims(), &f.data)
}

/// Features of a signal at its fixed-rate frames, as a matrix.
pub fn signal_features(signal: &Signal, config: &FeatureConfig) -> Result<Features, FeatureError> {
    features::features_of(signal, config, &FrameTimes::Fixed)
}

fn load_utterance(corpus: &Corpus, u: &Utterance, config: &FeatureConfig, channel: usize) -> Result<(Features, Track), PipelineError> {
    let signal = corpus.load_audio(u, channel)?;
    let f = signal_features(&signal, config).map_err(|error| PipelineError::Feature { path: u.audio_path.clone(), error })?;
    let track = corpus.load_track(u)?.resample_at(&f.times_s);
    Ok((f, track))
}

impl SpeakerData {
    /// Loads every utterance of `speaker` (features computed in parallel),
    /// train and test as `hold_out` says.
    pub fn load(corpus: &Corpus, speaker: &str, config: &FeatureConfig, hold_out: HoldOut) -> Result<Self, PipelineError> {
        Self::load_with_roles(corpus, speaker, config, corpus.split(hold_out))
    }

    /// [`SpeakerData::load`] with the role of every corpus utterance given
    /// (a cross-validation fold, [`Corpus::fold_roles`]).
    pub fn load_with_roles(corpus: &Corpus, speaker: &str, config: &FeatureConfig, roles: Vec<Role>) -> Result<Self, PipelineError> {
        Self::load_watched(corpus, speaker, config, roles, &crate::model::Quiet)
    }

    /// [`SpeakerData::load_with_roles`] telling `progress` how many
    /// utterances are analysed ([`Step::Features`]) and stopping with
    /// [`ModelError::Cancelled`] when it is cancelled.
    pub fn load_watched(corpus: &Corpus, speaker: &str, config: &FeatureConfig, roles: Vec<Role>, progress: &dyn Progress) -> Result<Self, PipelineError> {
        config.validate().map_err(|error| PipelineError::Feature { path: corpus.manifest_path.clone(), error })?;
        let picked: Vec<(&Utterance, Role)> =
            corpus.utterances.iter().zip(roles).filter(|(u, _)| u.speaker == speaker).collect();
        if picked.is_empty() {
            return Err(PipelineError::Data(format!(
                "{}: no utterances of speaker `{speaker}` (speakers: {})",
                corpus.manifest_path.display(),
                corpus.speakers().join(", ")
            )));
        }
        let loaded = load_picked(corpus, &picked, config, progress)?;
        let columns = same_columns(&picked, &loaded)?;
        // Keep the columns with a value, and some variation, in training.
        let mut warnings = Vec::new();
        let train: Vec<&Track> =
            picked.iter().zip(&loaded).filter(|((_, role), _)| *role == Role::Train).map(|(_, (_, t))| t).collect();
        let keep = varying_columns(speaker, &columns, &train, &mut warnings);
        if keep.is_empty() {
            return Err(PipelineError::Data(format!(
                "{}: speaker {speaker} has no track column that varies in the training takes",
                corpus.manifest_path.display()
            )));
        }
        let kept_columns: Vec<String> = keep.iter().map(|&c| columns[c].clone()).collect();
        let sources = kept_sources(&loaded[0].1, &keep);
        let regions = kept_regions(&corpus.regions, &loaded[0].1, &keep, speaker, &mut warnings);
        let utterances = picked
            .iter()
            .zip(loaded)
            .map(|((u, role), (f, t))| UtteranceData {
                id: u.id.clone(),
                sentence: u.sentence.clone(),
                take: u.take,
                role: *role,
                inputs: to_matrix(&f),
                measured: DMatrix::from_fn(t.frames(), keep.len(), |r, j| t.row(r)[keep[j]]),
                times_s: f.times_s,
            })
            .collect();
        Ok(Self {
            meta: DataMeta {
                corpus: corpus.name.clone(),
                speaker: speaker.to_string(),
                features: config.clone(),
                units: corpus.units.clone(),
                columns: kept_columns,
                sources,
                regions,
            },
            utterances,
            warnings,
        })
    }

    pub fn test_utterances(&self) -> impl Iterator<Item = &UtteranceData> {
        self.utterances.iter().filter(|u| u.role == Role::Test)
    }

    /// The complete frames of the training utterances, in corpus order.
    pub fn train_set(&self) -> Result<TrainSet, PipelineError> {
        let train: Vec<&UtteranceData> = self.utterances.iter().filter(|u| u.role == Role::Train).collect();
        if train.is_empty() {
            return Err(PipelineError::Data(format!("speaker {} has no training takes", self.meta.speaker)));
        }
        let d = self.meta.features.dims();
        let c = self.meta.columns.len();
        let mut rows_in = Vec::new();
        let mut rows_out = Vec::new();
        let mut takes = Vec::new();
        for u in &train {
            let mut frames = 0;
            for r in 0..u.measured.nrows() {
                let row = u.measured.row(r);
                if row.iter().all(|v| v.is_finite()) {
                    rows_in.extend(u.inputs.row(r).iter().copied());
                    rows_out.extend(row.iter().copied());
                    frames += 1;
                }
            }
            takes.push(TakeFrames { id: u.id.clone(), sentence: u.sentence.clone(), take: u.take, frames });
        }
        let n = rows_out.len() / c;
        if n == 0 {
            return Err(PipelineError::Data(format!(
                "speaker {}: no training frame has every column measured",
                self.meta.speaker
            )));
        }
        Ok(TrainSet {
            meta: self.meta.clone(),
            inputs: DMatrix::from_row_slice(n, d, &rows_in),
            targets: DMatrix::from_row_slice(n, c, &rows_out),
            utterances: train.iter().map(|u| u.id.clone()).collect(),
            takes,
            sequences: train
                .iter()
                .map(|u| Sequence { id: u.id.clone(), inputs: u.inputs.clone(), targets: u.measured.clone() })
                .collect(),
        })
    }
}

/// The features and track of each picked utterance, in parallel, with
/// progress (and cancellation) per utterance.
fn load_picked(
    corpus: &Corpus,
    picked: &[(&Utterance, Role)],
    config: &FeatureConfig,
    progress: &dyn Progress,
) -> Result<Vec<(Features, Track)>, PipelineError> {
    let total = picked.len();
    let analysed = std::sync::atomic::AtomicUsize::new(0);
    progress.step(Step::Features { done: 0, total });
    picked
        .par_iter()
        .map(|(u, _)| {
            if progress.cancelled() {
                return Err(ModelError::Cancelled.into());
            }
            let r = load_utterance(corpus, u, config, 0)?;
            let done = analysed.fetch_add(1, std::sync::atomic::Ordering::SeqCst) + 1;
            progress.step(Step::Features { done, total });
            Ok(r)
        })
        .collect::<Result<_, PipelineError>>()
}

/// The columns of the first track, which every track must have.
fn same_columns(picked: &[(&Utterance, Role)], loaded: &[(Features, Track)]) -> Result<Vec<String>, PipelineError> {
    let columns = loaded[0].1.columns.clone();
    for ((u, _), (_, t)) in picked.iter().zip(loaded) {
        if t.columns != columns {
            return Err(PipelineError::Data(format!(
                "{}: its columns differ from those of {} (every track of a speaker must have the same columns)",
                u.track_path.display(),
                picked[0].0.track_path.display()
            )));
        }
    }
    Ok(columns)
}

/// The indices of the columns with a finite value, and some variation, in
/// the training tracks; a warning for each one dropped.
fn varying_columns(speaker: &str, columns: &[String], train: &[&Track], warnings: &mut Vec<String>) -> Vec<usize> {
    let mut keep = Vec::new();
    for c in 0..columns.len() {
        let mut values = train.iter().flat_map(|t| (0..t.frames()).map(move |f| t.row(f)[c])).filter(|v| v.is_finite());
        match values.next() {
            None => warnings.push(format!("speaker {speaker}: `{}` has no values in training: dropped", columns[c])),
            Some(first) => {
                if values.all(|v| v == first) {
                    warnings.push(format!("speaker {speaker}: `{}` is constant in training: dropped", columns[c]));
                } else {
                    keep.push(c);
                }
            }
        }
    }
    keep
}

/// The track's sources with their columns renumbered among the kept ones
/// (a source with none left is dropped).
fn kept_sources(track: &Track, keep: &[usize]) -> Vec<SourceInfo> {
    let new_index = |c: usize| keep.iter().position(|&k| k == c);
    track
        .sources
        .iter()
        .filter_map(|s| {
            let cols: Vec<usize> = s.columns.iter().filter_map(|&c| new_index(c)).collect();
            (!cols.is_empty()).then(|| SourceInfo { name: s.name.clone(), columns: cols })
        })
        .collect()
}

/// The corpus's regions as kept columns; a member is a source (marker or
/// channel) of `track` or one column by name (`TT_x`). A region with no
/// column left is not scored (a warning).
fn kept_regions(regions: &[crate::corpus::Region], track: &Track, keep: &[usize], speaker: &str, warnings: &mut Vec<String>) -> Vec<RegionInfo> {
    let new_index = |c: usize| keep.iter().position(|&k| k == c);
    let mut out = Vec::new();
    for r in regions {
        let cols: Vec<usize> = r
            .members
            .iter()
            .flat_map(|m| match track.sources.iter().find(|s| &s.name == m) {
                Some(s) => s.columns.clone(),
                None => track.columns.iter().position(|c| c == m).into_iter().collect(),
            })
            .filter_map(new_index)
            .collect();
        if cols.is_empty() {
            warnings.push(format!("speaker {speaker}: region `{}` has no columns left: not scored", r.name));
        } else {
            out.push(RegionInfo { name: r.name.clone(), columns: cols });
        }
    }
    out
}

/// Recovered and smoothed trajectories (frames × the model's columns).
pub fn estimate(model: &FaceModel, inputs: &DMatrix<f64>, estimator: Estimator) -> Result<DMatrix<f64>, PipelineError> {
    let mut x = model.recover(inputs, estimator)?;
    smooth(&mut x, &model.params.smoothing, model.meta.features.frame_rate_hz)?;
    Ok(x)
}

/// The zero-phase low-pass of recovered trajectories (each column), in place.
pub fn smooth(x: &mut DMatrix<f64>, smoothing: &Smoothing, frame_rate_hz: f64) -> Result<(), PipelineError> {
    if let Some(hz) = smoothing.cutoff_hz {
        let filter = ZeroPhaseLowpass::butterworth(smoothing.order, hz, frame_rate_hz)?;
        let mut out = vec![0.0; x.nrows()];
        let mut scratch = Vec::new();
        for mut col in x.column_iter_mut() {
            let input: Vec<f64> = col.iter().copied().collect();
            filter.apply(&input, &mut out, &mut scratch);
            col.copy_from_slice(&out);
        }
    }
    Ok(())
}

/// Scores `model` on the test takes in `data`.
pub fn score(model: &FaceModel, data: &SpeakerData) -> Result<Vec<EstimatorResult>, PipelineError> {
    let mut results = Vec::new();
    for est in model.estimators() {
        let mut scores = Vec::new();
        for u in data.test_utterances() {
            let x = estimate(model, &u.inputs, est)?;
            scores.push(eval::score_utterance(&u.id, &u.measured, &x, &data.meta.regions));
        }
        results.push(EstimatorResult::new(&data.meta.speaker, est, model.pca.k, model.pca.variance_explained, &data.meta.regions, scores));
    }
    Ok(results)
}

/// The paper's whole experiment: per speaker, train on the training takes
/// and score the held-out ones. Speakers without a held-out take are skipped
/// with a warning (returned).
pub fn experiment(
    corpus: &Corpus,
    params: &TrainParams,
    config: &FeatureConfig,
    hold_out: HoldOut,
    progress: &dyn Progress,
) -> Result<(Report, Vec<FaceModel>, Vec<String>), PipelineError> {
    params.check()?;
    let roles = corpus.split(hold_out);
    let mut warnings = Vec::new();
    let mut results = Vec::new();
    let mut models = Vec::new();
    let speakers = corpus.speakers();
    for (si, speaker) in speakers.iter().cloned().enumerate() {
        progress.stage(&format!("speaker {speaker}"), si, speakers.len());
        let has_test = corpus.utterances.iter().zip(&roles).any(|(u, r)| u.speaker == speaker && *r == Role::Test);
        if !has_test {
            warnings.push(format!("speaker {speaker}: no held-out take (every sentence has one take): skipped"));
            continue;
        }
        let data = SpeakerData::load(corpus, &speaker, config, hold_out)?;
        warnings.extend(data.warnings.iter().cloned());
        let model = params.fit(&data.train_set()?, progress).map_err(|e| match e {
            ModelError::Data(m) => PipelineError::Data(format!("speaker {speaker}: {m}")),
            other => other.into(),
        })?;
        results.extend(score(&model, &data)?);
        models.push(model);
    }
    if results.is_empty() {
        return Err(PipelineError::Data(format!(
            "{}: no speaker has a held-out take, so there is nothing to score",
            corpus.manifest_path.display()
        )));
    }
    Ok((Report::new(&corpus.name, results), models, warnings))
}

/// Cross-validation by take: per speaker, per fold ([`Corpus::fold_roles`]),
/// train on the speaker's other takes and score the fold's; the report
/// pools every fold's held-out takes (each take scored once), with the
/// per-fold detail in [`Report::folds`]. `progress` is told each fold as a
/// stage.
pub fn cross_validate(
    corpus: &Corpus,
    params: &TrainParams,
    config: &FeatureConfig,
    folds: Folds,
    progress: &dyn Progress,
) -> Result<(Report, Vec<String>), PipelineError> {
    params.check()?;
    let mut warnings = Vec::new();
    if corpus.has_manifest_split() {
        warnings.push(format!("{}: the manifest's train/test split is ignored: every take is held out in one fold", corpus.manifest_path.display()));
    }
    let mut details = Vec::new();
    let mut results = Vec::new();
    let speakers = corpus.speakers();
    for (si, speaker) in speakers.iter().cloned().enumerate() {
        let fold_roles = corpus.fold_roles(&speaker, folds);
        let n_folds = fold_roles.len();
        let mut speaker_folds: Vec<FoldDetail> = Vec::new();
        for (f, roles) in fold_roles.into_iter().enumerate() {
            progress.stage(&format!("speaker {speaker} ({}/{}), fold {}/{n_folds}", si + 1, speakers.len(), f + 1), f, n_folds);
            let trains = corpus.utterances.iter().zip(&roles).filter(|(u, r)| u.speaker == speaker && **r == Role::Train).count();
            if trains == 0 {
                warnings.push(format!("speaker {speaker}: a single take, nothing to train on without it: not cross-validated"));
                continue;
            }
            let data = SpeakerData::load_with_roles(corpus, &speaker, config, roles)?;
            let held_out: Vec<String> = data.test_utterances().map(|u| u.id.clone()).collect();
            let set = match data.train_set() {
                Ok(s) => s,
                Err(e) => {
                    warnings.push(format!("speaker {speaker}, fold {}: {e}: not scored", f + 1));
                    continue;
                }
            };
            for w in &data.warnings {
                if !warnings.contains(w) {
                    warnings.push(w.clone());
                }
            }
            let model = params.fit(&set, progress).map_err(|e| match e {
                ModelError::Data(m) => PipelineError::Data(format!("speaker {speaker}, fold {}: {m}", f + 1)),
                other => other.into(),
            })?;
            speaker_folds.push(FoldDetail { speaker: speaker.clone(), fold: f + 1, held_out, results: score(&model, &data)? });
        }
        results.extend(pool_folds(&speaker, &speaker_folds));
        details.extend(speaker_folds);
    }
    if results.is_empty() {
        return Err(PipelineError::Data(format!("{}: no fold could be trained and scored", corpus.manifest_path.display())));
    }
    Ok((Report { corpus: corpus.name.clone(), results, folds: details }, warnings))
}

/// One result per estimator over every fold's held-out takes of a speaker:
/// regions by name as in the first fold, K the most common over folds.
fn pool_folds(speaker: &str, folds: &[FoldDetail]) -> Vec<EstimatorResult> {
    let Some(first) = folds.first() else { return Vec::new() };
    let mut out = Vec::new();
    for r0 in &first.results {
        let regions: Vec<RegionInfo> = r0.regions.iter().map(|(n, _)| RegionInfo { name: n.clone(), columns: Vec::new() }).collect();
        let mut ks: Vec<usize> = Vec::new();
        let mut var = 0.0;
        let mut scores: Vec<UtteranceScore> = Vec::new();
        for f in folds {
            let Some(r) = f.results.iter().find(|r| r.estimator == r0.estimator) else { continue };
            ks.push(r.k);
            var += r.variance_explained;
            for u in &r.utterances {
                let mut u = u.clone();
                u.regions = regions.iter().map(|reg| (reg.name.clone(), u.regions.iter().find(|(n, _)| n == &reg.name).and_then(|(_, v)| *v))).collect();
                scores.push(u);
            }
        }
        ks.sort_unstable();
        let k = ks.iter().copied().max_by_key(|k| (ks.iter().filter(|x| *x == k).count(), std::cmp::Reverse(*k))).unwrap_or(r0.k);
        out.push(EstimatorResult::new(speaker, r0.estimator, k, var / ks.len().max(1) as f64, &regions, scores));
    }
    out
}

/// Scores a trained model on the corpus's test takes of its speaker.
pub fn evaluate_model(model: &FaceModel, model_path: &Path, corpus: &Corpus, hold_out: HoldOut) -> Result<(Report, Vec<String>), PipelineError> {
    let data = model_data(model, model_path, corpus, hold_out)?;
    let results = score(model, &data)?;
    Ok((Report::new(&corpus.name, results), data.warnings))
}

/// The model's speaker's data in `corpus`, in the model's column order and
/// regions, with at least one held-out take.
pub fn model_data(model: &FaceModel, model_path: &Path, corpus: &Corpus, hold_out: HoldOut) -> Result<SpeakerData, PipelineError> {
    let data = SpeakerData::load(corpus, &model.meta.speaker, &model.meta.features, hold_out)?;
    // The model's columns must all be in the corpus for this speaker.
    let missing: Vec<&String> = model.meta.columns.iter().filter(|c| !data.meta.columns.contains(c)).collect();
    if !missing.is_empty() {
        return Err(PipelineError::Data(format!(
            "{}: the model's columns {} are not in corpus {} for speaker {}",
            model_path.display(),
            missing.iter().map(|s| format!("`{s}`")).collect::<Vec<_>>().join(", "),
            corpus.name,
            model.meta.speaker
        )));
    }
    if data.test_utterances().next().is_none() {
        return Err(PipelineError::Data(format!(
            "{}: speaker {} has no held-out take to score",
            corpus.manifest_path.display(),
            model.meta.speaker
        )));
    }
    // Re-index the measured columns to the model's order and regions.
    let index: Vec<usize> = model.meta.columns.iter().map(|c| data.meta.columns.iter().position(|d| d == c).unwrap()).collect();
    let mut data = data;
    for u in &mut data.utterances {
        u.measured = DMatrix::from_fn(u.measured.nrows(), index.len(), |r, j| u.measured[(r, index[j])]);
    }
    data.meta.columns = model.meta.columns.clone();
    data.meta.regions = model.meta.regions.clone();
    Ok(data)
}

/// The feature settings `talkface train` uses on `corpus` by default: the
/// paper's ([`FeatureConfig::default`]) at the corpus frame rate, one
/// feature frame per face frame.
pub fn paper_features(corpus: &Corpus) -> FeatureConfig {
    FeatureConfig { frame_rate_hz: corpus.frame_rate_hz, ..FeatureConfig::default() }
}

/// Where the viewer keeps a corpus's models: `<corpus>/models/<speaker>.tfmodel`.
pub fn corpus_model_path(corpus: &Corpus, speaker: &str) -> std::path::PathBuf {
    corpus.root.join("models").join(format!("{speaker}.tfmodel"))
}

impl PipelineError {
    /// True when training stopped because its progress sink was cancelled.
    pub fn is_cancelled(&self) -> bool {
        matches!(self, PipelineError::Model(ModelError::Cancelled))
    }
}

/// One speaker's model trained as `talkface train --corpus C --speaker S`
/// trains it with `params` (the paper's: [`TrainParams::default`]), the
/// [`paper_features`] and the default hold-out, with the warnings of
/// loading its data. `progress` sees the front end and every step, and
/// can cancel ([`PipelineError::is_cancelled`]).
pub fn train_speaker(corpus: &Corpus, speaker: &str, params: &TrainParams, progress: &dyn Progress) -> Result<(FaceModel, Vec<String>), PipelineError> {
    let roles = corpus.split(HoldOut::default());
    let data = SpeakerData::load_watched(corpus, speaker, &paper_features(corpus), roles, progress)?;
    let model = params.fit(&data.train_set()?, progress).map_err(|e| match e {
        ModelError::Data(m) => PipelineError::Data(format!("speaker {speaker}: {m}")),
        other => other.into(),
    })?;
    Ok((model, data.warnings))
}

/// Trains the paper's models for `speakers` of `corpus`, one after the
/// other, and saves each at [`corpus_model_path`] (creating `models/`) as
/// soon as it is trained, calling `saved` with the speaker and the file.
/// A file that exists is never replaced: that is an error before any
/// training. A cancel stops the run before its next save, so no file of an
/// unfinished model is ever written (and each save is atomic: temporary
/// file, then rename); the models saved before it stay.
pub fn train_into_corpus(
    corpus: &Corpus,
    speakers: &[String],
    params: &TrainParams,
    progress: &dyn Progress,
    saved: &mut dyn FnMut(&str, &Path, &[String]),
) -> Result<(), PipelineError> {
    params.check()?;
    for s in speakers {
        let path = corpus_model_path(corpus, s);
        if path.exists() {
            return Err(PipelineError::Data(format!("{}: exists; not replaced (open it, or move it away to train again)", path.display())));
        }
    }
    for (i, speaker) in speakers.iter().enumerate() {
        progress.stage(&format!("speaker {speaker}"), i, speakers.len());
        let (model, warnings) = train_speaker(corpus, speaker, params, progress)?;
        if progress.cancelled() {
            return Err(ModelError::Cancelled.into());
        }
        let path = corpus_model_path(corpus, speaker);
        let dir = path.parent().expect("a file in models/");
        std::fs::create_dir_all(dir).map_err(|error| ModelError::Io { path: dir.to_owned(), error })?;
        model.save(&path)?;
        saved(speaker, &path, &warnings);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn track(columns: &[&str], data: Vec<f64>) -> Track {
        let frames = data.len() / columns.len();
        let times = (0..frames).map(|i| i as f64 * 0.01).collect();
        Track::from_columns("t.csv".into(), times, columns.iter().map(|c| c.to_string()).collect(), data)
    }

    #[test]
    fn columns_without_values_or_variation_in_training_are_dropped() {
        let cols = ["A_x", "A_y", "B_x", "B_y"];
        let nan = f64::NAN;
        // A_x varies across the two takes only; A_y is constant; B_x has no value; B_y varies.
        let a = track(&cols, vec![1.0, 5.0, nan, 0.0, 1.0, 5.0, nan, 1.0]);
        let b = track(&cols, vec![2.0, 5.0, nan, 0.0, 2.0, nan, nan, 0.0]);
        let columns: Vec<String> = cols.iter().map(|c| c.to_string()).collect();
        let mut warnings = Vec::new();
        assert_eq!(varying_columns("S", &columns, &[&a, &b], &mut warnings), [0, 3]);
        assert_eq!(warnings, ["speaker S: `A_y` is constant in training: dropped", "speaker S: `B_x` has no values in training: dropped"]);
        assert_eq!(varying_columns("S", &columns, &[&a], &mut Vec::new()), [3]);
        // Sources and regions renumbered among the kept columns.
        let sources = kept_sources(&a, &[0, 3]);
        assert_eq!(sources.iter().map(|s| (s.name.as_str(), s.columns.clone())).collect::<Vec<_>>(), [("A", vec![0]), ("B", vec![1])]);
        let regions = [
            crate::corpus::Region { name: "lips".into(), members: vec!["A".into(), "B_y".into()] },
            crate::corpus::Region { name: "none".into(), members: vec!["A_y".into()] },
        ];
        let mut warnings = Vec::new();
        let r = kept_regions(&regions, &a, &[0, 3], "S", &mut warnings);
        assert_eq!((r.len(), r[0].name.as_str(), r[0].columns.clone()), (1, "lips", vec![0, 1]));
        assert_eq!(warnings, ["speaker S: region `none` has no columns left: not scored"]);
    }
}

/// Held-out scores by label class (`eval --by-label TIER`).
#[derive(Debug, Clone, serde::Serialize)]
pub struct LabelReport {
    pub speaker: String,
    pub tier: String,
    pub alphabet: crate::eval::labels::Alphabet,
    /// Held-out takes with labels (those without are not counted).
    pub utterances: usize,
    /// Their frames (a frame outside every interval of the tier is in no class).
    pub frames: usize,
    /// Per estimator (model order): its class scores.
    pub estimators: Vec<(String, Vec<crate::eval::labels::ClassScore>)>,
}

/// The tier `tier` of each held-out take's TextGrid in `data` (takes
/// without one are left out; a grid without the tier is an error naming
/// it), and the alphabet: `alphabet`, else detected from their labels.
pub fn held_out_tiers(
    data: &SpeakerData,
    corpus: &Corpus,
    tier: &str,
    alphabet: Option<crate::eval::labels::Alphabet>,
) -> Result<(Vec<(String, crate::corpus::textgrid::Tier)>, crate::eval::labels::Alphabet), PipelineError> {
    let mut labelled = Vec::new();
    for u in data.test_utterances() {
        let Some(cu) = corpus.utterances.iter().find(|c| c.id == u.id) else { continue };
        let Some(grid) = corpus.load_labels(cu)? else { continue };
        let Some(t) = grid.tier(tier).cloned() else {
            let names: Vec<&str> = grid.tiers.iter().map(|t| t.name.as_str()).collect();
            let path = cu.labels_path.clone().unwrap_or_default();
            return Err(PipelineError::Data(format!("{}: no tier `{tier}` (tiers: {})", path.display(), names.join(", "))));
        };
        labelled.push((u.id.clone(), t));
    }
    if labelled.is_empty() {
        return Err(PipelineError::Data(format!(
            "{}: no held-out take of speaker {} has a TextGrid (labels/<id>.TextGrid)",
            corpus.manifest_path.display(),
            data.meta.speaker
        )));
    }
    let labels = labelled.iter().flat_map(|(_, t)| t.intervals().iter().map(|i| i.label.as_str()));
    let alphabet = alphabet.unwrap_or_else(|| crate::eval::labels::detect_alphabet(labels));
    Ok((labelled, alphabet))
}

/// `model`'s held-out scores on `data` (in the model's column order) by
/// the class of each frame's label (`spec`).
pub fn score_by_label(model: &FaceModel, data: &SpeakerData, corpus: &Corpus, spec: &crate::eval::labels::LabelSpec) -> Result<LabelReport, PipelineError> {
    let (labelled, alphabet) = held_out_tiers(data, corpus, &spec.tier, spec.alphabet)?;
    let takes: Vec<(&UtteranceData, &crate::corpus::textgrid::Tier)> =
        labelled.iter().filter_map(|(id, t)| data.test_utterances().find(|u| &u.id == id).map(|u| (u, t))).collect();
    let mut estimators = Vec::new();
    for est in model.estimators() {
        let mut pool = crate::eval::labels::ClassPool::default();
        for (u, t) in &takes {
            let x = estimate(model, &u.inputs, est)?;
            pool.add(t, &u.times_s, &u.measured, &x, &spec.classes, alphabet);
        }
        estimators.push((est.name().to_string(), pool.scores(&spec.classes.order)));
    }
    let frames = takes.iter().map(|(u, _)| u.times_s.len()).sum();
    Ok(LabelReport { speaker: data.meta.speaker.clone(), tier: spec.tier.clone(), alphabet, utterances: takes.len(), frames, estimators })
}

impl LabelReport {
    /// The table: one row per class, frames then RMSE and r of each estimator.
    pub fn table(&self, units: &str) -> String {
        let columns: Vec<(String, &[crate::eval::labels::ClassScore])> = self.estimators.iter().map(|(e, s)| (e.clone(), &s[..])).collect();
        format!(
            "by label: tier {} ({}), speaker {}, {} held-out takes\n{}",
            self.tier,
            self.alphabet.name(),
            self.speaker,
            self.utterances,
            crate::eval::labels::class_table(&columns, units)
        )
    }
}
