//! The one estimator interface (linfa's shape) and the registry macro.
//!
//! Every estimator is a unit type implementing [`EstimatorKind`] in its own
//! file: its settings are checked up front ([`EstimatorKind::check`]), then
//! [`EstimatorKind::fit`] turns a training set into the fitted estimator
//! (a plain serde struct), which [`EstimatorKind::predict`]s and whose
//! shapes [`EstimatorKind::check_shapes`] verifies against the model's.
//! The [`registry!`] invocation in [`super`] lists the kinds once and
//! derives from that list the [`super::Estimator`] names, the
//! [`super::Fitted`] enum that dispatches to them, and the settings of the
//! estimators beyond the paper ([`super::ExtraSettings`]).

use nalgebra::DMatrix;
use serde::Serialize;
use serde::de::DeserializeOwned;

use super::split::Split;
use super::{ModelError, Pca, Progress, TrainParams, TrainSet};

/// What an estimator's training sees: the training set, its PCA, the PCA
/// coefficients of its complete frames and the validation split.
pub struct FitData<'a> {
    pub set: &'a TrainSet,
    pub pca: &'a Pca,
    /// PCA coefficients of `set.targets` (complete frames × K).
    pub coefs: &'a DMatrix<f64>,
    pub split: &'a Split,
}

/// The model's shapes a fitted estimator must match.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shape {
    /// Feature dims of one frame.
    pub dims: usize,
    /// The ±k frames of context ([`TrainParams::context`]).
    pub context: usize,
    /// PCA coefficients K.
    pub k: usize,
}

impl Shape {
    /// Dims of one frame stacked with ±`context` frames.
    pub fn stacked_dims(&self) -> usize {
        self.dims * (2 * self.context + 1)
    }

    /// The error of a fitted map `inputs`→`outputs` that should be
    /// `want_inputs`→K (`what` names it).
    pub fn expect(&self, what: &str, inputs: usize, outputs: usize, want_inputs: usize) -> Result<(), String> {
        if inputs != want_inputs || outputs != self.k {
            return Err(format!("{what} {inputs}→{outputs}, expected {want_inputs}→{}", self.k));
        }
        Ok(())
    }
}

/// One estimator: its name, settings, training and prediction.
pub trait EstimatorKind {
    /// The name in model files, on the command line and in reports.
    const NAME: &'static str;
    /// One line for `--help` and the docs.
    const ABOUT: &'static str;
    /// True for the estimators that read ±k frames of stacked context.
    const USES_CONTEXT: bool = false;
    /// The settings (stored in [`TrainParams`]).
    type Params: Clone + PartialEq + std::fmt::Debug + Serialize + DeserializeOwned;
    /// The fitted estimator, as stored in the model file.
    type Fitted: Clone + PartialEq + std::fmt::Debug + Serialize + DeserializeOwned;

    /// The settings in force in `params` (defaults where none are given).
    fn params(params: &TrainParams) -> Self::Params;
    /// Checks the settings in force, before any training.
    fn check(params: &TrainParams) -> Result<(), ModelError>;
    /// Fits the estimator (features → PCA coefficients) on `data`.
    fn fit(params: &TrainParams, data: &FitData, progress: &dyn Progress) -> Result<Self::Fitted, ModelError>;
    /// PCA coefficients (frames × K) of one utterance's features (frames ×
    /// dims); `context_k` is the model's ±k.
    fn predict(fitted: &Self::Fitted, inputs: &DMatrix<f64>, context_k: usize) -> Result<DMatrix<f64>, ModelError>;
    /// Checks the fitted shapes against the model's.
    fn check_shapes(fitted: &Self::Fitted, shape: &Shape) -> Result<(), String>;
    /// The ±frames of context one prediction sees, for reports (the
    /// model's ±k for the context estimators, else 0).
    fn context_frames(params: &TrainParams) -> usize {
        if Self::USES_CONTEXT { params.context } else { 0 }
    }
}

/// The estimator's entry in the registry (implemented by [`registry!`]).
pub trait Registered: EstimatorKind {
    const ID: super::Estimator;
    /// The fitted estimator, if `fitted` is one of this kind.
    fn of(fitted: &super::Fitted) -> Option<&Self::Fitted>;
}

/// ±k-frame stacking of one utterance's features, with the model's error.
pub(crate) fn stack(inputs: &DMatrix<f64>, context_k: usize) -> Result<DMatrix<f64>, ModelError> {
    crate::features::context::stack(inputs, context_k).map_err(|e| ModelError::Data(e.to_string()))
}

