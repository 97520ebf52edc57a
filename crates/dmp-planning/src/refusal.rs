//! Why a plan is refused although the request is well formed: the robot cannot or must not do
//! it. Each refusal names the subtask, what is exceeded (the joint, or the object) and by how
//! much, and whether a longer duration would make the plan feasible, so that the clinician (or
//! the bridge) can act on it: move the glass, start elsewhere, or ask for that duration.

use serde::Serialize;
use thiserror::Error;

/// The subtask a refusal is about: its index (from 0) and its name (`subtask 2` for a task
/// without an activity).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SubtaskRef {
    pub index: usize,
    pub name: String,
}

impl std::fmt::Display for SubtaskRef {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "subtask {} ({})", self.index, self.name)
    }
}

/// A plan the robot cannot or must not execute.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum Refusal {
    /// No grasp of the object that the activity allows reaches it where it stands now.
    #[error("{subtask}: the {object} at ({:.3}, {:.3}, {:.3}) m cannot be grasped as the activity allows: {reason}. Move the {object} back towards where it was demonstrated.", position_m[0], position_m[1], position_m[2])]
    ObjectUnreachable {
        subtask: SubtaskRef,
        object: String,
        position_m: [f64; 3],
        /// The constraint that stands in the way: `turn` (the hand would have to turn further
        /// about the object's axis), `tilt` (the object would have to lean further) or `reach`
        /// (out of reach whatever the grasp).
        constraint: &'static str,
        /// By how much, in `excess_unit` (deg beyond the allowed turn or tilt, m out of reach).
        excess: f64,
        excess_unit: &'static str,
        reason: String,
    },
    /// Part of a Cartesian plan cannot be followed by the arm (inverse kinematics fails).
    #[error("{subtask}: at t = {time_s:.2} s the hand's path leaves the arm's workspace ({reason}); a longer duration does not change the path. Plan in joint space, or move the object or the start.")]
    PathUnreachable {
        subtask: SubtaskRef,
        time_s: f64,
        excess_m: f64,
        reason: String,
    },
    /// A joint would leave its position range. Slowing down does not help: a DMP keeps its
    /// path when its duration changes.
    #[error("{subtask}: at t = {time_s:.2} s joint {joint} would reach {value_deg:.1} deg, {excess_deg:.1} deg beyond its limit of +-{limit_deg:.0} deg. A longer duration keeps the same path; choose another start, or move the object.")]
    JointLimit {
        subtask: SubtaskRef,
        joint: usize,
        time_s: f64,
        value_deg: f64,
        limit_deg: f64,
        excess_deg: f64,
    },
    /// A joint would move or accelerate faster than its limit at the requested duration (a
    /// request that asked to be refused rather than slowed, `"on_too_fast": "refuse"`).
    #[error("{subtask}: at t = {time_s:.2} s joint {joint} would {} at {value:.0} {unit}, {excess:.0} {unit} over its limit of {limit:.0} {unit} with the plan lasting {duration_s:.2} s. {}", if *unit == ACCELERATION_UNIT { "accelerate" } else { "move" }, feasible(*feasible_duration_s))]
    TooFast {
        subtask: SubtaskRef,
        joint: usize,
        time_s: f64,
        /// The joint's speed (deg/s) or acceleration (deg/s²).
        value: f64,
        limit: f64,
        excess: f64,
        /// [`VELOCITY_UNIT`] or [`ACCELERATION_UNIT`].
        unit: &'static str,
        duration_s: f64,
        feasible_duration_s: Option<f64>,
    },
}

/// Unit of a velocity refusal's figures.
pub const VELOCITY_UNIT: &str = "deg/s";
/// Unit of an acceleration refusal's figures.
pub const ACCELERATION_UNIT: &str = "deg/s^2";

fn feasible(d: Option<f64>) -> String {
    match d {
        Some(d) => format!("A duration of {d:.1} s is within every limit."),
        None => "No duration up to an hour is within every limit.".into(),
    }
}

/// The machine-readable part of a refusal, added to the problem document (RFC 9457 extension
/// members).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RefusalFields {
    pub subtask: usize,
    pub subtask_name: String,
    /// 1-based joint number, for joint refusals.
    pub joint: Option<usize>,
    /// The object, for an unreachable object.
    pub object: Option<String>,
    /// For an unreachable object, the activity's constraint that stands in the way: `turn`,
    /// `tilt` or `reach`.
    pub constraint: Option<&'static str>,
    /// How much is exceeded, in `excess_unit`.
    pub excess: f64,
    pub excess_unit: &'static str,
    /// Seconds from the plan's start.
    pub time_s: Option<f64>,
    /// A total duration that is within every limit, if one exists.
    pub feasible_duration_s: Option<f64>,
}

impl Refusal {
    /// The stable problem code.
    pub fn code(&self) -> &'static str {
        match self {
            Refusal::ObjectUnreachable { .. } => "object_unreachable",
            Refusal::PathUnreachable { .. } => "path_unreachable",
            Refusal::JointLimit { .. } => "plan_outside_joint_limits",
            Refusal::TooFast { .. } => "plan_too_fast",
        }
    }

    pub fn subtask(&self) -> &SubtaskRef {
        match self {
            Refusal::ObjectUnreachable { subtask, .. }
            | Refusal::PathUnreachable { subtask, .. }
            | Refusal::JointLimit { subtask, .. }
            | Refusal::TooFast { subtask, .. } => subtask,
        }
    }

    pub fn fields(&self) -> RefusalFields {
        let s = self.subtask();
        let mut f = RefusalFields {
            subtask: s.index,
            subtask_name: s.name.clone(),
            joint: None,
            object: None,
            constraint: None,
            excess: 0.0,
            excess_unit: "m",
            time_s: None,
            feasible_duration_s: None,
        };
        match self {
            Refusal::ObjectUnreachable {
                object,
                constraint,
                excess,
                excess_unit,
                ..
            } => {
                f.object = Some(object.clone());
                f.constraint = Some(constraint);
                f.excess = *excess;
                f.excess_unit = excess_unit;
            }
            Refusal::PathUnreachable {
                time_s, excess_m, ..
            } => {
                f.excess = *excess_m;
                f.time_s = Some(*time_s);
            }
            Refusal::JointLimit {
                joint,
                time_s,
                excess_deg,
                ..
            } => {
                f.joint = Some(*joint);
                f.excess = *excess_deg;
                f.excess_unit = "deg";
                f.time_s = Some(*time_s);
            }
            Refusal::TooFast {
                joint,
                time_s,
                excess,
                unit,
                feasible_duration_s,
                ..
            } => {
                f.joint = Some(*joint);
                f.excess = *excess;
                f.excess_unit = unit;
                f.time_s = Some(*time_s);
                f.feasible_duration_s = *feasible_duration_s;
            }
        }
        f
    }
}
