//! Magnetic localisation of the capsule from an array of three-axis Hall sensors, as in paper
//! 000's test set-up: 64 three-axis sensors above the workspace (section III.A, Fig. 4).
//!
//! Measurement model: each sensor reads the coils' field plus the capsule magnet's dipole field
//! plus white noise. The estimator subtracts the coils' field (the currents are known), then
//! fits a point dipole by separable least squares: for a trial position p the field is linear
//! in the moment m, so m(p) solves a 3 × 3 normal equation and only p is searched
//! (Levenberg–Marquardt on the 3 coordinates, finite-difference Jacobian), started from the
//! previous estimate. The sensor layout and noise are our design (the paper gives neither):
//! an 8 × 8 grid over the 30 × 20 cm workspace, 6 cm above its plane (clear of the stomach's
//! ≤ 4.5 cm relief), σ = 2 µT per axis — typical of a 3-axis Hall IC with averaging, against the
//! ~190 µT a 0.2 A·m² magnet makes 6 cm away.

use rand::Rng;
use rand_distr::StandardNormal;

use super::coils::{dipole_field, CoilArray, MU0_OVER_4PI};
use crate::physics::rotation::{add, norm, sub, V3};
use super::stomach::{WORKSPACE_HALF_M, WORKSPACE_Z_M};

/// Sensors per side of the grid.
pub const GRID: [usize; 2] = [8, 8];
/// Height of the sensor plane above the workspace plane (m).
pub const SENSOR_HEIGHT_M: f64 = 0.06;

/// The sensor array and the estimator's state.
#[derive(Clone, Debug)]
pub struct HallArray {
    /// Sensor positions (m, coil frame).
    pub sensors: Vec<V3>,
    /// Noise standard deviation per axis (T).
    pub noise_t: f64,
    estimate: Option<V3>,
}

/// One localisation result.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fix {
    /// Estimated magnet position (m).
    pub position: V3,
    /// Estimated dipole moment (A·m²); its direction is the capsule axis (up to sign, fixed by
    /// the magnet's known polarity).
    pub moment: V3,
    /// RMS residual over the sensor axes (T).
    pub rms_residual_t: f64,
}

impl HallArray {
    /// The 8 × 8 grid with noise `noise_t` (T per axis).
    pub fn new(noise_t: f64) -> HallArray {
        let mut sensors = Vec::with_capacity(GRID[0] * GRID[1]);
        for iy in 0..GRID[1] {
            for ix in 0..GRID[0] {
                let x = -WORKSPACE_HALF_M[0] + 2.0 * WORKSPACE_HALF_M[0] * ix as f64 / (GRID[0] - 1) as f64;
                let y = -WORKSPACE_HALF_M[1] + 2.0 * WORKSPACE_HALF_M[1] * iy as f64 / (GRID[1] - 1) as f64;
                sensors.push([x, y, WORKSPACE_Z_M + SENSOR_HEIGHT_M]);
            }
        }
        HallArray { sensors, noise_t, estimate: None }
    }

    /// Forgets the previous estimate (the next fix starts from `guess`).
    pub fn restart(&mut self, guess: V3) {
        self.estimate = Some(guess);
    }

    /// Simulated readings (T) for a magnet of moment `m` at `p` and the coils at `currents`.
    pub fn read(&self, coils: &CoilArray, currents: &[f64], p: V3, m: V3, rng: &mut impl Rng) -> Vec<V3> {
        self.sensors
            .iter()
            .map(|&s| {
                let b = add(coils.field(s, currents), dipole_field(sub(s, p), m));
                let mut noisy = b;
                for v in &mut noisy {
                    *v += self.noise_t * rng.sample::<f64, _>(StandardNormal);
                }
                noisy
            })
            .collect()
    }

    /// Best moment and squared residual for a trial position, given the magnet-only readings.
    fn fit_moment(&self, p: V3, b: &[V3]) -> (V3, f64) {
        // B_s = G_s m with G_s = μ0/4π (3 r̂ r̂ᵀ − I)/|r|³; normal equations (Σ GᵀG) m = Σ Gᵀ b.
        let mut ata = [[0.0f64; 3]; 3];
        let mut atb = [0.0f64; 3];
        let mut gs = Vec::with_capacity(self.sensors.len());
        for (s, bs) in self.sensors.iter().zip(b) {
            let r = sub(*s, p);
            let d = norm(r).max(1e-6);
            let u = [r[0] / d, r[1] / d, r[2] / d];
            let k = MU0_OVER_4PI / (d * d * d);
            let g: [[f64; 3]; 3] = std::array::from_fn(|i| std::array::from_fn(|j| k * (3.0 * u[i] * u[j] - if i == j { 1.0 } else { 0.0 })));
            for i in 0..3 {
                for j in 0..3 {
                    ata[i][j] += (0..3).map(|q| g[q][i] * g[q][j]).sum::<f64>();
                }
                atb[i] += (0..3).map(|q| g[q][i] * bs[q]).sum::<f64>();
            }
            gs.push(g);
        }
        let m = solve3(ata, atb);
        let mut sq = 0.0;
        for (g, bs) in gs.iter().zip(b) {
            for q in 0..3 {
                let pred = g[q][0] * m[0] + g[q][1] * m[1] + g[q][2] * m[2];
                sq += (pred - bs[q]).powi(2);
            }
        }
        (m, sq)
    }

