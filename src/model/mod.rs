//! The paper's estimators, the estimators beyond it, and the model file.
//!
//! The paper's two ([`Estimator::Linear`], [`Estimator::Neural`]) map one
//! frame of features to the PCA coefficients and are in every model. Beyond
//! the paper, on request ([`TrainParams::extra`]): [`Estimator::Ridge`], a
//! ridge map on ±k frames of context ([`ridge`]); [`Estimator::Mlp`], a
//! wider, deeper net on the same context, trained by Adam ([`mlp`]); and
//! [`Estimator::Tcn`], a temporal convolution network over the whole
//! utterance ([`tcn`]). The context k is [`TrainParams::context`]
//! (see [`crate::features::context`]: k frames of look-ahead).
//!
//! Shape (linfa's): parameters checked up front → `fit(&TrainSet)` →
//! [`FaceModel`], a plain serde struct with `predict`. The model file is
//! JSON (see [`FaceModel::save`]); the same data and seed give a
//! byte-identical file.

pub mod linear;
pub mod mlp;
pub mod neural;
pub mod pca;
pub mod progress;
pub mod ridge;
pub mod split;
pub mod tcn;

use std::path::{Path, PathBuf};

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use crate::features::FeatureConfig;
use crate::features::context;
pub use linear::{Linear, LinearParams};
pub use neural::{Neural, NeuralParams, Progress, Quiet};
pub use pca::{Pca, PcaParams};
pub use progress::{Status, Step, Watch};
pub use split::{Split, SplitParams, TakeFrames, ValSplit};

/// Errors of the model module.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error("invalid model setting: {0}")]
    Params(String),
    #[error("{0}")]
    Data(String),
    #[error("{path}: {msg}")]
    File { path: PathBuf, msg: String },
    #[error("{path}: {error}")]
    Io { path: PathBuf, error: std::io::Error },
    /// The progress sink asked training to stop ([`Progress::cancelled`]).
    #[error("training cancelled")]
    Cancelled,
}

/// The estimators a model can hold.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Estimator {
    /// The paper's K LM-trained tanh nets on one frame.
    Neural,
    /// The paper's affine least-squares map on one frame.
    Linear,
    /// A ridge map on ±k frames of context.
    Ridge,
    /// An MLP (2 × 64 tanh units by default) on ±k frames, trained by Adam.
    Mlp,
    /// A temporal convolution network over the whole utterance.
    Tcn,
}

impl Estimator {
    /// The paper's estimators, in every model.
    pub const PAPER: [Estimator; 2] = [Estimator::Neural, Estimator::Linear];
    pub const ALL: [Estimator; 5] = [Estimator::Neural, Estimator::Linear, Estimator::Ridge, Estimator::Mlp, Estimator::Tcn];
    pub fn name(self) -> &'static str {
        match self {
            Estimator::Neural => "neural",
            Estimator::Linear => "linear",
            Estimator::Ridge => "ridge",
            Estimator::Mlp => "mlp",
            Estimator::Tcn => "tcn",
        }
    }

    /// The estimator of a name, or an error that lists the names.
    pub fn parse(name: &str) -> Result<Estimator, ModelError> {
        Estimator::ALL.into_iter().find(|e| e.name() == name.trim()).ok_or_else(|| {
            ModelError::Params(format!(
                "no estimator `{name}` (estimators: {})",
                Estimator::ALL.map(|e| e.name()).join(", ")
            ))
        })
    }

    /// True for the estimators that read ±k frames of stacked context.
    pub fn uses_context(self) -> bool {
        matches!(self, Estimator::Ridge | Estimator::Mlp)
    }
}

/// A marker (3 columns) or channel (1 column) of the face vector.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SourceInfo {
    pub name: String,
    /// Indices into [`FaceModel::columns`].
    pub columns: Vec<usize>,
}

/// A scoring region over face-vector columns.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RegionInfo {
    pub name: String,
    pub columns: Vec<usize>,
}

