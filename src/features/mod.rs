//! The paper's acoustic front end: frames centred at given times, Hamming
//! window, LPC by autocorrelation + Levinson-Durbin, LPC to LSP, optional RMS
//! energy.
//!
//! # Framing convention (exact; other implementations are compared with it)
//! With analysis rate fs (default 8040 Hz) and L = round(frame_secs · fs)
//! samples (402 at 8040 Hz), the frame centred at time t starts at resampled
//! sample round(t · fs) − floor(L / 2) (round half away from zero) and is
//! zero-padded past either end of the signal. Fixed-rate frames are at
//! t = k / rate for k = 0, 1, … while t < duration, duration = samples /
//! original rate. The window is the symmetric Hamming window
//! w[n] = 0.54 − 0.46 cos(2πn / (L − 1)) (MATLAB `hamming(L)`, scipy
//! `get_window("hamming", L, fftbins=False)`). Pre-emphasis, when on, filters
//! the whole resampled signal, y[n] = x[n] − α x[n−1] with x[−1] = 0, before
//! framing.
//!
//! # Degenerate frames
//! A frame with no energy (digital silence, or zero padding only) gives
//! A(z) = 1, whose LSPs are kπ/(P+1). See [`lsp`] for the other fallbacks;
//! [`Features::degenerate_frames`] counts every frame that needed one.

pub mod context;
pub mod lpc;
pub mod lsp;
pub mod mfcc;
pub mod stream;

use serde::{Deserialize, Serialize};

use crate::audio::{self, AudioError, Signal};
use lsp::{LspOutcome, LspSolver};
pub use stream::{StreamFrontEnd, StreamSummary, stream_wav_features};

/// The front end's settings; the defaults are the paper's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FeatureConfig {
    /// Analysis sample rate (Hz) the audio is resampled to.
    pub analysis_rate_hz: u32,
    /// Frame length in seconds (L = round(frame_secs · analysis rate) samples).
    pub frame_secs: f64,
    /// Frame rate (Hz) of the fixed-rate frames, t = k / rate. `train`,
    /// `eval` and `study` default to the corpus's `frame_rate_hz` instead
    /// (one feature frame per face frame, as in the paper); the 60 below is
    /// `features`' default.
    pub frame_rate_hz: f64,
    /// LPC order P (= number of LSPs).
    pub lpc_order: usize,
    /// Pre-emphasis coefficient α of y[n] = x[n] − α x[n−1]; 0 = off (the paper).
    pub pre_emphasis: f64,
    /// White-noise correction λ: r[0] ← r[0] · (1 + λ) before Levinson; 0 = off.
    /// 1e-4 (a −40 dB noise floor) is the usual choice of speech coders.
    pub white_noise_correction: f64,
    /// Bandwidth expansion (Hz): a_k ← γ^k a_k with γ = exp(−π B / fs); 0 = off.
    pub bandwidth_expansion_hz: f64,
    /// Append the frame's RMS energy in dB (re full scale, floored at −100 dB).
    pub rms: bool,
    /// What each frame gives: the paper's LSPs, or MFCCs of the same frame.
    #[serde(skip_serializing_if = "FeatureKind::is_lsp")]
    pub kind: FeatureKind,
    #[serde(skip_serializing_if = "mfcc::MfccConfig::is_default")]
    pub mfcc: mfcc::MfccConfig,
    /// Append the HTK regression deltas (window ±2 frames, edges replicated)
    /// of every per-frame feature (doubles the dimensions).
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub deltas: bool,
}

/// The per-frame features.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FeatureKind {
    /// P line spectrum pairs of the LPC fit (the paper).
    #[default]
    Lsp,
    /// Mel-frequency cepstral coefficients (see [`mfcc`]).
    Mfcc,
}

impl FeatureKind {
    fn is_lsp(&self) -> bool {
        *self == FeatureKind::Lsp
    }
}

/// Window (± frames) of the deltas that `--deltas` appends.
pub const DELTA_WINDOW: usize = 2;

