//! `servicer-sync` — a free-flying servicer spacecraft whose 7-DoF arm must hold its end-effector
//! at a fixed offset from a grasp point on a tumbling target satellite, after
//! "Deep Reinforcement Learning Aided Robotics for Uncooperative Space Asset Grasping and In-Orbit
//! Servicing" (`shared/papers/001…`, sections 3–7, eq. 1–9, Tables 1–3).
//!
//! **Scene** (`models/servicer/servicer.xml`, figures in `models/servicer/README.md`): a 500 kg
//! servicer bus on a free joint carrying a 7-DoF S-R-S arm (4.95 m straight reach from the bus
//! centre), and an 860 kg target (cylinder r = 0.5 m, h = 0.6 m, two panels) on a free joint,
//! principal inertia (79, 229, 260) kg m² with the cylinder axis z the major axis. Zero gravity,
//! no drag, no physical contacts. RK4 at dt = 0.05 s: torque-free tumbling keeps the target's
//! angular momentum and energy to < 1e-6 relative over 420 s (tested; eq. 3 is what MuJoCo's
//! free-body dynamics integrate).
//!
//! **Control** (eq. 7–8), every physics step: τ = H·[PD₀; PD_m] + C·q̇ over the servicer's 13
//! DoF, H the servicer block of MuJoCo's full mass matrix and C·q̇ its bias forces, applied as
//! generalised forces (base: force in world axes and torque in body axes, as MuJoCo's free joint;
//! arm: joint torques). PD(q̃, q̃̇) = K_P q̃ + K_D q̃̇ with K_P,0 = 0.4, K_D,0 = 0.3 (base),
//! K_P,m = 2.5, K_D,m = 1.25 (arm): each joint then obeys ë + 1.25 ė + 2.5 e = 0 (ω_n = 1.58
//! rad/s, ζ = 0.40). The base set-point keeps it synchronised: its centre on the target's
//! angular-momentum axis L̂ at 5 m ± the episode's offset, its x axis facing the target, and its
//! attitude rotating with the target's (plus the sync-error rotation about L̂, when configured).
//!
//! | Action (7) | desired joint rates in [-1, 1] × `max_joint_rate_rad_s` (default 0.1 rad/s), integrated outside the policy into angle set-points each physics step (eq. 5), clipped to the joint ranges. |
//! |---|---|
//! | **Observation (26)** | eq. 4: joint angles (7, rad), joint rates (7, rad/s), then the end-effector errors desired − current, all in the **servicer-bus frame**: position r̃ (3, m), attitude θ̃ (3, rotation vector of R_goal R_eeᵀ, rad), velocity ṽ (3, m/s), angular velocity ω̃ (3, rad/s). With `nav_noise` σ > 0, every component gets a per-episode offset ~ N(0, σ²) plus per-step noise ~ N(0, σ²) (units of the component); `joint_noise` adds the same to the 14 joint components only and `ee_noise` to the 12 end-effector errors only (the thesis' split: its agent is insensitive to joint-state uncertainty, sensitive to end-effector-error uncertainty); rewards use the true state. |
//! | **Reward** | eq. 6 with r̃ in m and θ̃ in rad: U = −r̃ + 10/(1 + r̃_ax) + 10/(1 + r̃_tx) + 10/(1 + θ̃), r̃_ax/r̃_tx the parts of r̃ along/across the bus x axis; r = ΔU if ΔU ≥ 0 else 1.5·ΔU (`reward_potential`). Time term (`reward_time`): −`time_penalty` (0.05) per step while outside {5 cm, 5 deg}. Collision term (`reward_collision`): −`collision_penalty` (10) when an arm link origin or the end-effector comes within 5 cm of the target's cylinder or panels (a geometric check; physical contacts are off); the episode then terminates unless `terminate_on_collision` is false. |
//! | **Info** | the three reward terms; `position_error_m`, `attitude_error_deg`, `in_tolerance` (1 within {5 cm, 5 deg}), `base_position_error_m`, `base_attitude_error_deg`, `potential`; `grasp_x_m`, `grasp_y_m` (the episode's grasp point on the face, target frame, for paper 001's Fig. 5). |
//! | **Start state** (section 6) | target spin ω_z ~ U[−3, 3] deg/s about its major axis (`multi_axis`: eq. 9, ω = [0, ±δω_y, ω_z], ω_z ∈ ±[1, 3] deg/s, δω_y ∈ [10, 15] % of \|ω_z\|); each joint at its nominal angle (0, −0.8, 0, 1.6, 0, −0.8, 0) rad (the end-effector 3.93 m ahead of the bus centre, about 0.4 m short of the goal) + U[−15, 15] deg, redrawn (up to 50 times) while the arm would start in collision; grasp point uniform on the target's circular face toward the servicer; distance offset U[−0.25, 0.25] m; the bus at its synchronised set-point. The goal: the end-effector 35 cm off the grasp point along the face normal, its x axis pointing into the face, its y axis along the target's y axis, moving with the target. |
//! | **Episode end** | 420 s (1400 steps of 0.3 s: the agent step, about what the paper's figures show); truncated. Terminated on collision. |
//! | **Scenarios** | `sync_error_deg_s` (a relative rotation about L̂ of U[−s, s] deg/s), `target_radius_m`, `nav_noise`, `joint_noise`, `ee_noise`, `locked_joint` = k (joint k held at its initial angle by a stiff PD brake, ω_n = 5 rad/s, ζ = 1, whatever the action), `random_lock_probability` (a uniformly drawn joint locked in that share of episodes; for training), `multi_axis`. |
//!
//! **Where each choice comes from** ([001] the thesis summary, [ours] ferrogym's where it is
//! silent; models/servicer/README.md measures what each of ours does to the task):
//! observation (eq. 4), action as desired joint rates integrated outside the policy (eq. 5),
//! reward potential (eq. 6), controller and gains (eq. 7–8), episode randomisation and length
//! (section 6), scenarios (section 7): [001]. The arm's kinematics and masses (an S-R-S arm with
//! a spherical shoulder and wrist, which makes joints 1 and 7 redundant for the 6-DoF task), the
//! action scale (0.1 rad/s), the agent step (0.3 s), the errors' frame (servicer bus), the time
//! and collision terms of the reward (the thesis names them without giving them), the
//! collision check, RK4 at 50 ms, and the noise model (offset + per-step Gaussian, one σ per
//! kind): [ours].
//!
//! Success (evaluated by `ferrogym eval`): the end-effector within {5 cm, 5 deg} for ≥ 30 s
//! consecutively; see [`evaluation`] (the tolerance stretches and the robustness scenarios).
//!
//! Files: this one holds the config and the [`Env`] impl; `observation.rs` the spec and the
//! tracking errors (observation and reward: eq. 4, eq. 6's potential, the info row);
//! `control.rs` the controller (gains, DoF layout, set-points, eq. 7);
//! `episode.rs` the episode's randomisation and start state; `target.rs` the target's mass
//! properties, scene and collision check; `snapshot.rs` its state in snapshots.
//!
//! Version history: v0 — first version.

