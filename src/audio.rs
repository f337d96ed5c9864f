//! WAV decoding (hound), channel choice and band-limited resampling (rubato).
//!
//! Everything downstream sees a [`Signal`]: mono `f32` samples in [-1, 1] (for
//! integer PCM; float PCM is passed through as written) at `sample_rate_hz`.

use std::io::Read;
use std::path::{Path, PathBuf};

use rubato::audioadapter_buffers::direct::InterleavedSlice;
use rubato::{Fft, FixedSync, Resampler};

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

/// Reads one channel (`channel`, counting from 0) of a PCM WAV file.
///
/// 8, 16, 24 and 32-bit integer PCM are scaled to [-1, 1) by 2^(bits-1);
/// 32-bit float PCM is taken as is. NaN or Inf samples, a 0 Hz rate, a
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
    let mut samples = Vec::with_capacity((blocks.declared_frames() as usize).min(1 << 24));
    while blocks.next_block(&mut samples, 1 << 16)? > 0 {}
    if samples.is_empty() {
        return Err(AudioError::Empty { path: path.to_owned() });
    }
    Ok(Signal { samples, sample_rate_hz: blocks.sample_rate_hz() })
}

/// One channel of a WAV file, read block by block (for inputs too long to
/// hold in memory), with [`read_wav`]'s checks.
pub struct WavBlocks<R: Read> {
    reader: hound::WavReader<R>,
    path: std::path::PathBuf,
    channel: usize,
    channels: usize,
    format: hound::SampleFormat,
    scale: f64,
    declared_frames: u64,
    /// Interleaved samples consumed so far.
    index: u64,
    finished: bool,
}

impl WavBlocks<std::io::BufReader<std::fs::File>> {
    pub fn open(path: &Path, channel: usize) -> Result<Self, AudioError> {
        let file = std::fs::File::open(path).map_err(|error| AudioError::Open { path: path.to_owned(), error })?;
        Self::new(std::io::BufReader::new(file), path, channel)
    }
}

impl<R: Read> WavBlocks<R> {
    pub fn new(reader: R, path: &Path, channel: usize) -> Result<Self, AudioError> {
        let fmt_err = |e: hound::Error| AudioError::Format { path: path.to_owned(), reason: e.to_string() };
        let reader = hound::WavReader::new(reader).map_err(fmt_err)?;
        let spec = reader.spec();
        if spec.sample_rate == 0 {
            return Err(AudioError::ZeroRate { path: path.to_owned() });
        }
        if spec.channels == 0 {
            return Err(AudioError::Format { path: path.to_owned(), reason: "0 channels".into() });
        }
        if channel >= spec.channels as usize {
            return Err(AudioError::Channel { path: path.to_owned(), channel, channels: spec.channels });
        }
        let scale = match (spec.sample_format, spec.bits_per_sample) {
            (hound::SampleFormat::Float, 32) => 1.0,
            (hound::SampleFormat::Int, bits @ (8 | 16 | 24 | 32)) => 1.0 / (1u64 << (bits - 1)) as f64,
            (hound::SampleFormat::Float, bits) => {
                return Err(AudioError::Unsupported { path: path.to_owned(), bits, kind: "float" });
            }
            (hound::SampleFormat::Int, bits) => {
                return Err(AudioError::Unsupported { path: path.to_owned(), bits, kind: "integer" });
            }
        };
        let declared_frames = reader.duration() as u64;
        Ok(Self {
            reader,
            path: path.to_owned(),
            channel,
            channels: spec.channels as usize,
            format: spec.sample_format,
            scale,
            declared_frames,
            index: 0,
            finished: false,
        })
    }

    pub fn sample_rate_hz(&self) -> u32 {
        self.reader.spec().sample_rate
    }

    /// Sample frames the header declares.
    pub fn declared_frames(&self) -> u64 {
        self.declared_frames
    }

    /// Duration the header declares (s).
    pub fn declared_secs(&self) -> f64 {
        self.declared_frames as f64 / self.sample_rate_hz() as f64
    }

