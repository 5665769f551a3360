//! A receding-horizon controller for capsule-track on a linear programme (`--policy lp-mpc`;
//! issue 33 part 2): the programme of `tools/capsule_tracking_bound.py`, which bounds the
//! tracking error any controller can reach under the slew limit, solved again every step from
//! the observed state over the next `horizon` steps.
//!
//! Each 0.2 s step it solves, with Clarabel ([`SparseQp`]), over the next `horizon` steps:
//! - the currents of each step within saturation and one slew step of the last (the first
//!   from the actual currents);
//! - the field at each step's end within `cone` of the desired axis (led by the trail the
//!   capsule last showed behind the field) at `field_min` or more, softly: a shortfall costs
//!   `field_cost`;
//! - the coils' lift at most `max_lift` of the weight; sliding friction against the desired
//!   axial motion where there is one, static friction inside its cone where not;
//! - first-order motion along the capsule's axis (drag c, mass m) and across it (rolling:
//!   drag 2c, inertia 1.5 m) under the coils' force, taken as the mean over each step's
//!   current ramp, with the maps where the capsule is to be;
//! - gravity's pull along the rest-height slope ([`Plant::slope`]), linear about the desired
//!   path, and an optional learned disturbance (`observer_gain`, default off: it hurt).
//!
//! It minimises the mean L1 distance from the desired path over the horizon (mm) and commands
//! the first step. Unlike `--policy mpc` ([`CapsuleMpc`](super::capsule_mpc::CapsuleMpc)) it
//! lets the field's strength and the lift float, and it plans 3 s ahead instead of 1.2 s. Its
//! figures are in results/paper000-capsule ("How closely the slew limit lets any controller
//! track"); `cargo run --release --example capsule_lp_mpc` tunes it.

use nalgebra::{Vector2, Vector3};

use super::capsule_mpc::{just_reset, write_action, Plant, RestModel};
use super::sparse_qp::SparseQp;
use crate::envs::capsule_track::coils::{Currents, N_COILS};
use crate::envs::capsule_track::physics::{CapsulePhysics, CapsuleState};
use crate::envs::capsule_track::stomach::WORKSPACE_Z_M;
use crate::envs::capsule_track::{CapsuleTrackConfig, CAPSULE_MASS_KG, CAPSULE_RADIUS_M, OBS_SIZE};
use crate::eval::Actor;

/// The controller's settings (the defaults are what results/paper000-capsule measured).
#[derive(Clone, Debug)]
pub struct LpMpcSettings {
    /// Steps planned ahead (default 15: 3 s).
    pub horizon: usize,
    /// How far the field may point off the (led) desired axis, in each of two directions (rad;
    /// default 0.01).
    pub cone: f64,
    /// Weakest field (T; default 0.15 mT).
    pub field_min: f64,
    /// Largest lift, as a share of the weight (default 0.9).
    pub max_lift: f64,
    /// Smoothing of the field's lead over the desired axis (default 0.6; 0: none).
    pub lead_gain: f64,
    /// Share of the last step's velocity gap taken into the learned force (default 0: none).
    pub observer_gain: f64,
    /// Largest learned force (N; default 2 mN).
    pub max_learned_n: f64,
    /// Quadratic cost of a current, per A² (default 1e-3 mm-equivalents: it only keeps the
    /// solution unique).
    pub current_cost: f64,
    /// Cost of a field shortfall (below field_min, or outside the cone) of field_min, in mm of
    /// mean distance (default 1000).
    pub field_cost: f64,
    /// Re-plans per control step after simulating the plan's first step on a copy of the
    /// env's physics, as `--policy mpc` does ([`CapsuleLpMpc::checked_currents`]; default 0).
    pub checks: usize,
    /// Share of the simulated step's velocity gap each check takes up into the learned force
    /// (default 1).
    pub check_gain: f64,
    /// How the model rests the capsule on the relief (default [`RestModel::BottomLine`]).
    pub rest: RestModel,
}

