//! A Cartesian pose primitive: three position dimensions (ordinary DMPs) and one unit-quaternion
//! orientation DMP, sharing the phase.

use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use super::generalisation::{add_rotation_offsets, GoalScaling};
use super::landing::{settle, settle_orientation};
use super::learn::{learn, DimensionReport, LearnOptions};
use super::memo::RolloutMemo;
use super::metrics::NdeKind;
use super::primitive::{Primitive, RolloutSpec, TimeGrid};
use super::quaternion::{learn_orientation, OrientationMemo, OrientationSpec, QuaternionPrimitive};
use super::trajectory::Trajectory;
use super::DmpError;

/// Position (metres) and orientation of the hand.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    pub position: Vector3<f64>,
    pub orientation: UnitQuaternion<f64>,
}

/// A demonstration in Cartesian space.
#[derive(Debug, Clone, PartialEq)]
pub struct CartesianDemo {
    pub times: Vec<f64>,
    pub poses: Vec<Pose>,
}

/// The caches of a [`CartesianPrimitive`]'s rollouts, kept beside it (see [`RolloutMemo`]).
#[derive(Debug, Default)]
pub struct CartesianMemo {
    pub position: RolloutMemo,
    pub orientation: OrientationMemo,
}

/// Position and orientation primitives learned together.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CartesianPrimitive {
    pub position: Primitive,
    pub orientation: QuaternionPrimitive,
    /// The options the orientation was learned with (its rollout needs the gains and phase).
    pub options: LearnOptions,
}

/// Learned Cartesian primitive with one report row per position axis and one for orientation
/// (named `orientation`, its NDE on the angle between demonstrated and reproduced rotation).
#[derive(Debug, Clone, PartialEq)]
pub struct LearnedCartesian {
    pub primitive: CartesianPrimitive,
    pub report: Vec<DimensionReport>,
}

/// A rolled-out Cartesian movement.
#[derive(Debug, Clone, PartialEq)]
pub struct CartesianRollout {
    pub times: Vec<f64>,
    pub dt: f64,
    pub poses: Vec<Pose>,
    pub velocity: Vec<Vector3<f64>>,
    pub angular_velocity: Vec<Vector3<f64>>,
}

/// What a Cartesian rollout is asked for, as [`RolloutSpec`] is for a [`Primitive`]'s: a new
/// start and goal pose, duration and time step; what is left out takes the demonstration's value.
///
/// One value, handed from [`CartesianPrimitive::rollout_with`] to
/// [`CartesianPrimitive::rollout_with_in`] and on by planners, rather than five arguments each.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CartesianSpec {
    pub start: Option<Pose>,
    pub goal: Option<Pose>,
    /// Seconds; sets `tau` (see [`RolloutSpec::duration`]).
    pub duration: Option<f64>,
    /// Time step, seconds (see [`RolloutSpec::dt`]).
    pub dt: Option<f64>,
    /// The way the movement generalises to the new poses.
    pub scaling: GoalScaling,
}

/// Learns the position axes `x, y, z` and the orientation of `demo`.
pub fn learn_cartesian(
    demo: &CartesianDemo,
    opts: &LearnOptions,
) -> Result<LearnedCartesian, DmpError> {
    let axis = |i: usize| demo.poses.iter().map(|p| p.position[i]).collect::<Vec<_>>();
    let positions = Trajectory::new(
        vec!["x".into(), "y".into(), "z".into()],
        demo.times.clone(),
        vec![axis(0), axis(1), axis(2)],
    )?;
    let learned = learn(&positions, opts)?;
    let q: Vec<UnitQuaternion<f64>> = demo.poses.iter().map(|p| p.orientation).collect();
    let orientation = learn_orientation(&demo.times, &q, opts)?;
    let mut report = learned.report;
    report.push(DimensionReport {
        name: "orientation".into(),
        kernels: orientation.kernels,
        nde_max: orientation.nde.get(NdeKind::Max),
        nde_rms: orientation.nde.get(NdeKind::Rms),
        normaliser: orientation.nde.normaliser,
        scale: orientation.nde.scale,
        msi: orientation.msi,
        critical_points: 0,
        fits: orientation.fits,
        met_threshold: orientation.met_threshold,
    });
    Ok(LearnedCartesian {
        primitive: CartesianPrimitive {
            position: learned.primitive,
            orientation: orientation.primitive,
            options: *opts,
        },
        report,
    })
}

impl CartesianRollout {
    /// Brings the rollout to rest at both ends, on `goal` at the end (see [`super::landing`]).
    pub fn settle(&mut self, goal: Pose) {
        let mut position: Vec<Vec<f64>> = (0..3)
            .map(|i| self.poses.iter().map(|p| p.position[i]).collect())
            .collect();
        let mut velocity: Vec<Vec<f64>> = (0..3)
            .map(|i| self.velocity.iter().map(|v| v[i]).collect())
            .collect();
        let goal_position: Vec<f64> = goal.position.iter().copied().collect();
        settle(
            &self.times,
            &mut position,
            &mut velocity,
            &mut [],
            Some(&goal_position),
        );
        let mut orientation: Vec<UnitQuaternion<f64>> =
            self.poses.iter().map(|p| p.orientation).collect();
        settle_orientation(
            &self.times,
            &mut orientation,
            &mut self.angular_velocity,
            Some(goal.orientation),
        );
        for (k, (p, v)) in self.poses.iter_mut().zip(&mut self.velocity).enumerate() {
            p.position = Vector3::new(position[0][k], position[1][k], position[2][k]);
            p.orientation = orientation[k];
            *v = Vector3::new(velocity[0][k], velocity[1][k], velocity[2][k]);
        }
    }
}

