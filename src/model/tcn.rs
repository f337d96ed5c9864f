//! Beyond the paper: a sequence model. A non-causal temporal convolution
//! network (TCN) over whole utterances, from features (frames × dims) to all
//! K PCA coefficients.
//!
//! # Network
//! * Inputs standardised per dimension, targets scaled by a per-coefficient
//!   mean and one common scale, on the training utterances, exactly as for
//!   the [MLP](super::mlp) (the loss is the MSE of the scaled targets).
//! * h⁰_t = W_in x_t + b_in: a 1×1 projection to C channels
//!   (`channels`, default 32).
//! * B residual blocks (`blocks`, default 3), block b = 0..B−1 with
//!   dilation δ_b = 2^b (1, 2, 4, …):
//!   h^(b+1)_t = h^b_t + φ(V_b,−1 h^b_(t−δ_b) + V_b,0 h^b_t + V_b,+1 h^b_(t+δ_b) + c_b),
//!   a kernel-3 dilated convolution (C → C) and φ = tanh (default) or ReLU.
//!   'Same' padding: a tap that falls outside the utterance reads the
//!   nearest edge frame ([`Padding::Edge`], default) or zeros
//!   ([`Padding::Zero`]).
//! * p_t = W_out h^B_t + b_out: a 1×1 projection to K coefficients.
//!
//! # Receptive field
//! Frame t sees frames t − R..t + R with R = Σ δ_b = 2^B − 1, i.e.
//! 2R + 1 = 2^(B+1) − 1 frames: 15 frames for B = 3, ±7 frames =
//! ±116.7 ms of frame centres at 60 frames/s (the frames' 50 ms analysis
//! windows add 25 ms either side, 283 ms of audio in all). It is
//! non-causal: an estimate for frame t needs R frames (R / rate seconds)
//! of future audio. See [`TcnParams::receptive_field`].
//!
//! # Training
//! Adam ([`AdamConfig`], defaults lr 1e-3, β 0.9 / 0.999, optional AdamW
//! weight decay on weights only), Glorot-uniform weights from a
//! [`SplitMix64`] stream seeded by `seed` (input projection, blocks in
//! order, output projection), biases 0.
//!
//! Each training utterance is cut into *segments* of at most
//! `segment_frames` (default 128) *core* frames, each carried with R frames
//! of context either side (fewer at the utterance's ends). The loss of a
//! segment is taken over its core frames only, and frame t's output depends
//! only on frames t ± R, all inside the segment or past the utterance's true
//! ends (padded as in the whole utterance), so the segment losses add up to
//! exactly the whole-utterance loss: segments only bound the work and memory
//! of a step. A minibatch is `batch_segments` (default 2, so 256 frames as
//! for the MLP) segments in an order shuffled every epoch; its loss is the
//! MSE over its core frames.
//!
//! Validation: the sequences flagged in [`TcnParams::fit_split`] (the
//! training set's split, [`super::split`]: `TrainParams` cuts each
//! utterance's runs of measured frames where the split changes);
//! [`TcnParams::fit`] alone holds back the last `val_fraction` (default
//! 0.15, rounded up) of the utterances, whole. After every epoch their MSE
//! is measured; training
//! stops after `patience` (default 10) epochs without a new best or at the
//! epoch cap (default 200), keeping the best epoch's weights (epoch 0 = the
//! initial weights). With `val_fraction` 0 the last weights are kept.
//!
//! Determinism: segments are fixed work units whose gradients rayon may
//! compute on any thread and which are summed in a fixed order, so the
//! same data and seed give bit-identical weights whatever the thread count
//! (tested). [`Tcn::predict`] evaluates the same way, segment by segment.

use nalgebra::DMatrix;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::{EstimatorKind, FitData, ModelError, Pca, Progress, Shape, TrainParams, TrainSet};
use super::kit::{AdamConfig, AdamReport, Dense, EpochLoop, Standardizer, gemm, glorot, sum_chunks};
use super::neural::tanh;
use crate::rng::SplitMix64;

/// The blocks' nonlinearity φ.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Activation {
    /// tanh.
    Tanh,
    /// max(0, z).
    Relu,
}

/// What a convolution tap outside the utterance reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Padding {
    /// The nearest edge frame (first or last).
    Edge,
    /// Zeros.
    Zero,
}

/// The TCN's settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct TcnParams {
    /// Channels C.
    pub channels: usize,
    /// Residual blocks B (dilations 1, 2, 4, …, 2^(B−1)).
    pub blocks: usize,
    /// The blocks' nonlinearity.
    pub activation: Activation,
    /// The convolutions' padding.
    pub padding: Padding,
    /// Adam's settings.
    pub adam: AdamConfig,
    /// Epoch cap.
    pub epochs: usize,
    /// Fraction of the utterances (the last ones) held out for early stopping; 0 = none.
    pub val_fraction: f64,
    /// Epochs without a better validation MSE before stopping.
    pub patience: usize,
    /// Core frames per training segment.
    pub segment_frames: usize,
    /// Segments per minibatch.
    pub batch_segments: usize,
    /// Seed of the initial weights and the minibatch order.
    pub seed: u64,
}

impl Default for TcnParams {
    fn default() -> Self {
        Self {
            channels: 32,
            blocks: 3,
            activation: Activation::Tanh,
            padding: Padding::Edge,
            adam: AdamConfig::default(),
            epochs: 200,
            val_fraction: 0.15,
            patience: 10,
            segment_frames: 128,
            batch_segments: 2,
            seed: 1,
        }
    }
}

/// One residual block: dilated kernel-3 convolution C → C.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ConvBlock {
    /// Dilation δ (frames between taps).
    pub dilation: usize,
    /// C × 3C, row-major; column `tap · C + i` is input channel i of tap
    /// t − δ (tap 0), t (tap 1) or t + δ (tap 2).
    pub weights: Vec<f64>,
    /// C values.
    pub bias: Vec<f64>,
}

