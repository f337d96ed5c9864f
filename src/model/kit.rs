//! The training kit the Adam-trained estimators share ([`super::mlp`],
//! [`super::tcn`]): Adam and its settings, the input/target
//! [`Standardizer`], the Adam + early-stopping epoch loop `EpochLoop`, the
//! deterministic chunked gradient sum `sum_chunks`, Glorot initialisation,
//! the minibatch shuffle, the GEMM wrapper and the [`Dense`] layer.
//!
//! Determinism: a minibatch's gradient is the sum, in a fixed order, of the
//! gradients of fixed chunks of [`CHUNK`] frames, which rayon may compute
//! on any thread, so the same data and seed give bit-identical weights
//! whatever the thread count.

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use super::ModelError;
use crate::rng::SplitMix64;

/// Frames per gradient chunk: the unit of parallel work. Fixed, so that the
/// result does not depend on the thread count.
pub const CHUNK: usize = 64;

/// Adam's settings (the MLP's and the TCN's).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct AdamConfig {
    /// Step size.
    pub learning_rate: f64,
    /// Decay of the first-moment estimate.
    pub beta1: f64,
    /// Decay of the second-moment estimate.
    pub beta2: f64,
    /// Added to √v̂.
    pub epsilon: f64,
    /// Decoupled weight decay λ (AdamW), on weights only; 0 = off.
    pub weight_decay: f64,
}

impl Default for AdamConfig {
    fn default() -> Self {
        Self { learning_rate: 1e-3, beta1: 0.9, beta2: 0.999, epsilon: 1e-8, weight_decay: 0.0 }
    }
}

impl AdamConfig {
    /// Checks the settings.
    pub fn check(&self) -> Result<(), ModelError> {
        let bad = |m: String| Err(ModelError::Params(m));
        if !(self.learning_rate.is_finite() && self.learning_rate > 0.0) {
            return bad(format!("learning rate {} must be positive", self.learning_rate));
        }
        if !((0.0..1.0).contains(&self.beta1) && (0.0..1.0).contains(&self.beta2)) {
            return bad(format!("Adam betas {} / {} outside [0, 1)", self.beta1, self.beta2));
        }
        if !(self.epsilon.is_finite() && self.epsilon > 0.0) {
            return bad(format!("Adam epsilon {} must be positive", self.epsilon));
        }
        if !(self.weight_decay.is_finite() && self.weight_decay >= 0.0) {
            return bad(format!("weight decay {} must be >= 0", self.weight_decay));
        }
        Ok(())
    }
}

/// Adam's state over a flat parameter vector.
pub(crate) struct Adam {
    config: AdamConfig,
    m: Vec<f64>,
    v: Vec<f64>,
    t: i32,
}

impl Adam {
    pub(crate) fn new(config: &AdamConfig, n: usize) -> Self {
        Self { config: config.clone(), m: vec![0.0; n], v: vec![0.0; n], t: 0 }
    }

    /// One step on `params` with gradient `grad`; `decay[i]` marks the
    /// parameters weight decay applies to.
    pub(crate) fn step(&mut self, params: &mut [f64], grad: &[f64], decay: &[bool]) {
        let c = &self.config;
        self.t += 1;
        let bc1 = 1.0 - c.beta1.powi(self.t);
        let bc2 = 1.0 - c.beta2.powi(self.t);
        for i in 0..params.len() {
            let g = grad[i];
            self.m[i] = c.beta1 * self.m[i] + (1.0 - c.beta1) * g;
            self.v[i] = c.beta2 * self.v[i] + (1.0 - c.beta2) * g * g;
            let mhat = self.m[i] / bc1;
            let vhat = self.v[i] / bc2;
            params[i] -= c.learning_rate * mhat / (vhat.sqrt() + c.epsilon);
            if decay[i] && c.weight_decay > 0.0 {
                params[i] -= c.learning_rate * c.weight_decay * params[i];
            }
        }
    }
}

