//! The waveform strip: min/max decimation per pixel that stays interactive
//! for long recordings.
//!
//! [`Waveform::new`] builds a min/max pyramid over the samples: level 0
//! holds the minimum and maximum of each block of [`BASE_BLOCK`] (64)
//! samples, and each further level halves the count (blocks of 128, 256,
//! ... samples) until one block is left. It costs about 1/16 of the
//! signal's size on top of the copy of the samples it keeps (10 minutes at
//! 16 kHz: 38 MB of samples, 2.4 MB of pyramid).
//!
//! [`Waveform::envelope`] gives, for each pixel column of a time range,
//! the exact minimum and maximum of the samples in that column: pixel `i`
//! of `pixels` over `[t0, t1)` covers the samples with index in
//! `[floor(a_i · rate), floor(a_{i+1} · rate))`, `a_i = t0 + i (t1 − t0) / pixels`
//! (at least the one sample at `floor(a_i · rate)` when zoomed in further
//! than one sample per pixel). Each column is answered from the coarsest
//! level whose blocks fit in it, with the partial blocks at its two ends
//! taken from finer levels (at most two blocks per level) and at most 63
//! raw samples at either end: a bounded number of reads per pixel, whatever
//! the duration or the zoom, so a call is O(pixels).

/// Samples per block of the finest pyramid level.
pub const BASE_BLOCK: usize = 64;

/// A signal and its min/max pyramid.
#[derive(Debug, Clone)]
pub struct Waveform {
    samples: Vec<f32>,
    sample_rate_hz: f64,
    /// `levels[k]` holds (min, max) of blocks of `BASE_BLOCK << k` samples.
    levels: Vec<Vec<(f32, f32)>>,
    peak: f32,
}

impl Waveform {
    /// Builds the pyramid over `samples` (NaN samples are ignored).
    pub fn new(samples: &[f32], sample_rate_hz: f64) -> Self {
        let mut levels: Vec<Vec<(f32, f32)>> = Vec::new();
        let first: Vec<(f32, f32)> = samples.chunks_exact(BASE_BLOCK).map(min_max).collect();
        if !first.is_empty() {
            levels.push(first);
            while levels.last().is_some_and(|l| l.len() > 1) {
                let prev = levels.last().unwrap();
                let next: Vec<(f32, f32)> = prev.chunks_exact(2).map(|p| (p[0].0.min(p[1].0), p[0].1.max(p[1].1))).collect();
                levels.push(next);
            }
        }
        let peak = samples.iter().fold(0.0f32, |m, &s| if s.is_finite() { m.max(s.abs()) } else { m });
        Self { samples: samples.to_vec(), sample_rate_hz, levels, peak }
    }

    /// The pyramid of a [`crate::audio::Signal`].
    pub fn from_signal(signal: &crate::audio::Signal) -> Self {
        Self::new(&signal.samples, signal.sample_rate_hz as f64)
    }

    pub fn sample_rate_hz(&self) -> f64 {
        self.sample_rate_hz
    }

    pub fn len(&self) -> usize {
        self.samples.len()
    }

    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    pub fn duration_secs(&self) -> f64 {
        self.samples.len() as f64 / self.sample_rate_hz
    }

    /// Largest |sample| (0 for silence).
    pub fn peak(&self) -> f32 {
        self.peak
    }

    /// Number of pyramid levels (blocks of 64, 128, ... samples).
    pub fn levels(&self) -> usize {
        self.levels.len()
    }