/// What a model is trained on: complete frames of one speaker.
#[derive(Debug, Clone)]
pub struct TrainSet {
    pub corpus: String,
    pub speaker: String,
    pub features: FeatureConfig,
    pub units: String,
    /// Face-vector column names (`UL_x`, ... or channel names).
    pub columns: Vec<String>,
    pub sources: Vec<SourceInfo>,
    pub regions: Vec<RegionInfo>,
    /// frames × feature dims.
    pub inputs: DMatrix<f64>,
    /// frames × columns, no missing values.
    pub targets: DMatrix<f64>,
    /// Ids of the utterances the frames come from, in order.
    pub utterances: Vec<String>,
    /// The training takes in order, with their sentence and the number of
    /// their frames in `inputs`/`targets` (what the validation split needs).
    pub takes: Vec<TakeFrames>,
    /// The training utterances whole (every frame, targets NaN where not
    /// measured): what the context and sequence estimators train on.
    pub sequences: Vec<Sequence>,
}

/// One training utterance, every frame.
#[derive(Debug, Clone)]
pub struct Sequence {
    pub id: String,
    /// frames × feature dims.
    pub inputs: DMatrix<f64>,
    /// frames × columns, NaN = not measured.
    pub targets: DMatrix<f64>,
}

/// Runs of consecutive frames with every target measured, as (start, len).
fn complete_runs(targets: &DMatrix<f64>) -> Vec<(usize, usize)> {
    let mut runs = Vec::new();
    let mut start = None;
    for r in 0..=targets.nrows() {
        let ok = r < targets.nrows() && targets.row(r).iter().all(|v| v.is_finite());
        match (ok, start) {
            (true, None) => start = Some(r),
            (false, Some(s)) => {
                runs.push((s, r - s));
                start = None;
            }
            _ => {}
        }
    }
    runs
}

/// Zero-phase low-pass applied to recovered trajectories.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Smoothing {
    /// Cut-off (Hz) of the order-4 Butterworth; None = no smoothing.
    pub cutoff_hz: Option<f64>,
    pub order: usize,
}

impl Default for Smoothing {
    fn default() -> Self {
        Self { cutoff_hz: Some(8.0), order: 4 }
    }
}

/// Everything training needs to know.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainParams {
    pub pca: PcaParams,
    pub linear: LinearParams,
    pub neural: NeuralParams,
    pub smoothing: Smoothing,
    /// Which training frames validate (early stopping, the ridge penalty).
    /// Model files from before this setting were trained with the tail.
    #[serde(default = "SplitParams::legacy")]
    pub split: SplitParams,
    /// Estimators trained beyond the paper's two (none: the paper).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub extra: Vec<Estimator>,
    /// Context ±k frames of the ridge map and the MLP.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub context: usize,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ridge: Option<ridge::RidgeParams>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mlp: Option<mlp::MlpParams>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tcn: Option<tcn::TcnParams>,
}

/// The paper's settings, which are `talkface train`'s defaults (the CLI's
/// flags take their defaults from here) and what the viewer trains with:
/// PCA to 99% of the variance, the least-squares linear map, 10-unit nets
/// trained by LM as MATLAB's `trainlm`, validation on whole takes, 8 Hz
/// order-4 smoothing, and no estimator beyond the paper's two.
impl Default for TrainParams {
    fn default() -> Self {
        Self {
            pca: Default::default(),
            linear: Default::default(),
            neural: Default::default(),
            smoothing: Default::default(),
            split: SplitParams::default(),
            extra: Vec::new(),
            context: 0,
            ridge: None,
            mlp: None,
            tcn: None,
        }
    }
}

fn is_zero(v: &usize) -> bool {
    *v == 0
}

/// One fitted estimator: features → PCA coefficients.
#[derive(Debug, Clone, PartialEq)]
pub enum Fitted {
    Neural(Neural),
    Linear(Linear),
    Ridge(Linear),
    Mlp(mlp::Mlp),
    Tcn(tcn::Tcn),
}

