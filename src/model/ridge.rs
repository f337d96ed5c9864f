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

use super::estimator::stack;
use super::{EstimatorKind, FitData, Linear, ModelError, Pca, Progress, Sequence, Shape, TrainParams, TrainSet};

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

/// Sums over a set of frames (rows), shifted by a fixed origin for
/// accuracy: n, Σ(x − s), Σ(y − t), Σ(x − s)(x − s)ᵀ, Σ(x − s)(y − t)ᵀ and
/// Σ(y − t)² per output. Everything the ridge map and its validation MSE
/// need, so that the stacked rows are never all held in memory: blocks of
/// rows are added as they are made ([`Moments::add`]), and sets add up.
#[derive(Debug, Clone, PartialEq)]
pub struct Moments {
    pub n: usize,
    d: usize,
    k: usize,
    shift_x: Vec<f64>,
    shift_y: Vec<f64>,
    sx: Vec<f64>,
    sy: Vec<f64>,
    /// d × d, row-major.
    sxx: Vec<f64>,
    /// d × k, row-major.
    sxy: Vec<f64>,
    syy: Vec<f64>,
}

impl Moments {
    /// Empty sums for rows of `d` inputs and `k` outputs around the origin
    /// (`shift_x`, `shift_y`): any typical row (a mean of some rows) keeps
    /// the sums well conditioned.
    pub fn new(shift_x: Vec<f64>, shift_y: Vec<f64>) -> Self {
        let (d, k) = (shift_x.len(), shift_y.len());
        Self { n: 0, d, k, shift_x, shift_y, sx: vec![0.0; d], sy: vec![0.0; k], sxx: vec![0.0; d * d], sxy: vec![0.0; d * k], syy: vec![0.0; k] }
    }

    /// An empty set with the same origin.
    pub fn empty_like(&self) -> Self {
        Self::new(self.shift_x.clone(), self.shift_y.clone())
    }

    /// Adds the rows of `x` (rows × d) and `y` (rows × k).
    pub fn add(&mut self, x: &DMatrix<f64>, y: &DMatrix<f64>) {
        let (rows, d, k) = (x.nrows(), self.d, self.k);
        assert!(x.ncols() == d && y.ncols() == k && y.nrows() == rows);
        if rows == 0 {
            return;
        }
        let xs = DMatrix::from_fn(rows, d, |r, c| x[(r, c)] - self.shift_x[c]);
        let ys = DMatrix::from_fn(rows, k, |r, c| y[(r, c)] - self.shift_y[c]);
        for c in 0..d {
            self.sx[c] += xs.column(c).sum();
        }
        for c in 0..k {
            self.sy[c] += ys.column(c).sum();
            self.syy[c] += ys.column(c).norm_squared();
        }
        // SAFETY: xs and ys are column-major rows × d and rows × k: xsᵀ(i, r)
        // = xs[r + i·rows] (row stride rows, column stride 1), xs(r, j) =
        // xs[r + j·rows] (1, rows); the outputs are d × d and d × k row-major.
        unsafe {
            matrixmultiply::dgemm(d, rows, d, 1.0, xs.as_ptr(), rows as isize, 1, xs.as_ptr(), 1, rows as isize, 1.0, self.sxx.as_mut_ptr(), d as isize, 1);
            matrixmultiply::dgemm(d, rows, k, 1.0, xs.as_ptr(), rows as isize, 1, ys.as_ptr(), 1, rows as isize, 1.0, self.sxy.as_mut_ptr(), k as isize, 1);
        }
        self.n += rows;
    }

    /// Adds another set with the same origin.
    pub fn merge(&mut self, other: &Moments) {
        assert!(self.shift_x == other.shift_x && self.shift_y == other.shift_y);
        self.n += other.n;
        for (a, b) in [(&mut self.sx, &other.sx), (&mut self.sy, &other.sy), (&mut self.sxx, &other.sxx), (&mut self.sxy, &other.sxy), (&mut self.syy, &other.syy)] {
            for (x, y) in a.iter_mut().zip(b) {
                *x += y;
            }
        }
    }