    /// (min, max) of the samples with index in `[a, b)` (clamped to the
    /// signal); (NaN, NaN) when that range is empty.
    pub fn range_min_max(&self, a: usize, b: usize) -> (f32, f32) {
        let b = b.min(self.samples.len());
        if a >= b {
            return (f32::NAN, f32::NAN);
        }
        let mut acc = (f32::INFINITY, f32::NEG_INFINITY);
        let raw = |acc: &mut (f32, f32), lo: usize, hi: usize| {
            for &s in &self.samples[lo..hi] {
                acc.0 = acc.0.min(s);
                acc.1 = acc.1.max(s);
            }
        };
        // Whole level-0 blocks inside [a, b), raw samples around them.
        let mut lo = a.div_ceil(BASE_BLOCK);
        let mut hi = b / BASE_BLOCK;
        if lo >= hi {
            raw(&mut acc, a, b);
        } else {
            raw(&mut acc, a, lo * BASE_BLOCK);
            raw(&mut acc, hi * BASE_BLOCK, b);
            // Bottom-up segment-tree walk: at each level take the odd block
            // at either end, then go up with the remaining aligned pairs.
            let mut k = 0;
            while lo < hi {
                let level = &self.levels[k];
                if lo & 1 == 1 {
                    let (m, x) = level[lo];
                    acc = (acc.0.min(m), acc.1.max(x));
                    lo += 1;
                }
                if hi & 1 == 1 {
                    hi -= 1;
                    let (m, x) = level[hi];
                    acc = (acc.0.min(m), acc.1.max(x));
                }
                lo >>= 1;
                hi >>= 1;
                k += 1;
            }
        }
        if acc.0 > acc.1 { (f32::NAN, f32::NAN) } else { acc }
    }

    /// The sample range `[a, b)` of pixel `i` of `pixels` over `[t0, t1)`
    /// (see the module docs), before clamping to the signal.
    pub fn pixel_samples(&self, t0_s: f64, t1_s: f64, pixels: usize, i: usize) -> (i64, i64) {
        let w = (t1_s - t0_s) / pixels as f64;
        let a = ((t0_s + i as f64 * w) * self.sample_rate_hz).floor() as i64;
        let b = ((t0_s + (i + 1) as f64 * w) * self.sample_rate_hz).floor() as i64;
        (a, b.max(a + 1))
    }

    /// (min, max) per pixel column of `[t0_s, t1_s)`; (NaN, NaN) for the
    /// columns outside the signal.
    pub fn envelope(&self, t0_s: f64, t1_s: f64, pixels: usize) -> Vec<(f32, f32)> {
        let mut out = Vec::with_capacity(pixels);
        if pixels == 0 || !t0_s.is_finite() || !t1_s.is_finite() || t1_s <= t0_s {
            out.resize(pixels, (f32::NAN, f32::NAN));
            return out;
        }
        let n = self.samples.len() as i64;
        for i in 0..pixels {
            let (a, b) = self.pixel_samples(t0_s, t1_s, pixels, i);
            let (a, b) = (a.clamp(0, n) as usize, b.clamp(0, n) as usize);
            out.push(self.range_min_max(a, b));
        }
        out
    }
}

