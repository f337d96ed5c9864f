//! Linear prediction by the autocorrelation method and the Levinson-Durbin
//! recursion.
//!
//! Convention (MATLAB `lpc`, scipy): A(z) = 1 + a1 z^-1 + ... + aP z^-P, the
//! predictor being x[n] ≈ -(a1 x[n-1] + ... + aP x[n-P]). Slices in, caller
//! buffers out; nothing here allocates.

/// What the recursion did with one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LpcFit {
    /// Final prediction error energy (r0 times the product of 1 - k_i^2).
    pub error: f64,
    /// The order the recursion reached: the requested order, unless a
    /// reflection coefficient reached |k| >= 1 through rounding (then the
    /// coefficients above this order are 0) or the frame had no energy (0).
    pub order: usize,
}

impl LpcFit {
    /// True when the frame had no usable energy (A(z) = 1 was returned).
    pub fn is_degenerate(&self) -> bool {
        self.order == 0
    }
}

/// Autocorrelation r[k] = sum_n x[n] x[n-k], k = 0..r.len().
pub fn autocorrelation(x: &[f64], r: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    let dot_fn: fn(&[f64], &[f64]) -> f64 =
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
            // SAFETY: the CPU has AVX2 and FMA, checked just above.
            |a, b| unsafe { dot_avx2(a, b) }
        } else {
            dot
        };
    #[cfg(not(target_arch = "x86_64"))]
    let dot_fn = dot;
    for (lag, out) in r.iter_mut().enumerate() {
        *out = if lag < x.len() { dot_fn(&x[..x.len() - lag], &x[lag..]) } else { 0.0 };
    }
}

/// Dot product with four independent accumulators (portable).
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0f64; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for i in 0..4 {
            acc[i] += x[i] * y[i];
        }
    }
    let mut tail = 0.0;
    for (x, y) in ra.iter().zip(rb) {
        tail += x * y;
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

/// Dot product with two 4-wide fused multiply-add accumulators.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn dot_avx2(a: &[f64], b: &[f64]) -> f64 {
    use std::arch::x86_64::*;
    let n = a.len().min(b.len());
    let (pa, pb) = (a.as_ptr(), b.as_ptr());
    let mut acc0 = _mm256_setzero_pd();
    let mut acc1 = _mm256_setzero_pd();
    let mut i = 0;
    // SAFETY: every load reads a[i..i+8] and b[i..i+8] with i + 8 <= n.
    unsafe {
        while i + 8 <= n {
            acc0 = _mm256_fmadd_pd(_mm256_loadu_pd(pa.add(i)), _mm256_loadu_pd(pb.add(i)), acc0);
            acc1 = _mm256_fmadd_pd(_mm256_loadu_pd(pa.add(i + 4)), _mm256_loadu_pd(pb.add(i + 4)), acc1);
            i += 8;
        }
    }
    let mut lanes = [0.0f64; 4];
    // SAFETY: `lanes` holds 4 f64.
    unsafe { _mm256_storeu_pd(lanes.as_mut_ptr(), _mm256_add_pd(acc0, acc1)) };
    let mut sum = (lanes[0] + lanes[1]) + (lanes[2] + lanes[3]);
    while i < n {
        sum += a[i] * b[i];
        i += 1;
    }
    sum
}

#[cfg(test)]
#[test]
fn dot_products_agree() {
    let a: Vec<f64> = (0..403).map(|i| (i as f64 * 0.37).sin()).collect();
    let b: Vec<f64> = (0..403).map(|i| (i as f64 * 0.11).cos()).collect();
    let exact: f64 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
    assert!((dot(&a, &b) - exact).abs() < 1e-12);
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        assert!((unsafe { dot_avx2(&a, &b) } - exact).abs() < 1e-12);
    }
}

