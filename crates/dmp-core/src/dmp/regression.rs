//! Learning the weights of the forcing term: locally weighted regression (paper eq. 11-12) or
//! global regularised least squares over all kernels at once.

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use super::basis::BasisRows;
use super::DmpError;

/// Which regression learns the weights.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RegressionKind {
    /// Eq. 11-12: each weight independently minimises its kernel-weighted error. Fast and local,
    /// but a weight ignores its neighbours, so overlapping kernels blur the fit.
    Lwr,
    /// Ridge regression of the normalised-kernel design against the target: all weights at once.
    Ls,
}

impl std::fmt::Display for RegressionKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            RegressionKind::Lwr => "lwr",
            RegressionKind::Ls => "ls",
        })
    }
}

impl std::str::FromStr for RegressionKind {
    type Err = DmpError;
    fn from_str(s: &str) -> Result<Self, DmpError> {
        match s {
            "lwr" => Ok(RegressionKind::Lwr),
            "ls" => Ok(RegressionKind::Ls),
            other => Err(DmpError::InvalidParameter(format!(
                "unknown regression '{other}': use lwr or ls"
            ))),
        }
    }
}

/// Relative ridge of least squares: `lambda = ridge * mean(diag(A^T A))`. Small enough to leave
/// a well-posed fit untouched, large enough to keep kernels that no sample excites at zero.
pub const DEFAULT_RIDGE: f64 = 1e-9;

/// Fits weights so that `target_k ~ amplitude * x_k * Sum_i phi_i(s_k) w_i` over the first
/// `target.len()` samples of `rows` (eq. 12: `eps_k = x_k * amplitude`).
pub fn fit(
    kind: RegressionKind,
    rows: &BasisRows,
    x: &[f64],
    amplitude: f64,
    target: &[f64],
    ridge: f64,
) -> Result<Vec<f64>, DmpError> {
    match kind {
        RegressionKind::Lwr => Ok(lwr(rows, x, amplitude, target)),
        RegressionKind::Ls => {
            Ok(LeastSquares::new(rows, x, target.len(), ridge)?.solve(rows, x, amplitude, target))
        }
    }
}

/// Eq. 11: `w_i = Sum psi_i eps f / Sum psi_i eps^2`, with the raw activations `psi`.
pub fn lwr(rows: &BasisRows, x: &[f64], amplitude: f64, target: &[f64]) -> Vec<f64> {
    let n = rows.kernels;
    let mut num = vec![0.0; n];
    let mut den = vec![0.0; n];
    for (k, f) in target.iter().enumerate() {
        let (lo, phi) = rows.row(k);
        let e = x[k] * amplitude;
        let scale = rows.totals[k];
        let (a, b) = (scale * e * f, scale * e * e);
        for (j, p) in phi.iter().enumerate() {
            num[lo + j] += p * a;
            den[lo + j] += p * b;
        }
    }
    num.iter()
        .zip(&den)
        .map(|(a, b)| if *b > 0.0 { a / b } else { 0.0 })
        .collect()
}

/// Ridge regression by the normal equations, factorised once per grid and kernel set: the Gram
/// matrix `Sum_k x_k^2 phi_k phi_k^T` does not depend on the dimension (the amplitude only
/// scales it), so every dimension that shares the kernels shares the factorisation.
#[derive(Debug, Clone)]
pub struct LeastSquares {
    cholesky: nalgebra::Cholesky<f64, nalgebra::Dyn>,
    samples: usize,
}

impl LeastSquares {
    /// Accumulates and factorises the Gram matrix over the first `samples` rows. The band
    /// structure (kernels far apart never share a sample) keeps the accumulation cheap.
    pub fn new(rows: &BasisRows, x: &[f64], samples: usize, ridge: f64) -> Result<Self, DmpError> {
        let n = rows.kernels;
        let mut gram = DMatrix::<f64>::zeros(n, n);
        // Each run of samples that share their band is one small dense block `B` (band x
        // samples, columns `x_k phi_k`), and `B B^T` is one small matrix product.
        let mut block: Vec<f64> = Vec::new();
        for (lo, width, run) in rows.runs(samples) {
            if width == 0 {
                continue;
            }
            block.clear();
            for k in run.clone() {
                let xk = x[k];
                block.extend(rows.row(k).1.iter().map(|p| p * xk));
            }
            let b = nalgebra::DMatrixView::from_slice(&block, width, run.len());
            let mut g = gram.view_mut((lo, lo), (width, width));
            g.gemm(1.0, &b, &b.transpose(), 1.0);
        }
        let mean_diag = (0..n).map(|i| gram[(i, i)]).sum::<f64>() / n as f64;
        let mut lambda = ridge * mean_diag.max(f64::MIN_POSITIVE);
        for _ in 0..8 {
            let mut g = gram.clone();
            for i in 0..n {
                g[(i, i)] += lambda;
            }
            if let Some(cholesky) = g.cholesky() {
                return Ok(Self { cholesky, samples });
            }
            lambda = (lambda * 1e3).max(1e-12);
        }
        Err(DmpError::Singular(format!(
            "{n} kernels could not be fitted to {samples} samples"
        )))
    }

    /// Weights for one dimension's `target` and `amplitude`.
    pub fn solve(&self, rows: &BasisRows, x: &[f64], amplitude: f64, target: &[f64]) -> Vec<f64> {
        self.solve_many(rows, x, &[amplitude], &[target])
            .pop()
            .unwrap_or_default()
    }

    /// Weights for several dimensions that share the kernels, in one pass over the samples:
    /// the right-hand sides `Sum_k x_k phi_k f_k` of all dimensions are one matrix product per
    /// run of samples, and one triangular solve serves them all.
    pub fn solve_many(
        &self,
        rows: &BasisRows,
        x: &[f64],
        amplitudes: &[f64],
        targets: &[&[f64]],
    ) -> Vec<Vec<f64>> {
        let (n, dims) = (rows.kernels, targets.len());
        let mut rhs = DMatrix::<f64>::zeros(n, dims);
        let mut weighted: Vec<f64> = Vec::new();
        for (lo, width, run) in rows.runs(self.samples) {
            if width == 0 {
                continue;
            }
            weighted.clear();
            for target in targets {
                weighted.extend(run.clone().map(|k| x[k] * target[k]));
            }
            let weighted = nalgebra::DMatrixView::from_slice(&weighted, run.len(), dims);
            let mut r = rhs.view_mut((lo, 0), (width, dims));
            r.gemm(1.0, &rows.block(width, &run), &weighted, 1.0);
        }
        self.cholesky.solve_mut(&mut rhs);
        (0..dims)
            .map(|d| {
                let a = amplitudes[d];
                let inv = if a != 0.0 { 1.0 / a } else { 0.0 };
                rhs.column(d).iter().map(|w| w * inv).collect()
            })
            .collect()
    }
}