mod control;
mod episode;
pub mod evaluation;
mod observation;
mod snapshot;
mod target;

use nalgebra::Vector3;
use rand::Rng;

use self::control::{Controller, Layout, TargetState, ARM_JOINTS};
pub use self::control::{KD_ARM, KD_BASE, KP_ARM, KP_BASE};
use self::episode::{draw_arm, Episode};
pub use self::evaluation::{longest_stretch_s, SUCCESS_HOLD_S, TOLERANCES};
use self::observation::{I_COLL, I_POT, I_TIME};
pub use self::target::target_inertia;
use self::target::{arm_collides, load_model};
use super::{parse_config, EndReason, Env, EnvConfig, EnvContext, EnvEntry, EnvSpec, EpisodeClock, StepOutcome};
use crate::mujoco::render::{CameraView, NamedCamera};
use crate::mujoco::Data;
use crate::physics::rotation::vec3;
use crate::rng::EnvRng;
use crate::{env_config, Result};

/// The scene MJCF, compiled into the binary so the env works whatever the models directory.
pub const SERVICER_XML: &str = include_str!("../../../models/servicer/servicer.xml");

/// Registry entry.
pub const ENTRY: EnvEntry = EnvEntry {
    id: "servicer-sync",
    summary: "free-flying servicer with a 7-DoF arm synchronising with a tumbling target (paper 001)",
    config_schema: ServicerConfig::schema,
    make: |ctx, config| Ok(Box::new(ServicerEnv::new(ctx, parse_config("servicer-sync", config)?)?)),
    scenarios: evaluation::SCENARIOS,
    metrics: Some(evaluation::make_metrics),
    controllers: &[],
};

