//! Geometric Jacobian of the flange in the base frame.
//!
//! Column `i` maps the rate of joint `i + 1` to the flange twist
//! `[v; ω]`: linear velocity of the flange origin (rows 0..3, m/s per rad/s)
//! followed by angular velocity (rows 3..6, rad/s per rad/s), both expressed
//! in the base frame. For a revolute joint with axis `z` through point `p`,
//! the column is `[z × (p_flange − p); z]`.
//!
//! The *geometric* (not analytic) Jacobian is used because its angular part
//! is a true angular velocity; the inverse kinematics measures orientation
//! error as a rotation vector in the base frame, which is consistent with it
//! to first order and free of Euler-angle singularities.

use nalgebra::{Isometry3, SMatrix, Vector3};

use super::forward::frames;
use super::JOINTS;

/// A 6×7 geometric Jacobian: rows linear x, y, z then angular x, y, z.
pub type Jacobian = SMatrix<f64, 6, JOINTS>;

/// Geometric Jacobian of the flange at joint angles `q` (rad), base frame.
pub fn jacobian(q: &[f64; JOINTS]) -> Jacobian {
    jacobian_from_frames(&frames(q))
}

/// Geometric Jacobian from precomputed frames (as returned by
/// [`frames`]), so that a caller needing both the pose and the Jacobian —
/// such as the IK loop — evaluates the chain only once.
pub fn jacobian_from_frames(frames: &[Isometry3<f64>; JOINTS + 1]) -> Jacobian {
    let p_end = frames[JOINTS].translation.vector;
    let mut j = Jacobian::zeros();
    for (i, frame) in frames[..JOINTS].iter().enumerate() {
        let z: Vector3<f64> = frame.rotation * Vector3::z();
        let lin = z.cross(&(p_end - frame.translation.vector));
        j.fixed_view_mut::<3, 1>(0, i).copy_from(&lin);
        j.fixed_view_mut::<3, 1>(3, i).copy_from(&z);
    }
    j
}

/// Yoshikawa manipulability `sqrt(det(J Jᵀ))`: zero at a singularity and a
/// convenient scalar measure of how far a configuration is from one.
pub fn manipulability(j: &Jacobian) -> f64 {
    (j * j.transpose()).determinant().max(0.0).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zero_configuration_columns() {
        // Arm straight up: joints 1, 3, 5, 7 spin about the vertical line
        // through the flange and produce no linear velocity; the columns of
        // the collinear joints make J rank deficient.
        let j = jacobian(&[0.0; JOINTS]);
        for i in [0, 2, 4, 6] {
            assert!(j.fixed_view::<3, 1>(0, i).norm() < 1e-12);
            assert!((j[(5, i)] - 1.0).abs() < 1e-12);
        }
        // Joint 2 axis is -y through the shoulder: flange 0.868 m above it
        // moves in -x for positive q2.
        assert!((j[(0, 1)] + 0.868).abs() < 1e-12);
        assert!(manipulability(&j) < 1e-9);
        let q = [0.1, 0.5, -0.2, 1.0, 0.3, -0.8, 0.0];
        assert!(manipulability(&jacobian(&q)) > 1e-3);
    }
}
