//! LPC to line spectrum pairs (LSP, in radians) by Chebyshev-series root
//! search (Kabal & Ramachandran 1986), and back.
//!
//! With A(z) of order P, the sum and difference polynomials
//! P(z) = A(z) + z^-(P+1) A(1/z) and Q(z) = A(z) - z^-(P+1) A(1/z)
//! have their roots on the unit circle, interlaced, when A(z) is minimum
//! phase. After removing the trivial roots (z = -1 from P and z = 1 from Q
//! for even P; z = ±1 from Q for odd P), each remaining symmetric polynomial
//! of order 2m is, on the unit circle, e^{-jmω} times a real series
//! c_m + 2 Σ_k c_{m-k} cos kω = Σ_k b_k T_k(x), x = cos ω, which is evaluated
//! by Clenshaw's recurrence. The roots are found on a grid in ω from 0 to π,
//! alternating between the two polynomials (P's first), and refined by
//! Newton's method kept inside the bracket (to rounding precision).
//!
//! Result: P strictly increasing frequencies in (0, π), the same convention
//! as MATLAB's `poly2lsf`. If the search cannot find all P roots on the
//! default grid (roots closer than a grid step), it retries on a 32× finer
//! grid; if that also fails (A(z) not minimum phase, or so close to the unit
//! circle that rounding merges roots), it applies bandwidth expansion
//! a_k <- 0.996^k a_k up to 8 times; and if even that fails, it returns the
//! LSPs of the flat filter A(z) = 1, which are kπ/(P+1), k = 1..P. Which of
//! these happened is reported as an [`LspOutcome`].

/// Largest LPC order supported (buffers are fixed size: no allocation).
pub const MAX_ORDER: usize = 64;

/// How the LSPs of one frame were obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LspOutcome {
    /// All roots found on the default grid.
    Exact,
    /// All roots found on the finer grid.
    FineGrid,
    /// Roots found after `n` rounds of bandwidth expansion (gamma = 0.996 each).
    Expanded(u8),
    /// No roots could be found: the flat-filter LSPs kπ/(P+1) were returned.
    Flat,
}

/// Reusable root finder for one LPC order: grids are precomputed.
#[derive(Debug, Clone)]
pub struct LspSolver {
    order: usize,
    coarse: Vec<f64>,
    /// T_k(x_j) of the coarse grid: (COARSE_STEPS + 1) rows × (P/2 + 2) columns,
    /// so that both series are evaluated on the whole grid as independent dot
    /// products (vectorisable) instead of one Clenshaw chain per point.
    coarse_cheb: Vec<f64>,
    fine: Vec<f64>,
}

/// Grid points in the default search (0..π in this many steps).
pub const COARSE_STEPS: usize = 64;
const FINE_STEPS: usize = COARSE_STEPS * 32;
const EXPANSION_GAMMA: f64 = 0.996;
const EXPANSION_ROUNDS: u8 = 8;

impl LspSolver {
    pub fn new(order: usize) -> Self {
        assert!((1..=MAX_ORDER).contains(&order), "LPC order {order} outside 1..={MAX_ORDER}");
        let grid = |n: usize| (0..=n).map(|j| (std::f64::consts::PI * j as f64 / n as f64).cos()).collect();
        let coarse: Vec<f64> = grid(COARSE_STEPS);
        let cols = order / 2 + 2;
        let mut coarse_cheb = vec![0.0; coarse.len() * cols];
        for (j, &x) in coarse.iter().enumerate() {
            let row = &mut coarse_cheb[j * cols..(j + 1) * cols];
            row[0] = 1.0;
            if cols > 1 {
                row[1] = x;
            }
            for k in 2..cols {
                row[k] = 2.0 * x * row[k - 1] - row[k - 2];
            }
        }
        Self { order, coarse, coarse_cheb, fine: grid(FINE_STEPS) }
    }

    pub fn order(&self) -> usize {
        self.order
    }

