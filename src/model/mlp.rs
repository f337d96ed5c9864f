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
//! [`AdamConfig`], the Adam/early-stopping epoch loop, the GEMM wrapper)
//! live in [`super::kit`].

use nalgebra::DMatrix;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::estimator::stack;
use super::{EstimatorKind, FitData, ModelError, Pca, Progress, Shape, TrainParams, TrainSet};
use super::kit::{AdamConfig, AdamReport, CHUNK, Dense, EpochLoop, Standardizer, gemm, glorot, sum_chunks};
use super::neural::tanh;
use crate::rng::SplitMix64;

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
        check_data(inputs, targets, val)?;
        let (d, k) = (inputs.ncols(), targets.ncols());
        let data = ScaledFrames::new(inputs, targets, val);
        let arch = self.arch(d, k);
        let (best_p, report) = self.train(&arch, &data, progress);
        Ok(Mlp {
            inputs: d,
            outputs: k,
            input_scaling: data.input_scaling,
            target_scaling: data.target_scaling,
            layers: arch.layers(&best_p),
            report,
        })
    }

    /// Adam with early stopping on the scaled frames: the best parameters
    /// and the report.
    fn train(&self, arch: &Arch, data: &ScaledFrames, progress: &dyn super::Progress) -> (Vec<f64>, AdamReport) {
        let (d, k) = (arch.sizes[0], arch.sizes[arch.n_layers()]);
        let (n_train, n_val) = (data.n_train, data.n_val);
        let (x_train, x_val, t_train, t_val) = (&data.x_train[..], &data.x_val[..], &data.t_train[..], &data.t_val[..]);
        let bs = self.batch_size.min(n_train);
        let mut works: Vec<Work> = (0..bs.div_ceil(CHUNK)).map(|_| Work::new(arch, CHUNK)).collect();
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
            let (xb, tb) = (&xb, &tb);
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
        epoch_loop.run_with(
            self.init(arch),
            &arch.decay_mask(),
            batch_grad,
            |p| sse_all(arch, p, x_train, t_train, n_train),
            |p| sse_all(arch, p, x_val, t_val, n_val),
            |e, t, v| progress.adam_epoch("mlp", e, self.epochs, t, v),
        )
    }
}

/// Checks the training data's shapes and values and that at least 2
/// frames train.
fn check_data(inputs: &DMatrix<f64>, targets: &DMatrix<f64>, val: &[bool]) -> Result<(), ModelError> {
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
    Ok(())
}

/// The training and validation frames, scaled (row-major), with the
/// scalings fitted on the training frames.
struct ScaledFrames {
    input_scaling: Standardizer,
    target_scaling: Standardizer,
    x_train: Vec<f64>,
    x_val: Vec<f64>,
    t_train: Vec<f64>,
    t_val: Vec<f64>,
    n_train: usize,
    n_val: usize,
}

impl ScaledFrames {
    fn new(inputs: &DMatrix<f64>, targets: &DMatrix<f64>, val: &[bool]) -> Self {
        use super::split::select_rows;
        let (in_train, in_val) = (select_rows(inputs, val, false), select_rows(inputs, val, true));
        let (out_train, out_val) = (select_rows(targets, val, false), select_rows(targets, val, true));
        let input_scaling = Standardizer::fit(&[&in_train]);
        let target_scaling = Standardizer::fit_common(&[&out_train]);
        Self {
            x_train: input_scaling.apply_row_major(&in_train),
            x_val: input_scaling.apply_row_major(&in_val),
            t_train: target_scaling.apply_row_major(&out_train),
            t_val: target_scaling.apply_row_major(&out_val),
            n_train: in_train.nrows(),
            n_val: in_val.nrows(),
            input_scaling,
            target_scaling,
        }
    }
}

