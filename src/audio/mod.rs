//! WAV decoding (the own reader of [`wav`]), channel choice and band-limited
//! resampling.
//!
//! Everything downstream sees a [`Signal`]: mono `f32` samples in [-1, 1] (for
//! integer PCM; float PCM is passed through as written) at `sample_rate_hz`.
//!
//! # Resampling
//!
//! [`resample`], [`SignalResampler`] and [`StreamResampler`] low-pass with a
//! response fixed in Hz relative to Nyq = min(from, to) / 2, the lower of the
//! two Nyquist rates, so that the same sound gives the same analysis-rate
//! signal from any input rate:
//!
//! | | × Nyq | at 8040 Hz |
//! |---|---|---|
//! | passband edge | 0.945 | 3799 Hz |
//! | cut-off (−6 dB) | 1.000 | 4020 Hz |
//! | stopband edge | 1.055 | 4241 Hz |
//!
//! Passband ripple is within ±0.0008 dB going down (±0.0015 dB going up)
//! and attenuation at least 80 dB (80.4–81.1 dB measured from 11.025 to
//! 96 kHz), on every polyphase row (`kernel_meets_its_spec_on_every_phase`).
//! What lies between the output's Nyquist rate and the stopband edge folds
//! back above the passband edge, never into the passband.
//!
//! The kernel is a Kaiser-windowed sinc with its cut-off at Nyq, designed
//! by Kaiser's formulas for 81 dB: β = 0.1102 (81 − 8.7) = 7.97 and a window
//! as long as the order (81 − 7.95) / (2.285 Δω), Δω the transition width
//! in radians per input sample, i.e. 11.5 ms at every input rate for an
//! output at 8040 Hz (73.05 / (2.285 · 2π · 442 Hz)), so that the kernel
//! as a function of time, and its response in Hz, do not depend on the
//! input rate (80 dB in the formulas gives only 79.1 dB). The taps around
//! it are rounded up to a multiple of 32 (zero past the window): 128 from
//! 11.025 kHz, 192 from 16 kHz, 256 from 22.05 kHz, 384 from 32 kHz, 512
//! from 44.1 kHz, 576 from 48 kHz, 1120 from 96 kHz, 96 going up from 8 kHz.
//! It is symmetric and centred on the exact input position of each output
//! sample (n · from / to, found in integer arithmetic), so output sample n
//! is at time n / to with no delay; the input is zero before its start and
//! after its end, and the output holds ceil(len · to / from) samples.
//! Equal rates give a copy.
//!
//! It runs as a rational polyphase filter: with L = to / gcd and M =
//! from / gcd, one row of f32 coefficients per phase when L ≤ 1024 (all
//! common rates: L = 536, 201, 268, 201, 134, 67, 67 from 11.025, 16,
//! 22.05, 32, 44.1, 48, 96 kHz to 8040 Hz; 0.15–0.31 MB), else (an odd rate
//! such as 44 099 Hz, L = 8040) the kernel at 256 offsets per input sample
//! with linear interpolation between the two nearest (the same response to
//! the dB figures above). Each output is one dot product with 32 partial
//! sums added in a fixed order; the AVX2 version gives the same bits as
//! the portable one. The stream and the batch resampler are one
//! code path, so a stream gives the batch output bit for bit.

use std::io::Read;
use std::path::{Path, PathBuf};

pub mod clock;
#[cfg(feature = "playback")]
pub mod playback;
pub mod waveform;
pub mod wav;
pub use wav::WavBlocks;

/// Mono audio at a known rate.
#[derive(Debug, Clone, PartialEq)]
pub struct Signal {
    pub samples: Vec<f32>,
    pub sample_rate_hz: u32,
}

impl Signal {
    pub fn new(samples: Vec<f32>, sample_rate_hz: u32) -> Self {
        Self { samples, sample_rate_hz }
    }

    /// Duration in seconds: samples / rate.
    pub fn duration_secs(&self) -> f64 {
        self.samples.len() as f64 / self.sample_rate_hz as f64
    }
}

