//! Gaussian basis functions (paper eq. 3) and their fast evaluation on sample grids.
//!
//! **Choice: kernels live on normalised time.** Each kernel is a Gaussian over normalised time
//! `s = t / tau = -ln(x) / alpha_x`, `psi_i = exp(-(s - c_i)^2 / (2 sigma_i^2))`. Because `s` is a
//! monotone function of the phase `x`, the forcing term is still a function of the phase alone and
//! the DMP stays autonomous; a Gaussian in `x` with width `alpha_x * x * sigma` is the same kernel
//! to first order. Working in `s` makes the layouts of eq. 5-9 (written over a normalised time
//! axis, `z_k` are "normalised time instants") direct, and makes kernels on a uniform time grid a
//! product recurrence: two multiplications per kernel and sample instead of one `exp`.

use std::ops::Range;

use serde::{Deserialize, Serialize};

/// Kernels are evaluated only within this many widths of their centre: beyond it a Gaussian is
/// below `exp(-18) ~ 1.5e-8` of its peak and is treated as zero. The window is part of the
/// model: learning, reconstruction and rollout all use the same truncated kernels, so it adds no
/// inconsistency, and next to the nearest kernel's activation what it drops is negligible. It
/// bounds the band of the least-squares Gram matrix, whose cost grows with its square.
pub const WINDOW_WIDTHS: f64 = 6.0;

/// Centres and widths of `N` Gaussian kernels over normalised time, centres ascending.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Kernels {
    pub centres: Vec<f64>,
    pub widths: Vec<f64>,
}

impl Kernels {
    /// Number of kernels.
    pub fn len(&self) -> usize {
        self.centres.len()
    }

    /// True when there are no kernels.
    pub fn is_empty(&self) -> bool {
        self.centres.is_empty()
    }

    /// Activation of every kernel at normalised time `s` (no window: exact).
    pub fn activations(&self, s: f64) -> Vec<f64> {
        self.centres
            .iter()
            .zip(&self.widths)
            .map(|(c, w)| gaussian(s, *c, *w))
            .collect()
    }

    /// Calls `visit(k, lo, psi)` for every sample `k` of the grid `s`, where `psi[j]` is the
    /// activation of kernel `lo + j`. Kernels outside their window are left out of the slice or
    /// reported as zero. Uses the product recurrence when the grid is uniform.
    pub fn for_each_sample(&self, s: &[f64], visit: impl FnMut(usize, usize, &[f64])) {
        if s.len() >= 3 && super::trajectory::is_uniform(s) {
            let ds = (s[s.len() - 1] - s[0]) / (s.len() - 1) as f64;
            self.for_each_uniform(s[0], ds, s.len(), visit);
        } else {
            self.for_each_exact(s, visit);
        }
    }

    /// Exact evaluation with one `exp` per active kernel and sample; any grid.
    pub fn for_each_exact(&self, s: &[f64], mut visit: impl FnMut(usize, usize, &[f64])) {
        let n = self.len();
        let mut psi = vec![0.0; n];
        for (k, &sk) in s.iter().enumerate() {
            let (lo, hi) = self.window_range(sk);
            let kernels = self.centres[lo..hi].iter().zip(&self.widths[lo..hi]);
            for (p, (c, w)) in psi[lo..hi].iter_mut().zip(kernels) {
                let d = (sk - c) / w;
                *p = if d.abs() <= WINDOW_WIDTHS {
                    (-0.5 * d * d).exp()
                } else {
                    0.0
                };
            }
            visit(k, lo, &psi[lo..hi]);
        }
    }

