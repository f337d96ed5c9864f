//! Beyond the paper: a wider, deeper frame-wise MLP from features to all K
//! PCA coefficients at once, trained by Adam with early stopping.
//!
//! * **Net.** p = W_(L+1) h_L + b_(L+1), h_l = tanh(W_l h_(l−1) + b_l),
//!   h_0 = the standardised input; L = `layers` (default 2) hidden layers of
//!   `width` (default 64) units; one linear output per PCA coefficient.
//! * **Scaling.** Inputs are standardised per dimension on the training
//!   frames ((x − mean) / sd, population sd; a constant dimension gets sd 1).
//!   Targets have their per-coefficient mean removed and are divided by one
//!   common scale, √(mean of the coefficients' variances), so that the
//!   relative sizes of the coefficients are kept: the loss is then
//!   proportional to the squared error of the face vector in the PCA
//!   subspace (the PCA basis is orthonormal). Both are stored in the model.
//! * **Loss.** Mean over frames and coefficients of the squared error of
//!   the scaled targets.
//! * **Initialisation.** Glorot uniform, W ~ U(±√(6 / (fan_in + fan_out))),
//!   layer by layer in order from one [`SplitMix64`] stream seeded by
//!   `seed`; biases 0.
//! * **Training.** Adam (Kingma & Ba 2015; lr 1e-3, β₁ 0.9, β₂ 0.999,
//!   ε 1e-8, bias-corrected), minibatches of `batch_size` (default 256)
//!   frames in an order shuffled every epoch (Fisher–Yates from a second
//!   SplitMix64 stream), optional decoupled weight decay
//!   (AdamW: w ← w − lr · λ · w after each step, weights only, not biases).
//!   At most `epochs` (default 200) epochs.
//! * **Early stopping.** The validation frames are those of the training
//!   set's split ([`super::split`], as for the paper's nets:
//!   [`MlpParams::fit_split`]); [`MlpParams::fit`] alone holds back the
//!   last `val_fraction` (default 0.15, rounded up), contiguous. After every
//!   epoch its MSE is measured; training stops after `patience` (default 10)
//!   epochs in a row without a new best, and the best epoch's weights are
//!   kept (epoch 0 = the initial weights). With `val_fraction` 0 it runs
//!   every epoch and keeps the last weights.
//! * **Determinism.** A minibatch's gradient is the sum, in a fixed order,
//!   of the gradients of fixed chunks of [`CHUNK`] frames, which rayon may
//!   compute on any thread: the same data and seed give bit-identical
//!   weights whatever the thread count (tested).
//!
//! The building blocks shared with [`super::tcn`] ([`Standardizer`],
//! [`AdamConfig`], the Adam/early-stopping epoch loop `EpochLoop`, the GEMM
//! wrapper) live here.

use nalgebra::DMatrix;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::ModelError;
use super::neural::{SplitMix64, tanh};

/// Frames per gradient chunk: the unit of parallel work. Fixed, so that the
/// result does not depend on the thread count.
pub const CHUNK: usize = 64;

/// Adam's settings (shared with [`super::tcn`]).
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

/// The MLP's settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct MlpParams {
    /// Hidden tanh layers L.
    pub layers: usize,
    /// Units per hidden layer H.
    pub width: usize,
    /// Adam's settings.
    pub adam: AdamConfig,
    /// Frames per minibatch.
    pub batch_size: usize,
    /// Epoch cap.
    pub epochs: usize,
    /// Fraction of the frames (the last ones) held out for early stopping; 0 = none.
    pub val_fraction: f64,
    /// Epochs without a better validation MSE before stopping.
    pub patience: usize,
    /// Seed of the initial weights and the minibatch order.
    pub seed: u64,
}

impl Default for MlpParams {
    fn default() -> Self {
        Self {
            layers: 2,
            width: 64,
            adam: AdamConfig::default(),
            batch_size: 256,
            epochs: 200,
            val_fraction: 0.15,
            patience: 10,
            seed: 1,
        }
    }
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

/// A fitted MLP.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Mlp {
    /// Feature dims.
    pub inputs: usize,
    /// PCA coefficients K.
    pub outputs: usize,
    /// Input standardisation (training frames).
    pub input_scaling: Standardizer,
    /// Target scaling (per-coefficient mean, common scale).
    pub target_scaling: Standardizer,
    /// The hidden tanh layers, then the linear output layer.
    pub layers: Vec<Dense>,
    /// How training went.
    pub report: AdamReport,
}