impl Default for LpMpcSettings {
    fn default() -> Self {
        LpMpcSettings {
            horizon: 15,
            cone: 0.01,
            field_min: 1.5e-4,
            max_lift: 0.9,
            lead_gain: 0.6,
            observer_gain: 0.0,
            max_learned_n: 0.002,
            current_cost: 1e-3,
            field_cost: 1000.0,
            checks: 0,
            check_gain: 1.0,
            rest: RestModel::BottomLine,
        }
    }
}

/// `v` turned about `omega`'s direction by |omega| · t.
fn turned(v: &Vector3<f64>, omega: &Vector3<f64>, t: f64) -> Vector3<f64> {
    let angle = omega.norm() * t;
    if angle < 1e-12 {
        *v
    } else {
        nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(*omega), angle) * v
    }
}

/// Two unit vectors perpendicular to unit `w` and to each other.
fn perpendiculars(w: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let a = if w[2].abs() < 0.9 { Vector3::z() } else { Vector3::x() };
    let u = w.cross(&a).normalize();
    (u, w.cross(&u))
}

/// The receding-horizon controller of one env row.
#[derive(Clone, Debug)]
pub struct CapsuleLpMpc {
    plant: Plant,
    s: LpMpcSettings,
    learned: Vector2<f64>,
    lead: Vector3<f64>,
    /// The velocity the last plan predicted for the end of its first step.
    predicted: Option<Vector2<f64>>,
    /// The drags along and across the capsule's axis at the last step (N·s/m, with its axis).
    last_axes: Option<(Vector2<f64>, f64, f64)>,
    /// Control steps whose programme the solver did not solve (the currents were held).
    pub fails: usize,
}

impl CapsuleLpMpc {
    /// A controller for `plant`, resting the capsule on the relief as `s.rest` says.
    pub fn new(plant: Plant, s: LpMpcSettings) -> CapsuleLpMpc {
        CapsuleLpMpc {
            plant: Plant { rest: s.rest, ..plant },
            s,
            learned: Vector2::zeros(),
            lead: Vector3::zeros(),
            predicted: None,
            last_axes: None,
            fails: 0,
        }
    }

    /// Forgets the last episode (what it learned, the field's lead, its last prediction).
    pub fn reset(&mut self) {
        self.learned = Vector2::zeros();
        self.lead = Vector3::zeros();
        self.predicted = None;
        self.last_axes = None;
    }

    /// The currents (A) to command after one observation row: the first step of the
    /// programme's optimum, or the actual currents held when the solver fails.
    pub fn next_currents(&mut self, obs: &[f32]) -> Currents {
        let state = CapsuleState::from_observation(obs, self.plant.max_current_a);
        // Learn the disturbance from the last step's prediction.
        if let Some(pred) = self.predicted.take() {
            self.take_up(state.v.xy() - pred, self.s.observer_gain);
        }
        // The field's lead over the desired axis: the capsule's axis trails the field.
        let b_seen = self.plant.coils.field(&state.p, &state.currents);
        if b_seen.norm() > 0.5 * self.s.field_min {
            self.lead += (b_seen.normalize() - state.w - self.lead) * self.s.lead_gain;
        }
        self.solve(obs)
    }

    /// [`next_currents`](Self::next_currents), then `checks` times: the commanded step is
    /// simulated on `physics` from the observation's state, and the step is planned again
    /// ([`replan_after`](Self::replan_after)) with what the simulation showed.
    pub fn checked_currents(&mut self, obs: &[f32], physics: &mut CapsulePhysics) -> Currents {
        let state = CapsuleState::from_observation(obs, self.plant.max_current_a);
        let mut next = self.next_currents(obs);
        for _ in 0..self.s.checks {
            physics.set_state(&state);
            if !physics.step(&next) {
                break;
            }
            let (v, _) = physics.velocity();
            next = self.replan_after(obs, v.xy(), self.s.check_gain);
        }
        next
    }

