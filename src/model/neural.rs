//! The paper's neural estimator: K independent one-hidden-layer nets, one per
//! PCA coefficient, p_k = w2 · tanh(W1 f + b1) + b2, trained by
//! Levenberg-Marquardt as MATLAB's `trainlm` does it.
//!
//! * Inputs and targets are mapped to [−1, 1] on the training data
//!   (MATLAB's `mapminmax`; a constant input maps to 0); the scales are
//!   stored in the model.
//! * Initialisation: Nguyen-Widrow (MATLAB's `initnw`) for the hidden layer,
//!   w = 2 · 0.7 Q^(1/D) · (random unit rows), b = 2 · 0.7 Q^(1/D) ·
//!   linspace(−1, 1, Q) · sign(w[:, 0]) (the 2 maps tanh's active range);
//!   uniform [−1, 1] for the linear output layer. Random numbers come from
//!   a SplitMix64 stream seeded by (seed, k), so each net is reproducible on
//!   its own and the result does not depend on the thread count.
//! * LM: δ = −(JᵀJ + μI)⁻¹ Jᵀr with the analytic Jacobian J of the outputs
//!   and r = y − t. JᵀJ is never formed from J: a row of J is
//!   [g ⊗ f, g, h, 1] (g the output gates w2 ∘ (1 − h²), f the inputs, h the
//!   hidden activations), so every entry of JᵀJ is a sum over frames of a
//!   product of two or four of g, h and f, and the distinct ones come from
//!   a few small matrix products over blocks of frames ([`normal_equations`]):
//!   about 4,900 multiply-adds a frame for P = 10 inputs and Q = 10 hidden
//!   units instead of the 14,641 of JᵀJ (121 weights). μ starts at 1e-3, ×0.1 after a step that lowers the
//!   training MSE (floored at 1e-20), ×10 until one does; training stops at
//!   the epoch cap (default 100), when μ exceeds 1e10, when the gradient
//!   2‖Jᵀr‖ falls below 1e-7, or after `max_fail` (default 6) epochs in a row
//!   without a new best MSE on the validation block; the weights of the best
//!   validation epoch are kept.
//! * Validation frames: a mask over the training frames from
//!   [`super::split`] ([`NeuralParams::fit_split`]; `TrainParams::fit`
//!   passes its split, evenly spaced 1 s blocks by default). [`NeuralParams::fit`]
//!   alone holds back the last `val_fraction` of the frames, contiguous.
//!   The input and target scalings are fitted on the training frames.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use super::ModelError;
use crate::rng::SplitMix64;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct NeuralParams {
    /// Hidden units Q.
    pub hidden: usize,
    /// Epoch cap.
    pub epochs: usize,
    pub mu_init: f64,
    pub mu_dec: f64,
    pub mu_inc: f64,
    pub mu_max: f64,
    pub min_grad: f64,
    /// Validation epochs without improvement before stopping.
    pub max_fail: usize,
    /// Fraction of the training frames (the last ones) used for early stopping; 0 = none.
    pub val_fraction: f64,
    pub seed: u64,
}

impl Default for NeuralParams {
    fn default() -> Self {
        Self {
            hidden: 10,
            epochs: 100,
            mu_init: 1e-3,
            mu_dec: 0.1,
            mu_inc: 10.0,
            mu_max: 1e10,
            min_grad: 1e-7,
            max_fail: 6,
            val_fraction: 0.15,
            seed: 1,
        }
    }
}

/// Why training of one net ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    EpochCap,
    MuMax,
    MinGradient,
    ValidationStop,
    PerfectFit,
}

/// Progress of the nets, for a progress display (called from worker threads).
pub trait Progress: Sync {
    fn epoch(&self, net: usize, epoch: usize, train_mse: f64, mu: f64);
    fn done(&self, net: usize, report: &TrainReport);
    /// A stage of a long run (a speaker, a fold, a study row) begins:
    /// `done` of `total` stages are finished.
    fn stage(&self, _what: &str, _done: usize, _total: usize) {}
    /// An epoch of an Adam-trained estimator (`label`: mlp, tcn) ended.
    fn adam_epoch(&self, _label: &str, _epoch: usize, _max: usize, _train_mse: f64, _val_mse: Option<f64>) {}
    /// A step of one model's training begins (features, PCA, the linear
    /// map, the nets, an estimator beyond the paper's).
    fn step(&self, _step: super::progress::Step) {}
    /// True once the user asked training to stop. Training reads it between
    /// LM epochs, before each net, between estimators and between
    /// utterances of the front end, and then returns
    /// [`ModelError::Cancelled`]; it never changes what a run that is not
    /// cancelled computes.
    fn cancelled(&self) -> bool {
        false
    }
}

/// No display.
pub struct Quiet;

impl Progress for Quiet {
    fn epoch(&self, _: usize, _: usize, _: f64, _: f64) {}
    fn done(&self, _: usize, _: &TrainReport) {}
}

/// How one net's training went.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainReport {
    pub epochs: usize,
    pub best_epoch: usize,
    pub stop: StopReason,
    /// Training and validation MSE (scaled targets) of the kept weights.
    pub train_mse: f64,
    pub val_mse: Option<f64>,
}

/// Per-dimension affine map to [−1, 1]: y = gain (x − min) − 1.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MinMax {
    pub min: Vec<f64>,
    pub gain: Vec<f64>,
}

impl MinMax {
    fn fit(x: &DMatrix<f64>) -> Self {
        let mut min = Vec::new();
        let mut gain = Vec::new();
        for c in x.column_iter() {
            let (lo, hi) = (c.min(), c.max());
            min.push(lo);
            // A constant column maps to 0 (gain 0, offset below).
            gain.push(if hi > lo { 2.0 / (hi - lo) } else { 0.0 });
        }
        Self { min, gain }
    }

