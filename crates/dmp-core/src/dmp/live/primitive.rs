//! A [`Primitive`] (joints, or the hand's position) integrated one cycle at a time (see the
//! [module](super) for the state, the goal filter and the rate).

use super::{check_dt, check_rate, GoalFilter};
use crate::dmp::primitive::{check_vector, Primitive, TimeGrid};
use crate::dmp::DmpError;

/// Where a live movement starts and where it goes; what is left out takes the
/// demonstration's value, as in [`crate::dmp::RolloutSpec`].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LiveSpec {
    /// The measured start.
    pub start: Option<Vec<f64>>,
    /// Units per second; by default the demonstrated one scaled like the offline rollout's.
    pub start_velocity: Option<Vec<f64>>,
    /// The first target (the goal starts on it).
    pub goal: Option<Vec<f64>>,
    /// Seconds (`tau`).
    pub duration: Option<f64>,
    /// The control cycle, seconds.
    pub dt: f64,
    pub filter: GoalFilter,
}

/// The state of one primitive's live movement. It keeps no reference to its primitive: each
/// cycle is given it (the same one it was made from), so an executor can own both.
#[derive(Debug, Clone, PartialEq)]
pub struct LivePrimitive {
    tau: f64,
    dt: f64,
    substeps: usize,
    filter: GoalFilter,
    /// Normalised time `t / tau` (paused time not counted).
    s: f64,
    y: Vec<f64>,
    /// `tau` times the velocity the spring would have at rate 1.
    z: Vec<f64>,
    start: Vec<f64>,
    goal: Vec<f64>,
    target: Vec<f64>,
    velocity: Vec<f64>,
}

impl LivePrimitive {
    /// A movement of `prim` as `spec` says, at the start of its phase.
    pub fn new(prim: &Primitive, spec: &LiveSpec) -> Result<Self, DmpError> {
        let n = prim.dims.len();
        check_dt(spec.dt)?;
        let tau = spec.duration.unwrap_or(prim.duration);
        // The offline rollout's sub-steps on a grid of this step: see `Primitive::euler_substeps`.
        let substeps = prim.euler_substeps(TimeGrid::new(tau, spec.dt)?.steps);
        let start = spec.start.clone().unwrap_or_else(|| prim.start());
        let goal = spec.goal.clone().unwrap_or_else(|| prim.goal());
        check_vector("start", &start, n)?;
        check_vector("goal", &goal, n)?;
        let velocity = match &spec.start_velocity {
            Some(v) => {
                check_vector("start velocity", v, n)?;
                v.clone()
            }
            None => prim
                .dims
                .iter()
                .enumerate()
                .map(|(i, d)| d.scaled_start_velocity(start[i], goal[i], tau, prim.duration))
                .collect(),
        };
        Ok(Self {
            tau,
            dt: spec.dt,
            substeps,
            filter: spec.filter,
            s: 0.0,
            y: start.clone(),
            z: velocity.iter().map(|v| v * tau).collect(),
            start,
            target: goal.clone(),
            goal,
            velocity,
        })
    }

    /// One cycle at `rate` (see the [module](super)): `prim` must be the primitive the movement
    /// was made from.
    pub fn step(&mut self, prim: &Primitive, rate: f64) -> Result<(), DmpError> {
        check_rate(rate)?;
        let c = rate * self.dt / (self.tau * self.substeps as f64);
        let decay = self.filter.decay(c);
        for _ in 0..self.substeps {
            self.substep(prim, c, decay);
        }
        self.set_velocity_at(rate);
        Ok(())
    }

    /// The velocity output at `rate`: `rate z / tau`.
    pub(super) fn set_velocity_at(&mut self, rate: f64) {
        let r = rate / self.tau;
        for (v, z) in self.velocity.iter_mut().zip(&self.z) {
            *v = r * z;
        }
    }

    /// The goal filter's decay over a normalised step `c`.
    pub(super) fn filter_decay(&self, c: f64) -> f64 {
        self.filter.decay(c)
    }

    /// One Euler sub-step of normalised size `c` (the goal filter's decay over it `decay`):
    /// the forcing of eq. 2 at the current phase, the transformation system's step, the goal
    /// filter's, then the phase's.
    pub(super) fn substep(&mut self, prim: &Primitive, c: f64, decay: f64) {
        let x = prim.phase.phase(self.s) * super::forcing_fade(self.s);
        for (d, dim) in prim.dims.iter().enumerate() {
            let amplitude = dim.amplitude.value(self.start[d], self.goal[d]);
            let mix = dim.forcing.kernels.mix_at(self.s, &dim.forcing.weights);
            let f = amplitude * x * mix;
            prim.system
                .step(c, self.goal[d], f, &mut self.y[d], &mut self.z[d]);
            GoalFilter::follow(&mut self.goal[d], self.target[d], decay);
        }
        self.s += c;
    }

    /// Sets the target the goal follows from now on.
    pub fn set_target(&mut self, target: &[f64]) -> Result<(), DmpError> {
        check_vector("target", target, self.y.len())?;
        self.target.copy_from_slice(target);
        Ok(())
    }

    /// Where the movement is.
    pub fn position(&self) -> &[f64] {
        &self.y
    }

    /// Units per second at the last cycle's rate.
    pub fn velocity(&self) -> &[f64] {
        &self.velocity
    }

    /// The velocity the movement has at rate 1 (its direction is kept while it is held).
    pub fn nominal_velocity(&self, d: usize) -> f64 {
        self.z[d] / self.tau
    }

    /// The goal the spring pulls to now.
    pub fn goal(&self) -> &[f64] {
        &self.goal
    }

