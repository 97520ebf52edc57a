//! Where the kernels go: the `equal` baseline and the `optimized` layout of paper eq. 5-9.
//!
//! Every layout produces centres and widths over normalised time `s` in [0, 1] (see
//! [`super::basis`]). Widths follow one rule for every layout so that a comparison between
//! layouts compares placement, not width: `sigma_i = gamma * V(u_i) / N + delta` (eq. 7), with
//! `V = 1` for equal spacing.

use serde::{Deserialize, Serialize};

use super::basis::Kernels;
use super::phase::PhaseSystem;
use super::regression::RegressionKind;
use super::DmpError;

/// Which kernel layout to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LayoutKind {
    /// Centres equally spaced in normalised time, `c_i = i / (N - 1)`: what current DMP libraries
    /// do, and the best layout measured on the LASA shapes with global least squares.
    Equal,
    /// Centres equally spaced in the phase `x` over [x(1), 1]: the literal baseline of Ijspeert et
    /// al. 2013 as the paper describes it. Kept for comparison; it crowds the kernels at the start.
    EqualPhase,
    /// Centres concentrated around the demonstration's critical points (eq. 5-9).
    Optimized,
}

impl std::fmt::Display for LayoutKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            LayoutKind::Equal => "equal",
            LayoutKind::EqualPhase => "equal-phase",
            LayoutKind::Optimized => "optimized",
        })
    }
}

impl std::str::FromStr for LayoutKind {
    type Err = DmpError;
    fn from_str(s: &str) -> Result<Self, DmpError> {
        match s {
            "equal" => Ok(LayoutKind::Equal),
            "equal-phase" => Ok(LayoutKind::EqualPhase),
            "optimized" | "optimised" => Ok(LayoutKind::Optimized),
            other => Err(DmpError::InvalidParameter(format!(
                "unknown layout '{other}': use equal, equal-phase or optimized"
            ))),
        }
    }
}

/// The constants of eq. 5-9, plus the guard that keeps eq. 5 monotone.
///
/// **Eq. 6 as implemented:** `V(z) = max(v_min, 1 - alpha_z * sum_k exp(-beta_z (z - z_k)^2))`.
/// The printed equation has lost the square of `(z - z_k)`: without it the term grows without
/// bound for `z < z_k` and is not a bump around the critical point at all. Without the `v_min`
/// clamp, `alpha_z * P > 1` makes `V` negative and the centres of eq. 5 run backwards.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LayoutParams {
    /// Depth of the density bump at each critical point (eq. 6).
    pub alpha_z: f64,
    /// Sharpness of the bump, in 1 / (normalised time)^2 (eq. 6).
    pub beta_z: f64,
    /// Width scale (eq. 7): `sigma = gamma_z * V / N + delta_z`.
    pub gamma_z: f64,
    /// Width floor (eq. 7).
    pub delta_z: f64,
    /// Lower clamp of `V` (see above).
    pub v_min: f64,
}

impl Default for LayoutParams {
    /// The defaults for locally weighted regression; see [`LayoutParams::default_for`].
    fn default() -> Self {
        Self::default_for(RegressionKind::Lwr)
    }
}

impl LayoutParams {
    /// Defaults tuned by `dmp-planner tune` (see the README) on the first two demonstrations of
    /// each LASA shape, by the geometric mean of the kernel count that reaches NDE < 5 %, and
    /// checked on the other five. The two regressions want different widths: LWR fits each weight
    /// alone and needs narrow, barely overlapping kernels; least squares fits them together and
    /// gains from overlap.
    pub fn default_for(regression: RegressionKind) -> Self {
        match regression {
            RegressionKind::Lwr => Self {
                alpha_z: 0.1,
                beta_z: 1000.0,
                gamma_z: 0.3,
                delta_z: 0.001,
                v_min: 0.05,
            },
            RegressionKind::Ls => Self {
                alpha_z: 0.1,
                beta_z: 1000.0,
                gamma_z: 0.8,
                delta_z: 0.001,
                v_min: 0.05,
            },
        }
    }
}

/// Samples used to integrate eq. 5 numerically (trapezoid rule).
const DENSITY_GRID: usize = 4001;