/// The Levinson-Durbin recursion: from autocorrelation `r[0..=p]` to
/// `a[0..=p]` (a[0] = 1) and reflection coefficients `refl[0..p]`, where
/// p = a.len() - 1.
///
/// Stable by construction: the autocorrelation method gives |k| < 1 in exact
/// arithmetic; if rounding ever gives |k| >= 1 (near-singular frames such as
/// DC or a pure tone), the recursion stops at the last stable order and the
/// remaining coefficients are 0. A frame with r0 <= 0 or non-finite values
/// gives A(z) = 1 (`order` 0).
pub fn levinson_durbin(r: &[f64], a: &mut [f64], refl: &mut [f64]) -> LpcFit {
    let p = a.len() - 1;
    assert!(r.len() > p && refl.len() >= p, "levinson_durbin: buffers too short");
    a.fill(0.0);
    a[0] = 1.0;
    refl.fill(0.0);
    let r0 = r[0];
    if !(r0 > 0.0 && r0.is_finite()) || r[..=p].iter().any(|v| !v.is_finite()) {
        return LpcFit { error: 0.0, order: 0 };
    }
    let mut err = r0;
    for i in 1..=p {
        let mut acc = r[i];
        for j in 1..i {
            acc += a[j] * r[i - j];
        }
        let k = -acc / err;
        if !(k.abs() < 1.0) {
            return LpcFit { error: err, order: i - 1 };
        }
        // a_new[j] = a[j] + k a[i-j], in place by pairs (j, i-j).
        let (mut lo, mut hi) = (1, i - 1);
        while lo < hi {
            let (al, ah) = (a[lo], a[hi]);
            a[lo] = al + k * ah;
            a[hi] = ah + k * al;
            lo += 1;
            hi -= 1;
        }
        if lo == hi {
            a[lo] += k * a[lo];
        }
        a[i] = k;
        refl[i - 1] = k;
        let next = err * (1.0 - k * k);
        if !(next > 0.0) {
            // Perfectly predictable to rounding: keep this order's filter,
            // which is stable (|k| < 1), with a zero error floor.
            return LpcFit { error: 0.0, order: i };
        }
        err = next;
    }
    LpcFit { error: err, order: p }
}

/// Bandwidth expansion: a_k <- gamma^k a_k, which moves every pole radially
/// inwards by the factor gamma (gamma = exp(-pi B / fs) widens each formant
/// bandwidth by B Hz at sampling rate fs).
pub fn expand_bandwidth(a: &mut [f64], gamma: f64) {
    let mut g = 1.0;
    for c in a.iter_mut() {
        *c *= g;
        g *= gamma;
    }
}

/// The gamma of [`expand_bandwidth`] for `bandwidth_hz` at `sample_rate_hz`.
pub fn bandwidth_gamma(bandwidth_hz: f64, sample_rate_hz: f64) -> f64 {
    (-std::f64::consts::PI * bandwidth_hz / sample_rate_hz).exp()
}

