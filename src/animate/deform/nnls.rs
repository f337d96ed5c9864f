//! Non-negative least squares, hand-written: Lawson & Hanson's active-set
//! algorithm (Solving Least Squares Problems, 1974, ch. 23), run on the
//! normal equations as in Bro & de Jong (1997): with `G = AᵀA` and
//! `h = Aᵀb` precomputed, each frame costs O(n³) for n unknowns whatever
//! the number of rows of A. The passive-set subproblems are solved by a
//! Cholesky factorisation of `G[P, P]`; a column that is (numerically)
//! a combination of the passive ones is never let in.

/// Reusable buffers for problems of `n` unknowns (allocation-free solves).
#[derive(Debug, Clone)]
pub struct NnlsSolver {
    n: usize,
    passive: Vec<bool>,
    blocked: Vec<bool>,
    s: Vec<f64>,
    w: Vec<f64>,
    idx: Vec<usize>,
    chol: Vec<f64>,
    rhs: Vec<f64>,
}

/// What one solve did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NnlsReport {
    /// Inner iterations (subproblem solves).
    pub iterations: usize,
    /// False when the iteration limit (3n + 10 outer steps) stopped it early.
    pub converged: bool,
}

impl NnlsSolver {
    /// Buffers for `n` unknowns.
    pub fn new(n: usize) -> NnlsSolver {
        NnlsSolver {
            n,
            passive: vec![false; n],
            blocked: vec![false; n],
            s: vec![0.0; n],
            w: vec![0.0; n],
            idx: Vec::with_capacity(n),
            chol: vec![0.0; n * n],
            rhs: vec![0.0; n],
        }
    }

    /// Number of unknowns.
    pub fn unknowns(&self) -> usize {
        self.n
    }

    /// Minimises `|A x - b|²` subject to `x ≥ 0`, given `gram = AᵀA`
    /// (n × n, row-major, symmetric) and `atb = Aᵀb`; the solution goes
    /// to `x` (length n). Inputs of the wrong length give `None`.
    pub fn solve_normal(&mut self, gram: &[f64], atb: &[f64], x: &mut [f64]) -> Option<NnlsReport> {
        let n = self.n;
        if gram.len() != n * n || atb.len() != n || x.len() != n {
            return None;
        }
        x.fill(0.0);
        self.passive.fill(false);
        self.blocked.fill(false);
        let scale = atb.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        if scale == 0.0 || !scale.is_finite() {
            return Some(NnlsReport { iterations: 0, converged: scale == 0.0 });
        }
        let tol = 1e-11 * scale;
        let mut iterations = 0;
        let max_outer = 3 * n + 10;
        for _ in 0..max_outer {
            // Gradient of -|Ax - b|²/2: w = Aᵀb - AᵀA x.
            for i in 0..n {
                self.w[i] = atb[i] - (0..n).map(|j| gram[i * n + j] * x[j]).sum::<f64>();
            }
            let pick = (0..n)
                .filter(|&j| !self.passive[j] && !self.blocked[j] && self.w[j] > tol)
                .max_by(|&a, &b| self.w[a].total_cmp(&self.w[b]));
            let Some(j) = pick else {
                return Some(NnlsReport { iterations, converged: true });
            };
            self.passive[j] = true;
            let mut first = true;
            loop {
                iterations += 1;
                if !self.solve_passive(gram, atb) || (first && self.s[j] <= 0.0) {
                    // j adds nothing the passive set cannot do (dependent or
                    // a rounding-level gain): keep it out until x changes.
                    self.passive[j] = false;
                    self.blocked[j] = true;
                    break;
                }
                first = false;
                if (0..n).all(|i| !self.passive[i] || self.s[i] > 0.0) {
                    x.copy_from_slice(&self.s);
                    self.blocked.fill(false);
                    break;
                }
                // Step from x towards s until the first passive variable hits 0.
                let mut alpha = f64::INFINITY;
                let mut hit = j;
                for (i, &xi) in x.iter().enumerate() {
                    if self.passive[i] && self.s[i] <= 0.0 {
                        let a = xi / (xi - self.s[i]);
                        if a < alpha {
                            alpha = a;
                            hit = i;
                        }
                    }
                }
                for (i, xi) in x.iter_mut().enumerate() {
                    if self.passive[i] {
                        *xi += alpha * (self.s[i] - *xi);
                        if i == hit || *xi <= 0.0 {
                            *xi = 0.0;
                            self.passive[i] = false;
                        }
                    }
                }
                self.blocked.fill(false);
                if !self.passive.iter().any(|&p| p) {
                    break;
                }
            }
        }
        Some(NnlsReport { iterations, converged: false })
    }

