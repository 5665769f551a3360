//! Electromagnetic coils as point dipoles: the field, its analytic gradient, and the force and
//! torque on a permanent magnet — the actuation model of the capsule paper (`shared/papers/000…`),
//! with the authors' calibrated 9-coil data (`models/capsule/`).
//!
//! A dipole of moment M at r₀ makes, at p (r = p − r₀), B = k (3 r̂ (r̂·M) − M) / |r|³ with
//! k = μ0/4π = 1e-7 T·m/A. Its gradient ∂B_i/∂p_j = 3k/|r|⁵ [M_j r_i + M_i r_j + (r·M) δ_ij
//! − 5 (r·M) r_i r_j / |r|²] is symmetric and traceless (B is curl- and divergence-free in free
//! space). On a magnet of moment m: torque τ = m × B, force F = ∇(m·B) = (∂B/∂p)ᵀ m = (∂B/∂p) m.
//! Everything is linear in the coil currents.

use crate::physics::rotation::{cross, dot, norm, V3};
use crate::{Error, Result};

/// μ0 / 4π (T·m/A).
pub const MU0_OVER_4PI: f64 = 1e-7;

/// Number of coils in the paper's array.
pub const N_COILS: usize = 9;

/// The field (T) at offset `r` (m) from a dipole of moment `m` (A·m²).
pub fn dipole_field(r: V3, m: V3) -> V3 {
    let d = norm(r);
    let (r3, rm) = (d * d * d, dot(r, m) / (d * d));
    std::array::from_fn(|i| MU0_OVER_4PI * (3.0 * rm * r[i] - m[i]) / r3)
}

/// The field gradient ∂B_i/∂p_j (T/m, row-major 3×3) at offset `r` from a dipole of moment `m`.
pub fn dipole_field_gradient(r: V3, m: V3) -> [f64; 9] {
    let d2 = dot(r, r);
    let d5 = d2 * d2 * d2.sqrt();
    let rm = dot(r, m);
    let c = 3.0 * MU0_OVER_4PI / d5;
    std::array::from_fn(|k| {
        let (i, j) = (k / 3, k % 3);
        let delta = if i == j { rm } else { 0.0 };
        c * (m[j] * r[i] + m[i] * r[j] + delta - 5.0 * rm * r[i] * r[j] / d2)
    })
}

/// A coil array: dipole positions and the linear map from currents to dipole moments.
#[derive(Clone, Debug, PartialEq)]
pub struct CoilArray {
    /// Dipole positions (m).
    pub positions: Vec<V3>,
    /// Moment matrix: `moment_matrix[3j + c][k]` is component c of dipole j's moment per ampere
    /// in coil k (A·m²/A).
    pub moment_matrix: Vec<Vec<f64>>,
}

fn parse_table(text: &str, what: &str) -> Result<Vec<Vec<f64>>> {
    text.lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            l.split_whitespace()
                .map(|v| v.parse::<f64>().map_err(|e| Error::InvalidArgument(format!("{what}: {v:?} is not a number ({e})"))))
                .collect()
        })
        .collect()
}

impl CoilArray {
    /// Parses the two tables (whitespace-separated): positions 3 × n, moment matrix 3n × n.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] for malformed or inconsistent tables.
    pub fn from_tables(positions: &str, moment_matrix: &str) -> Result<Self> {
        let p = parse_table(positions, "coil positions")?;
        let mm = parse_table(moment_matrix, "moment matrix")?;
        let n = p.first().map_or(0, |r| r.len());
        if p.len() != 3 || p.iter().any(|r| r.len() != n) || n == 0 {
            return Err(Error::InvalidArgument("coil positions must be 3 rows of n values".into()));
        }
        if mm.len() != 3 * n || mm.iter().any(|r| r.len() != n) {
            return Err(Error::InvalidArgument(format!("the moment matrix must be {} × {n}", 3 * n)));
        }
        Ok(CoilArray { positions: (0..n).map(|j| [p[0][j], p[1][j], p[2][j]]).collect(), moment_matrix: mm })
    }

    /// The paper's calibrated 9-coil array (models/capsule/, compiled in).
    pub fn paper() -> Self {
        Self::from_tables(
            include_str!("../../../models/capsule/coil_positions_m.txt"),
            include_str!("../../../models/capsule/coil_moment_matrix_Am2_per_A.txt"),
        )
        .expect("the committed coil tables are well formed")
    }

    /// Number of coils (= dipoles).
    pub fn len(&self) -> usize {
        self.positions.len()
    }