/// Errors of the audio module; each names the file it is about.
#[derive(Debug, thiserror::Error)]
pub enum AudioError {
    #[error("{path}: cannot open: {error}")]
    Open { path: PathBuf, error: std::io::Error },
    #[error("{path}: not a readable WAV file: {reason}")]
    Format { path: PathBuf, reason: String },
    #[error("{path}: unsupported sample format: {bits}-bit {kind}")]
    Unsupported { path: PathBuf, bits: u16, kind: &'static str },
    #[error("{path}: {what}, which talkface does not decode; {advice}")]
    Codec { path: PathBuf, what: String, advice: &'static str },
    #[error("{path}: sample rate is 0 Hz")]
    ZeroRate { path: PathBuf },
    #[error("{path}: channel {channel} asked for, but the file has {channels} channel(s) (channels count from 0)")]
    Channel { path: PathBuf, channel: usize, channels: u16 },
    #[error("{path}: the file is truncated: the header declares {declared} sample frames, the data holds {read}")]
    Truncated { path: PathBuf, declared: u64, read: u64 },
    #[error("{path}: holds no audio samples")]
    Empty { path: PathBuf },
    #[error("{path}: sample {index} (channel {channel}) is {value}: samples must be finite")]
    NonFinite { path: PathBuf, index: u64, channel: u16, value: f32 },
    #[error("{path}: holds {samples} samples; the analysis needs at least {needed} (one {frame_ms} ms frame)")]
    TooShort { path: PathBuf, samples: usize, needed: usize, frame_ms: f64 },
    #[error("cannot resample from {from_hz} Hz to {to_hz} Hz: {reason}")]
    Resample { from_hz: u32, to_hz: u32, reason: String },
}

/// Reads one channel (`channel`, counting from 0) of a WAV file (RIFF,
/// RF64 or BW64; what is read and refused: [`wav`]).
///
/// 8-bit unsigned and 16, 24 and 32-bit integer PCM are scaled to [-1, 1)
/// by 2^(bits-1), A-law and µ-law by 2^15 after G.711 expansion; float PCM
/// (32 or 64-bit) is taken as is. NaN or Inf samples, a 0 Hz rate, a
/// channel out of range, an empty or truncated data chunk are errors.
pub fn read_wav(path: &Path, channel: usize) -> Result<Signal, AudioError> {
    let file = std::fs::File::open(path)
        .map_err(|error| AudioError::Open { path: path.to_owned(), error })?;
    read_wav_from(std::io::BufReader::new(file), path, channel)
}

/// [`read_wav`] on any reader; `path` is only used in messages.
pub fn read_wav_from<R: Read>(reader: R, path: &Path, channel: usize) -> Result<Signal, AudioError> {
    let mut blocks = WavBlocks::new(reader, path, channel)?;
    // The declared length comes from the file: never trust it for allocation
    // beyond a sane cap (the vector still grows if the data is really there).
    let mut samples = Vec::with_capacity((blocks.declared_frames().unwrap_or(0) as usize).min(1 << 24));
    while blocks.next_block(&mut samples, 1 << 16)? > 0 {}
    if samples.is_empty() {
        return Err(AudioError::Empty { path: path.to_owned() });
    }
    Ok(Signal { samples, sample_rate_hz: blocks.sample_rate_hz() })
}

/// Writes a mono signal as a 32-bit float WAV (used by tests and tools).
pub fn write_wav_f32(path: &Path, signal: &Signal) -> std::io::Result<()> {
    let spec = hound::WavSpec {
        channels: 1,
        sample_rate: signal.sample_rate_hz,
        bits_per_sample: 32,
        sample_format: hound::SampleFormat::Float,
    };
    let io = |e: hound::Error| std::io::Error::other(e.to_string());
    let mut w = hound::WavWriter::create(path, spec).map_err(io)?;
    for &s in &signal.samples {
        w.write_sample(s).map_err(io)?;
    }
    w.finalize().map_err(io)
}

/// Writes a mono signal as 16-bit PCM WAV (samples clipped to [-1, 1]).
pub fn write_wav_i16(path: &Path, signal: &Signal) -> std::io::Result<()> {
    let spec = hound::WavSpec {
        channels: 1,
        sample_rate: signal.sample_rate_hz,
        bits_per_sample: 16,
        sample_format: hound::SampleFormat::Int,
    };
    let io = |e: hound::Error| std::io::Error::other(e.to_string());
    let mut w = hound::WavWriter::create(path, spec).map_err(io)?;
    for &s in &signal.samples {
        w.write_sample((s.clamp(-1.0, 1.0) * 32767.0).round() as i16).map_err(io)?;
    }
    w.finalize().map_err(io)
}

/// Passband edge of the resampler's low-pass, as a fraction of the lower of
/// the two Nyquist rates (0.945 × 4020 Hz = 3799 Hz going to 8040 Hz).
pub const RESAMPLE_PASS_EDGE: f64 = 0.945;
/// Stopband edge, as a fraction of the lower Nyquist rate (4241 Hz going to
/// 8040 Hz): what lies between the output's Nyquist rate and this edge folds
/// back above the passband edge, never into the passband.
pub const RESAMPLE_STOP_EDGE: f64 = 1.055;
/// Stopband attenuation (dB) the kernel achieves on every phase (tested:
/// 80.4–81.1 dB measured for the common rates).
pub const RESAMPLE_STOP_DB: f64 = 80.0;
/// The attenuation put into Kaiser's formulas (β = 0.1102 (A − 8.7), order
/// (A − 7.95) / (2.285 Δω)): they are approximate, and A = 80 gives
/// 79.1 dB measured at worst, A = 81 gives at least 80.4.
const KAISER_DESIGN_DB: f64 = 81.0;

/// Kernel lengths are rounded up to a multiple of this many taps, the
/// number of independent partial sums in [`dot_body`].
const LANES: usize = 32;
/// Up to this many phases (to / gcd(from, to)), and up to
/// [`TABLE_MAX_COEFS`] coefficients in all, the kernel is tabulated for
/// each phase; beyond, at [`INTERP_STEPS`] offsets per input sample with
/// linear interpolation between neighbouring offsets.
const TABLE_MAX_PHASES: u64 = 1024;
const TABLE_MAX_COEFS: u64 = 1 << 21;
const INTERP_STEPS: u64 = 256;
/// Longest kernel accepted (taps): from / min(from, to) up to about 359.
/// With it the coefficients take at most (INTERP_STEPS + 1) × MAX_TAPS × 4
/// bytes = 34 MB (for absurd ratios; 0.3 MB for the common rates).
const MAX_TAPS: usize = 1 << 15;
/// Input is taken into the history this many samples at a time, which
/// bounds the history at one kernel plus this, whatever the block pushed
/// (and keeps the history and a row of coefficients in the L1 cache).
const FEED: usize = 8192;
/// Kernels built most recently, shared by resamplers between the same
/// rates (a corpus is mostly one rate; building a kernel takes ~2 ms).
const KERNEL_CACHE: usize = 4;

fn gcd(mut a: u64, mut b: u64) -> u64 {
    while b != 0 {
        (a, b) = (b, a % b);
    }
    a
}

/// The modified Bessel function I0 by its power series (x ≤ ~20 here).
fn bessel_i0(x: f64) -> f64 {
    let q = 0.25 * x * x;
    let (mut term, mut sum) = (1.0f64, 1.0f64);
    let mut k = 1.0f64;
    while term > 1e-17 * sum {
        term *= q / (k * k);
        sum += term;
        k += 1.0;
    }
    sum
}

/// How output samples are weighted from the input.
enum Taps {
    /// Equal rates: a copy.
    Copy,
    /// One row of `taps` coefficients per phase φ = 0..L: row φ, tap j
    /// weighs input sample i − taps/2 + 1 + j for the output at input
    /// position i + φ/L.
    Table(Vec<f32>),
    /// Rows r = 0..=INTERP_STEPS of the kernel at offsets r / INTERP_STEPS:
    /// row r, tap j is h(j − taps/2 + r / INTERP_STEPS); an output between
    /// two offsets is the linear interpolation of their dot products.
    Interp(Vec<f32>),
}

/// The low-pass kernel for one pair of rates, and the output positions.
struct Kernel {
    from_hz: u32,
    to_hz: u32,
    /// Number of taps N (even, a multiple of LANES).
    taps: usize,
    /// L = to / gcd and M = from / gcd: output n sits at input position n·M/L.
    l: u64,
    m: u64,
    coefs: Taps,
    dot: Dot1,
    dots: DotMany,
}

impl Kernel {
    fn new(from_hz: u32, to_hz: u32) -> Result<Self, AudioError> {
        let err = |reason: String| AudioError::Resample { from_hz, to_hz, reason };
        if from_hz == 0 || to_hz == 0 {
            return Err(err("rates must be positive".into()));
        }
        let g = gcd(from_hz as u64, to_hz as u64);
        let (l, m) = (to_hz as u64 / g, from_hz as u64 / g);
        let (dot, dots) = pick_dots();
        if from_hz == to_hz {
            return Ok(Self { from_hz, to_hz, taps: 0, l, m, coefs: Taps::Copy, dot, dots });
        }
        let (from, min) = (from_hz as f64, from_hz.min(to_hz) as f64);
        // Kaiser's order, (A − 7.95) / (2.285 Δω) with Δω = 2π Δf / from, is
        // from × a duration that depends on the transition width Δf (Hz)
        // alone: the window spans that duration at every input rate, so
        // that the kernel, as a function of time, and its response in Hz
        // are the same whatever the input rate (up to its own aliases, 80 dB
        // down). `reach` is its half-width in input samples.
        let delta_f = (RESAMPLE_STOP_EDGE - RESAMPLE_PASS_EDGE) * 0.5 * min;
        let span_s = (KAISER_DESIGN_DB - 7.95) / (2.285 * 2.0 * std::f64::consts::PI * delta_f);
        let reach = 0.5 * span_s * from;
        // Taps i − N/2 + 1 ..= i + N/2 for position i + f (0 <= f < 1) cover
        // every input within `reach` when N/2 >= floor(reach) + 1.
        if !(reach < (MAX_TAPS / 2 - 1) as f64) {
            let need = 2.0 * reach.floor() + 2.0;
            return Err(err(format!("the ratio needs a kernel of {need:.0} taps (at most {MAX_TAPS})")));
        }
        let taps = (2 * reach.floor() as usize + 2).next_multiple_of(LANES);
        let beta = 0.1102 * (KAISER_DESIGN_DB - 8.7);
        let i0_beta = bessel_i0(beta);
        // Cut-off at the lower Nyquist rate (the middle of the transition),
        // in cycles per input sample × 2; unity gain at DC.
        let rho = min / from;
        let half = taps as f64 / 2.0;
        let h = |t: f64| -> f64 {
            let r = t / reach;
            if r.abs() > 1.0 {
                return 0.0;
            }
            let x = std::f64::consts::PI * rho * t;
            let sinc = if x == 0.0 { 1.0 } else { x.sin() / x };
            rho * sinc * bessel_i0(beta * (1.0 - r * r).sqrt()) / i0_beta
        };
        let coefs = if l <= TABLE_MAX_PHASES && l * taps as u64 <= TABLE_MAX_COEFS {
            // Row φ, tap j: t = j + 1 − N/2 − φ/L. Row L − φ is row φ reversed.
            let mut rows = vec![0.0f32; l as usize * taps];
            for phi in 0..l as usize {
                let mirror = (l as usize - phi) % l as usize;
                if mirror < phi {
                    let (done, row) = rows.split_at_mut(phi * taps);
                    let src = &done[mirror * taps..][..taps];
                    for (j, c) in row[..taps].iter_mut().enumerate() {
                        *c = src[taps - 1 - j];
                    }
                    continue;
                }
                for (j, c) in rows[phi * taps..][..taps].iter_mut().enumerate() {
                    let t = ((j as f64 + 1.0 - half) * l as f64 - phi as f64) / l as f64;
                    *c = h(t) as f32;
                }
            }
            Taps::Table(rows)
        } else {
            let steps = INTERP_STEPS as usize;
            let mut rows = vec![0.0f32; (steps + 1) * taps];
            for r in 0..=steps {
                for (j, c) in rows[r * taps..][..taps].iter_mut().enumerate() {
                    *c = h(j as f64 - half + r as f64 / steps as f64) as f32;
                }
            }
            Taps::Interp(rows)
        };
        Ok(Self { from_hz, to_hz, taps, l, m, coefs, dot, dots })
    }

    /// The kernel between these rates, from the cache of recent ones or
    /// built (and cached).
    fn shared(from_hz: u32, to_hz: u32) -> Result<std::sync::Arc<Self>, AudioError> {
        use std::sync::{Arc, Mutex};
        static CACHE: Mutex<Vec<Arc<Kernel>>> = Mutex::new(Vec::new());
        let find = |cache: &mut Vec<Arc<Kernel>>| {
            let at = cache.iter().position(|k| (k.from_hz, k.to_hz) == (from_hz, to_hz))?;
            let k = cache.remove(at);
            cache.push(k.clone());
            Some(k)
        };
        if let Some(k) = find(&mut CACHE.lock().unwrap_or_else(|e| e.into_inner())) {
            return Ok(k);
        }
        // Built outside the lock (another thread may build the same one).
        let k = Arc::new(Self::new(from_hz, to_hz)?);
        let mut cache = CACHE.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(found) = find(&mut cache) {
            return Ok(found);
        }
        if cache.len() == KERNEL_CACHE {
            cache.remove(0);
        }
        cache.push(k.clone());
        Ok(k)
    }

    /// The output at input position i + φ/L from `x`, the input samples
    /// i − N/2 + 1 ..= i + N/2.
    #[inline]
    fn output(&self, x: &[f32], phi: u64) -> f32 {
        let n = self.taps;
        match &self.coefs {
            Taps::Copy => unreachable!("a copy has no kernel"),
            Taps::Table(rows) => (self.dot)(x, &rows[phi as usize * n..][..n]),
            Taps::Interp(rows) => {
                // Offset (1 − φ/L) · STEPS = STEPS − q − rem / L.
                let prod = phi as u128 * INTERP_STEPS as u128;
                let (q, rem) = ((prod / self.l as u128) as usize, (prod % self.l as u128) as u64);
                let steps = INTERP_STEPS as usize;
                if rem == 0 {
                    (self.dot)(x, &rows[(steps - q) * n..][..n])
                } else {
                    let r0 = steps - q - 1;
                    let a = (self.l - rem) as f64 / self.l as f64;
                    let d0 = (self.dot)(x, &rows[r0 * n..][..n]) as f64;
                    let d1 = (self.dot)(x, &rows[(r0 + 1) * n..][..n]) as f64;
                    ((1.0 - a) * d0 + a * d1) as f32
                }
            }
        }
    }

    /// Coefficients held (f32).
    #[cfg(test)]
    fn coefficient_count(&self) -> usize {
        match &self.coefs {
            Taps::Copy => 0,
            Taps::Table(r) | Taps::Interp(r) => r.len(),
        }
    }
}

/// Σ x[j] c[j] with LANES = 32 independent partial sums (partial sum k
/// takes taps k, k + 32, k + 64, ...), each product rounded to f32 and then
/// added (no fused multiply-add), the 32 sums then added in a fixed tree
/// (k += k + 16, k += k + 8, k += k + 4, k += k + 2, k += k + 1). The vector
/// versions below do exactly these operations in registers, so every output
/// is the same bits whichever of them runs it.
#[inline(always)]
fn dot_body(x: &[f32], c: &[f32]) -> f32 {
    // As 8 groups of 4 lanes, which compilers put in 128-bit registers
    // (a flat [f32; 32] comes out 2 lanes at a time).
    let mut acc = [[0.0f32; 4]; LANES / 4];
    for (xs, cs) in x.chunks_exact(LANES).zip(c.chunks_exact(LANES)) {
        for ((a, x), c) in acc.iter_mut().zip(xs.chunks_exact(4)).zip(cs.chunks_exact(4)) {
            let (x, c): (&[f32; 4], &[f32; 4]) = (x.try_into().unwrap(), c.try_into().unwrap());
            for l in 0..4 {
                a[l] += x[l] * c[l];
            }
        }
    }
    reduce_tree(acc)
}

/// The fixed tree: partial sum k += k + 16, k += k + 8, ..., k += k + 1
/// (partial sum 4g + l is acc[g][l]).
#[inline(never)]
fn reduce_tree(acc: [[f32; 4]; LANES / 4]) -> f32 {
    let mut flat = [0.0f32; LANES];
    for (g, a) in acc.iter().enumerate() {
        flat[4 * g..4 * g + 4].copy_from_slice(a);
    }
    let mut w = LANES;
    while w > 1 {
        w /= 2;
        for k in 0..w {
            flat[k] += flat[k + w];
        }
    }
    flat[0]
}

/// `out.len()` (1 to 4) dot products of one row of coefficients `c` with
/// windows of `x` at 0, `stride`, 2 `stride`, ... (outputs L apart share a
/// row; their inputs are M apart).
type DotMany = fn(&[f32], usize, &[f32], &mut [f32]);
type Dot1 = fn(&[f32], &[f32]) -> f32;

fn dot1_portable(x: &[f32], c: &[f32]) -> f32 {
    dot_body(x, c)
}

fn dots_portable(x: &[f32], stride: usize, c: &[f32], out: &mut [f32]) {
    let n = c.len();
    for (s, o) in out.iter_mut().enumerate() {
        *o = dot_body(&x[s * stride..][..n], c);
    }
}

#[cfg(target_arch = "x86_64")]
mod simd {
    //! [`super::dot_body`] in AVX2 registers: partial sums 8a..8a+7 in
    //! accumulator a (four of them). Multiplies and adds are separate
    //! instructions, and the final tree is the portable one, so the results
    //! are bit for bit the same. (AVX-512 would be faster still, but its
    //! intrinsics need Rust 1.89 and the crate's MSRV is 1.85.)
    use std::arch::x86_64::*;

    const _: () = assert!(super::LANES == 32);

    /// The tree: k += k + 16, k += k + 8 across the accumulators, then
    /// k += k + 4, 2, 1 within the 8 lanes left.
    ///
    /// # Safety
    /// AVX2.
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn reduce(a: [__m256; 4]) -> f32 {
        // SAFETY: AVX2 (these intrinsics are unsafe before Rust 1.87, safe
        // in an AVX2 function after).
        #[allow(unused_unsafe)]
        unsafe {
            let v8 = _mm256_add_ps(_mm256_add_ps(a[0], a[2]), _mm256_add_ps(a[1], a[3]));
            let v4 = _mm_add_ps(_mm256_castps256_ps128(v8), _mm256_extractf128_ps::<1>(v8));
            let v2 = _mm_add_ps(v4, _mm_movehl_ps(v4, v4));
            let v1 = _mm_add_ss(v2, _mm_shuffle_ps::<0b01>(v2, v2));
            _mm_cvtss_f32(v1)
        }
    }

    /// Dot products of `c` with `K` windows of `x`, `stride` apart.
    ///
    /// # Safety
    /// AVX2; `x` holds (K − 1) stride + len(c) samples; len(c) % 32 == 0.
    #[target_feature(enable = "avx2")]
    unsafe fn dots<const K: usize>(x: &[f32], stride: usize, c: &[f32]) -> [f32; K] {
        let n = c.len();
        debug_assert!(n % 32 == 0 && x.len() >= (K - 1) * stride + n);
        let (px, pc) = (x.as_ptr(), c.as_ptr());
        let mut out = [0.0f32; K];
        // SAFETY: AVX2; the loads read c[i..i + 32] and, for window s,
        // x[s stride + i..][..32] with i + 32 <= n, inside both slices.
        #[allow(unused_unsafe)]
        unsafe {
            let mut a = [[_mm256_setzero_ps(); 4]; K];
            let mut i = 0;
            while i < n {
                for q in 0..4 {
                    let cv = _mm256_loadu_ps(pc.add(i + 8 * q));
                    for (s, acc) in a.iter_mut().enumerate() {
                        let xv = _mm256_loadu_ps(px.add(s * stride + i + 8 * q));
                        acc[q] = _mm256_add_ps(acc[q], _mm256_mul_ps(xv, cv));
                    }
                }
                i += 32;
            }
            for (o, v) in out.iter_mut().zip(a) {
                *o = reduce(v);
            }
        }
        out
    }

    fn check(x: &[f32], stride: usize, c: &[f32], k: usize) {
        assert!(
            (1..=4).contains(&k) && c.len() % 32 == 0 && x.len() >= (k - 1) * stride + c.len(),
            "dot product out of bounds"
        );
    }

    pub fn dot1_avx2(x: &[f32], c: &[f32]) -> f32 {
        check(x, 0, c, 1);
        // SAFETY: chosen by pick_dots only when the CPU has AVX2; bounds checked.
        unsafe { dots::<1>(x, 0, c)[0] }
    }

    pub fn dots_avx2(x: &[f32], stride: usize, c: &[f32], out: &mut [f32]) {
        check(x, stride, c, out.len());
        // SAFETY: as in dot1_avx2. At most two at a time: more accumulators
        // would not fit in the 16 ymm registers.
        unsafe {
            match out.len() {
                1 => out[0] = dots::<1>(x, stride, c)[0],
                2 => out.copy_from_slice(&dots::<2>(x, stride, c)),
                3 => out.copy_from_slice(&dots::<3>(x, stride, c)),
                _ => {
                    out[..2].copy_from_slice(&dots::<2>(x, stride, c));
                    out[2..].copy_from_slice(&dots::<2>(&x[2 * stride..], stride, c));
                }
            }
        }
    }
}

/// The fastest dot products this CPU runs (all give the same bits).
fn pick_dots() -> (Dot1, DotMany) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            return (simd::dot1_avx2, simd::dots_avx2);
        }
    }
    (dot1_portable, dots_portable)
}