    /// Appends up to `frames` samples of the channel to `out`; returns how
    /// many (0 at the end). A data chunk shorter than declared is an error.
    pub fn next_block(&mut self, out: &mut Vec<f32>, frames: usize) -> Result<usize, AudioError> {
        if self.finished {
            return Ok(0);
        }
        let path = &self.path;
        let fmt_err = |e: hound::Error| AudioError::Format { path: path.clone(), reason: e.to_string() };
        // hound reports a data chunk that ends early as "Failed to read
        // enough bytes" (or an EOF I/O error); that is a truncation.
        let truncated = |e: &hound::Error| match e {
            hound::Error::IoError(io) => {
                io.kind() == std::io::ErrorKind::UnexpectedEof || io.to_string().contains("enough bytes")
            }
            hound::Error::FormatError(m) => m.contains("enough bytes"),
            _ => false,
        };
        let channels = self.channels as u64;
        let want = frames as u64 * channels;
        let start = out.len();
        let mut taken = 0u64;
        let mut ended = false;
        macro_rules! pump {
            ($ty:ty, $conv:expr) => {{
                let mut it = self.reader.samples::<$ty>();
                while taken < want {
                    match it.next() {
                        None => {
                            ended = true;
                            break;
                        }
                        Some(Err(e)) if truncated(&e) => {
                            ended = true;
                            break;
                        }
                        Some(Err(e)) => return Err(fmt_err(e)),
                        Some(Ok(raw)) => {
                            let i = self.index;
                            self.index += 1;
                            taken += 1;
                            if (i % channels) as usize == self.channel {
                                let v: f32 = $conv(raw);
                                if !v.is_finite() {
                                    return Err(AudioError::NonFinite {
                                        path: path.clone(),
                                        index: i / channels,
                                        channel: self.channel as u16,
                                        value: v,
                                    });
                                }
                                out.push(v);
                            }
                        }
                    }
                }
            }};
        }
        let scale = self.scale;
        match self.format {
            hound::SampleFormat::Float => pump!(f32, |v: f32| v),
            hound::SampleFormat::Int => pump!(i32, |v: i32| (v as f64 * scale) as f32),
        }
        if ended {
            self.finished = true;
            let read = self.index / channels;
            if read < self.declared_frames {
                return Err(AudioError::Truncated { path: path.clone(), declared: self.declared_frames, read });
            }
        }
        Ok(out.len() - start)
    }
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

/// A band-limited resampler between two fixed rates (rubato's synchronous
/// FFT resampler, Blackman-Harris anti-aliasing window).
///
/// The output is aligned with the input (rubato's start-up delay is trimmed),
/// so output sample n is at time n / to_hz, and holds
/// ceil(len · to_hz / from_hz) samples.
pub struct SignalResampler {
    from_hz: u32,
    to_hz: u32,
    inner: Option<Fft<f32>>,
    out: Vec<f32>,
}

impl SignalResampler {
    /// Chunk size in input frames; a few thousand keeps the FFTs efficient.
    const CHUNK: usize = 4096;

    pub fn new(from_hz: u32, to_hz: u32) -> Result<Self, AudioError> {
        if from_hz == 0 || to_hz == 0 {
            return Err(AudioError::Resample { from_hz, to_hz, reason: "rates must be positive".into() });
        }
        let inner = if from_hz == to_hz {
            None
        } else {
            Some(
                Fft::<f32>::new(from_hz as usize, to_hz as usize, Self::CHUNK, 1, FixedSync::Input)
                    .map_err(|e| AudioError::Resample { from_hz, to_hz, reason: e.to_string() })?,
            )
        };
        Ok(Self { from_hz, to_hz, inner, out: Vec::new() })
    }