/// A fitted TCN.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Tcn {
    /// Feature dims.
    pub inputs: usize,
    /// PCA coefficients K.
    pub outputs: usize,
    /// Channels C.
    pub channels: usize,
    /// The blocks' nonlinearity.
    pub activation: Activation,
    /// The convolutions' padding.
    pub padding: Padding,
    /// Input standardisation (training utterances).
    pub input_scaling: Standardizer,
    /// Target scaling (per-coefficient mean, common scale).
    pub target_scaling: Standardizer,
    /// The 1×1 input projection, inputs → C.
    pub input_proj: Dense,
    /// The residual blocks in order.
    pub blocks: Vec<ConvBlock>,
    /// The 1×1 output projection, C → K.
    pub output_proj: Dense,
    /// How training went.
    pub report: AdamReport,
}

/// Shape and flat parameter layout: W_in (C × d), b_in, per block V (C × 3C)
/// and c, W_out (K × C), b_out.
#[derive(Debug, Clone)]
struct Arch {
    d: usize,
    c: usize,
    k: usize,
    dil: Vec<usize>,
    act: Activation,
    pad: Padding,
}

impl Arch {
    fn radius(&self) -> usize {
        self.dil.iter().sum()
    }
    fn block_len(&self) -> usize {
        3 * self.c * self.c + self.c
    }
    fn w_in(&self) -> usize {
        0
    }
    fn b_in(&self) -> usize {
        self.c * self.d
    }
    /// (weights, bias) offsets of block b.
    fn block(&self, b: usize) -> (usize, usize) {
        let w = self.c * self.d + self.c + b * self.block_len();
        (w, w + 3 * self.c * self.c)
    }
    fn w_out(&self) -> usize {
        self.c * self.d + self.c + self.dil.len() * self.block_len()
    }
    fn b_out(&self) -> usize {
        self.w_out() + self.k * self.c
    }
    fn n_params(&self) -> usize {
        self.b_out() + self.k
    }
    fn decay_mask(&self) -> Vec<bool> {
        let mut m = vec![false; self.n_params()];
        m[self.w_in()..self.b_in()].fill(true);
        for b in 0..self.dil.len() {
            let (w, bias) = self.block(b);
            m[w..bias].fill(true);
        }
        m[self.w_out()..self.b_out()].fill(true);
        m
    }
}

/// Frame read by `tap` (0, 1, 2 = t − δ, t, t + δ) of frame t in a sequence
/// of `len` frames; None = zero padding.
#[inline]
fn tap_source(t: usize, tap: usize, dil: usize, len: usize, pad: Padding) -> Option<usize> {
    let s = t as isize + (tap as isize - 1) * dil as isize;
    if s >= 0 && (s as usize) < len {
        Some(s as usize)
    } else {
        match pad {
            Padding::Edge => Some(s.clamp(0, len as isize - 1) as usize),
            Padding::Zero => None,
        }
    }
}

/// A window of one utterance: rows `start..start + len`, loss on rows
/// `start + core.0..start + core.1`.
#[derive(Debug, Clone, Copy)]
struct Segment {
    utt: usize,
    start: usize,
    len: usize,
    core: (usize, usize),
}

fn segments(utt: usize, frames: usize, core_len: usize, radius: usize, out: &mut Vec<Segment>) {
    let mut s = 0;
    while s < frames {
        let e = (s + core_len).min(frames);
        let ws = s.saturating_sub(radius);
        let we = (e + radius).min(frames);
        out.push(Segment { utt, start: ws, len: we - ws, core: (s - ws, e - ws) });
        s = e;
    }
}

/// Buffers for sequences of up to `rows` frames.
struct Work {
    h: Vec<Vec<f64>>,
    u: Vec<Vec<f64>>,
    a: Vec<Vec<f64>>,
    y: Vec<f64>,
    gy: Vec<f64>,
    gh: Vec<f64>,
    dz: Vec<f64>,
    du: Vec<f64>,
    grad: Vec<f64>,
    sse: f64,
}

impl Work {
    fn new(arch: &Arch, rows: usize) -> Self {
        let (c, k, nb) = (arch.c, arch.k, arch.dil.len());
        Self {
            h: (0..=nb).map(|_| vec![0.0; rows * c]).collect(),
            u: (0..nb).map(|_| vec![0.0; rows * 3 * c]).collect(),
            a: (0..nb).map(|_| vec![0.0; rows * c]).collect(),
            y: vec![0.0; rows * k],
            gy: vec![0.0; rows * k],
            gh: vec![0.0; rows * c],
            dz: vec![0.0; rows * c],
            du: vec![0.0; rows * 3 * c],
            grad: vec![0.0; arch.n_params()],
            sse: 0.0,
        }
    }
}

fn fill_rows(out: &mut [f64], bias: &[f64]) {
    for row in out.chunks_exact_mut(bias.len()) {
        row.copy_from_slice(bias);
    }
}

fn colsum_into(g: &[f64], width: usize, out: &mut [f64]) {
    for row in g.chunks_exact(width) {
        for (o, v) in out.iter_mut().zip(row) {
            *o += v;
        }
    }
}

/// Forward pass over `len` row-major frames of `x`; outputs in ws.y.
fn forward(arch: &Arch, p: &[f64], x: &[f64], len: usize, ws: &mut Work) {
    let (d, c, k) = (arch.d, arch.c, arch.k);
    let h0 = &mut ws.h[0][..len * c];
    fill_rows(h0, &p[arch.b_in()..arch.b_in() + c]);
    gemm(len, d, c, 1.0, &x[..len * d], (d, 1), &p[arch.w_in()..arch.b_in()], (1, d), 1.0, h0, (c, 1));
    for (b, &dil) in arch.dil.iter().enumerate() {
        let (before, after) = ws.h.split_at_mut(b + 1);
        let h = &before[b][..len * c];
        let u = &mut ws.u[b][..len * 3 * c];
        for t in 0..len {
            for tap in 0..3 {
                let dst = &mut u[t * 3 * c + tap * c..t * 3 * c + (tap + 1) * c];
                match tap_source(t, tap, dil, len, arch.pad) {
                    Some(s) => dst.copy_from_slice(&h[s * c..(s + 1) * c]),
                    None => dst.fill(0.0),
                }
            }
        }
        let (wo, bo) = arch.block(b);
        let a = &mut ws.a[b][..len * c];
        fill_rows(a, &p[bo..bo + c]);
        gemm(len, 3 * c, c, 1.0, u, (3 * c, 1), &p[wo..bo], (1, 3 * c), 1.0, a, (c, 1));
        match arch.act {
            Activation::Tanh => a.iter_mut().for_each(|v| *v = tanh(*v)),
            Activation::Relu => a.iter_mut().for_each(|v| *v = v.max(0.0)),
        }
        let hn = &mut after[0][..len * c];
        for ((o, hv), av) in hn.iter_mut().zip(h).zip(a.iter()) {
            *o = hv + av;
        }
    }
    let y = &mut ws.y[..len * k];
    fill_rows(y, &p[arch.b_out()..arch.b_out() + k]);
    let hb = &ws.h[arch.dil.len()][..len * c];
    gemm(len, c, k, 1.0, hb, (c, 1), &p[arch.w_out()..arch.b_out()], (1, c), 1.0, y, (k, 1));
}