/// A band-limited resampler between two fixed rates: a Kaiser-windowed sinc
/// low-pass whose response is fixed in Hz relative to the lower Nyquist
/// rate (see the module docs), evaluated as a rational polyphase filter.
///
/// Output sample n is at time n / to_hz (the kernel is centred on the input
/// position n · from_hz / to_hz, found in integer arithmetic), the input is
/// zero before its start and after its end, and the output holds
/// ceil(len · to_hz / from_hz) samples. The same rates give a copy.
pub struct SignalResampler {
    stream: StreamResampler,
    out: Vec<f32>,
}

impl SignalResampler {
    pub fn new(from_hz: u32, to_hz: u32) -> Result<Self, AudioError> {
        Ok(Self { stream: StreamResampler::new(from_hz, to_hz)?, out: Vec::new() })
    }

    /// Resamples `input` (at `from_hz`) and returns the samples at `to_hz`.
    /// The returned slice is valid until the next call.
    pub fn process(&mut self, input: &[f32]) -> Result<&[f32], AudioError> {
        self.stream.reset();
        self.out.clear();
        self.out.reserve(output_len(input.len() as u64, self.stream.kernel.l, self.stream.kernel.m) as usize);
        self.stream.push(input, &mut self.out)?;
        self.stream.finish(&mut self.out)?;
        Ok(&self.out)
    }
}

