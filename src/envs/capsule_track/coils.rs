//! Electromagnetic coils as point dipoles: the field, its analytic gradient, and the force and
//! torque on a permanent magnet — the actuation model of the capsule paper (`shared/papers/000…`),
//! with the authors' calibrated 9-coil data (`models/capsule/`).
//!
//! A dipole of moment M at r₀ makes, at p (r = p − r₀), B = k (3 r̂ (r̂·M) − M) / |r|³ with
//! k = μ0/4π = 1e-7 T·m/A. Its gradient ∂B_i/∂p_j = 3k/|r|⁵ [M_j r_i + M_i r_j + (r·M) δ_ij
//! − 5 (r·M) r_i r_j / |r|²] is symmetric and traceless (B is curl- and divergence-free in free
//! space). On a magnet of moment m: torque τ = m × B, force F = ∇(m·B) = (∂B/∂p)ᵀ m = (∂B/∂p) m.
//! Everything is linear in the coil currents.

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

use crate::{Error, Result};

/// μ0 / 4π (T·m/A).
pub const MU0_OVER_4PI: f64 = 1e-7;

/// Number of coils in the paper's array.
pub const N_COILS: usize = 9;

/// The coil currents (A), one per coil.
pub type Currents = SVector<f64, N_COILS>;

/// The field (T) at offset `r` (m) from a dipole of moment `m` (A·m²).
pub fn dipole_field(r: &Vector3<f64>, m: &Vector3<f64>) -> Vector3<f64> {
    let d = r.norm();
    let (r3, rm) = (d * d * d, r.dot(m) / (d * d));
    (r * (3.0 * rm) - m) * MU0_OVER_4PI / r3
}

/// The field gradient ∂B_i/∂p_j (T/m; row i, column j) at offset `r` from a dipole of moment
/// `m`.
pub fn dipole_field_gradient(r: &Vector3<f64>, m: &Vector3<f64>) -> Matrix3<f64> {
    let d2 = r.dot(r);
    let d5 = d2 * d2 * d2.sqrt();
    let rm = r.dot(m);
    let c = 3.0 * MU0_OVER_4PI / d5;
    Matrix3::from_fn(|i, j| {
        let delta = if i == j { rm } else { 0.0 };
        c * (m[j] * r[i] + m[i] * r[j] + delta - 5.0 * rm * r[i] * r[j] / d2)
    })
}

/// A coil array: dipole positions and the linear map from currents to dipole moments.
#[derive(Clone, Debug, PartialEq)]
pub struct CoilArray {
    /// Dipole positions (m).
    pub positions: [Vector3<f64>; N_COILS],
    /// Moment matrix: entry (3j + c, k) is component c of dipole j's moment per ampere in coil k
    /// (A·m²/A).
    pub moment_matrix: SMatrix<f64, { 3 * N_COILS }, N_COILS>,
}

fn parse_table(text: &str, what: &str) -> Result<Vec<Vec<f64>>> {
    text.lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            l.split_whitespace()
                .map(|v| {
                    v.parse::<f64>().map_err(|e| Error::InvalidArgument(format!("{what}: {v:?} is not a number ({e})")))
                })
                .collect()
        })
        .collect()
}

impl CoilArray {
    /// Parses the two tables (whitespace-separated): positions 3 × 9, moment matrix 27 × 9.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] for malformed tables or tables of other sizes.
    pub fn from_tables(positions: &str, moment_matrix: &str) -> Result<Self> {
        let p = parse_table(positions, "coil positions")?;
        let mm = parse_table(moment_matrix, "moment matrix")?;
        if p.len() != 3 || p.iter().any(|r| r.len() != N_COILS) {
            return Err(Error::InvalidArgument(format!("coil positions must be 3 rows of {N_COILS} values")));
        }
        if mm.len() != 3 * N_COILS || mm.iter().any(|r| r.len() != N_COILS) {
            return Err(Error::InvalidArgument(format!("the moment matrix must be {} × {N_COILS}", 3 * N_COILS)));
        }
        Ok(CoilArray {
            positions: std::array::from_fn(|j| Vector3::new(p[0][j], p[1][j], p[2][j])),
            moment_matrix: SMatrix::from_fn(|r, k| mm[r][k]),
        })
    }