impl Fitted {
    /// PCA coefficients (frames × K) of one utterance's features (frames ×
    /// dims); `context` is the ±k of the ridge map and the MLP.
    pub fn predict(&self, inputs: &DMatrix<f64>, context_k: usize) -> Result<DMatrix<f64>, ModelError> {
        let stacked = || context::stack(inputs, context_k).map_err(|e| ModelError::Data(e.to_string()));
        Ok(match self {
            Fitted::Neural(n) => n.predict(inputs),
            Fitted::Linear(l) => l.predict(inputs),
            Fitted::Ridge(l) => l.predict(&stacked()?),
            Fitted::Mlp(m) => m.predict(&stacked()?),
            Fitted::Tcn(t) => t.predict(inputs),
        })
    }
}

impl TrainParams {
    pub fn check(&self) -> Result<(), ModelError> {
        self.pca.check()?;
        self.linear.check()?;
        self.neural.check()?;
        self.split.check()?;
        if let Some(e) = self.extra.iter().find(|e| Estimator::PAPER.contains(e)) {
            return Err(ModelError::Params(format!("`{}` is one of the paper's estimators, always trained", e.name())));
        }
        self.ridge_params().check()?;
        self.mlp_params().check()?;
        self.tcn_params().check()?;
        if self.context > 60 {
            return Err(ModelError::Params(format!("context ±{} frames: at most ±60", self.context)));
        }
        if let Some(hz) = self.smoothing.cutoff_hz {
            if !(hz.is_finite() && hz > 0.0) {
                return Err(ModelError::Params(format!("smoothing cut-off {hz} Hz must be positive")));
            }
        }
        if self.smoothing.order == 0 || self.smoothing.order > 12 {
            return Err(ModelError::Params(format!("smoothing order {} outside 1..=12", self.smoothing.order)));
        }
        Ok(())
    }

    pub fn ridge_params(&self) -> ridge::RidgeParams {
        self.ridge.clone().unwrap_or_default()
    }
    pub fn mlp_params(&self) -> mlp::MlpParams {
        self.mlp.clone().unwrap_or_else(|| mlp::MlpParams { seed: self.neural.seed, ..Default::default() })
    }
    pub fn tcn_params(&self) -> tcn::TcnParams {
        self.tcn.clone().unwrap_or_else(|| tcn::TcnParams { seed: self.neural.seed, ..Default::default() })
    }

    /// The validation split of `data`'s training frames.
    pub fn split_of(&self, data: &TrainSet) -> Result<Split, ModelError> {
        let split = self.split.split(&data.takes, data.features.frame_rate_hz);
        if split.val.len() != data.inputs.nrows() {
            return Err(ModelError::Data(format!(
                "the training set lists {} frames in its takes but holds {}",
                split.val.len(),
                data.inputs.nrows()
            )));
        }
        Ok(split)
    }

    /// Fits one estimator on `data`'s training frames (coefficients of
    /// `pca`), validating on the frames `split` holds back. The paper's two
    /// use the complete frames; the ridge map and the MLP the complete
    /// frames of each utterance stacked with ±`context` frames; the TCN
    /// each utterance's runs of complete frames, cut where the split
    /// changes.
    pub fn fit_estimator(&self, est: Estimator, data: &TrainSet, pca: &Pca, split: &Split, progress: &dyn Progress) -> Result<Fitted, ModelError> {
        if progress.cancelled() {
            return Err(ModelError::Cancelled);
        }
        let val = &split.val;
        match est {
            Estimator::Linear => Ok(Fitted::Linear(self.linear.fit(&data.inputs, &pca.project(&data.targets))?)),
            Estimator::Neural => Ok(Fitted::Neural(self.neural.fit_split(&data.inputs, &pca.project(&data.targets), val, progress)?)),
            Estimator::Ridge => {
                let (train, held) = self.context_moments(data, pca, val)?;
                Ok(Fitted::Ridge(self.ridge_params().fit_moments(&train, &held)?.0))
            }
            Estimator::Mlp => {
                let (x, y) = self.context_rows(data, pca)?;
                Ok(Fitted::Mlp(self.mlp_params().fit_split(&x, &y, val, progress)?))
            }
            Estimator::Tcn => {
                let (xs, ys, flags) = self.tcn_sequences(data, pca, val)?;
                Ok(Fitted::Tcn(self.tcn_params().fit_split(&xs, &ys, &flags, progress)?))
            }
        }
    }