    /// s[P] = G[P,P]⁻¹ h[P], s elsewhere 0; false when G[P,P] is not
    /// (numerically) positive definite.
    fn solve_passive(&mut self, gram: &[f64], atb: &[f64]) -> bool {
        let n = self.n;
        self.idx.clear();
        self.idx.extend((0..n).filter(|&i| self.passive[i]));
        let k = self.idx.len();
        let c = &mut self.chol;
        let max_diag = self.idx.iter().map(|&i| gram[i * n + i]).fold(0.0f64, f64::max);
        // Cholesky, lower triangle in c[r * k + col].
        for r in 0..k {
            for col in 0..=r {
                let mut sum = gram[self.idx[r] * n + self.idx[col]];
                for t in 0..col {
                    sum -= c[r * k + t] * c[col * k + t];
                }
                if r == col {
                    if sum.is_nan() || sum <= 1e-12 * max_diag {
                        return false;
                    }
                    c[r * k + r] = sum.sqrt();
                } else {
                    c[r * k + col] = sum / c[col * k + col];
                }
            }
        }
        // Forward then back substitution.
        for r in 0..k {
            let mut sum = atb[self.idx[r]];
            for t in 0..r {
                sum -= c[r * k + t] * self.rhs[t];
            }
            self.rhs[r] = sum / c[r * k + r];
        }
        for r in (0..k).rev() {
            let mut sum = self.rhs[r];
            for t in r + 1..k {
                sum -= c[t * k + r] * self.rhs[t];
            }
            self.rhs[r] = sum / c[r * k + r];
        }
        self.s.fill(0.0);
        for (r, &i) in self.idx.iter().enumerate() {
            self.s[i] = self.rhs[r];
        }
        true
    }
}

/// Non-negative least squares of a dense `rows × cols` matrix `a`
/// (column-major: column `j` is `a[j * rows..(j + 1) * rows]`) and `b`:
/// `x ≥ 0` minimising `|a x - b|`. `None` when the lengths do not match.
pub fn nnls(a: &[f64], rows: usize, cols: usize, b: &[f64]) -> Option<Vec<f64>> {
    if a.len() != rows * cols || b.len() != rows {
        return None;
    }
    let (gram, atb) = normal_equations(a, rows, cols, b);
    let mut x = vec![0.0; cols];
    NnlsSolver::new(cols).solve_normal(&gram, &atb, &mut x)?;
    Some(x)
}

/// `AᵀA` (row-major) and `Aᵀb` of a column-major `a`.
pub(crate) fn normal_equations(a: &[f64], rows: usize, cols: usize, b: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let col = |j: usize| &a[j * rows..(j + 1) * rows];
    let mut gram = vec![0.0; cols * cols];
    for i in 0..cols {
        for j in 0..=i {
            let v: f64 = col(i).iter().zip(col(j)).map(|(x, y)| x * y).sum();
            gram[i * cols + j] = v;
            gram[j * cols + i] = v;
        }
    }
    let atb = (0..cols).map(|j| col(j).iter().zip(b).map(|(x, y)| x * y).sum()).collect();
    (gram, atb)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn textbook_cases() {
        // Unconstrained optimum has a negative entry: x = [0, 0.5] is the NNLS optimum
        // of min |[1 0; 0 2] x - [-1, 1]|.
        let a = [1.0, 0.0, 0.0, 2.0];
        let x = nnls(&a, 2, 2, &[-1.0, 1.0]).unwrap();
        assert_eq!(x, vec![0.0, 0.5]);
        // Overdetermined, interior solution: exact recovery.
        let a = [1.0, 2.0, 3.0, 1.0, -1.0, 0.0, 0.5, 0.0, 1.0];
        let truth = [0.3, 0.0, 1.2];
        let b: Vec<f64> = (0..3).map(|r| (0..3).map(|c| a[c * 3 + r] * truth[c]).sum()).collect();
        let x = nnls(&a, 3, 3, &b).unwrap();
        for (u, v) in x.iter().zip(truth) {
            assert!((u - v).abs() < 1e-12, "{x:?}");
        }
        // Duplicate columns: the solution stays non-negative and fits.
        let a = [1.0, 1.0, 1.0, 1.0, 0.0, 1.0];
        let x = nnls(&a, 2, 3, &[2.0, 2.0]).unwrap();
        assert!(x.iter().all(|&v| v >= 0.0));
        assert!((x[0] + x[1] - 2.0).abs() < 1e-12 && x[2].abs() < 1e-12, "{x:?}");
        assert!(nnls(&a, 2, 2, &[1.0, 1.0]).is_none());
    }
}