impl Default for FeatureConfig {
    fn default() -> Self {
        Self {
            analysis_rate_hz: 8040,
            frame_secs: 0.050,
            frame_rate_hz: 60.0,
            lpc_order: 10,
            pre_emphasis: 0.0,
            white_noise_correction: 0.0,
            bandwidth_expansion_hz: 0.0,
            rms: false,
            kind: FeatureKind::Lsp,
            mfcc: mfcc::MfccConfig::default(),
            deltas: false,
        }
    }
}

/// Floor of the RMS energy feature, in dB re full scale.
pub const RMS_FLOOR_DB: f64 = -100.0;

/// Errors of the features module.
#[derive(Debug, thiserror::Error)]
pub enum FeatureError {
    #[error("invalid feature setting: {0}")]
    Config(String),
    #[error(transparent)]
    Audio(#[from] AudioError),
    #[error("frame times must be finite and increasing: time {index} is {value} after {prev}")]
    Times { index: usize, value: f64, prev: f64 },
}

impl FeatureConfig {
    /// Frame length L in samples at the analysis rate.
    pub fn frame_len(&self) -> usize {
        (self.frame_secs * self.analysis_rate_hz as f64).round() as usize
    }

    /// Dimensions one frame gives: P LSPs or the MFCCs, plus one with `rms`.
    pub fn frame_dims(&self) -> usize {
        let base = match self.kind {
            FeatureKind::Lsp => self.lpc_order,
            FeatureKind::Mfcc => self.mfcc.n_coeffs,
        };
        base + usize::from(self.rms)
    }

    /// Number of feature dimensions: [`frame_dims`](Self::frame_dims), twice
    /// that with `deltas`.
    pub fn dims(&self) -> usize {
        self.frame_dims() * if self.deltas { 2 } else { 1 }
    }

    /// Column names: lsp1..lspP or c0..c(n−1), then rms_db, then with
    /// `deltas` the same names prefixed `d_`.
    pub fn names(&self) -> Vec<String> {
        let mut names: Vec<String> = match self.kind {
            FeatureKind::Lsp => (1..=self.lpc_order).map(|k| format!("lsp{k}")).collect(),
            FeatureKind::Mfcc => self.mfcc.names(),
        };
        if self.rms {
            names.push("rms_db".into());
        }
        if self.deltas {
            let d: Vec<String> = names.iter().map(|n| format!("d_{n}")).collect();
            names.extend(d);
        }
        names
    }

    /// A short label of the feature set: `lsp`, `lsp+rms`, `mfcc+d`, ...
    pub fn label(&self) -> String {
        let mut s = match self.kind {
            FeatureKind::Lsp => "lsp".to_string(),
            FeatureKind::Mfcc => "mfcc".to_string(),
        };
        if self.rms {
            s.push_str("+rms");
        }
        if self.deltas {
            s.push_str("+d");
        }
        s
    }

    /// The settings of a feature-set label ([`label`](Self::label)'s
    /// inverse) on top of `self`.
    pub fn with_label(&self, label: &str) -> Result<FeatureConfig, FeatureError> {
        let mut parts = label.split('+');
        let kind = match parts.next().map(str::trim) {
            Some("lsp") => FeatureKind::Lsp,
            Some("mfcc") => FeatureKind::Mfcc,
            _ => return Err(FeatureError::Config(format!("feature set `{label}`: must start with lsp or mfcc"))),
        };
        let mut c = FeatureConfig { kind, rms: false, deltas: false, ..self.clone() };
        for p in parts {
            match p.trim() {
                "rms" => c.rms = true,
                "d" | "deltas" => c.deltas = true,
                other => {
                    return Err(FeatureError::Config(format!("feature set `{label}`: unknown part `{other}` (rms or d)")));
                }
            }
        }
        Ok(c)
    }