/// Lists the estimators once: the paper's (always trained, settings in
/// fixed fields of [`TrainParams`]), then those beyond it (trained on
/// request, settings in [`super::ExtraSettings`] under their field name).
/// The list order is the order of [`super::Estimator::ALL`], of reports and
/// of the estimators beyond the paper in the model file.
macro_rules! registry {
    (
        paper { $( $(#[$pdoc:meta])* $pvar:ident => $pkind:ty ),* $(,)? }
        extra { $( $(#[$edoc:meta])* $evar:ident $efield:ident => $ekind:ty ),* $(,)? }
    ) => {
        /// The estimators a model can hold, by name.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
        #[serde(rename_all = "lowercase")]
        pub enum Estimator {
            $( $(#[$pdoc])* $pvar, )*
            $( $(#[$edoc])* $evar, )*
        }

        impl Estimator {
            /// The paper's estimators, in every model.
            pub const PAPER: &'static [Estimator] = &[$(Estimator::$pvar),*];
            /// Every estimator, in the registry's order.
            pub const ALL: &'static [Estimator] = &[$(Estimator::$pvar,)* $(Estimator::$evar),*];

            pub fn name(self) -> &'static str {
                match self {
                    $( Estimator::$pvar => <$pkind as EstimatorKind>::NAME, )*
                    $( Estimator::$evar => <$ekind as EstimatorKind>::NAME, )*
                }
            }

            /// One line about it, for `--help`.
            pub fn about(self) -> &'static str {
                match self {
                    $( Estimator::$pvar => <$pkind as EstimatorKind>::ABOUT, )*
                    $( Estimator::$evar => <$ekind as EstimatorKind>::ABOUT, )*
                }
            }

            /// True for the estimators that read ±k frames of stacked context.
            pub fn uses_context(self) -> bool {
                match self {
                    $( Estimator::$pvar => <$pkind as EstimatorKind>::USES_CONTEXT, )*
                    $( Estimator::$evar => <$ekind as EstimatorKind>::USES_CONTEXT, )*
                }
            }

            /// The ±frames one prediction sees under `params`, for reports.
            pub fn context_frames(self, params: &TrainParams) -> usize {
                match self {
                    $( Estimator::$pvar => <$pkind as EstimatorKind>::context_frames(params), )*
                    $( Estimator::$evar => <$ekind as EstimatorKind>::context_frames(params), )*
                }
            }

            fn check_params(self, params: &TrainParams) -> Result<(), ModelError> {
                match self {
                    $( Estimator::$pvar => <$pkind as EstimatorKind>::check(params), )*
                    $( Estimator::$evar => <$ekind as EstimatorKind>::check(params), )*
                }
            }

            fn fit_kind(self, params: &TrainParams, data: &FitData, progress: &dyn Progress) -> Result<Fitted, ModelError> {
                Ok(match self {
                    $( Estimator::$pvar => Fitted::$pvar(<$pkind as EstimatorKind>::fit(params, data, progress)?), )*
                    $( Estimator::$evar => Fitted::$evar(<$ekind as EstimatorKind>::fit(params, data, progress)?), )*
                })
            }

            /// The fitted estimator of this kind in a model file's map
            /// (None: `null`).
            fn next_fitted<'de, A: serde::de::MapAccess<'de>>(self, map: &mut A) -> Result<Option<Fitted>, A::Error> {
                Ok(match self {
                    $( Estimator::$pvar => map.next_value::<Option<<$pkind as EstimatorKind>::Fitted>>()?.map(Fitted::$pvar), )*
                    $( Estimator::$evar => map.next_value::<Option<<$ekind as EstimatorKind>::Fitted>>()?.map(Fitted::$evar), )*
                })
            }
        }

        /// One fitted estimator: features → PCA coefficients.
        #[derive(Debug, Clone, PartialEq)]
        pub enum Fitted {
            $( $pvar(<$pkind as EstimatorKind>::Fitted), )*
            $( $evar(<$ekind as EstimatorKind>::Fitted), )*
        }

        impl Fitted {
            pub fn estimator(&self) -> Estimator {
                match self {
                    $( Fitted::$pvar(_) => Estimator::$pvar, )*
                    $( Fitted::$evar(_) => Estimator::$evar, )*
                }
            }

            /// PCA coefficients (frames × K) of one utterance's features
            /// (frames × dims); `context_k` is the model's ±k.
            pub fn predict(&self, inputs: &DMatrix<f64>, context_k: usize) -> Result<DMatrix<f64>, ModelError> {
                match self {
                    $( Fitted::$pvar(f) => <$pkind as EstimatorKind>::predict(f, inputs, context_k), )*
                    $( Fitted::$evar(f) => <$ekind as EstimatorKind>::predict(f, inputs, context_k), )*
                }
            }

            /// Checks the fitted shapes against the model's.
            pub fn check_shapes(&self, shape: &Shape) -> Result<(), String> {
                match self {
                    $( Fitted::$pvar(f) => <$pkind as EstimatorKind>::check_shapes(f, shape), )*
                    $( Fitted::$evar(f) => <$ekind as EstimatorKind>::check_shapes(f, shape), )*
                }
            }
        }

        impl Serialize for Fitted {
            fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                match self {
                    $( Fitted::$pvar(f) => f.serialize(s), )*
                    $( Fitted::$evar(f) => f.serialize(s), )*
                }
            }
        }

        $(
            impl Registered for $pkind {
                const ID: Estimator = Estimator::$pvar;
                fn of(fitted: &Fitted) -> Option<&Self::Fitted> {
                    match fitted { Fitted::$pvar(f) => Some(f), _ => None }
                }
            }
        )*
        $(
            impl Registered for $ekind {
                const ID: Estimator = Estimator::$evar;
                fn of(fitted: &Fitted) -> Option<&Self::Fitted> {
                    match fitted { Fitted::$evar(f) => Some(f), _ => None }
                }
            }
        )*

        /// The settings of the estimators beyond the paper, each under its
        /// name (absent: the defaults, seeded by the paper's nets' seed).
        #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
        pub struct ExtraSettings {
            $(
                #[serde(default, skip_serializing_if = "Option::is_none")]
                pub $efield: Option<<$ekind as EstimatorKind>::Params>,
            )*
        }
    };
}
pub(crate) use registry;