impl Arch {
    /// The layers of flat parameters `p`.
    fn layers(&self, p: &[f64]) -> Vec<Dense> {
        (0..self.n_layers())
            .map(|l| {
                let (din, dout) = (self.sizes[l], self.sizes[l + 1]);
                let (wo, bo) = self.offsets(l);
                Dense { inputs: din, outputs: dout, weights: p[wo..wo + din * dout].to_vec(), bias: p[bo..bo + dout].to_vec() }
            })
            .collect()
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

/// An MLP on ±k frames, trained by Adam.
pub struct MlpEstimator;

impl EstimatorKind for MlpEstimator {
    const NAME: &'static str = "mlp";
    const ABOUT: &'static str = "An MLP (2 × 64 tanh units by default) on ±k frames, trained by Adam";
    const USES_CONTEXT: bool = true;
    type Params = MlpParams;
    type Fitted = Mlp;

    /// The given settings, else the defaults seeded by the paper's nets' seed.
    fn params(params: &TrainParams) -> MlpParams {
        params.settings.mlp.clone().unwrap_or_else(|| MlpParams { seed: params.neural.seed, ..Default::default() })
    }
    fn check(params: &TrainParams) -> Result<(), ModelError> {
        Self::params(params).check()
    }
    /// On the complete frames of each training utterance stacked with
    /// ±`context` frames.
    fn fit(params: &TrainParams, data: &FitData, progress: &dyn Progress) -> Result<Mlp, ModelError> {
        let (x, y) = context_rows(params.context, data.set, data.pca)?;
        Self::params(params).fit_split(&x, &y, &data.split.val, progress)
    }
    fn predict(fitted: &Mlp, inputs: &DMatrix<f64>, context_k: usize) -> Result<DMatrix<f64>, ModelError> {
        Ok(fitted.predict(&stack(inputs, context_k)?))
    }
    fn check_shapes(fitted: &Mlp, shape: &Shape) -> Result<(), String> {
        shape.expect("MLP", fitted.inputs, fitted.outputs, shape.stacked_dims())?;
        fitted.check_shapes()
    }
}

/// The complete frames of every training utterance, each stacked with
/// its ±context frames, and their PCA coefficients.
pub(crate) fn context_rows(context: usize, data: &TrainSet, pca: &Pca) -> Result<(DMatrix<f64>, DMatrix<f64>), ModelError> {
    if data.sequences.is_empty() {
        return Err(ModelError::Data("the context estimators need whole training utterances (none given)".into()));
    }
    let d = data.inputs.ncols() * (2 * context + 1);
    let (mut rows_in, mut rows_out) = (Vec::new(), Vec::new());
    for s in &data.sequences {
        let stacked = crate::features::context::stack(&s.inputs, context)
            .map_err(|e| ModelError::Data(format!("training utterance {}: {e}", s.id)))?;
        for r in 0..s.targets.nrows() {
            let t = s.targets.row(r);
            if t.iter().all(|v| v.is_finite()) {
                rows_in.extend(stacked.row(r).iter().copied());
                rows_out.extend(t.iter().copied());
            }
        }
    }
    let n = rows_out.len() / data.meta.columns.len().max(1);
    let x = DMatrix::from_row_slice(n, d, &rows_in);
    let y = pca.project(&DMatrix::from_row_slice(n, data.meta.columns.len(), &rows_out));
    Ok((x, y))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::LinearParams;
    use crate::model::kit::AdamStop;

    /// The named steps of `fit_split`: the layers cut from the flat
    /// parameters are the ones `predict` flattens back, and the scaled
    /// frames count the split's frames.
    #[test]
    fn layers_round_trip_and_scaled_frames_follow_the_split() {
        let arch = MlpParams { layers: 2, width: 3, ..Default::default() }.arch(2, 4);
        let flat: Vec<f64> = (0..arch.n_params()).map(|i| i as f64).collect();
        let unit = Standardizer { mean: vec![0.0; 2], scale: vec![1.0; 2] };
        let report = AdamReport { epochs: 0, best_epoch: 0, stop: AdamStop::EpochCap, train_mse: 0.0, val_mse: None };
        let m = Mlp { inputs: 2, outputs: 4, input_scaling: unit.clone(), target_scaling: unit, layers: arch.layers(&flat), report };
        assert_eq!(m.layers.iter().map(|l| (l.inputs, l.outputs)).collect::<Vec<_>>(), [(2, 3), (3, 3), (3, 4)]);
        assert_eq!(m.arch_and_params().1, flat);
        let x = DMatrix::from_fn(5, 2, |r, c| (r * 2 + c) as f64);
        let val = [false, true, false, false, true];
        let data = ScaledFrames::new(&x, &x, &val);
        assert_eq!((data.n_train, data.n_val, data.x_train.len(), data.t_val.len()), (3, 2, 6, 4));
        assert!(check_data(&x, &x, &[true; 5]).unwrap_err().to_string().contains("0 training frames"));
    }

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
