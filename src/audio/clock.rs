//! The playback clock: where in the utterance the viewer is. While audio
//! plays, the audio device's position drives it (so picture and sound
//! cannot drift apart); muted, the wall clock does. Speed, looping a
//! selection and frame steps live here.

use std::time::{Duration, Instant};

/// Source of time while playing.
pub trait TimeSource {
    /// Seconds of audio played since the last `start(at)`, or None when
    /// this source cannot tell (then the wall clock is used).
    fn played_secs(&self) -> Option<f64>;
}

/// The viewer's clock.
#[derive(Debug, Clone)]
pub struct Clock {
    /// Position (s) when playback (re)started or was last set.
    anchor_s: f64,
    /// Wall time of the anchor.
    anchor_wall: Option<Instant>,
    pub playing: bool,
    pub speed: f64,
    pub duration_secs: f64,
    /// A selection to loop over (start, end), when looping.
    pub loop_range: Option<(f64, f64)>,
    /// For tests: a fixed "now".
    frozen_now: Option<Instant>,
}

impl Clock {
    pub fn new(duration_secs: f64) -> Self {
        Self { anchor_s: 0.0, anchor_wall: None, playing: false, speed: 1.0, duration_secs, loop_range: None, frozen_now: None }
    }

    fn now(&self) -> Instant {
        self.frozen_now.unwrap_or_else(Instant::now)
    }

    /// Freezes the wall clock (tests use it for deterministic frames).
    pub fn freeze(&mut self, at: Instant) {
        self.frozen_now = Some(at);
    }

    /// Current position in seconds; `audio` gives the played time when audio is on.
    pub fn position(&self, audio: Option<&dyn TimeSource>) -> f64 {
        if !self.playing {
            return self.anchor_s;
        }
        let elapsed = audio
            .and_then(|a| a.played_secs())
            .unwrap_or_else(|| self.anchor_wall.map(|w| self.now().saturating_duration_since(w).as_secs_f64() * self.speed).unwrap_or(0.0));
        let t = self.anchor_s + elapsed;
        match self.loop_range {
            Some((a, b)) if b > a && t >= b => a + (t - a) % (b - a),
            _ => t.min(self.duration_secs),
        }
    }

    /// True once playback ran past the end (not looping).
    pub fn finished(&self, audio: Option<&dyn TimeSource>) -> bool {
        self.playing && self.loop_range.is_none() && self.position(audio) >= self.duration_secs
    }

    /// Starts playing from the current position.
    pub fn play(&mut self) {
        if self.anchor_s >= self.duration_secs {
            self.anchor_s = 0.0;
        }
        self.playing = true;
        self.anchor_wall = Some(self.now());
    }

    /// Stops at the current position.
    pub fn pause(&mut self, audio: Option<&dyn TimeSource>) {
        self.anchor_s = self.position(audio);
        self.playing = false;
        self.anchor_wall = None;
    }

    /// Jumps to `t` (clamped); playing continues from there.
    pub fn seek(&mut self, t: f64) {
        self.anchor_s = t.clamp(0.0, self.duration_secs);
        if self.playing {
            self.anchor_wall = Some(self.now());
        }
    }

    /// Moves by `frames` frames at `rate_hz` (pauses first).
    pub fn step(&mut self, frames: i64, rate_hz: f64, audio: Option<&dyn TimeSource>) {
        self.pause(audio);
        let k = (self.anchor_s * rate_hz).round() as i64 + frames;
        self.seek(k as f64 / rate_hz);
    }

    pub fn set_speed(&mut self, speed: f64, audio: Option<&dyn TimeSource>) {
        let playing = self.playing;
        self.pause(audio);
        self.speed = speed.clamp(0.25, 2.0);
        if playing {
            self.play();
        }
    }

    /// For tests: advance the frozen clock.
    pub fn advance_frozen(&mut self, by: Duration) {
        if let Some(t) = self.frozen_now.as_mut() {
            *t += by;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Fake(f64);
    impl TimeSource for Fake {
        fn played_secs(&self) -> Option<f64> {
            Some(self.0)
        }
    }

    #[test]
    fn wall_clock_speed_seek_loop_and_step() {
        let mut c = Clock::new(10.0);
        let t0 = Instant::now();
        c.freeze(t0);
        c.play();
        c.advance_frozen(Duration::from_millis(1500));
        assert!((c.position(None) - 1.5).abs() < 1e-9);
        c.set_speed(0.5, None);
        c.advance_frozen(Duration::from_secs(2));
        assert!((c.position(None) - 2.5).abs() < 1e-9);
        c.seek(9.5);
        c.advance_frozen(Duration::from_secs(3));
        assert_eq!(c.position(None), 10.0);
        assert!(c.finished(None));
        c.loop_range = Some((2.0, 4.0));
        c.seek(3.0);
        c.set_speed(1.0, None);
        c.advance_frozen(Duration::from_millis(2500));
        assert!((c.position(None) - 3.5).abs() < 1e-9);
        c.step(1, 60.0, None);
        assert!(!c.playing);
        assert!((c.position(None) - (211.0 / 60.0)).abs() < 1e-9);
        c.step(-3, 60.0, None);
        assert!((c.position(None) - 208.0 / 60.0).abs() < 1e-9);
    }

    #[test]
    fn audio_position_drives_the_clock() {
        let mut c = Clock::new(60.0);
        c.freeze(Instant::now());
        c.play();
        c.advance_frozen(Duration::from_secs(5));
        // The audio says 4.9 s were played: that wins over the wall clock.
        assert!((c.position(Some(&Fake(4.9))) - 4.9).abs() < 1e-12);
    }
}
