//! A ridge map from (context-stacked) features to the PCA coefficients, its
//! penalty chosen on the training data.
//!
//! The inputs are standardised (z-scores over the training frames), so the
//! penalty means the same whatever the features' units; the penalty is
//! λ = α · n for n training frames, so α is on the scale of the inputs'
//! correlation matrix. α is picked from [`RidgeParams::alphas`] by the mean
//! squared error on the validation frames of the training set's split
//! ([`super::split`], as for the nets; [`RidgeParams::fit`] alone uses the
//! last `val_fraction` of the frames, contiguous), fitting on the others;
//! the map is then refitted on every training frame with that α. Held-out takes are never seen. The standardisation is folded
//! into the weights, so the result is a plain affine [`Linear`] map (its
//! `ridge` field holds the λ used, in standardised units).

use nalgebra::{DMatrix, SymmetricEigen};
use serde::{Deserialize, Serialize};

use super::{Linear, ModelError};

/// Settings of the ridge map.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RidgeParams {
    /// Candidate α (λ = α · frames), tried in order; ties go to the larger.
    pub alphas: Vec<f64>,
    /// Fraction of the training frames (the last ones) that picks α.
    pub val_fraction: f64,
}

impl Default for RidgeParams {
    fn default() -> Self {
        // 1e-6 … 10 in half decades.
        Self { alphas: (0..=14).map(|i| 10f64.powf(-6.0 + 0.5 * i as f64)).collect(), val_fraction: 0.15 }
    }
}

/// What the fit chose.
#[derive(Debug, Clone, PartialEq)]
pub struct RidgeReport {
    pub alpha: f64,
    /// Validation mean squared error (PCA-coefficient units) of each α.
    pub val_mse: Vec<f64>,
}

/// z-score statistics of the columns of `x` over its rows (s.d. 1 for a
/// constant column, whose weight the penalty then drives to zero).
fn column_stats(x: &DMatrix<f64>) -> (Vec<f64>, Vec<f64>) {
    let n = x.nrows() as f64;
    let mut mean = Vec::with_capacity(x.ncols());
    let mut sd = Vec::with_capacity(x.ncols());
    for c in x.column_iter() {
        let m = c.iter().sum::<f64>() / n;
        let v = c.iter().map(|v| (v - m).powi(2)).sum::<f64>() / n;
        mean.push(m);
        sd.push(if v > 1e-24 { v.sqrt() } else { 1.0 });
    }
    (mean, sd)
}

/// The penalised normal equations of standardised inputs, diagonalised once
/// so that every α costs one back-substitution.
struct Solver {
    mean_x: Vec<f64>,
    sd_x: Vec<f64>,
    mean_y: Vec<f64>,
    vecs: DMatrix<f64>,
    vals: Vec<f64>,
    /// Vᵀ Xᵀ Y (d × k).
    proj: DMatrix<f64>,
    frames: usize,
}

impl Solver {
    fn new(x: &DMatrix<f64>, y: &DMatrix<f64>) -> Self {
        let (mean_x, sd_x) = column_stats(x);
        let (n, d) = x.shape();
        let z = DMatrix::from_fn(n, d, |r, c| (x[(r, c)] - mean_x[c]) / sd_x[c]);
        let mean_y: Vec<f64> = y.column_iter().map(|c| c.iter().sum::<f64>() / n as f64).collect();
        let yc = DMatrix::from_fn(n, y.ncols(), |r, c| y[(r, c)] - mean_y[c]);
        let gram = z.tr_mul(&z);
        let eig = SymmetricEigen::new(gram);
        let proj = eig.eigenvectors.tr_mul(&z.tr_mul(&yc));
        Self { mean_x, sd_x, mean_y, vals: eig.eigenvalues.iter().map(|v| v.max(0.0)).collect(), vecs: eig.eigenvectors, proj, frames: n }
    }

    /// Weights on the standardised inputs (d × k) for λ = α · frames.
    fn weights(&self, alpha: f64) -> DMatrix<f64> {
        let lambda = alpha * self.frames as f64;
        let mut scaled = self.proj.clone();
        for (i, mut row) in scaled.row_iter_mut().enumerate() {
            row /= self.vals[i] + lambda;
        }
        &self.vecs * scaled
    }

    /// The affine map on the raw inputs.
    fn linear(&self, alpha: f64) -> Linear {
        let w = self.weights(alpha);
        let (d, k) = w.shape();
        let mut weights = vec![0.0; k * d];
        let mut bias = self.mean_y.clone();
        for o in 0..k {
            for j in 0..d {
                let wj = w[(j, o)] / self.sd_x[j];
                weights[o * d + j] = wj;
                bias[o] -= wj * self.mean_x[j];
            }
        }
        Linear { inputs: d, outputs: k, weights, bias, ridge: alpha * self.frames as f64 }
    }
}

impl RidgeParams {
    pub fn check(&self) -> Result<(), ModelError> {
        if self.alphas.is_empty() || self.alphas.iter().any(|a| !(a.is_finite() && *a > 0.0)) {
            return Err(ModelError::Params("ridge: the candidate alphas must be positive and finite (at least one)".into()));
        }
        if !(self.val_fraction > 0.0 && self.val_fraction < 0.5) {
            return Err(ModelError::Params(format!("ridge: validation fraction {} outside (0, 0.5)", self.val_fraction)));
        }
        Ok(())
    }

    /// Fits the map from `f` (frames × inputs) to `p` (frames × outputs),
    /// picking α on the last `val_fraction` of the frames.
    pub fn fit(&self, f: &DMatrix<f64>, p: &DMatrix<f64>) -> Result<(Linear, RidgeReport), ModelError> {
        self.check()?;
        self.fit_split(f, p, &super::split::Split::tail(f.nrows(), self.val_fraction).val)
    }