    /// Evaluation on the uniform grid `s_k = s0 + k * ds`, `k < samples`.
    ///
    /// For one kernel, `psi_{k+1} = psi_k * r_k` with `r_k = exp(-((s_k - c) ds + ds^2 / 2) / sigma^2)`
    /// and `r_{k+1} = r_k * exp(-ds^2 / sigma^2)`. The recurrence starts exactly (two `exp`) when
    /// the grid enters the kernel's window and is zeroed when it leaves, so it never has to grow
    /// a value from an underflowed zero and never runs into denormals.
    pub fn for_each_uniform(
        &self,
        s0: f64,
        ds: f64,
        samples: usize,
        mut visit: impl FnMut(usize, usize, &[f64]),
    ) {
        let n = self.len();
        if n == 0 || samples == 0 {
            return;
        }
        if ds <= 0.0 {
            return self.for_each_exact(&vec![s0; samples], visit);
        }
        // First and one-past-last sample index inside each kernel's window.
        let mut starts = Vec::with_capacity(n);
        let mut ends = Vec::with_capacity(n);
        for (c, w) in self.centres.iter().zip(&self.widths) {
            let first = ((c - WINDOW_WIDTHS * w - s0) / ds).ceil().max(0.0);
            let last = ((c + WINDOW_WIDTHS * w - s0) / ds).floor();
            let start = (first as usize).min(samples);
            let end = if last < 0.0 {
                0
            } else {
                ((last as usize) + 1).min(samples)
            };
            starts.push(start);
            ends.push(end.max(start));
        }
        let mut start_order: Vec<usize> = (0..n).collect();
        start_order.sort_by_key(|&i| starts[i]);
        let mut end_order: Vec<usize> = (0..n).collect();
        end_order.sort_by_key(|&i| ends[i]);

        let q: Vec<f64> = self
            .widths
            .iter()
            .map(|w| (-(ds * ds) / (w * w)).exp())
            .collect();
        let mut psi = vec![0.0; n];
        let mut ratio = vec![0.0; n];
        let (mut next_start, mut next_end) = (0, 0);
        // Active kernels lie in lo..hi; lo never decreases, hi never decreases.
        let (mut lo, mut hi) = (0usize, 0usize);
        for k in 0..samples {
            while next_end < n && ends[end_order[next_end]] <= k {
                let i = end_order[next_end];
                psi[i] = 0.0;
                ratio[i] = 0.0;
                next_end += 1;
            }
            while next_start < n && starts[start_order[next_start]] <= k {
                let i = start_order[next_start];
                if ends[i] > k {
                    let sk = s0 + k as f64 * ds;
                    let (c, w) = (self.centres[i], self.widths[i]);
                    psi[i] = gaussian(sk, c, w);
                    ratio[i] = (-((sk - c) * ds + 0.5 * ds * ds) / (w * w)).exp();
                    hi = hi.max(i + 1);
                }
                next_start += 1;
            }
            while lo < hi && ends[lo] <= k {
                lo += 1;
            }
            visit(k, lo, &psi[lo..hi]);
            for i in lo..hi {
                psi[i] *= ratio[i];
                ratio[i] *= q[i];
            }
        }
    }

    /// `Sum_i phi_i(s) w_i` at one normalised time `s`, with the window of
    /// [`Kernels::for_each_exact`] and no allocation: what an online integrator, which meets
    /// one phase per cycle rather than a grid, needs of the mixture of eq. 2.
    pub fn mix_at(&self, s: f64, weights: &[f64]) -> f64 {
        let (lo, hi) = self.window_range(s);
        let (mut num, mut den) = (0.0, 0.0);
        let kernels = self.centres[lo..hi].iter().zip(&self.widths[lo..hi]);
        for ((c, w), weight) in kernels.zip(&weights[lo..hi]) {
            let d = (s - c) / w;
            if d.abs() <= WINDOW_WIDTHS {
                let psi = (-0.5 * d * d).exp();
                num += psi * weight;
                den += psi;
            }
        }
        if den > 0.0 {
            num / den
        } else {
            0.0
        }
    }

    /// Kernels whose window may contain `s`: a contiguous index range that covers every active
    /// kernel (centres ascend; widths vary, so the range is found by scanning the widest window).
    fn window_range(&self, s: f64) -> (usize, usize) {
        let max_w = self.widths.iter().cloned().fold(0.0, f64::max) * WINDOW_WIDTHS;
        let lo = self.centres.partition_point(|c| *c < s - max_w);
        let hi = self.centres.partition_point(|c| *c <= s + max_w);
        (lo, hi)
    }
}

/// The normalised kernel activations `phi_i(s_k) = psi_i(s_k) / Sum_j psi_j(s_k)` of every sample
/// of a grid, stored as a band per sample (kernels outside their window are zero). Computed once
/// per grid and shared: by every dimension with the same kernels, and by the regression, the
/// reconstruction and the rollout.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BasisRows {
    /// First kernel of each sample's band.
    pub lo: Vec<usize>,
    /// Where each sample's band starts in `values` (one more entry than samples).
    pub offsets: Vec<usize>,
    /// Normalised activations, band after band.
    pub values: Vec<f64>,
    /// `Sum_j psi_j(s_k)`, to recover the raw activations `psi = phi * total`.
    pub totals: Vec<f64>,
    /// Number of kernels.
    pub kernels: usize,
}

impl BasisRows {
    /// Number of samples.
    pub fn samples(&self) -> usize {
        self.lo.len()
    }

