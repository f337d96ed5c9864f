//! A running source feeding a [`FramePipeline`], with every face frame's
//! latency and compute time measured ([`super`]'s definition).

use std::collections::VecDeque;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use super::pipeline::{FramePipeline, Output};
use super::ring::{self, Consumer};
use super::source::{BlockSink, InputFormat, InputSource, Running, SourceStatus, Stamp};
use super::LiveError;

/// Seconds of audio the sample ring holds.
const RING_SECS: f64 = 2.0;
/// How long the pipeline thread sleeps when nothing has arrived.
const POLL: Duration = Duration::from_micros(500);

/// What a session measured.
#[derive(Debug, Clone, Default)]
pub struct LiveReport {
    /// Per face frame: latency (s), in frame order.
    pub latencies_secs: Vec<f64>,
    /// Total compute of the pipeline (front end, estimator, smoother), s.
    pub compute_secs: f64,
    /// Pushes that overran the ring, and the samples they dropped.
    pub overruns: u64,
    pub dropped_samples: u64,
    /// The algorithmic parts (s): half the analysis frame, the look-ahead,
    /// the smoother's group delay at 0 Hz.
    pub half_frame_secs: f64,
    pub look_ahead_secs: f64,
    pub smoother_delay_secs: f64,
    /// Source samples (one channel) that arrived.
    pub source_samples: u64,
    /// Why the stream stopped early (a device that failed).
    pub failed: Option<String>,
}

/// The `q`-quantile (0..=1) of `sorted` by linear interpolation (numpy's default).
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let pos = q.clamp(0.0, 1.0) * (sorted.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    sorted[lo] + (sorted[hi] - sorted[lo]) * (pos - lo as f64)
}

impl LiveReport {
    pub fn frames(&self) -> usize {
        self.latencies_secs.len()
    }

    /// The algorithmic latency (s): half frame + look-ahead + smoother delay.
    pub fn algorithmic_secs(&self) -> f64 {
        self.half_frame_secs + self.look_ahead_secs + self.smoother_delay_secs
    }

    /// `latency p50 A ms p99 B ms max C ms; compute per frame D ms`.
    pub fn latency_line(&self) -> String {
        let mut s = self.latencies_secs.clone();
        s.sort_by(f64::total_cmp);
        let ms = |v: f64| v * 1e3;
        let per_frame = if s.is_empty() { f64::NAN } else { self.compute_secs / s.len() as f64 };
        format!(
            "latency p50 {:.1} ms p99 {:.1} ms max {:.1} ms; compute per frame {:.3} ms",
            ms(quantile(&s, 0.5)),
            ms(quantile(&s, 0.99)),
            ms(s.last().copied().unwrap_or(f64::NAN)),
            ms(per_frame)
        )
    }
}

/// A source running into a pipeline.
pub struct Session {
    pipeline: FramePipeline,
    samples: Consumer<f32>,
    stamps: Consumer<Stamp>,
    status: Arc<SourceStatus>,
    running: Option<Box<dyn Running>>,
    format: InputFormat,
    name: String,
    arrivals: VecDeque<Stamp>,
    buf: Vec<f32>,
    stamp_buf: Vec<Stamp>,
    /// The chosen channel as it arrived (kept for `--record`).
    pub kept_audio: Option<Vec<f32>>,
    report: LiveReport,
    finished: bool,
}

impl Session {
    /// Starts `source`, taking channel `channel` into `pipeline` (made for
    /// the source's rate: [`InputSource::format`]).
    pub fn start(source: Box<dyn InputSource>, pipeline: FramePipeline, channel: usize, keep_audio: bool) -> Result<Session, LiveError> {
        let format = source.format();
        let name = source.name();
        if channel >= format.channels {
            return Err(LiveError::Source(format!("{name}: has {} channel(s); channel {channel} asked for (channels count from 0)", format.channels)));
        }
        let cap = (format.sample_rate_hz as f64 * RING_SECS) as usize;
        let (sp, samples) = ring::ring::<f32>(cap);
        let (tp, stamps) = ring::ring::<Stamp>(4096);
        let status = Arc::new(SourceStatus::default());
        let sink = BlockSink::new(sp, tp, format, channel, status.clone());
        let report = LiveReport {
            half_frame_secs: pipeline.model().meta.features.frame_len() as f64 / 2.0 / pipeline.model().meta.features.analysis_rate_hz as f64,
            look_ahead_secs: pipeline.look_ahead_frames() as f64 / pipeline.model().meta.features.frame_rate_hz,
            smoother_delay_secs: pipeline.smoother_delay_secs(),
            ..LiveReport::default()
        };
        let running = source.start(sink)?;
        Ok(Session {
            pipeline,
            samples,
            stamps,
            status,
            running: Some(running),
            format,
            name,
            arrivals: VecDeque::new(),
            buf: Vec::new(),
            stamp_buf: Vec::new(),
            kept_audio: keep_audio.then(Vec::new),
            report,
            finished: false,
        })
    }