    /// The paper's calibrated 9-coil array (models/capsule/, compiled in).
    pub fn paper() -> Self {
        Self::from_tables(
            include_str!("../../../models/capsule/coil_positions_m.txt"),
            include_str!("../../../models/capsule/coil_moment_matrix_Am2_per_A.txt"),
        )
        .expect("the committed coil tables are well formed")
    }

    /// Dipole j's moment (A·m²) for `currents` (A).
    pub fn moment(&self, j: usize, currents: &Currents) -> Vector3<f64> {
        self.moment_matrix.fixed_rows::<3>(3 * j) * currents
    }

    /// The field (T) at `p` (m) for `currents` (A).
    pub fn field(&self, p: &Vector3<f64>, currents: &Currents) -> Vector3<f64> {
        let mut b = Vector3::zeros();
        for (j, r0) in self.positions.iter().enumerate() {
            b += dipole_field(&(p - r0), &self.moment(j, currents));
        }
        b
    }

    /// Force (N) and torque (N·m) on a magnet of moment `m` (A·m²) at `p` (m).
    pub fn wrench(&self, p: &Vector3<f64>, m: &Vector3<f64>, currents: &Currents) -> (Vector3<f64>, Vector3<f64>) {
        let (_, force, torque) = self.field_and_wrench(p, m, currents);
        (force, torque)
    }

    /// The field (T) at `p` with the force (N) and torque (N·m) on a magnet of moment `m`
    /// there, each dipole's moment computed once.
    pub fn field_and_wrench(
        &self,
        p: &Vector3<f64>,
        m: &Vector3<f64>,
        currents: &Currents,
    ) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
        let (mut b, mut g) = (Vector3::zeros(), Matrix3::zeros());
        for (j, r0) in self.positions.iter().enumerate() {
            let (r, mj) = (p - r0, self.moment(j, currents));
            b += dipole_field(&r, &mj);
            g += dipole_field_gradient(&r, &mj);
        }
        // F = (∂B/∂p)ᵀ m: the gradient is symmetric in exact arithmetic, the transpose is the
        // definition.
        (b, g.tr_mul(m), m.cross(&b))
    }

    /// The 6 × 9 map from currents to (force, torque) on a magnet of moment `m` at `p`: column
    /// k is the wrench of 1 A in coil k.
    pub fn wrench_map(&self, p: &Vector3<f64>, m: &Vector3<f64>) -> SMatrix<f64, 6, N_COILS> {
        let mut map = SMatrix::<f64, 6, N_COILS>::zeros();
        for k in 0..N_COILS {
            let (f, t) = self.wrench(p, m, &Currents::from_fn(|i, _| if i == k { 1.0 } else { 0.0 }));
            map.fixed_view_mut::<3, 1>(0, k).copy_from(&f);
            map.fixed_view_mut::<3, 1>(3, k).copy_from(&t);
        }
        map
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_dipole_on_and_off_axis_matches_the_textbook_field() {
        let m = Vector3::new(0.0, 0.0, 2.0);
        // On the axis: B = k·2m/z³ along the moment.
        let b = dipole_field(&Vector3::new(0.0, 0.0, 0.1), &m);
        assert!((b[2] - MU0_OVER_4PI * 2.0 * 2.0 / 1e-3).abs() < 1e-12 && b[0] == 0.0 && b[1] == 0.0);
        // In the equatorial plane: B = −k·m/r³.
        let b = dipole_field(&Vector3::new(0.2, 0.0, 0.0), &m);
        assert!((b[2] + MU0_OVER_4PI * 2.0 / 0.008).abs() < 1e-12);
    }

    #[test]
    fn the_gradient_is_symmetric_traceless_and_matches_finite_differences() {
        let (r, m) = (Vector3::new(0.03, -0.05, 0.12), Vector3::new(0.4, -1.0, 3.0));
        let g = dipole_field_gradient(&r, &m);
        assert!(g.trace().abs() < 1e-12, "div B = 0");
        assert!((g - g.transpose()).amax() < 1e-12, "curl B = 0");
        let h = 1e-6;
        for j in 0..3 {
            let (mut rp, mut rm) = (r, r);
            rp[j] += h;
            rm[j] -= h;
            let (bp, bm) = (dipole_field(&rp, &m), dipole_field(&rm, &m));
            for i in 0..3 {
                let fd = (bp[i] - bm[i]) / (2.0 * h);
                assert!((fd - g[(i, j)]).abs() < 1e-6 * g.amax());
            }
        }
    }
}