    /// Checks every field; called before any work.
    pub fn validate(&self) -> Result<(), FeatureError> {
        let bad = |m: String| Err(FeatureError::Config(m));
        if self.analysis_rate_hz == 0 {
            return bad("analysis rate must be positive".into());
        }
        if !(self.lpc_order >= 1 && self.lpc_order <= lsp::MAX_ORDER) {
            return bad(format!("LPC order {} outside 1..={}", self.lpc_order, lsp::MAX_ORDER));
        }
        if !(self.frame_secs.is_finite() && self.frame_secs > 0.0) {
            return bad(format!("frame length {} s must be positive", self.frame_secs));
        }
        if self.frame_len() <= self.lpc_order {
            return bad(format!(
                "frame of {} samples is too short for LPC order {}",
                self.frame_len(),
                self.lpc_order
            ));
        }
        if !(self.frame_rate_hz.is_finite() && self.frame_rate_hz > 0.0) {
            return bad(format!("frame rate {} Hz must be positive", self.frame_rate_hz));
        }
        if !(self.pre_emphasis.is_finite() && (0.0..1.0).contains(&self.pre_emphasis)) {
            return bad(format!("pre-emphasis {} outside [0, 1)", self.pre_emphasis));
        }
        if !(self.white_noise_correction.is_finite() && self.white_noise_correction >= 0.0) {
            return bad(format!("white-noise correction {} must be >= 0", self.white_noise_correction));
        }
        let nyquist = self.analysis_rate_hz as f64 / 2.0;
        if !(self.bandwidth_expansion_hz.is_finite() && (0.0..nyquist).contains(&self.bandwidth_expansion_hz)) {
            return bad(format!("bandwidth expansion {} Hz outside [0, {nyquist})", self.bandwidth_expansion_hz));
        }
        if self.kind == FeatureKind::Mfcc {
            self.mfcc.validate(self.analysis_rate_hz as f64)?;
        }
        Ok(())
    }

    /// Fixed-rate frame times for audio of `duration_secs`: k / rate while < duration.
    pub fn fixed_times(&self, duration_secs: f64) -> Vec<f64> {
        let mut times = Vec::new();
        let mut k = 0u64;
        loop {
            let t = k as f64 / self.frame_rate_hz;
            if !(t < duration_secs) {
                break;
            }
            times.push(t);
            k += 1;
        }
        times
    }
}

/// Checks that frame times are finite and strictly increasing.
pub fn check_times(times: &[f64]) -> Result<(), FeatureError> {
    let mut prev = f64::NEG_INFINITY;
    for (index, &value) in times.iter().enumerate() {
        if !(value.is_finite() && value > prev) {
            return Err(FeatureError::Times { index, value, prev });
        }
        prev = value;
    }
    Ok(())
}

/// Features of one utterance: frames × dims, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct Features {
    pub times_s: Vec<f64>,
    pub names: Vec<String>,
    pub data: Vec<f64>,
    /// Frames that needed a fallback (no energy, finer grid, expansion, flat).
    pub degenerate_frames: usize,
}

impl Features {
    pub fn frames(&self) -> usize {
        self.times_s.len()
    }
    pub fn dims(&self) -> usize {
        self.names.len()
    }
    pub fn row(&self, frame: usize) -> &[f64] {
        let d = self.dims();
        &self.data[frame * d..(frame + 1) * d]
    }
}

/// Frame-by-frame analysis of a signal already at the analysis rate.
/// Holds its buffers: extracting allocates only the output.
pub struct FeatureExtractor {
    config: FeatureConfig,
    window: Vec<f64>,
    frame: Vec<f64>,
    r: Vec<f64>,
    a: Vec<f64>,
    refl: Vec<f64>,
    solver: LspSolver,
    gamma: f64,
    mfcc: Option<mfcc::MfccExtractor>,
}

/// Per-frame features (frames × `frame_dims`, row-major) → [`Features`],
/// with the deltas appended to each row when the settings ask for them.
pub(crate) fn with_deltas(config: &FeatureConfig, times_s: Vec<f64>, data: Vec<f64>, degenerate: usize) -> Features {
    let names = config.names();
    if !config.deltas || times_s.is_empty() {
        return Features { times_s, names, data, degenerate_frames: degenerate };
    }
    let fd = config.frame_dims();
    let frames = times_s.len();
    let x = nalgebra::DMatrix::from_row_slice(frames, fd, &data);
    let d = mfcc::deltas(&x, DELTA_WINDOW);
    let mut out = Vec::with_capacity(frames * 2 * fd);
    for t in 0..frames {
        out.extend_from_slice(&data[t * fd..(t + 1) * fd]);
        out.extend(d.row(t).iter().copied());
    }
    Features { times_s, names, data: out, degenerate_frames: degenerate }
}

