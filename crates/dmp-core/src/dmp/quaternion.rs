//! Orientation as a unit quaternion, after Ude et al. 2014: the output stays on the unit sphere
//! by construction, unlike four separately fitted components (what the paper does).
//!
//! `tau eta' = alpha_y (beta_y 2 log(g * q^-1) - eta) + f(x)`, `tau q' = 1/2 eta * q`, where `eta`
//! is `tau` times the angular velocity and `2 log(.)` is the rotation vector (axis times angle).
//! Semi-implicit Euler steps the orientation with the exponential map,
//! `q_{k+1} = exp(h / tau * eta_{k+1}) * q_k`, so every sample is a unit quaternion.
//!
//! **Choices.** The three axes of `f` are learned as three forcing terms with the same layout and
//! kernel count (the count searched on the angular error). `f` is not scaled by the goal:
//! per-axis scaling of a rotation has no meaning once axes mix, so the demonstrated shape keeps
//! its amplitude and the attractor carries it to a new start and goal. The angular NDE divides
//! by the start-to-goal angle, or by the largest angle from the start where that angle is below
//! [`NEAR_GOAL_FRACTION`] of it (the same rule as every other dimension).

use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use std::sync::{Arc, Mutex};

use super::amplitude::NEAR_GOAL_FRACTION;
use super::critical_points::critical_points;
use super::forcing::{phases, ForcingTerm};
use super::layout::{kernels, LayoutKind};
use super::learn::{max_kernels_for, KernelCount, LearnOptions, MIN_KERNELS};
use super::memo::remembered;
use super::metrics::{Nde, Normaliser};
use super::primitive::TimeGrid;
use super::regression;
use super::search::{search, SearchOptions};
use super::DmpError;

/// A learned orientation primitive.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct QuaternionPrimitive {
    pub start: UnitQuaternion<f64>,
    pub goal: UnitQuaternion<f64>,
    /// Demonstrated initial angular velocity, rad/s, base frame.
    pub start_angular_velocity: Vector3<f64>,
    pub layout: LayoutKind,
    /// Forcing terms of the x, y and z axes of `eta'`.
    pub axes: Vec<ForcingTerm>,
}

/// An orientation rollout of a [`QuaternionPrimitive`] on a uniform grid: the options it was
/// learned with (its gains and phase), the demonstration's duration (which scales the start's
/// angular velocity to the grid's), a new start and goal (the learned ones where `None`), the
/// grid, and the Euler steps per output step (see [`super::Primitive::euler_substeps`]).
///
/// One value, because it is both what [`QuaternionPrimitive::rollout_in`] is asked and what an
/// [`OrientationMemo`] remembers a rollout by.
#[derive(Debug, Clone, Copy)]
pub struct OrientationSpec {
    pub opts: LearnOptions,
    /// Seconds.
    pub demo_duration: f64,
    pub start: Option<UnitQuaternion<f64>>,
    pub goal: Option<UnitQuaternion<f64>>,
    pub grid: TimeGrid,
    pub substeps: usize,
}

/// What [`QuaternionPrimitive::rollout_in`] was last asked for, compared as the rollout's
/// numbers depend on it: start and goal component by component (`q` and `-q` are one rotation,
/// and equal as unit quaternions, but not one rollout's numbers).
#[derive(Debug, Clone, Copy)]
struct RolloutKey(OrientationSpec);

impl PartialEq for RolloutKey {
    fn eq(&self, other: &Self) -> bool {
        // Destructured, so that a field added to the spec cannot be left out of the comparison.
        let OrientationSpec {
            opts,
            demo_duration,
            start,
            goal,
            grid,
            substeps,
        } = self.0;
        let other = &other.0;
        let coords = |q: Option<UnitQuaternion<f64>>| q.map(|q| q.coords);
        opts == other.opts
            && demo_duration == other.demo_duration
            && coords(start) == coords(other.start)
            && coords(goal) == coords(other.goal)
            && grid == other.grid
            && substeps == other.substeps
    }
}

/// The last orientation rollouts (up to [`REMEMBERED_GRIDS`](super::primitive::REMEMBERED_GRIDS))
/// and what each was asked for.
/// Where the orientation is moved by offsets (the offset and the similarity generalisations,
/// [`super::GoalScaling`]) the rollout runs between the demonstrated start and goal, so it
/// depends only on the time grid: a planner asking again at a duration it planned at before,
/// or slowing some subtasks of a plan and not the others, integrates it once (the
/// semi-implicit Euler steps at the demonstration's rate, the costly part of a Cartesian
/// rollout). A cache kept beside the primitive, like the position's
/// [`RolloutMemo`](super::memo::RolloutMemo), not part of it.
#[derive(Debug, Default)]
pub struct OrientationMemo(Mutex<Vec<Arc<(RolloutKey, OrientationStates)>>>);

