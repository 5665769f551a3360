//! Magnetic localisation of the capsule from an array of three-axis Hall sensors, as in paper
//! 000's test set-up: 64 three-axis sensors above the workspace (section III.A, Fig. 4).
//!
//! Measurement model: each sensor reads the coils' field plus the capsule magnet's dipole field
//! plus white noise. The estimator subtracts the coils' field (the currents are known), then
//! fits a point dipole by separable least squares: for a trial position p the field is linear
//! in the moment m, so m(p) solves a 3 × 3 normal equation (Cholesky) and only p is searched
//! (Levenberg–Marquardt on the 3 coordinates, finite-difference Jacobian), started from the
//! previous estimate. The sensor layout and noise are our design (the paper gives neither):
//! an 8 × 8 grid over the 30 × 20 cm workspace, 6 cm above its plane (clear of the stomach's
//! ≤ 4.5 cm relief), σ = 2 µT per axis — typical of a 3-axis Hall IC with averaging, against the
//! ~190 µT a 0.2 A·m² magnet makes 6 cm away.

use nalgebra::{Matrix3, Vector3};
use rand::Rng;
use rand_distr::StandardNormal;

use super::coils::{dipole_field, CoilArray, Currents, MU0_OVER_4PI};
use super::stomach::{WORKSPACE_HALF_M, WORKSPACE_Z_M};

/// Sensors per side of the grid.
pub const GRID: [usize; 2] = [8, 8];
/// Number of sensors.
pub const N_SENSORS: usize = GRID[0] * GRID[1];
/// Height of the sensor plane above the workspace plane (m).
pub const SENSOR_HEIGHT_M: f64 = 0.06;

/// One three-axis value per sensor (T), in the order of [`HallArray::sensors`].
pub type Readings = [Vector3<f64>; N_SENSORS];

/// The sensor array and the estimator's state.
#[derive(Clone, Debug)]
pub struct HallArray {
    /// Sensor positions (m, coil frame): row by row of the grid, x fastest.
    pub sensors: [Vector3<f64>; N_SENSORS],
    /// Noise standard deviation per axis (T).
    pub noise_t: f64,
    estimate: Option<Vector3<f64>>,
}

/// One localisation result.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fix {
    /// Estimated magnet position (m).
    pub position: Vector3<f64>,
    /// Estimated dipole moment (A·m²); its direction is the capsule axis (up to sign, fixed by
    /// the magnet's known polarity).
    pub moment: Vector3<f64>,
    /// RMS residual over the sensor axes (T).
    pub rms_residual_t: f64,
}

/// The capsule's pose and rates as the observation reports them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseEstimate {
    /// Position (m, coil frame).
    pub position: Vector3<f64>,
    /// Unit magnet axis.
    pub axis: Vector3<f64>,
    /// Velocity (m/s).
    pub velocity: Vector3<f64>,
    /// Angular velocity (rad/s, world; about axes perpendicular to the magnet's for a Hall
    /// estimate).
    pub angular_velocity: Vector3<f64>,
}

impl Default for PoseEstimate {
    fn default() -> Self {
        PoseEstimate {
            position: Vector3::zeros(),
            axis: Vector3::x(),
            velocity: Vector3::zeros(),
            angular_velocity: Vector3::zeros(),
        }
    }
}

impl PoseEstimate {
    /// The estimate that follows this one with the next `fix`: its position, its unit moment as
    /// the axis (this axis for a vanishing moment), and the rates from the differences to this
    /// estimate over `dt` (zero without `dt`, at an episode's start).
    pub fn follow(&self, fix: &Fix, dt: Option<f64>) -> PoseEstimate {
        let n = fix.moment.norm();
        let axis = if n > 1e-9 { fix.moment * (1.0 / n) } else { self.axis };
        let (velocity, angular_velocity) = match dt {
            Some(dt) => ((fix.position - self.position) * (1.0 / dt), self.axis.cross(&axis) * (1.0 / dt)),
            None => (Vector3::zeros(), Vector3::zeros()),
        };
        PoseEstimate { position: fix.position, axis, velocity, angular_velocity }
    }
}