    /// LSPs (radians, increasing, in (0, π)) of `a` = [1, a1, .., aP] into `lsp[0..P]`.
    pub fn lpc_to_lsp(&self, a: &[f64], lsp: &mut [f64]) -> LspOutcome {
        let p = self.order;
        assert!(a.len() == p + 1 && lsp.len() == p, "lpc_to_lsp: wrong buffer sizes");
        if a.iter().all(|v| v.is_finite()) {
            let (sp, sq) = series_pair(a);
            let cols = p / 2 + 2;
            let mut on_grid = [[0.0; COARSE_STEPS + 1]; 2];
            for (j, row) in self.coarse_cheb.chunks_exact(cols).enumerate() {
                for (which, s) in [&sp, &sq].into_iter().enumerate() {
                    let mut acc = 0.0;
                    for k in 0..=s.m {
                        acc += s.b[k] * row[k];
                    }
                    on_grid[which][j] = acc;
                }
            }
            if find_roots(&sp, &sq, &self.coarse, |w, j| on_grid[w][j], lsp) {
                return LspOutcome::Exact;
            }
            if find_roots_of(a, &self.fine, lsp) {
                return LspOutcome::FineGrid;
            }
            let mut expanded = [0.0; MAX_ORDER + 1];
            let expanded = &mut expanded[..=p];
            expanded.copy_from_slice(a);
            for round in 1..=EXPANSION_ROUNDS {
                super::lpc::expand_bandwidth(expanded, EXPANSION_GAMMA);
                if find_roots_of(expanded, &self.fine, lsp) {
                    return LspOutcome::Expanded(round);
                }
            }
        }
        flat_lsp(lsp);
        LspOutcome::Flat
    }
}

/// The LSPs of A(z) = 1: kπ/(P+1), k = 1..P.
pub fn flat_lsp(lsp: &mut [f64]) {
    let n = lsp.len() as f64 + 1.0;
    for (k, w) in lsp.iter_mut().enumerate() {
        *w = std::f64::consts::PI * (k as f64 + 1.0) / n;
    }
}

/// Chebyshev coefficients b[0..=m] of the two deflated polynomials.
struct Series {
    b: [f64; MAX_ORDER / 2 + 2],
    /// Chebyshev coefficients of the derivative (d[0] already halved).
    d: [f64; MAX_ORDER / 2 + 2],
    m: usize,
}

impl Series {
    /// From the first m+1 coefficients c[0..=m] of a symmetric polynomial of order 2m.
    fn from_symmetric(c: &[f64], m: usize) -> Self {
        let mut b = [0.0; MAX_ORDER / 2 + 2];
        b[0] = c[m];
        for k in 1..=m {
            b[k] = 2.0 * c[m - k];
        }
        // d_{k-1} = d_{k+1} + 2k b_k, from the top (d_m = d_{m+1} = 0).
        let mut d = [0.0; MAX_ORDER / 2 + 2];
        for k in (1..=m).rev() {
            d[k - 1] = d[k + 1] + 2.0 * k as f64 * b[k];
        }
        d[0] *= 0.5;
        Self { b, d, m }
    }

    /// Value and slope at x: two Clenshaw recurrences run side by side.
    #[inline]
    fn eval_with_slope(&self, x: f64) -> (f64, f64) {
        let (mut y1, mut y2) = (0.0, 0.0);
        let (mut z1, mut z2) = (0.0, 0.0);
        let two_x = 2.0 * x;
        for k in (1..=self.m).rev() {
            let y = self.b[k] + two_x * y1 - y2;
            y2 = y1;
            y1 = y;
            let z = self.d[k] + two_x * z1 - z2;
            z2 = z1;
            z1 = z;
        }
        (self.b[0] + x * y1 - y2, self.d[0] + x * z1 - z2)
    }

