//! A shooting planner over capsule-track's own physics, tried for issue 33's yardstick: where
//! the linear model of [`CapsuleMpc`] misjudges the floor's contacts, it plans on MuJoCo itself.
//! Not a `--policy` yet: at these settings it tracks worse than [`CapsuleMpc`] in the glass box
//! and no better on a stomach (results/paper000-capsule, "Shooting over the env's own
//! physics"); `PLANNER=shooting cargo run --release --example capsule_mpc` runs it.
//!
//! It knows what [`CapsuleMpc`] knows (the observation's true pose, velocity and currents; the
//! coil model, the magnet, the floor) and uses it through [`CapsulePhysics`], a copy of the
//! env's physics set to the state the observation shows. Each control step it simulates
//! candidate sequences of current changes over `horizon` steps, each change inside the slew
//! limit's box, and commands the first step of the cheapest (predictive sampling):
//! - the linear plan of [`CapsuleMpc`], the last step's best plan shifted by one step, and
//!   holding the currents;
//! - `samples` perturbations of the best of those: a Gaussian change per coil held over the
//!   horizon plus one per step, of `noise` slew steps, clipped to the box.
//!
//! The cost of a sequence is the sum over its steps of (‖p − p′‖ / pos_tol_m)² +
//! (‖w − w′‖ / ang_tol_rad)² + (‖v − v′‖ speed_weight_s / pos_tol_m)² (horizontal), the desired pose p′, w′ carried ahead at the observation's
//! desired velocity v′ and axis rate, plus a small cost on the currents.

use nalgebra::{Rotation3, Unit, Vector3};
use rand::Rng;
use rand_distr::StandardNormal;

use crate::control::capsule_mpc::{CapsuleMpc, MpcSettings, Plant};
use crate::envs::capsule_track::coils::{Currents, N_COILS};
use crate::envs::capsule_track::physics::{CapsulePhysics, CapsuleState};
use crate::envs::capsule_track::stomach::WORKSPACE_Z_M;
use crate::envs::capsule_track::CapsuleTrackConfig;
use crate::rng::{seeded_rng, EnvRng};
use crate::Result;

/// The planner's settings (defaults as results/paper000-capsule measured them).
#[derive(Clone, Debug)]
pub struct ShootingSettings {
    /// Steps simulated ahead (default 5: 1 s at 5 Hz).
    pub horizon: usize,
    /// Perturbed sequences simulated per control step, beside the three nominal ones
    /// (default 16).
    pub samples: usize,
    /// Standard deviation of the perturbations, in slew steps (default 0.5).
    pub noise: f64,
    /// Position error that costs 1 (m; default 3 mm, the criterion's).
    pub pos_tol_m: f64,
    /// Axis error that costs 1 (rad; default 0.05, the criterion's).
    pub ang_tol_rad: f64,
    /// Cost of a current of the saturation, per step (default 0.01).
    pub current_weight: f64,
    /// Cost of the horizontal speed error, per position error (s; default 0.2): the capsule is
    /// to arrive moving at the desired speed, not through it.
    pub speed_weight_s: f64,
    /// The linear plan's changes are tried scaled by each of these (default 1 only).
    pub scales: Vec<f64>,
    /// The linear planner whose plan is the first nominal sequence.
    pub linear: MpcSettings,
}

impl Default for ShootingSettings {
    fn default() -> Self {
        ShootingSettings {
            horizon: 5,
            samples: 16,
            noise: 0.5,
            pos_tol_m: 0.003,
            ang_tol_rad: 0.05,
            current_weight: 0.01,
            speed_weight_s: 0.2,
            scales: vec![1.0],
            linear: MpcSettings::default(),
        }
    }
}

/// The desired pose carried ahead from an observation row.
struct Desired {
    p: Vector3<f64>,
    v: Vector3<f64>,
    w: Vector3<f64>,
    omega: Vector3<f64>,
}

impl Desired {
    fn from_observation(o: &[f32]) -> Desired {
        let v3 = |k: usize| Vector3::new(f64::from(o[k]), f64::from(o[k + 1]), f64::from(o[k + 2]));
        let w = v3(18).try_normalize(1e-12).unwrap_or(Vector3::x());
        Desired {
            p: v3(12) * 0.01 + Vector3::new(0.0, 0.0, WORKSPACE_Z_M),
            v: v3(15) * 0.01,
            w,
            omega: w.cross(&v3(21)),
        }
    }

    fn at(&self, t: f64) -> (Vector3<f64>, Vector3<f64>) {
        let angle = self.omega.norm() * t;
        let w = if angle < 1e-12 {
            self.w
        } else {
            Rotation3::from_axis_angle(&Unit::new_normalize(self.omega), angle) * self.w
        };
        (self.p + self.v * t, w)
    }
}