env_config! {
    /// Config of the `servicer-sync` env.
    pub struct ServicerConfig {
        /// Agent step: simulated time each action is held (a multiple of the 0.05 s physics step).
        pub agent_step_s: f64 = 0.3, unit = "s";
        /// Episode length.
        pub episode_s: f64 = 420.0, unit = "s";
        /// Desired joint rate at action ±1.
        pub max_joint_rate_rad_s: f64 = 0.1, unit = "rad/s";
        /// Largest target spin rate about its major axis (baseline), drawn in [−x, x].
        pub tumble_rate_max_deg_s: f64 = 3.0, unit = "deg/s";
        /// Half-width of the uniform perturbation of each initial joint angle.
        pub joint_perturbation_deg: f64 = 15.0, unit = "deg";
        /// Half-width of the uniform offset of the 5 m servicer–target distance.
        pub distance_offset_max_m: f64 = 0.25, unit = "m";
        /// Largest spin-synchronisation error: the bus rotates about L̂ relative to the target at U[−x, x].
        pub sync_error_deg_s: f64 = 0.0, unit = "deg/s";
        /// Radius of the target's cylinder (its circular face holds the grasp points).
        pub target_radius_m: f64 = 0.5, unit = "m";
        /// Std of the per-episode offset and of the per-step Gaussian noise on every observation.
        pub nav_noise: f64 = 0.0, unit = "observation units";
        /// Navigation noise on the joint state only (angles, rad; rates, rad/s): offset and
        /// per-step std, independent of nav_noise (the variances add).
        pub joint_noise: f64 = 0.0, unit = "rad, rad/s";
        /// Navigation noise on the end-effector errors only (position m, attitude rad, velocity
        /// m/s, angular velocity rad/s): offset and per-step std, independent of nav_noise.
        pub ee_noise: f64 = 0.0, unit = "m, rad, m/s, rad/s";
        /// Joint locked at its initial angle (1–7), 0 for none.
        pub locked_joint: u32 = 0, unit = "joint number";
        /// Each episode locks one joint drawn uniformly from 1–7 with this probability (training
        /// for random joint failures); a locked_joint above 0 takes precedence (evaluating a
        /// policy trained with random failures on one failed joint).
        pub random_lock_probability: f64 = 0.0, unit = "probability per episode";
        /// Multi-axis tumbling (eq. 9) instead of major-axis spin.
        pub multi_axis: bool = false, unit = "none";
        /// Reward per step while outside {5 cm, 5 deg} is −time_penalty.
        pub time_penalty: f64 = 0.05, unit = "reward per step";
        /// Reward on a collision is −collision_penalty.
        pub collision_penalty: f64 = 10.0, unit = "reward";
        /// End the episode (terminated) on a collision.
        pub terminate_on_collision: bool = true, unit = "none";
    }
}

const PHYSICS_DT: f64 = 0.05;

impl ServicerConfig {
    /// The navigation-noise std of observation component `i`: nav_noise combined with
    /// joint_noise (components 0–13) or ee_noise (14–25) as independent sources.
    pub fn noise_std(&self, i: usize) -> f64 {
        let part = if i < 14 { self.joint_noise } else { self.ee_noise };
        if part == 0.0 {
            self.nav_noise
        } else {
            self.nav_noise.hypot(part)
        }
    }
}