    /// The TCN's sequences: each training utterance's runs of complete
    /// frames, cut where the split changes, with their validation flags.
    #[allow(clippy::type_complexity)]
    fn tcn_sequences(&self, data: &TrainSet, pca: &Pca, val: &[bool]) -> Result<(Vec<DMatrix<f64>>, Vec<DMatrix<f64>>, Vec<bool>), ModelError> {
        let (mut xs, mut ys, mut flags) = (Vec::new(), Vec::new(), Vec::new());
        let mut at = 0;
        for s in &data.sequences {
            for (start, len) in complete_runs(&s.targets) {
                let mut i = 0;
                while i < len {
                    let flag = val.get(at + i).copied().unwrap_or(false);
                    let run = val[at + i..at + len].iter().take_while(|v| **v == flag).count().max(1);
                    xs.push(s.inputs.rows(start + i, run).into_owned());
                    ys.push(pca.project(&s.targets.rows(start + i, run).into_owned()));
                    flags.push(flag);
                    i += run;
                }
                at += len;
            }
        }
        if at != val.len() {
            return Err(ModelError::Data(format!("the TCN's sequences hold {at} complete frames, the split {}", val.len())));
        }
        if xs.is_empty() {
            return Err(ModelError::Data("the TCN needs whole training utterances (none given)".into()));
        }
        Ok((xs, ys, flags))
    }

    /// The ridge map's sums over the complete frames of every training
    /// utterance stacked with ±`context` frames (training and validation
    /// frames apart), without holding the stacked rows of more than a few
    /// utterances at once: groups of utterances are summed in parallel and
    /// the groups added in order, so the result does not depend on the
    /// thread count.
    fn context_moments(&self, data: &TrainSet, pca: &Pca, val: &[bool]) -> Result<(ridge::Moments, ridge::Moments), ModelError> {
        use rayon::prelude::*;
        if data.sequences.is_empty() {
            return Err(ModelError::Data("the context estimators need whole training utterances (none given)".into()));
        }
        // Each utterance's complete rows, stacked, with their split flags.
        let rows_of = |s: &Sequence, flags: &[bool]| -> Result<(DMatrix<f64>, DMatrix<f64>, Vec<bool>), ModelError> {
            let stacked = context::stack(&s.inputs, self.context).map_err(|e| ModelError::Data(format!("training utterance {}: {e}", s.id)))?;
            let complete: Vec<usize> = (0..s.targets.nrows()).filter(|&r| s.targets.row(r).iter().all(|v| v.is_finite())).collect();
            let x = stacked.select_rows(complete.iter());
            let y = pca.project(&s.targets.select_rows(complete.iter()));
            Ok((x, y, flags.to_vec()))
        };
        // The split flags of each utterance's complete frames.
        let mut offsets = Vec::with_capacity(data.sequences.len());
        let mut at = 0;
        for s in &data.sequences {
            let n = (0..s.targets.nrows()).filter(|&r| s.targets.row(r).iter().all(|v| v.is_finite())).count();
            offsets.push((at, n));
            at += n;
        }
        if at != val.len() {
            return Err(ModelError::Data(format!("the training utterances hold {at} complete frames, the split {}", val.len())));
        }
        let first = data.sequences.iter().zip(&offsets).find(|(_, (_, n))| *n > 0).ok_or_else(|| ModelError::Data("no complete training frame".into()))?;
        let (x0, y0, _) = rows_of(first.0, &val[first.1.0..first.1.0 + first.1.1])?;
        let origin = ridge::Moments::new(ridge::column_means(&x0), ridge::column_means(&y0));
        const GROUP: usize = 4;
        let groups: Vec<(ridge::Moments, ridge::Moments)> = data
            .sequences
            .par_chunks(GROUP)
            .zip(offsets.par_chunks(GROUP))
            .map(|(seqs, offs)| {
                let (mut train, mut held) = (origin.empty_like(), origin.empty_like());
                for (s, &(start, n)) in seqs.iter().zip(offs) {
                    let (x, y, flags) = rows_of(s, &val[start..start + n])?;
                    train.add(&split::select_rows(&x, &flags, false), &split::select_rows(&y, &flags, false));
                    held.add(&split::select_rows(&x, &flags, true), &split::select_rows(&y, &flags, true));
                }
                Ok((train, held))
            })
            .collect::<Result<_, ModelError>>()?;
        let (mut train, mut held) = (origin.empty_like(), origin.empty_like());
        for (t, h) in &groups {
            train.merge(t);
            held.merge(h);
        }
        Ok((train, held))
    }