/// A rolled-out orientation.
#[derive(Debug, Clone, PartialEq)]
pub struct OrientationStates {
    pub orientation: Vec<UnitQuaternion<f64>>,
    pub angular_velocity: Vec<Vector3<f64>>,
    pub angular_acceleration: Vec<Vector3<f64>>,
}

/// `eta += c d_eta`, then `q = exp(c eta) q`: the semi-implicit Euler step on the unit sphere.
#[inline]
fn step_with(d_eta: Vector3<f64>, c: f64, q: &mut UnitQuaternion<f64>, eta: &mut Vector3<f64>) {
    *eta += d_eta * c;
    *q = UnitQuaternion::from_scaled_axis(*eta * c) * *q;
}

/// The rotation vector taking `from` to `to` (base frame), shortest way round.
pub fn rotation_between(from: &UnitQuaternion<f64>, to: &UnitQuaternion<f64>) -> Vector3<f64> {
    let mut d = to * from.inverse();
    if d.w < 0.0 {
        d = UnitQuaternion::new_unchecked(-d.into_inner());
    }
    d.scaled_axis()
}

/// Flips signs so that consecutive quaternions lie in the same hemisphere (q and -q are the same
/// rotation; a recorder may switch between them).
pub fn make_continuous(q: &mut [UnitQuaternion<f64>]) {
    for k in 1..q.len() {
        if q[k].coords.dot(&q[k - 1].coords) < 0.0 {
            q[k] = UnitQuaternion::new_unchecked(-q[k].into_inner());
        }
    }
}

impl QuaternionPrimitive {
    /// Number of learned weights.
    pub fn parameter_count(&self) -> usize {
        self.axes.iter().map(|a| a.parameter_count()).sum()
    }

    /// Forcing vectors at normalised times `s` with phase `x`.
    fn forcing(&self, s: &[f64], x: &[f64]) -> Vec<Vector3<f64>> {
        let cols: Vec<Vec<f64>> = self.axes.iter().map(|a| a.values(s, x, 1.0)).collect();
        (0..s.len())
            .map(|k| Vector3::new(cols[0][k], cols[1][k], cols[2][k]))
            .collect()
    }

    /// Semi-implicit Euler on `times` (seconds, any spacing) for duration `tau`.
    pub fn integrate(
        &self,
        opts: &LearnOptions,
        tau: f64,
        start: UnitQuaternion<f64>,
        goal: UnitQuaternion<f64>,
        start_angular_velocity: Vector3<f64>,
        times: &[f64],
    ) -> OrientationStates {
        let n = times.len();
        let t0 = times[0];
        let s: Vec<f64> = times.iter().map(|t| (t - t0) / tau).collect();
        let x = phases(&s, &opts.phase);
        let f = self.forcing(&s, &x);
        let (a, b) = (opts.system.alpha_y, opts.system.beta_y);
        let mut q = start;
        let mut eta = start_angular_velocity * tau;
        let mut out = OrientationStates {
            orientation: Vec::with_capacity(n),
            angular_velocity: Vec::with_capacity(n),
            angular_acceleration: Vec::with_capacity(n),
        };
        for k in 0..n {
            let d_eta = a * (b * rotation_between(&q, &goal) - eta) + f[k];
            out.orientation.push(q);
            out.angular_velocity.push(eta / tau);
            out.angular_acceleration.push(d_eta / (tau * tau));
            if k + 1 < n {
                let h = times[k + 1] - times[k];
                step_with(d_eta, h / tau, &mut q, &mut eta);
            }
        }
        out
    }

    /// One semi-implicit Euler step of normalised size `c = h / tau` with forcing `f` towards
    /// `goal`: the step of [`QuaternionPrimitive::integrate`] (which it shares), for
    /// integrators that advance one step at a time.
    pub fn step(
        system: &super::TransformationSystem,
        c: f64,
        goal: &UnitQuaternion<f64>,
        f: &Vector3<f64>,
        q: &mut UnitQuaternion<f64>,
        eta: &mut Vector3<f64>,
    ) {
        let (a, b) = (system.alpha_y, system.beta_y);
        let d_eta = a * (b * rotation_between(q, goal) - *eta) + f;
        step_with(d_eta, c, q, eta);
    }

