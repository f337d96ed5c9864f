//! Input sources: anything that delivers blocks of interleaved f32 samples
//! from its own (callback) thread. A WAV file played at real-time pace or
//! as fast as the pipeline takes it ([`WavSource`]), or an audio device
//! (`super::device`, feature `playback`). The callback side is a
//! [`BlockSink`]: it takes one channel of each block into the sample ring,
//! stamps the block's arrival, and updates the level meter — no allocation,
//! no lock.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use super::LiveError;
use super::ring::Producer;

/// What a source delivers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct InputFormat {
    pub sample_rate_hz: u32,
    pub channels: usize,
}

/// A block's arrival: the source samples delivered so far (one channel)
/// and when.
#[derive(Debug, Clone, Copy)]
pub struct Stamp {
    pub end_sample: u64,
    pub at: Instant,
}

impl Default for Stamp {
    fn default() -> Self {
        Stamp { end_sample: 0, at: Instant::now() }
    }
}

/// What the callback and the pipeline thread share besides the rings.
#[derive(Debug, Default)]
pub struct SourceStatus {
    /// The source has delivered its last block (end of file, stream stopped).
    pub ended: AtomicBool,
    /// The device failed mid-stream; `error` says why.
    pub failed: AtomicBool,
    pub error: std::sync::OnceLock<String>,
    /// Peak |x| of the last block (f32 bits), for the level meter.
    pub peak_bits: AtomicU32,
    /// Blocks delivered.
    pub blocks: AtomicU64,
}

impl SourceStatus {
    /// Peak |x| of the last block, 0..1 for full-scale audio.
    pub fn peak(&self) -> f32 {
        f32::from_bits(self.peak_bits.load(Ordering::Relaxed))
    }

    /// Marks the stream failed with `why` (the device's error callback).
    pub fn fail(&self, why: String) {
        let _ = self.error.set(why);
        self.failed.store(true, Ordering::Release);
        self.ended.store(true, Ordering::Release);
    }
}

/// The callback side of the live pipeline: one channel of each block into
/// the sample ring, the block's stamp, the level.
pub struct BlockSink {
    samples: Producer<f32>,
    stamps: Producer<Stamp>,
    channel: usize,
    channels: usize,
    delivered: u64,
    pub status: Arc<SourceStatus>,
}

impl BlockSink {
    pub(crate) fn new(samples: Producer<f32>, stamps: Producer<Stamp>, format: InputFormat, channel: usize, status: Arc<SourceStatus>) -> Self {
        BlockSink { samples, stamps, channel, channels: format.channels.max(1), delivered: 0, status }
    }

    /// Takes one block of interleaved samples (a whole number of sample
    /// frames). Called on the audio thread: no allocation, no lock, no wait.
    pub fn push_interleaved(&mut self, block: &[f32]) {
        self.push_converted(block, |v| v);
    }

    /// [`push_interleaved`](Self::push_interleaved) for any sample type,
    /// converted by `to_f32`.
    pub fn push_converted<S: Copy>(&mut self, block: &[S], to_f32: impl Fn(S) -> f32) {
        let at = Instant::now();
        let one = block.iter().skip(self.channel).step_by(self.channels).map(|&v| to_f32(v));
        let peak = one.clone().fold(0.0f32, |m, v| m.max(v.abs()));
        let n = self.samples.push(one);
        self.delivered += n as u64;
        self.stamps.push(std::iter::once(Stamp { end_sample: self.delivered, at }));
        self.status.peak_bits.store(peak.to_bits(), Ordering::Relaxed);
        self.status.blocks.fetch_add(1, Ordering::Relaxed);
    }

    /// Free room in the sample ring (a file source waits for it; a device
    /// does not).
    pub fn free(&self) -> usize {
        self.samples.free().min(self.stamps.free() * 64)
    }

    /// The source's last block has been pushed.
    pub fn end(&self) {
        self.status.ended.store(true, Ordering::Release);
    }
}

/// A running source; dropping it stops the stream.
pub trait Running {
    /// Stops delivering (the stream ends).
    fn stop(&mut self);
}

