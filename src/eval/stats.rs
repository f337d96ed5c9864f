//! Paired comparisons of two estimators over the same held-out takes, as
//! researchers report them: the mean paired difference, a bootstrap 95%
//! confidence interval of it, and the Wilcoxon signed-rank test's two-sided
//! p-value.
//!
//! * Wilcoxon, as `scipy.stats.wilcoxon(a, b)` with its defaults
//!   (`zero_method="wilcox"`: zero differences are dropped;
//!   `correction=False`; `method="auto"`): with n ≤ 50 non-zero differences
//!   and no ties among their magnitudes, the exact null distribution of
//!   W+; with ties and n ≤ 13, the exact permutation distribution over all
//!   2ⁿ sign flips of the mid-ranks; otherwise the normal approximation
//!   with the tie-corrected variance. Two-sided: p = min(1, 2 · min(P(W ≤
//!   w), P(W ≥ w))). No difference at all gives p = 1 (scipy gives NaN).
//! * Bootstrap: the percentile interval of the mean difference over
//!   [`BOOTSTRAP_RESAMPLES`] resamples of the n pairs with replacement,
//!   drawn from SplitMix64 with seed [`BOOTSTRAP_SEED`], so the same data
//!   give the same interval; quantiles interpolated linearly (numpy's
//!   default). With one pair the interval is that difference.
//!
//! Checked against scipy (`tests/reference/stats_ref.py`) on fixed data:
//! Wilcoxon p to 1e-9 relative, the bootstrap interval within Monte Carlo
//! error of `scipy.stats.bootstrap(..., method="percentile")`.

use serde::Serialize;

use crate::rng::SplitMix64;

/// Resamples of the bootstrap interval.
pub const BOOTSTRAP_RESAMPLES: usize = 10_000;
/// Seed of the bootstrap's resampling.
pub const BOOTSTRAP_SEED: u64 = 0x7a1f_ace5;

/// A paired comparison `a − b`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Paired {
    /// Pairs compared.
    pub n: usize,
    /// Mean of a − b.
    pub mean_diff: f64,
    /// Bootstrap 95% interval of the mean difference.
    pub ci95: [f64; 2],
    /// Two-sided Wilcoxon signed-rank p.
    pub wilcoxon_p: f64,
}

/// Compares paired values (None without a pair, or with a non-finite value).
pub fn paired(a: &[f64], b: &[f64]) -> Option<Paired> {
    if a.len() != b.len() || a.is_empty() || a.iter().chain(b).any(|v| !v.is_finite()) {
        return None;
    }
    let d: Vec<f64> = a.iter().zip(b).map(|(x, y)| x - y).collect();
    let mean_diff = d.iter().sum::<f64>() / d.len() as f64;
    Some(Paired { n: d.len(), mean_diff, ci95: bootstrap_ci95(&d), wilcoxon_p: wilcoxon_p(&d) })
}

/// Mid-ranks (1-based) of `v`, and whether any values tie.
fn midranks(v: &[f64]) -> (Vec<f64>, bool) {
    let mut order: Vec<usize> = (0..v.len()).collect();
    order.sort_by(|&i, &j| v[i].total_cmp(&v[j]));
    let mut ranks = vec![0.0; v.len()];
    let mut ties = false;
    let mut i = 0;
    while i < order.len() {
        let mut j = i;
        while j + 1 < order.len() && v[order[j + 1]] == v[order[i]] {
            j += 1;
        }
        ties |= j > i;
        let r = (i + j) as f64 / 2.0 + 1.0;
        for &k in &order[i..=j] {
            ranks[k] = r;
        }
        i = j + 1;
    }
    (ranks, ties)
}

/// The two-sided Wilcoxon signed-rank p of the differences `d`.
pub fn wilcoxon_p(d: &[f64]) -> f64 {
    let nz: Vec<f64> = d.iter().copied().filter(|v| *v != 0.0).collect();
    let n = nz.len();
    if n == 0 {
        return 1.0;
    }
    let mags: Vec<f64> = nz.iter().map(|v| v.abs()).collect();
    let (ranks, ties) = midranks(&mags);
    let r_plus: f64 = nz.iter().zip(&ranks).filter(|(v, _)| **v > 0.0).map(|(_, r)| r).sum();
    let zeros = n < d.len();
    if n <= 50 && !ties && !zeros {
        exact_p(n, r_plus)
    } else if n <= 13 {
        permutation_p(&ranks, r_plus)
    } else {
        normal_p(n, r_plus, &mags)
    }
}

