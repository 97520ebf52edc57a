//! A learned multi-dimensional movement primitive (7 joints, or 3 Cartesian coordinates, or any
//! set of named dimensions) and its rollout for new starts, goals, durations and time steps.

use serde::{Deserialize, Serialize};

use std::rc::Rc;
use std::sync::Arc;

use super::basis::BasisRows;
use super::dimension::DimensionPrimitive;
use super::forcing::{phases, unit_grid};
use super::generalisation::{add_offsets, extent, Ends, GoalScaling, Progress, Similarity};
use super::memo::{remembered, RolloutMemo};
use super::phase::PhaseSystem;
use super::superposition::UnitResponses;
use super::transformation::{Boundary, Integrator, States, TransformationSystem};
use super::DmpError;

/// Dimensions that share one phase: they start and end together.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Primitive {
    /// Demonstrated duration, seconds (the demonstration's `tau`).
    pub duration: f64,
    /// Samples of the demonstration: the default rollout grid has as many.
    pub samples: usize,
    pub system: TransformationSystem,
    pub phase: PhaseSystem,
    pub dims: Vec<DimensionPrimitive>,
}

/// `x(s_k) * Sum_i phi_i(s_k) w_i` of every dimension on a uniform grid of normalised time: the
/// part of a rollout that depends only on the primitive and on the number of samples, not on the
/// start, the goal or the duration (the amplitude multiplies it afterwards). A planner asking for
/// many plans on the same grid (a robot bridge at its fixed cycle) computes it once.
#[derive(Debug, Clone, PartialEq)]
pub struct ForcingProfile {
    pub samples: usize,
    pub dims: Vec<Vec<f64>>,
}

/// What a rollout should do; every field left out takes the demonstration's value.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RolloutSpec {
    pub start: Option<Vec<f64>>,
    pub goal: Option<Vec<f64>>,
    /// Seconds; sets `tau` (temporal scaling).
    pub duration: Option<f64>,
    /// Seconds; adjusted down to divide the duration into whole steps (the result states it).
    pub dt: Option<f64>,
    /// Units per second; by default the demonstrated initial velocity, scaled like the shape.
    pub start_velocity: Option<Vec<f64>>,
    pub integrator: Integrator,
    /// How a new start and goal are reached (see [`GoalScaling`]).
    pub generalisation: GoalScaling,
}

/// A rolled-out movement: per-dimension columns sampled at `times`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Rollout {
    pub names: Vec<String>,
    pub times: Vec<f64>,
    /// The time step used (see [`RolloutSpec::dt`]).
    pub dt: f64,
    pub position: Vec<Vec<f64>>,
    pub velocity: Vec<Vec<f64>>,
    pub acceleration: Vec<Vec<f64>>,
}

/// The uniform time grid of a rollout: `steps + 1` samples over `duration`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimeGrid {
    pub duration: f64,
    pub steps: usize,
}

impl TimeGrid {
    /// The grid whose step is the largest that divides `duration` and is at most `dt`.
    pub fn new(duration: f64, dt: f64) -> Result<Self, DmpError> {
        if !(duration.is_finite() && duration > 0.0) {
            return Err(DmpError::InvalidParameter(format!(
                "duration must be a positive number of seconds, got {duration}"
            )));
        }
        if !(dt.is_finite() && dt > 0.0) {
            return Err(DmpError::InvalidParameter(format!(
                "time step must be a positive number of seconds, got {dt}"
            )));
        }
        let steps = (duration / dt - 1e-9).ceil().max(1.0);
        if steps > 10_000_000.0 {
            return Err(DmpError::InvalidParameter(format!(
                "{duration} s at {dt} s is more than 10 million steps"
            )));
        }
        Ok(Self {
            duration,
            steps: steps as usize,
        })
    }

    /// The step in seconds.
    pub fn dt(&self) -> f64 {
        self.duration / self.steps as f64
    }

    /// Sample times in seconds.
    pub fn times(&self) -> Vec<f64> {
        let dt = self.dt();
        (0..=self.steps).map(|k| k as f64 * dt).collect()
    }
}

