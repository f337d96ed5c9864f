//! Zero-phase Butterworth low-pass of recovered trajectories (the paper's
//! 8 Hz smoothing), as scipy's `sosfiltfilt(butter(N, fc, fs=fs,
//! output="sos"), x)`: second-order sections from the bilinear transform
//! with pre-warping, run forward then backward, each pass started from the
//! steady state (`sosfilt_zi`) of the first sample, over the signal extended
//! at both ends by odd reflection of `padlen` = 3 (2 S + 1 − z) samples
//! (S sections, z = sections without a second-order term).
//!
//! Where a trajectory is not longer than `padlen` samples, scipy refuses;
//! here the padding shrinks to the trajectory's length − 1 (and a
//! trajectory of fewer than 2 samples is returned as is).

/// One second-order section b0 b1 b2 / 1 a1 a2 (DC gain 1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Section {
    pub b: [f64; 3],
    pub a: [f64; 2],
}

/// A designed zero-phase low-pass.
#[derive(Debug, Clone, PartialEq)]
pub struct ZeroPhaseLowpass {
    pub sections: Vec<Section>,
    /// Steady-state delays per section for a unit input (`sosfilt_zi`).
    zi: Vec<[f64; 2]>,
    pub padlen: usize,
}

/// Errors of the smoothing design.
#[derive(Debug, thiserror::Error)]
#[error("cannot design a {order}-order low-pass at {cutoff_hz} Hz for {rate_hz} Hz samples: {why}")]
pub struct SmoothError {
    pub order: usize,
    pub cutoff_hz: f64,
    pub rate_hz: f64,
    pub why: &'static str,
}

impl ZeroPhaseLowpass {
    /// Butterworth of `order` with cut-off `cutoff_hz` for samples at `rate_hz`.
    pub fn butterworth(order: usize, cutoff_hz: f64, rate_hz: f64) -> Result<Self, SmoothError> {
        let err = |why| SmoothError { order, cutoff_hz, rate_hz, why };
        if order == 0 || order > 24 {
            return Err(err("order must be 1..=24"));
        }
        if !(rate_hz.is_finite() && rate_hz > 0.0) {
            return Err(err("the sample rate must be positive"));
        }
        if !(cutoff_hz > 0.0 && cutoff_hz < rate_hz / 2.0) {
            return Err(err("the cut-off must lie between 0 and the Nyquist frequency"));
        }
        use std::f64::consts::PI;
        // Pre-warped analog cut-off, then the bilinear transform z = (2fs + s)/(2fs − s).
        let fs2 = 2.0 * rate_hz;
        let wc = fs2 * (PI * cutoff_hz / rate_hz).tan();
        let mut sections = Vec::new();
        // Analog prototype poles exp(jπ(2k + N + 1)/(2N)), k = 0..N−1; take
        // the upper-half-plane ones in pairs with their conjugates.
        for k in 0..order / 2 {
            let theta = PI * (2 * k + order + 1) as f64 / (2 * order) as f64;
            let (re, im) = (wc * theta.cos(), wc * theta.sin());
            // z = (fs2 + s)/(fs2 − s)
            let (nr, ni) = (fs2 + re, im);
            let (dr, di) = (fs2 - re, -im);
            let den = dr * dr + di * di;
            let zr = (nr * dr + ni * di) / den;
            let zi = (ni * dr - nr * di) / den;
            let a1 = -2.0 * zr;
            let a2 = zr * zr + zi * zi;
            let g = (1.0 + a1 + a2) / 4.0;
            sections.push(Section { b: [g, 2.0 * g, g], a: [a1, a2] });
        }
        if order % 2 == 1 {
            // The real pole s = −wc.
            let zr = (fs2 - wc) / (fs2 + wc);
            let g = (1.0 - zr) / 2.0;
            sections.push(Section { b: [g, g, 0.0], a: [-zr, 0.0] });
        }
        let zi = sections
            .iter()
            .map(|s| {
                // Transposed direct form II at rest with unit input and output 1.
                let z2 = s.b[2] - s.a[1];
                let z1 = s.b[1] + z2 - s.a[0];
                [z1, z2]
            })
            .collect();
        let first_order = sections.iter().filter(|s| s.b[2] == 0.0 && s.a[1] == 0.0).count();
        let padlen = 3 * (2 * sections.len() + 1 - first_order);
        Ok(Self { sections, zi, padlen })
    }