/// Per-column affine scaling y = (x − mean) / scale, stored in a model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Standardizer {
    /// Column means of the training data.
    pub mean: Vec<f64>,
    /// Column scales (> 0).
    pub scale: Vec<f64>,
}

fn column_stats(mats: &[&DMatrix<f64>]) -> (Vec<f64>, Vec<f64>) {
    let dims = mats.first().map_or(0, |m| m.ncols());
    let n: usize = mats.iter().map(|m| m.nrows()).sum();
    let mut mean = vec![0.0; dims];
    let mut var = vec![0.0; dims];
    if n == 0 {
        return (mean, var);
    }
    for m in mats {
        for (c, col) in m.column_iter().enumerate() {
            mean[c] += col.sum();
        }
    }
    for v in &mut mean {
        *v /= n as f64;
    }
    for m in mats {
        for (c, col) in m.column_iter().enumerate() {
            var[c] += col.iter().map(|x| (x - mean[c]).powi(2)).sum::<f64>();
        }
    }
    for v in &mut var {
        *v /= n as f64;
    }
    (mean, var)
}

fn usable_scale(sd: f64, mean: f64) -> f64 {
    if sd.is_finite() && sd > 1e-12 * (1.0 + mean.abs()) { sd } else { 1.0 }
}

impl Standardizer {
    /// Mean and population standard deviation of each column over the rows
    /// of all `mats` (a constant column gets scale 1).
    pub fn fit(mats: &[&DMatrix<f64>]) -> Self {
        let (mean, var) = column_stats(mats);
        let scale = var.iter().zip(&mean).map(|(v, m)| usable_scale(v.sqrt(), *m)).collect();
        Self { mean, scale }
    }

    /// Column means, and one scale for all columns: √(mean of the column
    /// variances) (1 if that is 0).
    pub fn fit_common(mats: &[&DMatrix<f64>]) -> Self {
        let (mean, var) = column_stats(mats);
        let avg = if var.is_empty() { 0.0 } else { var.iter().sum::<f64>() / var.len() as f64 };
        let mean_abs = mean.iter().fold(0.0f64, |a, m| a.max(m.abs()));
        let s = usable_scale(avg.sqrt(), mean_abs);
        Self { scale: vec![s; mean.len()], mean }
    }

    /// Number of columns.
    pub fn dims(&self) -> usize {
        self.mean.len()
    }

    /// Scaled copy of `x` (rows × dims) in row-major order.
    pub fn apply_row_major(&self, x: &DMatrix<f64>) -> Vec<f64> {
        let (rows, dims) = x.shape();
        let mut out = vec![0.0; rows * dims];
        for c in 0..dims {
            let (m, s) = (self.mean[c], self.scale[c]);
            for r in 0..rows {
                out[r * dims + c] = (x[(r, c)] - m) / s;
            }
        }
        out
    }

    /// The unscaled rows × dims matrix of row-major scaled values `y`.
    pub fn invert_row_major(&self, y: &[f64], rows: usize) -> DMatrix<f64> {
        let dims = self.dims();
        DMatrix::from_fn(rows, dims, |r, c| y[r * dims + c] * self.scale[c] + self.mean[c])
    }

    pub(crate) fn check(&self, dims: usize, what: &str) -> Result<(), String> {
        if self.mean.len() != dims || self.scale.len() != dims {
            return Err(format!("{what} scaling has {} / {} values for {dims} dims", self.mean.len(), self.scale.len()));
        }
        if self.mean.iter().any(|v| !v.is_finite()) || self.scale.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
            return Err(format!("{what} scaling is not finite and positive"));
        }
        Ok(())
    }
}