/// Sum of squared errors over the core rows of a `len`-frame window, and in
/// ws.grad the gradient of `scale` × that sum.
#[allow(clippy::too_many_arguments)]
fn loss_grad(arch: &Arch, p: &[f64], x: &[f64], tgt: &[f64], len: usize, core: (usize, usize), scale: f64, ws: &mut Work) -> f64 {
    forward(arch, p, x, len, ws);
    let (d, c, k) = (arch.d, arch.c, arch.k);
    let gy = &mut ws.gy[..len * k];
    gy.fill(0.0);
    let mut sse = 0.0;
    for i in core.0 * k..core.1 * k {
        let e = ws.y[i] - tgt[i];
        sse += e * e;
        gy[i] = 2.0 * scale * e;
    }
    ws.grad.fill(0.0);
    let nb = arch.dil.len();
    // Output projection.
    let (wo, bo) = (arch.w_out(), arch.b_out());
    gemm(k, len, c, 1.0, gy, (1, k), &ws.h[nb][..len * c], (c, 1), 0.0, &mut ws.grad[wo..bo], (c, 1));
    colsum_into(gy, k, &mut ws.grad[bo..bo + k]);
    let gh = &mut ws.gh[..len * c];
    gemm(len, k, c, 1.0, gy, (k, 1), &p[wo..bo], (c, 1), 0.0, gh, (c, 1));
    // Blocks, last first. gh holds dL/dh^(b+1) on entry, dL/dh^b on exit.
    for b in (0..nb).rev() {
        let dil = arch.dil[b];
        let a = &ws.a[b][..len * c];
        let dz = &mut ws.dz[..len * c];
        match arch.act {
            Activation::Tanh => {
                for ((z, g), av) in dz.iter_mut().zip(gh.iter()).zip(a) {
                    *z = g * (1.0 - av * av);
                }
            }
            Activation::Relu => {
                for ((z, g), av) in dz.iter_mut().zip(gh.iter()).zip(a) {
                    *z = if *av > 0.0 { *g } else { 0.0 };
                }
            }
        }
        let (vw, vb) = arch.block(b);
        let u = &ws.u[b][..len * 3 * c];
        gemm(c, len, 3 * c, 1.0, dz, (1, c), u, (3 * c, 1), 0.0, &mut ws.grad[vw..vb], (3 * c, 1));
        colsum_into(dz, c, &mut ws.grad[vb..vb + c]);
        let du = &mut ws.du[..len * 3 * c];
        gemm(len, c, 3 * c, 1.0, dz, (c, 1), &p[vw..vb], (3 * c, 1), 0.0, du, (3 * c, 1));
        // Residual path: gh stays; conv path: scatter du back to its sources.
        for t in 0..len {
            for tap in 0..3 {
                if let Some(s) = tap_source(t, tap, dil, len, arch.pad) {
                    let src = &du[t * 3 * c + tap * c..t * 3 * c + (tap + 1) * c];
                    for (o, v) in gh[s * c..(s + 1) * c].iter_mut().zip(src) {
                        *o += v;
                    }
                }
            }
        }
    }
    // Input projection.
    let (wi, bi) = (arch.w_in(), arch.b_in());
    gemm(c, len, d, 1.0, gh, (1, c), &x[..len * d], (d, 1), 0.0, &mut ws.grad[wi..bi], (d, 1));
    colsum_into(gh, c, &mut ws.grad[bi..bi + c]);
    sse
}

/// Sum of squared errors over the core rows of every segment, on rayon's
/// threads, summed in segment order.
fn sse_segments(arch: &Arch, p: &[f64], xs: &[Vec<f64>], ts: &[Vec<f64>], segs: &[Segment], rows: usize) -> f64 {
    let (d, k) = (arch.d, arch.k);
    let parts: Vec<f64> = segs
        .par_iter()
        .map_init(
            || Work::new(arch, rows),
            |ws, s| {
                forward(arch, p, &xs[s.utt][s.start * d..], s.len, ws);
                let t = &ts[s.utt][s.start * k..];
                (s.core.0 * k..s.core.1 * k).map(|i| (ws.y[i] - t[i]).powi(2)).sum::<f64>()
            },
        )
        .collect();
    parts.iter().sum()
}

impl TcnParams {
    /// Checks every setting.
    pub fn check(&self) -> Result<(), ModelError> {
        let bad = |m: String| Err(ModelError::Params(m));
        if self.channels == 0 {
            return bad("TCN with 0 channels".into());
        }
        if self.blocks == 0 || self.blocks > 16 {
            return bad(format!("TCN with {} blocks: outside 1..=16", self.blocks));
        }
        self.adam.check()?;
        if self.epochs == 0 {
            return bad("0 epochs".into());
        }
        if !(0.0..0.9).contains(&self.val_fraction) {
            return bad(format!("validation fraction {} outside [0, 0.9)", self.val_fraction));
        }
        if self.patience == 0 {
            return bad("patience of 0 epochs".into());
        }
        if self.segment_frames == 0 || self.batch_segments == 0 {
            return bad("segments of 0 frames or minibatches of 0 segments".into());
        }
        Ok(())
    }

    /// Frames each output sees: 2R + 1 with R = 2^B − 1 (15 for B = 3).
    pub fn receptive_field(&self) -> usize {
        2 * ((1usize << self.blocks) - 1) + 1
    }

