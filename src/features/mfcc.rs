//! Mel-frequency cepstral coefficients (MFCCs) of the same frames the LSPs
//! use, and HTK regression deltas.
//!
//! # Definition (exact; `tests/reference/mfcc_reference.py` is compared with it)
//! 1. **Frame.** The Hamming-windowed frame of L = round(frame_secs · fs)
//!    samples centred at t, formed by [`super::windowed_frame`] — the frame
//!    [`super::FeatureExtractor::frame_at`] analyses (same start sample, zero
//!    padding, window and pre-emphasis of the whole signal; see the
//!    [framing convention](super)).
//! 2. **Spectrum.** The frame zero-padded at its end to N = the next power of
//!    two ≥ L (512 for L = 402), real FFT (`realfft`), power spectrum
//!    P_k = |X_k|² for k = 0..=N/2, no normalisation (X_k = Σ_n x_n
//!    e^(−2πi kn/N)). Bin k is at ν_k = k · fs / N Hz.
//! 3. **Mel filterbank.** HTK's mel scale m(f) = 2595 log10(1 + f / 700),
//!    inverse f(m) = 700 (10^(m / 2595) − 1). With M = `n_filters`
//!    (default 24), the M + 2 edge frequencies are
//!    f_i = f(m(low) + i (m(high) − m(low)) / (M + 1)), i = 0..=M+1, with
//!    low = `low_hz` (default 0) and high = `high_hz` (default fs / 2).
//!    Filter j = 0..M−1 is the triangle on (f_j, f_(j+2)) with apex 1 at
//!    f_(j+1), linear in Hz:
//!    w_j(ν) = max(0, min((ν − f_j) / (f_(j+1) − f_j), (f_(j+2) − ν) / (f_(j+2) − f_(j+1)))),
//!    not area-normalised (librosa's `mel(htk=True, norm=None)`). Between
//!    the first and the last apex the filters sum to 1.
//! 4. **Log energies.** E_j = Σ_k w_j(ν_k) P_k, then l_j = ln(max(E_j,
//!    [`MEL_ENERGY_FLOOR`])) (natural log; the floor is 1e-10, so digital
//!    silence gives l_j = ln 1e-10 ≈ −23.03 in every filter).
//! 5. **Cepstrum.** Orthonormal DCT-II of l:
//!    c_n = s_n Σ_(j=0..M−1) l_j cos(π n (2j + 1) / (2M)), s_0 = √(1/M),
//!    s_n = √(2/M) (scipy's `dct(type=2, norm="ortho")`), keeping
//!    n = 0..`n_coeffs`−1 (default 13: C0..C12). No liftering.
//!
//! Per-frame work ([`MfccExtractor::frame_at`], [`MfccExtractor::mfcc_of_frame`])
//! writes into caller-provided buffers and allocates nothing.
//!
//! # Deltas
//! [`deltas`]: HTK's regression formula
//! d_t = Σ_(θ=1..N) θ (c_(t+θ) − c_(t−θ)) / (2 Σ_(θ=1..N) θ²), window N
//! (HTK's `DELTAWINDOW`, default [`DEFAULT_DELTA_WINDOW`] = 2), with the
//! first and last frames replicated past the ends.

use std::sync::Arc;

use nalgebra::DMatrix;
use realfft::num_complex::Complex;
use realfft::{RealFftPlanner, RealToComplex};
use serde::{Deserialize, Serialize};

use super::{FeatureConfig, FeatureError, Features, FrameTimes, check_times, hamming, pre_emphasise, windowed_frame};
use crate::audio::{self, Signal};

/// Floor applied to each mel filter energy before the log.
pub const MEL_ENERGY_FLOOR: f64 = 1e-10;

/// Default regression window N of [`deltas`] (HTK's `DELTAWINDOW`).
pub const DEFAULT_DELTA_WINDOW: usize = 2;

/// HTK's mel scale: m = 2595 log10(1 + f / 700).
pub fn hz_to_mel(hz: f64) -> f64 {
    2595.0 * (1.0 + hz / 700.0).log10()
}

/// Inverse of [`hz_to_mel`]: f = 700 (10^(m / 2595) − 1).
pub fn mel_to_hz(mel: f64) -> f64 {
    700.0 * (10f64.powf(mel / 2595.0) - 1.0)
}