    /// Localises the magnet from `readings` (as [`HallArray::read`] returns them) with the
    /// coils at `currents`.
    pub fn locate(&mut self, coils: &CoilArray, currents: &[f64], readings: &[V3]) -> Fix {
        let b: Vec<V3> = self.sensors.iter().zip(readings).map(|(&s, &r)| sub(r, coils.field(s, currents))).collect();
        let mut p = self.estimate.unwrap_or([0.0, 0.0, WORKSPACE_Z_M]);
        let (mut m, mut cost) = self.fit_moment(p, &b);
        let mut lambda = 1e-3;
        for _ in 0..30 {
            // Residual Jacobian by central differences would need 6 fits; the cost's gradient
            // and Gauss–Newton Hessian come from forward differences of the residual vector.
            let h = 1e-5;
            let r0 = self.residuals(p, m, &b);
            let mut jac = vec![[0.0f64; 3]; r0.len()];
            for k in 0..3 {
                let mut q = p;
                q[k] += h;
                let (mq, _) = self.fit_moment(q, &b);
                let rk = self.residuals(q, mq, &b);
                for (row, (a, c)) in jac.iter_mut().zip(rk.iter().zip(&r0)) {
                    row[k] = (a - c) / h;
                }
            }
            let mut jtj = [[0.0f64; 3]; 3];
            let mut jtr = [0.0f64; 3];
            for (row, r) in jac.iter().zip(&r0) {
                for i in 0..3 {
                    for j in 0..3 {
                        jtj[i][j] += row[i] * row[j];
                    }
                    jtr[i] += row[i] * r;
                }
            }
            let mut improved = false;
            for _ in 0..8 {
                let mut a = jtj;
                for (i, row) in a.iter_mut().enumerate() {
                    row[i] *= 1.0 + lambda;
                }
                let step = solve3(a, [-jtr[0], -jtr[1], -jtr[2]]);
                let q = [p[0] + step[0], p[1] + step[1], p[2] + step[2]];
                let (mq, cq) = self.fit_moment(q, &b);
                if cq < cost {
                    let small = norm(step) < 1e-7;
                    (p, m, cost) = (q, mq, cq);
                    lambda = (lambda * 0.3).max(1e-9);
                    improved = !small;
                    break;
                }
                lambda *= 10.0;
            }
            if !improved {
                break;
            }
        }
        self.estimate = Some(p);
        Fix { position: p, moment: m, rms_residual_t: (cost / (3 * b.len()) as f64).sqrt() }
    }

    fn residuals(&self, p: V3, m: V3, b: &[V3]) -> Vec<f64> {
        let mut r = Vec::with_capacity(3 * b.len());
        for (s, bs) in self.sensors.iter().zip(b) {
            let f = dipole_field(sub(*s, p), m);
            r.extend((0..3).map(|q| f[q] - bs[q]));
        }
        r
    }
}

/// Solves a 3 × 3 system by Cramer's rule (zero when singular).
fn solve3(a: [[f64; 3]; 3], b: [f64; 3]) -> V3 {
    let det = |m: [[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(a);
    if d.abs() < 1e-300 {
        return [0.0; 3];
    }
    std::array::from_fn(|k| {
        let mut m = a;
        for i in 0..3 {
            m[i][k] = b[i];
        }
        det(m) / d
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::seeded_rng;

    #[test]
    fn noiseless_readings_locate_the_magnet_exactly_and_noisy_ones_within_millimetres() {
        let coils = CoilArray::paper();
        let currents = [1.0, -2.0, 0.5, 3.0, 0.0, -1.0, 2.0, 0.3, -4.0];
        let p = [0.04, -0.03, WORKSPACE_Z_M + 0.01];
        let m = [0.17, 0.1, 0.02];
        let mut rng = seeded_rng(3);
        let mut exact = HallArray::new(0.0);
        exact.restart([0.0, 0.0, WORKSPACE_Z_M]);
        let fix = exact.locate(&coils, &currents, &exact.read(&coils, &currents, p, m, &mut rng));
        assert!(norm(sub(fix.position, p)) < 1e-6, "{:?}", fix.position);
        assert!(norm(sub(fix.moment, m)) < 1e-5, "{:?}", fix.moment);
        let mut noisy = HallArray::new(2e-6);
        noisy.restart([0.0, 0.0, WORKSPACE_Z_M]);
        let mut worst: f64 = 0.0;
        for _ in 0..20 {
            let fix = noisy.locate(&coils, &currents, &noisy.read(&coils, &currents, p, m, &mut rng));
            worst = worst.max(norm(sub(fix.position, p)));
        }
        assert!(worst < 3e-3 && worst > 1e-5, "worst position error {worst} m");
    }
}