impl Primitive {
    /// Semi-implicit Euler sub-steps per output step for a rollout of `steps` steps: enough that
    /// the normalised step is no larger than the demonstration's.
    pub fn euler_substeps(&self, steps: usize) -> usize {
        let demo_steps = self.samples.max(2) - 1;
        demo_steps.div_ceil(steps).max(1)
    }

    /// The forcing profile on a uniform grid of `samples` samples, from `memo` when a recent
    /// rollout used the same grid.
    pub fn forcing_profile(&self, samples: usize, memo: &RolloutMemo) -> Arc<ForcingProfile> {
        remembered(
            &memo.profile,
            |p| p.samples == samples,
            || {
                let s = unit_grid(samples);
                let x = phases(&s, &self.phase);
                let rows = self.shared_rows(&s);
                ForcingProfile {
                    samples,
                    dims: self
                        .dims
                        .iter()
                        .zip(&rows)
                        .map(|(d, r)| d.forcing.values_on(r, &x, 1.0))
                        .collect(),
                }
            },
        )
    }

    /// The unit responses on a uniform grid of `samples` samples keeping every `stride`-th,
    /// from `memo` when a recent rollout used the same grid.
    pub fn unit_responses(
        &self,
        samples: usize,
        stride: usize,
        memo: &RolloutMemo,
    ) -> Arc<UnitResponses> {
        remembered(
            &memo.responses,
            |r| r.samples == samples && r.stride == stride,
            || {
                let profile = self.forcing_profile(samples, memo);
                UnitResponses::integrate(&self.system, &profile.dims, samples, stride)
            },
        )
    }

    /// Kernel activations on the grid `s` for every dimension, computed once for dimensions that
    /// share their kernels (every dimension of an equal layout does).
    fn shared_rows(&self, s: &[f64]) -> Vec<Rc<BasisRows>> {
        let mut out: Vec<Rc<BasisRows>> = Vec::with_capacity(self.dims.len());
        for (i, d) in self.dims.iter().enumerate() {
            let same = (0..i).find(|&j| self.dims[j].forcing.kernels == d.forcing.kernels);
            out.push(match same {
                Some(j) => out[j].clone(),
                None => Rc::new(d.forcing.kernels.rows(s)),
            });
        }
        out
    }

    /// Names of the dimensions.
    pub fn names(&self) -> Vec<String> {
        self.dims.iter().map(|d| d.name.clone()).collect()
    }

    /// Demonstrated start of every dimension.
    pub fn start(&self) -> Vec<f64> {
        self.dims.iter().map(|d| d.start).collect()
    }

    /// Demonstrated goal of every dimension.
    pub fn goal(&self) -> Vec<f64> {
        self.dims.iter().map(|d| d.goal).collect()
    }

    /// Total learned weights (eq. 14 counts these).
    pub fn parameter_count(&self) -> usize {
        self.dims.iter().map(|d| d.parameter_count()).sum()
    }

    /// Rolls the primitive out as `spec` asks.
    pub fn rollout(&self, spec: &RolloutSpec) -> Result<Rollout, DmpError> {
        self.rollout_in(spec, &RolloutMemo::default())
    }