/// ceil(len · L / M).
fn output_len(len: u64, l: u64, m: u64) -> u64 {
    (len as u128 * l as u128).div_ceil(m as u128) as u64
}

/// [`SignalResampler`] over a stream: input pushed in blocks of any size
/// gives, concatenated, exactly (bit for bit) what
/// [`SignalResampler::process`] gives on the whole input at once (which is
/// this, pushed once and finished). Each output sample is computed, in the
/// same order of operations, as soon as the input its kernel covers has
/// arrived. Memory: the kernel's coefficients and a history of one kernel
/// length plus 8192 samples.
pub struct StreamResampler {
    kernel: std::sync::Arc<Kernel>,
    /// Input samples from absolute index `hist_start` on (negative indices
    /// are the zeros before the start).
    hist: Vec<f32>,
    hist_start: i64,
    input_frames: u64,
    /// The next output, `next_n`, sits at input position `next_i` +
    /// `next_phi` / L.
    next_n: u64,
    next_i: u64,
    next_phi: u64,
    finished: bool,
}

impl StreamResampler {
    pub fn new(from_hz: u32, to_hz: u32) -> Result<Self, AudioError> {
        let kernel = Kernel::shared(from_hz, to_hz)?;
        let mut s = Self { kernel, hist: Vec::new(), hist_start: 0, input_frames: 0, next_n: 0, next_i: 0, next_phi: 0, finished: false };
        s.reset();
        Ok(s)
    }