impl EnvConfig for ServicerConfig {
    fn schema() -> Vec<super::ConfigField> {
        Self::schema_fields()
    }
    fn validate(&self) -> std::result::Result<(), String> {
        let steps = self.agent_step_s / PHYSICS_DT;
        if !(self.agent_step_s > 0.0 && (steps - steps.round()).abs() < 1e-9 && steps.round() >= 1.0) {
            return Err(format!(
                "agent_step_s must be a positive multiple of {PHYSICS_DT} s, got {}",
                self.agent_step_s
            ));
        }
        if !(self.episode_s >= self.agent_step_s && self.episode_s <= 1e5) {
            return Err(format!("episode_s must be in [agent_step_s, 1e5], got {}", self.episode_s));
        }
        let ranges = [
            ("max_joint_rate_rad_s", self.max_joint_rate_rad_s, 1e-6, 2.0),
            ("tumble_rate_max_deg_s", self.tumble_rate_max_deg_s, 0.0, 30.0),
            ("joint_perturbation_deg", self.joint_perturbation_deg, 0.0, 45.0),
            ("distance_offset_max_m", self.distance_offset_max_m, 0.0, 1.0),
            ("sync_error_deg_s", self.sync_error_deg_s, 0.0, 5.0),
            ("target_radius_m", self.target_radius_m, 0.1, 1.0),
            ("nav_noise", self.nav_noise, 0.0, 1.0),
            ("joint_noise", self.joint_noise, 0.0, 1.0),
            ("ee_noise", self.ee_noise, 0.0, 1.0),
            ("time_penalty", self.time_penalty, 0.0, 100.0),
            ("collision_penalty", self.collision_penalty, 0.0, 1e4),
        ];
        super::config::check_ranges(&ranges)?;
        if !(0.0..=1.0).contains(&self.random_lock_probability) {
            return Err(format!("random_lock_probability must be in [0, 1], got {}", self.random_lock_probability));
        }
        if self.locked_joint > 7 {
            return Err(format!("locked_joint must be 0 (none) or 1–7, got {}", self.locked_joint));
        }
        Ok(())
    }
}

/// Nominal joint angles (rad).
pub const NOMINAL_Q: [f64; 7] = [0.0, -0.8, 0.0, 1.6, 0.0, -0.8, 0.0];
/// Nominal servicer–target distance (m).
pub const NOMINAL_DISTANCE_M: f64 = 5.0;
/// End-effector offset from the grasp point along the face normal (m).
pub const GRASP_OFFSET_M: f64 = 0.35;
/// Success tolerances of the paper: position (m), attitude (deg).
pub const TOLERANCE: (f64, f64) = (0.05, 5.0);
/// Observation size: joint angles and rates, then the four tracking errors.
const OBS_SIZE: usize = 26;

/// The servicer env.
pub struct ServicerEnv {
    config: ServicerConfig,
    spec: EnvSpec,
    data: Data,
    layout: Layout,
    clock: EpisodeClock,
    substeps: u32,
    episode: Episode,
    controller: Controller,
    /// The end-effector's Jacobians (3 × nv each, row-major), allocated once.
    jacp: Vec<f64>,
    jacr: Vec<f64>,
    /// U of the last state (eq. 6), for the next step's ΔU.
    potential: f64,
    /// The last observation, repeated when the physics blows up.
    last_obs: Vec<f32>,
}

impl ServicerEnv {
    /// Builds the env.
    ///
    /// # Errors
    /// An invalid config.
    pub fn new(ctx: &EnvContext, config: ServicerConfig) -> Result<Self> {
        let model = load_model(ctx, config.target_radius_m)?;
        let layout = Layout::new(&model)?;
        let spec = Self::make_spec(&config, &layout);
        let nv = model.nv();
        Ok(ServicerEnv {
            last_obs: vec![0.0; spec.observation.size()],
            clock: EpisodeClock::new(spec.max_episode_steps),
            substeps: spec.physics_steps_per_step,
            data: Data::new(model),
            config,
            spec,
            layout,
            episode: Episode::default(),
            controller: Controller::new(nv, NOMINAL_Q),
            jacp: vec![0.0; 3 * nv],
            jacr: vec![0.0; 3 * nv],
            potential: 0.0,
        })
    }

    /// The simulation state (read-only).
    pub fn data(&self) -> &Data {
        &self.data
    }

    /// The current joint set-points (rad).
    pub fn setpoints(&self) -> [f64; 7] {
        self.controller.q
    }

    /// Overrides the joint set-points (rad) and their rates (rad/s), e.g. for a controller
    /// step-response test.
    pub fn set_setpoints(&mut self, q: [f64; 7], qd: [f64; 7]) {
        self.controller.q = q;
        self.controller.qd = qd;
    }

    /// The target's angular momentum (kg m²/s, world frame) and rotational kinetic energy (J).
    pub fn target_momentum_energy(&self) -> (Vector3<f64>, f64) {
        let i = vec3(&self.data.model().body_inertia()[3 * self.layout.target_body.index()..]);
        let w = self.target_body_rate();
        let iw = i.component_mul(&w);
        (self.target_state().rot * iw, 0.5 * w.dot(&iw))
    }

    /// The target's angular velocity in its body frame (rad/s).
    pub fn target_body_rate(&self) -> Vector3<f64> {
        vec3(&self.data.qvel()[self.layout.target_v + 3..])
    }