    /// Rollout on a uniform grid for a new start, goal and duration, as `spec` says; from `memo`
    /// when a recent rollout asked the same (a fresh `OrientationMemo::default()` for a rollout
    /// alone).
    pub fn rollout_in(&self, spec: &OrientationSpec, memo: &OrientationMemo) -> OrientationStates {
        let key = RolloutKey(*spec);
        remembered(&memo.0, |m| m.0 == key, || (key, self.integrate_on(spec)))
            .1
            .clone()
    }

    /// [`QuaternionPrimitive::rollout_in`] without the memo.
    fn integrate_on(&self, spec: &OrientationSpec) -> OrientationStates {
        let grid = &spec.grid;
        let omega0 = self.start_angular_velocity * spec.demo_duration / grid.duration;
        let m = spec.substeps.max(1);
        let fine = TimeGrid {
            duration: grid.duration,
            steps: grid.steps * m,
        };
        let states = self.integrate(
            &spec.opts,
            grid.duration,
            spec.start.unwrap_or(self.start),
            spec.goal.unwrap_or(self.goal),
            omega0,
            &fine.times(),
        );
        OrientationStates {
            orientation: states.orientation.into_iter().step_by(m).collect(),
            angular_velocity: states.angular_velocity.into_iter().step_by(m).collect(),
            angular_acceleration: states.angular_acceleration.into_iter().step_by(m).collect(),
        }
    }
}

/// The outcome of learning an orientation.
#[derive(Debug, Clone, PartialEq)]
pub struct LearnedOrientation {
    pub primitive: QuaternionPrimitive,
    pub nde: Nde,
    /// Angular motion style index, rad/s^2.
    pub msi: f64,
    pub kernels: usize,
    pub fits: usize,
    pub met_threshold: bool,
}