impl HallArray {
    /// The 8 × 8 grid with noise `noise_t` (T per axis).
    pub fn new(noise_t: f64) -> HallArray {
        let sensors = std::array::from_fn(|k| {
            let (ix, iy) = (k % GRID[0], k / GRID[0]);
            let x = -WORKSPACE_HALF_M[0] + 2.0 * WORKSPACE_HALF_M[0] * ix as f64 / (GRID[0] - 1) as f64;
            let y = -WORKSPACE_HALF_M[1] + 2.0 * WORKSPACE_HALF_M[1] * iy as f64 / (GRID[1] - 1) as f64;
            Vector3::new(x, y, WORKSPACE_Z_M + SENSOR_HEIGHT_M)
        });
        HallArray { sensors, noise_t, estimate: None }
    }

    /// The estimator's state: the position the next fix starts from (for snapshots).
    pub fn estimator_state(&self) -> Option<Vector3<f64>> {
        self.estimate
    }

    /// Restores [`HallArray::estimator_state`].
    pub fn set_estimator_state(&mut self, estimate: Option<Vector3<f64>>) {
        self.estimate = estimate;
    }

    /// Forgets the previous estimate (the next fix starts from `guess`).
    pub fn restart(&mut self, guess: Vector3<f64>) {
        self.estimate = Some(guess);
    }

    /// Simulated readings (T) for a magnet of moment `m` at `p` and the coils at `currents`.
    pub fn read(
        &self,
        coils: &CoilArray,
        currents: &Currents,
        p: &Vector3<f64>,
        m: &Vector3<f64>,
        rng: &mut impl Rng,
    ) -> Readings {
        let mut readings = [Vector3::zeros(); N_SENSORS];
        for (reading, s) in readings.iter_mut().zip(&self.sensors) {
            *reading = coils.field(s, currents) + dipole_field(&(s - p), m);
            for v in reading.iter_mut() {
                *v += self.noise_t * rng.sample::<f64, _>(StandardNormal);
            }
        }
        readings
    }

    /// Best moment and squared residual for a trial position, given the magnet-only readings.
    fn fit_moment(&self, p: &Vector3<f64>, b: &Readings) -> (Vector3<f64>, f64) {
        // B_s = G_s m with G_s = μ0/4π (3 r̂ r̂ᵀ − I)/|r|³; normal equations (Σ GᵀG) m = Σ Gᵀ b.
        let mut gs = [Matrix3::zeros(); N_SENSORS];
        let (mut ata, mut atb) = (Matrix3::zeros(), Vector3::zeros());
        for (g, (s, bs)) in gs.iter_mut().zip(self.sensors.iter().zip(b)) {
            let r = s - p;
            let d = r.norm().max(1e-6);
            let u = r / d;
            let k = MU0_OVER_4PI / (d * d * d);
            let gs = Matrix3::from_fn(|i, j| k * (3.0 * u[i] * u[j] - if i == j { 1.0 } else { 0.0 }));
            ata += gs.tr_mul(&gs);
            atb += gs.tr_mul(bs);
            *g = gs;
        }
        let m = solve_positive_definite(ata, &atb);
        let mut sq = 0.0;
        for (g, bs) in gs.iter().zip(b) {
            let e = g * m - bs;
            for q in 0..3 {
                sq += e[q] * e[q];
            }
        }
        (m, sq)
    }

