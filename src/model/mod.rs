//! The paper's estimators, the estimators beyond it, and the model file.
//!
//! The paper's two ([`Estimator::Linear`], [`Estimator::Neural`]) map one
//! frame of features to the PCA coefficients and are in every model. Beyond
//! the paper, on request ([`TrainParams::extra`]): [`Estimator::Ridge`], a
//! ridge map on ±k frames of context ([`ridge`]); [`Estimator::Mlp`], a
//! wider, deeper net on the same context, trained by Adam ([`mlp`]); and
//! [`Estimator::Tcn`], a temporal convolution network over the whole
//! utterance ([`tcn`]). The context k is [`TrainParams::context`]
//! (see [`crate::features::context`]: k frames of look-ahead). The Adam
//! trained ones share [`kit`].
//!
//! Shape (linfa's, [`estimator::EstimatorKind`]): parameters checked up
//! front → `fit(&TrainSet)` → [`FaceModel`], a plain serde struct that
//! holds its fitted estimators by name ([`FittedSet`]) and `predict`s
//! through them ([`FaceModel::recover`]). The model file is JSON (see
//! [`FaceModel::save`]); the same data and seed give a byte-identical file.
//!
//! # Adding an estimator
//!
//! 1. One file, `src/model/NAME.rs`: its settings type, its fitted type
//!    (plain serde structs) and a unit type implementing
//!    [`estimator::EstimatorKind`] (`NAME`, `params`, `check`, `fit`,
//!    `predict`, `check_shapes`; `USES_CONTEXT` if it reads ±k stacked
//!    frames). `fit` gets a [`estimator::FitData`]: the training set, its
//!    PCA, the coefficients and the validation split.
//! 2. One registration line in the `registry!` below, in `extra`:
//!    `Variant field => NAME::Kind,` (plus `pub mod NAME;`). Its settings
//!    then live in [`TrainParams::settings`] under `field` (in the file:
//!    an optional `field` of `params`), its fitted estimator in the model
//!    file under its name, and `train --estimators`, `predict
//!    --estimator`, `eval`, `study` and the viewer's pickers list it.
//!
//! Model files keep reading: the new field is optional, so the file
//! version stays.

pub mod estimator;
pub mod fitted;
pub mod kit;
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
pub use estimator::{EstimatorKind, FitData, Registered, Shape};
pub use fitted::FittedSet;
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

estimator::registry! {
    paper {
        /// The paper's K LM-trained tanh nets on one frame.
        Neural => neural::NeuralEstimator,
        /// The paper's affine least-squares map on one frame.
        Linear => linear::LinearEstimator,
    }
    extra {
        /// A ridge map on ±k frames of context.
        Ridge ridge => ridge::RidgeEstimator,
        /// An MLP (2 × 64 tanh units by default) on ±k frames, trained by Adam.
        Mlp mlp => mlp::MlpEstimator,
        /// A temporal convolution network over the whole utterance.
        Tcn tcn => tcn::TcnEstimator,
    }
}

impl Estimator {
    /// The estimator of a name, or an error that lists the names.
    pub fn parse(name: &str) -> Result<Estimator, ModelError> {
        Estimator::ALL.iter().copied().find(|e| e.name() == name.trim()).ok_or_else(|| {
            ModelError::Params(format!("no estimator `{name}` (estimators: {})", Estimator::names(Estimator::ALL)))
        })
    }

    /// "a, b, c": the names of `estimators`.
    pub fn names(estimators: &[Estimator]) -> String {
        estimators.iter().map(|e| e.name()).collect::<Vec<_>>().join(", ")
    }
}

/// A marker (3 columns) or channel (1 column) of the face vector.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SourceInfo {
    pub name: String,
    /// Indices into [`DataMeta::columns`].
    pub columns: Vec<usize>,
}

/// A scoring region over face-vector columns.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RegionInfo {
    pub name: String,
    pub columns: Vec<usize>,
}

/// What the data of one speaker is: where it comes from, its features and
/// the face-vector layout. Declared once; embedded in
/// [`crate::pipeline::SpeakerData`], [`TrainSet`] and [`FaceModel`] (whose
/// file keeps these fields at the top level).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DataMeta {
    pub corpus: String,
    pub speaker: String,
    pub features: FeatureConfig,
    pub units: String,
    /// Face-vector column names (`UL_x`, ... or channel names).
    pub columns: Vec<String>,
    pub sources: Vec<SourceInfo>,
    pub regions: Vec<RegionInfo>,
}

/// What a model is trained on: complete frames of one speaker.
#[derive(Debug, Clone)]
pub struct TrainSet {
    pub meta: DataMeta,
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
    /// The settings of the estimators beyond the paper, each under its
    /// name (the file's `ridge`, `mlp`, `tcn`).
    #[serde(flatten)]
    pub settings: ExtraSettings,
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
            settings: ExtraSettings::default(),
        }
    }
}

fn is_zero(v: &usize) -> bool {
    *v == 0
}