fn min_max(block: &[f32]) -> (f32, f32) {
    block.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |(m, x), &s| (m.min(s), x.max(s)))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A deterministic test signal: a chirp plus noise and a few spikes.
    fn signal(n: usize) -> Vec<f32> {
        let mut state = 0x2545_f491_4f6c_dd1du64;
        (0..n)
            .map(|i| {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                let noise = (state >> 40) as f32 / (1u64 << 24) as f32 - 0.5;
                let t = i as f32 / 16_000.0;
                let spike = if i % 9973 == 17 { 0.9 } else { 0.0 };
                0.5 * (t * t * 300.0).sin() + 0.1 * noise + spike
            })
            .collect()
    }

    fn brute(samples: &[f32], a: i64, b: i64) -> (f32, f32) {
        let n = samples.len() as i64;
        let (a, b) = (a.clamp(0, n) as usize, b.clamp(0, n) as usize);
        if a >= b {
            return (f32::NAN, f32::NAN);
        }
        min_max(&samples[a..b])
    }

    fn same(x: (f32, f32), y: (f32, f32)) -> bool {
        (x.0 == y.0 || (x.0.is_nan() && y.0.is_nan())) && (x.1 == y.1 || (x.1.is_nan() && y.1.is_nan()))
    }

    #[test]
    fn ranges_match_brute_force() {
        for n in [0, 1, 63, 64, 65, 127, 128, 1000, 4096, 10_007, 100_000] {
            let s = signal(n);
            let w = Waveform::new(&s, 16_000.0);
            let mut state = 12345u64;
            for _ in 0..300 {
                state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                let a = (state >> 33) as usize % (n + 2);
                state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                let b = (state >> 33) as usize % (n + 2);
                let (a, b) = (a.min(b), a.max(b));
                assert!(same(w.range_min_max(a, b), brute(&s, a as i64, b as i64)), "n {n} [{a}, {b})");
            }
            assert!(same(w.range_min_max(0, n), brute(&s, 0, n as i64)));
        }
    }

    #[test]
    fn envelope_matches_brute_force_at_every_zoom() {
        let s = signal(160_003); // 10 s at 16 kHz, not a power of two
        let w = Waveform::new(&s, 16_000.0);
        assert!(w.levels() > 10);
        // Whole signal to 1/20 sample per pixel, ranges past either end.
        for &(t0, t1, px) in &[
            (0.0, 10.0, 1000usize),
            (0.0, 10.0, 1),
            (0.0, 10.0, 7),
            (1.234, 1.3, 800),
            (2.0, 2.001, 320),
            (-1.0, 11.0, 640),
            (9.9, 12.0, 100),
            (-3.0, -1.0, 10),
            (0.0, 10.0000625, 1601),
        ] {
            let env = w.envelope(t0, t1, px);
            assert_eq!(env.len(), px);
            for (i, e) in env.iter().enumerate() {
                let (a, b) = w.pixel_samples(t0, t1, px, i);
                assert!(same(*e, brute(&s, a, b)), "[{t0}, {t1}) / {px}: pixel {i} [{a}, {b}) {e:?}");
            }
        }
        // Columns partition the samples: every sample of [t0, t1) is in one.
        let (t0, t1, px) = (0.5, 3.5, 999);
        let mut next = w.pixel_samples(t0, t1, px, 0).0;
        for i in 0..px {
            let (a, b) = w.pixel_samples(t0, t1, px, i);
            assert!(a == next || (b == a + 1 && a == next - 1), "pixel {i}");
            next = b;
        }
        assert!(w.envelope(1.0, 1.0, 10).iter().all(|e| e.0.is_nan()));
        assert!(w.envelope(0.0, 1.0, 0).is_empty());
    }

    #[test]
    fn ten_minutes_build_and_query_time() {
        let rate = 16_000.0;
        let s = signal(10 * 60 * 16_000);
        let start = std::time::Instant::now();
        let w = Waveform::new(&s, rate);
        let build = start.elapsed();
        let start = std::time::Instant::now();
        let mut checksum = 0.0f32;
        let queries = 100;
        for q in 0..queries {
            // Whole file, then zooming towards 1 s around the middle.
            let half = 300.0 * 0.9f64.powi(q);
            let env = w.envelope(300.0 - half, 300.0 + half, 1600);
            checksum += env[800].1;
        }
        let query = start.elapsed() / queries as u32;
        let whole = {
            let start = std::time::Instant::now();
            let env = w.envelope(0.0, 600.0, 1600);
            checksum += env[0].1;
            start.elapsed()
        };
        println!(
            "waveform: 10 min at 16 kHz ({} samples, {} levels): build {:.1} ms, envelope of 1600 px {:.3} ms on average over {queries} zooms (whole file {:.3} ms) [{checksum}]",
            s.len(),
            w.levels(),
            build.as_secs_f64() * 1e3,
            query.as_secs_f64() * 1e3,
            whole.as_secs_f64() * 1e3,
        );
        assert!(w.peak() > 0.5);
    }
}
