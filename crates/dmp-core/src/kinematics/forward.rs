//! Forward kinematics of the KUKA LWR 4+ from standard Denavit-Hartenberg
//! parameters.
//!
//! # Convention
//!
//! Standard (distal) DH: the transform from frame `i-1` to frame `i` is
//!
//! ```text
//! T_i = Rot_z(theta_i) * Trans_z(d_i) * Trans_x(a_i) * Rot_x(alpha_i)
//! ```
//!
//! with `theta_i = q_i` (no joint offsets) and `a_i = 0` for every joint, so
//! each link is a pure translation along the previous joint axis followed by a
//! twist. Frame 0 is the robot base (z up, through axis A1); frame `i` for
//! `i = 1..=6` has its z axis along joint `i + 1`; frame 7 is the flange
//! (the tool mounting face, 0.078 m beyond the wrist centre).
//!
//! With these parameters the zero configuration is the arm pointing straight
//! up with the flange frame aligned with the base frame, and positive joint
//! angles follow the right-hand rule about each joint's z axis. The published
//! test vectors (e.g. `q2 = +90°` puts the flange at `(-0.868, 0, 0.3105)`)
//! are reproduced exactly by the parameters as given; no sign flips are
//! needed.
//!
//! All lengths are metres, all angles radians.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use std::f64::consts::FRAC_PI_2;
use std::sync::OnceLock;

use super::JOINTS;

/// Height of the shoulder (intersection of axes A1, A2, A3) above the base, m.
pub const SHOULDER_HEIGHT_M: f64 = 0.3105;
/// Shoulder-to-elbow distance (axis A2/A3 intersection to A4), m.
pub const UPPER_ARM_M: f64 = 0.40;
/// Elbow-to-wrist distance (axis A4 to the A5/A6/A7 intersection), m.
pub const FOREARM_M: f64 = 0.39;
/// Wrist-centre-to-flange distance along the last axis, m.
pub const FLANGE_M: f64 = 0.078;
/// Largest possible distance of the flange from the shoulder, m (arm fully
/// stretched). Anything further away can never be reached.
pub const MAX_REACH_M: f64 = UPPER_ARM_M + FOREARM_M + FLANGE_M;

/// DH link offsets `d_i` along the previous z axis, m.
pub const DH_D_M: [f64; JOINTS] = [
    SHOULDER_HEIGHT_M,
    0.0,
    UPPER_ARM_M,
    0.0,
    FOREARM_M,
    0.0,
    FLANGE_M,
];
/// DH link twists `alpha_i` about the new x axis, rad.
pub const DH_ALPHA_RAD: [f64; JOINTS] = [
    FRAC_PI_2, -FRAC_PI_2, -FRAC_PI_2, FRAC_PI_2, FRAC_PI_2, -FRAC_PI_2, 0.0,
];

/// The shoulder point in the base frame, `(0, 0, SHOULDER_HEIGHT_M)`.
///
/// Its position does not depend on the joint angles, which makes it the
/// natural centre for reachability checks.
pub fn shoulder_position() -> Vector3<f64> {
    Vector3::new(0.0, 0.0, SHOULDER_HEIGHT_M)
}

/// Single standard-DH transform with `a = 0`:
/// `Rot_z(theta) * Trans_z(d) * Rot_x(alpha)`.
///
/// `Rot_z` and `Trans_z` commute, so this is an isometry with translation
/// `(0, 0, d)` and rotation `Rot_z(theta) * Rot_x(alpha)`.
pub fn dh_transform(theta: f64, d: f64, alpha: f64) -> Isometry3<f64> {
    let rz = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), theta);
    let rx = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), alpha);
    Isometry3::from_parts(Translation3::new(0.0, 0.0, d), rz * rx)
}

/// `Rot_x(alpha_i)` of every link, which does not depend on the joints: computed once (by
/// [`dh_transform`]'s own expression, so the links below are its transforms to the bit), which
/// halves the sines and cosines of [`frames`] and [`forward`], evaluated at every iteration of
/// the inverse kinematics.
fn twists() -> &'static [UnitQuaternion<f64>; JOINTS] {
    static TWISTS: OnceLock<[UnitQuaternion<f64>; JOINTS]> = OnceLock::new();
    TWISTS.get_or_init(|| {
        std::array::from_fn(|i| {
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), DH_ALPHA_RAD[i])
        })
    })
}

/// Link `i`'s transform at joint angle `theta`: [`dh_transform`] with the link's `d` and
/// `alpha`.
fn link(i: usize, theta: f64) -> Isometry3<f64> {
    let rz = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), theta);
    Isometry3::from_parts(Translation3::new(0.0, 0.0, DH_D_M[i]), rz * twists()[i])
}

