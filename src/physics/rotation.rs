//! Rotations as unit quaternions `[w, x, y, z]` (MuJoCo's convention) and row-major 3×3 matrices.

/// A 3-vector.
pub type V3 = [f64; 3];
/// A unit quaternion w, x, y, z.
pub type Quat = [f64; 4];
/// A row-major 3×3 matrix.
pub type M3 = [f64; 9];

/// The identity rotation.
pub const IDENTITY: Quat = [1.0, 0.0, 0.0, 0.0];

/// a + b.
pub fn add(a: V3, b: V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
/// a − b.
pub fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
/// s·a.
pub fn scale(a: V3, s: f64) -> V3 {
    [a[0] * s, a[1] * s, a[2] * s]
}
/// a · b.
pub fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
/// a × b.
pub fn cross(a: V3, b: V3) -> V3 {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}
/// ‖a‖.
pub fn norm(a: V3) -> f64 {
    dot(a, a).sqrt()
}
/// a / ‖a‖, or `fallback` when a is (nearly) zero.
pub fn normalize_or(a: V3, fallback: V3) -> V3 {
    let n = norm(a);
    if n > 1e-12 {
        scale(a, 1.0 / n)
    } else {
        fallback
    }
}

/// Hamilton product a ⊗ b (apply b, then a).
pub fn qmul(a: Quat, b: Quat) -> Quat {
    [
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    ]
}
/// The inverse of a unit quaternion.
pub fn qconj(q: Quat) -> Quat {
    [q[0], -q[1], -q[2], -q[3]]
}
/// q / ‖q‖.
pub fn qnormalize(q: Quat) -> Quat {
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    [q[0] / n, q[1] / n, q[2] / n, q[3] / n]
}
/// The rotation by angle ‖v‖ about v (a rotation vector), as a quaternion.
pub fn qexp(v: V3) -> Quat {
    let angle = norm(v);
    if angle < 1e-12 {
        return qnormalize([1.0, 0.5 * v[0], 0.5 * v[1], 0.5 * v[2]]);
    }
    let s = (0.5 * angle).sin() / angle;
    [(0.5 * angle).cos(), v[0] * s, v[1] * s, v[2] * s]
}
/// The rotation vector (axis × angle, angle in [0, π]) of a unit quaternion.
pub fn qlog(q: Quat) -> V3 {
    // q and −q are the same rotation: take the one with w ≥ 0 for the short way round.
    let q = if q[0] < 0.0 { [-q[0], -q[1], -q[2], -q[3]] } else { q };
    let s = (q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    if s < 1e-12 {
        return [2.0 * q[1], 2.0 * q[2], 2.0 * q[3]];
    }
    let angle = 2.0 * s.atan2(q[0]);
    [q[1] / s * angle, q[2] / s * angle, q[3] / s * angle]
}
/// Rotates v by q.
pub fn qrot(q: Quat, v: V3) -> V3 {
    mv(qmat(q), v)
}
/// The rotation matrix of q.
pub fn qmat(q: Quat) -> M3 {
    let [w, x, y, z] = q;
    [
        1.0 - 2.0 * (y * y + z * z),
        2.0 * (x * y - w * z),
        2.0 * (x * z + w * y),
        2.0 * (x * y + w * z),
        1.0 - 2.0 * (x * x + z * z),
        2.0 * (y * z - w * x),
        2.0 * (x * z - w * y),
        2.0 * (y * z + w * x),
        1.0 - 2.0 * (x * x + y * y),
    ]
}
/// The quaternion of a rotation matrix (Shepperd's method).
pub fn mat_to_quat(m: M3) -> Quat {
    let t = m[0] + m[4] + m[8];
    let q = if t > 0.0 {
        let s = (t + 1.0).sqrt() * 2.0;
        [0.25 * s, (m[7] - m[5]) / s, (m[2] - m[6]) / s, (m[3] - m[1]) / s]
    } else if m[0] > m[4] && m[0] > m[8] {
        let s = (1.0 + m[0] - m[4] - m[8]).sqrt() * 2.0;
        [(m[7] - m[5]) / s, 0.25 * s, (m[1] + m[3]) / s, (m[2] + m[6]) / s]
    } else if m[4] > m[8] {
        let s = (1.0 + m[4] - m[0] - m[8]).sqrt() * 2.0;
        [(m[2] - m[6]) / s, (m[1] + m[3]) / s, 0.25 * s, (m[5] + m[7]) / s]
    } else {
        let s = (1.0 + m[8] - m[0] - m[4]).sqrt() * 2.0;
        [(m[3] - m[1]) / s, (m[2] + m[6]) / s, (m[5] + m[7]) / s, 0.25 * s]
    };
    qnormalize(q)
}
/// The matrix with columns x, y, z.
pub fn from_columns(x: V3, y: V3, z: V3) -> M3 {
    [x[0], y[0], z[0], x[1], y[1], z[1], x[2], y[2], z[2]]
}
/// m · v.
pub fn mv(m: M3, v: V3) -> V3 {
    [
        m[0] * v[0] + m[1] * v[1] + m[2] * v[2],
        m[3] * v[0] + m[4] * v[1] + m[5] * v[2],
        m[6] * v[0] + m[7] * v[1] + m[8] * v[2],
    ]
}
/// mᵀ · v.
pub fn mtv(m: M3, v: V3) -> V3 {
    [
        m[0] * v[0] + m[3] * v[1] + m[6] * v[2],
        m[1] * v[0] + m[4] * v[1] + m[7] * v[2],
        m[2] * v[0] + m[5] * v[1] + m[8] * v[2],
    ]
}

/// a · b.
pub fn mul3(a: M3, b: M3) -> M3 {
    std::array::from_fn(|k| {
        let (i, j) = (k / 3, k % 3);
        a[3 * i] * b[j] + a[3 * i + 1] * b[3 + j] + a[3 * i + 2] * b[6 + j]
    })
}
/// mᵀ.
pub fn transpose(m: M3) -> M3 {
    [m[0], m[3], m[6], m[1], m[4], m[7], m[2], m[5], m[8]]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: &[f64], b: &[f64], tol: f64) -> bool {
        a.iter().zip(b).all(|(x, y)| (x - y).abs() < tol)
    }

    #[test]
    fn exp_and_log_are_inverse_and_match_a_known_rotation() {
        let v = [0.3, -1.1, 0.7];
        assert!(close(&qlog(qexp(v)), &v, 1e-12));
        // 90° about z takes x to y.
        let q = qexp([0.0, 0.0, std::f64::consts::FRAC_PI_2]);
        assert!(close(&qrot(q, [1.0, 0.0, 0.0]), &[0.0, 1.0, 0.0], 1e-12));
        assert!(close(&mat_to_quat(qmat(q)), &q, 1e-12));
    }

    #[test]
    fn composition_and_inverse() {
        let a = qexp([0.2, 0.5, -0.3]);
        let b = qexp([-1.0, 0.1, 0.4]);
        let v = [0.4, -2.0, 1.5];
        assert!(close(&qrot(qmul(a, b), v), &qrot(a, qrot(b, v)), 1e-12));
        assert!(close(&qmul(a, qconj(a)), &IDENTITY, 1e-12));
        assert!(close(&mtv(qmat(a), qrot(a, v)), &v, 1e-12));
        assert!(close(&mul3(qmat(a), qmat(b)), &qmat(qmul(a, b)), 1e-12));
        assert!(close(&mul3(qmat(a), transpose(qmat(a))), &qmat(IDENTITY), 1e-12));
        let m = qmat(a);
        assert!(close(&from_columns([m[0], m[3], m[6]], [m[1], m[4], m[7]], [m[2], m[5], m[8]]), &m, 1e-15));
    }
}
