//! A slew-aware model-predictive controller for `capsule-track`, the yardstick of issue 33:
//! how close a controller that knows the model gets to the desired poses under the paper's
//! limits (5 A, 0.5 A/s, 5 Hz). `--policy mpc` in `eval`, `rollout` and `track`.
//!
//! It knows what a model-based controller may know: the capsule's pose and velocity (the
//! observation; exact under Optitrack), the coil array's dipole model, the magnet's moment,
//! the capsule's mass and the floor (its friction, drag and relief). Every control step it
//! plans the next `horizon` steps of current changes, each inside the slew limit's box, by
//! box-constrained least squares ([`box_qp`](super::qp::box_qp)), on a model linear in them:
//! - field and force are linear in the currents at a fixed pose (the dipole model); the force
//!   maps are taken where the capsule is to be at each step, with the magnet turned as the
//!   desired axis turns (the magnet follows the field in milliseconds);
//! - the horizontal motion is first order along the capsule's axes of each step: sliding along
//!   its axis (drag c, mass m, Coulomb friction μ(mg − F_z) against the commanded direction)
//!   and rolling across it (drag 2c, the translation's and the roll's; inertia 1.5 m, a solid
//!   cylinder's); gravity along the floor's slope; a disturbance force learned from the
//!   velocity each step ended at beside the one the plan predicted;
//! - when the plan does not want the capsule to move along its axis, it sticks, and the plan
//!   keeps the axial push inside the friction cone instead;
//! - the field is asked along the desired axis (leading it by the trail the capsule's axis
//!   last showed behind the field, smoothed) at a fixed strength `field_t`.
//!
//! Then it checks the plan on the env's own physics ([`CorrectedMpc`]): the plan's first step
//! is simulated on a copy of the env's MuJoCo scene set to the observation's state
//! ([`CapsulePhysics`](crate::envs::capsule_track::physics::CapsulePhysics)), the gap between
//! the velocity the simulation ends at and the plan's prediction goes into the learned
//! disturbance, and the plan is solved again (`corrections` times). That takes up, before the
//! step, what the linear model misses of the floor's contacts.
//!
//! The costs weigh the predicted position error per `pos_tol_m`, the speed error per
//! `pos_tol_m / speed_weight_s` and the field's direction error per `ang_tol_rad`, with small
//! costs on current changes and magnitudes. Its figures are in results/paper000-capsule
//! ("Model-predictive yardstick on v1").

mod corrected;
mod plan;
mod rest;

pub use crate::envs::capsule_track::rest::RestChord;
pub use corrected::CorrectedMpc;
pub use rest::RestModel;

use std::sync::Arc;

use nalgebra::{DVector, Vector2, Vector3};

use crate::envs::capsule_track::coils::{CoilArray, Currents, N_COILS};
use crate::envs::capsule_track::physics::CapsuleState;
use crate::envs::capsule_track::stomach::{Stomach, WORKSPACE_Z_M};
use crate::envs::capsule_track::{ActionMode, CapsuleTrackConfig, OBS_SIZE};
use crate::eval::Actor;

/// Gravity (m/s²).
const G: f64 = 9.81;

/// What the controller knows of the system.
#[derive(Clone, Debug)]
pub struct Plant {
    /// The coil array's dipole model.
    pub coils: CoilArray,
    /// The magnet's moment (A·m²).
    pub moment_am2: f64,
    /// Current saturation (A).
    pub max_current_a: f64,
    /// Largest change of a current over one control step (A).
    pub slew_step_a: f64,
    /// Control period (s).
    pub dt_s: f64,
    /// The floor: friction, drag and relief.
    pub stomach: Arc<Stomach>,
    /// How the capsule is taken to rest on the relief (default [`RestModel::BottomLine`]).
    pub rest: RestModel,
}

impl Plant {
    /// The plant of an env with `config` over `stomach`.
    pub fn new(config: &CapsuleTrackConfig, stomach: Stomach) -> Plant {
        Plant {
            coils: CoilArray::paper(),
            moment_am2: config.magnet_moment_am2,
            max_current_a: config.max_current_a,
            slew_step_a: config.slew_rate_a_s / config.control_hz,
            dt_s: 1.0 / config.control_hz,
            stomach: Arc::new(stomach),
            rest: RestModel::BottomLine,
        }
    }
}