    /// [`Primitive::rollout`], reusing what `memo` kept of earlier rollouts of this primitive
    /// on the same grid (a planner keeps one memo per primitive it plans from).
    pub fn rollout_in(&self, spec: &RolloutSpec, memo: &RolloutMemo) -> Result<Rollout, DmpError> {
        let n = self.dims.len();
        let check = |what: &str, v: &Option<Vec<f64>>| {
            v.as_deref().map_or(Ok(()), |v| check_vector(what, v, n))
        };
        check("start", &spec.start)?;
        check("goal", &spec.goal)?;
        check("start velocity", &spec.start_velocity)?;
        match spec.generalisation {
            GoalScaling::Offset => return self.rollout_offset_in(spec, memo).map(|(r, _)| r),
            GoalScaling::Similarity => {
                return self.rollout_similarity_in(spec, None, memo).map(|(r, _)| r)
            }
            GoalScaling::Paper => {}
        }
        let duration = spec.duration.unwrap_or(self.duration);
        let dt = spec
            .dt
            .unwrap_or(self.duration / (self.samples.max(2) - 1) as f64);
        let grid = TimeGrid::new(duration, dt)?;
        let start = spec.start.clone().unwrap_or_else(|| self.start());
        let goal = spec.goal.clone().unwrap_or_else(|| self.goal());
        let start_velocity = spec.start_velocity.clone().unwrap_or_else(|| {
            self.dims
                .iter()
                .enumerate()
                .map(|(i, d)| d.scaled_start_velocity(start[i], goal[i], duration, self.duration))
                .collect()
        });
        let times = grid.times();
        let boundary = |i: usize| Boundary {
            start: start[i],
            start_velocity: start_velocity[i],
            goal: goal[i],
        };
        let boundaries: Vec<Boundary> = (0..n).map(boundary).collect();
        let amplitudes: Vec<f64> = self
            .dims
            .iter()
            .enumerate()
            .map(|(i, d)| d.amplitude.value(start[i], goal[i]))
            .collect();
        let states: Vec<States> = match spec.integrator {
            Integrator::SemiImplicitEuler => {
                // Sub-steps keep the integration step no coarser (in normalised time) than the
                // demonstration's, on which learning made the scheme exact; only every m-th
                // state is kept.
                let m = self.euler_substeps(grid.steps);
                let responses = self.unit_responses(grid.steps * m + 1, m, memo);
                (0..n)
                    .map(|i| responses.states(i, boundaries[i], amplitudes[i], duration))
                    .collect()
            }
            Integrator::Rk4 => {
                let profile = self.forcing_profile(2 * grid.steps + 1, memo);
                (0..n)
                    .map(|i| {
                        let f: Vec<f64> =
                            profile.dims[i].iter().map(|v| v * amplitudes[i]).collect();
                        self.system
                            .rk4(duration, boundaries[i], grid.dt(), grid.steps + 1, &f)
                    })
                    .collect()
            }
        };
        let mut out = Rollout {
            names: self.names(),
            times,
            dt: grid.dt(),
            position: Vec::with_capacity(n),
            velocity: Vec::with_capacity(n),
            acceleration: Vec::with_capacity(n),
        };
        for s in states {
            out.position.push(s.position);
            out.velocity.push(s.velocity);
            out.acceleration.push(s.acceleration);
        }
        Ok(out)
    }

    /// [`GoalScaling::Offset`]: the rollout between the demonstrated start and goal, plus the
    /// start and goal offsets blended by the minimum-jerk ramp.
    ///
    /// **Choice: it lands on the goal exactly.** The spring of eq. 1 reaches its goal only
    /// asymptotically, and the learned forcing term reproduces the demonstration only to the
    /// kernel search's error threshold, so at the end of the duration a rollout can still be
    /// a few percent of its movement away from the goal (27 mm on a 0.78 m reach in the eating
    /// demonstrations). A plan's goal is where the robot must be, so the goal offset is taken
    /// from where the rollout ends, and that remainder fades in with the same ramp (a zero
    /// offset reproduces the demonstration up to it). The same holds for
    /// [`GoalScaling::Similarity`]. A given start velocity is the
    /// rollout's (the ramp starts flat); by default the demonstrated one, rescaled in time.
    /// The progress the offsets followed is returned with it (a Cartesian rollout gives it to
    /// the orientation).
    pub fn rollout_offset(&self, spec: &RolloutSpec) -> Result<(Rollout, Progress), DmpError> {
        self.rollout_offset_in(spec, &RolloutMemo::default())
    }

    /// [`Primitive::rollout_offset`] with a memo (see [`Primitive::rollout_in`]).
    pub fn rollout_offset_in(
        &self,
        spec: &RolloutSpec,
        memo: &RolloutMemo,
    ) -> Result<(Rollout, Progress), DmpError> {
        let demo_start = self.start();
        let demo_goal = self.goal();
        let mut out = self.rollout_in(
            &RolloutSpec {
                start: None,
                goal: None,
                generalisation: GoalScaling::Paper,
                ..spec.clone()
            },
            memo,
        )?;
        let last = out.times.len() - 1;
        let progress = Progress::min_jerk(&out.times, out.times[last]);
        for i in 0..self.dims.len() {
            let d0 = spec.start.as_ref().map_or(0.0, |v| v[i] - demo_start[i]);
            // To the goal from where the rollout ends, not from the demonstrated goal (the
            // choice above).
            let goal = spec.goal.as_ref().map_or(demo_goal[i], |v| v[i]);
            let dg = goal - out.position[i][last];
            add_offsets(
                &progress,
                d0,
                dg,
                &mut out.position[i],
                &mut out.velocity[i],
                &mut out.acceleration[i],
            );
        }
        Ok((out, progress))
    }

