//! The paper's estimators and the model file.
//!
//! Shape (linfa's): parameters checked up front → `fit(&TrainSet)` →
//! [`FaceModel`], a plain serde struct with `predict`. The model file is
//! JSON (see [`FaceModel::save`]); the same data and seed give a
//! byte-identical file.

pub mod linear;
pub mod mlp;
pub mod neural;
pub mod pca;
pub mod ridge;
pub mod tcn;

use std::path::{Path, PathBuf};

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use crate::features::FeatureConfig;
pub use linear::{Linear, LinearParams};
pub use neural::{Neural, NeuralParams, Progress, Quiet};
pub use pca::{Pca, PcaParams};

/// Errors of the model module.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error("invalid model setting: {0}")]
    Params(String),
    #[error("{0}")]
    Data(String),
    #[error("{path}: {msg}")]
    File { path: PathBuf, msg: String },
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
}

/// The estimators a model holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Estimator {
    Neural,
    Linear,
}

impl Estimator {
    pub const ALL: [Estimator; 2] = [Estimator::Neural, Estimator::Linear];
    pub fn name(self) -> &'static str {
        match self {
            Estimator::Neural => "neural",
            Estimator::Linear => "linear",
        }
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
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TrainParams {
    pub pca: PcaParams,
    pub linear: LinearParams,
    pub neural: NeuralParams,
    pub smoothing: Smoothing,
}

impl TrainParams {
    pub fn check(&self) -> Result<(), ModelError> {
        self.pca.check()?;
        self.linear.check()?;
        self.neural.check()?;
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

    /// PCA of the targets, then the linear map and the nets from the
    /// features to the PCA coefficients.
    pub fn fit(&self, data: &TrainSet, progress: &dyn Progress) -> Result<FaceModel, ModelError> {
        self.check()?;
        let n = data.inputs.nrows();
        if data.targets.nrows() != n || data.targets.ncols() != data.columns.len() {
            return Err(ModelError::Data("training inputs and targets do not match".into()));
        }
        let pca = self.pca.fit(&data.targets)?;
        let coefs = pca.project(&data.targets);
        let linear = self.linear.fit(&data.inputs, &coefs)?;
        let neural = self.neural.fit(&data.inputs, &coefs, progress)?;
        let val_frames = if self.neural.val_fraction > 0.0 { ((n as f64) * self.neural.val_fraction).ceil() as usize } else { 0 };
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
            training: TrainingInfo { utterances: data.utterances.clone(), frames: n, val_frames },
            pca,
            linear,
            neural,
        })
    }
}

/// What the model was trained on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainingInfo {
    pub utterances: Vec<String>,
    pub frames: usize,
    /// Of `frames`, the last `val_frames` were the nets' validation block.
    pub val_frames: usize,
}

/// The `format` field of every model file.
pub const FORMAT: &str = "talkface-model";
/// The model file version this build reads and writes.
pub const VERSION: u32 = 1;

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
}

impl FaceModel {
    /// Recovered face vectors x = U p + mean (frames × columns, not yet
    /// smoothed) from features (frames × dims).
    pub fn recover(&self, inputs: &DMatrix<f64>, estimator: Estimator) -> DMatrix<f64> {
        let p = match estimator {
            Estimator::Neural => self.neural.predict(inputs),
            Estimator::Linear => self.linear.predict(inputs),
        };
        self.pca.reconstruct(&p)
    }

    /// Writes the model as JSON, atomically (temp file, then rename).
    pub fn save(&self, path: &Path) -> Result<(), ModelError> {
        let mut text = serde_json::to_string_pretty(self)
            .map_err(|e| ModelError::File { path: path.to_owned(), msg: e.to_string() })?;
        text.push('\n');
        crate::io::write_bytes_atomic(path, text.as_bytes()).map_err(|source| ModelError::Io { path: path.to_owned(), source })
    }

    /// Reads a model file, rejecting other formats, other versions and
    /// inconsistent shapes.
    pub fn load(path: &Path) -> Result<FaceModel, ModelError> {
        let bytes = std::fs::read(path).map_err(|source| ModelError::Io { path: path.to_owned(), source })?;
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
            Some(v) if v == VERSION as u64 => {}
            Some(v) => return Err(bad(format!("model file version {v}; this talkface reads version {VERSION}"))),
            None => return Err(bad("no model file version".into())),
        }
        let model: FaceModel = serde_json::from_value(value).map_err(|e| bad(format!("malformed model: {e}")))?;
        model.check_shapes().map_err(|m| bad(format!("inconsistent model: {m}")))?;
        Ok(model)
    }

    fn check_shapes(&self) -> Result<(), String> {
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