/// Learns an orientation primitive from unit quaternions sampled at `times`.
pub fn learn_orientation(
    times: &[f64],
    orientations: &[UnitQuaternion<f64>],
    opts: &LearnOptions,
) -> Result<LearnedOrientation, DmpError> {
    let n = times.len();
    if orientations.len() != n {
        return Err(DmpError::Inconsistent(format!(
            "{} orientations for {n} sample times",
            orientations.len()
        )));
    }
    if n < super::trajectory::MIN_SAMPLES {
        return Err(DmpError::TooFewSamples {
            got: n,
            needed: super::trajectory::MIN_SAMPLES,
        });
    }
    let mut q = orientations.to_vec();
    make_continuous(&mut q);
    let tau = times[n - 1] - times[0];
    let s: Vec<f64> = times.iter().map(|t| (t - times[0]) / tau).collect();
    let x = phases(&s, &opts.phase);
    let (a, b) = (opts.system.alpha_y, opts.system.beta_y);
    let (start, goal) = (q[0], q[n - 1]);

    // Angular velocity by the backward difference, acceleration by its forward difference: the
    // pair that semi-implicit Euler with the exponential map reproduces exactly.
    let mut omega = vec![Vector3::zeros(); n];
    for k in 1..n {
        omega[k] = rotation_between(&q[k - 1], &q[k]) / (times[k] - times[k - 1]);
    }
    omega[0] = omega[1];
    let mut alpha = vec![Vector3::zeros(); n];
    for k in 0..n - 1 {
        alpha[k] = (omega[k + 1] - omega[k]) / (times[k + 1] - times[k]);
    }
    alpha[n - 1] = alpha[n - 2];
    let target: Vec<Vector3<f64>> = (0..n)
        .map(|k| {
            let eta = omega[k] * tau;
            alpha[k] * (tau * tau) - a * (b * rotation_between(&q[k], &goal) - eta)
        })
        .collect();
    // Critical points of each axis of the rotation away from the start.
    let rot: Vec<Vector3<f64>> = q.iter().map(|qk| rotation_between(&start, qk)).collect();
    let critical: Vec<Vec<f64>> = (0..3)
        .map(|axis| {
            let y: Vec<f64> = rot.iter().map(|r| r[axis]).collect();
            critical_points(&s, &y, &opts.critical_points)
                .iter()
                .map(|p| p.s)
                .collect()
        })
        .collect();
    let angles: Vec<f64> = rot.iter().map(|r| r.norm()).collect();
    let goal_angle = angles[n - 1];
    let max_angle = angles.iter().cloned().fold(0.0, f64::max);
    let (normaliser, scale) = if goal_angle >= NEAR_GOAL_FRACTION * max_angle && goal_angle > 0.0 {
        (Normaliser::GoalOffset, goal_angle)
    } else {
        (Normaliser::RangeOfMotion, max_angle.max(f64::MIN_POSITIVE))
    };

    let m = n - 1;
    let fit = |count: usize| -> Result<(QuaternionPrimitive, Nde, f64), DmpError> {
        let mut axes = Vec::with_capacity(3);
        for (axis, crit) in critical.iter().enumerate() {
            let k = kernels(opts.layout, count, crit, &opts.layout_params(), &opts.phase)?;
            let t: Vec<f64> = target.iter().map(|v| v[axis]).collect();
            let rows = k.rows(&s);
            let w = regression::fit(opts.regression, &rows, &x, 1.0, &t[..m], opts.ridge)?;
            axes.push(ForcingTerm {
                kernels: k,
                weights: w,
            });
        }
        let prim = QuaternionPrimitive {
            start,
            goal,
            start_angular_velocity: omega[0],
            layout: opts.layout,
            axes,
        };
        let states = prim.integrate(opts, tau, start, goal, omega[0], times);
        let errors: Vec<f64> = q
            .iter()
            .zip(&states.orientation)
            .map(|(d, r)| d.angle_to(r))
            .collect();
        let max = errors.iter().cloned().fold(0.0, f64::max);
        let rms = (errors.iter().map(|e| e * e).sum::<f64>() / n as f64).sqrt();
        let msi = (alpha[..m]
            .iter()
            .zip(&states.angular_acceleration[..m])
            .map(|(d, r)| (d - r).norm_squared())
            .sum::<f64>()
            / m as f64)
            .sqrt();
        Ok((
            prim,
            Nde {
                max: max / scale,
                rms: rms / scale,
                normaliser,
                scale,
            },
            msi,
        ))
    };
    let (count, fits, met, (primitive, nde, msi)) = match opts.kernels {
        KernelCount::Fixed(count) => (count, 1, true, fit(count)?),
        KernelCount::Search {
            max_nde,
            max_kernels,
        } => {
            let search_opts = SearchOptions {
                min_kernels: MIN_KERNELS,
                max_kernels: max_kernels.min(max_kernels_for(n)).max(MIN_KERNELS),
                threshold: max_nde,
                neighbourhood: 4,
            };
            let mut failure = None;
            let outcome = search(&search_opts, |c| match fit(c) {
                Ok(r) => (r.1.get(opts.criterion), Some(r)),
                Err(e) => {
                    failure = Some(e);
                    (f64::INFINITY, None)
                }
            });
            match outcome.value {
                Some(r) => (outcome.kernels, outcome.fits, outcome.passed, r),
                None => {
                    return Err(failure.unwrap_or_else(|| {
                        DmpError::Singular("no kernel count could be fitted".into())
                    }))
                }
            }
        }
    };
    Ok(LearnedOrientation {
        primitive,
        nde,
        msi,
        kernels: count,
        fits,
        met_threshold: met,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_remembered_rollout_is_the_one_integrated_and_another_grid_is_not_served_it() {
        let opts = LearnOptions::default();
        let times: Vec<f64> = (0..=500).map(|k| k as f64 * 0.002).collect();
        let orientations: Vec<UnitQuaternion<f64>> = times
            .iter()
            .map(|&t| UnitQuaternion::from_scaled_axis(Vector3::new(0.8, -0.3, 0.5) * t * t))
            .collect();
        let p = learn_orientation(&times, &orientations, &opts)
            .unwrap()
            .primitive;
        let turned = UnitQuaternion::from_scaled_axis(Vector3::new(0.0, 0.0, 0.2));
        let cases = [
            (None, None, TimeGrid::new(1.5, 0.01).unwrap(), 4),
            (None, None, TimeGrid::new(1.5, 0.01).unwrap(), 4),
            (None, None, TimeGrid::new(2.0, 0.01).unwrap(), 3),
            (Some(turned), None, TimeGrid::new(2.0, 0.01).unwrap(), 3),
            (
                Some(turned * turned),
                None,
                TimeGrid::new(2.0, 0.01).unwrap(),
                3,
            ),
            (None, None, TimeGrid::new(1.5, 0.01).unwrap(), 4),
        ];
        let memo = OrientationMemo::default();
        for (start, goal, grid, m) in cases {
            let spec = OrientationSpec {
                opts,
                demo_duration: 1.0,
                start,
                goal,
                grid,
                substeps: m,
            };
            assert_eq!(
                p.rollout_in(&spec, &memo),
                p.integrate_on(&spec),
                "{start:?} {grid:?} {m}"
            );
        }
    }
}