    /// True for an empty array.
    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }

    /// Dipole j's moment (A·m²) for `currents` (A).
    pub fn moment(&self, j: usize, currents: &[f64]) -> V3 {
        std::array::from_fn(|c| self.moment_matrix[3 * j + c].iter().zip(currents).map(|(a, i)| a * i).sum())
    }

    /// The field (T) at `p` (m) for `currents` (A).
    pub fn field(&self, p: V3, currents: &[f64]) -> V3 {
        let mut b = [0.0; 3];
        for (j, r0) in self.positions.iter().enumerate() {
            let f = dipole_field([p[0] - r0[0], p[1] - r0[1], p[2] - r0[2]], self.moment(j, currents));
            for c in 0..3 {
                b[c] += f[c];
            }
        }
        b
    }

    /// The field gradient ∂B_i/∂p_j (T/m) at `p` for `currents`.
    pub fn field_gradient(&self, p: V3, currents: &[f64]) -> [f64; 9] {
        let mut g = [0.0; 9];
        for (j, r0) in self.positions.iter().enumerate() {
            let d = dipole_field_gradient([p[0] - r0[0], p[1] - r0[1], p[2] - r0[2]], self.moment(j, currents));
            for k in 0..9 {
                g[k] += d[k];
            }
        }
        g
    }

    /// Force (N) and torque (N·m) on a magnet of moment `m` (A·m²) at `p` (m).
    pub fn wrench(&self, p: V3, m: V3, currents: &[f64]) -> (V3, V3) {
        let (_, force, torque) = self.field_and_wrench(p, m, currents);
        (force, torque)
    }

    /// The field (T) at `p` with the force (N) and torque (N·m) on a magnet of moment `m`
    /// there, each dipole's moment computed once.
    pub fn field_and_wrench(&self, p: V3, m: V3, currents: &[f64]) -> (V3, V3, V3) {
        let (mut b, mut g) = ([0.0; 3], [0.0; 9]);
        for (j, r0) in self.positions.iter().enumerate() {
            let (r, mj) = ([p[0] - r0[0], p[1] - r0[1], p[2] - r0[2]], self.moment(j, currents));
            let (f, d) = (dipole_field(r, mj), dipole_field_gradient(r, mj));
            (0..3).for_each(|c| b[c] += f[c]);
            (0..9).for_each(|k| g[k] += d[k]);
        }
        let force = std::array::from_fn(|j| (0..3).map(|i| g[3 * i + j] * m[i]).sum());
        (b, force, cross(m, b))
    }

    /// The 6 × n map from currents to (force, torque) on a magnet of moment `m` at `p`: column k
    /// is the wrench of 1 A in coil k.
    pub fn wrench_map(&self, p: V3, m: V3) -> Vec<[f64; 6]> {
        (0..self.len())
            .map(|k| {
                let mut unit = vec![0.0; self.len()];
                unit[k] = 1.0;
                let (f, t) = self.wrench(p, m, &unit);
                [f[0], f[1], f[2], t[0], t[1], t[2]]
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_dipole_on_and_off_axis_matches_the_textbook_field() {
        let m = [0.0, 0.0, 2.0];
        // On the axis: B = k·2m/z³ along the moment.
        let b = dipole_field([0.0, 0.0, 0.1], m);
        assert!((b[2] - MU0_OVER_4PI * 2.0 * 2.0 / 1e-3).abs() < 1e-12 && b[0] == 0.0 && b[1] == 0.0);
        // In the equatorial plane: B = −k·m/r³.
        let b = dipole_field([0.2, 0.0, 0.0], m);
        assert!((b[2] + MU0_OVER_4PI * 2.0 / 0.008).abs() < 1e-12);
    }

    #[test]
    fn the_gradient_is_symmetric_traceless_and_matches_finite_differences() {
        let (r, m) = ([0.03, -0.05, 0.12], [0.4, -1.0, 3.0]);
        let g = dipole_field_gradient(r, m);
        assert!((g[0] + g[4] + g[8]).abs() < 1e-12, "div B = 0");
        for (a, b) in [(1, 3), (2, 6), (5, 7)] {
            assert!((g[a] - g[b]).abs() < 1e-12, "curl B = 0");
        }
        let h = 1e-6;
        for j in 0..3 {
            let (mut rp, mut rm) = (r, r);
            rp[j] += h;
            rm[j] -= h;
            let (bp, bm) = (dipole_field(rp, m), dipole_field(rm, m));
            for i in 0..3 {
                let fd = (bp[i] - bm[i]) / (2.0 * h);
                assert!((fd - g[3 * i + j]).abs() < 1e-6 * g.iter().map(|v| v.abs()).fold(0.0, f64::max));
            }
        }
    }
}
