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
}
