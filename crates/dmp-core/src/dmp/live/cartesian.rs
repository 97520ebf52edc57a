//! A [`CartesianPrimitive`] integrated one cycle at a time: the hand's position and
//! orientation on one phase, both goals filtered, both slowed by the same rate.

use nalgebra::{UnitQuaternion, Vector3};

use super::primitive::{LivePrimitive, LiveSpec};
use super::{check_rate, GoalFilter, LiveOrientation};
use crate::dmp::cartesian::{CartesianPrimitive, Pose};
use crate::dmp::DmpError;

/// Where a live Cartesian movement starts and goes; what is left out takes the
/// demonstration's value.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LiveCartesianSpec {
    /// The measured start pose.
    pub start: Option<Pose>,
    /// Linear (m/s) and angular (rad/s) velocity at the start, base frame; by default the
    /// demonstrated ones, scaled as the offline rollout scales them.
    pub start_velocity: Option<(Vector3<f64>, Vector3<f64>)>,
    pub goal: Option<Pose>,
    /// Seconds (`tau`).
    pub duration: Option<f64>,
    /// The control cycle, seconds.
    pub dt: f64,
    pub filter: GoalFilter,
}

/// A live Cartesian movement.
#[derive(Debug, Clone, PartialEq)]
pub struct LiveCartesian {
    position: LivePrimitive,
    orientation: LiveOrientation,
    angular_velocity: Vector3<f64>,
}

fn column(v: &Vector3<f64>) -> Vec<f64> {
    v.iter().copied().collect()
}

impl LiveCartesian {
    /// A movement of `prim` as `spec` says, at the start of its phase.
    pub fn new(prim: &CartesianPrimitive, spec: &LiveCartesianSpec) -> Result<Self, DmpError> {
        if prim.position.dims.len() != 3 || prim.orientation.axes.len() != 3 {
            return Err(DmpError::Inconsistent(
                "a Cartesian primitive has 3 position dimensions and 3 orientation axes".into(),
            ));
        }
        let position = LivePrimitive::new(
            &prim.position,
            &LiveSpec {
                start: spec.start.map(|p| column(&p.position)),
                start_velocity: spec.start_velocity.map(|(v, _)| column(&v)),
                goal: spec.goal.map(|p| column(&p.position)),
                duration: spec.duration,
                dt: spec.dt,
                filter: spec.filter,
            },
        )?;
        let tau = position.duration();
        let omega = spec.start_velocity.map_or_else(
            || prim.orientation.start_angular_velocity * prim.position.duration / tau,
            |(_, w)| w,
        );
        let orientation = LiveOrientation::new(
            spec.start.map_or(prim.orientation.start, |p| p.orientation),
            omega,
            spec.goal.map_or(prim.orientation.goal, |p| p.orientation),
            tau,
        );
        Ok(Self {
            position,
            orientation,
            angular_velocity: omega,
        })
    }

    /// One cycle at `rate`: `prim` must be the primitive the movement was made from.
    pub fn step(&mut self, prim: &CartesianPrimitive, rate: f64) -> Result<(), DmpError> {
        check_rate(rate)?;
        let p = &self.position;
        let m = p.substeps();
        let c = rate * p.dt() / (p.duration() * m as f64);
        let decay = p.filter_decay(c);
        for _ in 0..m {
            let s = self.position.normalised_time();
            self.position.substep(&prim.position, c, decay);
            self.orientation
                .substep(&prim.orientation, &prim.options, s, c, decay);
        }
        self.position.set_velocity_at(rate);
        self.angular_velocity = self.orientation.eta() * (rate / self.position.duration());
        Ok(())
    }

    /// Sets the pose the goal follows from now on.
    pub fn set_target(&mut self, target: &Pose) -> Result<(), DmpError> {
        self.position.set_target(&column(&target.position))?;
        self.orientation.set_target(target.orientation);
        Ok(())
    }

    /// Where the hand is commanded to be.
    pub fn pose(&self) -> Pose {
        let y = self.position.position();
        Pose {
            position: Vector3::new(y[0], y[1], y[2]),
            orientation: self.orientation.orientation(),
        }
    }

    /// Linear velocity, m/s, at the last cycle's rate.
    pub fn velocity(&self) -> Vector3<f64> {
        let v = self.position.velocity();
        Vector3::new(v[0], v[1], v[2])
    }

    /// Angular velocity, rad/s, at the last cycle's rate.
    pub fn angular_velocity(&self) -> Vector3<f64> {
        self.angular_velocity
    }

    /// The hand's velocity at rate 1: the direction the movement goes, kept while it is held.
    pub fn nominal_velocity(&self) -> Vector3<f64> {
        let p = &self.position;
        Vector3::new(
            p.nominal_velocity(0),
            p.nominal_velocity(1),
            p.nominal_velocity(2),
        )
    }