    /// The complete frames of every training utterance, each stacked with
    /// its ±context frames, and their PCA coefficients.
    fn context_rows(&self, data: &TrainSet, pca: &Pca) -> Result<(DMatrix<f64>, DMatrix<f64>), ModelError> {
        if data.sequences.is_empty() {
            return Err(ModelError::Data("the context estimators need whole training utterances (none given)".into()));
        }
        let d = data.inputs.ncols() * (2 * self.context + 1);
        let (mut rows_in, mut rows_out) = (Vec::new(), Vec::new());
        for s in &data.sequences {
            let stacked = context::stack(&s.inputs, self.context)
                .map_err(|e| ModelError::Data(format!("training utterance {}: {e}", s.id)))?;
            for r in 0..s.targets.nrows() {
                let t = s.targets.row(r);
                if t.iter().all(|v| v.is_finite()) {
                    rows_in.extend(stacked.row(r).iter().copied());
                    rows_out.extend(t.iter().copied());
                }
            }
        }
        let n = rows_out.len() / data.columns.len().max(1);
        let x = DMatrix::from_row_slice(n, d, &rows_in);
        let y = pca.project(&DMatrix::from_row_slice(n, data.columns.len(), &rows_out));
        Ok((x, y))
    }

    /// PCA of the targets, then the linear map and the nets (and the
    /// [`extra`](Self::extra) estimators) from the features to the PCA
    /// coefficients.
    pub fn fit(&self, data: &TrainSet, progress: &dyn Progress) -> Result<FaceModel, ModelError> {
        self.check()?;
        let n = data.inputs.nrows();
        if data.targets.nrows() != n || data.targets.ncols() != data.columns.len() {
            return Err(ModelError::Data("training inputs and targets do not match".into()));
        }
        let step = |s: Step| {
            progress.step(s);
            if progress.cancelled() { Err(ModelError::Cancelled) } else { Ok(()) }
        };
        step(Step::Pca)?;
        let pca = self.pca.fit(&data.targets)?;
        let coefs = pca.project(&data.targets);
        let split = self.split_of(data)?;
        step(Step::Linear)?;
        let linear = self.linear.fit(&data.inputs, &coefs)?;
        let neural = self.neural.fit_split(&data.inputs, &coefs, &split.val, progress)?;
        let (mut ridge, mut mlp, mut tcn) = (None, None, None);
        let mut extra = self.extra.clone();
        extra.sort();
        extra.dedup();
        for est in extra {
            progress.step(Step::Extra(est));
            match self.fit_estimator(est, data, &pca, &split, progress)? {
                Fitted::Ridge(l) => ridge = Some(l),
                Fitted::Mlp(m) => mlp = Some(m),
                Fitted::Tcn(t) => tcn = Some(t),
                Fitted::Linear(_) | Fitted::Neural(_) => unreachable!("checked: extra holds no paper estimator"),
            }
        }
        let val_frames = split.val_frames();
        Ok(FaceModel {
            format: FORMAT.into(),
            version: VERSION,
            corpus: data.corpus.clone(),
            speaker: data.speaker.clone(),
            features: data.features.clone(),
            units: data.units.clone(),
            columns: data.columns.clone(),
            sources: data.sources.clone(),
            regions: data.regions.clone(),
            params: self.clone(),
            training: TrainingInfo { utterances: data.utterances.clone(), frames: n, val_frames, val_split: Some(split.method) },
            pca,
            linear,
            neural,
            ridge,
            mlp,
            tcn,
        })
    }
}