    /// Resamples `input` (at `from_hz`) and returns the samples at `to_hz`.
    /// The returned slice is valid until the next call.
    pub fn process(&mut self, input: &[f32]) -> Result<&[f32], AudioError> {
        let Some(inner) = self.inner.as_mut() else {
            self.out.clear();
            self.out.extend_from_slice(input);
            return Ok(&self.out);
        };
        let (from_hz, to_hz) = (self.from_hz, self.to_hz);
        let err = |e: &dyn std::fmt::Display| AudioError::Resample { from_hz, to_hz, reason: e.to_string() };
        inner.reset();
        let needed = inner.process_all_needed_output_len(input.len());
        self.out.clear();
        self.out.resize(needed, 0.0);
        let adapter_in = InterleavedSlice::new(input, 1, input.len()).map_err(|e| err(&e))?;
        let mut adapter_out = InterleavedSlice::new_mut(&mut self.out, 1, needed).map_err(|e| err(&e))?;
        let (_, produced) = inner
            .process_all_into_buffer(&adapter_in, &mut adapter_out, input.len(), None)
            .map_err(|e| err(&e))?;
        // rubato sizes the output as ceil(ratio · len) in floating point, which
        // can round one sample long; the exact length is ceil(len · to / from).
        let exact = (input.len() as u128 * to_hz as u128).div_ceil(from_hz as u128) as usize;
        self.out.truncate(produced.min(exact));
        Ok(&self.out)
    }
}

/// [`SignalResampler`] over a stream: input pushed in blocks of any size
/// gives, concatenated, exactly (bit for bit) what [`SignalResampler::process`]
/// gives on the whole input at once. It replays rubato's `process_all`
/// schedule: full chunks while more than one chunk is pending, then the rest
/// as a partial chunk at [`finish`](Self::finish), then zeros until the
/// output is long enough; the start-up delay is dropped and the output cut
/// to ceil(len · to_hz / from_hz). Memory: one chunk of input and output.
pub struct StreamResampler {
    from_hz: u32,
    to_hz: u32,
    inner: Option<Fft<f32>>,
    pending: Vec<f32>,
    scratch: Vec<f32>,
    to_skip: usize,
    input_frames: u64,
    emitted: u64,
}

impl StreamResampler {
    pub fn new(from_hz: u32, to_hz: u32) -> Result<Self, AudioError> {
        let inner = SignalResampler::new(from_hz, to_hz)?.inner;
        let to_skip = inner.as_ref().map_or(0, |r| r.output_delay());
        Ok(Self { from_hz, to_hz, inner, pending: Vec::new(), scratch: Vec::new(), to_skip, input_frames: 0, emitted: 0 })
    }

    /// Input frames pushed so far.
    pub fn input_frames(&self) -> u64 {
        self.input_frames
    }

    /// Resamples `input` (the next samples of the stream), appending what is
    /// ready to `out`.
    pub fn push(&mut self, input: &[f32], out: &mut Vec<f32>) -> Result<(), AudioError> {
        self.input_frames += input.len() as u64;
        if self.inner.is_none() {
            out.extend_from_slice(input);
            self.emitted += input.len() as u64;
            return Ok(());
        }
        self.pending.extend_from_slice(input);
        let chunk = SignalResampler::CHUNK;
        let mut start = 0;
        // As in process_all: a full chunk only while more than one is left.
        while self.pending.len() - start > chunk {
            let block = std::mem::take(&mut self.pending);
            let r = self.run(&block[start..start + chunk], None, out);
            self.pending = block;
            r?;
            start += chunk;
        }
        self.pending.drain(..start);
        Ok(())
    }

    /// Ends the stream: appends the rest of the output to `out`.
    pub fn finish(&mut self, out: &mut Vec<f32>) -> Result<(), AudioError> {
        let Some(inner) = self.inner.as_ref() else { return Ok(()) };
        let expected = (inner.resample_ratio() * self.input_frames as f64).ceil() as u64;
        let exact = (self.input_frames as u128 * self.to_hz as u128).div_ceil(self.from_hz as u128) as u64;
        let before = out.len();
        let emitted_before = self.emitted;
        if !self.pending.is_empty() {
            let block = std::mem::take(&mut self.pending);
            self.run(&block, Some(block.len()), out)?;
        }
        while self.emitted < expected {
            let before_pump = self.emitted;
            self.run(&[], Some(0), out)?;
            if self.emitted == before_pump && self.to_skip == 0 {
                break;
            }
        }
        // Cut to the exact length (only this call's output can be past it:
        // full chunks never reach the end of the input).
        let keep = expected.min(exact).saturating_sub(emitted_before) as usize;
        out.truncate(before + keep.min(out.len() - before));
        self.emitted = emitted_before + (out.len() - before) as u64;
        Ok(())
    }