    fn arch(&self, d: usize, k: usize) -> Arch {
        Arch {
            d,
            c: self.channels,
            k,
            dil: (0..self.blocks).map(|b| 1usize << b).collect(),
            act: self.activation,
            pad: self.padding,
        }
    }

    fn init(&self, arch: &Arch) -> Vec<f64> {
        let mut rng = SplitMix64::new(self.seed);
        let mut p = vec![0.0; arch.n_params()];
        let (d, c, k) = (arch.d, arch.c, arch.k);
        glorot(&mut rng, d, c, &mut p[arch.w_in()..arch.b_in()]);
        for b in 0..arch.dil.len() {
            let (w, bias) = arch.block(b);
            glorot(&mut rng, 3 * c, c, &mut p[w..bias]);
        }
        glorot(&mut rng, c, k, &mut p[arch.w_out()..arch.b_out()]);
        p
    }

    /// Trains on utterances: `inputs[i]` (frames × dims) → `targets[i]`
    /// (frames × K), the same frame count within each pair; the last
    /// `val_fraction` of the utterances validate.
    pub fn fit(&self, inputs: &[DMatrix<f64>], targets: &[DMatrix<f64>]) -> Result<Tcn, ModelError> {
        let n_utt = inputs.len();
        let n_val = if self.val_fraction > 0.0 { ((n_utt as f64) * self.val_fraction).ceil() as usize } else { 0 };
        if n_utt > 0 && n_val >= n_utt {
            return Err(ModelError::Data(format!("{n_utt} utterances: validation fraction {} leaves none to train on", self.val_fraction)));
        }
        let val: Vec<bool> = (0..n_utt).map(|i| i >= n_utt - n_val.min(n_utt)).collect();
        self.fit_split(inputs, targets, &val, &super::Quiet)
    }

    /// Trains on the sequences where `val` is false, validating on the
    /// others, telling `progress` each epoch.
    pub fn fit_split(&self, inputs: &[DMatrix<f64>], targets: &[DMatrix<f64>], val: &[bool], progress: &dyn super::Progress) -> Result<Tcn, ModelError> {
        self.check()?;
        let counts = check_sequences(inputs, targets, val)?;
        let (d, k) = (inputs[0].ncols(), targets[0].ncols());
        let data = ScaledUtterances::new(inputs, targets, val);
        let arch = self.arch(d, k);
        let (mut train_segs, mut val_segs) = (Vec::new(), Vec::new());
        for (u, x) in inputs.iter().enumerate() {
            let segs = if !val[u] { &mut train_segs } else { &mut val_segs };
            segments(u, x.nrows(), self.segment_frames, arch.radius(), segs);
        }
        let (best_p, report) = self.train(&arch, &data, &train_segs, &val_segs, &counts, progress);
        Ok(self.assemble(&arch, &best_p, data.input_scaling, data.target_scaling, report))
    }

    /// Adam with early stopping on the segments: the best parameters and
    /// the report.
    fn train(&self, arch: &Arch, data: &ScaledUtterances, train_segs: &[Segment], val_segs: &[Segment], counts: &FrameCounts, progress: &dyn super::Progress) -> (Vec<f64>, AdamReport) {
        let (d, k) = (arch.d, arch.k);
        let rows = self.segment_frames + 2 * arch.radius();
        let (xs, ts) = (&data.xs, &data.ts);
        let bs = self.batch_segments.min(train_segs.len());
        let mut works: Vec<Work> = (0..bs).map(|_| Work::new(arch, rows)).collect();
        let batch_grad = |p: &[f64], batch: &[usize], grad: &mut [f64]| {
            let core_frames: usize = batch.iter().map(|&i| train_segs[i].core.1 - train_segs[i].core.0).sum();
            let scale = 1.0 / (core_frames * k) as f64;
            works[..batch.len()].par_iter_mut().zip(batch).for_each(|(ws, &i)| {
                let s = train_segs[i];
                ws.sse = loss_grad(arch, p, &xs[s.utt][s.start * d..], &ts[s.utt][s.start * k..], s.len, s.core, scale, ws);
            });
            sum_chunks(grad, works[..batch.len()].iter().map(|ws| (&ws.grad[..], ws.sse)))
        };
        let epoch_loop = EpochLoop {
            adam: &self.adam,
            seed: self.seed,
            epochs: self.epochs,
            patience: self.patience,
            train_items: train_segs.len(),
            batch: bs,
            train_values: counts.train_frames * k,
            val_values: if counts.val_utterances > 0 { counts.val_frames * k } else { 0 },
        };
        epoch_loop.run_with(
            self.init(arch),
            &arch.decay_mask(),
            batch_grad,
            |p| sse_segments(arch, p, xs, ts, train_segs, rows),
            |p| sse_segments(arch, p, xs, ts, val_segs, rows),
            |e, t, v| progress.adam_epoch("tcn", e, self.epochs, t, v),
        )
    }

    /// The fitted TCN of flat parameters `p`.
    fn assemble(&self, arch: &Arch, p: &[f64], input_scaling: Standardizer, target_scaling: Standardizer, report: AdamReport) -> Tcn {
        let (d, c, k) = (arch.d, self.channels, arch.k);
        let blocks = arch
            .dil
            .iter()
            .enumerate()
            .map(|(b, &dilation)| {
                let (w, bias) = arch.block(b);
                ConvBlock { dilation, weights: p[w..bias].to_vec(), bias: p[bias..bias + c].to_vec() }
            })
            .collect();
        Tcn {
            inputs: d,
            outputs: k,
            channels: c,
            activation: self.activation,
            padding: self.padding,
            input_scaling,
            target_scaling,
            input_proj: Dense { inputs: d, outputs: c, weights: p[arch.w_in()..arch.b_in()].to_vec(), bias: p[arch.b_in()..arch.b_in() + c].to_vec() },
            blocks,
            output_proj: Dense { inputs: c, outputs: k, weights: p[arch.w_out()..arch.b_out()].to_vec(), bias: p[arch.b_out()..arch.b_out() + k].to_vec() },
            report,
        }
    }
}