    fn apply(&self, x: &DMatrix<f64>) -> DMatrix<f64> {
        DMatrix::from_fn(x.nrows(), x.ncols(), |r, c| {
            if self.gain[c] == 0.0 { 0.0 } else { self.gain[c] * (x[(r, c)] - self.min[c]) - 1.0 }
        })
    }

    fn invert(&self, c: usize, y: f64) -> f64 {
        if self.gain[c] == 0.0 { self.min[c] } else { (y + 1.0) / self.gain[c] + self.min[c] }
    }
}

/// One trained net.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Net {
    /// hidden × inputs, row-major.
    pub w1: Vec<f64>,
    pub b1: Vec<f64>,
    pub w2: Vec<f64>,
    pub b2: f64,
    pub report: TrainReport,
}

/// The fitted neural estimator.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Neural {
    pub inputs: usize,
    pub hidden: usize,
    pub input_scaling: MinMax,
    pub target_scaling: MinMax,
    pub nets: Vec<Net>,
}

impl NeuralParams {
    pub fn check(&self) -> Result<(), ModelError> {
        let bad = |m: String| Err(ModelError::Params(m));
        if self.hidden == 0 {
            return bad("0 hidden units".into());
        }
        if !(0.0..0.9).contains(&self.val_fraction) {
            return bad(format!("validation fraction {} outside [0, 0.9)", self.val_fraction));
        }
        if !(self.mu_init > 0.0 && self.mu_dec > 0.0 && self.mu_dec < 1.0 && self.mu_inc > 1.0 && self.mu_max >= self.mu_init) {
            return bad("mu schedule must have 0 < mu_init <= mu_max, 0 < mu_dec < 1 < mu_inc".into());
        }
        if !(self.min_grad >= 0.0) {
            return bad("min_grad must be >= 0".into());
        }
        Ok(())
    }

    /// Number of weights of one net for `inputs` inputs.
    pub fn weights_per_net(&self, inputs: usize) -> usize {
        self.hidden * inputs + 2 * self.hidden + 1
    }

    /// Trains one net per column of `p` on features `f` (frames × inputs),
    /// the K nets in parallel, validating on the last `val_fraction` of the
    /// frames.
    pub fn fit(&self, f: &DMatrix<f64>, p: &DMatrix<f64>, progress: &dyn Progress) -> Result<Neural, ModelError> {
        self.fit_split(f, p, &super::split::Split::tail(f.nrows(), self.val_fraction).val, progress)
    }

    /// [`NeuralParams::fit`] validating on the frames where `val` is true.
    pub fn fit_split(&self, f: &DMatrix<f64>, p: &DMatrix<f64>, val: &[bool], progress: &dyn Progress) -> Result<Neural, ModelError> {
        self.check()?;
        let (n, d) = f.shape();
        if p.nrows() != n || val.len() != n {
            return Err(ModelError::Data(format!("{n} feature frames but {} target frames and {} split entries", p.nrows(), val.len())));
        }
        if f.iter().chain(p.iter()).any(|v| !v.is_finite()) {
            return Err(ModelError::Data("NaN or Inf in the training data".into()));
        }
        let n_val = val.iter().filter(|v| **v).count();
        let n_train = n - n_val;
        let weights = self.weights_per_net(d);
        if n_train < weights {
            return Err(ModelError::Data(format!(
                "{n_train} training frames (after {n_val} for validation) for nets of {weights} weights each"
            )));
        }
        use super::split::select_rows;
        let (f_train, f_val) = (select_rows(f, val, false), select_rows(f, val, true));
        let (p_train, p_val) = (select_rows(p, val, false), select_rows(p, val, true));
        let input_scaling = MinMax::fit(&f_train);
        let target_scaling = MinMax::fit(&p_train);
        let (f_train, f_val) = (input_scaling.apply(&f_train), input_scaling.apply(&f_val));
        let (p_train, p_val) = (target_scaling.apply(&p_train), target_scaling.apply(&p_val));
        use rayon::prelude::*;
        progress.step(super::progress::Step::Nets { nets: p.ncols(), epochs: self.epochs });
        let nets: Vec<Net> = (0..p.ncols())
            .into_par_iter()
            .map(|k| {
                let t_train = p_train.column(k).into_owned();
                let t_val = p_val.column(k).into_owned();
                let net = self.train_one(k, &f_train, &t_train, &f_val, &t_val, progress)?;
                progress.done(k, &net.report);
                Ok(net)
            })
            .collect::<Result<_, ModelError>>()?;
        Ok(Neural { inputs: d, hidden: self.hidden, input_scaling, target_scaling, nets })
    }

    fn init(&self, k: usize, d: usize) -> Vec<f64> {
        let q = self.hidden;
        let mut rng = SplitMix64::new(self.seed ^ (0x9E37_79B9_7F4A_7C15u64.wrapping_mul(k as u64 + 1)));
        let mag = 2.0 * 0.7 * (q as f64).powf(1.0 / d as f64);
        let mut x = vec![0.0; self.weights_per_net(d)];
        for row in 0..q {
            let w = &mut x[row * d..(row + 1) * d];
            let mut norm = 0.0;
            for v in w.iter_mut() {
                *v = rng.uniform_pm1();
                norm += *v * *v;
            }
            let norm = norm.sqrt().max(1e-12);
            for v in w.iter_mut() {
                *v *= mag / norm;
            }
        }
        for row in 0..q {
            let lin = if q == 1 { 0.0 } else { -1.0 + 2.0 * row as f64 / (q - 1) as f64 };
            let sign = if x[row * d] < 0.0 { -1.0 } else { 1.0 };
            x[q * d + row] = mag * lin * sign;
        }
        for v in &mut x[q * d + q..] {
            *v = rng.uniform_pm1();
        }
        x
    }