/// FFT length for a frame of `frame_len` samples: the next power of two ≥ it.
pub fn fft_len(frame_len: usize) -> usize {
    frame_len.max(1).next_power_of_two()
}

/// MFCC settings (the analysis rate, frame length and pre-emphasis come
/// from the [`FeatureConfig`] the frames are shared with).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MfccConfig {
    /// MFCC: number M of triangular mel filters.
    pub n_filters: usize,
    /// MFCC: cepstral coefficients kept, C0..C(n−1); at most M.
    pub n_coeffs: usize,
    /// MFCC: lower edge of the first mel filter (Hz).
    pub low_hz: f64,
    /// MFCC: upper edge of the last mel filter (Hz); default fs / 2.
    pub high_hz: Option<f64>,
}

impl Default for MfccConfig {
    fn default() -> Self {
        Self { n_filters: 24, n_coeffs: 13, low_hz: 0.0, high_hz: None }
    }
}

impl MfccConfig {
    /// True for the default settings (left out of model files).
    pub fn is_default(&self) -> bool {
        *self == MfccConfig::default()
    }

    /// The upper edge in Hz at sample rate `fs`.
    pub fn high_hz_at(&self, fs: f64) -> f64 {
        self.high_hz.unwrap_or(fs / 2.0)
    }

    /// Checks the settings for sample rate `fs` (Hz).
    pub fn validate(&self, fs: f64) -> Result<(), FeatureError> {
        let bad = |m: String| Err(FeatureError::Config(m));
        if self.n_filters == 0 {
            return bad("MFCC needs at least one mel filter".into());
        }
        if !(1..=self.n_filters).contains(&self.n_coeffs) {
            return bad(format!("{} cepstral coefficients outside 1..={} (the filter count)", self.n_coeffs, self.n_filters));
        }
        let high = self.high_hz_at(fs);
        if !(self.low_hz.is_finite() && high.is_finite() && self.low_hz >= 0.0 && self.low_hz < high && high <= fs / 2.0) {
            return bad(format!("mel filterbank range {} – {high} Hz must satisfy 0 <= low < high <= {}", self.low_hz, fs / 2.0));
        }
        Ok(())
    }

    /// Column names c0..c(n_coeffs−1).
    pub fn names(&self) -> Vec<String> {
        (0..self.n_coeffs).map(|n| format!("c{n}")).collect()
    }
}

/// The triangular mel filters on the bins 0..=N/2 of an N-point FFT.
#[derive(Debug, Clone, PartialEq)]
pub struct MelFilterbank {
    n_fft: usize,
    sample_rate_hz: f64,
    edges_hz: Vec<f64>,
    /// n_filters × n_bins, row-major.
    weights: Vec<f64>,
    /// Per filter, the half-open bin range holding its nonzero weights.
    support: Vec<(usize, usize)>,
}

impl MelFilterbank {
    /// The filters of `config` for an `n_fft`-point FFT at `sample_rate_hz`.
    /// A filter that catches no bin (too many filters for the FFT's
    /// resolution) is an error.
    pub fn new(config: &MfccConfig, sample_rate_hz: f64, n_fft: usize) -> Result<Self, FeatureError> {
        config.validate(sample_rate_hz)?;
        if n_fft < 2 {
            return Err(FeatureError::Config(format!("FFT length {n_fft} is too short")));
        }
        let m = config.n_filters;
        let (lo, hi) = (hz_to_mel(config.low_hz), hz_to_mel(config.high_hz_at(sample_rate_hz)));
        let edges_hz: Vec<f64> = (0..m + 2).map(|i| mel_to_hz(lo + i as f64 * (hi - lo) / (m + 1) as f64)).collect();
        let n_bins = n_fft / 2 + 1;
        let mut weights = vec![0.0; m * n_bins];
        let mut support = Vec::with_capacity(m);
        for j in 0..m {
            let (a, b, c) = (edges_hz[j], edges_hz[j + 1], edges_hz[j + 2]);
            let row = &mut weights[j * n_bins..(j + 1) * n_bins];
            for (k, w) in row.iter_mut().enumerate() {
                let nu = k as f64 * sample_rate_hz / n_fft as f64;
                *w = ((nu - a) / (b - a)).min((c - nu) / (c - b)).max(0.0);
            }
            let first = row.iter().position(|&w| w > 0.0);
            let last = row.iter().rposition(|&w| w > 0.0);
            match (first, last) {
                (Some(f), Some(l)) => support.push((f, l + 1)),
                _ => {
                    return Err(FeatureError::Config(format!(
                        "mel filter {j} ({a:.1}–{c:.1} Hz) catches no bin of a {n_fft}-point FFT at {sample_rate_hz} Hz: \
                         use fewer filters"
                    )));
                }
            }
        }
        Ok(Self { n_fft, sample_rate_hz, edges_hz, weights, support })
    }