/// What the model was trained on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainingInfo {
    pub utterances: Vec<String>,
    pub frames: usize,
    /// Of `frames`, how many validated (early stopping, the ridge penalty).
    pub val_frames: usize,
    /// The split that chose them (None: a file from before the setting,
    /// whose validation frames were the last ones).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub val_split: Option<ValSplit>,
}

/// The `format` field of every model file.
pub const FORMAT: &str = "talkface-model";
/// The model file version this build writes. Version 2 added the
/// estimators beyond the paper (optional fields); version 1 files, which
/// have only the paper's, are read too.
pub const VERSION: u32 = 2;
/// The oldest model file version this build reads.
pub const OLDEST_VERSION: u32 = 1;

/// A trained model: feature settings, face-vector layout, PCA, both estimators.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaceModel {
    pub format: String,
    pub version: u32,
    pub corpus: String,
    pub speaker: String,
    pub features: FeatureConfig,
    pub units: String,
    pub columns: Vec<String>,
    pub sources: Vec<SourceInfo>,
    pub regions: Vec<RegionInfo>,
    pub params: TrainParams,
    pub training: TrainingInfo,
    pub pca: Pca,
    pub linear: Linear,
    pub neural: Neural,
    /// Beyond the paper (present when trained).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ridge: Option<Linear>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mlp: Option<mlp::Mlp>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tcn: Option<tcn::Tcn>,
}

impl FaceModel {
    /// The estimators this model holds: the paper's two, then those
    /// trained beyond it.
    pub fn estimators(&self) -> Vec<Estimator> {
        let mut v = Estimator::PAPER.to_vec();
        if self.ridge.is_some() {
            v.push(Estimator::Ridge);
        }
        if self.mlp.is_some() {
            v.push(Estimator::Mlp);
        }
        if self.tcn.is_some() {
            v.push(Estimator::Tcn);
        }
        v
    }

    /// Recovered face vectors x = U p + mean (frames × columns, not yet
    /// smoothed) from one utterance's features (frames × dims). An
    /// estimator the model does not hold, or a context longer than the
    /// utterance, is an error.
    pub fn recover(&self, inputs: &DMatrix<f64>, estimator: Estimator) -> Result<DMatrix<f64>, ModelError> {
        if inputs.ncols() != self.features.dims() {
            return Err(ModelError::Data(format!(
                "features of {} dims given to a model trained on {} ({} features)",
                inputs.ncols(),
                self.features.dims(),
                self.features.label()
            )));
        }
        let k = self.params.context;
        let stacked = || context::stack(inputs, k).map_err(|e| ModelError::Data(e.to_string()));
        let missing = || {
            ModelError::Data(format!(
                "the model has no `{}` estimator (it has: {}; train it with --estimators)",
                estimator.name(),
                self.estimators().iter().map(|e| e.name()).collect::<Vec<_>>().join(", ")
            ))
        };
        let p = match estimator {
            Estimator::Neural => self.neural.predict(inputs),
            Estimator::Linear => self.linear.predict(inputs),
            Estimator::Ridge => self.ridge.as_ref().ok_or_else(missing)?.predict(&stacked()?),
            Estimator::Mlp => self.mlp.as_ref().ok_or_else(missing)?.predict(&stacked()?),
            Estimator::Tcn => self.tcn.as_ref().ok_or_else(missing)?.predict(inputs),
        };
        Ok(self.pca.reconstruct(&p))
    }

    /// Writes the model as JSON, atomically (temp file, then rename).
    pub fn save(&self, path: &Path) -> Result<(), ModelError> {
        let mut text = serde_json::to_string_pretty(self)
            .map_err(|e| ModelError::File { path: path.to_owned(), msg: e.to_string() })?;
        text.push('\n');
        crate::io::write_bytes_atomic(path, text.as_bytes()).map_err(|error| ModelError::Io { path: path.to_owned(), error })
    }

