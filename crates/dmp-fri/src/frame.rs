//! The wire's Cartesian frame: a row-major 3x4 matrix `[r11 r12 r13 x, r21 r22 r23 y,
//! r31 r32 r33 z]`, metres, position at indices 3, 7 and 11.

use super::wire::FRAME_DIM;
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion};

/// An isometry as a wire frame.
pub fn to_frame(iso: &Isometry3<f64>) -> [f32; FRAME_DIM] {
    let r = iso.rotation.to_rotation_matrix();
    let m = r.matrix();
    let t = iso.translation.vector;
    let mut out = [0f32; FRAME_DIM];
    for row in 0..3 {
        for col in 0..3 {
            out[row * 4 + col] = m[(row, col)] as f32;
        }
        out[row * 4 + 3] = t[row] as f32;
    }
    out
}

/// A wire frame as an isometry. The rotation part is re-orthonormalised (f32 rounding and
/// the element-wise offset sum make it slightly non-orthogonal).
pub fn from_frame(f: &[f32; FRAME_DIM]) -> Isometry3<f64> {
    let m = Matrix3::from_fn(|row, col| f64::from(f[row * 4 + col]));
    let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix(&m));
    Isometry3::from_parts(
        Translation3::new(f64::from(f[3]), f64::from(f[7]), f64::from(f[11])),
        rot,
    )
}

/// The position part, metres.
pub fn position(f: &[f32; FRAME_DIM]) -> [f64; 3] {
    [f64::from(f[3]), f64::from(f[7]), f64::from(f[11])]
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn frame_round_trip() {
        let iso = Isometry3::from_parts(
            Translation3::new(0.4, -0.2, 0.9),
            UnitQuaternion::from_euler_angles(0.3, -0.5, 1.1),
        );
        let f = to_frame(&iso);
        assert_eq!(position(&f), [0.4f32 as f64, -0.2f32 as f64, 0.9f32 as f64]);
        let back = from_frame(&f);
        assert!((back.translation.vector - iso.translation.vector).norm() < 1e-6);
        assert!(back.rotation.angle_to(&iso.rotation) < 1e-6);
        // Row-major: the first row is the image of x's first components.
        let x = iso.rotation * Vector3::x();
        assert!((f64::from(f[0]) - x[0]).abs() < 1e-6);
        assert!((f64::from(f[4]) - x[1]).abs() < 1e-6);
    }
}