    /// Σ b_k T_k(x) by Clenshaw's recurrence.
    #[inline]
    fn eval(&self, x: f64) -> f64 {
        let (mut y1, mut y2) = (0.0, 0.0);
        let two_x = 2.0 * x;
        for k in (1..=self.m).rev() {
            let y = self.b[k] + two_x * y1 - y2;
            y2 = y1;
            y1 = y;
        }
        self.b[0] + x * y1 - y2
    }
}

/// Builds the two series (sum polynomial first) for `a` of order p.
fn series_pair(a: &[f64]) -> (Series, Series) {
    let p = a.len() - 1;
    // P and Q coefficients 0..=p+1 (only the first half is needed, but the
    // deflation recurrences run from the low end).
    let mut pc = [0.0; MAX_ORDER + 2];
    let mut qc = [0.0; MAX_ORDER + 2];
    for k in 0..=p + 1 {
        let ak = if k <= p { a[k] } else { 0.0 };
        let ar = if k >= 1 { a[p + 1 - k] } else { 0.0 };
        pc[k] = ak + ar;
        qc[k] = ak - ar;
    }
    if p % 2 == 0 {
        // P / (1 + z^-1) and Q / (1 - z^-1): symmetric, order p.
        let m = p / 2;
        let mut pd = [0.0; MAX_ORDER + 2];
        let mut qd = [0.0; MAX_ORDER + 2];
        pd[0] = pc[0];
        qd[0] = qc[0];
        for k in 1..=m {
            pd[k] = pc[k] - pd[k - 1];
            qd[k] = qc[k] + qd[k - 1];
        }
        (Series::from_symmetric(&pd, m), Series::from_symmetric(&qd, m))
    } else {
        // P itself is symmetric of order p+1; Q / (1 - z^-2) has order p-1.
        let mp = (p + 1) / 2;
        let mq = (p - 1) / 2;
        let mut qd = [0.0; MAX_ORDER + 2];
        for k in 0..=mq {
            qd[k] = qc[k] + if k >= 2 { qd[k - 2] } else { 0.0 };
        }
        (Series::from_symmetric(&pc, mp), Series::from_symmetric(&qd, mq))
    }
}

/// Root of `s` in the bracket [lo, hi] (x domain; f_lo = s(lo), f_hi = s(hi)
/// of opposite signs): Newton's method from the secant estimate, kept
/// inside the shrinking bracket (a step that would leave it bisects
/// instead), until a step is below 1e-12 (so the error, of the order of its
/// square, is below rounding).
fn refine(s: &Series, mut lo: f64, mut f_lo: f64, mut hi: f64, f_hi: f64) -> f64 {
    let mut x = (lo * f_hi - hi * f_lo) / (f_hi - f_lo);
    if !(x.is_finite() && (x - lo) * (x - hi) <= 0.0) {
        x = 0.5 * (lo + hi);
    }
    for _ in 0..100 {
        let (f, slope) = s.eval_with_slope(x);
        if f == 0.0 {
            return x;
        }
        if (f > 0.0) == (f_lo > 0.0) {
            lo = x;
            f_lo = f;
        } else {
            hi = x;
        }
        let step = f / slope;
        // Quadratic convergence: after a Newton step of under 1e-12 the
        // error is of the order of its square, below rounding.
        if step.abs() < 1e-12 {
            return x - step;
        }
        let mut next = x - step;
        if !(next.is_finite() && (next - lo) * (next - hi) < 0.0) {
            next = 0.5 * (lo + hi);
        }
        if (hi - lo).abs() < 1e-15 {
            return next;
        }
        x = next;
    }
    x
}

/// Alternating grid search; true when all p roots were found, strictly
/// increasing in ω and inside (0, π).
fn find_roots_of(a: &[f64], grid: &[f64], lsp: &mut [f64]) -> bool {
    let (sp, sq) = series_pair(a);
    find_roots(&sp, &sq, grid, |w, j| [&sp, &sq][w].eval(grid[j]), lsp)
}