/// All frames of the chain expressed in the base frame.
///
/// Element 0 is the base (identity), element `i` is frame `i`; element
/// [`JOINTS`] is the flange. Joint `i + 1` (1-based) rotates about the z axis
/// of element `i` and passes through its origin, which is what the geometric
/// Jacobian needs.
pub fn frames(q: &[f64; JOINTS]) -> [Isometry3<f64>; JOINTS + 1] {
    let mut out = [Isometry3::identity(); JOINTS + 1];
    for i in 0..JOINTS {
        out[i + 1] = out[i] * link(i, q[i]);
    }
    out
}

/// Flange pose in the base frame for joint angles `q` (rad).
pub fn forward(q: &[f64; JOINTS]) -> Isometry3<f64> {
    let mut t = Isometry3::identity();
    for (i, theta) in q.iter().enumerate() {
        t *= link(i, *theta);
    }
    t
}

/// Wrist centre (intersection of axes A5, A6, A7) for a flange pose: the
/// flange position moved back by [`FLANGE_M`] along the flange z axis.
pub fn wrist_centre(flange: &Isometry3<f64>) -> Vector3<f64> {
    flange.translation.vector - flange.rotation * Vector3::new(0.0, 0.0, FLANGE_M)
}

/// A Cartesian pose in plain, serialisable form: position in metres and
/// orientation as a unit quaternion, both in the base frame.
///
/// This is the exchange format for stored or transmitted poses; computations
/// use [`Isometry3`], and the two convert losslessly.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Position of the flange origin in the base frame, m.
    pub position: Vector3<f64>,
    /// Orientation of the flange frame relative to the base frame.
    pub orientation: UnitQuaternion<f64>,
}

impl Pose {
    /// The pose as an isometry (rotation then translation).
    pub fn to_isometry(&self) -> Isometry3<f64> {
        Isometry3::from_parts(self.position.into(), self.orientation)
    }
}

impl From<Isometry3<f64>> for Pose {
    fn from(iso: Isometry3<f64>) -> Self {
        Self {
            position: iso.translation.vector,
            orientation: iso.rotation,
        }
    }
}

impl From<Pose> for Isometry3<f64> {
    fn from(p: Pose) -> Self {
        p.to_isometry()
    }
}

/// Flange pose for joint angles `q` as a [`Pose`].
pub fn pose_from_joints(q: &[f64; JOINTS]) -> Pose {
    forward(q).into()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_links_are_the_dh_transforms_to_the_bit() {
        for i in 0..JOINTS {
            for theta in [-2.9, -1.0, -0.1, 0.0, 0.3, 1.7, 2.9] {
                let (a, b) = (
                    link(i, theta),
                    dh_transform(theta, DH_D_M[i], DH_ALPHA_RAD[i]),
                );
                assert_eq!(a.rotation.coords, b.rotation.coords, "link {i} at {theta}");
                assert_eq!(a.translation.vector, b.translation.vector);
            }
        }
    }

    #[test]
    fn frames_end_at_forward() {
        let q = [0.1, -0.4, 0.7, 1.1, -0.3, 0.9, -1.2];
        let f = frames(&q);
        let t = forward(&q);
        assert!((f[JOINTS].translation.vector - t.translation.vector).norm() < 1e-12);
        assert!(f[JOINTS].rotation.angle_to(&t.rotation) < 1e-12);
        assert_eq!(f[0], Isometry3::identity());
    }

    #[test]
    fn shoulder_and_wrist_do_not_depend_on_shoulder_joints() {
        let q = [0.3, 0.8, -1.0, 1.2, 0.4, -0.7, 0.2];
        let f = frames(&q);
        assert!((f[1].translation.vector - shoulder_position()).norm() < 1e-12);
        assert!((f[2].translation.vector - shoulder_position()).norm() < 1e-12);
        // Wrist centre is frame 5 (and 6) origin.
        let w = wrist_centre(&forward(&q));
        assert!((f[5].translation.vector - w).norm() < 1e-12);
        assert!((f[6].translation.vector - w).norm() < 1e-12);
        // Shoulder-wrist distance depends on q4 only (law of cosines).
        let r = (w - shoulder_position()).norm();
        let expect =
            (UPPER_ARM_M.powi(2) + FOREARM_M.powi(2) + 2.0 * UPPER_ARM_M * FOREARM_M * q[3].cos())
                .sqrt();
        assert!((r - expect).abs() < 1e-12);
    }

    #[test]
    fn pose_round_trip() {
        let q = [0.2, 0.1, -0.3, 0.5, 0.0, -0.6, 1.0];
        let p = pose_from_joints(&q);
        let iso: Isometry3<f64> = p.into();
        assert!((iso.translation.vector - forward(&q).translation.vector).norm() < 1e-15);
        let json = serde_json::to_string(&p).unwrap();
        let back: Pose = serde_json::from_str(&json).unwrap();
        assert!((back.position - p.position).norm() < 1e-15);
        assert!(back.orientation.angle_to(&p.orientation) < 1e-12);
    }
}
