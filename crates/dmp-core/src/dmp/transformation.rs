//! The transformation system (paper eq. 1, in the first-order form of Ijspeert et al. 2013) and
//! its integrators.
//!
//! `tau z' = alpha_y (beta_y (g - y) - z) + f`, `tau y' = z`. With `z = tau y'` this is eq. 1,
//! and eq. 10 is its solution for `f` given a demonstration.

use serde::{Deserialize, Serialize};

/// Gains of the spring-damper: `alpha_y = 25`, `beta_y = alpha_y / 4` (critically damped).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TransformationSystem {
    pub alpha_y: f64,
    pub beta_y: f64,
}

impl Default for TransformationSystem {
    fn default() -> Self {
        Self {
            alpha_y: 25.0,
            beta_y: 25.0 / 4.0,
        }
    }
}

/// How a rollout integrates the transformation system.
///
/// **Choice: semi-implicit Euler by default.** Learning computes the forcing-term target from
/// the same discrete scheme (backward-difference velocity, forward difference of it as
/// acceleration, see [`super::derivatives`]), so a rollout on the demonstration's own sample
/// times reproduces the demonstration up to the regression error alone; no integration error is
/// added. RK4 (with the phase read in closed form at every stage time) is the choice for coarse
/// time steps far from the demonstration's.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Integrator {
    #[default]
    SemiImplicitEuler,
    Rk4,
}

/// Where one dimension starts, how fast, and where it is going.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Boundary {
    pub start: f64,
    /// Units per second.
    pub start_velocity: f64,
    pub goal: f64,
}

/// The forcing of several dimensions: `f_d(k) = amplitudes[d] * profiles[d][k]`.
#[derive(Debug, Clone, Copy)]
pub struct Forcing<'a> {
    pub profiles: &'a [Vec<f64>],
    pub amplitudes: &'a [f64],
}

impl<'a> Forcing<'a> {
    /// Dimension `d`'s forcing is `amplitudes[d]` times `profiles[d]`.
    pub fn new(profiles: &'a [Vec<f64>], amplitudes: &'a [f64]) -> Self {
        Self {
            profiles,
            amplitudes,
        }
    }
}

/// Several dimensions integrated together by [`TransformationSystem::euler_many`]: where each
/// starts and goes, their forcing, and the uniform grid of `samples` samples with step `h` over
/// a duration `tau`, every `stride`-th state kept.
///
/// One value, so that the blocked integrator and its plain-loop reference
/// ([`TransformationSystem::euler_many_reference`]) are handed the same batch rather than six
/// arguments each.
#[derive(Debug, Clone, Copy)]
pub struct EulerBatch<'a> {
    /// Seconds.
    pub tau: f64,
    pub boundaries: &'a [Boundary],
    pub forcing: Forcing<'a>,
    /// Step, seconds.
    pub h: f64,
    pub samples: usize,
    /// Every `stride`-th state is kept (`0` counts as `1`).
    pub stride: usize,
}

/// Position, velocity and acceleration of one dimension along a rollout.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct States {
    pub position: Vec<f64>,
    pub velocity: Vec<f64>,
    pub acceleration: Vec<f64>,
}

impl TransformationSystem {
    /// `tau z'` for state `(y, z)` and forcing `f`.
    #[inline]
    pub fn spring(&self, goal: f64, y: f64, z: f64) -> f64 {
        self.alpha_y * (self.beta_y * (goal - y) - z)
    }

    /// One semi-implicit Euler step of normalised size `c = h / tau` with forcing `f`:
    /// `z += c (alpha_y (beta_y (g - y) - z) + f)`, then `y += c z`. The arithmetic of
    /// [`TransformationSystem::euler`], in the same order (which calls it), for integrators that
    /// advance one step at a time.
    #[inline]
    pub fn step(&self, c: f64, goal: f64, f: f64, y: &mut f64, z: &mut f64) {
        let (alpha, alpha_beta) = (self.alpha_y, self.alpha_y * self.beta_y);
        let drive = alpha_beta * goal + f;
        *z = (1.0 - c * alpha) * *z + ((-c * alpha_beta) * *y + c * drive);
        *y += c * *z;
    }

    /// Semi-implicit Euler on the time grid `times` (seconds from the start, any spacing):
    /// `z_{k+1} = z_k + h/tau (spring + f_k)`, `y_{k+1} = y_k + h/tau z_{k+1}`.
    /// `forcing[k]` is `f` at `times[k]`.
    pub fn euler(&self, tau: f64, b: Boundary, times: &[f64], forcing: &[f64]) -> States {
        let n = times.len();
        let mut out = States {
            position: Vec::with_capacity(n),
            velocity: Vec::with_capacity(n),
            acceleration: Vec::with_capacity(n),
        };
        self.euler_visit(tau, b, times, forcing, |y, v, a| {
            out.position.push(y);
            out.velocity.push(v);
            out.acceleration.push(a);
        });
        out
    }