/// The search itself; `on_grid(poly, j)` is the value of poly 0 (sum) or 1
/// (difference) at `grid[j]`.
fn find_roots(sp: &Series, sq: &Series, grid: &[f64], on_grid: impl Fn(usize, usize) -> f64, lsp: &mut [f64]) -> bool {
    let p = lsp.len();
    let polys = [sp, sq];
    let mut which = 0;
    let mut x_lo = grid[0];
    let mut f_lo = on_grid(which, 0);
    let mut found = 0;
    let mut j = 1;
    while found < p && j < grid.len() {
        let x_hi = grid[j];
        let f_hi = on_grid(which, j);
        if f_lo == 0.0 || (f_lo > 0.0) != (f_hi > 0.0) || f_hi == 0.0 {
            let root = if f_lo == 0.0 {
                x_lo
            } else if f_hi == 0.0 {
                x_hi
            } else {
                refine(polys[which], x_lo, f_lo, x_hi, f_hi)
            };
            lsp[found] = root.clamp(-1.0, 1.0).acos();
            found += 1;
            which ^= 1;
            x_lo = root;
            f_lo = polys[which].eval(x_lo);
            if f_hi == 0.0 && x_lo == x_hi {
                j += 1;
            }
        } else {
            x_lo = x_hi;
            f_lo = f_hi;
            j += 1;
        }
    }
    if found < p {
        return false;
    }
    let mut prev = 0.0;
    for &w in lsp.iter() {
        if !(w > prev && w < std::f64::consts::PI) {
            return false;
        }
        prev = w;
    }
    true
}