/// Layer widths [d, H, …, H, K] and the flat parameter layout: per layer W
/// (row-major, outputs × inputs) then b.
#[derive(Debug, Clone)]
pub(crate) struct Arch {
    sizes: Vec<usize>,
}

impl Arch {
    fn new(sizes: Vec<usize>) -> Self {
        Self { sizes }
    }
    fn n_layers(&self) -> usize {
        self.sizes.len() - 1
    }
    fn n_params(&self) -> usize {
        self.sizes.windows(2).map(|w| w[0] * w[1] + w[1]).sum()
    }
    fn max_width(&self) -> usize {
        *self.sizes.iter().max().unwrap()
    }
    /// (weights offset, bias offset) of layer l.
    fn offsets(&self, l: usize) -> (usize, usize) {
        let start: usize = self.sizes.windows(2).take(l).map(|w| w[0] * w[1] + w[1]).sum();
        (start, start + self.sizes[l] * self.sizes[l + 1])
    }
    fn decay_mask(&self) -> Vec<bool> {
        let mut m = Vec::with_capacity(self.n_params());
        for w in self.sizes.windows(2) {
            m.extend(std::iter::repeat_n(true, w[0] * w[1]));
            m.extend(std::iter::repeat_n(false, w[1]));
        }
        m
    }
}

/// Buffers of one chunk.
struct Work {
    /// Activations of layers 1..=L+1, rows × width, row-major.
    acts: Vec<Vec<f64>>,
    d1: Vec<f64>,
    d2: Vec<f64>,
    grad: Vec<f64>,
    sse: f64,
}

impl Work {
    fn new(arch: &Arch, rows: usize) -> Self {
        Self {
            acts: arch.sizes[1..].iter().map(|&w| vec![0.0; rows * w]).collect(),
            d1: vec![0.0; rows * arch.max_width()],
            d2: vec![0.0; rows * arch.max_width()],
            grad: vec![0.0; arch.n_params()],
            sse: 0.0,
        }
    }
}

/// Forward pass on `rows` row-major rows of `x`; the output is in acts[L].
fn forward(arch: &Arch, p: &[f64], x: &[f64], rows: usize, acts: &mut [Vec<f64>]) {
    let last = arch.n_layers() - 1;
    for l in 0..arch.n_layers() {
        let (din, dout) = (arch.sizes[l], arch.sizes[l + 1]);
        let (wo, bo) = arch.offsets(l);
        let (w, b) = (&p[wo..wo + din * dout], &p[bo..bo + dout]);
        let (before, after) = acts.split_at_mut(l);
        let input: &[f64] = if l == 0 { &x[..rows * din] } else { &before[l - 1][..rows * din] };
        let out = &mut after[0][..rows * dout];
        for r in 0..rows {
            out[r * dout..(r + 1) * dout].copy_from_slice(b);
        }
        // out (rows × dout) += input (rows × din) · Wᵀ (din × dout).
        gemm(rows, din, dout, 1.0, input, (din, 1), w, (1, din), 1.0, out, (dout, 1));
        if l < last {
            for v in out.iter_mut() {
                *v = tanh(*v);
            }
        }
    }
}

/// Sum of squared errors of the net on `rows` rows, and in `ws.grad` the
/// gradient of `scale` × that sum.
fn loss_grad(arch: &Arch, p: &[f64], x: &[f64], t: &[f64], rows: usize, scale: f64, ws: &mut Work) -> f64 {
    forward(arch, p, x, rows, &mut ws.acts);
    let nl = arch.n_layers();
    let k = arch.sizes[nl];
    let y = &ws.acts[nl - 1];
    let mut sse = 0.0;
    for i in 0..rows * k {
        let e = y[i] - t[i];
        sse += e * e;
        ws.d1[i] = 2.0 * scale * e;
    }
    ws.grad.fill(0.0);
    for l in (0..nl).rev() {
        let (din, dout) = (arch.sizes[l], arch.sizes[l + 1]);
        let (wo, bo) = arch.offsets(l);
        let input: &[f64] = if l == 0 { &x[..rows * din] } else { &ws.acts[l - 1][..rows * din] };
        let g = &ws.d1[..rows * dout];
        // dW (dout × din) = gᵀ (dout × rows) · input (rows × din).
        gemm(dout, rows, din, 1.0, g, (1, dout), input, (din, 1), 0.0, &mut ws.grad[wo..wo + din * dout], (din, 1));
        let gb = &mut ws.grad[bo..bo + dout];
        for r in 0..rows {
            for (o, v) in gb.iter_mut().zip(&g[r * dout..(r + 1) * dout]) {
                *o += v;
            }
        }
        if l > 0 {
            // g_prev (rows × din) = g (rows × dout) · W (dout × din), times tanh'.
            let w = &p[wo..wo + din * dout];
            let gp = &mut ws.d2[..rows * din];
            gemm(rows, dout, din, 1.0, g, (dout, 1), w, (din, 1), 0.0, gp, (din, 1));
            for (v, a) in gp.iter_mut().zip(&ws.acts[l - 1][..rows * din]) {
                *v *= 1.0 - a * a;
            }
            std::mem::swap(&mut ws.d1, &mut ws.d2);
        }
    }
    sse
}

