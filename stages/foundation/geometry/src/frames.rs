//! Frames and poses: `b_from_a` transforms in f64, stored as row-major 4x4 matrices.

use nalgebra::{Isometry3, Matrix3, Matrix4, Rotation3, Translation3, UnitQuaternion};

/// A rigid transform `b_from_a`.
pub type Pose = Isometry3<f64>;
/// A similarity `b_from_a` (uniform scale, then rotation, then translation).
pub type Similarity = nalgebra::Similarity3<f64>;

/// Row-major 4x4 of a rigid pose, the on-disk form of every `*_from_*` column.
pub fn pose_to_row_major(p: &Pose) -> [f64; 16] {
    matrix_to_row_major(&p.to_homogeneous())
}

/// Row-major 16 values of a 4x4 matrix (row 0 first).
pub fn matrix_to_row_major(m: &Matrix4<f64>) -> [f64; 16] {
    let mut out = [0.0; 16];
    for r in 0..4 {
        for c in 0..4 {
            out[r * 4 + c] = m[(r, c)];
        }
    }
    out
}

/// Inverse of [`pose_to_row_major`]; the rotation block is re-orthonormalised.
pub fn pose_from_row_major(m: &[f64; 16]) -> Pose {
    let r = Matrix3::new(m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10]);
    let rot = Rotation3::from_matrix(&r);
    Isometry3::from_parts(
        Translation3::new(m[3], m[7], m[11]),
        UnitQuaternion::from_rotation_matrix(&rot),
    )
}

/// A rotation whose columns are the given orthonormal axes (x, y, z of the new frame in the
/// old one).
pub fn rotation_from_axes(
    x: nalgebra::Vector3<f64>,
    y: nalgebra::Vector3<f64>,
    z: nalgebra::Vector3<f64>,
) -> UnitQuaternion<f64> {
    let m = Matrix3::from_columns(&[x, y, z]);
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn row_major_round_trip() {
        let p = Pose::from_parts(
            Translation3::new(1.0, -2.0, 0.5),
            UnitQuaternion::from_euler_angles(0.3, -0.2, 1.1),
        );
        let m = pose_to_row_major(&p);
        assert_eq!(m[3], 1.0);
        assert_eq!(m[7], -2.0);
        assert_eq!(m[15], 1.0);
        let q = pose_from_row_major(&m);
        assert!((q.translation.vector - p.translation.vector).norm() < 1e-12);
        assert!(q.rotation.angle_to(&p.rotation) < 1e-9);
        let _ = rotation_from_axes(Vector3::x(), Vector3::y(), Vector3::z());
    }
}