/// LSPs back to A(z): a[0..=P] from `lsp[0..P]` (increasing, radians).
///
/// P(z) is the product of (1 - 2 cos ω z^-1 + z^-2) over the odd-numbered
/// LSPs (1st, 3rd, ...), Q(z) over the even-numbered ones, times the trivial
/// factors; A = (P + Q) / 2.
pub fn lsp_to_lpc(lsp: &[f64], a: &mut [f64]) {
    let p = lsp.len();
    assert_eq!(a.len(), p + 1);
    let mut pp = vec![0.0; p + 3];
    let mut qq = vec![0.0; p + 3];
    pp[0] = 1.0;
    qq[0] = 1.0;
    let mut lp = 0;
    let mut lq = 0;
    let mul_section = |poly: &mut Vec<f64>, len: &mut usize, c: f64| {
        // poly (order len) * (1 + c z^-1 + z^-2)
        for k in (0..=*len + 2).rev() {
            let mut v = poly[k];
            if k >= 1 {
                v += c * poly[k - 1];
            }
            if k >= 2 {
                v += poly[k - 2];
            }
            poly[k] = v;
        }
        *len += 2;
    };
    for (i, &w) in lsp.iter().enumerate() {
        if i % 2 == 0 {
            mul_section(&mut pp, &mut lp, -2.0 * w.cos());
        } else {
            mul_section(&mut qq, &mut lq, -2.0 * w.cos());
        }
    }
    let mul_trivial = |poly: &mut Vec<f64>, len: &mut usize, shift: usize, sign: f64| {
        for k in (shift..=*len + shift).rev() {
            poly[k] += sign * poly[k - shift];
        }
        *len += shift;
    };
    if p % 2 == 0 {
        mul_trivial(&mut pp, &mut lp, 1, 1.0);
        mul_trivial(&mut qq, &mut lq, 1, -1.0);
    } else {
        mul_trivial(&mut qq, &mut lq, 2, -1.0);
    }
    for k in 0..=p {
        a[k] = 0.5 * (pp[k] + qq[k]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::lpc::reflection_to_lpc;

    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> f64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            (self.0 >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    #[test]
    fn matlab_poly2lsf_example() {
        // MATLAB documentation of poly2lsf: a = [1 0.6149 0.9899 0 0.0031 -0.0082]
        // gives lsf = [0.7842 1.5605 1.8776 1.8984 2.3593] (odd order 5).
        let a = [1.0, 0.6149, 0.9899, 0.0, 0.0031, -0.0082];
        let expected = [0.7842, 1.5605, 1.8776, 1.8984, 2.3593];
        let solver = LspSolver::new(5);
        let mut lsp = [0.0; 5];
        let outcome = solver.lpc_to_lsp(&a, &mut lsp);
        assert_eq!(outcome, LspOutcome::Exact);
        for (x, y) in lsp.iter().zip(expected) {
            assert!((x - y).abs() < 5e-5, "{lsp:?}");
        }
    }

    #[test]
    fn flat_filter_gives_uniform_lsp() {
        for p in [1, 2, 5, 10, 11] {
            let mut a = vec![0.0; p + 1];
            a[0] = 1.0;
            let mut lsp = vec![0.0; p];
            let solver = LspSolver::new(p);
            assert_eq!(solver.lpc_to_lsp(&a, &mut lsp), LspOutcome::Exact);
            for (k, w) in lsp.iter().enumerate() {
                let want = std::f64::consts::PI * (k + 1) as f64 / (p + 1) as f64;
                assert!((w - want).abs() < 1e-12, "p {p}: {lsp:?}");
            }
        }
    }

    #[test]
    fn round_trip_random_stable_filters() {
        let mut rng = Rng(0xDEADBEEF12345);
        for p in 2..=20 {
            for _ in 0..50 {
                let refl: Vec<f64> = (0..p).map(|_| 0.95 * (2.0 * rng.next() - 1.0)).collect();
                let mut a = vec![0.0; p + 1];
                reflection_to_lpc(&refl, &mut a);
                let solver = LspSolver::new(p);
                let mut lsp = vec![0.0; p];
                let outcome = solver.lpc_to_lsp(&a, &mut lsp);
                assert!(matches!(outcome, LspOutcome::Exact | LspOutcome::FineGrid), "p {p}: {outcome:?}");
                assert!(lsp.windows(2).all(|w| w[0] < w[1]));
                assert!(lsp[0] > 0.0 && lsp[p - 1] < std::f64::consts::PI);
                let mut back = vec![0.0; p + 1];
                lsp_to_lpc(&lsp, &mut back);
                for (x, y) in back.iter().zip(&a) {
                    assert!((x - y).abs() < 1e-9, "p {p}: {back:?} vs {a:?}");
                }
            }
        }
    }

    #[test]
    fn lsp_of_known_lsp_filter() {
        // Random interlaced LSPs -> A(z) -> LSPs again.
        let mut rng = Rng(77);
        for p in [2, 3, 9, 10, 16] {
            let mut w: Vec<f64> = (0..p).map(|_| 0.05 + (std::f64::consts::PI - 0.1) * rng.next()).collect();
            w.sort_by(f64::total_cmp);
            let mut a = vec![0.0; p + 1];
            lsp_to_lpc(&w, &mut a);
            let mut lsp = vec![0.0; p];
            LspSolver::new(p).lpc_to_lsp(&a, &mut lsp);
            for (x, y) in lsp.iter().zip(&w) {
                assert!((x - y).abs() < 1e-7, "p {p}: {lsp:?} vs {w:?}");
            }
        }
    }

    #[test]
    fn unstable_or_nan_filters_still_give_valid_lsps() {
        let solver = LspSolver::new(4);
        let mut lsp = [0.0; 4];
        // Roots outside the unit circle: not minimum phase.
        let outcome = solver.lpc_to_lsp(&[1.0, -3.0, 4.0, -2.5, 1.2], &mut lsp);
        assert_ne!(outcome, LspOutcome::Exact);
        assert!(lsp.windows(2).all(|w| w[0] < w[1]) && lsp[0] > 0.0 && lsp[3] < std::f64::consts::PI);
        let outcome = solver.lpc_to_lsp(&[1.0, f64::NAN, 0.0, 0.0, 0.0], &mut lsp);
        assert_eq!(outcome, LspOutcome::Flat);
        assert!((lsp[0] - std::f64::consts::PI / 5.0).abs() < 1e-15);
    }
}