/// Sum of squared errors over all rows, in fixed chunks on rayon's threads.
fn sse_all(arch: &Arch, p: &[f64], x: &[f64], t: &[f64], rows: usize) -> f64 {
    let (d, k) = (arch.sizes[0], arch.sizes[arch.n_layers()]);
    let parts: Vec<f64> = (0..rows.div_ceil(CHUNK))
        .into_par_iter()
        .map_init(
            || Work::new(arch, CHUNK),
            |ws, c| {
                let r0 = c * CHUNK;
                let n = CHUNK.min(rows - r0);
                forward(arch, p, &x[r0 * d..], n, &mut ws.acts);
                let y = &ws.acts[arch.n_layers() - 1];
                (0..n * k).map(|i| (y[i] - t[r0 * k + i]).powi(2)).sum()
            },
        )
        .collect();
    parts.iter().sum()
}

impl MlpParams {
    /// Checks every setting.
    pub fn check(&self) -> Result<(), ModelError> {
        let bad = |m: String| Err(ModelError::Params(m));
        if self.layers == 0 || self.width == 0 {
            return bad(format!("MLP of {} hidden layers of {} units: both must be >= 1", self.layers, self.width));
        }
        self.adam.check()?;
        if self.batch_size == 0 {
            return bad("minibatch of 0 frames".into());
        }
        if self.epochs == 0 {
            return bad("0 epochs".into());
        }
        if !(0.0..0.9).contains(&self.val_fraction) {
            return bad(format!("validation fraction {} outside [0, 0.9)", self.val_fraction));
        }
        if self.patience == 0 {
            return bad("patience of 0 epochs".into());
        }
        Ok(())
    }

    fn arch(&self, d: usize, k: usize) -> Arch {
        let mut sizes = vec![d];
        sizes.extend(std::iter::repeat_n(self.width, self.layers));
        sizes.push(k);
        Arch::new(sizes)
    }

    fn init(&self, arch: &Arch) -> Vec<f64> {
        let mut rng = SplitMix64::new(self.seed);
        let mut p = vec![0.0; arch.n_params()];
        for l in 0..arch.n_layers() {
            let (din, dout) = (arch.sizes[l], arch.sizes[l + 1]);
            let (wo, _) = arch.offsets(l);
            glorot(&mut rng, din, dout, &mut p[wo..wo + din * dout]);
        }
        p
    }

    /// Trains on `inputs` (frames × features) → `targets` (frames × K),
    /// validating on the last `val_fraction` of the frames.
    pub fn fit(&self, inputs: &DMatrix<f64>, targets: &DMatrix<f64>) -> Result<Mlp, ModelError> {
        self.fit_split(inputs, targets, &super::split::Split::tail(inputs.nrows(), self.val_fraction).val, &super::Quiet)
    }