/// Exact: the number of subsets of {1..n} with each rank sum, by dynamic
/// programming (the sums fit in f64 exactly for n ≤ 50: 2⁵⁰ < 2⁵³).
fn exact_p(n: usize, r_plus: f64) -> f64 {
    let max = n * (n + 1) / 2;
    let mut counts = vec![0.0f64; max + 1];
    counts[0] = 1.0;
    for k in 1..=n {
        for s in (k..=max).rev() {
            counts[s] += counts[s - k];
        }
    }
    let total = 2f64.powi(n as i32);
    let w = r_plus.round() as usize;
    let le: f64 = counts[..=w.min(max)].iter().sum();
    let ge: f64 = counts[w.min(max)..].iter().sum();
    (2.0 * le.min(ge) / total).min(1.0)
}

/// Exact permutation over all sign flips of the mid-ranks.
fn permutation_p(ranks: &[f64], r_plus: f64) -> f64 {
    let n = ranks.len();
    let (mut le, mut ge) = (0usize, 0usize);
    let eps = 1e-9;
    for mask in 0u32..(1u32 << n) {
        let s: f64 = (0..n).filter(|i| mask & (1 << i) != 0).map(|i| ranks[i]).sum();
        if s <= r_plus + eps {
            le += 1;
        }
        if s >= r_plus - eps {
            ge += 1;
        }
    }
    let total = (1u64 << n) as f64;
    (2.0 * le.min(ge) as f64 / total).min(1.0)
}

/// Normal approximation with the tie correction, no continuity correction.
fn normal_p(n: usize, r_plus: f64, mags: &[f64]) -> f64 {
    let nf = n as f64;
    let mean = nf * (nf + 1.0) / 4.0;
    let mut sorted = mags.to_vec();
    sorted.sort_by(f64::total_cmp);
    let mut tie_term = 0.0;
    let mut i = 0;
    while i < sorted.len() {
        let j = sorted[i..].iter().take_while(|v| **v == sorted[i]).count();
        let t = j as f64;
        tie_term += t * t * t - t;
        i += j;
    }
    let var = nf * (nf + 1.0) * (2.0 * nf + 1.0) / 24.0 - tie_term / 48.0;
    if var <= 0.0 {
        return 1.0;
    }
    let z = (r_plus - mean) / var.sqrt();
    libm::erfc(z.abs() / std::f64::consts::SQRT_2).min(1.0)
}

/// Quantile `q` of sorted values, linear interpolation (numpy's default).
fn quantile(sorted: &[f64], q: f64) -> f64 {
    let pos = q * (sorted.len() - 1) as f64;
    let lo = pos.floor() as usize;
    let hi = pos.ceil() as usize;
    sorted[lo] + (sorted[hi] - sorted[lo]) * (pos - lo as f64)
}

/// Percentile bootstrap 95% interval of the mean of `d`.
pub fn bootstrap_ci95(d: &[f64]) -> [f64; 2] {
    let n = d.len();
    if n == 1 {
        return [d[0], d[0]];
    }
    let mut rng = SplitMix64::new(BOOTSTRAP_SEED);
    let mut means: Vec<f64> = (0..BOOTSTRAP_RESAMPLES)
        .map(|_| (0..n).map(|_| d[(rng.next_u64() % n as u64) as usize]).sum::<f64>() / n as f64)
        .collect();
    means.sort_by(f64::total_cmp);
    [quantile(&means, 0.025), quantile(&means, 0.975)]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Values worked out by hand: n = 3 differences all positive, the
    /// smallest possible two-sided exact p is 2 / 2³.
    #[test]
    fn exact_small_cases() {
        assert!((wilcoxon_p(&[0.1, 0.2, 0.3]) - 0.25).abs() < 1e-15);
        assert!((wilcoxon_p(&[-0.1, -0.2, -0.3]) - 0.25).abs() < 1e-15);
        // Ranks 1, 2, 3 with signs +, −, +: W+ = 4 of sums 0..6 with counts
        // 1 1 1 2 1 1 1; P(W ≥ 4) = 3/8, two-sided 0.75.
        assert!((wilcoxon_p(&[0.1, -0.2, 0.3]) - 0.75).abs() < 1e-15);
        assert_eq!(wilcoxon_p(&[0.0, 0.0]), 1.0);
    }

    #[test]
    fn midranks_of_ties() {
        let (r, ties) = midranks(&[3.0, 1.0, 3.0, 2.0]);
        assert_eq!(r, vec![3.5, 1.0, 3.5, 2.0]);
        assert!(ties);
    }

    #[test]
    fn bootstrap_is_deterministic_and_brackets_the_mean() {
        let d = [0.05, 0.1, -0.02, 0.08, 0.12, 0.03];
        let a = bootstrap_ci95(&d);
        assert_eq!(a, bootstrap_ci95(&d));
        let mean = d.iter().sum::<f64>() / 6.0;
        assert!(a[0] < mean && mean < a[1], "{a:?} around {mean}");
        assert_eq!(bootstrap_ci95(&[0.3]), [0.3, 0.3]);
        assert!(paired(&[1.0], &[f64::NAN]).is_none());
        assert!(paired(&[], &[]).is_none());
    }
}