impl FeatureExtractor {
    pub fn new(config: &FeatureConfig) -> Result<Self, FeatureError> {
        config.validate()?;
        let len = config.frame_len();
        let p = config.lpc_order;
        Ok(Self {
            window: hamming(len),
            frame: vec![0.0; len],
            r: vec![0.0; p + 1],
            a: vec![0.0; p + 1],
            refl: vec![0.0; p],
            solver: LspSolver::new(p),
            gamma: lpc::bandwidth_gamma(config.bandwidth_expansion_hz, config.analysis_rate_hz as f64),
            mfcc: match config.kind {
                FeatureKind::Lsp => None,
                FeatureKind::Mfcc => Some(mfcc::MfccExtractor::new(config, &config.mfcc)?),
            },
            config: config.clone(),
        })
    }

    pub fn config(&self) -> &FeatureConfig {
        &self.config
    }

    /// Analyses the frame centred at `time_s` of `signal` (at the analysis
    /// rate, already pre-emphasised) into `out[0..frame_dims]`. Returns false when
    /// the frame needed a fallback.
    pub fn frame_at(&mut self, signal: &[f32], time_s: f64, out: &mut [f64]) -> bool {
        self.frame_at_offset(signal, 0, time_s, out)
    }

    /// First sample (at the analysis rate) of the frame centred at `time_s`.
    pub fn frame_start(&self, time_s: f64) -> i64 {
        (time_s * self.config.analysis_rate_hz as f64).round() as i64 - (self.frame.len() / 2) as i64
    }

    /// [`frame_at`](Self::frame_at) on a window of the signal: `signal[0]`
    /// is sample `offset` of the whole signal; samples outside the window are
    /// taken as zero, so the window must hold every sample of the frame that
    /// exists.
    pub fn frame_at_offset(&mut self, signal: &[f32], offset: i64, time_s: f64, out: &mut [f64]) -> bool {
        let len = self.frame.len();
        let start = self.frame_start(time_s) - offset;
        let mut sum_sq = 0.0;
        for (n, (f, w)) in self.frame.iter_mut().zip(&self.window).enumerate() {
            let idx = start + n as i64;
            let x = if idx >= 0 && (idx as usize) < signal.len() { signal[idx as usize] as f64 } else { 0.0 };
            sum_sq += x * x;
            *f = x * w;
        }
        let rms_db = |sum_sq: f64| (20.0 * (sum_sq / len as f64).sqrt().log10()).max(RMS_FLOOR_DB);
        if let Some(m) = self.mfcc.as_mut() {
            let n = m.dims();
            let ok = m.mfcc_of_frame(&self.frame, &mut out[..n]);
            if self.config.rms {
                out[n] = rms_db(sum_sq);
            }
            return ok;
        }
        lpc::autocorrelation(&self.frame, &mut self.r);
        self.r[0] *= 1.0 + self.config.white_noise_correction;
        let fit = lpc::levinson_durbin(&self.r, &mut self.a, &mut self.refl);
        if self.config.bandwidth_expansion_hz > 0.0 {
            lpc::expand_bandwidth(&mut self.a, self.gamma);
        }
        let p = self.config.lpc_order;
        let outcome = self.solver.lpc_to_lsp(&self.a, &mut out[..p]);
        if self.config.rms {
            out[p] = rms_db(sum_sq);
        }
        !fit.is_degenerate() && fit.order == p && outcome == LspOutcome::Exact
    }