    /// [`MlpParams::fit`] validating on the frames where `val` is true,
    /// telling `progress` each epoch.
    pub fn fit_split(&self, inputs: &DMatrix<f64>, targets: &DMatrix<f64>, val: &[bool], progress: &dyn super::Progress) -> Result<Mlp, ModelError> {
        self.check()?;
        let (n, d) = inputs.shape();
        let k = targets.ncols();
        if targets.nrows() != n || val.len() != n {
            return Err(ModelError::Data(format!("{n} feature frames but {} target frames and {} split entries", targets.nrows(), val.len())));
        }
        if d == 0 || k == 0 {
            return Err(ModelError::Data(format!("{d} inputs and {k} outputs: both must be >= 1")));
        }
        if inputs.iter().chain(targets.iter()).any(|v| !v.is_finite()) {
            return Err(ModelError::Data("NaN or Inf in the training data".into()));
        }
        let n_val = val.iter().filter(|v| **v).count();
        let n_train = n - n_val;
        if n_train < 2 {
            return Err(ModelError::Data(format!("{n_train} training frames (after {n_val} for validation): need at least 2")));
        }
        use super::split::select_rows;
        let (in_train, in_val) = (select_rows(inputs, val, false), select_rows(inputs, val, true));
        let (out_train, out_val) = (select_rows(targets, val, false), select_rows(targets, val, true));
        let input_scaling = Standardizer::fit(&[&in_train]);
        let target_scaling = Standardizer::fit_common(&[&out_train]);
        let (x_train, x_val) = (input_scaling.apply_row_major(&in_train), input_scaling.apply_row_major(&in_val));
        let (t_train, t_val) = (target_scaling.apply_row_major(&out_train), target_scaling.apply_row_major(&out_val));
        let (x_train, x_val, t_train, t_val) = (&x_train[..], &x_val[..], &t_train[..], &t_val[..]);

        let arch = self.arch(d, k);
        let bs = self.batch_size.min(n_train);
        let mut works: Vec<Work> = (0..bs.div_ceil(CHUNK)).map(|_| Work::new(&arch, CHUNK)).collect();
        let mut xb = vec![0.0; bs * d];
        let mut tb = vec![0.0; bs * k];
        let batch_grad = |p: &[f64], batch: &[usize], grad: &mut [f64]| {
            let rows = batch.len();
            for (i, &r) in batch.iter().enumerate() {
                xb[i * d..(i + 1) * d].copy_from_slice(&x_train[r * d..(r + 1) * d]);
                tb[i * k..(i + 1) * k].copy_from_slice(&t_train[r * k..(r + 1) * k]);
            }
            let scale = 1.0 / (rows * k) as f64;
            let n_chunks = rows.div_ceil(CHUNK);
            let (xb, tb, arch) = (&xb, &tb, &arch);
            works[..n_chunks].par_iter_mut().enumerate().for_each(|(c, ws)| {
                let r0 = c * CHUNK;
                let m = CHUNK.min(rows - r0);
                ws.sse = loss_grad(arch, p, &xb[r0 * d..], &tb[r0 * k..], m, scale, ws);
            });
            sum_chunks(grad, works[..n_chunks].iter().map(|ws| (&ws.grad[..], ws.sse)))
        };
        let epoch_loop = EpochLoop {
            adam: &self.adam,
            seed: self.seed,
            epochs: self.epochs,
            patience: self.patience,
            train_items: n_train,
            batch: bs,
            train_values: n_train * k,
            val_values: n_val * k,
        };
        let (best_p, report) = epoch_loop.run_with(
            self.init(&arch),
            &arch.decay_mask(),
            batch_grad,
            |p| sse_all(&arch, p, x_train, t_train, n_train),
            |p| sse_all(&arch, p, x_val, t_val, n_val),
            |e, t, v| progress.adam_epoch("mlp", e, self.epochs, t, v),
        );
        let layers = (0..arch.n_layers())
            .map(|l| {
                let (din, dout) = (arch.sizes[l], arch.sizes[l + 1]);
                let (wo, bo) = arch.offsets(l);
                Dense { inputs: din, outputs: dout, weights: best_p[wo..wo + din * dout].to_vec(), bias: best_p[bo..bo + dout].to_vec() }
            })
            .collect();
        Ok(Mlp {
            inputs: d,
            outputs: k,
            input_scaling,
            target_scaling,
            layers,
            report,
        })
    }
}

impl Mlp {
    fn arch_and_params(&self) -> (Arch, Vec<f64>) {
        let mut sizes = vec![self.inputs];
        sizes.extend(self.layers.iter().map(|l| l.outputs));
        let p = self.layers.iter().flat_map(|l| l.weights.iter().chain(&l.bias)).copied().collect();
        (Arch::new(sizes), p)
    }