/// C (m × n) ← α A (m × k) B (k × n) + β C, matrices given by slices and
/// (row, column) strides in elements (matrixmultiply's dgemm). With β = 0, C
/// need not be initialised.
///
/// # Panics
/// If a matrix does not fit in its slice or C's strides are 0.
#[allow(clippy::too_many_arguments)]
pub(crate) fn gemm(
    m: usize,
    k: usize,
    n: usize,
    alpha: f64,
    a: &[f64],
    (rsa, csa): (usize, usize),
    b: &[f64],
    (rsb, csb): (usize, usize),
    beta: f64,
    c: &mut [f64],
    (rsc, csc): (usize, usize),
) {
    if m == 0 || n == 0 {
        return;
    }
    let fits = |len: usize, rows: usize, cols: usize, rs: usize, cs: usize| {
        rows == 0 || cols == 0 || (rows - 1) * rs + (cols - 1) * cs < len
    };
    assert!(fits(a.len(), m, k, rsa, csa) && fits(b.len(), k, n, rsb, csb) && fits(c.len(), m, n, rsc, csc), "gemm operand out of bounds");
    assert!((m == 1 || rsc != 0) && (n == 1 || csc != 0), "C strides make its elements alias");
    // SAFETY: the asserts above keep every element the strides reach inside
    // its slice; C is borrowed mutably and cannot alias A or B.
    unsafe {
        matrixmultiply::dgemm(
            m,
            k,
            n,
            alpha,
            a.as_ptr(),
            rsa as isize,
            csa as isize,
            b.as_ptr(),
            rsb as isize,
            csb as isize,
            beta,
            c.as_mut_ptr(),
            rsc as isize,
            csc as isize,
        );
    }
}

/// Glorot-uniform weights: U(±√(6 / (fan_in + fan_out))).
pub(crate) fn glorot(rng: &mut SplitMix64, fan_in: usize, fan_out: usize, out: &mut [f64]) {
    let a = (6.0 / (fan_in + fan_out) as f64).sqrt();
    for v in out {
        *v = a * rng.uniform_pm1();
    }
}

/// Fisher–Yates shuffle.
pub(crate) fn shuffle(rng: &mut SplitMix64, v: &mut [usize]) {
    for i in (1..v.len()).rev() {
        let j = (rng.next_u64() % (i as u64 + 1)) as usize;
        v.swap(i, j);
    }
}

/// Second SplitMix64 stream (minibatch order) derived from the seed.
pub(crate) fn order_seed(seed: u64) -> u64 {
    seed ^ 0xD1B5_4A32_D192_ED03
}

/// Why training ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AdamStop {
    /// The epoch cap.
    EpochCap,
    /// `patience` epochs without a better validation MSE.
    EarlyStop,
}

/// How training went.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AdamReport {
    /// Epochs run.
    pub epochs: usize,
    /// Epoch whose weights were kept (0 = initial weights).
    pub best_epoch: usize,
    /// Why it stopped.
    pub stop: AdamStop,
    /// Mean minibatch loss (scaled targets) during the kept epoch (the
    /// initial weights' loss on the training frames for epoch 0).
    pub train_mse: f64,
    /// Validation MSE (scaled targets) of the kept weights.
    pub val_mse: Option<f64>,
}

/// The epoch loop the MLP and the TCN share: every epoch shuffles the
/// training items (frames or segments), takes one Adam step per minibatch
/// of `batch` items, then scores the validation block; it keeps the best
/// epoch's parameters and stops at the epoch cap or after `patience`
/// epochs in a row without a new best. Without validation
/// (`val_values` = 0) it runs every epoch and keeps the last parameters.
pub(crate) struct EpochLoop<'a> {
    /// Adam's settings.
    pub adam: &'a AdamConfig,
    /// Seed of the minibatch order (through [`order_seed`]).
    pub seed: u64,
    /// Epoch cap.
    pub epochs: usize,
    /// Epochs without a better validation MSE before stopping.
    pub patience: usize,
    /// Training items (frames or segments) to shuffle.
    pub train_items: usize,
    /// Items per minibatch (>= 1; the last one may be shorter).
    pub batch: usize,
    /// Scaled target values on the training side (frames × K): the
    /// divisor that turns a sum of squared errors into the training MSE.
    pub train_values: usize,
    /// The same for the validation block; 0 = no validation.
    pub val_values: usize,
}

