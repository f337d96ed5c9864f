//! The front end over a WAV file read block by block, for inputs too long to
//! hold in memory (an hour of speech is 230 MB as f32 at 16 kHz; the
//! streaming front end holds a block of it).
//!
//! The result is exactly (bit for bit) that of [`super::features_of_wav`]:
//! the resampler computes each output sample as the batch resampler does,
//! once the input under its kernel has arrived ([`StreamResampler`]),
//! pre-emphasis carries its one sample of state across
//! blocks, and each frame is analysed once every sample it covers has
//! arrived (or the signal has ended, past which it is zero-padded as in the
//! batch path). Memory is bounded by the block size and one frame, whatever
//! the length of the input. With `deltas`, which look two frames ahead,
//! the per-frame features (not the audio) are held until the end.

use std::path::Path;

use super::{FeatureConfig, FeatureError, FeatureExtractor, FrameTimes, check_times};
use crate::audio::{AudioError, StreamResampler, WavBlocks};

/// Source sample frames read per block.
const BLOCK_FRAMES: usize = 1 << 16;

/// What [`stream_wav_features`] read and wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct StreamSummary {
    /// Feature column names.
    pub names: Vec<String>,
    /// Frames given to the sink.
    pub frames: usize,
    /// Of those, frames that needed a fallback (silence, near-singular).
    pub degenerate_frames: usize,
    /// The file's sample rate.
    pub source_rate_hz: u32,
    /// Sample frames read from the file.
    pub source_samples: u64,
}

/// Reads `path` (channel `channel`) in blocks and hands each frame's
/// features, in time order, to `sink(time_s, features)`: the front end of
/// [`super::features_of_wav`] in bounded memory. Fixed-rate frame times come
/// from the duration the header declares (a file whose data ends early is an
/// error, as in [`crate::audio::read_wav`]). An error from the sink stops
/// the stream and is returned.
pub fn stream_wav_features<E, F>(
    path: &Path,
    channel: usize,
    config: &FeatureConfig,
    times: &FrameTimes,
    mut sink: F,
) -> Result<StreamSummary, E>
where
    E: From<FeatureError>,
    F: FnMut(f64, &[f64]) -> Result<(), E>,
{
    config.validate()?;
    if let FrameTimes::Given(t) = times {
        check_times(t)?;
    }
    let mut blocks = WavBlocks::open(path, channel).map_err(FeatureError::from)?;
    let source_rate_hz = blocks.sample_rate_hz();
    let mut front = StreamFrontEnd::new(config, source_rate_hz, times.clone())?;
    // Unknown for a stream of unknown length: frames are then cut while the
    // audio lasts (each lies before the end of what has been read) and, at
    // the end, up to the duration read.
    front.duration_secs = blocks.declared_secs().unwrap_or(f64::INFINITY);
    let mut raw = Vec::with_capacity(BLOCK_FRAMES);
    loop {
        raw.clear();
        let n = blocks.next_block(&mut raw, BLOCK_FRAMES).map_err(FeatureError::from)?;
        if n == 0 {
            check_stream_length(path, front.source_samples(), source_rate_hz, config)?;
            return front.finish(&mut sink);
        }
        front.push(&raw, &mut sink)?;
    }
}

/// The front end fed block by block with one channel of samples at the
/// source rate, as they arrive (a file read in blocks, a microphone): the
/// streaming resampler, pre-emphasis with its one sample of state, and each
/// frame analysed as soon as every sample it covers has arrived. This is
/// the code [`stream_wav_features`] runs, so a stream pushed here gives the
/// features of [`super::features_of_wav`] bit for bit. With `deltas`, the
/// frames are held until [`finish`](Self::finish) (they look two frames ahead).
pub struct StreamFrontEnd {
    config: FeatureConfig,
    times: FrameTimes,
    /// Frames lie before it; infinite until the stream ends (or a file
    /// header declares it).
    duration_secs: f64,
    source_rate_hz: u32,
    resampler: StreamResampler,
    prev: f64,
    resampled: Vec<f32>,
    framer: Framer,
}