    /// The integration of [`TransformationSystem::euler`], handing each sample's position,
    /// velocity and acceleration to `visit` instead of storing them (learning only needs error
    /// statistics of its reconstruction).
    #[inline]
    pub fn euler_visit(
        &self,
        tau: f64,
        b: Boundary,
        times: &[f64],
        forcing: &[f64],
        mut visit: impl FnMut(f64, f64, f64),
    ) {
        let n = times.len();
        let (mut y, mut z) = (b.start, tau * b.start_velocity);
        let inv_tau = 1.0 / tau;
        let inv_tau2 = inv_tau * inv_tau;
        let (alpha, alpha_beta) = (self.alpha_y, self.alpha_y * self.beta_y);
        let pull = alpha_beta * b.goal;
        // Written so that the state's dependency chain is short: the goal and forcing terms do
        // not depend on the state and are folded in beforehand.
        for k in 0..n {
            let drive = pull + forcing[k];
            let dz = drive - alpha_beta * y - alpha * z;
            visit(y, z * inv_tau, dz * inv_tau2);
            if k + 1 < n {
                let c = (times[k + 1] - times[k]) * inv_tau;
                self.step(c, b.goal, forcing[k], &mut y, &mut z);
            }
        }
    }

    /// [`TransformationSystem::euler`] for several dimensions at once (`batch`'s boundaries and
    /// forcing) on a uniform grid of `samples` samples with step `h`, keeping every `stride`-th
    /// state.
    ///
    /// Each dimension's step depends on its previous one, so one dimension alone leaves the
    /// processor waiting on that chain. The dimensions are integrated [`LANES`] at a time as
    /// fixed-size arrays, which the compiler keeps in vector registers and steps together; the
    /// sub-steps between two kept states run without the bookkeeping of keeping one. Every
    /// dimension sees exactly the arithmetic of [`TransformationSystem::euler`] with a constant
    /// step, in the same order, so the result does not depend on how dimensions are grouped.
    ///
    /// `ACCELERATION` says whether the accelerations are recorded too (else they are left
    /// empty): a caller that computes them itself, as the sum of unit responses does, records
    /// a third less.
    pub fn euler_many<const ACCELERATION: bool>(&self, batch: &EulerBatch) -> Vec<States> {
        let stride = batch.stride.max(1);
        let mut out = vec![States::default(); batch.boundaries.len()];
        let step = EulerStep::new(self, batch.tau, batch.h);
        for (block, first) in out.chunks_mut(LANES).zip((0..).step_by(LANES)) {
            let lanes = block.len();
            let profiles = &batch.forcing.profiles[first..first + lanes];
            let amplitudes = &batch.forcing.amplitudes[first..first + lanes];
            let bounds = &batch.boundaries[first..first + lanes];
            step.integrate_block::<ACCELERATION>(
                bounds,
                profiles,
                amplitudes,
                batch.samples,
                stride,
                block,
            );
        }
        out
    }

    /// [`TransformationSystem::euler_many`] written as the plain loop over steps and
    /// dimensions: the reference the blocked one is tested against and benchmarked with.
    pub fn euler_many_reference(&self, batch: &EulerBatch) -> Vec<States> {
        let (tau, boundaries, forcing) = (batch.tau, batch.boundaries, &batch.forcing);
        let stride = batch.stride.max(1);
        let step = EulerStep::new(self, tau, batch.h);
        let mut y: Vec<f64> = boundaries.iter().map(|b| b.start).collect();
        let mut z: Vec<f64> = boundaries.iter().map(|b| tau * b.start_velocity).collect();
        let mut out = vec![States::default(); boundaries.len()];
        for k in 0..batch.samples {
            for (d, b) in boundaries.iter().enumerate() {
                let drive =
                    step.alpha_beta * b.goal + forcing.amplitudes[d] * forcing.profiles[d][k];
                if k % stride == 0 {
                    let dz = drive - step.alpha_beta * y[d] - step.alpha * z[d];
                    out[d].position.push(y[d]);
                    out[d].velocity.push(z[d] * step.inv_tau);
                    out[d].acceleration.push(dz * step.inv_tau2);
                }
                z[d] = step.keep * z[d] + (step.from_y * y[d] + step.c * drive);
                y[d] += step.c * z[d];
            }
        }
        out
    }