    /// Means of the inputs and outputs.
    fn means(&self) -> (Vec<f64>, Vec<f64>) {
        let n = self.n.max(1) as f64;
        (
            self.sx.iter().zip(&self.shift_x).map(|(s, o)| s / n + o).collect(),
            self.sy.iter().zip(&self.shift_y).map(|(s, o)| s / n + o).collect(),
        )
    }

    /// Σ (x − mx)(x − mx)ᵀ (d × d) and Σ (x − mx)(y − my)ᵀ (d × k) about
    /// other centres `mx`, `my`.
    fn centred(&self, mx: &[f64], my: &[f64]) -> (DMatrix<f64>, DMatrix<f64>) {
        let (d, k, n) = (self.d, self.k, self.n as f64);
        let a: Vec<f64> = mx.iter().zip(&self.shift_x).map(|(m, s)| m - s).collect();
        let b: Vec<f64> = my.iter().zip(&self.shift_y).map(|(m, s)| m - s).collect();
        let xx = DMatrix::from_fn(d, d, |i, j| self.sxx[i * d + j] - a[i] * self.sx[j] - self.sx[i] * a[j] + n * a[i] * a[j]);
        let xy = DMatrix::from_fn(d, k, |i, j| self.sxy[i * k + j] - a[i] * self.sy[j] - self.sx[i] * b[j] + n * a[i] * b[j]);
        (xx, xy)
    }

    /// Σ ‖y − my‖² over the rows.
    fn centred_yy(&self, my: &[f64]) -> f64 {
        let n = self.n as f64;
        (0..self.k)
            .map(|c| {
                let b = my[c] - self.shift_y[c];
                self.syy[c] - 2.0 * b * self.sy[c] + n * b * b
            })
            .sum()
    }
}

/// The penalised normal equations of standardised inputs, diagonalised once
/// so that every α costs one back-substitution; made from [`Moments`].
struct Solver {
    mean_x: Vec<f64>,
    sd_x: Vec<f64>,
    mean_y: Vec<f64>,
    vecs: DMatrix<f64>,
    vals: Vec<f64>,
    /// Vᵀ Zᵀ Yc (d × k).
    proj: DMatrix<f64>,
    frames: usize,
}

impl Solver {
    /// Over the rows summed in `m`: z-scores of the inputs (s.d. 1 for a
    /// constant column, whose weight the penalty then drives to zero),
    /// centred outputs.
    fn new(m: &Moments) -> Self {
        let (mean_x, mean_y) = m.means();
        let (xx, xy) = m.centred(&mean_x, &mean_y);
        let n = m.n as f64;
        let sd_x: Vec<f64> = (0..m.d).map(|c| {
            let v = xx[(c, c)] / n;
            if v > 1e-24 { v.sqrt() } else { 1.0 }
        }).collect();
        let gram = DMatrix::from_fn(m.d, m.d, |i, j| xx[(i, j)] / (sd_x[i] * sd_x[j]));
        let zy = DMatrix::from_fn(m.d, m.k, |i, j| xy[(i, j)] / sd_x[i]);
        let eig = SymmetricEigen::new(gram);
        let proj = eig.eigenvectors.tr_mul(&zy);
        Self { mean_x, sd_x, mean_y, vals: eig.eigenvalues.iter().map(|v| v.max(0.0)).collect(), vecs: eig.eigenvectors, proj, frames: m.n }
    }

    /// Mean squared error (per output value) of the map `w` (weights on
    /// this solver's z-scores) on the rows summed in `val`, from their sums.
    fn val_mse(&self, w: &DMatrix<f64>, val: &Moments) -> f64 {
        let (xx, xy) = val.centred(&self.mean_x, &self.mean_y);
        let d = self.sd_x.len();
        let zz = DMatrix::from_fn(d, d, |i, j| xx[(i, j)] / (self.sd_x[i] * self.sd_x[j]));
        let zy = DMatrix::from_fn(d, w.ncols(), |i, j| xy[(i, j)] / self.sd_x[i]);
        let sse = val.centred_yy(&self.mean_y) - 2.0 * w.dot(&zy) + w.dot(&(&zz * w));
        sse.max(0.0) / (val.n * w.ncols()).max(1) as f64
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
        let n = f.nrows();
        if p.nrows() != n || val.len() != n {
            return Err(ModelError::Data(format!("{n} feature frames but {} target frames and {} split entries", p.nrows(), val.len())));
        }
        if f.iter().chain(p.iter()).any(|v| !v.is_finite()) {
            return Err(ModelError::Data("NaN or Inf in the training data".into()));
        }
        use super::split::select_rows;
        let (ft, pt) = (select_rows(f, val, false), select_rows(p, val, false));
        let (fv, pv) = (select_rows(f, val, true), select_rows(p, val, true));
        let mut train = Moments::new(column_means(&ft), column_means(&pt));
        train.add(&ft, &pt);
        let mut held = train.empty_like();
        held.add(&fv, &pv);
        self.fit_moments(&train, &held)
    }