    /// Trains net `k` by Levenberg–Marquardt on (`f`, `t`), early-stopped
    /// on (`f_val`, `t_val`) when there are validation frames.
    fn train_one(
        &self,
        k: usize,
        f: &DMatrix<f64>,
        t: &DVector<f64>,
        f_val: &DMatrix<f64>,
        t_val: &DVector<f64>,
        progress: &dyn Progress,
    ) -> Result<Net, ModelError> {
        let (d, q) = (f.ncols(), self.hidden);
        let mut x = self.init(k, d);
        let (mut train, mut val) = (Batch::new(f, t, q), Batch::new(f_val, t_val, q));
        let mut lm = LmScratch::new(d, q, self.weights_per_net(d));
        let mut perf = train.forward(&x, d, q);
        let has_val = f_val.nrows() > 0;
        let vperf = if has_val { val.forward(&x, d, q) } else { f64::INFINITY };
        let mut best = BestSoFar { x: x.clone(), epoch: 0, perf, vperf, val_fail: 0 };
        let mut mu = self.mu_init;
        let mut epoch = 0;
        let stop = loop {
            if progress.cancelled() {
                return Err(ModelError::Cancelled);
            }
            let g = lm.gradient(&x, &train);
            if let Some(stop) = self.stop_reason(perf, epoch, mu, 2.0 * g.norm(), has_val && best.val_fail >= self.max_fail) {
                break stop;
            }
            perf = self.lm_epoch(&mut lm, &mut train, &mut x, &g, perf, &mut mu);
            epoch += 1;
            best.update(&x, epoch, perf, has_val.then(|| val.forward(&x, d, q)));
            progress.epoch(k, epoch, perf, mu);
        };
        Ok(best.into_net(d, q, stop, epoch, has_val))
    }

    /// Why training stops before the next epoch, if it does (checked in
    /// this order).
    fn stop_reason(&self, perf: f64, epoch: usize, mu: f64, gradient: f64, val_stop: bool) -> Option<StopReason> {
        if perf == 0.0 {
            Some(StopReason::PerfectFit)
        } else if epoch == self.epochs {
            Some(StopReason::EpochCap)
        } else if mu > self.mu_max {
            Some(StopReason::MuMax)
        } else if gradient < self.min_grad {
            Some(StopReason::MinGradient)
        } else if val_stop {
            Some(StopReason::ValidationStop)
        } else {
            None
        }
    }

    /// One LM epoch from `x` with gradient `g` (the normal equations in
    /// `lm` are x's): steps solving (JᵀJ + μI) δ = g, μ raised by `mu_inc`
    /// until one lowers the training MSE (x moves, μ falls by `mu_dec`) or
    /// μ passes `mu_max` (x stays). Returns the MSE at x; `train` holds x's
    /// forward pass after.
    fn lm_epoch(&self, lm: &mut LmScratch, train: &mut Batch, x: &mut [f64], g: &DVector<f64>, perf: f64, mu: &mut f64) -> f64 {
        let (d, q, n_w) = (train.f.ncols(), self.hidden, x.len());
        while *mu <= self.mu_max {
            lm.a.copy_from(&lm.normal.jtj);
            for i in 0..n_w {
                lm.a[(i, i)] += *mu;
            }
            if let Some(chol) = lm.a.clone().cholesky() {
                let step = chol.solve(g);
                for i in 0..n_w {
                    lm.trial[i] = x[i] - step[i];
                }
                let perf2 = train.forward(&lm.trial, d, q);
                if perf2 < perf {
                    x.copy_from_slice(&lm.trial);
                    *mu = (*mu * self.mu_dec).max(1e-20);
                    return perf2;
                }
            }
            *mu *= self.mu_inc;
        }
        // Restore h and y for x (the last trial overwrote them).
        train.forward(x, d, q)
    }
}

/// One net's frames with the forward pass's scratch.
struct Batch<'a> {
    f: &'a DMatrix<f64>,
    t: &'a DVector<f64>,
    h: DMatrix<f64>,
    y: DVector<f64>,
}

impl<'a> Batch<'a> {
    fn new(f: &'a DMatrix<f64>, t: &'a DVector<f64>, q: usize) -> Self {
        Self { f, t, h: DMatrix::zeros(f.nrows(), q), y: DVector::zeros(f.nrows()) }
    }

    /// The MSE at weights `x`; `h` and `y` hold x's pass after.
    fn forward(&mut self, x: &[f64], d: usize, q: usize) -> f64 {
        forward(x, d, q, self.f, &mut self.h, &mut self.y, self.t)
    }
}

/// LM's scratch: the normal equations, the damped matrix, the trial weights.
struct LmScratch {
    normal: NormalEquations,
    a: DMatrix<f64>,
    trial: Vec<f64>,
}

impl LmScratch {
    fn new(d: usize, q: usize, n_w: usize) -> Self {
        Self { normal: NormalEquations::new(d, q), a: DMatrix::zeros(n_w, n_w), trial: vec![0.0; n_w] }
    }

    /// The normal equations at `x` (`train` holds x's pass); returns Jᵀr.
    fn gradient(&mut self, x: &[f64], train: &Batch) -> DVector<f64> {
        let r = &train.y - train.t;
        self.normal.compute(x, train.f, &train.h, &r);
        self.normal.jtr.clone()
    }
}

/// The weights early stopping keeps: the best on validation so far (the
/// latest without validation).
struct BestSoFar {
    x: Vec<f64>,
    epoch: usize,
    /// Training and validation MSE at `x`.
    perf: f64,
    vperf: f64,
    /// Epochs in a row whose validation MSE rose.
    val_fail: usize,
}