    /// [`GoalScaling::Similarity`]: the rollout between the demonstrated start and goal mapped
    /// by the [`Similarity`] that takes them onto the requested ones (`up`: the index of the
    /// vertical dimension, if there is one); where that similarity is ill-conditioned, the
    /// offset way. The minimum-jerk progress is returned with it (a Cartesian rollout turns its
    /// orientation offsets along it).
    pub fn rollout_similarity(
        &self,
        spec: &RolloutSpec,
        up: Option<usize>,
    ) -> Result<(Rollout, Progress), DmpError> {
        self.rollout_similarity_in(spec, up, &RolloutMemo::default())
    }

    /// [`Primitive::rollout_similarity`] with a memo (see [`Primitive::rollout_in`]).
    pub fn rollout_similarity_in(
        &self,
        spec: &RolloutSpec,
        up: Option<usize>,
        memo: &RolloutMemo,
    ) -> Result<(Rollout, Progress), DmpError> {
        let demo_start = self.start();
        let demo_goal = self.goal();
        let new_start = spec.start.clone().unwrap_or_else(|| demo_start.clone());
        let new_goal = spec.goal.clone().unwrap_or_else(|| demo_goal.clone());
        // The demonstrated movement landing exactly on its own goal (the offset way with no
        // offsets), then moved as a whole, or by its offsets where a similarity is
        // ill-conditioned.
        let (mut out, progress) = self.rollout_offset_in(
            &RolloutSpec {
                start: None,
                goal: None,
                ..spec.clone()
            },
            memo,
        )?;
        let similarity = Similarity::within_scale_range(&Ends {
            start: &demo_start,
            goal: &demo_goal,
            new_start: &new_start,
            new_goal: &new_goal,
            extent: extent(&out.position),
            up,
        });
        match similarity {
            Some((s, remainder)) => {
                s.apply(&mut out.position, &mut out.velocity, &mut out.acceleration);
                // A scale outside the range: the rest of the way along the new displacement,
                // at the pace of the movement's own progress along its path (the module's
                // choice of fallback).
                if s.scale() != s.asked_scale() {
                    let along = Progress::along_path(&out.times, &out.velocity, &out.acceleration);
                    for (i, r) in remainder.iter().enumerate() {
                        add_offsets(
                            along.as_ref().unwrap_or(&progress),
                            0.0,
                            *r,
                            &mut out.position[i],
                            &mut out.velocity[i],
                            &mut out.acceleration[i],
                        );
                    }
                }
            }
            None => {
                for i in 0..self.dims.len() {
                    add_offsets(
                        &progress,
                        new_start[i] - demo_start[i],
                        new_goal[i] - demo_goal[i],
                        &mut out.position[i],
                        &mut out.velocity[i],
                        &mut out.acceleration[i],
                    );
                }
            }
        }
        Ok((out, progress))
    }
}