    /// Picks α on the validation sums `val` for a map fitted on `train`,
    /// then fits on both with that α.
    pub fn fit_moments(&self, train: &Moments, val: &Moments) -> Result<(Linear, RidgeReport), ModelError> {
        if self.alphas.is_empty() || self.alphas.iter().any(|a| !(a.is_finite() && *a > 0.0)) {
            return Err(ModelError::Params("ridge: the candidate alphas must be positive and finite (at least one)".into()));
        }
        if train.n < 2 || val.n < 1 {
            return Err(ModelError::Data(format!(
                "{} training frames ({} for validation) are too few for the ridge map's validation",
                train.n + val.n,
                val.n
            )));
        }
        let head = Solver::new(train);
        let mut val_mse = Vec::with_capacity(self.alphas.len());
        let mut best = (f64::INFINITY, self.alphas[0]);
        for &alpha in &self.alphas {
            let mse = head.val_mse(&head.weights(alpha), val);
            val_mse.push(mse);
            if mse <= best.0 {
                best = (mse, alpha);
            }
        }
        let mut all = train.clone();
        all.merge(val);
        Ok((Solver::new(&all).linear(best.1), RidgeReport { alpha: best.1, val_mse }))
    }
}

/// Column means (the origin of a [`Moments`]).
pub fn column_means(x: &DMatrix<f64>) -> Vec<f64> {
    let n = x.nrows().max(1) as f64;
    x.column_iter().map(|c| c.sum() / n).collect()
}

/// A ridge map on ±k frames of context.
pub struct RidgeEstimator;

impl EstimatorKind for RidgeEstimator {
    const NAME: &'static str = "ridge";
    const ABOUT: &'static str = "A ridge map on ±k frames of context";
    const USES_CONTEXT: bool = true;
    type Params = RidgeParams;
    type Fitted = Linear;

    fn params(params: &TrainParams) -> RidgeParams {
        params.settings.ridge.clone().unwrap_or_default()
    }
    fn check(params: &TrainParams) -> Result<(), ModelError> {
        Self::params(params).check()
    }
    /// On the complete frames of each training utterance stacked with
    /// ±`context` frames, through their sums.
    fn fit(params: &TrainParams, data: &FitData, _: &dyn Progress) -> Result<Linear, ModelError> {
        let (train, held) = context_moments(params.context, data.set, data.pca, &data.split.val)?;
        Ok(Self::params(params).fit_moments(&train, &held)?.0)
    }
    fn predict(fitted: &Linear, inputs: &DMatrix<f64>, context_k: usize) -> Result<DMatrix<f64>, ModelError> {
        Ok(fitted.predict(&stack(inputs, context_k)?))
    }
    fn check_shapes(fitted: &Linear, shape: &Shape) -> Result<(), String> {
        shape.expect("ridge map", fitted.inputs, fitted.outputs, shape.stacked_dims())?;
        fitted.check_shapes()
    }
}