impl BestSoFar {
    /// After `epoch` (weights `x`, training MSE `perf`, validation MSE
    /// `vperf` when there is validation).
    fn update(&mut self, x: &[f64], epoch: usize, perf: f64, vperf: Option<f64>) {
        match vperf {
            Some(v) if v < self.vperf => {
                self.vperf = v;
                self.keep(x, epoch, perf);
                self.val_fail = 0;
            }
            Some(v) if v > self.vperf => self.val_fail += 1,
            Some(_) => {}
            None => self.keep(x, epoch, perf),
        }
    }

    fn keep(&mut self, x: &[f64], epoch: usize, perf: f64) {
        self.x.copy_from_slice(x);
        self.epoch = epoch;
        self.perf = perf;
    }

    /// The kept weights as a net of `q` units on `d` inputs.
    fn into_net(self, d: usize, q: usize, stop: StopReason, epochs: usize, has_val: bool) -> Net {
        let report = TrainReport {
            epochs,
            best_epoch: self.epoch,
            stop,
            train_mse: self.perf,
            val_mse: if has_val { Some(self.vperf) } else { None },
        };
        let (w1, rest) = self.x.split_at(q * d);
        let (b1, rest) = rest.split_at(q);
        let (w2, b2) = rest.split_at(q);
        Net { w1: w1.to_vec(), b1: b1.to_vec(), w2: w2.to_vec(), b2: b2[0], report }
    }
}

/// Frames per block of the normal equations and the forward pass (the
/// block's data stays in cache).
const BLOCK: usize = 256;

/// Index of the unordered pair (a, b), a ≤ b, of 0..n in row order:
/// (0,0), (0,1), …, (0,n−1), (1,1), …
fn pair_index(a: usize, b: usize, n: usize) -> usize {
    let (a, b) = if a <= b { (a, b) } else { (b, a) };
    a * n - a * (a + 1) / 2 + b
}

/// Σ a_t b_t in eight lanes (a fixed order, so it vectorises and gives the
/// same bits every time).
#[inline(always)]
fn dot8(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0f64; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for l in 0..8 {
            acc[l] += x[l] * y[l];
        }
    }
    for (l, (x, y)) in ra.iter().zip(rb).enumerate() {
        acc[l] += x * y;
    }
    ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7]))
}

/// Σ a_t in eight lanes, as [`dot8`].
#[inline(always)]
fn sum8(a: &[f64]) -> f64 {
    let mut acc = [0.0f64; 8];
    let c = a.chunks_exact(8);
    let rest = c.remainder();
    for x in c {
        for l in 0..8 {
            acc[l] += x[l];
        }
    }
    for (l, x) in rest.iter().enumerate() {
        acc[l] += x;
    }
    ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7]))
}

/// `c` (rows × cols, row-major) += `x`ᵀ `z`, with `x` (k × rows) and `z`
/// (k × cols) column-major blocks of k frames (matrixmultiply's dgemm).
fn accumulate_tr(c: &mut [f64], rows: usize, cols: usize, x: &[f64], z: &[f64], k: usize) {
    assert!(c.len() == rows * cols && x.len() >= k * rows && z.len() >= k * cols);
    // SAFETY: the pointers and strides describe exactly the three buffers,
    // whose sizes are checked above: xᵀ(i, r) = x[r + i·k] (row stride k,
    // column stride 1), z(r, j) = z[r + j·k] (1, k), c(i, j) = c[i·cols + j]
    // (cols, 1).
    unsafe {
        matrixmultiply::dgemm(rows, k, cols, 1.0, x.as_ptr(), k as isize, 1, z.as_ptr(), 1, k as isize, 1.0, c.as_mut_ptr(), cols as isize, 1);
    }
}

/// JᵀJ and Jᵀr of a net's outputs from the distinct sums they are made of,
/// over blocks of frames; scratch kept between epochs.
pub(crate) struct NormalEquations {
    d: usize,
    q: usize,
    /// P × P and P (P = qd + 2q + 1 weights).
    pub jtj: DMatrix<f64>,
    pub jtr: DVector<f64>,
    // Per block of frames, column-major (block × columns).
    gg: Vec<f64>,
    left: Vec<f64>,
    right: Vec<f64>,
    // Sums: g-pairs × [f-pairs, f, 1]; [g ⊗ h, g, g·r] × [f, 1]; then
    // h-pairs, h, h·r and r.
    s_gg: Vec<f64>,
    s_left: Vec<f64>,
    s_h: Vec<f64>,
}

impl NormalEquations {
    pub(crate) fn new(d: usize, q: usize) -> Self {
        let (pq, pd) = (q * (q + 1) / 2, d * (d + 1) / 2);
        let n_w = q * d + 2 * q + 1;
        Self {
            d,
            q,
            jtj: DMatrix::zeros(n_w, n_w),
            jtr: DVector::zeros(n_w),
            gg: vec![0.0; BLOCK * pq],
            left: vec![0.0; BLOCK * (q * q + 2 * q)],
            right: vec![0.0; BLOCK * (pd + d + 1)],
            s_gg: vec![0.0; pq * (pd + d + 1)],
            s_left: vec![0.0; (q * q + 2 * q) * (d + 1)],
            s_h: vec![0.0; pq + 2 * q + 2],
        }
    }