impl CartesianPrimitive {
    /// Total learned weights.
    pub fn parameter_count(&self) -> usize {
        self.position.parameter_count() + self.orientation.parameter_count()
    }

    /// Demonstrated start pose.
    pub fn start(&self) -> Pose {
        let s = self.position.start();
        Pose {
            position: Vector3::new(s[0], s[1], s[2]),
            orientation: self.orientation.start,
        }
    }

    /// Demonstrated goal pose.
    pub fn goal(&self) -> Pose {
        let g = self.position.goal();
        Pose {
            position: Vector3::new(g[0], g[1], g[2]),
            orientation: self.orientation.goal,
        }
    }

    /// Rolls out from `start` to `goal` (demonstrated ones where `None`) the paper's way.
    pub fn rollout(
        &self,
        start: Option<Pose>,
        goal: Option<Pose>,
        duration: Option<f64>,
        dt: Option<f64>,
    ) -> Result<CartesianRollout, DmpError> {
        self.rollout_with(&CartesianSpec {
            start,
            goal,
            duration,
            dt,
            scaling: GoalScaling::Paper,
        })
    }

    /// Rolls out as `spec` says: from its start to its goal (demonstrated ones where `None`),
    /// generalising as its `scaling` says; with [`GoalScaling::Offset`] and
    /// [`GoalScaling::Similarity`] the orientation offsets are blended by slerp (the similarity
    /// maps the position only: a held glass is not tilted because its path turned).
    pub fn rollout_with(&self, spec: &CartesianSpec) -> Result<CartesianRollout, DmpError> {
        self.rollout_with_in(spec, &CartesianMemo::default())
    }

    /// [`CartesianPrimitive::rollout_with`], reusing what `memo` kept of earlier rollouts of
    /// this primitive (see [`RolloutMemo`]).
    pub fn rollout_with_in(
        &self,
        spec: &CartesianSpec,
        memo: &CartesianMemo,
    ) -> Result<CartesianRollout, DmpError> {
        let CartesianSpec {
            start,
            goal,
            duration,
            dt,
            scaling,
        } = *spec;
        let position_spec = RolloutSpec {
            start: start.map(|p| p.position.iter().cloned().collect()),
            goal: goal.map(|p| p.position.iter().cloned().collect()),
            duration,
            dt,
            generalisation: scaling,
            ..Default::default()
        };
        let (pos, progress) = match scaling {
            GoalScaling::Paper => (
                self.position.rollout_in(&position_spec, &memo.position)?,
                None,
            ),
            GoalScaling::Offset => {
                let (r, p) = self
                    .position
                    .rollout_offset_in(&position_spec, &memo.position)?;
                (r, Some(p))
            }
            GoalScaling::Similarity => {
                let (r, p) =
                    self.position
                        .rollout_similarity_in(&position_spec, Some(2), &memo.position)?;
                (r, Some(p))
            }
        };
        let grid = TimeGrid::new(pos.times[pos.times.len() - 1], pos.dt)?;
        let (ori_start, ori_goal) = match scaling {
            GoalScaling::Paper => (start.map(|p| p.orientation), goal.map(|p| p.orientation)),
            GoalScaling::Offset | GoalScaling::Similarity => (None, None),
        };
        let mut ori = self.orientation.rollout_in(
            &OrientationSpec {
                opts: self.options,
                demo_duration: self.position.duration,
                start: ori_start,
                goal: ori_goal,
                grid,
                substeps: self.position.euler_substeps(grid.steps),
            },
            &memo.orientation,
        );
        if let Some(progress) = progress {
            let d0 = start.map_or(UnitQuaternion::identity(), |p| {
                p.orientation * self.orientation.start.inverse()
            });
            let dg = goal.map_or(UnitQuaternion::identity(), |p| {
                p.orientation * self.orientation.goal.inverse()
            });
            let n = pos.times.len().min(ori.orientation.len());
            add_rotation_offsets(
                &progress,
                d0,
                dg,
                &mut ori.orientation[..n],
                &mut ori.angular_velocity[..n],
            );
        }
        let n = pos.times.len().min(ori.orientation.len());
        let poses = (0..n)
            .map(|k| Pose {
                position: Vector3::new(pos.position[0][k], pos.position[1][k], pos.position[2][k]),
                orientation: ori.orientation[k],
            })
            .collect();
        let velocity = (0..n)
            .map(|k| Vector3::new(pos.velocity[0][k], pos.velocity[1][k], pos.velocity[2][k]))
            .collect();
        Ok(CartesianRollout {
            times: pos.times[..n].to_vec(),
            dt: pos.dt,
            poses,
            velocity,
            angular_velocity: ori.angular_velocity[..n].to_vec(),
        })
    }
}
