//! A Cartesian plan turned into joint setpoints: damped-least-squares inverse kinematics at
//! every sample, each seeded with the previous sample's solution (so the arm stays on one
//! branch and consecutive setpoints stay close), the redundant degree of freedom pulled toward
//! a reference posture (the joint plan of the same subtasks: the demonstrated posture carried
//! to the new goals), joint limits kept with the IK's margin. Velocities are central
//! differences of the setpoints.

use super::Plan;
use crate::kinematics::{inverse, IkConfig, IkError, JointLimits};
use crate::service::learning::refusal::{Refusal, SubtaskRef};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use serde::Serialize;

/// Joint setpoints at the samples of a Cartesian plan.
#[derive(Debug, Clone, Serialize)]
pub struct JointSetpoints {
    /// `j1..j7`.
    pub names: Vec<String>,
    /// Column-major: `position[j][k]`, rad.
    pub position: Vec<Vec<f64>>,
    /// Column-major, rad/s.
    pub velocity: Vec<Vec<f64>>,
}

impl JointSetpoints {
    /// Joints at sample `k`.
    pub fn at(&self, k: usize) -> [f64; 7] {
        std::array::from_fn(|j| self.position[j][k])
    }

    pub fn len(&self) -> usize {
        self.position.first().map_or(0, Vec::len)
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// The flange pose of a Cartesian plan at sample `k`.
pub fn pose_at(plan: &Plan, k: usize) -> Isometry3<f64> {
    let c = |i: usize| plan.position[i][k];
    Isometry3::from_parts(
        Translation3::new(c(0), c(1), c(2)),
        UnitQuaternion::from_quaternion(Quaternion::new(c(3), c(4), c(5), c(6))),
    )
}

/// Solves `plan` (Cartesian) from `seed` (joints near its first pose); `posture`, column-major
/// joints at the same samples, is the null-space reference (the previous solution where
/// absent). `subtask_of(k)` names the subtask of sample `k` for a refusal.
pub fn solve(
    plan: &Plan,
    seed: &[f64; 7],
    posture: Option<&[Vec<f64>]>,
    ik: &IkConfig,
    subtask_of: impl Fn(usize) -> SubtaskRef,
) -> Result<JointSetpoints, Refusal> {
    let limits = JointLimits::default();
    let n = plan.times.len();
    // Tracking stays local: a restart could land on another branch and make the arm jump. Once
    // the pose is met, the null-space pull toward the posture stops at 1 mrad steps rather
    // than 0.1 mrad: the next sample, seeded here, carries on pulling, so the posture is still
    // followed along the path, at a fraction of the iterations.
    let tracking = IkConfig {
        restarts: 0,
        nullspace_tolerance_rad: ik.nullspace_tolerance_rad.max(1e-3),
        ..*ik
    };
    let mut position: Vec<Vec<f64>> = (0..7).map(|_| Vec::with_capacity(n)).collect();
    let mut prev = *seed;
    for k in 0..n {
        let target = pose_at(plan, k);
        let reference: [f64; 7] = match posture {
            Some(p) => std::array::from_fn(|j| p[j][k]),
            None => prev,
        };
        let cfg = if k == 0 { ik } else { &tracking };
        let q = inverse(&target, &prev, &reference, &limits, cfg).map_err(|e| {
            let excess_m = match e {
                IkError::OutOfReach {
                    distance_m,
                    reach_m,
                } => distance_m - reach_m,
                IkError::WristOutOfReach {
                    distance_m,
                    min_m,
                    max_m,
                } => (distance_m - max_m).max(min_m - distance_m),
                IkError::Unreachable {
                    position_error_m, ..
                } => position_error_m,
                IkError::InvalidInput(_) => 0.0,
            };
            let at = target.translation.vector;
            Refusal::PathUnreachable {
                subtask: subtask_of(k),
                time_s: plan.times[k],
                excess_m,
                reason: format!(
                    "with the hand at ({:.3}, {:.3}, {:.3}) m, {e}",
                    at.x, at.y, at.z
                ),
            }
        })?;
        for (c, v) in position.iter_mut().zip(q) {
            c.push(v);
        }
        prev = q;
    }
    let velocity = position
        .iter()
        .map(|c| {
            (0..n)
                .map(|k| {
                    let (a, b) = (k.saturating_sub(1), (k + 1).min(n - 1));
                    if b == a {
                        0.0
                    } else {
                        (c[b] - c[a]) / (plan.times[b] - plan.times[a])
                    }
                })
                .collect()
        })
        .collect();
    Ok(JointSetpoints {
        names: (1..=7).map(|j| format!("j{j}")).collect(),
        position,
        velocity,
    })
}