    /// Number of filters M.
    pub fn n_filters(&self) -> usize {
        self.support.len()
    }

    /// Number of spectrum bins, N/2 + 1.
    pub fn n_bins(&self) -> usize {
        self.n_fft / 2 + 1
    }

    /// FFT length N.
    pub fn n_fft(&self) -> usize {
        self.n_fft
    }

    /// Frequency (Hz) of bin k: k · fs / N.
    pub fn bin_hz(&self, k: usize) -> f64 {
        k as f64 * self.sample_rate_hz / self.n_fft as f64
    }

    /// The M + 2 edge frequencies f_0..f_(M+1) (Hz).
    pub fn edges_hz(&self) -> &[f64] {
        &self.edges_hz
    }

    /// Apex frequency f_(j+1) of filter j (Hz).
    pub fn center_hz(&self, j: usize) -> f64 {
        self.edges_hz[j + 1]
    }

    /// The weights of filter j over all N/2 + 1 bins.
    pub fn weights(&self, j: usize) -> &[f64] {
        let n = self.n_bins();
        &self.weights[j * n..(j + 1) * n]
    }

    /// Filter energies E_j = Σ_k w_j(ν_k) `power[k]` into `out[0..M]`.
    ///
    /// # Panics
    /// If `power` is not N/2 + 1 long or `out` is shorter than M.
    pub fn apply(&self, power: &[f64], out: &mut [f64]) {
        assert_eq!(power.len(), self.n_bins(), "power spectrum length");
        for (j, (o, &(f, l))) in out.iter_mut().zip(&self.support).enumerate() {
            let w = &self.weights(j)[f..l];
            *o = w.iter().zip(&power[f..l]).map(|(w, p)| w * p).sum();
        }
    }
}

/// The orthonormal DCT-II of `inputs` values, first `outputs` coefficients.
#[derive(Debug, Clone, PartialEq)]
pub struct Dct2 {
    inputs: usize,
    /// outputs × inputs, row-major, scale included.
    basis: Vec<f64>,
}

impl Dct2 {
    /// c_n = s_n Σ_j x_j cos(π n (2j + 1) / (2 inputs)), n < `outputs`,
    /// s_0 = √(1/inputs), s_n = √(2/inputs).
    ///
    /// # Panics
    /// If `inputs` is 0 or `outputs` > `inputs`.
    pub fn new(inputs: usize, outputs: usize) -> Self {
        assert!(inputs > 0 && outputs <= inputs, "DCT of {inputs} values to {outputs} coefficients");
        let m = inputs as f64;
        let mut basis = Vec::with_capacity(outputs * inputs);
        for n in 0..outputs {
            let s = if n == 0 { (1.0 / m).sqrt() } else { (2.0 / m).sqrt() };
            for j in 0..inputs {
                basis.push(s * (std::f64::consts::PI * n as f64 * (2 * j + 1) as f64 / (2.0 * m)).cos());
            }
        }
        Self { inputs, basis }
    }

    /// Number of coefficients it produces.
    pub fn outputs(&self) -> usize {
        self.basis.len() / self.inputs
    }

    /// Transforms `x` (`inputs` long) into `out[0..outputs]`.
    ///
    /// # Panics
    /// If `x` has the wrong length or `out` is too short.
    pub fn apply(&self, x: &[f64], out: &mut [f64]) {
        assert_eq!(x.len(), self.inputs, "DCT input length");
        for (o, row) in out[..self.outputs()].iter_mut().zip(self.basis.chunks_exact(self.inputs)) {
            *o = row.iter().zip(x).map(|(b, v)| b * v).sum();
        }
    }
}

/// Frame-by-frame MFCC analysis of a signal at the analysis rate. Holds its
/// buffers: the per-frame path allocates nothing.
pub struct MfccExtractor {
    front: FeatureConfig,
    config: MfccConfig,
    window: Vec<f64>,
    frame: Vec<f64>,
    fft: Arc<dyn RealToComplex<f64>>,
    fft_in: Vec<f64>,
    spectrum: Vec<Complex<f64>>,
    scratch: Vec<Complex<f64>>,
    power: Vec<f64>,
    log_energies: Vec<f64>,
    bank: MelFilterbank,
    dct: Dct2,
}