/// The controller's settings (the defaults are what results/paper000-capsule measured).
#[derive(Clone, Debug)]
pub struct MpcSettings {
    /// Steps planned ahead (default 6, 1.2 s at 5 Hz).
    pub horizon: usize,
    /// Field strength asked for (T; default 0.5 mT): strong enough that the magnet's torque
    /// beats friction's and drag's many times, weak enough that its direction turns at the
    /// desired rates within the slew limit, and its gradients' forces stay small.
    pub field_t: f64,
    /// Position error that costs 1 (m; default 3 mm, the criterion's).
    pub pos_tol_m: f64,
    /// Axis error that costs 1 (rad; default 0.02).
    pub ang_tol_rad: f64,
    /// Cost of the field strength's relative error, per axis error of `ang_tol_rad`
    /// (default 0.3).
    pub field_mag_weight: f64,
    /// Cost of a current change of one slew step (default 0.05).
    pub slew_weight: f64,
    /// Cost of a current of max_current_a (default 0.02).
    pub current_weight: f64,
    /// Cost of an axial push of μ m g while the capsule is to stick (default 1).
    pub stick_weight: f64,
    /// Time over which a position error is to be taken up (s; default 1): with the desired
    /// velocity, the commanded velocity that decides sliding and sticking.
    pub catch_up_s: f64,
    /// Commanded axial speed below which the capsule is to stick (m/s; default 0.5 mm/s).
    pub stick_speed_m_s: f64,
    /// Cost of the speed error, per position error (s; default 0.2).
    pub speed_weight_s: f64,
    /// Largest learned disturbance force (N; default 2 mN).
    pub max_learned_n: f64,
    /// Smoothing of the field's lead over the desired axis (0: no lead, 1: the last trail;
    /// default 0.3).
    pub lead_gain: f64,
    /// Gain of the learned disturbance (0: none, 1: the whole last residual; default 0.3).
    pub observer_gain: f64,
    /// How far the field's tilt follows the floor's along the desired heading instead of the
    /// desired tilt (0: the desired axis; 1: lying on the floor; default 0).
    pub floor_tilt: f64,
    /// Active-set iterations of the solver, at most (default 300).
    pub iterations: usize,
    /// Re-plans per control step after simulating the plan's first step on a copy of the
    /// env's physics ([`CorrectedMpc`]; default 2; 0: the linear plan alone).
    pub corrections: usize,
}

impl Default for MpcSettings {
    fn default() -> Self {
        MpcSettings {
            horizon: 6,
            field_t: 0.0005,
            pos_tol_m: 0.003,
            ang_tol_rad: 0.02,
            field_mag_weight: 0.3,
            slew_weight: 0.05,
            current_weight: 0.02,
            stick_weight: 1.0,
            catch_up_s: 1.0,
            stick_speed_m_s: 0.0005,
            speed_weight_s: 0.2,
            max_learned_n: 0.002,
            lead_gain: 0.3,
            observer_gain: 0.3,
            floor_tilt: 0.0,
            iterations: 300,
            corrections: 2,
        }
    }
}

/// One axis of the capsule's horizontal motion in the plan.
#[derive(Clone, Copy, Debug)]
struct AxisModel {
    dir: Vector2<f64>,
    drag: f64,
    tau: f64,
    /// Friction sign when sliding along the axis (None: no friction modelled on this axis).
    friction: Option<f64>,
    stuck: bool,
}

/// What the plan predicted for the step it commanded, to learn the disturbance from.
#[derive(Clone, Debug)]
struct Prediction {
    axes: [AxisModel; 2],
    velocity: [f64; 2],
}

/// The controller.
#[derive(Clone, Debug)]
pub struct CapsuleMpc {
    plant: Plant,
    settings: MpcSettings,
    learned: Vector2<f64>,
    lead: Vector3<f64>,
    last: Option<Prediction>,
    warm: Option<DVector<f64>>,
}

/// The observation's fields (capsule-track's layout), in m, m/s, A.
struct Obs {
    p: Vector3<f64>,
    w: Vector3<f64>,
    v: Vector3<f64>,
    pd: Vector3<f64>,
    vd: Vector3<f64>,
    wd: Vector3<f64>,
    wd_rate: Vector3<f64>,
    currents: Currents,
}

/// Reads one observation row.
fn read_obs(o: &[f32], max_a: f64) -> Obs {
    let v3 = |k: usize| Vector3::new(f64::from(o[k]), f64::from(o[k + 1]), f64::from(o[k + 2]));
    // The capsule's own state reads as the physics copy reads it.
    let capsule = CapsuleState::from_observation(o, max_a);
    Obs {
        p: capsule.p,
        w: capsule.w,
        v: capsule.v,
        pd: v3(12) * 0.01 + Vector3::new(0.0, 0.0, WORKSPACE_Z_M),
        vd: v3(15) * 0.01,
        wd: v3(18).normalize(),
        wd_rate: v3(21),
        currents: capsule.currents,
    }
}

impl CapsuleMpc {
    /// A controller for `plant`.
    pub fn new(plant: Plant, settings: MpcSettings) -> CapsuleMpc {
        CapsuleMpc { plant, settings, learned: Vector2::zeros(), lead: Vector3::zeros(), last: None, warm: None }
    }

    /// Forgets what it learned (at an episode's start).
    pub fn reset(&mut self) {
        self.learned = Vector2::zeros();
        self.lead = Vector3::zeros();
        self.last = None;
        self.warm = None;
    }

    /// The currents (A) to command after one observation row: the plan's first step, reached
    /// by the step's end under the slew limit.
    pub fn next_currents(&mut self, obs: &[f32]) -> Currents {
        let o = read_obs(obs, self.plant.max_current_a);
        self.learn(&o);
        self.plan(&o)
    }