    /// Features of `signal` (at the analysis rate, pre-emphasis not yet
    /// applied) at the given frame centres.
    pub fn extract(&mut self, signal: &Signal, times_s: &[f64]) -> Result<Features, FeatureError> {
        if signal.sample_rate_hz != self.config.analysis_rate_hz {
            return Err(FeatureError::Config(format!(
                "signal at {} Hz given to an extractor for {} Hz",
                signal.sample_rate_hz, self.config.analysis_rate_hz
            )));
        }
        check_times(times_s)?;
        let emphasised;
        let samples: &[f32] = if self.config.pre_emphasis > 0.0 {
            emphasised = pre_emphasise(&signal.samples, self.config.pre_emphasis);
            &emphasised
        } else {
            &signal.samples
        };
        let dims = self.config.frame_dims();
        let mut data = vec![0.0; times_s.len() * dims];
        let mut degenerate = 0;
        for (t, out) in times_s.iter().zip(data.chunks_exact_mut(dims)) {
            if !self.frame_at(samples, *t, out) {
                degenerate += 1;
            }
        }
        Ok(with_deltas(&self.config, times_s.to_vec(), data, degenerate))
    }
}

/// [`FeatureExtractor::extract`] spread over rayon's threads in blocks of
/// frames (each frame is independent, so the result is identical).
pub fn extract_parallel(config: &FeatureConfig, signal: &Signal, times_s: &[f64]) -> Result<Features, FeatureError> {
    use rayon::prelude::*;
    const BLOCK: usize = 256;
    if times_s.len() <= BLOCK {
        return FeatureExtractor::new(config)?.extract(signal, times_s);
    }
    config.validate()?;
    if signal.sample_rate_hz != config.analysis_rate_hz {
        return Err(FeatureError::Config(format!(
            "signal at {} Hz given to an extractor for {} Hz",
            signal.sample_rate_hz, config.analysis_rate_hz
        )));
    }
    check_times(times_s)?;
    let emphasised;
    let samples: &[f32] = if config.pre_emphasis > 0.0 {
        emphasised = pre_emphasise(&signal.samples, config.pre_emphasis);
        &emphasised
    } else {
        &signal.samples
    };
    let dims = config.frame_dims();
    let mut data = vec![0.0; times_s.len() * dims];
    let degenerate: usize = data
        .par_chunks_mut(dims * BLOCK)
        .zip(times_s.par_chunks(BLOCK))
        .map_init(
            || FeatureExtractor::new(config).expect("validated above"),
            |ex, (out, ts)| {
                ts.iter().zip(out.chunks_exact_mut(dims)).map(|(t, o)| usize::from(!ex.frame_at(samples, *t, o))).sum::<usize>()
            },
        )
        .sum();
    Ok(with_deltas(config, times_s.to_vec(), data, degenerate))
}

/// Where the frames go.
#[derive(Debug, Clone)]
pub enum FrameTimes {
    /// t = k / `FeatureConfig::frame_rate_hz` while t < duration.
    Fixed,
    /// These centres (seconds, increasing).
    Given(Vec<f64>),
}

/// Audio at any rate → resampled → features: the whole front end (frames
/// analysed on rayon's threads).
pub fn features_of(signal: &Signal, config: &FeatureConfig, times: &FrameTimes) -> Result<Features, FeatureError> {
    config.validate()?;
    let times_s = match times {
        FrameTimes::Fixed => config.fixed_times(signal.duration_secs()),
        FrameTimes::Given(t) => t.clone(),
    };
    let resampled = audio::resample(signal, config.analysis_rate_hz)?;
    extract_parallel(config, &resampled, &times_s)
}

/// Reads `path` (channel `channel`) and computes its features: the front end
/// from a file. Audio shorter than one frame is an error.
pub fn features_of_wav(
    path: &std::path::Path,
    channel: usize,
    config: &FeatureConfig,
    times: &FrameTimes,
) -> Result<Features, FeatureError> {
    config.validate()?;
    let signal = audio::read_wav(path, channel)?;
    let needed = (config.frame_secs * signal.sample_rate_hz as f64).round() as usize;
    if signal.samples.len() < needed {
        return Err(AudioError::TooShort {
            path: path.to_owned(),
            samples: signal.samples.len(),
            needed,
            frame_ms: config.frame_secs * 1e3,
        }
        .into());
    }
    features_of(&signal, config, times)
}