    /// JᵀJ and Jᵀr at the net `x`, whose hidden activations on `f` are `h`
    /// and whose residuals are `r` (output − target). Compiled for AVX2
    /// too, as [`forward`] (same bits).
    pub(crate) fn compute(&mut self, x: &[f64], f: &DMatrix<f64>, h: &DMatrix<f64>, r: &DVector<f64>) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (checked just above).
            return unsafe { self.compute_avx2(x, f, h, r) };
        }
        self.compute_body(x, f, h, r)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn compute_avx2(&mut self, x: &[f64], f: &DMatrix<f64>, h: &DMatrix<f64>, r: &DVector<f64>) {
        self.compute_body(x, f, h, r)
    }

    #[inline(always)]
    fn compute_body(&mut self, x: &[f64], f: &DMatrix<f64>, h: &DMatrix<f64>, r: &DVector<f64>) {
        let (d, q) = (self.d, self.q);
        let (pq, pd) = (q * (q + 1) / 2, d * (d + 1) / 2);
        let n = f.nrows();
        let w2 = &x[q * d + q..q * d + 2 * q];
        for v in [&mut self.s_gg, &mut self.s_left, &mut self.s_h] {
            v.fill(0.0);
        }
        let mut r0 = 0;
        while r0 < n {
            let k = BLOCK.min(n - r0);
            let fc = |i: usize| &f.as_slice()[i * n + r0..i * n + r0 + k];
            let hc = |j: usize| &h.as_slice()[j * n + r0..j * n + r0 + k];
            let rr = &r.as_slice()[r0..r0 + k];
            // left = [g_j h_l (all j, l), g_j, g_j r], block × columns.
            let (gh, rest) = self.left.split_at_mut(q * q * k);
            let (gate, gr) = rest.split_at_mut(q * k);
            for j in 0..q {
                let (hj, gj) = (hc(j), &mut gate[j * k..(j + 1) * k]);
                for t in 0..k {
                    gj[t] = w2[j] * (1.0 - hj[t] * hj[t]);
                }
            }
            for j in 0..q {
                let gj = &gate[j * k..(j + 1) * k];
                for l in j..q {
                    let (gl, col) = (&gate[l * k..(l + 1) * k], &mut self.gg[pair_index(j, l, q) * k..][..k]);
                    for t in 0..k {
                        col[t] = gj[t] * gl[t];
                    }
                }
                for l in 0..q {
                    let (hl, col) = (hc(l), &mut gh[(j * q + l) * k..][..k]);
                    for t in 0..k {
                        col[t] = gj[t] * hl[t];
                    }
                }
                let col = &mut gr[j * k..(j + 1) * k];
                for t in 0..k {
                    col[t] = gj[t] * rr[t];
                }
            }
            // right = [f_i f_m (pairs), f_i, 1].
            for i in 0..d {
                for m in i..d {
                    let (fi, fm) = (fc(i), fc(m));
                    let col = &mut self.right[pair_index(i, m, d) * k..][..k];
                    for t in 0..k {
                        col[t] = fi[t] * fm[t];
                    }
                }
                self.right[(pd + i) * k..(pd + i + 1) * k].copy_from_slice(fc(i));
            }
            self.right[(pd + d) * k..(pd + d + 1) * k].fill(1.0);
            accumulate_tr(&mut self.s_gg, pq, pd + d + 1, &self.gg, &self.right, k);
            accumulate_tr(&mut self.s_left, q * q + 2 * q, d + 1, &self.left, &self.right[pd * k..], k);
            // h_j h_l, h_j, h_j r, r: sums in eight lanes (vectorised, fixed order).
            for j in 0..q {
                let hj = hc(j);
                for l in j..q {
                    self.s_h[pair_index(j, l, q)] += dot8(hj, hc(l));
                }
                self.s_h[pq + j] += sum8(hj);
                self.s_h[pq + q + j] += dot8(hj, rr);
            }
            self.s_h[pq + 2 * q] += sum8(rr);
            r0 += k;
        }
        self.assemble(n);
    }

    /// Fills JᵀJ and Jᵀr from the sums. Weight order: W1 (j·d + i), b1 (j),
    /// w2 (j), b2.
    fn assemble(&mut self, n: usize) {
        let (d, q) = (self.d, self.q);
        let (pq, pd) = (q * (q + 1) / 2, d * (d + 1) / 2);
        let (b1, w2, b2) = (q * d, q * d + q, q * d + 2 * q);
        let w = |j: usize, i: usize| j * d + i;
        let rw = pd + d + 1;
        let gg = |j: usize, l: usize, c: usize| self.s_gg[pair_index(j, l, q) * rw + c];
        let m = &mut self.jtj;
        for j in 0..q {
            for l in 0..q {
                for i in 0..d {
                    for mm in 0..d {
                        m[(w(j, i), w(l, mm))] = gg(j, l, pair_index(i, mm, d));
                    }
                    m[(w(j, i), b1 + l)] = gg(j, l, pd + i);
                    m[(w(j, i), w2 + l)] = self.s_left[(j * q + l) * (d + 1) + i];
                }
                m[(b1 + j, b1 + l)] = gg(j, l, pd + d);
                m[(b1 + j, w2 + l)] = self.s_left[(j * q + l) * (d + 1) + d];
                m[(w2 + j, w2 + l)] = self.s_h[pair_index(j, l, q)];
            }
        }
        // Σ g_j f_i and Σ g_j: the b2 column of the W1 and b1 rows.
        for j in 0..q {
            let g_row = (q * q + j) * (d + 1);
            for i in 0..d {
                m[(w(j, i), b2)] = self.s_left[g_row + i];
            }
            m[(b1 + j, b2)] = self.s_left[g_row + d];
            m[(w2 + j, b2)] = self.s_h[pq + j];
        }
        m[(b2, b2)] = n as f64;
        // The lower triangle from the upper.
        let n_w = m.nrows();
        for a in 0..n_w {
            for b in 0..a {
                m[(a, b)] = m[(b, a)];
            }
        }
        // Jᵀr: Σ r g_j f_i, Σ r g_j, Σ r h_j, Σ r.
        for j in 0..q {
            let gr_row = (q * q + q + j) * (d + 1);
            for i in 0..d {
                self.jtr[w(j, i)] = self.s_left[gr_row + i];
            }
            self.jtr[b1 + j] = self.s_left[gr_row + d];
            self.jtr[w2 + j] = self.s_h[pq + q + j];
        }
        self.jtr[b2] = self.s_h[pq + 2 * q];
    }
}