/// Builds `n` kernels of layout `kind`; `critical` are the critical points' normalised times
/// (used by the optimized layout only).
pub fn kernels(
    kind: LayoutKind,
    n: usize,
    critical: &[f64],
    params: &LayoutParams,
    phase: &PhaseSystem,
) -> Result<Kernels, DmpError> {
    if n < 2 {
        return Err(DmpError::InvalidParameter(format!(
            "at least 2 kernels are needed, got {n}"
        )));
    }
    let u: Vec<f64> = (0..n).map(|i| i as f64 / (n - 1) as f64).collect();
    let nf = n as f64;
    match kind {
        LayoutKind::Equal => Ok(Kernels {
            centres: u,
            widths: vec![params.gamma_z / nf + params.delta_z; n],
        }),
        LayoutKind::EqualPhase => {
            // Equal spacing in x between x(1) and 1, mapped to s; a width in x maps to s through
            // ds = dx / (alpha_x x).
            let x_end = phase.phase(1.0);
            let dx = (1.0 - x_end) / (nf - 1.0);
            let mut centres = Vec::with_capacity(n);
            let mut widths = Vec::with_capacity(n);
            for i in (0..n).rev() {
                let x = x_end + i as f64 * dx;
                centres.push(phase.normalised_time(x));
                widths.push(params.gamma_z * dx / (phase.alpha_x * x) + params.delta_z);
            }
            Ok(Kernels { centres, widths })
        }
        LayoutKind::Optimized => {
            let density = |z: f64| density(z, critical, params);
            // Cumulative integral of V on a fine grid (eq. 5), normalised to end at 1.
            let h = 1.0 / (DENSITY_GRID - 1) as f64;
            let mut cumulative = vec![0.0; DENSITY_GRID];
            let mut previous = density(0.0);
            for j in 1..DENSITY_GRID {
                let v = density(j as f64 * h);
                cumulative[j] = cumulative[j - 1] + 0.5 * (previous + v) * h;
                previous = v;
            }
            let total = cumulative[DENSITY_GRID - 1];
            let centres = u
                .iter()
                .map(|&ui| {
                    let pos = ui * (DENSITY_GRID - 1) as f64;
                    let j = (pos.floor() as usize).min(DENSITY_GRID - 2);
                    let frac = pos - j as f64;
                    (cumulative[j] + frac * (cumulative[j + 1] - cumulative[j])) / total
                })
                .collect();
            let widths = u
                .iter()
                .map(|&ui| params.gamma_z * density(ui) / nf + params.delta_z)
                .collect();
            Ok(Kernels { centres, widths })
        }
    }
}

/// Eq. 6 with the square restored and the `v_min` clamp.
pub fn density(z: f64, critical: &[f64], params: &LayoutParams) -> f64 {
    let bumps: f64 = critical
        .iter()
        .map(|zk| (-params.beta_z * (z - zk) * (z - zk)).exp())
        .sum();
    (1.0 - params.alpha_z * bumps).max(params.v_min)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn optimized_without_critical_points_is_equal_spacing() {
        let p = LayoutParams::default();
        let eq = kernels(LayoutKind::Equal, 12, &[], &p, &PhaseSystem::default()).unwrap();
        let op = kernels(LayoutKind::Optimized, 12, &[], &p, &PhaseSystem::default()).unwrap();
        for (a, b) in eq.centres.iter().zip(&op.centres) {
            assert!((a - b).abs() < 1e-9);
        }
        assert_eq!(eq.widths, op.widths);
    }

    #[test]
    fn optimized_concentrates_kernels_at_critical_points() {
        let p = LayoutParams {
            alpha_z: 0.8,
            beta_z: 200.0,
            ..Default::default()
        };
        let k = kernels(
            LayoutKind::Optimized,
            40,
            &[0.3],
            &p,
            &PhaseSystem::default(),
        )
        .unwrap();
        // Centres ascend, start at 0 and end at 1.
        assert!(k.centres.windows(2).all(|w| w[1] > w[0]));
        assert!(k.centres[0].abs() < 1e-12 && (k.centres[39] - 1.0).abs() < 1e-12);
        let near = k.centres.iter().filter(|c| (*c - 0.3).abs() < 0.05).count();
        let far = k.centres.iter().filter(|c| (*c - 0.8).abs() < 0.05).count();
        assert!(near >= 2 * far, "near {near}, far {far}");
        // Widths shrink where kernels crowd (eq. 7).
        let w_at = |s: f64| {
            let i = k
                .centres
                .iter()
                .enumerate()
                .min_by(|a, b| (a.1 - s).abs().total_cmp(&(b.1 - s).abs()))
                .unwrap()
                .0;
            k.widths[i]
        };
        assert!(w_at(0.3) < w_at(0.8));
    }

    #[test]
    fn density_uses_the_squared_distance() {
        let p = LayoutParams {
            alpha_z: 0.5,
            beta_z: 100.0,
            ..Default::default()
        };
        // Symmetric around the critical point, and back to 1 far from it.
        let a = density(0.4, &[0.5], &p);
        let b = density(0.6, &[0.5], &p);
        assert!((a - b).abs() < 1e-12);
        assert!((density(0.5, &[0.5], &p) - 0.5).abs() < 1e-12);
        assert!((density(0.0, &[0.5], &p) - 1.0).abs() < 1e-9);
        // The clamp keeps V positive however many points crowd together.
        assert!(density(0.5, &[0.5; 10], &p) >= p.v_min);
    }

    #[test]
    fn equal_phase_crowds_the_start() {
        let k = kernels(
            LayoutKind::EqualPhase,
            10,
            &[],
            &LayoutParams::default(),
            &PhaseSystem::default(),
        )
        .unwrap();
        assert!(k.centres[0].abs() < 1e-12 && (k.centres[9] - 1.0).abs() < 1e-9);
        assert!(k.centres[1] - k.centres[0] < k.centres[9] - k.centres[8]);
    }
}