    /// [`RidgeParams::fit`] picking α on the frames where `val` is true.
    pub fn fit_split(&self, f: &DMatrix<f64>, p: &DMatrix<f64>, val: &[bool]) -> Result<(Linear, RidgeReport), ModelError> {
        if self.alphas.is_empty() || self.alphas.iter().any(|a| !(a.is_finite() && *a > 0.0)) {
            return Err(ModelError::Params("ridge: the candidate alphas must be positive and finite (at least one)".into()));
        }
        let n = f.nrows();
        if p.nrows() != n || val.len() != n {
            return Err(ModelError::Data(format!("{n} feature frames but {} target frames and {} split entries", p.nrows(), val.len())));
        }
        if f.iter().chain(p.iter()).any(|v| !v.is_finite()) {
            return Err(ModelError::Data("NaN or Inf in the training data".into()));
        }
        let n_val = val.iter().filter(|v| **v).count();
        if n - n_val < 2 || n_val < 1 {
            return Err(ModelError::Data(format!("{n} training frames ({n_val} for validation) are too few for the ridge map's validation")));
        }
        use super::split::select_rows;
        let head = Solver::new(&select_rows(f, val, false), &select_rows(p, val, false));
        let fv = select_rows(f, val, true);
        let pv = select_rows(p, val, true);
        let mut val_mse = Vec::with_capacity(self.alphas.len());
        let mut best = (f64::INFINITY, self.alphas[0]);
        for &alpha in &self.alphas {
            let pred = head.linear(alpha).predict(&fv);
            let mse = (&pred - &pv).iter().map(|e| e * e).sum::<f64>() / pred.len() as f64;
            val_mse.push(mse);
            if mse <= best.0 {
                best = (mse, alpha);
            }
        }
        let all = Solver::new(f, p);
        Ok((all.linear(best.1), RidgeReport { alpha: best.1, val_mse }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::neural::SplitMix64;

    fn noisy_problem(n: usize, useful: usize, useless: usize, noise: f64) -> (DMatrix<f64>, DMatrix<f64>, Vec<f64>) {
        let mut rng = SplitMix64::new(3);
        let d = useful + useless;
        let f = DMatrix::from_fn(n, d, |_, _| 3.0 * rng.uniform_pm1() + 1.0);
        let w: Vec<f64> = (0..useful).map(|j| 0.5 + j as f64).collect();
        let p = DMatrix::from_fn(n, 1, |r, _| 2.0 + (0..useful).map(|j| w[j] * f[(r, j)]).sum::<f64>() + noise * rng.uniform_pm1());
        (f, p, w)
    }

    /// Without noise the smallest penalty wins and the map is recovered.
    #[test]
    fn recovers_an_exact_map() {
        let (f, p, w) = noisy_problem(400, 4, 0, 0.0);
        let (lin, report) = RidgeParams::default().fit(&f, &p).unwrap();
        assert_eq!(report.alpha, RidgeParams::default().alphas[0]);
        for (j, wj) in w.iter().enumerate() {
            assert!((lin.weights[j] - wj).abs() < 1e-3, "{} vs {wj}", lin.weights[j]);
        }
        assert!((lin.bias[0] - 2.0).abs() < 1e-2);
    }

    /// Many useless inputs and few frames: validation picks a real penalty,
    /// which predicts new data better than the least-squares map.
    #[test]
    fn validation_picks_a_penalty_that_generalises() {
        let (f, p, _) = noisy_problem(120, 2, 60, 4.0);
        let (lin, report) = RidgeParams::default().fit(&f, &p).unwrap();
        assert!(report.alpha > 1e-3, "alpha {}", report.alpha);
        let ols = super::super::LinearParams::default().fit(&f, &p).unwrap();
        let (f2, p2, _) = {
            let mut rng = SplitMix64::new(11);
            let f2 = DMatrix::from_fn(500, 62, |_, _| 3.0 * rng.uniform_pm1() + 1.0);
            let p2 = DMatrix::from_fn(500, 1, |r, _| 2.0 + 0.5 * f2[(r, 0)] + 1.5 * f2[(r, 1)]);
            (f2, p2, ())
        };
        let err = |l: &Linear| (l.predict(&f2) - &p2).iter().map(|e| e * e).sum::<f64>();
        assert!(err(&lin) < err(&ols), "ridge {} vs least squares {}", err(&lin), err(&ols));
    }

    #[test]
    fn folded_standardisation_is_exact() {
        // The folded map equals standardise-then-map on new inputs.
        let (f, p, _) = noisy_problem(200, 3, 2, 0.5);
        let solver = Solver::new(&f, &p);
        let lin = solver.linear(0.01);
        let w = solver.weights(0.01);
        for r in 0..5 {
            let z: Vec<f64> = (0..5).map(|c| (f[(r, c)] - solver.mean_x[c]) / solver.sd_x[c]).collect();
            let direct = solver.mean_y[0] + (0..5).map(|c| z[c] * w[(c, 0)]).sum::<f64>();
            assert!((lin.predict(&f.rows(r, 1).into_owned())[(0, 0)] - direct).abs() < 1e-10);
        }
    }

    #[test]
    fn bad_settings_and_data() {
        let (f, p, _) = noisy_problem(50, 2, 0, 0.1);
        assert!(matches!(RidgeParams { alphas: vec![], ..Default::default() }.fit(&f, &p), Err(ModelError::Params(_))));
        assert!(matches!(RidgeParams { val_fraction: 0.7, ..Default::default() }.fit(&f, &p), Err(ModelError::Params(_))));
        let mut bad = f.clone();
        bad[(3, 1)] = f64::NAN;
        assert!(matches!(RidgeParams::default().fit(&bad, &p), Err(ModelError::Data(_))));
    }
}