/// Hidden activations and outputs of the net `x` on `f`; returns the MSE
/// against `t`. Blocks of frames at a time, so that a block's inputs and
/// activations stay in cache while the Q units are computed. Compiled
/// twice: for AVX2 where the CPU has it (wider vectors, no FMA, so the
/// same roundings and the same bits as the baseline build) and for the
/// baseline x86-64.
fn forward(x: &[f64], d: usize, q: usize, f: &DMatrix<f64>, h: &mut DMatrix<f64>, y: &mut DVector<f64>, t: &DVector<f64>) -> f64 {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (checked just above).
        return unsafe { forward_avx2(x, d, q, f, h, y, t) };
    }
    forward_body(x, d, q, f, h, y, t)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn forward_avx2(x: &[f64], d: usize, q: usize, f: &DMatrix<f64>, h: &mut DMatrix<f64>, y: &mut DVector<f64>, t: &DVector<f64>) -> f64 {
    forward_body(x, d, q, f, h, y, t)
}

#[inline(always)]
fn forward_body(x: &[f64], d: usize, q: usize, f: &DMatrix<f64>, h: &mut DMatrix<f64>, y: &mut DVector<f64>, t: &DVector<f64>) -> f64 {
    let n = f.nrows();
    if n == 0 {
        return 0.0;
    }
    let (w1, rest) = x.split_at(q * d);
    let (b1, rest) = rest.split_at(q);
    let (w2, b2) = rest.split_at(q);
    let (fs, hs, ys) = (f.as_slice(), h.as_mut_slice(), y.as_mut_slice());
    let mut z = [0.0f64; BLOCK];
    let mut r0 = 0;
    while r0 < n {
        let k = BLOCK.min(n - r0);
        let yb = &mut ys[r0..r0 + k];
        yb.fill(b2[0]);
        for j in 0..q {
            let z = &mut z[..k];
            z.fill(b1[j]);
            for i in 0..d {
                let (w, fi) = (w1[j * d + i], &fs[i * n + r0..i * n + r0 + k]);
                for t in 0..k {
                    z[t] += w * fi[t];
                }
            }
            let hj = &mut hs[j * n + r0..j * n + r0 + k];
            for t in 0..k {
                hj[t] = tanh(z[t]);
                yb[t] += w2[j] * hj[t];
            }
        }
        r0 += k;
    }
    let mut sse = 0.0;
    for i in 0..n {
        let e = y[i] - t[i];
        sse += e * e;
    }
    sse / n as f64
}

/// Analytic Jacobian of the outputs with respect to [W1 (row-major), b1,
/// w2, b2] (the tests' reference for [`NormalEquations`]).
#[cfg(test)]
fn jacobian(x: &[f64], d: usize, q: usize, f: &DMatrix<f64>, h: &DMatrix<f64>, jac: &mut DMatrix<f64>) {
    let w2 = &x[q * d + q..q * d + 2 * q];
    let n = f.nrows();
    for j in 0..q {
        // dy/db1_j = w2_j (1 − h_j²); dy/dW1_ji = that × f_i; dy/dw2_j = h_j.
        let hj = h.column(j);
        let mut gate = jac.column_mut(q * d + j);
        for r in 0..n {
            gate[r] = w2[j] * (1.0 - hj[r] * hj[r]);
        }
        let gate = jac.column(q * d + j).into_owned();
        for i in 0..d {
            let mut col = jac.column_mut(j * d + i);
            col.copy_from(&gate);
            col.component_mul_assign(&f.column(i));
        }
        jac.column_mut(q * d + q + j).copy_from(&hj);
    }
    jac.column_mut(q * d + 2 * q).fill(1.0);
}

impl Neural {
    /// PCA coefficients for each row of `f` (frames × inputs) → frames × K.
    pub fn predict(&self, f: &DMatrix<f64>) -> DMatrix<f64> {
        let fs = self.input_scaling.apply(f);
        let (d, q) = (self.inputs, self.hidden);
        DMatrix::from_fn(f.nrows(), self.nets.len(), |r, k| {
            let net = &self.nets[k];
            let mut out = net.b2;
            for j in 0..q {
                let mut a = net.b1[j];
                for i in 0..d {
                    a += net.w1[j * d + i] * fs[(r, i)];
                }
                out += net.w2[j] * tanh(a);
            }
            self.target_scaling.invert(k, out)
        })
    }

    pub(crate) fn check_shapes(&self, k: usize) -> Result<(), String> {
        let (d, q) = (self.inputs, self.hidden);
        if self.nets.len() != k {
            return Err(format!("{} nets for {k} PCA components", self.nets.len()));
        }
        if self.input_scaling.min.len() != d || self.input_scaling.gain.len() != d {
            return Err("input scaling does not match the inputs".into());
        }
        if self.target_scaling.min.len() != k || self.target_scaling.gain.len() != k {
            return Err("target scaling does not match the components".into());
        }
        for (i, n) in self.nets.iter().enumerate() {
            if Some(n.w1.len()) != q.checked_mul(d) || n.b1.len() != q || n.w2.len() != q {
                return Err(format!("net {i} has the wrong number of weights"));
            }
        }
        Ok(())
    }
}