    /// Plans this step again after a simulation of its first step (on a copy of the env's
    /// physics, [`CorrectedMpc`]) ended at horizontal velocity `v_xy` (m/s): the learned
    /// disturbance takes up `gain` of the force that would explain the gap to the plan's
    /// prediction, on both axes, stuck or not, and the plan is solved again from the same
    /// observation row. Returns the currents (A) to command.
    pub fn replan_after(&mut self, obs: &[f32], v_xy: Vector2<f64>, gain: f64) -> Currents {
        let o = read_obs(obs, self.plant.max_current_a);
        if let Some(last) = self.last.take() {
            for (axis, predicted) in last.axes.iter().zip(last.velocity) {
                let alpha = (-self.plant.dt_s / axis.tau).exp();
                let df = axis.drag * (v_xy.dot(&axis.dir) - predicted) / (1.0 - alpha);
                self.learned += axis.dir * (gain * df);
            }
        }
        // The field's lead was updated by this step's first plan: keep it.
        let (lead, lead_gain) = (self.lead, self.settings.lead_gain);
        self.settings.lead_gain = 0.0;
        let next = self.plan(&o);
        (self.lead, self.settings.lead_gain) = (lead, lead_gain);
        next
    }

    /// The last plan: the current changes (A) of each step ahead, the first the one commanded.
    pub fn planned_changes(&self) -> Vec<Currents> {
        self.warm.as_ref().map_or_else(Vec::new, |x| {
            x.as_slice().chunks_exact(N_COILS).map(|u| Currents::from_fn(|q, _| u[q])).collect()
        })
    }

    /// The horizontal velocity (m/s) the last plan predicted for the end of its first step.
    pub fn predicted_velocity(&self) -> Option<Vector2<f64>> {
        self.last.as_ref().map(|p| p.axes.iter().zip(p.velocity).map(|(a, v)| a.dir * v).sum())
    }

    /// The disturbance force: what would explain the velocity the last step ended at, beside
    /// what the plan predicted (on an axis the capsule slid or rolled along as modelled).
    fn learn(&mut self, o: &Obs) {
        let Some(last) = self.last.take() else { return };
        let gain = self.settings.observer_gain;
        for (axis, predicted) in last.axes.iter().zip(last.velocity) {
            let measured = o.v.xy().dot(&axis.dir);
            let moving_as_modelled = match axis.friction {
                Some(sign) => measured * sign > 0.001,
                None => !axis.stuck,
            };
            if !moving_as_modelled {
                continue;
            }
            let alpha = (-self.plant.dt_s / axis.tau).exp();
            let df = axis.drag * (measured - predicted) / (1.0 - alpha);
            self.learned += axis.dir * (gain * df);
        }
        let cap = self.settings.max_learned_n;
        if self.learned.norm() > cap {
            self.learned *= cap / self.learned.norm();
        }
    }
}

/// `--policy mpc`: one [`CorrectedMpc`] per env row of the batch, for envs of one config.
pub struct MpcPolicy {
    config: CapsuleTrackConfig,
    settings: MpcSettings,
    rows: Vec<CorrectedMpc>,
}

impl MpcPolicy {
    /// The policy for envs of `config`, with `settings`.
    ///
    /// # Errors
    /// Those of building the physics copy ([`CorrectedMpc::new`]), checked here once.
    pub fn new(config: &CapsuleTrackConfig, settings: MpcSettings) -> crate::Result<MpcPolicy> {
        let first = CorrectedMpc::new(config, settings.clone())?;
        Ok(MpcPolicy { config: config.clone(), settings, rows: vec![first] })
    }
}

impl Actor for MpcPolicy {
    fn act(&mut self, obs: &[f32], actions: &mut [f32]) {
        let n = obs.len() / OBS_SIZE;
        while self.rows.len() < n {
            let row = CorrectedMpc::new(&self.config, self.settings.clone()).expect("built once in MpcPolicy::new");
            self.rows.push(row);
        }
        for (i, (o, a)) in obs.chunks_exact(OBS_SIZE).zip(actions.chunks_exact_mut(N_COILS)).enumerate() {
            let mpc = &mut self.rows[i];
            if just_reset(o) {
                mpc.reset();
            }
            write_action(&self.config, o, &mpc.next_currents(o), a);
        }
    }
}

/// True for an observation row whose currents are all off: its env has just been reset (no
/// step leaves all nine at exactly 0 A), so what a controller learned belongs to the last
/// episode.
pub(crate) fn just_reset(obs: &[f32]) -> bool {
    obs[27..27 + N_COILS].iter().all(|&c| c == 0.0)
}

/// Writes the action row that commands `currents` (A) from observation row `obs`, in the
/// config's action mode, clipped to ±1.
pub(crate) fn write_action(config: &CapsuleTrackConfig, obs: &[f32], currents: &Currents, action: &mut [f32]) {
    let (max, slew_step) = (config.max_current_a, config.slew_rate_a_s / config.control_hz);
    for (k, x) in action.iter_mut().enumerate() {
        let cmd = match config.action_mode {
            ActionMode::Currents => currents[k] / max,
            ActionMode::Slew => (currents[k] - f64::from(obs[27 + k]) * max) / slew_step,
        };
        *x = cmd.clamp(-1.0, 1.0) as f32;
    }
}