    /// Classic RK4 on a uniform grid of `n` samples with step `h`. `forcing_half[j]` is `f` at
    /// time `j * h / 2` (so `2 n - 1` values): each stage reads the forcing term, and so the
    /// phase, at its own time.
    pub fn rk4(&self, tau: f64, b: Boundary, h: f64, n: usize, forcing_half: &[f64]) -> States {
        let goal = b.goal;
        let mut out = States::default();
        let (mut y, mut z) = (b.start, tau * b.start_velocity);
        let inv_tau = 1.0 / tau;
        let deriv = |y: f64, z: f64, f: f64| (z * inv_tau, (self.spring(goal, y, z) + f) * inv_tau);
        for k in 0..n {
            let f0 = forcing_half[2 * k];
            out.position.push(y);
            out.velocity.push(z * inv_tau);
            out.acceleration
                .push((self.spring(goal, y, z) + f0) * inv_tau * inv_tau);
            if k + 1 < n {
                let (fm, f1) = (forcing_half[2 * k + 1], forcing_half[2 * k + 2]);
                let (k1y, k1z) = deriv(y, z, f0);
                let (k2y, k2z) = deriv(y + 0.5 * h * k1y, z + 0.5 * h * k1z, fm);
                let (k3y, k3z) = deriv(y + 0.5 * h * k2y, z + 0.5 * h * k2z, fm);
                let (k4y, k4z) = deriv(y + h * k3y, z + h * k3z, f1);
                y += h / 6.0 * (k1y + 2.0 * k2y + 2.0 * k3y + k4y);
                z += h / 6.0 * (k1z + 2.0 * k2z + 2.0 * k3z + k4z);
            }
        }
        out
    }
}

/// Dimensions [`TransformationSystem::euler_many`] integrates together.
pub const LANES: usize = 8;

/// The constants of one semi-implicit Euler step of fixed size `h`.
struct EulerStep {
    tau: f64,
    alpha: f64,
    alpha_beta: f64,
    inv_tau: f64,
    inv_tau2: f64,
    /// `h / tau`.
    c: f64,
    /// `1 - c alpha_y`: what is left of `z` after one step's damping.
    keep: f64,
    /// `-c alpha_y beta_y`: the spring's pull per unit of `y`.
    from_y: f64,
}

impl EulerStep {
    fn new(system: &TransformationSystem, tau: f64, h: f64) -> Self {
        let inv_tau = 1.0 / tau;
        let (alpha, alpha_beta) = (system.alpha_y, system.alpha_y * system.beta_y);
        let c = h * inv_tau;
        Self {
            tau,
            alpha,
            alpha_beta,
            inv_tau,
            inv_tau2: inv_tau * inv_tau,
            c,
            keep: 1.0 - c * alpha,
            from_y: -c * alpha_beta,
        }
    }