impl StreamFrontEnd {
    /// A front end for samples at `source_rate_hz`, framed at `times`.
    pub fn new(config: &FeatureConfig, source_rate_hz: u32, times: FrameTimes) -> Result<Self, FeatureError> {
        config.validate()?;
        if let FrameTimes::Given(t) = &times {
            check_times(t)?;
        }
        Ok(StreamFrontEnd {
            config: config.clone(),
            times,
            duration_secs: f64::INFINITY,
            source_rate_hz,
            resampler: StreamResampler::new(source_rate_hz, config.analysis_rate_hz)?,
            prev: 0.0,
            resampled: Vec::new(),
            framer: Framer::new(config)?,
        })
    }

    /// Source samples pushed so far.
    pub fn source_samples(&self) -> u64 {
        self.resampler.input_frames()
    }

    /// The source sample rate.
    pub fn source_rate_hz(&self) -> u32 {
        self.source_rate_hz
    }

    /// Frames analysed so far.
    pub fn frames(&self) -> usize {
        self.framer.next
    }

    /// Takes the next samples of the stream; every frame they complete goes
    /// to `sink` (held, with deltas).
    pub fn push<E, F>(&mut self, samples: &[f32], sink: &mut F) -> Result<(), E>
    where
        E: From<FeatureError>,
        F: FnMut(f64, &[f64]) -> Result<(), E>,
    {
        self.resampled.clear();
        self.resampler.push(samples, &mut self.resampled).map_err(FeatureError::from)?;
        self.take_resampled(false, sink)?;
        let (times, rate, duration) = (&self.times, self.config.frame_rate_hz, self.duration_secs);
        self.framer.drop_done(&|k| time_at(times, rate, duration, k));
        Ok(())
    }

    /// Ends the stream: the frames up to its end (zero-padded past it), then
    /// with deltas every held frame, go to `sink`.
    pub fn finish<E, F>(mut self, sink: &mut F) -> Result<StreamSummary, E>
    where
        E: From<FeatureError>,
        F: FnMut(f64, &[f64]) -> Result<(), E>,
    {
        let samples = self.resampler.input_frames();
        self.duration_secs = self.duration_secs.min(samples as f64 / self.source_rate_hz as f64);
        self.resampled.clear();
        self.resampler.finish(&mut self.resampled).map_err(FeatureError::from)?;
        self.take_resampled(true, sink)?;
        let (frames, degenerate_frames) = (self.framer.next, self.framer.degenerate);
        self.framer.finish(sink)?;
        Ok(StreamSummary {
            names: self.config.names(),
            frames,
            degenerate_frames,
            source_rate_hz: self.source_rate_hz,
            source_samples: samples,
        })
    }

    /// Pre-emphasises the resampled block onto the window, then analyses
    /// what is complete.
    fn take_resampled<E, F>(&mut self, ended: bool, sink: &mut F) -> Result<(), E>
    where
        F: FnMut(f64, &[f64]) -> Result<(), E>,
    {
        pre_emphasise(&mut self.resampled, self.config.pre_emphasis, &mut self.prev);
        self.framer.window.extend_from_slice(&self.resampled);
        let (times, rate, duration) = (&self.times, self.config.frame_rate_hz, self.duration_secs);
        self.framer.emit_ready(ended, &|k| time_at(times, rate, duration, k), sink)
    }
}

/// The centre of frame `k`, if there is one: k / rate before `duration_secs`
/// for fixed-rate frames, else the `k`-th given time.
fn time_at(times: &FrameTimes, frame_rate_hz: f64, duration_secs: f64, k: usize) -> Option<f64> {
    match times {
        FrameTimes::Fixed => {
            let t = k as f64 / frame_rate_hz;
            (t < duration_secs).then_some(t)
        }
        FrameTimes::Given(t) => t.get(k).copied(),
    }
}

/// At the end of the stream: `samples` source samples must hold at least
/// one frame (the errors of [`crate::audio::read_wav`] and the batch path).
fn check_stream_length(path: &Path, samples: u64, source_rate_hz: u32, config: &FeatureConfig) -> Result<(), FeatureError> {
    if samples == 0 {
        return Err(FeatureError::from(AudioError::Empty { path: path.to_owned() }));
    }
    let needed = (config.frame_secs * source_rate_hz as f64).round() as usize;
    if samples < needed as u64 {
        return Err(FeatureError::from(AudioError::TooShort {
            path: path.to_owned(),
            samples: samples as usize,
            needed,
            frame_ms: config.frame_secs * 1e3,
        }));
    }
    Ok(())
}