/// How much of the training data trains and validates.
struct FrameCounts {
    train_frames: usize,
    val_frames: usize,
    /// Utterances flagged for validation.
    val_utterances: usize,
}

/// Checks the utterances' shapes and values, and that at least 2 frames
/// train (and some validate when an utterance is flagged for it).
fn check_sequences(inputs: &[DMatrix<f64>], targets: &[DMatrix<f64>], val: &[bool]) -> Result<FrameCounts, ModelError> {
    let data = |m: String| Err(ModelError::Data(m));
    if inputs.len() != targets.len() || val.len() != inputs.len() {
        return data(format!("{} input utterances but {} target utterances and {} split entries", inputs.len(), targets.len(), val.len()));
    }
    if inputs.is_empty() {
        return data("no utterances to train on".into());
    }
    let (d, k) = (inputs[0].ncols(), targets[0].ncols());
    if d == 0 || k == 0 {
        return data(format!("{d} inputs and {k} outputs: both must be >= 1"));
    }
    for (i, (x, t)) in inputs.iter().zip(targets).enumerate() {
        if x.ncols() != d || t.ncols() != k {
            return data(format!("utterance {i} has {} inputs / {} outputs, the first has {d} / {k}", x.ncols(), t.ncols()));
        }
        if x.nrows() != t.nrows() {
            return data(format!("utterance {i}: {} feature frames but {} target frames", x.nrows(), t.nrows()));
        }
        if x.iter().chain(t.iter()).any(|v| !v.is_finite()) {
            return data(format!("utterance {i}: NaN or Inf in the training data"));
        }
    }
    let val_utterances = val.iter().filter(|v| **v).count();
    let train_frames: usize = inputs.iter().zip(val).filter(|(_, v)| !**v).map(|(x, _)| x.nrows()).sum();
    let val_frames: usize = inputs.iter().zip(val).filter(|(_, v)| **v).map(|(x, _)| x.nrows()).sum();
    if train_frames < 2 || (val_utterances > 0 && val_frames == 0) {
        return data(format!("{train_frames} training frames and {val_frames} validation frames"));
    }
    Ok(FrameCounts { train_frames, val_frames, val_utterances })
}

/// Every utterance scaled (row-major), with the scalings fitted on the
/// training utterances.
struct ScaledUtterances {
    input_scaling: Standardizer,
    target_scaling: Standardizer,
    xs: Vec<Vec<f64>>,
    ts: Vec<Vec<f64>>,
}

impl ScaledUtterances {
    fn new(inputs: &[DMatrix<f64>], targets: &[DMatrix<f64>], val: &[bool]) -> Self {
        let xr: Vec<&DMatrix<f64>> = inputs.iter().zip(val).filter(|(_, v)| !**v).map(|(x, _)| x).collect();
        let tr: Vec<&DMatrix<f64>> = targets.iter().zip(val).filter(|(_, v)| !**v).map(|(t, _)| t).collect();
        let input_scaling = Standardizer::fit(&xr);
        let target_scaling = Standardizer::fit_common(&tr);
        let xs = inputs.iter().map(|x| input_scaling.apply_row_major(x)).collect();
        let ts = targets.iter().map(|t| target_scaling.apply_row_major(t)).collect();
        Self { input_scaling, target_scaling, xs, ts }
    }
}

/// Core frames per segment when predicting.
const PREDICT_SEGMENT: usize = 256;

impl Tcn {
    fn arch_and_params(&self) -> (Arch, Vec<f64>) {
        let arch = Arch {
            d: self.inputs,
            c: self.channels,
            k: self.outputs,
            dil: self.blocks.iter().map(|b| b.dilation).collect(),
            act: self.activation,
            pad: self.padding,
        };
        let mut p = Vec::with_capacity(arch.n_params());
        p.extend(&self.input_proj.weights);
        p.extend(&self.input_proj.bias);
        for b in &self.blocks {
            p.extend(&b.weights);
            p.extend(&b.bias);
        }
        p.extend(&self.output_proj.weights);
        p.extend(&self.output_proj.bias);
        (arch, p)
    }

    /// Frames each output sees: 2 Σ δ_b + 1.
    pub fn receptive_field(&self) -> usize {
        2 * self.blocks.iter().map(|b| b.dilation).sum::<usize>() + 1
    }

    /// PCA coefficients (frames × K) of one utterance's features
    /// (frames × inputs).
    ///
    /// # Panics
    /// If `inputs` does not have [`Tcn::inputs`] columns.
    pub fn predict(&self, inputs: &DMatrix<f64>) -> DMatrix<f64> {
        assert_eq!(inputs.ncols(), self.inputs, "TCN takes {} inputs", self.inputs);
        let (arch, p) = self.arch_and_params();
        let frames = inputs.nrows();
        let (d, k) = (arch.d, arch.k);
        let x = self.input_scaling.apply_row_major(inputs);
        let mut segs = Vec::new();
        segments(0, frames, PREDICT_SEGMENT, arch.radius(), &mut segs);
        let rows = PREDICT_SEGMENT + 2 * arch.radius();
        let parts: Vec<Vec<f64>> = segs
            .par_iter()
            .map_init(
                || Work::new(&arch, rows),
                |ws, s| {
                    forward(&arch, &p, &x[s.start * d..], s.len, ws);
                    ws.y[s.core.0 * k..s.core.1 * k].to_vec()
                },
            )
            .collect();
        let y: Vec<f64> = parts.concat();
        self.target_scaling.invert_row_major(&y, frames)
    }