    pub fn format(&self) -> InputFormat {
        self.format
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    pub fn pipeline(&self) -> &FramePipeline {
        &self.pipeline
    }

    /// The shared status: level, blocks, end, failure.
    pub fn status(&self) -> &SourceStatus {
        &self.status
    }

    /// Overruns so far: (pushes that overran, samples dropped).
    pub fn overruns(&self) -> (u64, u64) {
        self.samples.overruns()
    }

    pub fn report(&self) -> &LiveReport {
        &self.report
    }

    pub fn is_finished(&self) -> bool {
        self.finished
    }

    /// Takes what has arrived through the pipeline (appending to `out`)
    /// without waiting; at the source's end, the last frames. Returns true
    /// once the stream has ended and everything is out.
    pub fn poll(&mut self, out: &mut Output) -> Result<bool, LiveError> {
        if self.finished {
            return Ok(true);
        }
        // `ended` before popping: every block pushed before it is popped now.
        let ended = self.status.ended.load(Ordering::Acquire);
        self.stamp_buf.clear();
        self.stamps.pop_into(&mut self.stamp_buf, usize::MAX);
        self.arrivals.extend(self.stamp_buf.iter().copied());
        self.buf.clear();
        self.samples.pop_into(&mut self.buf, usize::MAX);
        if let Some(kept) = &mut self.kept_audio {
            kept.extend_from_slice(&self.buf);
        }
        self.report.source_samples += self.buf.len() as u64;
        let faces_before = out.faces.len();
        let t0 = Instant::now();
        if !self.buf.is_empty() {
            self.pipeline.push(&self.buf, out)?;
        }
        if ended {
            self.pipeline.finish(out)?;
            self.finished = true;
        }
        let ready = Instant::now();
        self.report.compute_secs += (ready - t0).as_secs_f64();
        for i in faces_before..out.faces.len() {
            let t = out.faces[i].time_s;
            let latency = self.arrival_of(t).map_or(f64::NAN, |at| (ready - at).as_secs_f64());
            self.report.latencies_secs.push(latency + self.report.smoother_delay_secs);
        }
        if self.finished {
            let (o, d) = self.samples.overruns();
            (self.report.overruns, self.report.dropped_samples) = (o, d);
            if self.status.failed.load(Ordering::Acquire) {
                self.report.failed = Some(self.status.error.get().cloned().unwrap_or_else(|| "the input device failed".into()));
            }
        }
        Ok(self.finished)
    }

    /// When the sample at `time_s` arrived (its block's stamp); stamps of
    /// earlier blocks are dropped (frames come in time order).
    fn arrival_of(&mut self, time_s: f64) -> Option<std::time::Instant> {
        let s = (time_s * self.format.sample_rate_hz as f64).floor().max(0.0) as u64;
        while self.arrivals.front().is_some_and(|a| a.end_sample <= s) && self.arrivals.len() > 1 {
            self.arrivals.pop_front();
        }
        self.arrivals.front().map(|a| a.at)
    }

    /// Runs to the source's end, handing each poll's output to `each`.
    pub fn run_to_end(&mut self, mut each: impl FnMut(&Output) -> Result<(), LiveError>) -> Result<LiveReport, LiveError> {
        let mut out = Output::default();
        loop {
            out.clear();
            let done = self.poll(&mut out)?;
            if !out.features.is_empty() || !out.faces.is_empty() {
                each(&out)?;
            }
            if done {
                return Ok(self.report.clone());
            }
            if out.features.is_empty() {
                std::thread::sleep(POLL);
            }
        }
    }

    /// Stops the source (the session ends at the next poll).
    pub fn stop(&mut self) {
        if let Some(mut r) = self.running.take() {
            r.stop();
        }
        self.status.ended.store(true, Ordering::Release);
    }
}

impl Drop for Session {
    fn drop(&mut self) {
        if let Some(mut r) = self.running.take() {
            r.stop();
        }
    }
}
