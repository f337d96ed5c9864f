//! The paper's linear estimator (its eq. 9-11): the affine least-squares map
//! from the feature vector f to the PCA coefficients p, p = W f + b, with an
//! optional ridge penalty λ‖W‖² (the bias is not penalised).

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use super::{EstimatorKind, FitData, ModelError, Progress, Shape, TrainParams};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinearParams {
    /// Ridge penalty λ on the weights (0 = ordinary least squares, the paper).
    pub ridge: f64,
}

impl Default for LinearParams {
    fn default() -> Self {
        Self { ridge: 0.0 }
    }
}

impl LinearParams {
    pub fn check(&self) -> Result<(), ModelError> {
        if !(self.ridge.is_finite() && self.ridge >= 0.0) {
            return Err(ModelError::Params(format!("ridge {} must be >= 0", self.ridge)));
        }
        Ok(())
    }

    /// Fits W, b on `f` (frames × inputs) and `p` (frames × outputs).
    pub fn fit(&self, f: &DMatrix<f64>, p: &DMatrix<f64>) -> Result<Linear, ModelError> {
        self.check()?;
        let (n, d) = f.shape();
        let k = p.ncols();
        if p.nrows() != n {
            return Err(ModelError::Data(format!("{n} feature frames but {} target frames", p.nrows())));
        }
        if n < d + 1 {
            return Err(ModelError::Data(format!(
                "{n} training frames for the linear map's {} parameters per output",
                d + 1
            )));
        }
        if f.iter().chain(p.iter()).any(|v| !v.is_finite()) {
            return Err(ModelError::Data("NaN or Inf in the training data".into()));
        }
        let mut a = DMatrix::from_element(n, d + 1, 1.0);
        a.view_mut((0, 0), (n, d)).copy_from(f);
        let x = if self.ridge == 0.0 {
            // Least squares through the SVD (more accurate than the normal
            // equations). A rank-deficient A (a constant or duplicated
            // feature) is an error: the map would not be unique.
            let svd = a.svd(true, true);
            let smax = svd.singular_values.max();
            let smin = svd.singular_values.min();
            if !(smin > 1e-10 * smax) {
                return Err(ModelError::Data(
                    "the features are linearly dependent (a constant or duplicated feature): \
                     the least-squares map is not unique; use a ridge penalty"
                        .into(),
                ));
            }
            svd.solve(p, 0.0).map_err(|e| ModelError::Data(e.to_string()))?
        } else {
            let mut ata = a.tr_mul(&a);
            for j in 0..d {
                ata[(j, j)] += self.ridge;
            }
            let aty = a.tr_mul(p);
            let chol = ata
                .cholesky()
                .ok_or_else(|| ModelError::Data("the ridge normal equations are not positive definite".into()))?;
            chol.solve(&aty)
        };
        // x is (d+1) × k: rows 0..d are Wᵀ, row d is b.
        let weights = (0..k).flat_map(|o| (0..d).map(move |j| (o, j))).map(|(o, j)| x[(j, o)]).collect();
        let bias = (0..k).map(|o| x[(d, o)]).collect();
        Ok(Linear { inputs: d, outputs: k, weights, bias, ridge: self.ridge })
    }
}

/// A fitted affine map.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Linear {
    pub inputs: usize,
    pub outputs: usize,
    /// outputs × inputs, row-major.
    pub weights: Vec<f64>,
    pub bias: Vec<f64>,
    pub ridge: f64,
}

impl Linear {
    /// p = W f + b for each row of `f` (frames × inputs).
    pub fn predict(&self, f: &DMatrix<f64>) -> DMatrix<f64> {
        DMatrix::from_fn(f.nrows(), self.outputs, |r, o| {
            let w = &self.weights[o * self.inputs..(o + 1) * self.inputs];
            self.bias[o] + w.iter().enumerate().map(|(j, wj)| wj * f[(r, j)]).sum::<f64>()
        })
    }

    pub(crate) fn check_shapes(&self) -> Result<(), String> {
        if self.weights.len() != self.inputs * self.outputs || self.bias.len() != self.outputs {
            return Err("linear map arrays do not match its dimensions".into());
        }
        Ok(())
    }
}

/// The paper's affine least-squares map on one frame.
pub struct LinearEstimator;

impl EstimatorKind for LinearEstimator {
    const NAME: &'static str = "linear";
    const ABOUT: &'static str = "The paper's affine least-squares map on one frame";
    type Params = LinearParams;
    type Fitted = Linear;

    fn params(params: &TrainParams) -> LinearParams {
        params.linear.clone()
    }
    fn check(params: &TrainParams) -> Result<(), ModelError> {
        params.linear.check()
    }
    fn fit(params: &TrainParams, data: &FitData, _: &dyn Progress) -> Result<Linear, ModelError> {
        params.linear.fit(&data.set.inputs, data.coefs)
    }
    fn predict(fitted: &Linear, inputs: &DMatrix<f64>, _: usize) -> Result<DMatrix<f64>, ModelError> {
        Ok(fitted.predict(inputs))
    }
    fn check_shapes(fitted: &Linear, shape: &Shape) -> Result<(), String> {
        shape.expect("linear map", fitted.inputs, fitted.outputs, shape.dims)?;
        fitted.check_shapes()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_exact_affine_map() {
        let f = DMatrix::from_fn(200, 3, |r, j| ((r as f64) * 0.37 * (j + 1) as f64 + j as f64).sin());
        let w = [[1.0, -2.0, 0.5], [0.0, 3.0, -1.0]];
        let b = [0.25, -4.0];
        let p = DMatrix::from_fn(200, 2, |r, o| b[o] + (0..3).map(|j| w[o][j] * f[(r, j)]).sum::<f64>());
        let lin = LinearParams::default().fit(&f, &p).unwrap();
        for o in 0..2 {
            assert!((lin.bias[o] - b[o]).abs() < 1e-12);
            for j in 0..3 {
                assert!((lin.weights[o * 3 + j] - w[o][j]).abs() < 1e-12);
            }
        }
        assert!((lin.predict(&f) - &p).abs().max() < 1e-12);
        // Ridge shrinks the weights.
        let r = LinearParams { ridge: 100.0 }.fit(&f, &p).unwrap();
        let norm = |l: &Linear| l.weights.iter().map(|v| v * v).sum::<f64>();
        assert!(norm(&r) < norm(&lin));
    }

    #[test]
    fn rejects_too_few_frames_and_collinear_features() {
        let f = DMatrix::from_fn(3, 3, |r, j| (r + j) as f64);
        let p = DMatrix::from_element(3, 1, 1.0);
        assert!(matches!(LinearParams::default().fit(&f, &p), Err(ModelError::Data(_))));
        let f = DMatrix::from_fn(50, 2, |r, _| r as f64);
        let p = DMatrix::from_element(50, 1, 1.0);
        assert!(LinearParams::default().fit(&f, &p).is_err());
        assert!(LinearParams { ridge: 1.0 }.fit(&f, &p).is_ok());
    }
}