/// A vector given for a primitive of `n` dimensions (a start, a goal, a velocity, a target):
/// `n` finite numbers, or the error that says which is wrong.
pub(crate) fn check_vector(what: &str, v: &[f64], n: usize) -> Result<(), DmpError> {
    if v.len() != n {
        return Err(DmpError::Inconsistent(format!(
            "{what} has {} values, the primitive has {n} dimensions",
            v.len()
        )));
    }
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(DmpError::InvalidParameter(format!(
            "{what} value {} is not a finite number",
            i + 1
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dmp::generalisation::ramp;
    use crate::dmp::learn::{learn, KernelCount, LearnOptions};
    use crate::dmp::Trajectory;

    /// A short reach (5 cm along x with a 2 cm lift) made in the first 1.2 s of 2 s, at rest
    /// after: its speed is not the minimum-jerk bell over the whole duration.
    fn early_short_reach() -> Primitive {
        let n = 2001;
        let times: Vec<f64> = (0..n).map(|k| 2.0 * k as f64 / (n - 1) as f64).collect();
        let u = |t: f64| ramp(t / 1.2).0;
        let columns = vec![
            times.iter().map(|t| 0.4 + 0.05 * u(*t)).collect(),
            times.iter().map(|_| 0.1).collect(),
            times
                .iter()
                .map(|t| -0.2 + 0.02 * (std::f64::consts::PI * u(*t)).sin())
                .collect(),
        ];
        let demo =
            Trajectory::new(vec!["x".into(), "y".into(), "z".into()], times, columns).unwrap();
        let opts = LearnOptions {
            kernels: KernelCount::Fixed(60),
            ..Default::default()
        };
        learn(&demo, &opts).unwrap().primitive
    }

    fn speed(r: &Rollout) -> Vec<f64> {
        (0..r.times.len())
            .map(|k| (0..3).map(|d| r.velocity[d][k].powi(2)).sum::<f64>().sqrt())
            .collect()
    }

    fn correlation(a: &[f64], b: &[f64]) -> f64 {
        let n = a.len() as f64;
        let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
        let (mut ab, mut aa, mut bb) = (0.0, 0.0, 0.0);
        for (x, y) in a.iter().zip(b) {
            ab += (x - ma) * (y - mb);
            aa += (x - ma).powi(2);
            bb += (y - mb).powi(2);
        }
        ab / (aa * bb).sqrt()
    }

    #[test]
    fn a_goal_beyond_the_similarity_s_scale_keeps_the_demonstrated_speed_profile() {
        let p = early_short_reach();
        let spec = |goal: Option<Vec<f64>>| RolloutSpec {
            goal,
            dt: Some(0.01),
            generalisation: GoalScaling::Similarity,
            ..Default::default()
        };
        let (demo, _) = p.rollout_similarity(&spec(None), Some(2)).unwrap();
        // Six times the demonstrated displacement, turned 60 deg about the vertical.
        let (s, g) = (p.start(), p.goal());
        let d = (g[0] - s[0], g[2] - s[2]);
        let (c, si) = (0.5, 3f64.sqrt() / 2.0);
        let goal = vec![
            s[0] + 6.0 * c * d.0,
            s[1] + 6.0 * si * d.0,
            s[2] + 6.0 * d.1,
        ];
        let (moved, _) = p
            .rollout_similarity(&spec(Some(goal.clone())), Some(2))
            .unwrap();
        let last = moved.times.len() - 1;
        for i in 0..3 {
            assert!((moved.position[i][0] - s[i]).abs() < 1e-12, "dim {i}");
            assert!((moved.position[i][last] - goal[i]).abs() < 1e-12, "dim {i}");
        }
        let r = correlation(&speed(&moved), &speed(&demo));
        // The minimum-jerk ramp of the offsets over the whole 2 s gave 0.48 here.
        assert!(r > 0.99, "{r}");
    }

    #[test]
    fn the_progress_along_a_path_runs_from_zero_to_one_at_the_path_s_pace() {
        let p = early_short_reach();
        let r = p.rollout(&RolloutSpec::default()).unwrap();
        let along = Progress::along_path(&r.times, &r.velocity, &r.acceleration).unwrap();
        let last = r.times.len() - 1;
        assert_eq!(along.value[0], 0.0);
        assert!((along.value[last] - 1.0).abs() < 1e-12);
        // At rest after 1.2 s: no progress there.
        let k = r.times.iter().position(|t| *t > 1.5).unwrap();
        assert!((along.value[k] - 1.0).abs() < 1e-3, "{}", along.value[k]);
        for k in 1..last {
            let h = r.times[k + 1] - r.times[k - 1];
            let rate = (along.value[k + 1] - along.value[k - 1]) / h;
            assert!(
                (rate - along.rate[k]).abs()
                    < 1e-2 * along.rate.iter().cloned().fold(0.0, f64::max)
            );
        }
        // Nothing moves: nothing to follow.
        let zeros = vec![vec![0.0; r.times.len()]; 3];
        assert!(Progress::along_path(&r.times, &zeros, &zeros).is_none());
    }
}
