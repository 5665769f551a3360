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
//! | **Observation (26)** | eq. 4: joint angles (7, rad), joint rates (7, rad/s), then the end-effector errors desired − current, all in the **servicer-bus frame**: position r̃ (3, m), attitude θ̃ (3, rotation vector of R_goal R_eeᵀ, rad), velocity ṽ (3, m/s), angular velocity ω̃ (3, rad/s). With `nav_noise` σ > 0, every component gets a per-episode offset ~ N(0, σ²) plus per-step noise ~ N(0, σ²) (units of the component); rewards use the true state. |
//! | **Reward** | eq. 6 with r̃ in m and θ̃ in rad: U = −r̃ + 10/(1 + r̃_ax) + 10/(1 + r̃_tx) + 10/(1 + θ̃), r̃_ax/r̃_tx the parts of r̃ along/across the bus x axis; r = ΔU if ΔU ≥ 0 else 1.5·ΔU (`reward_potential`). Time term (`reward_time`): −`time_penalty` (0.05) per step while outside {5 cm, 5 deg}. Collision term (`reward_collision`): −`collision_penalty` (10) when an arm link origin or the end-effector comes within 5 cm of the target's cylinder or panels (a geometric check; physical contacts are off); the episode then terminates unless `terminate_on_collision` is false. |
//! | **Info** | the three reward terms; `position_error_m`, `attitude_error_deg`, `in_tolerance` (1 within {5 cm, 5 deg}), `base_position_error_m`, `base_attitude_error_deg`, `potential`. |
//! | **Start state** (section 6) | target spin ω_z ~ U[−3, 3] deg/s about its major axis (`multi_axis`: eq. 9, ω = [0, ±δω_y, ω_z], ω_z ∈ ±[1, 3] deg/s, δω_y ∈ [10, 15] % of \|ω_z\|); each joint at its nominal angle (0, −0.8, 0, 1.6, 0, −0.8, 0) rad (the end-effector 3.93 m ahead of the bus centre, about 0.4 m short of the goal) + U[−15, 15] deg, redrawn (up to 50 times) while the arm would start in collision; grasp point uniform on the target's circular face toward the servicer; distance offset U[−0.25, 0.25] m; the bus at its synchronised set-point. The goal: the end-effector 35 cm off the grasp point along the face normal, its x axis pointing into the face, its y axis along the target's y axis, moving with the target. |
//! | **Episode end** | 420 s (1400 steps of 0.3 s: the agent step, about what the paper's figures show); truncated. Terminated on collision. |
//! | **Scenarios** | `sync_error_deg_s` (a relative rotation about L̂ of U[−s, s] deg/s), `target_radius_m`, `nav_noise`, `locked_joint` = k (joint k held at its initial angle by a stiff PD brake, ω_n = 5 rad/s, ζ = 1, whatever the action), `multi_axis`. |
//!
//! Success (evaluated by `ferrogym eval`): the end-effector within {5 cm, 5 deg} for ≥ 30 s
//! consecutively; see [`longest_stretch_s`].
//!
//! Version history: v0 — first version.

use std::sync::Arc;

use rand::Rng;
use rand_distr::StandardNormal;

use super::{
    parse_config, EndReason, Env, EnvConfig, EnvContext, EnvEntry, EnvSpec, EpisodeClock, InfoSpec,
    StepOutcome, TensorSpec,
};
use crate::rng::EnvRng;
use crate::mujoco::{Data, LoadOptions, Model, SiteId};
use crate::physics::rotation::{
    add, cross, dot, from_columns, mat_to_quat, mtv, mul3, mv, norm, normalize_or, qconj, qexp, qlog, qmat, qmul, scale,
    sub, transpose, M3, Quat, V3,
};
use crate::{env_config, Result};

/// The scene MJCF, compiled into the binary so the env works whatever the models directory.
pub const SERVICER_XML: &str = include_str!("../../models/servicer/servicer.xml");