/// The planner of one env row.
pub struct CapsuleShooting {
    physics: CapsulePhysics,
    linear: CapsuleMpc,
    settings: ShootingSettings,
    slew_step_a: f64,
    dt_s: f64,
    best: Vec<Currents>,
    rng: EnvRng,
}

impl CapsuleShooting {
    /// A planner for envs of `config`.
    ///
    /// # Errors
    /// Those of [`CapsulePhysics::new`].
    pub fn new(config: &CapsuleTrackConfig, settings: ShootingSettings) -> Result<CapsuleShooting> {
        let physics = CapsulePhysics::new(config)?;
        let plant = Plant::new(config, physics.stomach().clone());
        Ok(CapsuleShooting {
            physics,
            linear: CapsuleMpc::new(plant, settings.linear.clone()),
            slew_step_a: config.slew_rate_a_s / config.control_hz,
            dt_s: 1.0 / config.control_hz,
            settings,
            best: Vec::new(),
            rng: seeded_rng(0),
        })
    }

    /// Forgets the last episode (its plan and what the linear planner learned).
    pub fn reset(&mut self) {
        self.linear.reset();
        self.best.clear();
        self.rng = seeded_rng(0);
    }

    /// The currents (A) to command after one observation row.
    pub fn next_currents(&mut self, obs: &[f32]) -> Currents {
        let max = self.physics.max_current_a();
        let state = CapsuleState::from_observation(obs, max);
        let desired = Desired::from_observation(obs);
        let h = self.settings.horizon.max(1);
        self.linear.next_currents(obs);
        let fit = |mut plan: Vec<Currents>| {
            plan.resize(h, Currents::zeros());
            plan
        };
        let mut shifted = self.best.clone();
        if !shifted.is_empty() {
            shifted.remove(0);
        }
        let linear = self.linear.planned_changes();
        let mut nominals = vec![fit(shifted), fit(Vec::new())];
        for &k in &self.settings.scales {
            nominals.push(fit(linear.iter().map(|u| u * k).collect()));
        }
        let (mut best, mut best_cost) = (Vec::new(), f64::INFINITY);
        for plan in nominals {
            let plan = self.clip(&state.currents, plan);
            let cost = self.cost(&state, &desired, &plan);
            if cost < best_cost {
                (best, best_cost) = (plan, cost);
            }
        }
        let nominal = best.clone();
        let sigma = self.settings.noise * self.slew_step_a;
        for _ in 0..self.settings.samples {
            let held: [f64; N_COILS] = std::array::from_fn(|_| self.rng.sample::<f64, _>(StandardNormal) * sigma);
            let plan: Vec<Currents> = nominal
                .iter()
                .map(|u| {
                    Currents::from_fn(|q, _| u[q] + held[q] + self.rng.sample::<f64, _>(StandardNormal) * sigma * 0.5)
                })
                .collect();
            let plan = self.clip(&state.currents, plan);
            let cost = self.cost(&state, &desired, &plan);
            if cost < best_cost {
                (best, best_cost) = (plan, cost);
            }
        }
        let next = state.currents + best[0];
        self.best = best;
        next
    }

    /// `plan`'s changes kept inside the slew limit's box and the currents inside the
    /// saturation.
    fn clip(&self, start: &Currents, plan: Vec<Currents>) -> Vec<Currents> {
        let (s, max) = (self.slew_step_a, self.physics.max_current_a());
        let mut at = *start;
        plan.into_iter()
            .map(|u| {
                let u = Currents::from_fn(|q, _| u[q].clamp(-s, s).clamp(-max - at[q], max - at[q]));
                at += u;
                u
            })
            .collect()
    }

    /// The cost of `plan` from `state` on the copy of the physics.
    fn cost(&mut self, state: &CapsuleState, desired: &Desired, plan: &[Currents]) -> f64 {
        let s = &self.settings;
        self.physics.set_state(state);
        let mut at = state.currents;
        let mut cost = 0.0;
        for (k, u) in plan.iter().enumerate() {
            at += u;
            if !self.physics.step(&at) {
                return f64::INFINITY;
            }
            let (p, w) = self.physics.pose();
            let (pd, wd) = desired.at(self.dt_s * (k + 1) as f64);
            let (v, _) = self.physics.velocity();
            cost += ((p - pd).norm() / s.pos_tol_m).powi(2) + ((w - wd).norm() / s.ang_tol_rad).powi(2);
            cost += ((v - desired.v).xy().norm() * s.speed_weight_s / s.pos_tol_m).powi(2);
            cost += s.current_weight * (at / self.physics.max_current_a()).norm_squared();
        }
        cost
    }
}