    /// Back to the start of a new stream.
    fn reset(&mut self) {
        let lead = (self.kernel.taps / 2).saturating_sub(1);
        self.hist.clear();
        self.hist.resize(lead, 0.0);
        self.hist_start = -(lead as i64);
        self.input_frames = 0;
        self.next_n = 0;
        self.next_i = 0;
        self.next_phi = 0;
        self.finished = false;
    }

    /// Input frames pushed so far.
    pub fn input_frames(&self) -> u64 {
        self.input_frames
    }

    /// Resamples `input` (the next samples of the stream), appending what is
    /// ready to `out`.
    pub fn push(&mut self, input: &[f32], out: &mut Vec<f32>) -> Result<(), AudioError> {
        if self.finished {
            let (from_hz, to_hz) = (self.kernel.from_hz, self.kernel.to_hz);
            return Err(AudioError::Resample { from_hz, to_hz, reason: "input pushed after the end of the stream".into() });
        }
        if matches!(self.kernel.coefs, Taps::Copy) {
            self.input_frames += input.len() as u64;
            out.extend_from_slice(input);
            return Ok(());
        }
        for piece in input.chunks(FEED) {
            self.hist.extend_from_slice(piece);
            self.input_frames += piece.len() as u64;
            self.run(self.input_frames, out);
        }
        Ok(())
    }

    /// Ends the stream: appends the rest of the output to `out`.
    pub fn finish(&mut self, out: &mut Vec<f32>) -> Result<(), AudioError> {
        if self.finished || matches!(self.kernel.coefs, Taps::Copy) {
            self.finished = true;
            return Ok(());
        }
        self.finished = true;
        // Zeros after the end, as far as the last output's kernel reaches.
        let half = self.kernel.taps / 2;
        self.hist.resize(self.hist.len() + half, 0.0);
        self.run(self.input_frames + half as u64, out);
        Ok(())
    }

    /// Appends every output whose kernel ends before input index `avail`
    /// and whose position is before the end of the input (n · M < len · L:
    /// ceil(len · L / M) outputs in all), then drops the history no later
    /// output needs. The outputs are computed phase by phase (outputs L
    /// apart share a row of coefficients, at inputs M apart), so that a row
    /// stays in the L1 cache for all the outputs of the block that use it;
    /// each output is the same dot product, whatever the order.
    fn run(&mut self, avail: u64, out: &mut Vec<f32>) {
        let k = &self.kernel;
        let half = (k.taps / 2) as u64;
        // Output n is ready when i_n = floor(n M / L) <= lim.
        if self.input_frames == 0 || avail <= half {
            return;
        }
        let lim = (avail - half - 1).min(self.input_frames - 1);
        let n_end = ((lim as u128 + 1) * k.l as u128).div_ceil(k.m as u128) as u64;
        let count = n_end.saturating_sub(self.next_n) as usize;
        if count > 0 {
            let base = out.len();
            out.resize(base + count, 0.0);
            let dst = &mut out[base..];
            let (step_i, step_phi) = (k.m / k.l, k.m % k.l);
            let (mut i, mut phi) = (self.next_i, self.next_phi);
            let offset = half as i64 - 1 + self.hist_start;
            let (l, m) = (k.l as usize, k.m as usize);
            for first_of_phase in 0..count.min(l) {
                let outputs = (count - first_of_phase).div_ceil(l);
                let mut at = (i as i64 - offset) as usize;
                let mut done = 0;
                while done < outputs {
                    // Up to four outputs of this phase at a time, sharing the row's loads.
                    let group = (outputs - done).min(4);
                    let mut y = [0.0f32; 4];
                    let x = &self.hist[at..at + (group - 1) * m + k.taps];
                    match &k.coefs {
                        Taps::Table(rows) => (k.dots)(x, m, &rows[phi as usize * k.taps..][..k.taps], &mut y[..group]),
                        _ => {
                            for (s, v) in y[..group].iter_mut().enumerate() {
                                *v = k.output(&x[s * m..][..k.taps], phi);
                            }
                        }
                    }
                    for (s, &v) in y[..group].iter().enumerate() {
                        dst[first_of_phase + (done + s) * l] = v;
                    }
                    done += group;
                    at += group * m;
                }
                i += step_i;
                phi += step_phi;
                if phi >= k.l {
                    phi -= k.l;
                    i += 1;
                }
            }
            self.next_n = n_end;
            let pos = n_end as u128 * k.m as u128;
            (self.next_i, self.next_phi) = ((pos / k.l as u128) as u64, (pos % k.l as u128) as u64);
        }
        let keep_from = (self.next_i as i64 - half as i64 + 1).max(self.hist_start);
        let drop = ((keep_from - self.hist_start) as usize).min(self.hist.len());
        self.hist.drain(..drop);
        self.hist_start += drop as i64;
    }
}