/// The ridge map's sums over the complete frames of every training
/// utterance stacked with ±`context` frames (training and validation
/// frames apart), without holding the stacked rows of more than a few
/// utterances at once: groups of utterances are summed in parallel and
/// the groups added in order, so the result does not depend on the
/// thread count.
fn context_moments(context: usize, data: &TrainSet, pca: &Pca, val: &[bool]) -> Result<(Moments, Moments), ModelError> {
    use rayon::prelude::*;
    if data.sequences.is_empty() {
        return Err(ModelError::Data("the context estimators need whole training utterances (none given)".into()));
    }
    // Each utterance's complete rows, stacked, with their split flags.
    let rows_of = |s: &Sequence, flags: &[bool]| -> Result<(DMatrix<f64>, DMatrix<f64>, Vec<bool>), ModelError> {
        let stacked = crate::features::context::stack(&s.inputs, context).map_err(|e| ModelError::Data(format!("training utterance {}: {e}", s.id)))?;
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
    let origin = Moments::new(column_means(&x0), column_means(&y0));
    const GROUP: usize = 4;
    let groups: Vec<(Moments, Moments)> = data
        .sequences
        .par_chunks(GROUP)
        .zip(offsets.par_chunks(GROUP))
        .map(|(seqs, offs)| {
            let (mut train, mut held) = (origin.empty_like(), origin.empty_like());
            for (s, &(start, n)) in seqs.iter().zip(offs) {
                let (x, y, flags) = rows_of(s, &val[start..start + n])?;
                train.add(&super::split::select_rows(&x, &flags, false), &super::split::select_rows(&y, &flags, false));
                held.add(&super::split::select_rows(&x, &flags, true), &super::split::select_rows(&y, &flags, true));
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


#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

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
        let mut m = Moments::new(vec![0.0; 5], vec![0.0]);
        m.add(&f, &p);
        let solver = Solver::new(&m);
        let lin = solver.linear(0.01);
        let w = solver.weights(0.01);
        for r in 0..5 {
            let z: Vec<f64> = (0..5).map(|c| (f[(r, c)] - solver.mean_x[c]) / solver.sd_x[c]).collect();
            let direct = solver.mean_y[0] + (0..5).map(|c| z[c] * w[(c, 0)]).sum::<f64>();
            assert!((lin.predict(&f.rows(r, 1).into_owned())[(0, 0)] - direct).abs() < 1e-10);
        }
    }

    /// Sums added block by block (at another origin) give the same α, the
    /// same map and the validation MSE computed directly from the rows.
    #[test]
    fn moments_match_the_rows() {
        let (f, p, _) = noisy_problem(300, 3, 20, 2.0);
        let val: Vec<bool> = (0..300).map(|r| r % 7 == 3).collect();
        let (direct, report) = RidgeParams::default().fit_split(&f, &p, &val).unwrap();
        use crate::model::split::select_rows;
        let mut train = Moments::new(vec![1.0; 23], vec![-3.0]);
        let mut held = train.empty_like();
        for start in (0..300).step_by(37) {
            let len = 37.min(300 - start);
            let (fb, pb) = (f.rows(start, len).into_owned(), p.rows(start, len).into_owned());
            let vb = &val[start..start + len];
            train.add(&select_rows(&fb, vb, false), &select_rows(&pb, vb, false));
            held.add(&select_rows(&fb, vb, true), &select_rows(&pb, vb, true));
        }
        let (streamed, report2) = RidgeParams::default().fit_moments(&train, &held).unwrap();
        assert_eq!(report.alpha, report2.alpha);
        for (a, b) in direct.weights.iter().zip(&streamed.weights) {
            assert!((a - b).abs() < 1e-9 * (1.0 + a.abs()), "{a} vs {b}");
        }
        // The validation MSE of each α against predictions on the rows.
        let (ft, pt) = (select_rows(&f, &val, false), select_rows(&p, &val, false));
        let mut m = Moments::new(vec![0.0; 23], vec![0.0]);
        m.add(&ft, &pt);
        let solver = Solver::new(&m);
        let (fv, pv) = (select_rows(&f, &val, true), select_rows(&p, &val, true));
        for (i, &alpha) in RidgeParams::default().alphas.iter().enumerate() {
            let pred = solver.linear(alpha).predict(&fv);
            let mse = (&pred - &pv).iter().map(|e| e * e).sum::<f64>() / pred.len() as f64;
            assert!((mse - report.val_mse[i]).abs() < 1e-9 * (1.0 + mse), "alpha {alpha}: {mse} vs {}", report.val_mse[i]);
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