/// Pre-emphasis y[n] = x[n] − α·x[n−1] in place, `prev` carrying x[n−1]
/// across blocks (α = 0: unchanged).
fn pre_emphasise(samples: &mut [f32], alpha: f64, prev: &mut f64) {
    if alpha > 0.0 {
        for v in samples {
            let x = *v as f64;
            *v = (x - alpha * *prev) as f32;
            *prev = x;
        }
    }
}

/// The frames cut from the analysis-rate signal as it arrives.
struct Framer {
    config: FeatureConfig,
    extractor: FeatureExtractor,
    frame_len: i64,
    /// The part of the (pre-emphasised) analysis-rate signal later frames
    /// still need: window[0] is sample `window_start`.
    window: Vec<f32>,
    window_start: i64,
    row: Vec<f64>,
    /// Deltas look ±2 frames ahead and back: with them, the per-frame
    /// features are kept (not the audio) and handed over at the end.
    held_times: Vec<f64>,
    held: Vec<f64>,
    /// Frames analysed so far, and of those the degenerate ones.
    next: usize,
    degenerate: usize,
}

impl Framer {
    fn new(config: &FeatureConfig) -> Result<Self, FeatureError> {
        Ok(Framer {
            config: config.clone(),
            extractor: FeatureExtractor::new(config)?,
            frame_len: config.frame_len() as i64,
            window: Vec::new(),
            window_start: 0,
            row: vec![0.0; config.frame_dims()],
            held_times: Vec::new(),
            held: Vec::new(),
            next: 0,
            degenerate: 0,
        })
    }

    /// Analyses every frame whose samples have all arrived (all of them
    /// once the signal has `ended`), handing it to `sink` or holding it.
    fn emit_ready<E, F>(&mut self, ended: bool, time_at: &impl Fn(usize) -> Option<f64>, sink: &mut F) -> Result<(), E>
    where
        F: FnMut(f64, &[f64]) -> Result<(), E>,
    {
        let window_end = self.window_start + self.window.len() as i64;
        while let Some(t) = time_at(self.next) {
            if !ended && self.extractor.frame_start(t) + self.frame_len > window_end {
                break;
            }
            if !self.extractor.frame_at_offset(&self.window, self.window_start, t, &mut self.row) {
                self.degenerate += 1;
            }
            if self.config.deltas {
                self.held_times.push(t);
                self.held.extend_from_slice(&self.row);
            } else {
                sink(t, &self.row)?;
            }
            self.next += 1;
        }
        Ok(())
    }

    /// Frame starts never decrease: what lies before the next one is done.
    fn drop_done(&mut self, time_at: &impl Fn(usize) -> Option<f64>) {
        if let Some(t) = time_at(self.next) {
            let drop = (self.extractor.frame_start(t) - self.window_start).clamp(0, self.window.len() as i64);
            self.window.drain(..drop as usize);
            self.window_start += drop;
        }
    }