    fn target_state(&self) -> TargetState {
        self.layout.target_state(&self.data)
    }

    fn collided(&self) -> bool {
        arm_collides(&self.data, &self.layout, self.config.target_radius_m)
    }
}

impl Env for ServicerEnv {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn physics_data(&self) -> &Data {
        &self.data
    }

    /// "chase" follows the two spacecraft's common centre of mass (the world body's subtree) from
    /// 11 m, 25° above; "servicer" follows the servicer from 8 m.
    fn cameras(&self) -> Vec<NamedCamera> {
        let model = self.physics_model();
        let world = model.bodies().next().expect("every model has a world body");
        let mut cams = vec![NamedCamera::new(
            "chase",
            CameraView::Tracking { body: world, distance: 11.0, azimuth: 135.0, elevation: -25.0 },
        )];
        if let Ok(body) = model.body("servicer") {
            cams.push(NamedCamera::new(
                "servicer",
                CameraView::Tracking { body, distance: 8.0, azimuth: 45.0, elevation: -20.0 },
            ));
        }
        cams
    }

    fn reset(&mut self, rng: &mut EnvRng, obs: &mut [f32], info: &mut [f32]) -> Result<()> {
        self.data.reset();
        self.episode = Episode::draw(&self.config, rng);
        self.episode.place(&mut self.data, &self.layout);
        let radius = self.config.target_radius_m;
        let q0 = draw_arm(&self.config, rng, &mut self.data, &self.layout, |d| arm_collides(d, &self.layout, radius));
        self.episode.draw_noise_offsets(&self.config, rng);
        // Drawn last (and only when asked for), so that it changes no other draw of the episode.
        let p = self.config.random_lock_probability;
        let random = self.config.locked_joint == 0 && p > 0.0 && rng.gen::<f64>() < p;
        let locked = if random { rng.gen_range(1..=7u32) } else { self.config.locked_joint };
        self.controller.restart(q0, locked);
        let _ = self.data.forward();
        self.clock.restart();
        let e = self.tracking_errors();
        self.potential = e.potential();
        info.fill(0.0);
        self.write_info(&e, info);
        self.write_obs(&e, rng, obs);
        Ok(())
    }

    fn step(&mut self, action: &[f32], rng: &mut EnvRng, obs: &mut [f32], info: &mut [f32]) -> Result<StepOutcome> {
        self.spec.action.check_input(action)?;
        let rates: [f64; ARM_JOINTS] =
            std::array::from_fn(|i| f64::from(action[i].clamp(-1.0, 1.0)) * self.config.max_joint_rate_rad_s);
        let mut unstable = None;
        for _ in 0..self.substeps {
            // Eq. 7 needs H and C·q̇ of the current state: computed inside the step, before the
            // accelerations (the RK4 integrator is kept).
            let (controller, layout, sync) = (&mut self.controller, &self.layout, &self.episode.sync);
            let w = self.data.step_with_control(|d| controller.apply(d, layout, sync));
            if let Some(w) = w.instability() {
                unstable = Some(w);
                break;
            }
            self.controller.advance(&rates, PHYSICS_DT, &self.layout.joint_ranges);
        }
        if let Some(w) = unstable {
            obs.copy_from_slice(&self.last_obs);
            info.fill(0.0);
            return Ok(StepOutcome::unstable(w));
        }
        let _ = self.data.forward();
        let e = self.tracking_errors();
        let inside = self.write_info(&e, info);
        let u = e.potential();
        let du = u - self.potential;
        self.potential = u;
        let r_pot = if du >= 0.0 { du } else { 1.5 * du };
        let r_time = if inside { 0.0 } else { -self.config.time_penalty };
        let collided = self.collided();
        let r_coll = if collided { -self.config.collision_penalty } else { 0.0 };
        info[I_POT] = r_pot as f32;
        info[I_TIME] = r_time as f32;
        info[I_COLL] = r_coll as f32;
        self.write_obs(&e, rng, obs);
        let time_up = self.clock.tick();
        let terminated = collided && self.config.terminate_on_collision;
        let end =
            if terminated { Some(EndReason::Terminated("collision")) } else { time_up.then_some(EndReason::TimeLimit) };
        Ok(StepOutcome {
            reward: info[I_POT] + info[I_TIME] + info[I_COLL],
            terminated,
            truncated: !terminated && time_up,
            end,
        })
    }
}