impl TrainParams {
    pub fn check(&self) -> Result<(), ModelError> {
        self.pca.check()?;
        for est in Estimator::PAPER {
            est.check_params(self)?;
        }
        self.split.check()?;
        if let Some(e) = self.extra.iter().find(|e| Estimator::PAPER.contains(e)) {
            return Err(ModelError::Params(format!("`{}` is one of the paper's estimators, always trained", e.name())));
        }
        for est in Estimator::ALL.iter().filter(|e| !Estimator::PAPER.contains(e)) {
            est.check_params(self)?;
        }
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

    /// The validation split of `data`'s training frames.
    pub fn split_of(&self, data: &TrainSet) -> Result<Split, ModelError> {
        let split = self.split.split(&data.takes, data.meta.features.frame_rate_hz);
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
    /// `pca`), validating on the frames `split` holds back (what each
    /// estimator trains on: its [`EstimatorKind::fit`]).
    pub fn fit_estimator(&self, est: Estimator, data: &TrainSet, pca: &Pca, split: &Split, progress: &dyn Progress) -> Result<Fitted, ModelError> {
        if progress.cancelled() {
            return Err(ModelError::Cancelled);
        }
        let coefs = pca.project(&data.targets);
        est.fit_kind(self, &FitData { set: data, pca, coefs: &coefs, split }, progress)
    }

    /// PCA of the targets, then the linear map and the nets (and the
    /// [`extra`](Self::extra) estimators) from the features to the PCA
    /// coefficients.
    pub fn fit(&self, data: &TrainSet, progress: &dyn Progress) -> Result<FaceModel, ModelError> {
        self.check()?;
        let n = data.inputs.nrows();
        if data.targets.nrows() != n || data.targets.ncols() != data.meta.columns.len() {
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
        let fit_data = FitData { set: data, pca: &pca, coefs: &coefs, split: &split };
        step(Step::Linear)?;
        let mut fitted = vec![Estimator::Linear.fit_kind(self, &fit_data, progress)?, Estimator::Neural.fit_kind(self, &fit_data, progress)?];
        let mut extra = self.extra.clone();
        extra.sort();
        extra.dedup();
        for est in extra {
            progress.step(Step::Extra(est));
            fitted.push(self.fit_estimator(est, data, &pca, &split, progress)?);
        }
        let val_frames = split.val_frames();
        Ok(FaceModel {
            format: FORMAT.into(),
            version: VERSION,
            meta: data.meta.clone(),
            params: self.clone(),
            training: TrainingInfo { utterances: data.utterances.clone(), frames: n, val_frames, val_split: Some(split.method) },
            pca,
            fitted: FittedSet::new(fitted).map_err(ModelError::Data)?,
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

/// A trained model: feature settings, face-vector layout, PCA, and its
/// fitted estimators by name.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FaceModel {
    pub format: String,
    pub version: u32,
    /// The file's `corpus` … `regions`.
    #[serde(flatten)]
    pub meta: DataMeta,
    pub params: TrainParams,
    pub training: TrainingInfo,
    pub pca: Pca,
    /// The file's `linear`, `neural` (the paper's, always there), then
    /// those beyond the paper that were trained. Unknown fields are
    /// rejected here.
    #[serde(flatten)]
    pub fitted: FittedSet,
}

impl FaceModel {
    /// The estimators this model holds: the paper's two, then those
    /// trained beyond it.
    pub fn estimators(&self) -> Vec<Estimator> {
        self.fitted.estimators()
    }

    /// The fitted estimator of a kind, if the model holds one.
    pub fn get<K: Registered>(&self) -> Option<&K::Fitted> {
        self.fitted.get(K::ID).and_then(K::of)
    }

    /// The paper's linear map (in every model).
    pub fn linear(&self) -> &Linear {
        self.get::<linear::LinearEstimator>().expect("every model holds the paper's linear map")
    }

    /// The paper's nets (in every model).
    pub fn neural(&self) -> &Neural {
        self.get::<neural::NeuralEstimator>().expect("every model holds the paper's nets")
    }

    /// The shapes its estimators must match.
    pub fn shape(&self) -> Shape {
        Shape { dims: self.meta.features.dims(), context: self.params.context, k: self.pca.k }
    }

    /// Recovered face vectors x = U p + mean (frames × columns, not yet
    /// smoothed) from one utterance's features (frames × dims). An
    /// estimator the model does not hold, or a context longer than the
    /// utterance, is an error.
    pub fn recover(&self, inputs: &DMatrix<f64>, estimator: Estimator) -> Result<DMatrix<f64>, ModelError> {
        let features = &self.meta.features;
        if inputs.ncols() != features.dims() {
            return Err(ModelError::Data(format!(
                "features of {} dims given to a model trained on {} ({} features)",
                inputs.ncols(),
                features.dims(),
                features.label()
            )));
        }
        let fitted = self.fitted.get(estimator).ok_or_else(|| {
            ModelError::Data(format!(
                "the model has no `{}` estimator (it has: {}; train it with --estimators)",
                estimator.name(),
                Estimator::names(&self.estimators())
            ))
        })?;
        Ok(self.pca.reconstruct(&fitted.predict(inputs, self.params.context)?))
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
        let c = self.meta.columns.len();
        self.meta.features.validate().map_err(|e| e.to_string())?;
        if self.pca.dims != c {
            return Err(format!("PCA over {} dims, {} columns", self.pca.dims, c));
        }
        self.pca.check_shapes()?;
        let shape = self.shape();
        for fitted in self.fitted.in_file_order() {
            fitted.check_shapes(&shape)?;
        }
        for s in &self.meta.sources {
            if s.columns.iter().any(|&i| i >= c) {
                return Err(format!("source `{}` points past the {c} columns", s.name));
            }
        }
        for r in &self.meta.regions {
            if r.columns.iter().any(|&i| i >= c) {
                return Err(format!("region `{}` points past the {c} columns", r.name));
            }
        }
        let (linear, neural) = (self.linear(), self.neural());
        let all = self
            .pca
            .mean
            .iter()
            .chain(&self.pca.components)
            .chain(&linear.weights)
            .chain(&linear.bias)
            .chain(neural.nets.iter().flat_map(|n| n.w1.iter().chain(&n.b1).chain(&n.w2).chain(std::iter::once(&n.b2))));
        if all.into_iter().any(|v| !v.is_finite()) {
            return Err("non-finite weights".into());
        }
        Ok(())
    }
}
