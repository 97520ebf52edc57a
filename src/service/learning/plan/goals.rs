//! Goals of an activity's subtasks for the objects where they stand now, in the plan's space.
//!
//! A Cartesian plan takes each subtask's target pose as its goal. A joint plan needs joints: a
//! goal that moved with its object gets them from inverse kinematics of the moved pose, seeded
//! at the joints the demonstration ended that subtask in and pulled toward them in the arm's
//! null space, so the patient's posture (the elbow's height, the wrist's turn) carries over; a
//! fixed goal keeps the demonstrated joints.

use super::request::pose_row;
use crate::activities::{ActivityBinding, Target};
use crate::dmp::Pose;
use crate::kinematics::{inverse, IkConfig, IkError, JointLimits};
use crate::service::learning::refusal::{Refusal, SubtaskRef};

/// The refusal for a target the arm cannot reach.
fn unreachable(binding: &ActivityBinding, index: usize, target: &Target, e: IkError) -> Refusal {
    let (excess_m, reason) = match &e {
        IkError::OutOfReach {
            distance_m,
            reach_m,
        } => (
            distance_m - reach_m,
            format!(
                "the hand would be {distance_m:.3} m from the shoulder, {:.3} m beyond the arm's reach of {reach_m:.3} m",
                distance_m - reach_m
            ),
        ),
        IkError::WristOutOfReach {
            distance_m,
            min_m,
            max_m,
        } => {
            let by = if distance_m > max_m {
                distance_m - max_m
            } else {
                min_m - distance_m
            };
            (
                by,
                format!(
                    "the wrist would be {distance_m:.3} m from the shoulder; the elbow allows {min_m:.3}-{max_m:.3} m ({by:.3} m outside)"
                ),
            )
        }
        IkError::Unreachable {
            position_error_m, ..
        } => (
            *position_error_m,
            format!(
                "the joint limits keep the hand {:.1} mm from its goal at best",
                position_error_m * 1e3
            ),
        ),
        IkError::InvalidInput(m) => (0.0, m.clone()),
    };
    let p = target.object_position.unwrap_or_else(|| {
        target.pose.translation.vector - binding.subtasks[index].offset.unwrap_or_default()
    });
    Refusal::ObjectUnreachable {
        subtask: SubtaskRef {
            index,
            name: binding.subtasks[index].name.clone(),
        },
        object: target.object.clone().unwrap_or_default(),
        position_m: [p.x, p.y, p.z],
        excess_m,
        reason,
    }
}

/// Joint goals: inverse kinematics of every moved target (`None` keeps the recorded goal).
pub fn joint_goals(
    binding: &ActivityBinding,
    targets: &[Target],
    ik: &IkConfig,
) -> Result<Vec<Option<Vec<f64>>>, Refusal> {
    let limits = JointLimits::default();
    targets
        .iter()
        .enumerate()
        .map(|(i, t)| {
            if !t.moved {
                return Ok(None);
            }
            let demonstrated = binding.subtasks[i].goal_joints;
            inverse(&t.pose, &demonstrated, &demonstrated, &limits, ik)
                .map(|q| Some(q.to_vec()))
                .map_err(|e| unreachable(binding, i, t, e))
        })
        .collect()
}

/// Cartesian goals: every target pose, as `x, y, z, qw, qx, qy, qz`.
pub fn cartesian_goals(targets: &[Target]) -> Vec<Option<Vec<f64>>> {
    targets
        .iter()
        .map(|t| {
            Some(
                pose_row(&Pose {
                    position: t.pose.translation.vector,
                    orientation: t.pose.rotation,
                })
                .to_vec(),
            )
        })
        .collect()
}
