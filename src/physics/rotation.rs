//! Rotations on nalgebra, read from and written to MuJoCo's arrays.
//!
//! MuJoCo stores a quaternion (qpos, xquat) as `[w, x, y, z]` and a rotation matrix (xmat,
//! site_xmat) row-major; nalgebra's `Quaternion` keeps `[x, y, z, w]` and its matrices are
//! column-major, so values cross over only through the functions here. The rest is nalgebra's
//! own: `UnitQuaternion::from_scaled_axis` (a rotation vector, axis × angle, to a quaternion) and
//! `UnitQuaternion::scaled_axis` (back, the short way round, angle in [0, π], computed with atan2
//! so small angles keep full precision), `UnitQuaternion::from_rotation_matrix` and
//! `to_rotation_matrix`. Avoid `Rotation3::angle`/`scaled_axis`: they take the acos of the trace,
//! which loses half the digits of small angles; go through [`quat_from_rotation`] instead.

use nalgebra::{Matrix3, Quaternion, Rotation3, UnitQuaternion, Vector3};

/// The first three values of `v` (a position or velocity in one of MuJoCo's arrays).
pub fn vec3(v: &[f64]) -> Vector3<f64> {
    Vector3::new(v[0], v[1], v[2])
}

/// MuJoCo's quaternion `[w, x, y, z]` (the first four values of `q`), taken as unit: MuJoCo keeps
/// the quaternions of free and ball joints normalised.
pub fn quat_from_mujoco(q: &[f64]) -> UnitQuaternion<f64> {
    UnitQuaternion::new_unchecked(Quaternion::new(q[0], q[1], q[2], q[3]))
}

/// A unit quaternion in MuJoCo's order `[w, x, y, z]`.
pub fn quat_to_mujoco(q: &UnitQuaternion<f64>) -> [f64; 4] {
    [q.w, q.i, q.j, q.k]
}

/// MuJoCo's row-major rotation matrix (the first nine values of `m`, e.g. a body's xmat).
pub fn rotation_from_mujoco(m: &[f64]) -> Rotation3<f64> {
    Rotation3::from_matrix_unchecked(Matrix3::from_row_slice(&m[..9]))
}

/// The rotation whose matrix has the columns `x`, `y`, `z` (a frame's axes; taken as orthonormal).
pub fn rotation_from_axes(x: Vector3<f64>, y: Vector3<f64>, z: Vector3<f64>) -> Rotation3<f64> {
    Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]))
}

/// The unit quaternion of a rotation matrix (Shepperd's method), renormalised: a product of
/// rotation matrices is orthonormal only to rounding.
pub fn quat_from_rotation(r: &Rotation3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::new_normalize(UnitQuaternion::from_rotation_matrix(r).into_inner())
}

/// The rotation vector (axis × angle, angle in [0, π]) of a rotation matrix.
pub fn rotation_vector(r: &Rotation3<f64>) -> Vector3<f64> {
    quat_from_rotation(r).scaled_axis()
}

#[cfg(test)]
mod tests {
    use std::f64::consts::FRAC_PI_2;

    use super::*;

    #[test]
    fn mujoco_order_and_a_known_rotation() {
        // 90° about z, MuJoCo order [w, x, y, z]: takes x to y.
        let h = FRAC_PI_2 / 2.0;
        let q = quat_from_mujoco(&[h.cos(), 0.0, 0.0, h.sin()]);
        assert!((q * Vector3::x() - Vector3::y()).norm() < 1e-15);
        assert_eq!(quat_to_mujoco(&q), [h.cos(), 0.0, 0.0, h.sin()]);
        // The same rotation as MuJoCo's row-major xmat [[0, −1, 0], [1, 0, 0], [0, 0, 1]].
        let m = [0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0];
        let r = rotation_from_mujoco(&m);
        assert!((r * Vector3::x() - Vector3::y()).norm() < 1e-15);
        assert!((quat_from_rotation(&r).angle_to(&q)) < 1e-15);
        assert_eq!(rotation_from_axes(Vector3::y(), -Vector3::x(), Vector3::z()), r);
    }

    #[test]
    fn rotation_vectors_round_trip_take_the_short_way_and_keep_small_angles() {
        let v = Vector3::new(0.3, -1.1, 0.7);
        let q = UnitQuaternion::from_scaled_axis(v);
        assert!((q.scaled_axis() - v).norm() < 1e-14);
        assert!((rotation_vector(&q.to_rotation_matrix()) - v).norm() < 1e-14);
        // −q is the same rotation: same rotation vector, not the 2π − θ one.
        let minus = UnitQuaternion::new_unchecked(-q.into_inner());
        assert!((minus.scaled_axis() - v).norm() < 1e-14);
        // A 1e-7 rad rotation keeps its digits (acos of the trace would give ~1e-9 relative).
        let tiny = Vector3::new(1e-7, -2e-7, 0.5e-7);
        let r = UnitQuaternion::from_scaled_axis(tiny).to_rotation_matrix();
        assert!((rotation_vector(&r) - tiny).norm() / tiny.norm() < 1e-9);
        assert_eq!(rotation_vector(&Rotation3::identity()), Vector3::zeros());
    }
}