    /// Filters `x` forward and backward into `out` (same length); `scratch`
    /// is reused between calls.
    pub fn apply(&self, x: &[f64], out: &mut [f64], scratch: &mut Vec<f64>) {
        let n = x.len();
        assert_eq!(out.len(), n);
        if n < 2 {
            out.copy_from_slice(x);
            return;
        }
        let pad = self.padlen.min(n - 1);
        scratch.clear();
        scratch.reserve(n + 2 * pad);
        for i in (1..=pad).rev() {
            scratch.push(2.0 * x[0] - x[i]);
        }
        scratch.extend_from_slice(x);
        for i in 1..=pad {
            scratch.push(2.0 * x[n - 1] - x[n - 1 - i]);
        }
        self.run(scratch, false);
        self.run(scratch, true);
        out.copy_from_slice(&scratch[pad..pad + n]);
    }

    /// One pass in place (backwards when `reverse`), from the steady state
    /// of its first sample.
    fn run(&self, y: &mut [f64], reverse: bool) {
        let first = if reverse { y[y.len() - 1] } else { y[0] };
        for (s, zi) in self.sections.iter().zip(&self.zi) {
            let (mut z1, mut z2) = (zi[0] * first, zi[1] * first);
            let mut step = |v: &mut f64| {
                let x = *v;
                let out = s.b[0] * x + z1;
                z1 = s.b[1] * x - s.a[0] * out + z2;
                z2 = s.b[2] * x - s.a[1] * out;
                *v = out;
            };
            if reverse {
                y.iter_mut().rev().for_each(&mut step);
            } else {
                y.iter_mut().for_each(&mut step);
            }
        }
    }

    /// |H(e^{jω})| of one pass at `freq_hz` (the zero-phase result is its square).
    pub fn magnitude(&self, freq_hz: f64, rate_hz: f64) -> f64 {
        let w = 2.0 * std::f64::consts::PI * freq_hz / rate_hz;
        let (c1, s1, c2, s2) = (w.cos(), -w.sin(), (2.0 * w).cos(), -(2.0 * w).sin());
        self.sections
            .iter()
            .map(|s| {
                let (nr, ni) = (s.b[0] + s.b[1] * c1 + s.b[2] * c2, s.b[1] * s1 + s.b[2] * s2);
                let (dr, di) = (1.0 + s.a[0] * c1 + s.a[1] * c2, s.a[0] * s1 + s.a[1] * s2);
                ((nr * nr + ni * ni) / (dr * dr + di * di)).sqrt()
            })
            .product()
    }
}

/// Which low-pass recovered trajectories get: the paper's zero-phase
/// filter (needs the whole utterance), the causal one of the live path
/// ([`CausalLowpass`], delays the motion by its group delay), or none.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SmoothMode {
    #[default]
    ZeroPhase,
    Causal,
    None,
}

/// The causal Butterworth low-pass: the sections of
/// [`ZeroPhaseLowpass::butterworth`] run once, forward, sample by sample
/// (scipy's `sosfilt(sos, x, zi=sosfilt_zi(sos) * x[0])`: started from
/// the steady state of the first sample, so a constant passes unchanged).
/// It needs no future samples; the price is a delay, its group delay
/// ([`group_delay_samples`](Self::group_delay_samples)).
#[derive(Debug, Clone, PartialEq)]
pub struct CausalLowpass {
    pub sections: Vec<Section>,
    zi: Vec<[f64; 2]>,
}

/// The running state of a [`CausalLowpass`] on one channel.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CausalState {
    z: Vec<[f64; 2]>,
}

impl CausalLowpass {
    /// Butterworth of `order` with cut-off `cutoff_hz` for samples at `rate_hz`.
    pub fn butterworth(order: usize, cutoff_hz: f64, rate_hz: f64) -> Result<Self, SmoothError> {
        let zp = ZeroPhaseLowpass::butterworth(order, cutoff_hz, rate_hz)?;
        Ok(Self { sections: zp.sections, zi: zp.zi })
    }