impl MfccExtractor {
    /// An extractor for frames of `front` (analysis rate, frame length and
    /// pre-emphasis; its LPC settings are not used) with the filterbank and
    /// cepstrum of `config`.
    pub fn new(front: &FeatureConfig, config: &MfccConfig) -> Result<Self, FeatureError> {
        front.validate()?;
        let fs = front.analysis_rate_hz as f64;
        let len = front.frame_len();
        let n_fft = fft_len(len);
        let bank = MelFilterbank::new(config, fs, n_fft)?;
        let fft = RealFftPlanner::<f64>::new().plan_fft_forward(n_fft);
        Ok(Self {
            window: hamming(len),
            frame: vec![0.0; len],
            fft_in: fft.make_input_vec(),
            spectrum: fft.make_output_vec(),
            scratch: fft.make_scratch_vec(),
            power: vec![0.0; n_fft / 2 + 1],
            log_energies: vec![0.0; config.n_filters],
            dct: Dct2::new(config.n_filters, config.n_coeffs),
            fft,
            bank,
            front: front.clone(),
            config: config.clone(),
        })
    }

    /// The frame settings.
    pub fn front(&self) -> &FeatureConfig {
        &self.front
    }

    /// The MFCC settings.
    pub fn config(&self) -> &MfccConfig {
        &self.config
    }

    /// The filterbank in use.
    pub fn filterbank(&self) -> &MelFilterbank {
        &self.bank
    }

    /// Number of output coefficients (`n_coeffs`).
    pub fn dims(&self) -> usize {
        self.config.n_coeffs
    }

    /// Log filter energies l_0..l_(M−1) of the last analysed frame.
    pub fn log_energies(&self) -> &[f64] {
        &self.log_energies
    }

    /// Power spectrum P_0..P_(N/2) of the last analysed frame.
    pub fn power_spectrum(&self) -> &[f64] {
        &self.power
    }

    /// MFCCs of an already windowed frame (L samples) into `out[0..n_coeffs]`.
    /// Returns false when some filter energy was below [`MEL_ENERGY_FLOOR`]
    /// (and was floored).
    ///
    /// # Panics
    /// If `frame` is not L long or `out` is shorter than `n_coeffs`.
    pub fn mfcc_of_frame(&mut self, frame: &[f64], out: &mut [f64]) -> bool {
        assert_eq!(frame.len(), self.window.len(), "frame length");
        let len = frame.len();
        self.fft_in[..len].copy_from_slice(frame);
        self.fft_in[len..].fill(0.0);
        self.fft
            .process_with_scratch(&mut self.fft_in, &mut self.spectrum, &mut self.scratch)
            .expect("buffers made by the plan");
        for (p, x) in self.power.iter_mut().zip(&self.spectrum) {
            *p = x.re * x.re + x.im * x.im;
        }
        self.bank.apply(&self.power, &mut self.log_energies);
        let mut floored = false;
        for l in &mut self.log_energies {
            if l.is_nan() || *l < MEL_ENERGY_FLOOR {
                floored = true;
                *l = MEL_ENERGY_FLOOR;
            }
            *l = l.ln();
        }
        self.dct.apply(&self.log_energies, out);
        !floored
    }

    /// MFCCs of the frame centred at `time_s` of `signal` (at the analysis
    /// rate, already pre-emphasised) into `out[0..n_coeffs]`. Returns false
    /// when a filter energy was floored.
    pub fn frame_at(&mut self, signal: &[f32], time_s: f64, out: &mut [f64]) -> bool {
        let fs = self.front.analysis_rate_hz as f64;
        let mut frame = std::mem::take(&mut self.frame);
        windowed_frame(signal, time_s, fs, &self.window, &mut frame);
        let ok = self.mfcc_of_frame(&frame, out);
        self.frame = frame;
        ok
    }