    /// The target the goal follows.
    pub fn target(&self) -> &[f64] {
        &self.target
    }

    /// Normalised time `t / tau` run so far (1 at the end of the demonstrated duration).
    pub fn normalised_time(&self) -> f64 {
        self.s
    }

    /// `tau`, seconds.
    pub fn duration(&self) -> f64 {
        self.tau
    }

    /// The cycle, seconds.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Sub-steps per cycle.
    pub fn substeps(&self) -> usize {
        self.substeps
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dmp::{learn, LearnOptions, RolloutSpec, Trajectory};

    /// A three-dimensional reach with a bump, 2 s at 100 Hz.
    pub(crate) fn learned() -> Primitive {
        let times: Vec<f64> = (0..=200).map(|i| i as f64 * 0.01).collect();
        let pi = std::f64::consts::PI;
        let col = |a: f64, b: f64| -> Vec<f64> {
            times
                .iter()
                .map(|&t| a * (0.5 - 0.5 * (pi * t / 2.0).cos()) + b * (pi * t / 2.0).sin())
                .collect()
        };
        let demo = Trajectory::new(
            vec!["x".into(), "y".into(), "z".into()],
            times.clone(),
            vec![col(0.4, 0.0), col(-0.2, 0.05), col(0.0, 0.1)],
        )
        .unwrap();
        learn(&demo, &LearnOptions::default()).unwrap().primitive
    }

    #[test]
    fn with_the_goal_never_moved_and_rate_one_it_is_the_offline_rollout() {
        let prim = learned();
        // A 100 Hz demonstration at 1 kHz (one sub-step), and at 50 Hz (two sub-steps).
        for (dt, duration) in [(0.001, 2.5), (0.02, 1.6)] {
            let start = vec![0.05, 0.02, -0.03];
            let goal = vec![0.5, -0.1, 0.08];
            let offline = prim
                .rollout(&RolloutSpec {
                    start: Some(start.clone()),
                    goal: Some(goal.clone()),
                    duration: Some(duration),
                    dt: Some(dt),
                    ..Default::default()
                })
                .unwrap();
            let mut live = LivePrimitive::new(
                &prim,
                &LiveSpec {
                    start: Some(start),
                    goal: Some(goal),
                    duration: Some(duration),
                    dt,
                    ..Default::default()
                },
            )
            .unwrap();
            let mut worst: f64 = 0.0;
            for k in 0..offline.times.len() {
                if k > 0 {
                    live.step(&prim, 1.0).unwrap();
                }
                for d in 0..3 {
                    worst = worst.max((live.position()[d] - offline.position[d][k]).abs());
                    if k > 0 {
                        worst = worst.max((live.velocity()[d] - offline.velocity[d][k]).abs() * dt);
                    }
                }
            }
            // Micrometres of a 0.45 m movement would be a different integration; this is
            // rounding (the offline forcing reads its kernels through a recurrence).
            assert!(worst < 1e-9, "dt {dt}: off by {worst:e}");
            assert!((live.normalised_time() - 1.0).abs() < 1e-9);
        }
    }

    #[test]
    fn a_moved_goal_is_followed_without_a_jump_and_reached() {
        let prim = learned();
        let dt = 0.001;
        let spec = LiveSpec {
            dt,
            ..Default::default()
        };
        let mut live = LivePrimitive::new(&prim, &spec).unwrap();
        let mut previous = live.position().to_vec();
        let mut largest_step: f64 = 0.0;
        let mut nominal: f64 = 0.0;
        let steps = (2.0 / dt) as usize;
        let moved: Vec<f64> = prim.goal().iter().map(|g| g + 0.1).collect();
        for k in 0..steps + 1500 {
            if k == steps * 4 / 10 {
                live.set_target(&moved).unwrap();
            }
            live.step(&prim, 1.0).unwrap();
            let step = (0..3)
                .map(|d| (live.position()[d] - previous[d]).abs())
                .fold(0.0, f64::max);
            if k < steps * 4 / 10 {
                nominal = nominal.max(step);
            } else {
                largest_step = largest_step.max(step);
            }
            previous = live.position().to_vec();
        }
        for (d, (end, goal)) in live.position().iter().zip(&moved).enumerate() {
            assert!(
                (end - goal).abs() < 1e-3,
                "dimension {d} ends at {end} for {goal}"
            );
        }
        // The re-targeted part moves faster (it has 10 cm more to go), but smoothly: no cycle
        // moves more than twice the fastest cycle before the change.
        assert!(
            largest_step < 2.0 * nominal,
            "{largest_step} against {nominal}"
        );
    }

    #[test]
    fn at_rate_zero_it_holds_and_resumes_where_it_was() {
        let prim = learned();
        let spec = LiveSpec {
            dt: 0.001,
            ..Default::default()
        };
        let mut held = LivePrimitive::new(&prim, &spec).unwrap();
        let mut straight = held.clone();
        for _ in 0..700 {
            held.step(&prim, 1.0).unwrap();
            straight.step(&prim, 1.0).unwrap();
        }
        let at = held.position().to_vec();
        for _ in 0..500 {
            held.step(&prim, 0.0).unwrap();
            assert_eq!(held.position(), &at[..]);
            assert!(held.velocity().iter().all(|v| *v == 0.0));
        }
        for _ in 0..300 {
            held.step(&prim, 1.0).unwrap();
            straight.step(&prim, 1.0).unwrap();
        }
        assert_eq!(held.position(), straight.position());
        assert!(held.step(&prim, 1.5).is_err() && held.step(&prim, f64::NAN).is_err());
    }
}