    /// Plans this step again after a simulation of its first step from the same observation
    /// row ended at horizontal velocity `v_xy` (m/s): the learned force takes up `gain` of the
    /// force that would explain the gap to the plan's prediction. Returns the currents (A).
    pub fn replan_after(&mut self, obs: &[f32], v_xy: Vector2<f64>, gain: f64) -> Currents {
        if let Some(pred) = self.predicted.take() {
            self.take_up(v_xy - pred, gain);
        }
        self.solve(obs)
    }

    /// Adds `gain` of the force that explains a velocity gap (m/s) at the end of the last
    /// planned step to the learned force, on the axes that step planned along (capped).
    fn take_up(&mut self, gap: Vector2<f64>, gain: f64) {
        let Some((along, da, dc)) = self.last_axes else { return };
        let (dt, mass) = (self.plant.dt_s, CAPSULE_MASS_KG);
        let across = Vector2::new(-along[1], along[0]);
        let fa = da * gap.dot(&along) / (1.0 - (-dt * da / mass).exp());
        let fc = dc * gap.dot(&across) / (1.0 - (-dt * dc / (1.5 * mass)).exp());
        self.learned += (along * fa + across * fc) * gain;
        if self.learned.norm() > self.s.max_learned_n {
            self.learned *= self.s.max_learned_n / self.learned.norm();
        }
    }