/// Something that delivers audio blocks from its own thread.
pub trait InputSource {
    /// Rate and channel count of the blocks.
    fn format(&self) -> InputFormat;
    /// For messages: the file or the device.
    fn name(&self) -> String;
    /// Starts delivering blocks to `sink` (from another thread) until the
    /// source ends or is stopped; `sink.end()` at the end.
    fn start(self: Box<Self>, sink: BlockSink) -> Result<Box<dyn Running>, LiveError>;
}

/// How fast a [`WavSource`] plays.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pace {
    /// Each block delivered when it would have been recorded (a block of
    /// 10 ms at 10 ms, 20 ms, ... after the start).
    RealTime,
    /// As fast as the pipeline takes it, waiting for room (nothing dropped).
    Fast,
}

/// A WAV file as a live source: every channel, interleaved, in blocks of
/// `block_secs` (10 ms, a common device period).
pub struct WavSource {
    path: PathBuf,
    /// Interleaved samples.
    samples: Vec<f32>,
    format: InputFormat,
    pace: Pace,
    block_frames: usize,
}

impl WavSource {
    /// Reads `path` whole (every channel, through the WAV reader of
    /// [`crate::audio::read_wav`]).
    pub fn open(path: &Path, pace: Pace) -> Result<Self, LiveError> {
        let audio = |e| LiveError::Audio(e);
        let channels = crate::audio::WavBlocks::open(path, 0).map_err(audio)?.header().channels as usize;
        let chans: Vec<crate::audio::Signal> =
            (0..channels).map(|c| crate::audio::read_wav(path, c)).collect::<Result<_, _>>().map_err(audio)?;
        let rate = chans[0].sample_rate_hz;
        let frames = chans[0].samples.len();
        let mut samples = Vec::with_capacity(frames * channels);
        for i in 0..frames {
            samples.extend(chans.iter().map(|c| c.samples[i]));
        }
        let block_frames = ((rate as f64 * 0.010).round() as usize).max(1);
        Ok(WavSource { path: path.to_owned(), samples, format: InputFormat { sample_rate_hz: rate, channels }, pace, block_frames })
    }

    /// Sample frames per block.
    pub fn with_block_frames(mut self, frames: usize) -> Self {
        self.block_frames = frames.max(1);
        self
    }
}

struct WavRunning {
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Running for WavRunning {
    fn stop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for WavRunning {
    fn drop(&mut self) {
        self.stop();
    }
}

impl InputSource for WavSource {
    fn format(&self) -> InputFormat {
        self.format
    }

    fn name(&self) -> String {
        self.path.display().to_string()
    }

    fn start(self: Box<Self>, mut sink: BlockSink) -> Result<Box<dyn Running>, LiveError> {
        let stop = Arc::new(AtomicBool::new(false));
        let stop2 = stop.clone();
        let thread = std::thread::Builder::new()
            .name("talkface-wav-source".into())
            .spawn(move || {
                let ch = self.format.channels;
                let rate = self.format.sample_rate_hz as f64;
                let start = Instant::now();
                let mut frame = 0usize;
                for block in self.samples.chunks(self.block_frames * ch) {
                    if stop2.load(Ordering::Relaxed) {
                        break;
                    }
                    frame += block.len() / ch;
                    match self.pace {
                        Pace::RealTime => {
                            let due = start + Duration::from_secs_f64(frame as f64 / rate);
                            let now = Instant::now();
                            if due > now {
                                std::thread::sleep(due - now);
                            }
                        }
                        Pace::Fast => {
                            while sink.free() < block.len() / ch && !stop2.load(Ordering::Relaxed) {
                                std::thread::sleep(Duration::from_micros(200));
                            }
                        }
                    }
                    sink.push_interleaved(block);
                }
                sink.end();
            })
            .map_err(|e| LiveError::Source(format!("cannot start the WAV source thread: {e}")))?;
        Ok(Box::new(WavRunning { stop, thread: Some(thread) }))
    }
}
