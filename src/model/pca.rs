//! Principal components of the training face vectors (the paper's eq. 1-4):
//! covariance of the centred frames, symmetric eigendecomposition, K
//! components by explained-variance fraction (default 0.99) or fixed.

use nalgebra::{DMatrix, SymmetricEigen};
use serde::{Deserialize, Serialize};

use super::ModelError;

/// How many components to keep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PcaParams {
    /// Keep the fewest components whose variance reaches this fraction.
    pub variance_fraction: f64,
    /// Keep exactly this many instead (overrides the fraction).
    pub components: Option<usize>,
}

impl Default for PcaParams {
    fn default() -> Self {
        Self { variance_fraction: 0.99, components: None }
    }
}

impl PcaParams {
    pub fn check(&self) -> Result<(), ModelError> {
        if !(self.variance_fraction > 0.0 && self.variance_fraction <= 1.0) {
            return Err(ModelError::Params(format!("variance fraction {} outside (0, 1]", self.variance_fraction)));
        }
        if self.components == Some(0) {
            return Err(ModelError::Params("0 PCA components asked for".into()));
        }
        Ok(())
    }

    /// Fits on `x` (frames × dims, complete rows only).
    pub fn fit(&self, x: &DMatrix<f64>) -> Result<Pca, ModelError> {
        self.check()?;
        let (n, d) = x.shape();
        if n < 2 {
            return Err(ModelError::Data(format!("PCA needs at least 2 training frames, got {n}")));
        }
        if x.iter().any(|v| !v.is_finite()) {
            return Err(ModelError::Data("PCA input has NaN or Inf".into()));
        }
        let mean: Vec<f64> = (0..d).map(|j| x.column(j).mean()).collect();
        let mut centred = x.clone();
        for j in 0..d {
            centred.column_mut(j).add_scalar_mut(-mean[j]);
        }
        let cov = centred.tr_mul(&centred) / (n as f64 - 1.0);
        let eig = SymmetricEigen::new(cov);
        let mut order: Vec<usize> = (0..d).collect();
        order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]).then(a.cmp(&b)));
        let eigenvalues: Vec<f64> = order.iter().map(|&i| eig.eigenvalues[i].max(0.0)).collect();
        let total: f64 = eigenvalues.iter().sum();
        if !(total > 0.0) {
            return Err(ModelError::Data("every face coordinate is constant over the training frames".into()));
        }
        let k = match self.components {
            Some(k) => {
                if k > d {
                    return Err(ModelError::Params(format!("{k} PCA components asked for, the data has {d} dimensions")));
                }
                k
            }
            None => {
                let mut acc = 0.0;
                let mut k = d;
                for (i, v) in eigenvalues.iter().enumerate() {
                    acc += v;
                    if acc / total >= self.variance_fraction - 1e-12 {
                        k = i + 1;
                        break;
                    }
                }
                k
            }
        };
        let mut components = Vec::with_capacity(k * d);
        for &i in order.iter().take(k) {
            let v = eig.eigenvectors.column(i);
            // Sign convention: the largest-magnitude entry is positive, so
            // that the basis does not depend on the eigensolver's whim.
            let (mut big, mut at) = (0.0f64, 0);
            for (j, &c) in v.iter().enumerate() {
                if c.abs() > big {
                    big = c.abs();
                    at = j;
                }
            }
            let sign = if v[at] < 0.0 { -1.0 } else { 1.0 };
            components.extend(v.iter().map(|c| c * sign));
        }
        let explained = eigenvalues[..k].iter().sum::<f64>() / total;
        Ok(Pca { dims: d, k, mean, components, eigenvalues, variance_explained: explained })
    }
}

/// A fitted PCA: x ≈ U p + mean, with U's columns the K components.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Pca {
    pub dims: usize,
    pub k: usize,
    pub mean: Vec<f64>,
    /// K × dims, row-major: row i is component i (unit length).
    pub components: Vec<f64>,
    /// Every eigenvalue of the covariance, descending.
    pub eigenvalues: Vec<f64>,
    /// Fraction of the training variance the K components hold.
    pub variance_explained: f64,
}

impl Pca {
    pub fn component(&self, i: usize) -> &[f64] {
        &self.components[i * self.dims..(i + 1) * self.dims]
    }

    /// p = Uᵀ (x − mean) for each row of `x` (frames × dims) → frames × K.
    pub fn project(&self, x: &DMatrix<f64>) -> DMatrix<f64> {
        let n = x.nrows();
        DMatrix::from_fn(n, self.k, |r, i| {
            self.component(i).iter().enumerate().map(|(j, u)| u * (x[(r, j)] - self.mean[j])).sum()
        })
    }

    /// x = U p + mean for each row of `p` (frames × K) → frames × dims.
    pub fn reconstruct(&self, p: &DMatrix<f64>) -> DMatrix<f64> {
        let n = p.nrows();
        let mut x = DMatrix::from_fn(n, self.dims, |_, j| self.mean[j]);
        for i in 0..self.k {
            let u = self.component(i);
            for r in 0..n {
                let c = p[(r, i)];
                for (j, uj) in u.iter().enumerate() {
                    x[(r, j)] += c * uj;
                }
            }
        }
        x
    }

    pub(crate) fn check_shapes(&self) -> Result<(), String> {
        if self.k == 0 || self.k > self.dims {
            return Err(format!("PCA keeps {} of {} components", self.k, self.dims));
        }
        if self.mean.len() != self.dims || self.components.len() != self.k * self.dims || self.eigenvalues.len() != self.dims {
            return Err("PCA arrays do not match its dimensions".into());
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_known_axes_and_variances() {
        // Points on a known 2D ellipse embedded in 3D: variances 9 and 1
        // along orthonormal axes a and b, none along their normal.
        let a = [0.6, 0.8, 0.0];
        let b = [0.0, 0.0, 1.0];
        let n = 4000;
        let x = DMatrix::from_fn(n, 3, |r, j| {
            let t = 2.0 * std::f64::consts::PI * r as f64 / n as f64;
            10.0 + 3.0 * 2f64.sqrt() * t.cos() * a[j] + 2f64.sqrt() * t.sin() * b[j]
        });
        let pca = PcaParams::default().fit(&x).unwrap();
        assert_eq!(pca.k, 2);
        let scale = n as f64 / (n as f64 - 1.0);
        assert!((pca.eigenvalues[0] - 9.0 * scale).abs() < 1e-9, "{:?}", pca.eigenvalues);
        assert!((pca.eigenvalues[1] - 1.0 * scale).abs() < 1e-9);
        assert!(pca.eigenvalues[2].abs() < 1e-9);
        for j in 0..3 {
            assert!((pca.component(0)[j] - a[j]).abs() < 1e-9);
            assert!((pca.component(1)[j] - b[j]).abs() < 1e-9);
            assert!((pca.mean[j] - 10.0).abs() < 1e-9);
        }
        let back = pca.reconstruct(&pca.project(&x));
        assert!((back - &x).abs().max() < 1e-9);
    }

    #[test]
    fn fixed_k_and_bad_input() {
        let x = DMatrix::from_fn(50, 4, |r, j| ((r * (j + 1)) as f64).sin());
        assert_eq!(PcaParams { components: Some(3), ..Default::default() }.fit(&x).unwrap().k, 3);
        assert!(PcaParams { components: Some(5), ..Default::default() }.fit(&x).is_err());
        assert!(PcaParams::default().fit(&DMatrix::from_element(10, 3, 1.0)).is_err());
        assert!(PcaParams { variance_fraction: 1.5, components: None }.fit(&x).is_err());
    }
}
