//! Why a live movement stopped ([`StopReason`]: the bridge shows it and ends the movement),
//! and why a program cannot be executed at all ([`LiveError`]).

use dmp_core::dmp::DmpError;
use dmp_core::kinematics::LimitViolation;
use thiserror::Error;

/// A program or a start that cannot be executed.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum LiveError {
    #[error(
        "live program version {found} is not known here; this executor reads version {supported}"
    )]
    UnknownVersion { found: u32, supported: u32 },
    #[error("the live program cannot be read: {0}")]
    Malformed(String),
    #[error(
        "the model was not learned as an activity (no objects were given with its demonstration)"
    )]
    NotAnActivity,
    #[error("subtask {index} has no Cartesian primitive (learn it with the cartesian space)")]
    NoCartesianPrimitive { index: usize },
    #[error("invalid live settings: {0}")]
    InvalidSettings(String),
    #[error("invalid start: {0}")]
    InvalidStart(String),
    #[error("the movement cannot start: {0}")]
    CannotStart(StopReason),
    #[error(transparent)]
    Dmp(#[from] DmpError),
}

/// Why a live movement stopped. The setpoint of the cycle that stopped is not given: the
/// bridge holds the last one it sent.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum StopReason {
    /// A moved object (or a subtask's goal) is where the hand cannot go.
    #[error("subtask {subtask} ({name}): the target for the {object} at ({x:.3}, {y:.3}, {z:.3}) m is out of reach: {detail}", x = position[0], y = position[1], z = position[2])]
    Unreachable {
        subtask: usize,
        name: String,
        object: String,
        position: [f64; 3],
        detail: String,
    },
    /// A fixed goal the arm cannot take.
    #[error("subtask {subtask} ({name}): its goal is out of reach: {detail}")]
    GoalUnreachable {
        subtask: usize,
        name: String,
        detail: String,
    },
    /// A setpoint would break a joint's position, velocity or acceleration limit.
    #[error("subtask {subtask} at {t:.3} s: {violation}")]
    Limit {
        subtask: usize,
        t: f64,
        violation: LimitViolation,
    },
    /// The cycle's inverse kinematics did not follow the hand's pose.
    #[error(
        "subtask {subtask} at {t:.3} s: the arm cannot follow the hand's path here ({detail})"
    )]
    TrackingLost {
        subtask: usize,
        t: f64,
        detail: String,
    },
    /// Held by the patient longer than the settings allow.
    #[error("held {held_s:.2} s, longer than the {limit_s:.2} s allowed")]
    HeldTooLong { held_s: f64, limit_s: f64 },
    /// A subtask did not come to rest on its goal within the time allowed past its duration.
    #[error("subtask {subtask} ({name}) did not settle on its goal: {distance_m:.4} m away after {overtime_s:.2} s past its duration")]
    NotSettled {
        subtask: usize,
        name: String,
        distance_m: f64,
        overtime_s: f64,
    },
    /// A measurement or an object update that cannot be used.
    #[error("invalid input: {0}")]
    InvalidInput(String),
}

impl StopReason {
    /// A stable code for the trace and the bridge's operator display.
    pub fn code(&self) -> &'static str {
        match self {
            StopReason::Unreachable { .. } => "target_unreachable",
            StopReason::GoalUnreachable { .. } => "goal_unreachable",
            StopReason::Limit { .. } => "joint_limit",
            StopReason::TrackingLost { .. } => "tracking_lost",
            StopReason::HeldTooLong { .. } => "held_too_long",
            StopReason::NotSettled { .. } => "not_settled",
            StopReason::InvalidInput(_) => "invalid_input",
        }
    }
}