    /// Sample `k`'s band: first kernel index and normalised activations.
    #[inline]
    pub fn row(&self, k: usize) -> (usize, &[f64]) {
        (
            self.lo[k],
            &self.values[self.offsets[k]..self.offsets[k + 1]],
        )
    }

    /// Runs of consecutive samples (among the first `samples`) that share their band: the same
    /// first kernel and width. Yields `(first kernel, width, sample range)`; a run's bands lie
    /// contiguously in `values`, a `width x samples` column-major block.
    pub fn runs(&self, samples: usize) -> impl Iterator<Item = (usize, usize, Range<usize>)> + '_ {
        let samples = samples.min(self.samples());
        let mut k = 0;
        std::iter::from_fn(move || {
            if k >= samples {
                return None;
            }
            let (lo, width) = (self.lo[k], self.offsets[k + 1] - self.offsets[k]);
            let start = k;
            k += 1;
            while k < samples && self.lo[k] == lo && self.offsets[k + 1] - self.offsets[k] == width
            {
                k += 1;
            }
            Some((lo, width, start..k))
        })
    }

    /// The block of a run as a `width x samples` matrix view (see [`BasisRows::runs`]).
    pub fn block(&self, width: usize, run: &Range<usize>) -> nalgebra::DMatrixView<'_, f64> {
        let values = &self.values[self.offsets[run.start]..self.offsets[run.end]];
        nalgebra::DMatrixView::from_slice(values, width, run.len())
    }

    /// `Sum_i phi_i(s_k) w_i` for every sample.
    pub fn mix(&self, weights: &[f64]) -> Vec<f64> {
        (0..self.samples())
            .map(|k| {
                let (lo, phi) = self.row(k);
                dot(phi, &weights[lo..lo + phi.len()])
            })
            .collect()
    }
}

/// Dot product with four partial sums: a single running sum is a chain of dependent additions
/// that the processor cannot overlap, and the bands are short enough for that to dominate.
#[inline]
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0; 4];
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

impl Kernels {
    /// Normalised activations on the grid `s` (see [`BasisRows`]).
    pub fn rows(&self, s: &[f64]) -> BasisRows {
        let mut rows = BasisRows {
            lo: Vec::with_capacity(s.len()),
            offsets: Vec::with_capacity(s.len() + 1),
            values: Vec::with_capacity(s.len() * 8),
            totals: Vec::with_capacity(s.len()),
            kernels: self.len(),
        };
        rows.offsets.push(0);
        self.for_each_sample(s, |_, lo, psi| {
            let total: f64 = psi.iter().sum();
            let inv = if total > 0.0 { 1.0 / total } else { 0.0 };
            rows.lo.push(lo);
            rows.values.extend(psi.iter().map(|p| p * inv));
            rows.offsets.push(rows.values.len());
            rows.totals.push(total);
        });
        rows
    }
}

/// `exp(-(s - c)^2 / (2 w^2))`.
pub fn gaussian(s: f64, c: f64, w: f64) -> f64 {
    let d = (s - c) / w;
    (-0.5 * d * d).exp()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn kernels() -> Kernels {
        let n = 25;
        Kernels {
            centres: (0..n).map(|i| i as f64 / (n - 1) as f64).collect(),
            widths: (0..n).map(|i| 0.01 + 0.02 * (i % 3) as f64).collect(),
        }
    }

    #[test]
    fn recurrence_matches_exact_evaluation() {
        let k = kernels();
        let s: Vec<f64> = (0..1001).map(|i| i as f64 / 1000.0).collect();
        let mut exact = vec![vec![0.0; k.len()]; s.len()];
        k.for_each_exact(&s, |i, lo, psi| {
            exact[i][lo..lo + psi.len()].copy_from_slice(psi)
        });
        let mut worst: f64 = 0.0;
        k.for_each_uniform(0.0, 0.001, s.len(), |i, lo, psi| {
            for (j, p) in psi.iter().enumerate() {
                worst = worst.max((p - exact[i][lo + j]).abs());
            }
            // Nothing outside the slice may be active.
            for (j, e) in exact[i].iter().enumerate() {
                if j < lo || j >= lo + psi.len() {
                    assert!(
                        *e < 1e-13,
                        "kernel {j} active at sample {i} but not visited"
                    );
                }
            }
        });
        // Inside both windows the two agree to rounding; a kernel exactly at the window edge may be
        // in one and not the other, which differs by at most exp(-18).
        assert!(worst < 2e-8, "recurrence drifts by {worst}");
    }
}
