//! The project's one source of pseudo-random numbers, deterministic so that
//! every output depends on nothing but its seed. The lowest layer: it
//! imports nothing of the crate.
//!
//! * [`SplitMix64`] (Steele, Lea & Flood 2014): small and fast; the
//!   estimators' weight initialisation and minibatch order, the bootstrap
//!   of [`crate::eval::stats`], and the seeding of [`Rng`].
//! * [`Rng`]: xoshiro256++ (Blackman & Vigna) seeded through SplitMix64,
//!   with normal deviates and derived streams: the synthetic corpus.

/// SplitMix64 (Steele, Lea & Flood 2014): small, fast, and enough for
/// weight initialisation.
#[derive(Debug, Clone)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    /// One step: advances the state and returns a well-mixed word.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [−1, 1).
    pub fn uniform_pm1(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

/// xoshiro256++ (Blackman & Vigna), with a cached spare normal deviate.
#[derive(Debug, Clone)]
pub(crate) struct Rng {
    s: [u64; 4],
    spare: Option<f64>,
}

impl Rng {
    pub(crate) fn new(seed: u64) -> Self {
        let mut x = SplitMix64::new(seed);
        let s = [x.next_u64(), x.next_u64(), x.next_u64(), x.next_u64()];
        Self { s, spare: None }
    }

    /// An independent stream for `seed` and a path of tags (speaker, sentence,
    /// take, purpose...): the same tags always give the same stream, whatever
    /// else is generated.
    pub(crate) fn derive(seed: u64, tags: &[u64]) -> Self {
        let mut acc = SplitMix64::new(seed ^ 0x005E_ED0F_7A1C_FACE).next_u64();
        for &t in tags {
            acc = SplitMix64::new(acc ^ t.wrapping_mul(0xD6E8_FEB8_6659_FD93)).next_u64();
        }
        Self::new(acc)
    }

    pub(crate) fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let result = (s[0].wrapping_add(s[3])).rotate_left(23).wrapping_add(s[0]);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// Uniform in [0, 1).
    pub(crate) fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in [lo, hi).
    pub(crate) fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }

    /// Uniform in [-1, 1) (variance 1/3): the cheap white-noise source.
    pub(crate) fn sym(&mut self) -> f64 {
        2.0 * self.uniform() - 1.0
    }

    /// Standard normal (Marsaglia's polar method).
    pub(crate) fn normal(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        loop {
            let u = self.sym();
            let v = self.sym();
            let s = u * u + v * v;
            if s > 0.0 && s < 1.0 {
                let m = (-2.0 * s.ln() / s).sqrt();
                self.spare = Some(v * m);
                return u * m;
            }
        }
    }

    /// True with probability `p`.
    pub(crate) fn chance(&mut self, p: f64) -> bool {
        self.uniform() < p
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_are_reproducible_and_distinct() {
        let a: Vec<u64> = (0..4).map(|_| Rng::derive(7, &[1, 2]).next_u64()).collect();
        assert!(a.windows(2).all(|w| w[0] == w[1]));
        assert_ne!(Rng::derive(7, &[1, 2]).next_u64(), Rng::derive(7, &[2, 1]).next_u64());
        assert_ne!(Rng::derive(7, &[1]).next_u64(), Rng::derive(8, &[1]).next_u64());
    }

    /// The first outputs of the reference SplitMix64 for seed 1234567
    /// (Vigna's splitmix64.c), and the uniform's range.
    #[test]
    fn splitmix64_matches_the_reference() {
        let mut r = SplitMix64::new(1234567);
        let got: Vec<u64> = (0..3).map(|_| r.next_u64()).collect();
        assert_eq!(got, [6457827717110365317, 3203168211198807973, 9817491932198370423]);
        let mut r = SplitMix64::new(5);
        assert!((0..1000).map(|_| r.uniform_pm1()).all(|u| (-1.0..1.0).contains(&u)));
    }

    #[test]
    fn moments_are_right() {
        let mut r = Rng::new(1);
        let n = 200_000;
        let (mut s1, mut s2, mut u1) = (0.0, 0.0, 0.0);
        for _ in 0..n {
            let z = r.normal();
            s1 += z;
            s2 += z * z;
            u1 += r.uniform();
        }
        let n = n as f64;
        assert!((s1 / n).abs() < 0.01);
        assert!((s2 / n - 1.0).abs() < 0.02);
        assert!((u1 / n - 0.5).abs() < 0.005);
    }
}
