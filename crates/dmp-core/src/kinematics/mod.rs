//! Kinematics of the KUKA LWR 4+ (7-DoF, redundant) in pure `nalgebra`.
//!
//! The module is self-contained math: no I/O, no allocation in the
//! single-pose paths, SI units throughout (metres, radians, seconds).
//!
//! | file | contents |
//! | --- | --- |
//! | `limits.rs`, [`limits`] | [`JointLimits`] (position and velocity limits, LWR 4+ defaults) and [`LimitViolation`] |
//! | `forward.rs`, [`forward`](mod@forward) | DH parameters, [`forward()`], [`frames`], [`Pose`], [`pose_from_joints`] |
//! | `jacobian.rs`, [`jacobian`](mod@jacobian) | geometric 6×7 [`jacobian()`] in the base frame, [`manipulability`] |
//! | `inverse.rs`, [`inverse`](mod@inverse) | damped-least-squares IK with null-space posture control: [`inverse()`], [`inverse_path`] |
//!
//! Joint vectors are plain `[f64; JOINTS]` arrays, in axis order A1..A7.
//! Array indices are 0-based; human-readable messages number joints from 1,
//! like the robot's axis labels.

pub mod forward;
pub mod inverse;
pub mod jacobian;
pub mod limits;

/// Number of joints of the arm.
pub const JOINTS: usize = 7;

pub use forward::{
    dh_transform, forward, frames, pose_from_joints, shoulder_position, wrist_centre, Pose,
    DH_ALPHA_RAD, DH_D_M, FLANGE_M, FOREARM_M, MAX_REACH_M, SHOULDER_HEIGHT_M, UPPER_ARM_M,
};
pub use inverse::{
    check_reach, inverse, inverse_detailed, inverse_path, pose_error, wrist_range, IkConfig,
    IkError, IkProgress, IkRun, IkSolution, PathIkError,
};
pub use jacobian::{jacobian, jacobian_from_frames, manipulability, Jacobian};
pub use limits::{
    JointLimits, LimitViolation, LWR4_ACCELERATION_LIMITS_DEG_S2, LWR4_POSITION_LIMITS_DEG,
    LWR4_VELOCITY_LIMITS_ALT_DEG_S, LWR4_VELOCITY_LIMITS_DEG_S,
};