    /// Solves the programme from one observation row (with the lead and learned force as
    /// they stand) and returns its first step's currents, or the actual ones when it fails.
    fn solve(&mut self, obs: &[f32]) -> Currents {
        let pl = &self.plant;
        let s = &self.s;
        let state = CapsuleState::from_observation(obs, pl.max_current_a);
        let v3 = |k: usize| Vector3::new(f64::from(obs[k]), f64::from(obs[k + 1]), f64::from(obs[k + 2]));
        let pd = v3(12) * 0.01 + Vector3::new(0.0, 0.0, WORKSPACE_Z_M);
        let vd = v3(15).xy() * 0.01;
        let wd = v3(18).normalize();
        let omega = wd.cross(&v3(21));
        let (dt, mass, mg) = (pl.dt_s, CAPSULE_MASS_KG, CAPSULE_MASS_KG * 9.81);
        let (c, mu) = (pl.stomach.params.linear_damping, pl.stomach.params.friction);
        let i0 = state.currents;
        let h = s.horizon;
        let mut lp = SparseQp::default();
        let cur: Vec<Vec<usize>> = (0..h).map(|_| lp.vars(N_COILS, 0.0)).collect();
        let beta: Vec<usize> = (0..h).map(|_| lp.var(0.0)).collect();
        let gamma: Vec<Vec<usize>> = (0..h).map(|_| lp.vars(2, 0.0)).collect();
        let fric: Vec<usize> = (0..h).map(|_| lp.var(0.0)).collect();
        let e: Vec<Vec<usize>> = (0..=h).map(|_| lp.vars(2, 0.0)).collect();
        let u: Vec<Vec<usize>> = (0..=h).map(|_| lp.vars(2, 0.0)).collect();
        // Objective in mm: the mean over the horizon of |e_x| + |e_y|.
        let a: Vec<Vec<usize>> = (0..h).map(|_| lp.vars(2, 1e3 / h as f64)).collect();
        for row in &cur {
            for &v in row {
                lp.p_diag[v] = s.current_cost;
            }
        }
        let e0 = state.p.xy() - pd.xy();
        let u0 = state.v.xy() - vd;
        for d in 0..2 {
            lp.eq.push((vec![(e[0][d], 1.0)], e0[d]));
            lp.eq.push((vec![(u[0][d], 1.0)], u0[d]));
        }
        let mut first_axes = None;
        for k in 0..h {
            // The field at the step's end, the force over the step (maps at its middle).
            let t_end = dt * (k + 1) as f64;
            let t_mid = dt * (k as f64 + 0.5);
            let w_end = (turned(&wd, &omega, t_end) + self.lead).normalize();
            let w_mid = turned(&wd, &omega, t_mid);
            // The pull is linear about the desired path; the coils' maps are taken where the
            // capsule is to be (from where it is, at the desired velocity): with currents of
            // amperes, their field changes over millimetres.
            let at = |t: f64, w: &Vector3<f64>| {
                let p = pd.xy() + vd * t;
                let along = if w.xy().norm() > 1e-6 { w.xy().normalize() } else { Vector2::x() };
                let q = state.p.xy() + vd * t;
                (p, along, Vector3::new(q[0], q[1], WORKSPACE_Z_M + pl.rest_height(&q, &along) + CAPSULE_RADIUS_M))
            };
            let (_, _, p_end) = at(t_end, &w_end);
            let (p_mid, along, p3_mid) = at(t_mid, &w_mid);
            let across = Vector2::new(-along[1], along[0]);
            let unit = |q: usize| Currents::from_fn(|i, _| f64::from(u8::from(i == q)));
            let field: Vec<Vector3<f64>> = (0..N_COILS).map(|q| pl.coils.field(&p_end, &unit(q))).collect();
            let map = pl.coils.wrench_map(&p3_mid, &(w_mid * pl.moment_am2));
            let pull_at = |p: &Vector2<f64>| -pl.slope(p, &along) * mg;
            let pull = pull_at(&p_mid);
            let de = 0.001;
            let gx =
                (pull_at(&(p_mid + Vector2::new(de, 0.0))) - pull_at(&(p_mid - Vector2::new(de, 0.0)))) / (2.0 * de);
            let gy =
                (pull_at(&(p_mid + Vector2::new(0.0, de))) - pull_at(&(p_mid - Vector2::new(0.0, de)))) / (2.0 * de);
            // Field: B(I_k) = β w + γ₁ p₁ + γ₂ p₂, |γ| ≤ cone β, β ≥ field_min.
            let (p1, p2) = perpendiculars(&w_end);
            for r in 0..3 {
                let mut terms: Vec<(usize, f64)> =
                    (0..N_COILS).map(|q| (cur[k][q], field[q][r] / s.field_min)).collect();
                terms.push((beta[k], -w_end[r] / s.field_min));
                terms.push((gamma[k][0], -p1[r] / s.field_min));
                terms.push((gamma[k][1], -p2[r] / s.field_min));
                lp.eq.push((terms, 0.0));
            }
            // Softly: a shortfall σ ≥ 0 (T) costs `field_cost` mm per field_min.
            let sigma = lp.var(s.field_cost / s.field_min);
            lp.le.push((vec![(sigma, -1.0)], 0.0));
            lp.le.push((vec![(beta[k], -1.0), (sigma, -1.0)], -s.field_min));
            for &g in &gamma[k] {
                lp.le.push((vec![(g, 1.0), (beta[k], -s.cone), (sigma, -1.0)], 0.0));
                lp.le.push((vec![(g, -1.0), (beta[k], -s.cone), (sigma, -1.0)], 0.0));
            }
            // Currents: saturation and slew (the first from the actual currents).
            for q in 0..N_COILS {
                lp.bound(cur[k][q], -pl.max_current_a, pl.max_current_a);
                if k == 0 {
                    lp.bound(cur[0][q], i0[q] - pl.slew_step_a, i0[q] + pl.slew_step_a);
                } else {
                    lp.le.push((vec![(cur[k][q], 1.0), (cur[k - 1][q], -1.0)], pl.slew_step_a));
                    lp.le.push((vec![(cur[k][q], -1.0), (cur[k - 1][q], 1.0)], pl.slew_step_a));
                }
            }
            // The mean current over the step's ramp: (I_{k-1} + I_k) / 2, I_{-1} the actual.
            let mean_terms = |g: &dyn Fn(usize) -> f64| -> (Vec<(usize, f64)>, f64) {
                let mut terms: Vec<(usize, f64)> = (0..N_COILS).map(|q| (cur[k][q], 0.5 * g(q))).collect();
                let mut c0 = 0.0;
                for q in 0..N_COILS {
                    if k == 0 {
                        c0 += 0.5 * g(q) * i0[q];
                    } else {
                        terms.push((cur[k - 1][q], 0.5 * g(q)));
                    }
                }
                (terms, c0)
            };
            // Lift at most max_lift of the weight; friction.
            let (lift, lift0) = mean_terms(&|q| map[(2, q)]);
            lp.le.push((lift.clone(), s.max_lift * mg - lift0));
            let v_along = vd.dot(&along);
            if v_along.abs() > 5e-4 {
                let sign = v_along.signum();
                let mut terms: Vec<(usize, f64)> = lift.iter().map(|&(v, x)| (v, -sign * mu * x)).collect();
                terms.push((fric[k], 1.0));
                lp.eq.push((terms, -sign * mu * mg + sign * mu * lift0));
            } else {
                for sign in [1.0, -1.0] {
                    let mut terms: Vec<(usize, f64)> = lift.iter().map(|&(v, x)| (v, mu * x)).collect();
                    terms.push((fric[k], sign));
                    lp.le.push((terms, mu * mg - mu * lift0));
                }
            }
            // Motion along and across the axis.
            for (dir, drag, inertia, has_fric) in [(along, c, mass, true), (across, 2.0 * c, 1.5 * mass, false)] {
                let tau = inertia / drag;
                let alpha = (-dt / tau).exp();
                // The steady speed along dir: (F·dir I + pull·dir (1 − F_z/mg) + dpull e + f + learned) / drag.
                let (mut terms, mut c0) = mean_terms(&|q| {
                    (map[(0, q)] * dir[0] + map[(1, q)] * dir[1] - pull.dot(&dir) * map[(2, q)] / mg) / drag
                });
                for i in 0..2 {
                    terms.push((e[k][i], (gx[i] * dir[0] + gy[i] * dir[1]) / drag));
                }
                if has_fric {
                    terms.push((fric[k], 1.0 / drag));
                }
                c0 += (pull.dot(&dir) + self.learned.dot(&dir)) / drag;
                let vdd = vd.dot(&dir);
                let mut row: Vec<(usize, f64)> = (0..2).map(|i| (u[k + 1][i], dir[i])).collect();
                row.extend((0..2).map(|i| (u[k][i], -alpha * dir[i])));
                row.extend(terms.iter().map(|&(v, x)| (v, -(1.0 - alpha) * x)));
                lp.eq.push((row, -vdd + alpha * vdd + (1.0 - alpha) * c0));
                let g = tau * (1.0 - alpha);
                let mut row: Vec<(usize, f64)> = (0..2).map(|i| (e[k + 1][i], dir[i])).collect();
                row.extend((0..2).map(|i| (e[k][i], -dir[i])));
                row.extend((0..2).map(|i| (u[k][i], -g * dir[i])));
                row.extend(terms.iter().map(|&(v, x)| (v, -(dt - g) * x)));
                lp.eq.push((row, -vdd * dt + (dt - g) * c0 + g * vdd));
            }
            if k == 0 {
                first_axes = Some((along, c, 2.0 * c));
            }
        }
        for k in 1..=h {
            for i in 0..2 {
                lp.le.push((vec![(e[k][i], 1.0), (a[k - 1][i], -1.0)], 0.0));
                lp.le.push((vec![(e[k][i], -1.0), (a[k - 1][i], -1.0)], 0.0));
            }
        }
        match lp.solve(100) {
            Some(x) => {
                self.predicted = Some(vd + Vector2::new(x[u[1][0]], x[u[1][1]]));
                self.last_axes = first_axes;
                Currents::from_fn(|q, _| x[cur[0][q]])
            }
            None => {
                self.fails += 1;
                i0
            }
        }
    }
}