    /// Up to [`LANES`] dimensions (`bounds`, their forcing profiles and amplitudes) into `out`,
    /// with the accelerations if `ACCELERATION`. Unused lanes start at rest with no pull and no
    /// forcing, and stay there.
    // The lane loops index several fixed-size arrays in step, which is what lets them be
    // vectorised; iterator chains over five arrays would say the same less plainly.
    #[allow(clippy::needless_range_loop)]
    fn integrate_block<const ACCELERATION: bool>(
        &self,
        bounds: &[Boundary],
        profiles: &[Vec<f64>],
        amplitudes: &[f64],
        samples: usize,
        stride: usize,
        out: &mut [States],
    ) {
        let lanes = bounds.len();
        debug_assert!(lanes <= LANES && profiles.len() == lanes && amplitudes.len() == lanes);
        let (mut y, mut z) = ([0.0; LANES], [0.0; LANES]);
        let (mut pull, mut amplitude) = ([0.0; LANES], [0.0; LANES]);
        for (l, b) in bounds.iter().enumerate() {
            y[l] = b.start;
            z[l] = self.tau * b.start_velocity;
            pull[l] = self.alpha_beta * b.goal;
            amplitude[l] = amplitudes[l];
        }
        // An unused lane reads the first profile, times a zero amplitude.
        let profile: [&[f64]; LANES] =
            std::array::from_fn(|l| &profiles[if l < lanes { l } else { 0 }][..samples]);
        let (c, keep, from_y) = (self.c, self.keep, self.from_y);
        // Kept states, a row of lanes per kept sample: one store of all lanes at a time, spread
        // into the dimensions' columns at the end.
        let kept = samples.div_ceil(stride);
        let (mut ys, mut vs, mut accs) = (
            Vec::with_capacity(kept),
            Vec::with_capacity(kept),
            Vec::with_capacity(if ACCELERATION { kept } else { 0 }),
        );
        let mut k = 0;
        while k < samples {
            let mut v = [0.0; LANES];
            for l in 0..LANES {
                v[l] = z[l] * self.inv_tau;
            }
            if ACCELERATION {
                let mut dz = [0.0; LANES];
                for l in 0..LANES {
                    let drive = pull[l] + amplitude[l] * profile[l][k];
                    dz[l] = (drive - self.alpha_beta * y[l] - self.alpha * z[l]) * self.inv_tau2;
                }
                accs.push(dz);
            }
            ys.push(y);
            vs.push(v);
            let end = (k + stride).min(samples);
            for i in k..end {
                let f: [f64; LANES] = std::array::from_fn(|l| profile[l][i]);
                for l in 0..LANES {
                    let drive = pull[l] + amplitude[l] * f[l];
                    z[l] = keep * z[l] + (from_y * y[l] + c * drive);
                    y[l] += c * z[l];
                }
            }
            k = end;
        }
        for (l, o) in out.iter_mut().enumerate() {
            o.position = ys.iter().map(|r| r[l]).collect();
            o.velocity = vs.iter().map(|r| r[l]).collect();
            o.acceleration = accs.iter().map(|r: &[f64; LANES]| r[l]).collect();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `dims` dimensions with different starts, goals, velocities and forcing.
    fn case(dims: usize, samples: usize) -> (Vec<Boundary>, Vec<Vec<f64>>, Vec<f64>) {
        let bounds = (0..dims)
            .map(|d| Boundary {
                start: 0.1 * d as f64 - 0.3,
                start_velocity: 0.05 * (d % 3) as f64,
                goal: 1.0 - 0.2 * d as f64,
            })
            .collect();
        let profiles = (0..dims)
            .map(|d| {
                (0..samples)
                    .map(|k| (0.01 * k as f64 * (d + 1) as f64).sin() * 40.0)
                    .collect()
            })
            .collect();
        let amplitudes = (0..dims).map(|d| 0.5 + 0.25 * d as f64).collect();
        (bounds, profiles, amplitudes)
    }

    #[test]
    fn blocked_integration_with_or_without_accelerations_equals_the_plain_loop_bit_for_bit() {
        let system = TransformationSystem::default();
        // Fewer, exactly as many and more dimensions than a block; strides that divide the
        // samples and that do not.
        for dims in [1, 7, LANES, LANES + 1, 2 * LANES + 3] {
            for (samples, stride) in [(1001, 1), (1001, 7), (1000, 7), (5, 9), (1, 1)] {
                let (bounds, profiles, amplitudes) = case(dims, samples);
                let batch = EulerBatch {
                    tau: 2.0,
                    boundaries: &bounds,
                    forcing: Forcing::new(&profiles, &amplitudes),
                    h: 2.0 / (samples.max(2) - 1) as f64,
                    samples,
                    stride,
                };
                let blocked = system.euler_many::<true>(&batch);
                let plain = system.euler_many_reference(&batch);
                assert_eq!(blocked.len(), dims);
                assert_eq!(blocked[0].position.len(), samples.div_ceil(stride));
                assert_eq!(
                    blocked, plain,
                    "{dims} dimensions, {samples} samples / {stride}"
                );
                let lean = system.euler_many::<false>(&batch);
                for (lean, full) in lean.iter().zip(&blocked) {
                    assert_eq!(
                        (&lean.position, &lean.velocity),
                        (&full.position, &full.velocity)
                    );
                    assert!(lean.acceleration.is_empty());
                }
            }
        }
    }

    #[test]
    fn many_dimensions_at_once_follow_the_single_dimension_integration() {
        let system = TransformationSystem::default();
        let (samples, tau) = (501, 1.5);
        let (bounds, profiles, amplitudes) = case(7, samples);
        let h = tau / (samples - 1) as f64;
        let many = system.euler_many::<true>(&EulerBatch {
            tau,
            boundaries: &bounds,
            forcing: Forcing::new(&profiles, &amplitudes),
            h,
            samples,
            stride: 1,
        });
        let times: Vec<f64> = (0..samples).map(|k| k as f64 * h).collect();
        for d in 0..7 {
            let f: Vec<f64> = profiles[d].iter().map(|p| p * amplitudes[d]).collect();
            let one = system.euler(tau, bounds[d], &times, &f);
            for (a, b) in many[d].position.iter().zip(&one.position) {
                assert!((a - b).abs() < 1e-9, "dimension {d}: {a} against {b}");
            }
        }
    }
}