    fn run(&mut self, input: &[f32], partial_len: Option<usize>, out: &mut Vec<f32>) -> Result<(), AudioError> {
        let (from_hz, to_hz) = (self.from_hz, self.to_hz);
        let err = |e: &dyn std::fmt::Display| AudioError::Resample { from_hz, to_hz, reason: e.to_string() };
        let inner = self.inner.as_mut().expect("only called when resampling");
        let max = inner.output_frames_max();
        self.scratch.resize(max, 0.0);
        let adapter_in = InterleavedSlice::new(input, 1, input.len()).map_err(|e| err(&e))?;
        let mut adapter_out = InterleavedSlice::new_mut(&mut self.scratch, 1, max).map_err(|e| err(&e))?;
        let indexing = rubato::Indexing { input_offset: 0, output_offset: 0, active_channels_mask: None, partial_len };
        let (_, produced) = inner.process_into_buffer(&adapter_in, &mut adapter_out, Some(&indexing)).map_err(|e| err(&e))?;
        let skip = self.to_skip.min(produced);
        self.to_skip -= skip;
        out.extend_from_slice(&self.scratch[skip..produced]);
        self.emitted += (produced - skip) as u64;
        Ok(())
    }
}

/// Resamples a whole signal to `to_hz` (a no-op copy when the rates match).
pub fn resample(signal: &Signal, to_hz: u32) -> Result<Signal, AudioError> {
    let mut r = SignalResampler::new(signal.sample_rate_hz, to_hz)?;
    let out = r.process(&signal.samples)?.to_vec();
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

    /// Pushed in blocks of any size, the stream gives exactly the batch
    /// output, at every length around the chunk size.
    #[test]
    fn stream_resampler_matches_batch_bit_for_bit() {
        let src = speechlike(1.4, 16_000);
        let chunk = SignalResampler::CHUNK;
        for (from, to) in [(16_000u32, 8040u32), (44_100, 8040), (8040, 8040), (8000, 8040)] {
            for len in [1, 100, chunk - 1, chunk, chunk + 1, 2 * chunk, 2 * chunk + 7, src.samples.len()] {
                let input = &src.samples[..len.min(src.samples.len())];
                let batch = SignalResampler::new(from, to).unwrap().process(input).unwrap().to_vec();
                for block in [1usize, 333, chunk, chunk + 5, 100_000] {
                    let mut s = StreamResampler::new(from, to).unwrap();
                    let mut out = Vec::new();
                    for b in input.chunks(block) {
                        s.push(b, &mut out).unwrap();
                    }
                    s.finish(&mut out).unwrap();
                    assert_eq!(out.len(), batch.len(), "{from}->{to} len {len} block {block}");
                    assert!(out.iter().zip(&batch).all(|(a, b)| a.to_bits() == b.to_bits()), "{from}->{to} len {len} block {block}");
                }
            }
        }
    }

    #[test]
    fn resampler_keeps_1khz_and_removes_5khz() {
        for from in [44_100u32, 16_000, 48_000, 22_050] {
            let pass = resample(&Signal::new(tone(1000.0, from, 2.0), from), 8040).unwrap();
            let stop = resample(&Signal::new(tone(5000.0, from, 2.0), from), 8040).unwrap();
            assert_eq!(pass.samples.len(), (2.0f64 * 8040.0).ceil() as usize);
            // Skip the edges (the filter's transient against the zero padding).
            let core = |x: &[f32]| x[400..x.len() - 400].to_vec();
            let a = amplitude(&core(&pass.samples), 1000.0, 8040);
            assert!((a - 0.5).abs() < 0.005, "{from} Hz: 1 kHz amplitude {a}");
            // Everything left of the 5 kHz tone (aliased anywhere) is at least 60 dB down.
            let left = rms(&core(&stop.samples)) * 2f64.sqrt();
            let db = 20.0 * (left / 0.5).log10();
            assert!(db < -60.0, "{from} Hz: 5 kHz tone only {db:.1} dB down");
        }
    }

    #[test]
    fn resampler_keeps_time_alignment() {
        // An impulse at 0.5 s must come out at 0.5 s (within one output sample).
        let from = 44_100;
        let mut x = vec![0.0f32; from as usize];
        x[from as usize / 2] = 1.0;
        let y = resample(&Signal::new(x, from), 8040).unwrap();
        let peak = y.samples.iter().enumerate().max_by(|a, b| a.1.abs().total_cmp(&b.1.abs())).unwrap().0;
        assert!((peak as i64 - 4020).abs() <= 1, "peak at {peak}");
    }
}