    /// Checks the layer shapes against [`Tcn::inputs`], [`Tcn::channels`]
    /// and [`Tcn::outputs`], the scalings, and that all values are finite.
    pub fn check_shapes(&self) -> Result<(), String> {
        let (d, c, k) = (self.inputs, self.channels, self.outputs);
        if d == 0 || c == 0 || k == 0 {
            return Err(format!("TCN {d} → {c} channels → {k}: all must be >= 1"));
        }
        self.input_scaling.check(d, "input")?;
        self.target_scaling.check(k, "target")?;
        // The sizes come from a file and may be absurd: checked products,
        // and dilations bounded (2^16 frames, far past any utterance).
        let dense_ok =
            |l: &Dense, i: usize, o: usize| l.inputs == i && l.outputs == o && i.checked_mul(o) == Some(l.weights.len()) && l.bias.len() == o;
        if !dense_ok(&self.input_proj, d, c) {
            return Err(format!("input projection is not {d} → {c}"));
        }
        if !dense_ok(&self.output_proj, c, k) {
            return Err(format!("output projection is not {c} → {k}"));
        }
        if self.blocks.is_empty() || self.blocks.len() > 16 {
            return Err(format!("TCN with {} blocks (1 to 16)", self.blocks.len()));
        }
        for (i, b) in self.blocks.iter().enumerate() {
            let conv = c.checked_mul(c).and_then(|cc| cc.checked_mul(3));
            if b.dilation == 0 || b.dilation > 1 << 16 || conv != Some(b.weights.len()) || b.bias.len() != c {
                return Err(format!("block {i} does not fit {c} channels (dilation {})", b.dilation));
            }
        }
        let all = self
            .input_proj
            .weights
            .iter()
            .chain(&self.input_proj.bias)
            .chain(self.blocks.iter().flat_map(|b| b.weights.iter().chain(&b.bias)))
            .chain(&self.output_proj.weights)
            .chain(&self.output_proj.bias);
        if all.into_iter().any(|v| !v.is_finite()) {
            return Err("TCN has non-finite weights".into());
        }
        Ok(())
    }
}

/// A temporal convolution network over the whole utterance.
pub struct TcnEstimator;

impl EstimatorKind for TcnEstimator {
    const NAME: &'static str = "tcn";
    const ABOUT: &'static str = "A temporal convolution network over the whole utterance";
    type Params = TcnParams;
    type Fitted = Tcn;

    /// The given settings, else the defaults seeded by the paper's nets' seed.
    fn params(params: &TrainParams) -> TcnParams {
        params.settings.tcn.clone().unwrap_or_else(|| TcnParams { seed: params.neural.seed, ..Default::default() })
    }
    fn check(params: &TrainParams) -> Result<(), ModelError> {
        Self::params(params).check()
    }
    /// On each training utterance's runs of complete frames, cut where the
    /// split changes.
    fn fit(params: &TrainParams, data: &FitData, progress: &dyn Progress) -> Result<Tcn, ModelError> {
        let (xs, ys, flags) = tcn_sequences(data.set, data.pca, &data.split.val)?;
        Self::params(params).fit_split(&xs, &ys, &flags, progress)
    }
    fn predict(fitted: &Tcn, inputs: &DMatrix<f64>, _: usize) -> Result<DMatrix<f64>, ModelError> {
        Ok(fitted.predict(inputs))
    }
    fn check_shapes(fitted: &Tcn, shape: &Shape) -> Result<(), String> {
        shape.expect("TCN", fitted.inputs, fitted.outputs, shape.dims)?;
        fitted.check_shapes()
    }
    /// Half the receptive field: the frames each side one output sees.
    fn context_frames(params: &TrainParams) -> usize {
        (Self::params(params).receptive_field() - 1) / 2
    }
}

/// The TCN's sequences: each training utterance's runs of complete
/// frames, cut where the split changes, with their validation flags.
#[allow(clippy::type_complexity)]
fn tcn_sequences(data: &TrainSet, pca: &Pca, val: &[bool]) -> Result<(Vec<DMatrix<f64>>, Vec<DMatrix<f64>>, Vec<bool>), ModelError> {
    let (mut xs, mut ys, mut flags) = (Vec::new(), Vec::new(), Vec::new());
    let mut at = 0;
    for s in &data.sequences {
        for (start, len) in complete_runs(&s.targets) {
            let mut i = 0;
            while i < len {
                let flag = val.get(at + i).copied().unwrap_or(false);
                let run = val[at + i..at + len].iter().take_while(|v| **v == flag).count().max(1);
                xs.push(s.inputs.rows(start + i, run).into_owned());
                ys.push(pca.project(&s.targets.rows(start + i, run).into_owned()));
                flags.push(flag);
                i += run;
            }
            at += len;
        }
    }
    if at != val.len() {
        return Err(ModelError::Data(format!("the TCN's sequences hold {at} complete frames, the split {}", val.len())));
    }
    if xs.is_empty() {
        return Err(ModelError::Data("the TCN needs whole training utterances (none given)".into()));
    }
    Ok((xs, ys, flags))
}


