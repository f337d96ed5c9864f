//! Audio output through rodio (feature `playback`). No output device, or a
//! build without the feature, gives a muted viewer that says so; it never
//! fails for that.
//!
//! The played position comes from the audio device (rodio counts the samples
//! it has handed to the device); between its updates it is extrapolated by
//! the wall clock, and re-anchored whenever the device position moves, so
//! the picture follows the sound without drifting.

use std::cell::Cell;
use std::time::Instant;

use crate::audio::clock::TimeSource;
use crate::audio::Signal;

/// An open audio output, or the reason there is none.
pub struct Playback {
    #[cfg(feature = "playback")]
    inner: Option<Output>,
    /// Why playback is muted, when it is.
    pub muted_reason: Option<String>,
    samples: Vec<f32>,
    rate_hz: u32,
    speed: f64,
    playing: bool,
    /// (device position seen, wall time it was first seen)
    last: Cell<(f64, Option<Instant>)>,
}

#[cfg(feature = "playback")]
struct Output {
    _sink: rodio::MixerDeviceSink,
    player: rodio::Player,
}

impl Playback {
    /// Opens the default output device; without one the playback is muted.
    pub fn open() -> Self {
        #[cfg(feature = "playback")]
        {
            match rodio::DeviceSinkBuilder::open_default_sink() {
                Ok(mut sink) => {
                    sink.log_on_drop(false);
                    let player = rodio::Player::connect_new(sink.mixer());
                    player.pause();
                    return Self::with(Some(Output { _sink: sink, player }), None);
                }
                Err(e) => return Self::with(None, Some(format!("no audio output ({e}): muted"))),
            }
        }
        #[cfg(not(feature = "playback"))]
        Self::muted("built without audio playback: muted")
    }

    /// A muted playback (tests, headless runs).
    pub fn muted(reason: &str) -> Self {
        #[cfg(feature = "playback")]
        {
            Self::with(None, Some(reason.to_string()))
        }
        #[cfg(not(feature = "playback"))]
        Self {
            muted_reason: Some(reason.to_string()),
            samples: Vec::new(),
            rate_hz: 16_000,
            speed: 1.0,
            playing: false,
            last: Cell::new((0.0, None)),
        }
    }

    #[cfg(feature = "playback")]
    fn with(inner: Option<Output>, muted_reason: Option<String>) -> Self {
        Self { inner, muted_reason, samples: Vec::new(), rate_hz: 16_000, speed: 1.0, playing: false, last: Cell::new((0.0, None)) }
    }

    pub fn is_muted(&self) -> bool {
        self.muted_reason.is_some()
    }

    /// The audio to play from now on.
    pub fn load(&mut self, signal: &Signal) {
        self.stop();
        self.samples = signal.samples.iter().map(|v| v.clamp(-1.0, 1.0)).collect();
        self.rate_hz = signal.sample_rate_hz.max(1);
    }

    /// Plays from `t` seconds at `speed`.
    pub fn play_from(&mut self, t: f64, speed: f64) {
        self.speed = speed;
        self.playing = true;
        self.last.set((0.0, Some(Instant::now())));
        #[cfg(feature = "playback")]
        if let Some(out) = &self.inner {
            out.player.clear();
            let start = ((t.max(0.0) * self.rate_hz as f64) as usize).min(self.samples.len());
            let rate = std::num::NonZeroU32::new(self.rate_hz).expect("rate > 0");
            let channels = std::num::NonZeroU16::new(1).expect("1 > 0");
            out.player.append(rodio::buffer::SamplesBuffer::new(channels, rate, self.samples[start..].to_vec()));
            out.player.set_speed(speed as f32);
            out.player.play();
        }
        #[cfg(not(feature = "playback"))]
        let _ = t;
    }

    /// Stops the sound (the clock keeps the position).
    pub fn stop(&mut self) {
        self.playing = false;
        #[cfg(feature = "playback")]
        if let Some(out) = &self.inner {
            out.player.pause();
            out.player.clear();
        }
    }
}

impl TimeSource for Playback {
    fn played_secs(&self) -> Option<f64> {
        #[cfg(feature = "playback")]
        if let (Some(out), true) = (&self.inner, self.playing) {
            let device = out.player.get_pos().as_secs_f64();
            let (seen, since) = self.last.get();
            let now = Instant::now();
            if device != seen || since.is_none() {
                self.last.set((device, Some(now)));
                return Some(device);
            }
            // Between device updates: extrapolate at the playback speed, but
            // never by more than a typical device period (50 ms).
            let ahead = since.map(|s| now.saturating_duration_since(s).as_secs_f64() * self.speed).unwrap_or(0.0);
            return Some(device + ahead.min(0.05 * self.speed));
        }
        None
    }
}