/// Fills `out` with the frame centred at `time_s` of `signal` (at `fs` Hz)
/// times `window` (`out.len() == window.len()` = L), by the module's
/// framing convention: sample n of the frame is
/// `signal[round(time_s · fs) − floor(L / 2) + n]`, zero past either end,
/// times `window[n]`. This is the
/// frame [`FeatureExtractor::frame_at`] analyses (the MFCC front end,
/// [`mfcc`], uses it). Returns the sum of squares of the un-windowed
/// samples. Allocates nothing.
///
/// # Panics
/// If `out` and `window` differ in length.
pub fn windowed_frame(signal: &[f32], time_s: f64, fs: f64, window: &[f64], out: &mut [f64]) -> f64 {
    assert_eq!(out.len(), window.len(), "frame buffer and window differ in length");
    let len = out.len();
    let start = (time_s * fs).round() as i64 - (len / 2) as i64;
    let mut sum_sq = 0.0;
    for (n, (f, w)) in out.iter_mut().zip(window).enumerate() {
        let idx = start + n as i64;
        let x = if idx >= 0 && (idx as usize) < signal.len() { signal[idx as usize] as f64 } else { 0.0 };
        sum_sq += x * x;
        *f = x * w;
    }
    sum_sq
}

/// The symmetric Hamming window of `len` samples.
pub fn hamming(len: usize) -> Vec<f64> {
    if len == 1 {
        return vec![1.0];
    }
    (0..len)
        .map(|n| 0.54 - 0.46 * (2.0 * std::f64::consts::PI * n as f64 / (len - 1) as f64).cos())
        .collect()
}