/// Resamples a whole signal to `to_hz` (a no-op copy when the rates match).
pub fn resample(signal: &Signal, to_hz: u32) -> Result<Signal, AudioError> {
    // What SignalResampler::process does, into a vector of our own.
    let mut stream = StreamResampler::new(signal.sample_rate_hz, to_hz)?;
    let k = &stream.kernel;
    let mut out = Vec::with_capacity(output_len(signal.samples.len() as u64, k.l, k.m) as usize);
    stream.push(&signal.samples, &mut out)?;
    stream.finish(&mut out)?;
    Ok(Signal { samples: out, sample_rate_hz: to_hz })
}

/// A deterministic speech-like test signal for tests and benchmarks (not
/// speech, and not the demo corpus's synthesizer): a glottal pulse train with a
/// wandering F0 through five resonators whose frequencies drift like
/// formants, with noise bursts standing in for fricatives.
pub fn speechlike(secs: f64, rate_hz: u32) -> Signal {
    let n = (secs * rate_hz as f64) as usize;
    let fs = rate_hz as f64;
    let mut state = 0x2545F4914F6CDD1Du64;
    let mut noise = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let mut phase = 0.0f64;
    let mut res = [[0.0f64; 2]; 5];
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        let t = i as f64 / fs;
        let f0 = 115.0 + 20.0 * (2.0 * std::f64::consts::PI * 0.7 * t).sin();
        phase += f0 / fs;
        let pulse = if phase >= 1.0 {
            phase -= 1.0;
            1.0
        } else {
            0.0
        };
        // 3 "syllables" per second: voiced, then a short noisy stretch.
        let syl = (t * 3.0).fract();
        let voiced = syl < 0.75;
        let mut x = if voiced { pulse } else { 0.3 * noise() };
        let slow = |rate: f64, ph: f64| (2.0 * std::f64::consts::PI * rate * t + ph).sin();
        let formants = [
            (600.0 + 250.0 * slow(1.3, 0.0), 80.0),
            (1500.0 + 500.0 * slow(0.9, 1.0), 100.0),
            (2500.0 + 300.0 * slow(0.5, 2.0), 150.0),
            (3500.0, 200.0),
            (4500.0, 250.0),
        ];
        for (k, &(f, bw)) in formants.iter().enumerate() {
            let r = (-std::f64::consts::PI * bw / fs).exp();
            let c = 2.0 * r * (2.0 * std::f64::consts::PI * f / fs).cos();
            let y = (1.0 - r) * x + c * res[k][0] - r * r * res[k][1];
            res[k][1] = res[k][0];
            res[k][0] = y;
            x = y;
        }
        out.push(x as f32);
    }
    let peak = out.iter().fold(0.0f32, |m, v| m.max(v.abs())).max(1e-9);
    for v in &mut out {
        *v *= 0.5 / peak;
    }
    Signal::new(out, rate_hz)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tone(freq_hz: f64, rate_hz: u32, secs: f64) -> Vec<f32> {
        let n = (secs * rate_hz as f64) as usize;
        (0..n).map(|i| (0.5 * (2.0 * std::f64::consts::PI * freq_hz * i as f64 / rate_hz as f64).sin()) as f32).collect()
    }

    /// Amplitude of a sinusoid at `freq_hz` by least-squares fit (sin + cos).
    fn amplitude(x: &[f32], freq_hz: f64, rate_hz: u32) -> f64 {
        let (mut ss, mut sc, mut cc, mut xs, mut xc) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for (i, &v) in x.iter().enumerate() {
            let w = 2.0 * std::f64::consts::PI * freq_hz * i as f64 / rate_hz as f64;
            let (s, c) = w.sin_cos();
            ss += s * s;
            sc += s * c;
            cc += c * c;
            xs += v as f64 * s;
            xc += v as f64 * c;
        }
        let det = ss * cc - sc * sc;
        let a = (xs * cc - xc * sc) / det;
        let b = (xc * ss - xs * sc) / det;
        (a * a + b * b).sqrt()
    }

    fn rms(x: &[f32]) -> f64 {
        (x.iter().map(|&v| (v as f64).powi(2)).sum::<f64>() / x.len() as f64).sqrt()
    }

    /// The vector dot products are the portable one, bit for bit.
    #[test]
    fn dot_products_agree_bit_for_bit() {
        let x: Vec<f32> = speechlike(0.5, 16_000).samples;
        let c: Vec<f32> = (0..1120).map(|i| ((i as f32) * 0.37).sin() / (1.0 + i as f32)).collect();
        let (dot1, dots) = pick_dots();
        for n in [32, 64, 512, 1120] {
            for (off, stride) in [(0, 0), (1, 1), (7, 735), (100, 400), (3, 1200)] {
                let (xs, cs) = (&x[off..off + 3 * stride + n], &c[..n]);
                let p = dot1_portable(&xs[..n], cs);
                let exact: f64 = xs.iter().zip(cs).map(|(&a, &b)| a as f64 * b as f64).sum();
                assert!((p as f64 - exact).abs() < 1e-5, "{p} vs {exact}");
                assert_eq!(dot1(&xs[..n], cs).to_bits(), p.to_bits(), "n {n}");
                for k in 1..=4 {
                    let (mut want, mut got) = ([0.0f32; 4], [0.0f32; 4]);
                    dots_portable(xs, stride, cs, &mut want[..k]);
                    dots(xs, stride, cs, &mut got[..k]);
                    assert_eq!(want.map(f32::to_bits), got.map(f32::to_bits), "n {n} stride {stride} k {k}");
                    assert_eq!(want[0].to_bits(), p.to_bits());
                    #[cfg(target_arch = "x86_64")]
                    if std::arch::is_x86_feature_detected!("avx2") {
                        assert_eq!(simd::dot1_avx2(&xs[..n], cs).to_bits(), p.to_bits(), "avx2, n {n}");
                        simd::dots_avx2(xs, stride, cs, &mut got[..k]);
                        assert_eq!(want.map(f32::to_bits), got.map(f32::to_bits), "avx2, n {n} stride {stride} k {k}");
                    }
                }
            }
        }
    }

    /// Every rate the tests take to 8040 Hz, and a few the other way.
    const RATES: [u32; 7] = [11_025, 16_000, 22_050, 32_000, 44_100, 48_000, 96_000];

    /// Level (dB re an amplitude of 0.5) of what comes out of the resampler
    /// for a tone of amplitude 0.5 at `freq_hz`, by RMS over the output
    /// without its first and last 0.1 s (the kernel's reach into the zero
    /// padding is < 0.07 s at every rate here).
    fn tone_level_db(freq_hz: f64, from: u32, to: u32) -> f64 {
        let y = resample(&Signal::new(tone(freq_hz, from, 1.5), from), to).unwrap();
        let edge = (0.1 * to as f64) as usize;
        let core = &y.samples[edge..y.samples.len() - edge];
        20.0 * (rms(core) * 2f64.sqrt() / 0.5).log10()
    }

    /// |H_φ(f)| of every polyphase row (or interpolation row) at `f_hz`:
    /// the gain each output phase gives a tone, from the f32 coefficients
    /// the resampler uses. Returns (min, max) over the rows.
    fn row_gains(k: &Kernel, f_hz: f64) -> (f64, f64) {
        let (rows, count) = match &k.coefs {
            Taps::Table(r) => (r, k.l as usize),
            Taps::Interp(r) => (r, INTERP_STEPS as usize + 1),
            Taps::Copy => return (1.0, 1.0),
        };
        let w = 2.0 * std::f64::consts::PI * f_hz / k.from_hz as f64;
        let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
        let e: Vec<(f64, f64)> = (0..k.taps).map(|j| (w * j as f64).sin_cos()).collect();
        for row in rows.chunks_exact(k.taps).take(count) {
            let (mut re, mut im) = (0.0, 0.0);
            for (&c, &(s, co)) in row.iter().zip(&e) {
                re += c as f64 * co;
                im += c as f64 * s;
            }
            let g = (re * re + im * im).sqrt();
            lo = lo.min(g);
            hi = hi.max(g);
        }
        (lo, hi)
    }

    fn db(g: f64) -> f64 {
        20.0 * g.log10()
    }

    /// The kernel meets its spec on every phase: passband ripple within
    /// ±0.002 dB up to 0.945 × the lower Nyquist rate and, going down,
    /// ≥ 80 dB attenuation from 1.055 × it to the input's Nyquist rate
    /// (every frequency whose alias can land in the output band), from the
    /// f32 coefficients themselves. The highest sidelobe is the first, just
    /// past the stopband edge: the grid is dense there (0.5 Hz).
    #[test]
    fn kernel_meets_its_spec_on_every_phase() {
        for (from, to) in RATES.iter().map(|&f| (f, 8040)).chain([(8000, 8040), (4000, 8040), (44_099, 8040)]) {
            let k = Kernel::new(from, to).unwrap();
            let nyq = from.min(to) as f64 / 2.0;
            let (mut pass_lo, mut pass_hi) = (f64::INFINITY, 0.0f64);
            for i in 0..=100 {
                let (lo, hi) = row_gains(&k, RESAMPLE_PASS_EDGE * nyq * i as f64 / 100.0);
                pass_lo = pass_lo.min(lo);
                pass_hi = pass_hi.max(hi);
            }
            let mut stop = 0.0f64;
            if from > to {
                let (f0, f1) = (RESAMPLE_STOP_EDGE * nyq, from as f64 / 2.0);
                let near = (0..1000).map(|i| f0 + 0.5 * i as f64);
                let far = (0..).map(|i| f0 + 500.0 + 10.0 * i as f64).take_while(|&f| f <= f1);
                for f in near.filter(|&f| f <= f1).chain(far) {
                    stop = stop.max(row_gains(&k, f).1);
                }
            }
            eprintln!(
                "{from} -> {to}: {} taps, L = {}, {}: passband {:+.5} .. {:+.5} dB, stopband {:.2} dB",
                k.taps,
                k.l,
                if matches!(k.coefs, Taps::Table(_)) { "table" } else { "interp" },
                db(pass_lo),
                db(pass_hi),
                db(stop)
            );
            assert!(db(pass_lo) > -0.002 && db(pass_hi) < 0.002, "{from}: passband {} .. {} dB", db(pass_lo), db(pass_hi));
            assert!(db(stop) < -RESAMPLE_STOP_DB, "{from}: stopband only {} dB", db(stop));
        }
    }

    /// Tones of amplitude 0.5 in the passband keep their level (±0.05 dB)
    /// from every rate; tones past the stopband edge leave nothing above
    /// −80 dB (aliased anywhere).
    #[test]
    fn tones_keep_their_level_from_every_rate() {
        for from in RATES {
            for f in [1000.0, 3500.0, 3800.0] {
                let l = tone_level_db(f, from, 8040);
                eprintln!("{from} -> 8040: {f} Hz at {l:+.4} dB");
                assert!(l.abs() < 0.05, "{from} Hz: {f} Hz tone at {l:+.4} dB");
            }
            for f in [4300.0, 5000.0] {
                let l = tone_level_db(f, from, 8040);
                eprintln!("{from} -> 8040: {f} Hz at {l:.1} dB");
                assert!(l < -80.0, "{from} Hz: {f} Hz tone only {l:.1} dB down");
            }
        }
    }

    /// A Gaussian pulse (σ = 1 ms: its spectrum is e^−285 down at 3.8 kHz,
    /// so it is band-limited for all purposes) centred off the sample grid
    /// comes out as the same pulse sampled at n / to_hz: in place, at full
    /// height. The same holds for a tone's phase.
    #[test]
    fn pulse_and_tone_phase_match_the_analytic_signal_at_the_output_times() {
        let pulse = |t: f64| 0.5 * (-(t - 0.312_345_6f64).powi(2) / (2.0 * 1e-3f64.powi(2))).exp();
        let sine = |t: f64| 0.5 * (2.0 * std::f64::consts::PI * 3_300.0 * t + 0.7).sin();
        for (from, to) in RATES.iter().map(|&f| (f, 8040)).chain([(44_099, 8040), (8000, 8040)]) {
            for (name, s, tol) in [("pulse", &pulse as &dyn Fn(f64) -> f64, 1e-4), ("3.3 kHz tone", &sine, 2e-4)] {
                let n = (0.6 * from as f64) as usize;
                let x: Vec<f32> = (0..n).map(|i| s(i as f64 / from as f64) as f32).collect();
                let y = resample(&Signal::new(x, from), to).unwrap().samples;
                let edge = (0.1 * to as f64) as usize;
                let worst = (edge..y.len() - edge)
                    .map(|k| (y[k] as f64 - s(k as f64 / to as f64)).abs())
                    .fold(0.0f64, f64::max);
                assert!(worst < tol, "{from} -> {to}: {name} off by {worst:.2e}");
            }
        }
    }

    /// An impulse at an input sample that falls on an output time comes out
    /// at that output sample, with the kernel's centre (min/from) there and
    /// symmetric tails.
    #[test]
    fn impulse_stays_in_place() {
        for from in [44_100u32, 16_000, 48_000] {
            let k = Kernel::new(from, 8040).unwrap();
            // Input sample 3M is at output time 3L.
            let at = 3 * k.m as usize;
            let mut x = vec![0.0f32; at * 2];
            x[at] = 1.0;
            let y = resample(&Signal::new(x, from), 8040).unwrap().samples;
            let peak = y.iter().enumerate().max_by(|a, b| a.1.abs().total_cmp(&b.1.abs())).unwrap().0;
            assert_eq!(peak, 3 * k.l as usize, "{from} Hz");
            assert!((y[peak] as f64 - 8040.0 / from as f64).abs() < 1e-6, "{from} Hz: centre {}", y[peak]);
            for d in 1..20 {
                assert!((y[peak - d] - y[peak + d]).abs() < 1e-7, "{from} Hz: asymmetric at ±{d}");
            }
        }
    }

    /// ceil(len · to / from) samples, at lengths around the kernel's and the
    /// feed's sizes, for empty and one-sample input, both ways.
    #[test]
    fn output_length_is_ceil_len_times_ratio() {
        for (from, to) in [(44_100u32, 8040u32), (16_000, 8040), (96_000, 8040), (8000, 8040), (4000, 8040), (44_099, 8040), (8040, 8040)] {
            let taps = Kernel::new(from, to).unwrap().taps.max(LANES);
            for len in [0, 1, 2, 3, taps - 1, taps, taps + 1, FEED - 1, FEED, FEED + 1, 2 * FEED + taps, 44_101] {
                let y = SignalResampler::new(from, to).unwrap().process(&vec![0.1f32; len]).unwrap().len();
                assert_eq!(y as u64, (len as u64 * to as u64).div_ceil(from as u64), "{from} -> {to}, len {len}");
            }
        }
    }

    /// Pushed in blocks of any size, the stream gives exactly the batch
    /// output, at every length around the kernel and feed sizes.
    #[test]
    fn stream_resampler_matches_batch_bit_for_bit() {
        let src = speechlike(1.4, 16_000);
        for (from, to) in [(16_000u32, 8040u32), (44_100, 8040), (8040, 8040), (8000, 8040), (44_099, 8040), (4000, 8040)] {
            let taps = Kernel::new(from, to).unwrap().taps.max(LANES);
            for len in [0, 1, 100, taps - 1, taps + 1, FEED - 1, FEED, FEED + 1, 2 * FEED + 7, src.samples.len()] {
                let input = &src.samples[..len.min(src.samples.len())];
                let mut batch_r = SignalResampler::new(from, to).unwrap();
                let batch = batch_r.process(input).unwrap().to_vec();
                // A second call on the same resampler starts afresh.
                assert_eq!(batch_r.process(input).unwrap(), &batch[..]);
                for block in [1usize, 333, 4096, 4101, 100_000] {
                    let mut s = StreamResampler::new(from, to).unwrap();
                    let mut out = Vec::new();
                    for b in input.chunks(block) {
                        s.push(b, &mut out).unwrap();
                        // Memory: at most one kernel plus a feed of history.
                        assert!(s.hist.len() <= s.kernel.taps + FEED, "{from}->{to}: history of {}", s.hist.len());
                    }
                    s.finish(&mut out).unwrap();
                    assert_eq!(s.input_frames(), input.len() as u64);
                    assert_eq!(out.len(), batch.len(), "{from}->{to} len {len} block {block}");
                    assert!(out.iter().zip(&batch).all(|(a, b)| a.to_bits() == b.to_bits()), "{from}->{to} len {len} block {block}");
                    assert!(s.push(&[0.0], &mut out).is_err(), "push after finish");
                    assert!(s.kernel.coefficient_count() <= TABLE_MAX_COEFS as usize);
                }
            }
        }
    }

    /// Upsampling keeps a tone below the lower Nyquist rate, and its image
    /// above the input's Nyquist rate is removed.
    #[test]
    fn upsampling_keeps_tones_below_the_lower_nyquist() {
        for (from, f) in [(8000u32, 1000.0), (8000, 3500.0), (4000, 1000.0), (4000, 1800.0)] {
            let l = tone_level_db(f, from, 8040);
            assert!(l.abs() < 0.05, "{from} -> 8040: {f} Hz at {l:+.4} dB");
            // What is left after the tone itself (its image at from − f).
            let y = resample(&Signal::new(tone(f, from, 1.5), from), 8040).unwrap().samples;
            let core = &y[804..y.len() - 804];
            let a = amplitude(core, f, 8040);
            let rest: Vec<f32> = core
                .iter()
                .enumerate()
                .map(|(i, &v)| v - (0.5 * (2.0 * std::f64::consts::PI * f * (i + 804) as f64 / 8040.0).sin()) as f32)
                .collect();
            let rest_db = 20.0 * (rms(&rest) * 2f64.sqrt() / 0.5).log10();
            assert!((a - 0.5).abs() < 0.5 * 0.006, "{from}: amplitude {a}");
            assert!(rest_db < -70.0, "{from} -> 8040: {f} Hz leaves {rest_db:.1} dB");
        }
    }

    #[test]
    fn bad_rates_are_errors() {
        assert!(matches!(SignalResampler::new(0, 8040), Err(AudioError::Resample { .. })));
        assert!(matches!(StreamResampler::new(44_100, 0), Err(AudioError::Resample { .. })));
        // A kernel of millions of taps is refused rather than allocated.
        assert!(matches!(SignalResampler::new(4_000_000_000, 1), Err(AudioError::Resample { .. })));
    }
}