    /// Filters the next sample of one channel; the first sample of a fresh
    /// `state` sets the steady state.
    pub fn step(&self, state: &mut CausalState, x: f64) -> f64 {
        if state.z.is_empty() {
            state.z = self.zi.iter().map(|zi| [zi[0] * x, zi[1] * x]).collect();
        }
        let mut v = x;
        for (s, z) in self.sections.iter().zip(state.z.iter_mut()) {
            let out = s.b[0] * v + z[0];
            z[0] = s.b[1] * v - s.a[0] * out + z[1];
            z[1] = s.b[2] * v - s.a[1] * out;
            v = out;
        }
        v
    }

    /// Filters a whole signal (what [`step`](Self::step) gives sample by sample).
    pub fn apply(&self, x: &[f64], out: &mut [f64]) {
        assert_eq!(out.len(), x.len());
        let mut state = CausalState::default();
        for (o, &v) in out.iter_mut().zip(x) {
            *o = self.step(&mut state, v);
        }
    }

    /// Group delay (samples) at `freq_hz`, from the coefficients: per
    /// section, Re(Σ k b_k z^−k / Σ b_k z^−k) − Re(Σ k a_k z^−k / Σ a_k z^−k)
    /// at z = e^{jω}, summed. At 0 Hz: Σ k b_k / Σ b_k − Σ k a_k / Σ a_k.
    pub fn group_delay_samples(&self, freq_hz: f64, rate_hz: f64) -> f64 {
        let w = 2.0 * std::f64::consts::PI * freq_hz / rate_hz;
        let delay = |c: [f64; 3]| {
            let (mut re, mut im, mut kre, mut kim) = (0.0, 0.0, 0.0, 0.0);
            for (k, ck) in c.iter().enumerate() {
                let (cos, sin) = ((k as f64 * w).cos(), -(k as f64 * w).sin());
                re += ck * cos;
                im += ck * sin;
                kre += k as f64 * ck * cos;
                kim += k as f64 * ck * sin;
            }
            (kre * re + kim * im) / (re * re + im * im)
        };
        self.sections.iter().map(|s| delay(s.b) - delay([1.0, s.a[0], s.a[1]])).sum()
    }