/// Runs of consecutive frames with every target measured, as (start, len).
fn complete_runs(targets: &DMatrix<f64>) -> Vec<(usize, usize)> {
    let mut runs = Vec::new();
    let mut start = None;
    for r in 0..=targets.nrows() {
        let ok = r < targets.nrows() && targets.row(r).iter().all(|v| v.is_finite());
        match (ok, start) {
            (true, None) => start = Some(r),
            (false, Some(s)) => {
                runs.push((s, r - s));
                start = None;
            }
            _ => {}
        }
    }
    runs
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `check_sequences` counts training and validation frames by the
    /// utterances' flags and refuses a validation utterance without frames.
    #[test]
    fn sequence_counts_follow_the_flags() {
        let u = |n: usize| DMatrix::from_fn(n, 2, |r, c| (r + c) as f64);
        let c = check_sequences(&[u(4), u(3), u(5)], &[u(4), u(3), u(5)], &[false, true, false]).unwrap();
        assert_eq!((c.train_frames, c.val_frames, c.val_utterances), (9, 3, 1));
        let e = check_sequences(&[u(4), u(0)], &[u(4), u(0)], &[false, true]).err().unwrap().to_string();
        assert!(e.contains("4 training frames and 0 validation frames"), "{e}");
    }
    use crate::model::LinearParams;

    fn tiny(act: Activation, pad: Padding) -> (Arch, Vec<f64>) {
        let params = TcnParams { channels: 3, blocks: 2, activation: act, padding: pad, seed: 7, ..Default::default() };
        let arch = params.arch(2, 2);
        let p = params.init(&arch);
        // Nonzero biases too.
        let p = p.iter().enumerate().map(|(i, v)| v + 0.2 * ((i as f64) * 0.61).sin()).collect();
        (arch, p)
    }

    #[test]
    fn backprop_matches_finite_differences_through_the_whole_net() {
        let len = 12;
        let x: Vec<f64> = (0..len * 2).map(|i| ((i * 7) as f64 * 0.37).sin() * 1.3).collect();
        let t: Vec<f64> = (0..len * 2).map(|i| ((i * 3) as f64 * 0.29).cos()).collect();
        for act in [Activation::Tanh, Activation::Relu] {
            for pad in [Padding::Edge, Padding::Zero] {
                let (arch, p) = tiny(act, pad);
                let core = (2, 10);
                let scale = 1.0 / 16.0;
                let mut ws = Work::new(&arch, len);
                loss_grad(&arch, &p, &x, &t, len, core, scale, &mut ws);
                let analytic = ws.grad.clone();
                assert_eq!(analytic.len(), arch.n_params());
                for i in 0..p.len() {
                    let eps = 1e-6;
                    let (mut pp, mut pm) = (p.clone(), p.clone());
                    pp[i] += eps;
                    pm[i] -= eps;
                    let fp = scale * loss_grad(&arch, &pp, &x, &t, len, core, scale, &mut ws);
                    let fm = scale * loss_grad(&arch, &pm, &x, &t, len, core, scale, &mut ws);
                    let num = (fp - fm) / (2.0 * eps);
                    assert!(
                        (num - analytic[i]).abs() < 1e-8 + 1e-6 * num.abs(),
                        "{act:?} {pad:?} param {i}: numeric {num}, backprop {}",
                        analytic[i]
                    );
                }
            }
        }
    }

    #[test]
    fn segments_give_exactly_the_whole_utterance() {
        for pad in [Padding::Edge, Padding::Zero] {
            let (arch, p) = tiny(Activation::Tanh, pad);
            let len = 41;
            let x: Vec<f64> = (0..len * 2).map(|i| ((i * 5) as f64 * 0.21).sin()).collect();
            let t: Vec<f64> = (0..len * 2).map(|i| ((i * 11) as f64 * 0.13).cos()).collect();
            let mut whole = Work::new(&arch, len);
            let sse = loss_grad(&arch, &p, &x, &t, len, (0, len), 1.0, &mut whole);
            let mut segs = Vec::new();
            segments(0, len, 5, arch.radius(), &mut segs);
            assert_eq!(segs.len(), 9);
            let mut ws = Work::new(&arch, len);
            let mut sum = 0.0;
            let mut grad = vec![0.0; arch.n_params()];
            for s in &segs {
                sum += loss_grad(&arch, &p, &x[s.start * 2..], &t[s.start * 2..], s.len, s.core, 1.0, &mut ws);
                for (g, v) in grad.iter_mut().zip(&ws.grad) {
                    *g += v;
                }
                // Core outputs equal the whole pass's.
                for r in s.core.0..s.core.1 {
                    for c in 0..2 {
                        assert_eq!(ws.y[r * 2 + c], whole.y[(s.start + r) * 2 + c], "{pad:?}");
                    }
                }
            }
            assert!((sum - sse).abs() < 1e-12 * sse);
            for (a, b) in grad.iter().zip(&whole.grad) {
                assert!((a - b).abs() < 1e-12 * (1.0 + b.abs()));
            }
        }
    }

    /// `utts` utterances of white noise x (one dim) and y_t = x_(t−3) − x_(t+2)
    /// (indices clamped at the ends).
    fn past_future(utts: usize, frames: usize, seed: u64) -> (Vec<DMatrix<f64>>, Vec<DMatrix<f64>>) {
        let mut rng = SplitMix64::new(seed);
        let mut xs = Vec::new();
        let mut ys = Vec::new();
        for _ in 0..utts {
            let x = DMatrix::from_fn(frames, 1, |_, _| rng.uniform_pm1());
            let y = DMatrix::from_fn(frames, 1, |t, _| x[(t.saturating_sub(3), 0)] - x[((t + 2).min(frames - 1), 0)]);
            xs.push(x);
            ys.push(y);
        }
        (xs, ys)
    }

    fn mse_all(pred: &[DMatrix<f64>], y: &[DMatrix<f64>]) -> f64 {
        let n: usize = y.iter().map(|m| m.len()).sum();
        pred.iter().zip(y).map(|(p, t)| (p - t).map(|v| v * v).sum()).sum::<f64>() / n as f64
    }

    #[test]
    fn learns_past_and_future_context_a_framewise_model_cannot() {
        let (xs, ys) = past_future(24, 150, 3);
        let (xt, yt) = past_future(6, 150, 4);
        let params = TcnParams { channels: 16, epochs: 60, adam: AdamConfig { learning_rate: 3e-3, ..Default::default() }, ..Default::default() };
        let tcn = params.fit(&xs, &ys).unwrap();
        tcn.check_shapes().unwrap();
        assert_eq!(tcn.receptive_field(), 15);
        let pred: Vec<DMatrix<f64>> = xt.iter().map(|x| tcn.predict(x)).collect();
        let e_tcn = mse_all(&pred, &yt);
        // A frame-wise linear map on the same frames.
        let cat = |v: &[DMatrix<f64>]| {
            let rows: usize = v.iter().map(|m| m.nrows()).sum();
            let mut out = DMatrix::zeros(rows, 1);
            let mut r = 0;
            for m in v {
                out.rows_mut(r, m.nrows()).copy_from(m);
                r += m.nrows();
            }
            out
        };
        let lin = LinearParams::default().fit(&cat(&xs), &cat(&ys)).unwrap();
        let e_lin = (lin.predict(&cat(&xt)) - cat(&yt)).map(|v| v * v).mean();
        let var = cat(&yt).variance();
        eprintln!("y_t = x_(t-3) - x_(t+2), test MSE / variance: TCN {:.4}, linear {:.4}; {:?}", e_tcn / var, e_lin / var, tcn.report);
        assert!(e_lin > 0.9 * var, "linear {e_lin} of variance {var}");
        assert!(e_tcn < 0.05 * var, "TCN {e_tcn} of variance {var}: {:?}", tcn.report);
    }

    #[test]
    fn deterministic_and_independent_of_thread_count() {
        let (xs, y1) = past_future(10, 90, 8);
        let ys: Vec<DMatrix<f64>> = y1.iter().map(|y| DMatrix::from_fn(y.nrows(), 2, |r, c| y[(r, 0)] * (c as f64 + 0.5))).collect();
        let params = TcnParams { channels: 8, epochs: 4, segment_frames: 40, batch_segments: 3, ..Default::default() };
        let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        let three = rayon::ThreadPoolBuilder::new().num_threads(3).build().unwrap();
        let a = one.install(|| params.fit(&xs, &ys).unwrap());
        let b = three.install(|| params.fit(&xs, &ys).unwrap());
        let c = params.fit(&xs, &ys).unwrap();
        assert_eq!(a, b);
        assert_eq!(a, c);
        let long = DMatrix::from_fn(700, 1, |r, _| (r as f64 * 0.1).sin());
        assert_eq!(one.install(|| a.predict(&long)), three.install(|| a.predict(&long)));
        let other = TcnParams { seed: 2, ..params.clone() }.fit(&xs, &ys).unwrap();
        assert_ne!(a.blocks, other.blocks);
        let back: Tcn = serde_json::from_str(&serde_json::to_string(&a).unwrap()).unwrap();
        assert_eq!(back, a);
    }

    /// The size the issue asks for: ~20k frames of 10-dim input. Run with
    /// `cargo test --release --lib --no-default-features tcn_timing -- --ignored --nocapture`.
    #[test]
    #[ignore]
    fn tcn_timing_20k_frames_of_10_dims() {
        use crate::features::context;
        use crate::model::mlp::MlpParams;
        // 100 utterances of 200 frames: smooth AR(1) inputs; 6 targets that
        // are nonlinear functions of inputs up to 4 frames away either side.
        let mut rng = SplitMix64::new(42);
        let (mut xs, mut ys) = (Vec::new(), Vec::new());
        for _ in 0..115 {
            let frames = 200;
            let mut x = DMatrix::zeros(frames, 10);
            for c in 0..10 {
                let mut v = 0.0;
                for t in 0..frames {
                    v = 0.8 * v + 0.6 * rng.uniform_pm1();
                    x[(t, c)] = v;
                }
            }
            let at = |t: isize, c: usize| x[(t.clamp(0, frames as isize - 1) as usize, c)];
            let y = DMatrix::from_fn(frames, 6, |t, k| {
                let t = t as isize;
                let a = at(t - 4, k) + at(t + 3, k + 1) - at(t, k + 2);
                (1.5 * a).tanh() + 0.3 * at(t + 1, k + 3) * at(t - 2, k + 4)
            });
            xs.push(x);
            ys.push(y);
        }
        let (tx, ty) = (xs.split_off(100), ys.split_off(100));
        let var: f64 = ty.iter().map(|y| y.map(|v| v * v).sum()).sum::<f64>() / (15.0 * 200.0 * 6.0);
        let start = std::time::Instant::now();
        let tcn = TcnParams::default().fit(&xs, &ys).unwrap();
        let secs = start.elapsed().as_secs_f64();
        let e: f64 = tx.iter().zip(&ty).map(|(x, y)| (tcn.predict(x) - y).map(|v| v * v).sum()).sum::<f64>() / (15.0 * 200.0 * 6.0);
        eprintln!(
            "TCN (defaults, {} threads): {} frames × 10 dims, {secs:.1} s, {} epochs ({:.0} ms/epoch), best epoch {}, held-out MSE / mean square {:.4}",
            rayon::current_num_threads(),
            xs.len() * 200,
            tcn.report.epochs,
            1e3 * secs / tcn.report.epochs as f64,
            tcn.report.best_epoch,
            e / var
        );
        // For comparison: the MLP on ±4 frames of stacked context, and on the frame alone.
        let cat = |v: &[DMatrix<f64>]| context::stack_utterances(v, 0).unwrap();
        for k in [0, 4] {
            let xin = context::stack_utterances(&xs, k).unwrap();
            let start = std::time::Instant::now();
            let mlp = MlpParams::default().fit(&xin, &cat(&ys)).unwrap();
            let secs = start.elapsed().as_secs_f64();
            let pred = mlp.predict(&context::stack_utterances(&tx, k).unwrap());
            let e = (pred - cat(&ty)).map(|v| v * v).mean();
            eprintln!(
                "MLP (defaults) on ±{k} frames ({} dims): {secs:.1} s, {} epochs, best epoch {}, held-out MSE / mean square {:.4}",
                xin.ncols(),
                mlp.report.epochs,
                mlp.report.best_epoch,
                e / var
            );
        }
    }

    #[test]
    fn rejects_bad_params_and_data() {
        assert!(TcnParams::default().check().is_ok());
        assert_eq!(TcnParams::default().receptive_field(), 15);
        assert_eq!(TcnParams { blocks: 4, ..Default::default() }.receptive_field(), 31);
        for p in [
            TcnParams { channels: 0, ..Default::default() },
            TcnParams { blocks: 0, ..Default::default() },
            TcnParams { segment_frames: 0, ..Default::default() },
            TcnParams { val_fraction: -0.1, ..Default::default() },
        ] {
            assert!(matches!(p.check(), Err(ModelError::Params(_))), "{p:?}");
        }
        let x = DMatrix::from_element(10, 2, 1.0);
        let t = DMatrix::from_element(10, 1, 1.0);
        // One utterance and a validation fraction: nothing left to train on.
        assert!(TcnParams::default().fit(std::slice::from_ref(&x), std::slice::from_ref(&t)).is_err());
        assert!(TcnParams::default().fit(&[x.clone(), x.clone()], std::slice::from_ref(&t)).is_err());
        assert!(TcnParams::default().fit(&[x.clone(), x.clone()], &[t.clone(), DMatrix::zeros(9, 1)]).is_err());
        let p = TcnParams { val_fraction: 0.0, epochs: 2, ..Default::default() };
        let m = p.fit(std::slice::from_ref(&x), std::slice::from_ref(&t)).unwrap();
        assert_eq!(m.report.val_mse, None);
        let mut broken = m.clone();
        broken.blocks[0].bias.push(0.0);
        assert!(broken.check_shapes().is_err());
    }
}