    /// Localises the magnet from `readings` (as [`HallArray::read`] returns them) with the
    /// coils at `currents`.
    pub fn locate(&mut self, coils: &CoilArray, currents: &Currents, readings: &Readings) -> Fix {
        let b: Readings = std::array::from_fn(|k| readings[k] - coils.field(&self.sensors[k], currents));
        let mut p = self.estimate.unwrap_or(Vector3::new(0.0, 0.0, WORKSPACE_Z_M));
        let (mut m, mut cost) = self.fit_moment(&p, &b);
        let mut lambda = 1e-3;
        for _ in 0..30 {
            // Residual Jacobian by central differences would need 6 fits; the cost's gradient
            // and Gauss–Newton Hessian come from forward differences of the residual vector.
            let h = 1e-5;
            let r0 = self.residuals(&p, &m, &b);
            let shifted: [Readings; 3] = std::array::from_fn(|k| {
                let mut q = p;
                q[k] += h;
                let (mq, _) = self.fit_moment(&q, &b);
                self.residuals(&q, &mq, &b)
            });
            let (mut jtj, mut jtr) = (Matrix3::zeros(), Vector3::zeros());
            for (s, r) in r0.iter().enumerate() {
                for c in 0..3 {
                    let row = Vector3::from_fn(|k, _| (shifted[k][s][c] - r[c]) / h);
                    jtj += row * row.transpose();
                    jtr += row * r[c];
                }
            }
            let mut improved = false;
            for _ in 0..8 {
                let mut a = jtj;
                for i in 0..3 {
                    a[(i, i)] *= 1.0 + lambda;
                }
                let step = solve_positive_definite(a, &-jtr);
                let q = p + step;
                let (mq, cq) = self.fit_moment(&q, &b);
                if cq < cost {
                    let small = step.norm() < 1e-7;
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
        Fix { position: p, moment: m, rms_residual_t: (cost / (3 * N_SENSORS) as f64).sqrt() }
    }

    /// Model minus measurement at every sensor for a magnet of moment `m` at `p`.
    fn residuals(&self, p: &Vector3<f64>, m: &Vector3<f64>, b: &Readings) -> Readings {
        std::array::from_fn(|k| dipole_field(&(self.sensors[k] - p), m) - b[k])
    }
}

/// Solves `a x = b` for a symmetric positive definite `a` by Cholesky (zero when `a` is not
/// positive definite, e.g. singular).
fn solve_positive_definite(a: Matrix3<f64>, b: &Vector3<f64>) -> Vector3<f64> {
    a.cholesky().map_or_else(Vector3::zeros, |c| c.solve(b))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::seeded_rng;

    #[test]
    fn noiseless_readings_locate_the_magnet_exactly_and_noisy_ones_within_millimetres() {
        let coils = CoilArray::paper();
        let currents = Currents::from([1.0, -2.0, 0.5, 3.0, 0.0, -1.0, 2.0, 0.3, -4.0]);
        let p = Vector3::new(0.04, -0.03, WORKSPACE_Z_M + 0.01);
        let m = Vector3::new(0.17, 0.1, 0.02);
        let mut rng = seeded_rng(3);
        let mut exact = HallArray::new(0.0);
        exact.restart(Vector3::new(0.0, 0.0, WORKSPACE_Z_M));
        let fix = exact.locate(&coils, &currents, &exact.read(&coils, &currents, &p, &m, &mut rng));
        assert!((fix.position - p).norm() < 1e-6, "{:?}", fix.position);
        assert!((fix.moment - m).norm() < 1e-5, "{:?}", fix.moment);
        let mut noisy = HallArray::new(2e-6);
        noisy.restart(Vector3::new(0.0, 0.0, WORKSPACE_Z_M));
        let mut worst: f64 = 0.0;
        for _ in 0..20 {
            let fix = noisy.locate(&coils, &currents, &noisy.read(&coils, &currents, &p, &m, &mut rng));
            worst = worst.max((fix.position - p).norm());
        }
        assert!(worst < 3e-3 && worst > 1e-5, "worst position error {worst} m");
    }

    #[test]
    fn the_positive_definite_solve_inverts_a_known_system() {
        let a = Matrix3::new(4.0, 1.0, 0.5, 1.0, 3.0, 0.2, 0.5, 0.2, 2.0);
        let x = Vector3::new(0.3, -1.2, 2.5);
        assert!((solve_positive_definite(a, &(a * x)) - x).norm() < 1e-12);
        // Singular: no solution, zero.
        assert_eq!(solve_positive_definite(Matrix3::zeros(), &x), Vector3::zeros());
    }
}