    /// Reads a model file, rejecting other formats, other versions and
    /// inconsistent shapes.
    pub fn load(path: &Path) -> Result<FaceModel, ModelError> {
        let bytes = std::fs::read(path).map_err(|error| ModelError::Io { path: path.to_owned(), error })?;
        Self::from_json(&bytes, path)
    }

    /// [`FaceModel::load`] from bytes (`path` is for messages).
    pub fn from_json(bytes: &[u8], path: &Path) -> Result<FaceModel, ModelError> {
        let bad = |msg: String| ModelError::File { path: path.to_owned(), msg };
        let value: serde_json::Value = serde_json::from_slice(bytes)
            .map_err(|e| bad(format!("not a talkface model (invalid JSON: {e})")))?;
        match value.get("format").and_then(|v| v.as_str()) {
            Some(FORMAT) => {}
            Some(other) => return Err(bad(format!("format `{other}` is not `{FORMAT}`"))),
            None => return Err(bad(format!("not a talkface model (no `format: \"{FORMAT}\"`)"))),
        }
        match value.get("version").and_then(|v| v.as_u64()) {
            Some(v) if (OLDEST_VERSION as u64..=VERSION as u64).contains(&v) => {}
            Some(v) => {
                return Err(bad(format!("model file version {v}; this talkface reads versions {OLDEST_VERSION} to {VERSION}")));
            }
            None => return Err(bad("no model file version".into())),
        }
        let model: FaceModel = serde_json::from_value(value).map_err(|e| bad(format!("malformed model: {e}")))?;
        model.check_shapes().map_err(|m| bad(format!("inconsistent model: {m}")))?;
        Ok(model)
    }

    fn check_shapes(&self) -> Result<(), String> {
        // Settings first: the context bounds the sizes computed below.
        self.params.check().map_err(|e| e.to_string())?;
        let c = self.columns.len();
        self.features.validate().map_err(|e| e.to_string())?;
        if self.pca.dims != c {
            return Err(format!("PCA over {} dims, {} columns", self.pca.dims, c));
        }
        self.pca.check_shapes()?;
        let d = self.features.dims();
        if self.linear.inputs != d || self.linear.outputs != self.pca.k {
            return Err(format!("linear map {}→{}, expected {d}→{}", self.linear.inputs, self.linear.outputs, self.pca.k));
        }
        self.linear.check_shapes()?;
        if self.neural.inputs != d {
            return Err(format!("nets take {} inputs, the features have {d}", self.neural.inputs));
        }
        self.neural.check_shapes(self.pca.k)?;
        let stacked = d * (2 * self.params.context + 1);
        if let Some(r) = &self.ridge {
            if r.inputs != stacked || r.outputs != self.pca.k {
                return Err(format!("ridge map {}→{}, expected {stacked}→{}", r.inputs, r.outputs, self.pca.k));
            }
            r.check_shapes()?;
        }
        if let Some(m) = &self.mlp {
            if m.inputs != stacked || m.outputs != self.pca.k {
                return Err(format!("MLP {}→{}, expected {stacked}→{}", m.inputs, m.outputs, self.pca.k));
            }
            m.check_shapes()?;
        }
        if let Some(t) = &self.tcn {
            if t.inputs != d || t.outputs != self.pca.k {
                return Err(format!("TCN {}→{}, expected {d}→{}", t.inputs, t.outputs, self.pca.k));
            }
            t.check_shapes()?;
        }
        for s in &self.sources {
            if s.columns.iter().any(|&i| i >= c) {
                return Err(format!("source `{}` points past the {c} columns", s.name));
            }
        }
        for r in &self.regions {
            if r.columns.iter().any(|&i| i >= c) {
                return Err(format!("region `{}` points past the {c} columns", r.name));
            }
        }
        let all = self
            .pca
            .mean
            .iter()
            .chain(&self.pca.components)
            .chain(&self.linear.weights)
            .chain(&self.linear.bias)
            .chain(self.neural.nets.iter().flat_map(|n| n.w1.iter().chain(&n.b1).chain(&n.w2).chain(std::iter::once(&n.b2))));
        if all.into_iter().any(|v| !v.is_finite()) {
            return Err("non-finite weights".into());
        }
        Ok(())
    }
}