impl EpochLoop<'_> {
    /// Trains `params` and returns the kept parameters and the report.
    /// `batch_grad(p, items, grad)` writes the gradient at `p` of the
    /// minibatch `items` (its loss a mean over the batch) into `grad` and
    /// returns the batch's sum of squared errors; `train_sse(p)` and
    /// `val_sse(p)` score the whole training side and the validation block.
    #[cfg(test)]
    pub(crate) fn run(
        &self,
        params: Vec<f64>,
        decay: &[bool],
        batch_grad: impl FnMut(&[f64], &[usize], &mut [f64]) -> f64,
        train_sse: impl Fn(&[f64]) -> f64,
        val_sse: impl Fn(&[f64]) -> f64,
    ) -> (Vec<f64>, AdamReport) {
        self.run_with(params, decay, batch_grad, train_sse, val_sse, |_, _, _| {})
    }

    /// [`EpochLoop::run`], telling `on_epoch` (epoch, training MSE,
    /// validation MSE) after every epoch.
    pub(crate) fn run_with(
        &self,
        mut params: Vec<f64>,
        decay: &[bool],
        mut batch_grad: impl FnMut(&[f64], &[usize], &mut [f64]) -> f64,
        train_sse: impl Fn(&[f64]) -> f64,
        val_sse: impl Fn(&[f64]) -> f64,
        mut on_epoch: impl FnMut(usize, f64, Option<f64>),
    ) -> (Vec<f64>, AdamReport) {
        let has_val = self.val_values > 0;
        let val_mse = |p: &[f64]| val_sse(p) / self.val_values as f64;
        let mut adam = Adam::new(self.adam, params.len());
        let mut rng = SplitMix64::new(order_seed(self.seed));
        let mut grad = vec![0.0; params.len()];
        let mut order: Vec<usize> = (0..self.train_items).collect();
        let mut best_p = params.clone();
        let mut best_epoch = 0;
        let mut best_val = if has_val { val_mse(&params) } else { f64::INFINITY };
        let mut best_train = train_sse(&params) / self.train_values as f64;
        let mut fails = 0;
        let mut epoch = 0;
        let stop = loop {
            if epoch == self.epochs {
                break AdamStop::EpochCap;
            }
            if has_val && fails >= self.patience {
                break AdamStop::EarlyStop;
            }
            epoch += 1;
            shuffle(&mut rng, &mut order);
            let mut epoch_sse = 0.0;
            for batch in order.chunks(self.batch) {
                epoch_sse += batch_grad(&params, batch, &mut grad);
                adam.step(&mut params, &grad, decay);
            }
            let train_mse = epoch_sse / self.train_values as f64;
            if has_val {
                let v = val_mse(&params);
                on_epoch(epoch, train_mse, Some(v));
                if v < best_val {
                    best_val = v;
                    best_p.copy_from_slice(&params);
                    best_epoch = epoch;
                    best_train = train_mse;
                    fails = 0;
                } else {
                    fails += 1;
                }
            } else {
                on_epoch(epoch, train_mse, None);
                best_p.copy_from_slice(&params);
                best_epoch = epoch;
                best_train = train_mse;
            }
        };
        let report = AdamReport { epochs: epoch, best_epoch, stop, train_mse: best_train, val_mse: has_val.then_some(best_val) };
        (best_p, report)
    }
}

/// Sums per-chunk gradients into `grad` in the order given (a fixed order,
/// for determinism) and returns the sum of their squared errors.
pub(crate) fn sum_chunks<'a>(grad: &mut [f64], mut chunks: impl Iterator<Item = (&'a [f64], f64)>) -> f64 {
    let Some((first, mut sse)) = chunks.next() else {
        grad.fill(0.0);
        return 0.0;
    };
    grad.copy_from_slice(first);
    for (g, s) in chunks {
        for (a, b) in grad.iter_mut().zip(g) {
            *a += b;
        }
        sse += s;
    }
    sse
}