/// tanh to within a few ulp, written as plain arithmetic so that loops over
/// it vectorise (libm's tanh is a scalar call and was a quarter of LM's
/// time): tanh x = sign(x) (1 − e) / (1 + e), e = exp(−2|x|), with exp by
/// Cody-Waite reduction to [−ln2/2, ln2/2] and its degree-13 Taylor
/// polynomial (error < 1e-16 there).
#[inline(always)]
pub fn tanh(x: f64) -> f64 {
    // tanh(20) = 1 - 8.5e-18 is 1 in double; NaN stays NaN (the comparison is false).
    let a = if x.abs() > 20.0 { 20.0 } else { x.abs() };
    let z = -2.0 * a;
    // exp(z) = 2^n exp(r), r = z - n ln2.
    const LOG2E: f64 = std::f64::consts::LOG2_E;
    const LN2_HI: f64 = 6.931_471_803_691_238_164_9e-1;
    const LN2_LO: f64 = 1.908_214_929_270_587_700_0e-10;
    // Round to nearest by the 1.5·2⁵² trick (|z log2 e| < 2⁵¹): plain
    // additions, which vectorise where f64::round is a libm call without
    // SSE4.1.
    const ROUND: f64 = 6_755_399_441_055_744.0;
    let n = (z * LOG2E + ROUND) - ROUND;
    let r = (z - n * LN2_HI) - n * LN2_LO;
    let mut p = 1.0 / 6_227_020_800.0;
    for c in [1.0 / 479_001_600.0, 1.0 / 39_916_800.0, 1.0 / 3_628_800.0, 1.0 / 362_880.0, 1.0 / 40_320.0, 1.0 / 5_040.0, 1.0 / 720.0, 1.0 / 120.0, 1.0 / 24.0, 1.0 / 6.0, 0.5, 1.0, 1.0] {
        p = p * r + c;
    }
    // 2^n for n in [-58, 0]: the low bits of n + 1.5·2⁵² hold n; n + 1023
    // shifted into the exponent field (integer adds and shifts, which
    // vectorise where a float-to-int conversion does not).
    let scale = f64::from_bits((n + ROUND).to_bits().wrapping_add(1023) << 52);
    let e = p * scale;
    let t = (1.0 - e) / (1.0 + e);
    t.copysign(x)
}

/// The paper's K LM-trained tanh nets on one frame.
pub struct NeuralEstimator;

impl super::EstimatorKind for NeuralEstimator {
    const NAME: &'static str = "neural";
    const ABOUT: &'static str = "The paper's K LM-trained tanh nets on one frame";
    type Params = NeuralParams;
    type Fitted = Neural;