    /// PCA coefficients (frames × K) for features (frames × inputs).
    ///
    /// # Panics
    /// If `inputs` does not have [`Mlp::inputs`] columns.
    pub fn predict(&self, inputs: &DMatrix<f64>) -> DMatrix<f64> {
        assert_eq!(inputs.ncols(), self.inputs, "MLP takes {} inputs", self.inputs);
        let (arch, p) = self.arch_and_params();
        let rows = inputs.nrows();
        let (d, k) = (self.inputs, self.outputs);
        let x = self.input_scaling.apply_row_major(inputs);
        let mut y = vec![0.0; rows * k];
        y.par_chunks_mut(CHUNK * k).enumerate().for_each_init(
            || Work::new(&arch, CHUNK),
            |ws, (c, out)| {
                let m = out.len() / k;
                forward(&arch, &p, &x[c * CHUNK * d..], m, &mut ws.acts);
                out.copy_from_slice(&ws.acts[arch.n_layers() - 1][..m * k]);
            },
        );
        self.target_scaling.invert_row_major(&y, rows)
    }

    /// Checks that the layers chain from [`Mlp::inputs`] to [`Mlp::outputs`],
    /// every weight count, the scalings, and that all values are finite.
    pub fn check_shapes(&self) -> Result<(), String> {
        self.input_scaling.check(self.inputs, "input")?;
        self.target_scaling.check(self.outputs, "target")?;
        if self.layers.len() < 2 {
            return Err(format!("MLP with {} layers (need a hidden and an output layer)", self.layers.len()));
        }
        let mut width = self.inputs;
        for (i, l) in self.layers.iter().enumerate() {
            // checked_mul: the sizes come from a file and may be absurd.
            if l.inputs != width || l.inputs.checked_mul(l.outputs) != Some(l.weights.len()) || l.bias.len() != l.outputs || l.outputs == 0 {
                return Err(format!("MLP layer {i} does not fit ({} → {}, {} weights)", l.inputs, l.outputs, l.weights.len()));
            }
            if l.weights.iter().chain(&l.bias).any(|v| !v.is_finite()) {
                return Err(format!("MLP layer {i} has non-finite weights"));
            }
            width = l.outputs;
        }
        if width != self.outputs {
            return Err(format!("MLP ends in {width} outputs, expected {}", self.outputs));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::LinearParams;

    #[test]
    fn backprop_matches_finite_differences() {
        let params = MlpParams { layers: 2, width: 4, seed: 3, ..Default::default() };
        let (d, k, rows) = (3, 2, 7);
        let arch = params.arch(d, k);
        let p = params.init(&arch);
        // Nonzero biases too.
        let p: Vec<f64> = p.iter().enumerate().map(|(i, v)| v + 0.1 * ((i as f64) * 0.77).sin()).collect();
        let x: Vec<f64> = (0..rows * d).map(|i| ((i * 3) as f64 * 0.41).sin() * 1.5).collect();
        let t: Vec<f64> = (0..rows * k).map(|i| ((i * 5) as f64 * 0.23).cos()).collect();
        let scale = 1.0 / (rows * k) as f64;
        let mut ws = Work::new(&arch, rows);
        loss_grad(&arch, &p, &x, &t, rows, scale, &mut ws);
        let analytic = ws.grad.clone();
        assert_eq!(analytic.len(), arch.n_params());
        for i in 0..p.len() {
            let eps = 1e-6;
            let (mut pp, mut pm) = (p.clone(), p.clone());
            pp[i] += eps;
            pm[i] -= eps;
            let fp = scale * loss_grad(&arch, &pp, &x, &t, rows, scale, &mut ws);
            let fm = scale * loss_grad(&arch, &pm, &x, &t, rows, scale, &mut ws);
            let num = (fp - fm) / (2.0 * eps);
            assert!((num - analytic[i]).abs() < 1e-8 + 1e-6 * num.abs(), "param {i}: numeric {num}, backprop {}", analytic[i]);
        }
    }

    fn sin_times(n: usize, seed: u64) -> (DMatrix<f64>, DMatrix<f64>) {
        let mut rng = SplitMix64::new(seed);
        let x = DMatrix::from_fn(n, 2, |_, _| 2.0 * rng.uniform_pm1());
        let y = DMatrix::from_fn(n, 1, |r, _| x[(r, 0)].sin() * x[(r, 1)]);
        (x, y)
    }

    fn mse(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
        (a - b).map(|v| v * v).mean()
    }

    #[test]
    fn fits_sin_times_far_better_than_linear() {
        let (x, y) = sin_times(3000, 11);
        let (xt, yt) = sin_times(1000, 12);
        let params = MlpParams { width: 32, epochs: 150, ..Default::default() };
        let mlp = params.fit(&x, &y).unwrap();
        mlp.check_shapes().unwrap();
        let lin = LinearParams::default().fit(&x, &y).unwrap();
        let (e_mlp, e_lin) = (mse(&mlp.predict(&xt), &yt), mse(&lin.predict(&xt), &yt));
        let var = yt.variance();
        eprintln!("y = sin(x1)·x2, test MSE / variance: MLP {:.4}, linear {:.4}; {:?}", e_mlp / var, e_lin / var, mlp.report);
        assert!(e_lin > 0.8 * var, "linear {e_lin} of variance {var}");
        assert!(e_mlp < 0.02 * var, "MLP test MSE {e_mlp} of variance {var}: {:?}", mlp.report);
    }

    #[test]
    fn deterministic_and_independent_of_thread_count() {
        let (x, y0) = sin_times(700, 5);
        let y = DMatrix::from_fn(700, 3, |r, c| y0[(r, 0)] * (c + 1) as f64 + x[(r, 1)].powi(c as i32));
        let params = MlpParams { width: 16, epochs: 8, batch_size: 200, ..Default::default() };
        let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        let three = rayon::ThreadPoolBuilder::new().num_threads(3).build().unwrap();
        let a = one.install(|| params.fit(&x, &y).unwrap());
        let b = three.install(|| params.fit(&x, &y).unwrap());
        let c = params.fit(&x, &y).unwrap();
        assert_eq!(a, b);
        assert_eq!(a, c);
        assert_eq!(one.install(|| a.predict(&x)), three.install(|| a.predict(&x)));
        let other = MlpParams { seed: 2, ..params.clone() }.fit(&x, &y).unwrap();
        assert_ne!(a.layers, other.layers);
    }

    #[test]
    fn early_stop_keeps_best_weights_and_json_round_trips() {
        // Pure noise targets: validation cannot improve for long.
        let mut rng = SplitMix64::new(9);
        let x = DMatrix::from_fn(600, 3, |_, _| rng.uniform_pm1());
        let y = DMatrix::from_fn(600, 2, |_, _| rng.uniform_pm1());
        let params = MlpParams { width: 32, patience: 3, epochs: 500, ..Default::default() };
        let m = params.fit(&x, &y).unwrap();
        assert_eq!(m.report.stop, AdamStop::EarlyStop);
        assert_eq!(m.report.epochs, m.report.best_epoch + 3);
        let back: Mlp = serde_json::from_str(&serde_json::to_string(&m).unwrap()).unwrap();
        assert_eq!(back, m);
        back.check_shapes().unwrap();
        let mut broken = m.clone();
        broken.layers[1].weights.pop();
        assert!(broken.check_shapes().is_err());
    }

    #[test]
    fn weight_decay_shrinks_weights() {
        let (x, y) = sin_times(500, 4);
        let base = MlpParams { width: 16, epochs: 20, batch_size: 64, val_fraction: 0.0, ..Default::default() };
        let decayed = MlpParams { adam: AdamConfig { weight_decay: 10.0, ..Default::default() }, ..base.clone() };
        let norm = |m: &Mlp| m.layers.iter().flat_map(|l| &l.weights).map(|v| v * v).sum::<f64>();
        assert!(norm(&decayed.fit(&x, &y).unwrap()) < 0.5 * norm(&base.fit(&x, &y).unwrap()));
    }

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

    #[test]
    fn rejects_bad_params_and_data() {
        assert!(MlpParams::default().check().is_ok());
        for p in [
            MlpParams { layers: 0, ..Default::default() },
            MlpParams { width: 0, ..Default::default() },
            MlpParams { batch_size: 0, ..Default::default() },
            MlpParams { val_fraction: 0.95, ..Default::default() },
            MlpParams { patience: 0, ..Default::default() },
            MlpParams { adam: AdamConfig { learning_rate: 0.0, ..Default::default() }, ..Default::default() },
            MlpParams { adam: AdamConfig { beta2: 1.0, ..Default::default() }, ..Default::default() },
        ] {
            assert!(matches!(p.check(), Err(ModelError::Params(_))), "{p:?}");
        }
        let x = DMatrix::from_element(10, 2, 1.0);
        assert!(MlpParams::default().fit(&x, &DMatrix::zeros(9, 1)).is_err());
        let mut bad = x.clone();
        bad[(3, 1)] = f64::NAN;
        assert!(MlpParams::default().fit(&bad, &DMatrix::zeros(10, 1)).is_err());
        assert!(MlpParams::default().fit(&DMatrix::zeros(2, 2), &DMatrix::zeros(2, 1)).is_err());
    }
}