impl LpMpcSettings {
    /// Sets the field `name` (as spelled in the struct) to `value`.
    ///
    /// # Errors
    /// An unknown name, or a value the field cannot take (a horizon under 1, a negative cost
    /// or bound, a lift share outside [0, 1)).
    pub fn set(&mut self, name: &str, value: f64) -> Result<(), String> {
        let field = match name {
            "horizon" => {
                if !(1.0..=100.0).contains(&value) || value.fract() != 0.0 {
                    return Err(format!("horizon is a whole number of steps in 1..=100, not {value}"));
                }
                self.horizon = value as usize;
                return Ok(());
            }
            "cone" => &mut self.cone,
            "field_min" => &mut self.field_min,
            "max_lift" => {
                if !(0.0..1.0).contains(&value) {
                    return Err(format!("max_lift is a share of the weight in [0, 1), not {value}"));
                }
                &mut self.max_lift
            }
            "lead_gain" => &mut self.lead_gain,
            "observer_gain" => &mut self.observer_gain,
            "max_learned_n" => &mut self.max_learned_n,
            "current_cost" => &mut self.current_cost,
            "field_cost" => &mut self.field_cost,
            "check_gain" => &mut self.check_gain,
            "swept" => {
                self.rest = if value == 0.0 { RestModel::BottomLine } else { RestModel::Swept };
                return Ok(());
            }
            "checks" => {
                if !(0.0..=10.0).contains(&value) || value.fract() != 0.0 {
                    return Err(format!("checks is a whole number in 0..=10, not {value}"));
                }
                self.checks = value as usize;
                return Ok(());
            }
            _ => return Err(format!("no setting {name}")),
        };
        if !(value.is_finite() && value >= 0.0) {
            return Err(format!("{name} is finite and ≥ 0, not {value}"));
        }
        *field = value;
        Ok(())
    }
}