    fn params(params: &super::TrainParams) -> NeuralParams {
        params.neural.clone()
    }
    fn check(params: &super::TrainParams) -> Result<(), ModelError> {
        params.neural.check()
    }
    fn fit(params: &super::TrainParams, data: &super::FitData, progress: &dyn Progress) -> Result<Neural, ModelError> {
        params.neural.fit_split(&data.set.inputs, data.coefs, &data.split.val, progress)
    }
    fn predict(fitted: &Neural, inputs: &DMatrix<f64>, _: usize) -> Result<DMatrix<f64>, ModelError> {
        Ok(fitted.predict(inputs))
    }
    fn check_shapes(fitted: &Neural, shape: &super::Shape) -> Result<(), String> {
        if fitted.inputs != shape.dims {
            return Err(format!("nets take {} inputs, the features have {}", fitted.inputs, shape.dims));
        }
        fitted.check_shapes(shape.k)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The stop checks run in MATLAB's order: a perfect fit first, the
    /// validation stop last.
    #[test]
    fn stop_reasons_come_in_order() {
        let p = NeuralParams::default();
        let (e, mu, g) = (p.epochs, p.mu_max * 10.0, 0.0);
        assert_eq!(p.stop_reason(0.0, e, mu, g, true), Some(StopReason::PerfectFit));
        assert_eq!(p.stop_reason(1.0, e, mu, g, true), Some(StopReason::EpochCap));
        assert_eq!(p.stop_reason(1.0, 0, mu, g, true), Some(StopReason::MuMax));
        assert_eq!(p.stop_reason(1.0, 0, p.mu_init, g, true), Some(StopReason::MinGradient));
        assert_eq!(p.stop_reason(1.0, 0, p.mu_init, 1.0, true), Some(StopReason::ValidationStop));
        assert_eq!(p.stop_reason(1.0, 0, p.mu_init, 1.0, false), None);
    }

    /// Early stopping keeps the best validation epoch, counts only rises as
    /// failures, and without validation keeps the latest weights.
    #[test]
    fn best_so_far_keeps_the_best_validation_epoch() {
        let mut b = BestSoFar { x: vec![0.0], epoch: 0, perf: 9.0, vperf: 5.0, val_fail: 0 };
        b.update(&[1.0], 1, 8.0, Some(4.0));
        b.update(&[2.0], 2, 7.0, Some(4.0));
        assert_eq!((b.x[0], b.epoch, b.val_fail), (1.0, 1, 0), "a tie is neither kept nor a failure");
        b.update(&[3.0], 3, 6.0, Some(4.5));
        b.update(&[4.0], 4, 5.0, Some(4.5));
        assert_eq!((b.x[0], b.epoch, b.perf, b.vperf, b.val_fail), (1.0, 1, 8.0, 4.0, 2));
        b.update(&[5.0], 5, 4.0, Some(3.0));
        assert_eq!((b.x[0], b.epoch, b.val_fail), (5.0, 5, 0));
        b.update(&[6.0], 6, 3.0, None);
        assert_eq!((b.x[0], b.epoch, b.perf), (6.0, 6, 3.0));
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let params = NeuralParams { hidden: 4, ..Default::default() };
        let (d, q) = (3, 4);
        let x = params.init(0, d);
        let f = DMatrix::from_fn(7, d, |r, c| ((r * 3 + c) as f64 * 0.7).sin());
        let t = DVector::zeros(7);
        let mut h = DMatrix::zeros(7, q);
        let mut y = DVector::zeros(7);
        forward(&x, d, q, &f, &mut h, &mut y, &t);
        let mut jac = DMatrix::zeros(7, params.weights_per_net(d));
        jacobian(&x, d, q, &f, &h, &mut jac);
        for w in 0..x.len() {
            let eps = 1e-6;
            let (mut xp, mut xm) = (x.clone(), x.clone());
            xp[w] += eps;
            xm[w] -= eps;
            let (mut yp, mut ym) = (DVector::zeros(7), DVector::zeros(7));
            forward(&xp, d, q, &f, &mut h.clone(), &mut yp, &t);
            forward(&xm, d, q, &f, &mut h.clone(), &mut ym, &t);
            for r in 0..7 {
                let num = (yp[r] - ym[r]) / (2.0 * eps);
                assert!((num - jac[(r, w)]).abs() < 1e-7, "weight {w} row {r}: {num} vs {}", jac[(r, w)]);
            }
        }
    }

    #[test]
    fn fast_tanh_matches_libm() {
        let mut worst: f64 = 0.0;
        for i in -400_000..=400_000 {
            let x = i as f64 * 1e-4;
            worst = worst.max((tanh(x) - x.tanh()).abs());
        }
        assert!(worst < 4e-16, "worst {worst}");
        assert_eq!(tanh(0.0), 0.0);
        assert_eq!(tanh(50.0), 1.0);
        assert_eq!(tanh(-800.0), -1.0);
        assert!(tanh(f64::NAN).is_nan());
    }

    /// The structured normal equations equal JᵀJ and Jᵀr of the explicit
    /// Jacobian, for frame counts below, at and across the block size.
    #[test]
    fn normal_equations_match_the_jacobian() {
        for (n, d, q) in [(7, 3, 4), (256, 10, 10), (700, 10, 10), (513, 2, 1), (300, 1, 5)] {
            let params = NeuralParams { hidden: q, seed: 7, ..Default::default() };
            let x = params.init(0, d);
            let f = DMatrix::from_fn(n, d, |r, c| ((r * 7 + c * 3) as f64 * 0.37).sin());
            let t = DVector::from_fn(n, |r, _| ((r * 5) as f64 * 0.11).cos());
            let mut h = DMatrix::zeros(n, q);
            let mut y = DVector::zeros(n);
            forward(&x, d, q, &f, &mut h, &mut y, &t);
            let mut jac = DMatrix::zeros(n, params.weights_per_net(d));
            jacobian(&x, d, q, &f, &h, &mut jac);
            let r = &y - &t;
            let mut ne = NormalEquations::new(d, q);
            ne.compute(&x, &f, &h, &r);
            let jtj = jac.transpose() * &jac;
            let jtr = jac.transpose() * &r;
            let scale = jtj.abs().max().max(1.0);
            assert!((&ne.jtj - &jtj).abs().max() < 1e-11 * scale, "n {n} d {d} q {q}: JᵀJ off by {}", (&ne.jtj - &jtj).abs().max());
            assert!((&ne.jtr - &jtr).abs().max() < 1e-11 * jtr.abs().max().max(1.0), "n {n} d {d} q {q}: Jᵀr");
        }
    }

    #[test]
    fn fits_a_net_it_could_represent() {
        // Targets made by a random net of the same shape: LM must drive the
        // error near zero.
        let (d, n) = (2, 400);
        let teacher = NeuralParams { hidden: 3, seed: 99, ..Default::default() };
        let xt = teacher.init(0, d);
        let f = DMatrix::from_fn(n, d, |r, c| ((r as f64 * 0.013 * (c + 1) as f64) * 7.0).sin());
        let mut h = DMatrix::zeros(n, 3);
        let mut y = DVector::zeros(n);
        forward(&xt, d, 3, &f, &mut h, &mut y, &DVector::zeros(n));
        let p = DMatrix::from_column_slice(n, 1, y.as_slice());
        let student = NeuralParams { hidden: 3, val_fraction: 0.0, epochs: 300, seed: 5, ..Default::default() };
        let model = student.fit(&f, &p, &Quiet).unwrap();
        let pred = model.predict(&f);
        let err = (pred - &p).abs().max();
        let range = p.max() - p.min();
        assert!(err < 1e-3 * range, "max error {err} of range {range}: {:?}", model.nets[0].report);
    }

    #[test]
    fn same_seed_same_nets_any_thread_count() {
        let f = DMatrix::from_fn(300, 3, |r, c| ((r * (c + 2)) as f64 * 0.05).sin());
        let p = DMatrix::from_fn(300, 3, |r, k| f[(r, 0)].powi(k as i32 + 1) + f[(r, 1)] * f[(r, 2)]);
        let params = NeuralParams { epochs: 20, ..Default::default() };
        let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        let three = rayon::ThreadPoolBuilder::new().num_threads(3).build().unwrap();
        let a = one.install(|| params.fit(&f, &p, &Quiet).unwrap());
        let b = three.install(|| params.fit(&f, &p, &Quiet).unwrap());
        assert_eq!(a, b);
        let c = NeuralParams { seed: 2, ..params.clone() }.fit(&f, &p, &Quiet).unwrap();
        assert_ne!(a, c);
    }

    #[test]
    fn rejects_too_few_frames() {
        let f = DMatrix::from_fn(50, 10, |r, c| (r + c) as f64);
        let p = DMatrix::from_fn(50, 1, |r, _| r as f64);
        assert!(matches!(NeuralParams::default().fit(&f, &p, &Quiet), Err(ModelError::Data(_))));
    }
}