/// y[n] = x[n] − α x[n−1], x[−1] = 0.
pub fn pre_emphasise(x: &[f32], alpha: f64) -> Vec<f32> {
    let mut prev = 0.0f64;
    x.iter()
        .map(|&v| {
            let v = v as f64;
            let y = v - alpha * prev;
            prev = v;
            y as f32
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The MFCC feature set of the front end is the MFCC module's analysis
    /// of the same frames, and `--deltas` appends exactly its HTK deltas.
    #[test]
    fn mfcc_features_and_deltas_come_from_the_mfcc_module() {
        let signal = audio::speechlike(1.5, 16_000);
        let config = FeatureConfig { kind: FeatureKind::Mfcc, rms: false, ..FeatureConfig::default() };
        let ours = features_of(&signal, &config, &FrameTimes::Fixed).unwrap();
        let theirs = mfcc::mfcc_of(&signal, &config, &config.mfcc, &FrameTimes::Fixed).unwrap();
        assert_eq!(ours.names, theirs.names);
        assert_eq!(ours.data, theirs.data);
        let with_d = features_of(&signal, &FeatureConfig { deltas: true, ..config.clone() }, &FrameTimes::Fixed).unwrap();
        assert_eq!(with_d.dims(), 26);
        assert_eq!(with_d.names[13], "d_c0");
        let d = mfcc::deltas(&mfcc::features_matrix(&theirs), DELTA_WINDOW);
        for t in 0..with_d.frames() {
            assert_eq!(&with_d.row(t)[..13], theirs.row(t));
            assert_eq!(with_d.row(t)[13..].to_vec(), d.row(t).iter().copied().collect::<Vec<_>>());
        }
    }

    #[test]
    fn feature_set_labels_round_trip() {
        let base = FeatureConfig::default();
        for label in ["lsp", "lsp+rms", "lsp+d", "lsp+rms+d", "mfcc", "mfcc+d", "mfcc+rms+d"] {
            let c = base.with_label(label).unwrap();
            assert_eq!(c.label(), label);
            assert_eq!(c.names().len(), c.dims());
        }
        assert_eq!(base.with_label("mfcc+d").unwrap().dims(), 26);
        assert_eq!(base.with_label("lsp+rms+d").unwrap().dims(), 22);
        assert!(base.with_label("plp").is_err());
        assert!(base.with_label("lsp+x").is_err());
        // The paper's settings serialise as before (no new fields).
        let json = serde_json::to_string(&base).unwrap();
        assert!(!json.contains("kind") && !json.contains("mfcc") && !json.contains("deltas"), "{json}");
        let back: FeatureConfig = serde_json::from_str(&serde_json::to_string(&base.with_label("mfcc+d").unwrap()).unwrap()).unwrap();
        assert_eq!(back.label(), "mfcc+d");
    }

    #[test]
    fn default_frame_length_is_402() {
        assert_eq!(FeatureConfig::default().frame_len(), 402);
    }

    #[test]
    fn fixed_times_stop_before_duration() {
        let c = FeatureConfig::default();
        let t = c.fixed_times(0.05);
        assert_eq!(t.len(), 3); // 0, 1/60, 2/60 < 0.05; 3/60 = 0.05 is not < 0.05
        assert_eq!(c.fixed_times(0.0).len(), 0);
    }

    #[test]
    fn hamming_matches_definition_endpoints() {
        let w = hamming(402);
        assert!((w[0] - 0.08).abs() < 1e-15 && (w[401] - 0.08).abs() < 1e-15);
        assert!(w[200] > 0.99 && w[201] > 0.99);
    }

    fn check_valid(f: &Features, p: usize) {
        for frame in 0..f.frames() {
            let row = f.row(frame);
            assert!(row[..p].iter().all(|v| v.is_finite()));
            assert!(row[0] > 0.0 && row[p - 1] < std::f64::consts::PI, "{row:?}");
            assert!(row[..p].windows(2).all(|w| w[0] < w[1]), "{row:?}");
        }
    }

    #[test]
    fn stable_on_silence_dc_and_clipping() {
        let config = FeatureConfig { rms: true, ..FeatureConfig::default() };
        let mut ex = FeatureExtractor::new(&config).unwrap();
        let fs = config.analysis_rate_hz;
        let n = fs as usize;
        let silence = Signal::new(vec![0.0; n], fs);
        let dc = Signal::new(vec![0.7; n], fs);
        let clipped = Signal::new(
            (0..n).map(|i| (5.0 * (i as f32 * 0.07).sin()).clamp(-1.0, 1.0)).collect(),
            fs,
        );
        let tone = Signal::new((0..n).map(|i| (i as f32 * 0.3).sin()).collect(), fs);
        let times = config.fixed_times(1.0);
        for s in [&silence, &dc, &clipped, &tone] {
            let f = ex.extract(s, &times).unwrap();
            check_valid(&f, 10);
        }
        // Silence: the documented flat LSPs and the RMS floor.
        let f = ex.extract(&silence, &times).unwrap();
        assert_eq!(f.degenerate_frames, times.len());
        for (k, v) in f.row(3)[..10].iter().enumerate() {
            assert!((v - std::f64::consts::PI * (k + 1) as f64 / 11.0).abs() < 1e-12);
        }
        assert_eq!(f.row(3)[10], RMS_FLOOR_DB);
    }

    #[test]
    fn rms_of_full_scale_sine_is_minus_3db() {
        let config = FeatureConfig { rms: true, ..FeatureConfig::default() };
        let fs = config.analysis_rate_hz;
        // 200 Hz: exactly 10 periods in 402 samples at 8040 Hz.
        let s = Signal::new(
            (0..fs).map(|i| (2.0 * std::f64::consts::PI * 200.0 * i as f64 / fs as f64).sin() as f32).collect(),
            fs,
        );
        let f = FeatureExtractor::new(&config).unwrap().extract(&s, &[0.5]).unwrap();
        assert!((f.row(0)[10] - (-3.0103)).abs() < 1e-3, "{}", f.row(0)[10]);
    }

    #[test]
    fn rejects_bad_config_and_times() {
        let bad = FeatureConfig { lpc_order: 0, ..FeatureConfig::default() };
        assert!(bad.validate().is_err());
        let bad = FeatureConfig { frame_secs: 0.001, ..FeatureConfig::default() };
        assert!(bad.validate().is_err());
        let bad = FeatureConfig { pre_emphasis: 1.0, ..FeatureConfig::default() };
        assert!(bad.validate().is_err());
        assert!(check_times(&[0.0, 0.1, 0.1]).is_err());
        assert!(check_times(&[0.0, f64::NAN]).is_err());
    }
}