/// Reflection coefficients to A(z) (the step-up recursion); used by tests to
/// build known stable filters. `a.len()` = `refl.len()` + 1.
pub fn reflection_to_lpc(refl: &[f64], a: &mut [f64]) {
    assert_eq!(a.len(), refl.len() + 1);
    a.fill(0.0);
    a[0] = 1.0;
    for (idx, &k) in refl.iter().enumerate() {
        let i = idx + 1;
        let (mut lo, mut hi) = (1, i - 1);
        while lo < hi {
            let (al, ah) = (a[lo], a[hi]);
            a[lo] = al + k * ah;
            a[hi] = ah + k * al;
            lo += 1;
            hi -= 1;
        }
        if lo == hi && i > 1 {
            a[lo] += k * a[lo];
        }
        a[i] = k;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Exact autocorrelation of the AR process 1/A(z) driven by unit white
    /// noise, from its reflection coefficients (the inverse Levinson or
    /// "step-down then step-up" relation, computed independently here via the
    /// impulse response of 1/A(z) summed to convergence).
    fn ar_autocorrelation(a: &[f64], lags: usize) -> Vec<f64> {
        // h = impulse response of 1/A(z); r[k] = sum_n h[n] h[n+k].
        let n = 20_000;
        let mut h = vec![0.0; n];
        for i in 0..n {
            let mut v = if i == 0 { 1.0 } else { 0.0 };
            for (j, &aj) in a.iter().enumerate().skip(1) {
                if i >= j {
                    v -= aj * h[i - j];
                }
            }
            h[i] = v;
        }
        (0..=lags).map(|k| (0..n - k).map(|i| h[i] * h[i + k]).sum()).collect()
    }

    fn known_ar10() -> Vec<f64> {
        // Poles at known radii and angles: a clearly stable AR(10).
        let poles = [(0.95, 0.3), (0.9, 0.9), (0.85, 1.6), (0.8, 2.2), (0.7, 2.8)];
        let mut a = vec![1.0];
        for (rad, ang) in poles {
            let sec = [1.0, -2.0 * rad * f64::cos(ang), rad * rad];
            let mut next = vec![0.0; a.len() + 2];
            for (i, &ai) in a.iter().enumerate() {
                for (j, &sj) in sec.iter().enumerate() {
                    next[i + j] += ai * sj;
                }
            }
            a = next;
        }
        a
    }

    #[test]
    fn recovers_known_ar10_from_exact_autocorrelation() {
        let a_true = known_ar10();
        let r = ar_autocorrelation(&a_true, 10);
        let mut a = [0.0; 11];
        let mut k = [0.0; 10];
        let fit = levinson_durbin(&r, &mut a, &mut k);
        assert_eq!(fit.order, 10);
        for (x, y) in a.iter().zip(&a_true) {
            assert!((x - y).abs() < 1e-9, "{a:?} vs {a_true:?}");
        }
        // Unit-variance driving noise: the prediction error is r0 * prod(1-k^2) = 1.
        assert!((fit.error - 1.0).abs() < 1e-9, "error {}", fit.error);
    }

    #[test]
    fn recovers_known_ar10_from_filtered_noise() {
        let a_true = known_ar10();
        // 10 s at 8 kHz of white noise (xorshift + Box-Muller) through 1/A(z).
        let n = 80_000;
        let mut state = 0x9E3779B97F4A7C15u64;
        let mut uniform = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            ((state >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        };
        let mut x = vec![0.0; n];
        for i in 0..n {
            let e = (-2.0 * uniform().ln()).sqrt() * (2.0 * std::f64::consts::PI * uniform()).cos();
            let mut v = e;
            for (j, &aj) in a_true.iter().enumerate().skip(1) {
                if i >= j {
                    v -= aj * x[i - j];
                }
            }
            x[i] = v;
        }
        let mut r = [0.0; 11];
        autocorrelation(&x, &mut r);
        let mut a = [0.0; 11];
        let mut k = [0.0; 10];
        levinson_durbin(&r, &mut a, &mut k);
        let worst = a.iter().zip(&a_true).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
        assert!(worst < 2e-2, "worst coefficient error {worst}: {a:?}");
    }

    #[test]
    fn silence_gives_flat_filter() {
        let mut a = [0.0; 11];
        let mut k = [0.0; 10];
        let fit = levinson_durbin(&[0.0; 11], &mut a, &mut k);
        assert!(fit.is_degenerate());
        assert_eq!(a[0], 1.0);
        assert!(a[1..].iter().all(|&v| v == 0.0));
        let fit = levinson_durbin(&[f64::NAN; 11], &mut a, &mut k);
        assert!(fit.is_degenerate());
    }

    #[test]
    fn reflection_round_trip() {
        let refl = [0.5, -0.3, 0.8, 0.1, -0.6];
        let mut a = [0.0; 6];
        reflection_to_lpc(&refl, &mut a);
        let r = ar_autocorrelation(&a, 5);
        let mut a2 = [0.0; 6];
        let mut k2 = [0.0; 5];
        levinson_durbin(&r, &mut a2, &mut k2);
        for (x, y) in k2.iter().zip(&refl) {
            assert!((x - y).abs() < 1e-9);
        }
    }
}