    /// MFCCs of `signal` (at the analysis rate, pre-emphasis not yet
    /// applied) at the given frame centres; `degenerate_frames` counts the
    /// frames where a filter energy was floored.
    pub fn extract(&mut self, signal: &Signal, times_s: &[f64]) -> Result<Features, FeatureError> {
        if signal.sample_rate_hz != self.front.analysis_rate_hz {
            return Err(FeatureError::Config(format!(
                "signal at {} Hz given to an MFCC extractor for {} Hz",
                signal.sample_rate_hz, self.front.analysis_rate_hz
            )));
        }
        check_times(times_s)?;
        let emphasised;
        let samples: &[f32] = if self.front.pre_emphasis > 0.0 {
            emphasised = pre_emphasise(&signal.samples, self.front.pre_emphasis);
            &emphasised
        } else {
            &signal.samples
        };
        let dims = self.dims();
        let mut data = vec![0.0; times_s.len() * dims];
        let mut degenerate = 0;
        for (t, out) in times_s.iter().zip(data.chunks_exact_mut(dims)) {
            if !self.frame_at(samples, *t, out) {
                degenerate += 1;
            }
        }
        Ok(Features { times_s: times_s.to_vec(), names: self.config.names(), data, degenerate_frames: degenerate })
    }
}

/// Audio at any rate → resampled to `front`'s analysis rate → MFCCs at the
/// frame times (the MFCC counterpart of [`super::features_of`]).
pub fn mfcc_of(signal: &Signal, front: &FeatureConfig, config: &MfccConfig, times: &FrameTimes) -> Result<Features, FeatureError> {
    let mut ex = MfccExtractor::new(front, config)?;
    let times_s = match times {
        FrameTimes::Fixed => front.fixed_times(signal.duration_secs()),
        FrameTimes::Given(t) => t.clone(),
    };
    let resampled = audio::resample(signal, front.analysis_rate_hz)?;
    ex.extract(&resampled, &times_s)
}

/// The features as a frames × dims matrix.
pub fn features_matrix(f: &Features) -> DMatrix<f64> {
    DMatrix::from_row_slice(f.frames(), f.dims(), &f.data)
}