    /// The closed form of the group delay at 0 Hz (seconds) of the order-N
    /// Butterworth designed by the bilinear transform with pre-warping: the
    /// analog prototype's 1 / (Ω_c sin(π / 2N)) at the pre-warped cut-off
    /// Ω_c = 2 fs tan(π fc / fs) (the transform maps 0 Hz to 0 with slope
    /// dΩ/dω = fs, so the delay in seconds is kept). The independent check
    /// of [`group_delay_samples`](Self::group_delay_samples).
    pub fn analytic_dc_delay_secs(order: usize, cutoff_hz: f64, rate_hz: f64) -> f64 {
        use std::f64::consts::PI;
        let wc = 2.0 * rate_hz * (PI * cutoff_hz / rate_hz).tan();
        1.0 / (wc * (PI / (2 * order) as f64).sin())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn butterworth_response_facts() {
        for order in [1, 2, 3, 4, 6] {
            let f = ZeroPhaseLowpass::butterworth(order, 8.0, 60.0).unwrap();
            assert!((f.magnitude(0.0, 60.0) - 1.0).abs() < 1e-12);
            // −3 dB at the cut-off, monotone, |H|² = 1 / (1 + (tan(πf/fs)/tan(πfc/fs))^2N).
            assert!((f.magnitude(8.0, 60.0) - 0.5f64.sqrt()).abs() < 1e-12, "order {order}");
            for freq in [2.0, 5.0, 12.0, 20.0, 29.0] {
                let ratio = (std::f64::consts::PI * freq / 60.0).tan() / (std::f64::consts::PI * 8.0 / 60.0).tan();
                let want = (1.0 / (1.0 + ratio.powi(2 * order as i32))).sqrt();
                assert!((f.magnitude(freq, 60.0) - want).abs() < 1e-12, "order {order} at {freq} Hz");
            }
        }
        assert_eq!(ZeroPhaseLowpass::butterworth(4, 8.0, 60.0).unwrap().padlen, 15);
        assert_eq!(ZeroPhaseLowpass::butterworth(3, 8.0, 60.0).unwrap().padlen, 12);
        assert!(ZeroPhaseLowpass::butterworth(4, 30.0, 60.0).is_err());
    }

    #[test]
    fn filtfilt_keeps_constants_and_lines_and_has_no_delay() {
        let f = ZeroPhaseLowpass::butterworth(4, 8.0, 60.0).unwrap();
        let mut scratch = Vec::new();
        let x = vec![3.5; 100];
        let mut y = vec![0.0; 100];
        f.apply(&x, &mut y, &mut scratch);
        // Steady-state start: a constant passes unchanged.
        for (a, b) in x.iter().zip(&y) {
            assert!((a - b).abs() < 1e-12);
        }
        // A straight line passes unchanged away from the ends (forward and
        // backward lags cancel; the start-up transient dies out).
        let x: Vec<f64> = (0..200).map(|i| 3.0 + 0.01 * i as f64).collect();
        let mut y = vec![0.0; 200];
        f.apply(&x, &mut y, &mut scratch);
        for i in 40..160 {
            assert!((x[i] - y[i]).abs() < 1e-8, "{i}: {} vs {}", x[i], y[i]);
        }
        // A 2 Hz sine comes out in phase, scaled by |H|² (zero phase).
        let x: Vec<f64> = (0..600).map(|i| (2.0 * std::f64::consts::PI * 2.0 * i as f64 / 60.0).sin()).collect();
        let mut y = vec![0.0; 600];
        f.apply(&x, &mut y, &mut scratch);
        let g = f.magnitude(2.0, 60.0).powi(2);
        for i in 100..500 {
            assert!((y[i] - g * x[i]).abs() < 1e-6, "{i}");
        }
        // Short inputs do not fail.
        let mut y = vec![0.0; 5];
        f.apply(&[1.0, 2.0, 3.0, 2.0, 1.0], &mut y, &mut scratch);
        assert!(y.iter().all(|v| v.is_finite()));
    }

    #[test]
    fn causal_group_delay_matches_the_closed_form() {
        for (order, fc, fs) in [(4, 8.0, 60.0), (4, 8.0, 100.0), (2, 8.0, 60.0), (3, 5.0, 120.0), (1, 8.0, 60.0)] {
            let f = CausalLowpass::butterworth(order, fc, fs).unwrap();
            let computed_secs = f.group_delay_samples(0.0, fs) / fs;
            let want = CausalLowpass::analytic_dc_delay_secs(order, fc, fs);
            assert!((computed_secs - want).abs() < 1e-12, "order {order} {fc}/{fs}: {computed_secs} vs {want}");
            // Continuous in frequency: 1e-4 Hz is DC to 1e-9.
            assert!((f.group_delay_samples(1e-4, fs) / fs - want).abs() < 1e-9);
        }
        // The paper's filter at 60 frames/s: 2.613 / (120 tan(2π/15)) = 48.9 ms.
        let d = CausalLowpass::analytic_dc_delay_secs(4, 8.0, 60.0);
        assert!((d - 0.04894).abs() < 5e-5, "{d}");
    }

    #[test]
    fn causal_filter_steps_as_it_applies_and_delays_slow_motion() {
        let (fs, fc) = (60.0, 8.0);
        let f = CausalLowpass::butterworth(4, fc, fs).unwrap();
        // Constants pass unchanged from the first sample (steady-state start).
        let mut y = vec![0.0; 50];
        f.apply(&[2.5; 50], &mut y);
        assert!(y.iter().all(|v| (v - 2.5).abs() < 1e-12));
        // Same magnitude response as one pass of the zero-phase design.
        let zp = ZeroPhaseLowpass::butterworth(4, fc, fs).unwrap();
        assert_eq!(f.sections, zp.sections);
        // A ramp comes out late by the DC group delay (exactly, once the
        // transient has died: the delay of a line is τ(0)).
        let x: Vec<f64> = (0..400).map(|i| 0.01 * i as f64).collect();
        let mut y = vec![0.0; 400];
        f.apply(&x, &mut y);
        let tau = f.group_delay_samples(0.0, fs);
        for i in 200..400 {
            assert!((y[i] - 0.01 * (i as f64 - tau)).abs() < 1e-9, "{i}: {} vs {}", y[i], 0.01 * (i as f64 - tau));
        }
        // Sample by sample is the whole-signal pass, bit for bit.
        let mut state = CausalState::default();
        for (i, &v) in x.iter().enumerate() {
            assert_eq!(f.step(&mut state, v).to_bits(), y[i].to_bits());
        }
    }
}