/// Registry entry.
pub const ENTRY: EnvEntry = EnvEntry {
    id: "servicer-sync",
    summary: "free-flying servicer with a 7-DoF arm synchronising with a tumbling target (paper 001)",
    config_schema: ServicerConfig::schema,
    make: |ctx, config| Ok(Box::new(ServicerEnv::new(ctx, parse_config("servicer-sync", config)?)?)),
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
        /// Joint locked at its initial angle (1–7), 0 for none.
        pub locked_joint: u32 = 0, unit = "joint number";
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

impl EnvConfig for ServicerConfig {
    fn schema() -> Vec<super::ConfigField> {
        Self::schema_fields()
    }
    fn validate(&self) -> std::result::Result<(), String> {
        let steps = self.agent_step_s / PHYSICS_DT;
        if !(self.agent_step_s > 0.0 && (steps - steps.round()).abs() < 1e-9 && steps.round() >= 1.0) {
            return Err(format!("agent_step_s must be a positive multiple of {PHYSICS_DT} s, got {}", self.agent_step_s));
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
            ("time_penalty", self.time_penalty, 0.0, 100.0),
            ("collision_penalty", self.collision_penalty, 0.0, 1e4),
        ];
        for (name, v, lo, hi) in ranges {
            if !(v.is_finite() && (lo..=hi).contains(&v)) {
                return Err(format!("{name} must be in [{lo}, {hi}], got {v}"));
            }
        }
        if self.locked_joint > 7 {
            return Err(format!("locked_joint must be 0 (none) or 1–7, got {}", self.locked_joint));
        }
        Ok(())
    }
}

/// Controller gains, eq. 8.
pub const KP_BASE: f64 = 0.4;
/// Eq. 8.
pub const KD_BASE: f64 = 0.3;
/// Eq. 8.
pub const KP_ARM: f64 = 2.5;
/// Eq. 8.
pub const KD_ARM: f64 = 1.25;
/// Brake of a locked joint: ω_n = 5 rad/s, ζ = 1.
const KP_LOCK: f64 = 25.0;
const KD_LOCK: f64 = 10.0;
/// Nominal joint angles (rad).
pub const NOMINAL_Q: [f64; 7] = [0.0, -0.8, 0.0, 1.6, 0.0, -0.8, 0.0];
/// Nominal servicer–target distance (m).
pub const NOMINAL_DISTANCE_M: f64 = 5.0;
/// End-effector offset from the grasp point along the face normal (m).
pub const GRASP_OFFSET_M: f64 = 0.35;
/// Success tolerances of the paper: position (m), attitude (deg), duration (s).
pub const TOLERANCE: (f64, f64) = (0.05, 5.0);
/// Consecutive time inside the tolerance for success (s).
pub const SUCCESS_HOLD_S: f64 = 30.0;
const TARGET_HALF_HEIGHT: f64 = 0.3;
const TARGET_MASS_CYL: f64 = 800.0;
const PANEL_MASS: f64 = 30.0;
const PANEL_HALF: V3 = [1.0, 0.5, 0.01];
const COLLISION_MARGIN: f64 = 0.05;

/// The longest stretch (s) during which both errors stay within the tolerances, given per-step
/// errors sampled every `dt` seconds. A step counts when position ≤ `tol_m` and attitude ≤ `tol_deg`.
pub fn longest_stretch_s(position_m: &[f32], attitude_deg: &[f32], dt: f64, tol_m: f64, tol_deg: f64) -> f64 {
    let (mut best, mut run) = (0usize, 0usize);
    // Compare in f32, the precision the errors are reported in (0.05 m stays 0.05 m).
    let (tol_m, tol_deg) = (tol_m as f32, tol_deg as f32);
    for (p, a) in position_m.iter().zip(attitude_deg) {
        if *p <= tol_m && *a <= tol_deg {
            run += 1;
            best = best.max(run);
        } else {
            run = 0;
        }
    }
    best as f64 * dt
}

/// Principal inertia (kg m²) of the target for a cylinder radius (panels attached at its rim).
pub fn target_inertia(radius: f64) -> V3 {
    let h = 2.0 * TARGET_HALF_HEIGHT;
    let (m, r) = (TARGET_MASS_CYL, radius);
    let cyl_axis = 0.5 * m * r * r;
    let cyl_trans = m * (3.0 * r * r + h * h) / 12.0;
    let [a, b, c] = [2.0 * PANEL_HALF[0], 2.0 * PANEL_HALF[1], 2.0 * PANEL_HALF[2]];
    let d = r + PANEL_HALF[0];
    let p = PANEL_MASS;
    [
        cyl_trans + 2.0 * p * (b * b + c * c) / 12.0,
        cyl_trans + 2.0 * (p * (a * a + c * c) / 12.0 + p * d * d),
        cyl_axis + 2.0 * (p * (a * a + b * b) / 12.0 + p * d * d),
    ]
}

fn load_model(ctx: &EnvContext, radius: f64) -> Result<Arc<Model>> {
    ctx.cached(&format!("servicer-sync:r={radius}"), || {
        let mut m = Model::from_xml_string(SERVICER_XML, &LoadOptions::default())?;
        let target = m.body("target")?.index();
        m.body_inertia_mut()[3 * target..3 * target + 3].copy_from_slice(&target_inertia(radius));
        let cyl = m.geom("target_body")?.index();
        m.geom_size_mut()[3 * cyl] = radius;
        for (name, sign) in [("panel_pos", 1.0), ("panel_neg", -1.0)] {
            let g = m.geom(name)?.index();
            m.geom_pos_mut()[3 * g] = sign * (radius + PANEL_HALF[0]);
        }
        Ok(m)
    })
}

struct Layout {
    base_q: usize,
    base_v: usize,
    arm_q: usize,
    arm_v: usize,
    target_q: usize,
    target_v: usize,
    arm_bodies: Vec<usize>,
    target_body: usize,
    ee: SiteId,
    joint_ranges: [(f64, f64); 7],
}

/// The episode's draw.
#[derive(Clone, Copy, Debug, Default)]
struct Episode {
    l_hat: V3,
    distance: f64,
    sync_rate: f64,
    base_offset: M3, // R_T(0)ᵀ R_0(0): the bus attitude relative to the target's
    grasp_t: V3,     // grasp point, target frame
    normal_t: V3,    // face outward normal, target frame
    goal_rot_t: M3,  // end-effector goal attitude, target frame
    lock_angle: f64,
    noise_offset: [f64; 26],
}

/// The servicer env.
pub struct ServicerEnv {
    config: ServicerConfig,
    spec: EnvSpec,
    data: Data,
    layout: Layout,
    clock: EpisodeClock,
    substeps: u32,
    episode: Episode,
    set_q: [f64; 7],
    set_qd: [f64; 7],
    mass: Vec<f64>,
    jacp: Vec<f64>,
    jacr: Vec<f64>,
    potential: f64,
    last_obs: Vec<f32>,
}

const I_POT: usize = 0;
const I_TIME: usize = 1;
const I_COLL: usize = 2;
const I_POS: usize = 3;
const I_ATT: usize = 4;
const I_IN: usize = 5;
const I_BPOS: usize = 6;
const I_BATT: usize = 7;
const I_U: usize = 8;

/// What the errors of one state are.
struct Errors {
    r: V3,
    theta: V3,
    v: V3,
    w: V3,
    base_pos_err: f64,
    base_att_err: f64,
}

impl ServicerEnv {
    /// Builds the env.
    ///
    /// # Errors
    /// An invalid config.
    pub fn new(ctx: &EnvContext, config: ServicerConfig) -> Result<Self> {
        let model = load_model(ctx, config.target_radius_m)?;
        let j = |n: &str| model.joint(n);
        let base = j("servicer_free")?;
        let target = j("target_free")?;
        let arm: Vec<_> = (1..=7).map(|i| j(&format!("j{i}"))).collect::<std::result::Result<_, _>>()?;
        let mut joint_ranges = [(0.0, 0.0); 7];
        for (r, a) in joint_ranges.iter_mut().zip(&arm) {
            *r = model.joint_range(*a).expect("the arm's joints are limited");
        }
        let layout = Layout {
            base_q: model.joint_qposadr(base),
            base_v: model.joint_dofadr(base),
            arm_q: model.joint_qposadr(arm[0]),
            arm_v: model.joint_dofadr(arm[0]),
            target_q: model.joint_qposadr(target),
            target_v: model.joint_dofadr(target),
            arm_bodies: (4..=7).map(|i| model.body(&format!("link{i}")).map(|b| b.index())).collect::<std::result::Result<_, _>>()?,
            target_body: model.body("target")?.index(),
            ee: model.site("ee")?,
            joint_ranges,
        };
        assert_eq!((layout.base_v, layout.arm_v, layout.target_v), (0, 6, 13), "servicer dofs first, then the target");
        let substeps = (config.agent_step_s / PHYSICS_DT).round() as u32;
        let max_steps = (config.episode_s / config.agent_step_s).round().max(1.0) as u32;
        let inf = (f32::NEG_INFINITY, f32::INFINITY);
        let observation = TensorSpec::from_fields(
            "observation",
            vec![
                ("joint_angles".into(), "arm joint angles (rad)".into(), joint_ranges.iter().map(|(l, h)| (*l as f32, *h as f32)).collect()),
                ("joint_rates".into(), "arm joint rates (rad/s)".into(), vec![inf; 7]),
                ("position_error".into(), "goal − end-effector position, bus frame (m)".into(), vec![inf; 3]),
                ("attitude_error".into(), "rotation vector of R_goal R_eeᵀ, bus frame (rad)".into(), vec![inf; 3]),
                ("velocity_error".into(), "goal − end-effector velocity, bus frame (m/s)".into(), vec![inf; 3]),
                ("angular_velocity_error".into(), "goal − end-effector angular velocity, bus frame (rad/s)".into(), vec![inf; 3]),
            ],
        );
        let mut observation = observation;
        if config.nav_noise > 0.0 {
            // Noise can push the joint angles past their ranges.
            observation.low[..7].fill(f32::NEG_INFINITY);
            observation.high[..7].fill(f32::INFINITY);
        }
        let action = TensorSpec::from_fields(
            "action",
            vec![("joint_rate_setpoints".into(), format!("desired joint rates in [-1, 1] × {} rad/s", config.max_joint_rate_rad_s), vec![(-1.0, 1.0); 7])],
        );
        let spec = EnvSpec {
            id: "servicer-sync".into(),
            observation,
            action,
            info: vec![
                InfoSpec::reward("reward_potential", "ΔU, or 1.5·ΔU when negative (eq. 6)"),
                InfoSpec::reward("reward_time", "−time_penalty while outside {5 cm, 5 deg}"),
                InfoSpec::reward("reward_collision", "−collision_penalty on a collision"),
                InfoSpec::metric("position_error_m", "m", "end-effector position error ‖r̃‖"),
                InfoSpec::metric("attitude_error_deg", "deg", "end-effector attitude error angle"),
                InfoSpec::metric("in_tolerance", "", "1 within {5 cm, 5 deg}, else 0"),
                InfoSpec::metric("base_position_error_m", "m", "bus position error from its synchronised set-point"),
                InfoSpec::metric("base_attitude_error_deg", "deg", "bus attitude error from its synchronised set-point"),
                InfoSpec::metric("potential", "", "U of eq. 6"),
            ],
            control_period_s: config.agent_step_s,
            physics_steps_per_step: substeps,
            max_episode_steps: max_steps,
            reward_max_per_step: None,
        };
        let nv = model.nv();
        Ok(ServicerEnv {
            last_obs: vec![0.0; spec.observation.size()],
            clock: EpisodeClock::new(max_steps),
            data: Data::new(model),
            config,
            spec,
            layout,
            substeps,
            episode: Episode::default(),
            set_q: NOMINAL_Q,
            set_qd: [0.0; 7],
            mass: vec![0.0; nv * nv],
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
        self.set_q
    }

    /// Overrides the joint set-points (rad), e.g. for a controller step-response test.
    pub fn set_setpoints(&mut self, q: [f64; 7], qd: [f64; 7]) {
        self.set_q = q;
        self.set_qd = qd;
    }

    fn target_state(&self) -> (V3, M3, V3) {
        target_state(&self.data, &self.layout)
    }

    /// The target's angular momentum (kg m²/s, world frame) and rotational kinetic energy (J).
    pub fn target_momentum_energy(&self) -> (V3, f64) {
        let i = &self.data.model().body_inertia()[3 * self.layout.target_body..3 * self.layout.target_body + 3];
        let tv = self.layout.target_v;
        let w = [self.data.qvel()[tv + 3], self.data.qvel()[tv + 4], self.data.qvel()[tv + 5]];
        let iw = [i[0] * w[0], i[1] * w[1], i[2] * w[2]];
        let (_, rot, _) = self.target_state();
        (mv(rot, iw), 0.5 * dot(w, iw))
    }

    /// The target's angular velocity in its body frame (rad/s).
    pub fn target_body_rate(&self) -> V3 {
        let tv = self.layout.target_v;
        let v = self.data.qvel();
        [v[tv + 3], v[tv + 4], v[tv + 5]]
    }

    fn base_setpoint(&self) -> (V3, M3, V3) {
        base_setpoint(&self.data, &self.layout, &self.episode)
    }

    fn base_state(&self) -> (V3, Quat, V3, V3) {
        base_state(&self.data, &self.layout)
    }

    fn errors(&mut self) -> Errors {
        let (pt, rt, wt) = self.target_state();
        let e = self.episode;
        let goal_p = add(pt, mv(rt, add(e.grasp_t, scale(e.normal_t, GRASP_OFFSET_M))));
        let goal_r = mul3(rt, e.goal_rot_t);
        let goal_v = cross(wt, sub(goal_p, pt));
        let ee_p = self.data.site_pos(self.layout.ee);
        let m = &self.data.site_xmat()[9 * self.layout.ee.index()..9 * self.layout.ee.index() + 9];
        let ee_r: M3 = std::array::from_fn(|i| m[i]);
        self.data.jac_site(self.layout.ee, &mut self.jacp, &mut self.jacr).expect("sized 3·nv");
        let nv = self.data.model().nv();
        let qv = self.data.qvel();
        let mut ee_v = [0.0; 3];
        let mut ee_w = [0.0; 3];
        for k in 0..3 {
            for c in 0..nv {
                ee_v[k] += self.jacp[k * nv + c] * qv[c];
                ee_w[k] += self.jacr[k * nv + c] * qv[c];
            }
        }
        let rel = mul3(goal_r, transpose(ee_r));
        let (bp, bq, _, _) = self.base_state();
        let base_rot = qmat(bq);
        let (p_set, r_set, _) = self.base_setpoint();
        Errors {
            r: mtv(base_rot, sub(goal_p, ee_p)),
            theta: mtv(base_rot, qlog(mat_to_quat(rel))),
            v: mtv(base_rot, sub(goal_v, ee_v)),
            w: mtv(base_rot, sub(wt, ee_w)),
            base_pos_err: norm(sub(p_set, bp)),
            base_att_err: norm(qlog(mat_to_quat(mul3(transpose(base_rot), r_set)))).to_degrees(),
        }
    }

    fn potential(e: &Errors) -> f64 {
        let r = norm(e.r);
        // r̃ is in the bus frame: its x component lies along the bus x axis.
        let ax = e.r[0].abs();
        let tx = (e.r[1] * e.r[1] + e.r[2] * e.r[2]).sqrt();
        -r + 10.0 / (1.0 + ax) + 10.0 / (1.0 + tx) + 10.0 / (1.0 + norm(e.theta))
    }

    fn collided(&self) -> bool {
        let (pt, rt, _) = self.target_state();
        let radius = self.config.target_radius_m;
        let mut points: Vec<V3> = self.layout.arm_bodies.iter().map(|&b| {
            let x = &self.data.xpos()[3 * b..3 * b + 3];
            [x[0], x[1], x[2]]
        }).collect();
        points.push(self.data.site_pos(self.layout.ee));
        points.iter().any(|p| {
            let l = mtv(rt, sub(*p, pt));
            let in_cyl = l[2].abs() <= TARGET_HALF_HEIGHT + COLLISION_MARGIN
                && (l[0] * l[0] + l[1] * l[1]).sqrt() <= radius + COLLISION_MARGIN;
            let cx = radius + PANEL_HALF[0];
            let in_panel = (l[0].abs() - cx).abs() <= PANEL_HALF[0] + COLLISION_MARGIN
                && l[1].abs() <= PANEL_HALF[1] + COLLISION_MARGIN
                && l[2].abs() <= PANEL_HALF[2] + COLLISION_MARGIN;
            in_cyl || in_panel
        })
    }

    fn write_obs(&mut self, e: &Errors, rng: &mut EnvRng, obs: &mut [f32]) {
        let (aq, av) = (self.layout.arm_q, self.layout.arm_v);
        let mut vals = [0.0f64; 26];
        for i in 0..7 {
            vals[i] = self.data.qpos()[aq + i];
            vals[7 + i] = self.data.qvel()[av + i];
        }
        for k in 0..3 {
            vals[14 + k] = e.r[k];
            vals[17 + k] = e.theta[k];
            vals[20 + k] = e.v[k];
            vals[23 + k] = e.w[k];
        }
        let s = self.config.nav_noise;
        for (i, (o, v)) in obs.iter_mut().zip(vals).enumerate() {
            let noisy = if s > 0.0 {
                let z: f64 = rng.sample(StandardNormal);
                v + self.episode.noise_offset[i] + s * z
            } else {
                v
            };
            *o = noisy as f32;
        }
        self.last_obs.copy_from_slice(obs);
    }

    fn write_info(&self, e: &Errors, info: &mut [f32]) -> bool {
        let pos = norm(e.r);
        let att = norm(e.theta).to_degrees();
        let inside = pos <= TOLERANCE.0 && att <= TOLERANCE.1;
        info[I_POS] = pos as f32;
        info[I_ATT] = att as f32;
        info[I_IN] = inside as u8 as f32;
        info[I_BPOS] = e.base_pos_err as f32;
        info[I_BATT] = e.base_att_err as f32;
        info[I_U] = Self::potential(e) as f32;
        inside
    }
}

fn target_state(d: &Data, l: &Layout) -> (V3, M3, V3) {
    let q = d.qpos();
    let v = d.qvel();
    let (tq, tv) = (l.target_q, l.target_v);
    let pos = [q[tq], q[tq + 1], q[tq + 2]];
    let rot = qmat([q[tq + 3], q[tq + 4], q[tq + 5], q[tq + 6]]);
    let w_world = mv(rot, [v[tv + 3], v[tv + 4], v[tv + 5]]);
    (pos, rot, w_world)
}

/// Desired bus position, attitude and angular velocity (world frame).
fn base_setpoint(d: &Data, l: &Layout, e: &Episode) -> (V3, M3, V3) {
    let (pt, rt, wt) = target_state(d, l);
    let spin = qmat(qexp(scale(e.l_hat, e.sync_rate * d.time())));
    let rot = mul3(spin, mul3(rt, e.base_offset));
    (add(pt, scale(e.l_hat, e.distance)), rot, add(wt, scale(e.l_hat, e.sync_rate)))
}

/// Bus position (world), attitude, linear velocity (world), angular velocity (body frame).
fn base_state(d: &Data, l: &Layout) -> (V3, Quat, V3, V3) {
    let q = d.qpos();
    let v = d.qvel();
    let (bq, bv) = (l.base_q, l.base_v);
    (
        [q[bq], q[bq + 1], q[bq + 2]],
        [q[bq + 3], q[bq + 4], q[bq + 5], q[bq + 6]],
        [v[bv], v[bv + 1], v[bv + 2]],
        [v[bv + 3], v[bv + 4], v[bv + 5]],
    )
}

/// Eq. 7 for the state in `d` (forwarded): τ = H·[PD₀; PD_m] + C·q̇ on the servicer's 13 DoF.
fn apply_control(
    d: &mut Data,
    l: &Layout,
    e: &Episode,
    c: &ServicerConfig,
    set_q: &[f64; 7],
    set_qd: &[f64; 7],
    mass: &mut [f64],
) {
    let nv = d.model().nv();
    d.full_mass_matrix(mass).expect("sized nv²");
    let (p, quat, v, w_local) = base_state(d, l);
    let (p_set, r_set, w_set) = base_setpoint(d, l, e);
    let r = qmat(quat);
    let mut acc = [0.0; 13];
    let pos_err = sub(p_set, p);
    let att_err = qlog(qmul(qconj(quat), mat_to_quat(r_set)));
    let w_err = sub(mtv(r, w_set), w_local);
    for k in 0..3 {
        acc[k] = KP_BASE * pos_err[k] + KD_BASE * (0.0 - v[k]);
        acc[3 + k] = KP_BASE * att_err[k] + KD_BASE * w_err[k];
    }
    for i in 0..7 {
        let q = d.qpos()[l.arm_q + i];
        let qd = d.qvel()[l.arm_v + i];
        acc[6 + i] = if c.locked_joint as usize == i + 1 {
            KP_LOCK * (e.lock_angle - q) + KD_LOCK * (0.0 - qd)
        } else {
            KP_ARM * (set_q[i] - q) + KD_ARM * (set_qd[i] - qd)
        };
    }
    let bias: [f64; 13] = std::array::from_fn(|i| d.qfrc_bias()[i]);
    let f = d.qfrc_applied_mut();
    for row in 0..13 {
        let mut t = bias[row];
        for col in 0..13 {
            t += mass[row * nv + col] * acc[col];
        }
        f[row] = t;
    }
    for x in &mut f[13..] {
        *x = 0.0;
    }
}

impl Env for ServicerEnv {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn physics_data(&self) -> &Data {
        &self.data
    }

    fn reset(&mut self, rng: &mut EnvRng, obs: &mut [f32], info: &mut [f32]) -> Result<()> {
        let c = self.config.clone();
        self.data.reset();
        // Target spin (body frame), section 6 / eq. 9.
        let deg = std::f64::consts::PI / 180.0;
        let w_t: V3 = if c.multi_axis {
            let wz: f64 = rng.gen_range(1.0..=3.0) * if rng.gen_bool(0.5) { 1.0 } else { -1.0 };
            let wy = rng.gen_range(0.10..=0.15) * wz.abs() * if rng.gen_bool(0.5) { 1.0 } else { -1.0 };
            [0.0, wy * deg, wz * deg]
        } else {
            let m = c.tumble_rate_max_deg_s;
            [0.0, 0.0, if m > 0.0 { rng.gen_range(-m..=m) * deg } else { 0.0 }]
        };
        let inertia = target_inertia(c.target_radius_m);
        let l_body = [inertia[0] * w_t[0], inertia[1] * w_t[1], inertia[2] * w_t[2]];
        // The target starts at the origin with the identity attitude: body frame = world frame.
        let l_hat = normalize_or(l_body, [0.0, 0.0, 1.0]);
        // The face toward the servicer: the one whose normal points along L̂.
        let face = if l_hat[2] >= 0.0 { 1.0 } else { -1.0 };
        let normal_t = [0.0, 0.0, face];
        let rho = c.target_radius_m * rng.gen::<f64>().sqrt();
        let phi = rng.gen_range(0.0..std::f64::consts::TAU);
        let grasp_t = [rho * phi.cos(), rho * phi.sin(), face * TARGET_HALF_HEIGHT];
        // Goal attitude: tool x into the face (−n), tool y along the target's y.
        let gx = scale(normal_t, -1.0);
        let gy = [0.0, 1.0, 0.0];
        let goal_rot_t = from_columns(gx, gy, cross(gx, gy));
        // Bus attitude: x toward the target (−L̂), y as close to the target's y as possible.
        let bx = scale(l_hat, -1.0);
        let by = normalize_or(sub(gy, scale(bx, dot(gy, bx))), [1.0, 0.0, 0.0]);
        let base_rot = from_columns(bx, by, cross(bx, by));
        let distance = NOMINAL_DISTANCE_M + if c.distance_offset_max_m > 0.0 { rng.gen_range(-c.distance_offset_max_m..=c.distance_offset_max_m) } else { 0.0 };
        let sync_rate = if c.sync_error_deg_s > 0.0 { rng.gen_range(-c.sync_error_deg_s..=c.sync_error_deg_s) * deg } else { 0.0 };
        let mut noise_offset = [0.0; 26];
        if c.nav_noise > 0.0 {
            for o in &mut noise_offset {
                let z: f64 = rng.sample(StandardNormal);
                *o = c.nav_noise * z;
            }
        }
        self.episode = Episode {
            l_hat,
            distance,
            sync_rate,
            base_offset: base_rot, // R_T(0) = I
            grasp_t,
            normal_t,
            goal_rot_t,
            lock_angle: 0.0,
            noise_offset,
        };
        let base_q = mat_to_quat(base_rot);
        let w_base_world = add(w_t, scale(l_hat, sync_rate));
        let w_base_local = mtv(base_rot, w_base_world);
        let l = &self.layout;
        let (bq, bv, aq, tq, tv) = (l.base_q, l.base_v, l.arm_q, l.target_q, l.target_v);
        {
            let qpos = self.data.qpos_mut();
            let p = scale(l_hat, distance);
            qpos[bq..bq + 3].copy_from_slice(&p);
            qpos[bq + 3..bq + 7].copy_from_slice(&base_q);
            qpos[tq..tq + 3].fill(0.0);
            qpos[tq + 3..tq + 7].copy_from_slice(&[1.0, 0.0, 0.0, 0.0]);
        }
        {
            let qvel = self.data.qvel_mut();
            qvel.fill(0.0);
            qvel[bv + 3..bv + 6].copy_from_slice(&w_base_local);
            qvel[tv + 3..tv + 6].copy_from_slice(&w_t);
        }
        self.data.set_time(0.0);
        // Initial joint angles: nominal + perturbation, redrawn while the arm starts in collision.
        let mut q0 = NOMINAL_Q;
        for _attempt in 0..50 {
            q0 = NOMINAL_Q;
            for (i, q) in q0.iter_mut().enumerate() {
                let p = c.joint_perturbation_deg * deg;
                if p > 0.0 {
                    *q += rng.gen_range(-p..=p);
                }
                let (lo, hi) = self.layout.joint_ranges[i];
                *q = q.clamp(lo, hi);
            }
            self.data.qpos_mut()[aq..aq + 7].copy_from_slice(&q0);
            self.data.kinematics();
            if !self.collided() {
                break;
            }
        }
        self.episode.lock_angle = if c.locked_joint > 0 { q0[c.locked_joint as usize - 1] } else { 0.0 };
        let _ = self.data.forward();
        self.set_q = q0;
        self.set_qd = [0.0; 7];
        self.clock.restart();
        let e = self.errors();
        self.potential = Self::potential(&e);
        info.fill(0.0);
        self.write_info(&e, info);
        self.write_obs(&e, rng, obs);
        Ok(())
    }

    fn step(&mut self, action: &[f32], rng: &mut EnvRng, obs: &mut [f32], info: &mut [f32]) -> Result<StepOutcome> {
        self.spec.action.check_input(action)?;
        let rate = self.config.max_joint_rate_rad_s;
        let mut qd = [0.0; 7];
        for i in 0..7 {
            qd[i] = f64::from(action[i].clamp(-1.0, 1.0)) * rate;
        }
        let mut unstable = None;
        for _ in 0..self.substeps {
            // Eq. 7 needs H and C·q̇ of the current state: computed inside the step, before the
            // accelerations (the RK4 integrator is kept).
            let (layout, episode, config) = (&self.layout, &self.episode, &self.config);
            let (set_q, set_qd, mass) = (&self.set_q, &self.set_qd, &mut self.mass);
            let w = self.data.step_with_control(|d| apply_control(d, layout, episode, config, set_q, set_qd, mass));
            if let Some(w) = w.instability() {
                unstable = Some(w);
                break;
            }
            // Integrate the rate set-points into angle set-points (eq. 5), within the ranges.
            for i in 0..7 {
                let (lo, hi) = self.layout.joint_ranges[i];
                let next = self.set_q[i] + qd[i] * PHYSICS_DT;
                self.set_q[i] = next.clamp(lo, hi);
                self.set_qd[i] = if next == self.set_q[i] { qd[i] } else { 0.0 };
            }
        }
        if let Some(w) = unstable {
            obs.copy_from_slice(&self.last_obs);
            info.fill(0.0);
            return Ok(StepOutcome::unstable(w));
        }
        let _ = self.data.forward();
        let e = self.errors();
        let inside = self.write_info(&e, info);
        let u = Self::potential(&e);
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
        let end = if terminated {
            Some(EndReason::Terminated("collision"))
        } else {
            time_up.then_some(EndReason::TimeLimit)
        };
        Ok(StepOutcome {
            reward: info[I_POT] + info[I_TIME] + info[I_COLL],
            terminated,
            truncated: !terminated && time_up,
            end,
        })
    }
}