/// HTK regression deltas of `x` (frames × dims) with window `n`:
/// d_t = Σ_(θ=1..n) θ (x_(t+θ) − x_(t−θ)) / (2 Σ θ²), frame indices clamped
/// to 0..frames−1 (edge frames replicated). Same shape as `x`; deltas of
/// deltas give accelerations.
///
/// # Panics
/// If `n` is 0.
pub fn deltas(x: &DMatrix<f64>, n: usize) -> DMatrix<f64> {
    assert!(n > 0, "delta window must be at least 1");
    let (frames, dims) = x.shape();
    let denom = 2.0 * (1..=n).map(|t| (t * t) as f64).sum::<f64>();
    let last = frames.saturating_sub(1);
    DMatrix::from_fn(frames, dims, |t, c| {
        let mut acc = 0.0;
        for theta in 1..=n {
            let ahead = (t + theta).min(last);
            let behind = t.saturating_sub(theta);
            acc += theta as f64 * (x[(ahead, c)] - x[(behind, c)]);
        }
        acc / denom
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::FeatureExtractor;
    use crate::features::lpc;
    use crate::features::lsp::LspSolver;

    const FS: f64 = 8040.0;

    #[test]
    fn mel_scale_known_values() {
        assert_eq!(hz_to_mel(0.0), 0.0);
        // m(700) = 2595 log10 2.
        assert!((hz_to_mel(700.0) - 2595.0 * 2f64.log10()).abs() < 1e-12);
        assert!((hz_to_mel(700.0) - 781.172_838_748).abs() < 1e-8);
        // The HTK scale puts 1000 Hz at about 1000 mel.
        assert!((hz_to_mel(1000.0) - 999.985_537_140).abs() < 1e-8);
        for f in [0.0, 55.5, 700.0, 1000.0, 4020.0, 22050.0] {
            assert!((mel_to_hz(hz_to_mel(f)) - f).abs() < 1e-9 * (1.0 + f));
        }
        assert_eq!(fft_len(402), 512);
        assert_eq!(fft_len(512), 512);
        assert_eq!(fft_len(513), 1024);
    }

    #[test]
    fn filters_peak_at_their_centres_and_sum_to_one() {
        let bank = MelFilterbank::new(&MfccConfig::default(), FS, 512).unwrap();
        assert_eq!(bank.n_filters(), 24);
        assert_eq!(bank.n_bins(), 257);
        let e = bank.edges_hz();
        assert_eq!(e.len(), 26);
        assert_eq!(e[0], 0.0);
        assert!((e[25] - FS / 2.0).abs() < 1e-9);
        // Equal spacing in mel.
        let step = hz_to_mel(FS / 2.0) / 25.0;
        for (i, f) in e.iter().enumerate() {
            assert!((hz_to_mel(*f) - i as f64 * step).abs() < 1e-9);
        }
        for j in 0..24 {
            let w = bank.weights(j);
            let c = bank.center_hz(j) * 512.0 / FS; // apex in bins
            let peak = (0..w.len()).max_by(|&a, &b| w[a].total_cmp(&w[b])).unwrap();
            assert!(peak == c.floor() as usize || peak == c.ceil() as usize, "filter {j}: peak bin {peak}, apex at bin {c}");
            assert!(w.iter().all(|&v| (0.0..=1.0).contains(&v)));
            // Zero outside (f_j, f_(j+2)).
            for (k, &v) in w.iter().enumerate() {
                let nu = bank.bin_hz(k);
                if nu <= e[j] || nu >= e[j + 2] {
                    assert_eq!(v, 0.0, "filter {j} bin {k}");
                } else {
                    assert!(v > 0.0);
                }
            }
        }
        // Between the first and last apex the triangles are a partition of unity.
        for k in 0..257 {
            let nu = bank.bin_hz(k);
            if nu >= e[1] && nu <= e[24] {
                let s: f64 = (0..24).map(|j| bank.weights(j)[k]).sum();
                assert!((s - 1.0).abs() < 1e-12, "bin {k}: {s}");
            }
        }
    }

    #[test]
    fn too_many_filters_for_the_fft_is_an_error() {
        let c = MfccConfig { n_filters: 200, n_coeffs: 13, ..Default::default() };
        assert!(MelFilterbank::new(&c, FS, 512).is_err());
        assert!(MfccConfig { n_coeffs: 25, ..Default::default() }.validate(FS).is_err());
        assert!(MfccConfig { n_coeffs: 0, ..Default::default() }.validate(FS).is_err());
        assert!(MfccConfig { high_hz: Some(5000.0), ..Default::default() }.validate(FS).is_err());
        assert!(MfccConfig { low_hz: 300.0, high_hz: Some(200.0), ..Default::default() }.validate(FS).is_err());
        assert!(MfccConfig { low_hz: 300.0, high_hz: Some(3400.0), ..Default::default() }.validate(FS).is_ok());
    }

    #[test]
    fn dct_of_a_constant_is_c0_only_and_orthonormal() {
        let d = Dct2::new(24, 24);
        let x = vec![2.5; 24];
        let mut out = vec![0.0; 24];
        d.apply(&x, &mut out);
        assert!((out[0] - 2.5 * 24f64.sqrt()).abs() < 1e-12);
        assert!(out[1..].iter().all(|v| v.abs() < 1e-12), "{out:?}");
        // Orthonormal: rows are unit and mutually orthogonal, so ‖c‖ = ‖x‖.
        let y: Vec<f64> = (0..24).map(|j| ((j * 7) as f64 * 0.37).sin()).collect();
        d.apply(&y, &mut out);
        let (ny, nc): (f64, f64) = (y.iter().map(|v| v * v).sum(), out.iter().map(|v| v * v).sum());
        assert!((ny - nc).abs() < 1e-12);
        // A cosine of the DCT's own basis lands in one coefficient.
        let z: Vec<f64> = (0..24).map(|j| (std::f64::consts::PI * 3.0 * (2 * j + 1) as f64 / 48.0).cos()).collect();
        d.apply(&z, &mut out);
        for (n, v) in out.iter().enumerate() {
            if n == 3 {
                assert!((v - (12f64).sqrt()).abs() < 1e-12);
            } else {
                assert!(v.abs() < 1e-12);
            }
        }
    }

    #[test]
    fn windowed_frame_is_the_lsp_frame() {
        // The LSPs of windowed_frame's output are bit-identical to frame_at's.
        let config = FeatureConfig::default();
        let s = crate::audio::speechlike(0.5, 8040);
        let mut ex = FeatureExtractor::new(&config).unwrap();
        let window = hamming(config.frame_len());
        let mut frame = vec![0.0; config.frame_len()];
        let (mut r, mut a, mut refl) = (vec![0.0; 11], vec![0.0; 11], vec![0.0; 10]);
        let solver = LspSolver::new(10);
        for t in [0.0, 0.1, 0.2501, 0.49] {
            let mut ours = [0.0; 10];
            let mut theirs = [0.0; 10];
            ex.frame_at(&s.samples, t, &mut theirs);
            windowed_frame(&s.samples, t, FS, &window, &mut frame);
            lpc::autocorrelation(&frame, &mut r);
            lpc::levinson_durbin(&r, &mut a, &mut refl);
            solver.lpc_to_lsp(&a, &mut ours);
            assert_eq!(ours, theirs, "t = {t}");
        }
    }

    fn tone(hz: f64, secs: f64) -> Signal {
        let n = (secs * FS) as usize;
        Signal::new((0..n).map(|i| (0.5 * (2.0 * std::f64::consts::PI * hz * i as f64 / FS).sin()) as f32).collect(), 8040)
    }

    #[test]
    fn a_pure_tone_lands_in_the_filter_that_covers_it() {
        let mut ex = MfccExtractor::new(&FeatureConfig::default(), &MfccConfig::default()).unwrap();
        let mut out = vec![0.0; 13];
        for j in [2, 5, 11, 17, 22] {
            let hz = ex.filterbank().center_hz(j);
            let s = tone(hz, 0.3);
            assert!(ex.frame_at(&s.samples, 0.15, &mut out));
            let l = ex.log_energies();
            let best = (0..24).max_by(|&a, &b| l[a].total_cmp(&l[b])).unwrap();
            assert_eq!(best, j, "tone at {hz:.1} Hz: log energies {l:?}");
            // Its power peaks at the bin nearest the tone.
            let p = ex.power_spectrum();
            let peak = (0..p.len()).max_by(|&a, &b| p[a].total_cmp(&p[b])).unwrap();
            assert!((peak as f64 - hz * 512.0 / FS).abs() <= 1.0);
        }
    }

    #[test]
    fn silence_gives_the_floor() {
        let mut ex = MfccExtractor::new(&FeatureConfig::default(), &MfccConfig::default()).unwrap();
        let s = Signal::new(vec![0.0; 8040], 8040);
        let f = ex.extract(&s, &[0.1, 0.5]).unwrap();
        assert_eq!(f.degenerate_frames, 2);
        assert_eq!(f.names[0], "c0");
        assert_eq!(f.names.len(), 13);
        let c0 = 24f64.sqrt() * MEL_ENERGY_FLOOR.ln();
        assert!((f.row(0)[0] - c0).abs() < 1e-10);
        assert!(f.row(1)[1..].iter().all(|v| v.abs() < 1e-10));
        let speech = crate::audio::speechlike(1.0, 8040);
        let f = ex.extract(&speech, &FeatureConfig::default().fixed_times(1.0)).unwrap();
        assert_eq!(f.frames(), 60);
        assert!(f.data.iter().all(|v| v.is_finite()));
        assert!(ex.extract(&Signal::new(vec![0.0; 100], 16000), &[0.0]).is_err());
    }

    #[test]
    fn deltas_of_a_ramp_are_its_slope() {
        let frames = 20;
        let x = DMatrix::from_fn(frames, 3, |t, c| (c as f64 + 1.0) * 0.5 * t as f64 - 3.0 * c as f64);
        for n in [1, 2, 3] {
            let d = deltas(&x, n);
            for t in n..frames - n {
                for c in 0..3 {
                    assert_eq!(d[(t, c)], (c as f64 + 1.0) * 0.5, "n {n} t {t} c {c}");
                }
            }
            // At the ends the replicated frames flatten the slope.
            assert!(d[(0, 0)] < 0.5 && d[(frames - 1, 0)] < 0.5);
        }
        // Edge value by hand for n = 2 at t = 0: (1·(x1 − x0) + 2·(x2 − x0)) / 10.
        let d = deltas(&x, 2);
        assert!((d[(0, 0)] - (0.5 + 2.0 * 1.0) / 10.0).abs() < 1e-15);
        let flat = DMatrix::from_element(7, 2, 4.2);
        assert!(deltas(&flat, 2).iter().all(|&v| v == 0.0));
        assert_eq!(deltas(&DMatrix::<f64>::zeros(0, 3), 2).shape(), (0, 3));
        assert!(deltas(&DMatrix::from_element(1, 2, 1.0), 2).iter().all(|&v| v == 0.0));
    }
}