/// `--policy lp-mpc`: one [`CapsuleLpMpc`] and one copy of the physics (for its checks) per env
/// row of the batch, for envs of one config.
pub struct LpMpcPolicy {
    config: CapsuleTrackConfig,
    settings: LpMpcSettings,
    rows: Vec<(CapsuleLpMpc, CapsulePhysics)>,
}

impl LpMpcPolicy {
    /// The policy for envs of `config`, with `settings`.
    ///
    /// # Errors
    /// Those of building the physics copy ([`CapsulePhysics::new`]), checked here once.
    pub fn new(config: &CapsuleTrackConfig, settings: LpMpcSettings) -> crate::Result<LpMpcPolicy> {
        let mut policy = LpMpcPolicy { config: config.clone(), settings, rows: Vec::new() };
        policy.add_row()?;
        Ok(policy)
    }

    fn add_row(&mut self) -> crate::Result<()> {
        let physics = CapsulePhysics::new(&self.config)?;
        let plant = Plant::new(&self.config, physics.stomach().clone());
        self.rows.push((CapsuleLpMpc::new(plant, self.settings.clone()), physics));
        Ok(())
    }
}

impl Actor for LpMpcPolicy {
    fn act(&mut self, obs: &[f32], actions: &mut [f32]) {
        let n = obs.len() / OBS_SIZE;
        while self.rows.len() < n {
            self.add_row().expect("built once in LpMpcPolicy::new");
        }
        for (i, (o, a)) in obs.chunks_exact(OBS_SIZE).zip(actions.chunks_exact_mut(N_COILS)).enumerate() {
            let (ctl, physics) = &mut self.rows[i];
            if just_reset(o) {
                ctl.reset();
            }
            write_action(&self.config, o, &ctl.checked_currents(o, physics), a);
        }
    }
}