/// One affine layer: out = W in + b.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Dense {
    /// Input width.
    pub inputs: usize,
    /// Output width.
    pub outputs: usize,
    /// outputs × inputs, row-major.
    pub weights: Vec<f64>,
    /// outputs values.
    pub bias: Vec<f64>,
}


#[cfg(test)]
mod tests {
    use super::*;

    /// One parameter p, training loss (p − 1)², validation loss (p − ½)²:
    /// Adam walks p from 0 towards 1, so the validation loss falls until p
    /// passes ½ and rises after; the loop must keep the epoch nearest ½ and
    /// stop exactly `patience` epochs later.
    #[test]
    fn epoch_loop_keeps_the_best_validation_epoch_and_stops_after_patience() {
        let adam = AdamConfig { learning_rate: 0.05, ..Default::default() };
        let lp = EpochLoop { adam: &adam, seed: 3, epochs: 100, patience: 4, train_items: 1, batch: 1, train_values: 1, val_values: 1 };
        let grad_of = |p: &[f64], _: &[usize], g: &mut [f64]| {
            g[0] = 2.0 * (p[0] - 1.0);
            (p[0] - 1.0).powi(2)
        };
        // trace[e] = p before epoch e + 1's step = p after epoch e.
        let mut trace = Vec::new();
        let recording = |p: &[f64], items: &[usize], g: &mut [f64]| {
            trace.push(p[0]);
            grad_of(p, items, g)
        };
        let (best, report) = lp.run(vec![0.0], &[true], recording, |p| (p[0] - 1.0).powi(2), |p| (p[0] - 0.5).powi(2));
        assert_eq!(report.stop, AdamStop::EarlyStop);
        assert_eq!(report.epochs, report.best_epoch + 4);
        let nearest = (0..report.epochs).min_by(|&a, &b| (trace[a] - 0.5).abs().total_cmp(&(trace[b] - 0.5).abs()));
        assert_eq!(Some(report.best_epoch), nearest);
        assert_eq!(best[0], trace[report.best_epoch]);
        assert_eq!(report.val_mse, Some((best[0] - 0.5).powi(2)));
        assert!(best[0] > 0.4 && best[0] < 0.6, "{}", best[0]);

        // Without validation: every epoch runs and the last parameters stay;
        // the kept training loss is the one measured during epoch 7, at p
        // after six plain Adam steps.
        let lp = EpochLoop { val_values: 0, epochs: 7, ..lp };
        let (last, report) = lp.run(vec![0.0], &[true], grad_of, |p| (p[0] - 1.0).powi(2), |_| unreachable!());
        assert_eq!((report.stop, report.epochs, report.best_epoch, report.val_mse), (AdamStop::EpochCap, 7, 7, None));
        let mut direct = Adam::new(&adam, 1);
        let mut p = [0.0_f64];
        for step in 0..7 {
            if step == 6 {
                assert_eq!(report.train_mse, (p[0] - 1.0).powi(2));
            }
            let g = [2.0 * (p[0] - 1.0)];
            direct.step(&mut p, &g, &[true]);
        }
        assert_eq!(last[0], p[0]);
    }

    #[test]
    fn sum_chunks_adds_in_order_and_an_empty_batch_is_zero() {
        let mut g = vec![9.0; 2];
        let parts = [(vec![1.0, 2.0], 0.5), (vec![10.0, 20.0], 0.25)];
        assert_eq!(sum_chunks(&mut g, parts.iter().map(|(v, s)| (&v[..], *s))), 0.75);
        assert_eq!(g, [11.0, 22.0]);
        assert_eq!(sum_chunks(&mut g, std::iter::empty()), 0.0);
        assert_eq!(g, [0.0, 0.0]);
    }

}