    /// The goal pose the spring pulls to now.
    pub fn goal(&self) -> Pose {
        let g = self.position.goal();
        Pose {
            position: Vector3::new(g[0], g[1], g[2]),
            orientation: self.orientation.goal(),
        }
    }

    /// The pose the goal follows.
    pub fn target(&self) -> Pose {
        let g = self.position.target();
        Pose {
            position: Vector3::new(g[0], g[1], g[2]),
            orientation: self.orientation.target(),
        }
    }

    /// Normalised time run so far (1 at the end of the demonstrated duration).
    pub fn normalised_time(&self) -> f64 {
        self.position.normalised_time()
    }

    /// `tau`, seconds.
    pub fn duration(&self) -> f64 {
        self.position.duration()
    }

    /// The orientation's target, for callers comparing it with the goal.
    pub fn orientation_target(&self) -> UnitQuaternion<f64> {
        self.orientation.target()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dmp::{learn_cartesian, CartesianDemo, LearnOptions};

    fn learned() -> CartesianPrimitive {
        let times: Vec<f64> = (0..=300).map(|i| i as f64 * 0.005).collect();
        let pi = std::f64::consts::PI;
        let poses = times
            .iter()
            .map(|&t| {
                let u = 0.5 - 0.5 * (pi * t / 1.5).cos();
                Pose {
                    position: Vector3::new(
                        0.5 - 0.2 * u,
                        0.1 + 0.3 * u,
                        0.3 + 0.1 * (pi * u).sin(),
                    ),
                    orientation: UnitQuaternion::from_scaled_axis(Vector3::new(
                        0.3 * u,
                        -0.2 * u,
                        0.9 * u,
                    )),
                }
            })
            .collect();
        learn_cartesian(&CartesianDemo { times, poses }, &LearnOptions::default())
            .unwrap()
            .primitive
    }

    #[test]
    fn with_the_goal_never_moved_and_rate_one_it_is_the_offline_rollout() {
        let prim = learned();
        let start = Pose {
            position: Vector3::new(0.52, 0.08, 0.31),
            orientation: UnitQuaternion::from_scaled_axis(Vector3::new(0.05, 0.0, -0.1)),
        };
        let goal = Pose {
            position: Vector3::new(0.25, 0.45, 0.35),
            orientation: UnitQuaternion::from_scaled_axis(Vector3::new(0.2, -0.3, 1.1)),
        };
        // At 1 kHz (one sub-step) and at 100 Hz (two).
        for (dt, duration) in [(0.001, 2.0), (0.01, 1.2)] {
            let offline = prim
                .rollout(Some(start), Some(goal), Some(duration), Some(dt))
                .unwrap();
            let mut live = LiveCartesian::new(
                &prim,
                &LiveCartesianSpec {
                    start: Some(start),
                    goal: Some(goal),
                    duration: Some(duration),
                    dt,
                    ..Default::default()
                },
            )
            .unwrap();
            let (mut worst_m, mut worst_rad, mut worst_velocity): (f64, f64, f64) = (0.0, 0.0, 0.0);
            for (k, pose) in offline.poses.iter().enumerate() {
                if k > 0 {
                    live.step(&prim, 1.0).unwrap();
                    worst_velocity = worst_velocity
                        .max((live.velocity() - offline.velocity[k]).norm())
                        .max((live.angular_velocity() - offline.angular_velocity[k]).norm());
                }
                let now = live.pose();
                worst_m = worst_m.max((now.position - pose.position).norm());
                worst_rad = worst_rad.max(now.orientation.angle_to(&pose.orientation));
            }
            assert!(
                worst_m < 1e-9 && worst_rad < 1e-9 && worst_velocity < 1e-7,
                "dt {dt}: {worst_m:e} m, {worst_rad:e} rad, {worst_velocity:e} per s"
            );
        }
    }

    #[test]
    fn a_moved_pose_is_reached_and_a_held_one_stays() {
        let prim = learned();
        let dt = 0.001;
        let mut live = LiveCartesian::new(
            &prim,
            &LiveCartesianSpec {
                dt,
                ..Default::default()
            },
        )
        .unwrap();
        let mut moved = prim.goal();
        moved.position.x += 0.1;
        moved.orientation =
            UnitQuaternion::from_scaled_axis(Vector3::new(0.0, 0.0, 0.3)) * moved.orientation;
        for k in 0..3000 {
            if k == 600 {
                live.set_target(&moved).unwrap();
            }
            let rate = if (900..1200).contains(&k) { 0.0 } else { 1.0 };
            let before = live.pose();
            live.step(&prim, rate).unwrap();
            if rate == 0.0 {
                assert_eq!(live.pose(), before);
            }
        }
        let end = live.pose();
        assert!((end.position - moved.position).norm() < 1e-3);
        assert!(end.orientation.angle_to(&moved.orientation) < 1e-3);
    }
}