    /// With deltas, the held frames with their deltas, to `sink`.
    fn finish<E, F>(self, sink: &mut F) -> Result<(), E>
    where
        F: FnMut(f64, &[f64]) -> Result<(), E>,
    {
        if self.config.deltas {
            let f = super::with_deltas(&self.config, self.held_times, self.held, 0);
            for (i, t) in f.times_s.iter().enumerate() {
                sink(*t, f.row(i))?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::audio::{Signal, speechlike, write_wav_f32, write_wav_i16};
    use crate::features::features_of_wav;

    fn collect(path: &Path, config: &FeatureConfig, times: &FrameTimes) -> Result<(Vec<f64>, Vec<f64>, usize), FeatureError> {
        let mut ts = Vec::new();
        let mut data = Vec::new();
        let summary = stream_wav_features::<FeatureError, _>(path, 0, config, times, |t, row| {
            ts.push(t);
            data.extend_from_slice(row);
            Ok(())
        })?;
        assert_eq!(summary.frames, ts.len());
        Ok((ts, data, summary.degenerate_frames))
    }

    /// The streamed features are the batch features, bit for bit, over
    /// rates, lengths across block boundaries, pre-emphasis, RMS and given
    /// times (including frames past the end).
    #[test]
    fn streaming_matches_batch_exactly() {
        let dir = tempfile::tempdir().unwrap();
        let rms = FeatureConfig { rms: true, pre_emphasis: 0.97, ..FeatureConfig::default() };
        let cases: Vec<(u32, f64, FeatureConfig)> = vec![
            (16_000, 5.3, FeatureConfig::default()),
            (44_100, 1.7, rms.clone()),
            (8040, 4.2, FeatureConfig::default()),
            (22_050, 0.06, rms),
            (16_000, 3.1, FeatureConfig { kind: crate::features::FeatureKind::Mfcc, deltas: true, ..FeatureConfig::default() }),
            (16_000, 2.2, FeatureConfig { deltas: true, rms: true, ..FeatureConfig::default() }),
        ];
        for (i, (rate, secs, config)) in cases.into_iter().enumerate() {
            let sig = speechlike(secs, rate);
            let path = dir.path().join(format!("s{i}.wav"));
            if i % 2 == 0 { write_wav_f32(&path, &sig).unwrap() } else { write_wav_i16(&path, &sig).unwrap() }
            let dur = sig.duration_secs();
            let given = FrameTimes::Given(vec![0.0, 0.013, dur * 0.5, dur - 0.001, dur + 0.01, dur + 0.2]);
            for times in [FrameTimes::Fixed, given] {
                let batch = features_of_wav(&path, 0, &config, &times).unwrap();
                let (ts, data, degenerate) = collect(&path, &config, &times).unwrap();
                assert_eq!(ts, batch.times_s, "case {i}");
                assert_eq!(data.len(), batch.data.len());
                assert!(data.iter().zip(&batch.data).all(|(a, b)| a.to_bits() == b.to_bits()), "case {i}: values differ");
                assert_eq!(degenerate, batch.degenerate_frames);
            }
        }
    }

    #[test]
    fn streaming_reports_bad_files_like_batch() {
        let dir = tempfile::tempdir().unwrap();
        let short = dir.path().join("short.wav");
        write_wav_f32(&short, &Signal::new(vec![0.1; 100], 16_000)).unwrap();
        let e = collect(&short, &FeatureConfig::default(), &FrameTimes::Fixed).unwrap_err();
        assert!(matches!(e, FeatureError::Audio(AudioError::TooShort { .. })), "{e}");
        assert!(e.to_string().contains("short.wav"));
        let missing = dir.path().join("missing.wav");
        let e = collect(&missing, &FeatureConfig::default(), &FrameTimes::Fixed).unwrap_err();
        assert!(matches!(e, FeatureError::Audio(AudioError::Open { .. })), "{e}");
        let bad_times = FrameTimes::Given(vec![0.2, 0.1]);
        let e = collect(&short, &FeatureConfig::default(), &bad_times).unwrap_err();
        assert!(matches!(e, FeatureError::Times { index: 1, .. }), "{e}");
    }

    #[test]
    fn sink_errors_stop_the_stream() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.wav");
        write_wav_f32(&path, &speechlike(2.0, 16_000)).unwrap();
        let mut seen = 0;
        let r = stream_wav_features::<FeatureError, _>(&path, 0, &FeatureConfig::default(), &FrameTimes::Fixed, |_, _| {
            seen += 1;
            if seen == 5 { Err(FeatureError::Config("stop".into())) } else { Ok(()) }
        });
        assert!(matches!(r, Err(FeatureError::Config(m)) if m == "stop"));
        assert_eq!(seen, 5);
    }

    #[test]
    fn pre_emphasis_carries_its_sample_across_blocks() {
        let x: Vec<f32> = (0..10).map(|i| ((i * i) % 7) as f32 - 3.0).collect();
        let direct: Vec<f32> = (0..10).map(|i| (x[i] as f64 - 0.97 * if i == 0 { 0.0 } else { x[i - 1] as f64 }) as f32).collect();
        let (mut a, mut b) = (x[..4].to_vec(), x[4..].to_vec());
        let mut prev = 0.0;
        pre_emphasise(&mut a, 0.97, &mut prev);
        pre_emphasise(&mut b, 0.97, &mut prev);
        a.extend(b);
        assert_eq!(a, direct);
        let mut same = x.clone();
        pre_emphasise(&mut same, 0.0, &mut prev);
        assert_eq!(same, x);
    }
}
