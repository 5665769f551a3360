//! `capsule-track` — a magnetically actuated soft capsule endoscope steered by 9
//! electromagnetic coils over a stomach floor, tracking desired poses along random trajectories,
//! after Yasin Almalioglu, Mehmet Turan et al., "Deep Learning Based Control of Magnetically
//! Actuated Soft Capsule Endoscopes" (`shared/papers/000…`, sections II.A–B, III.A–D, eq. 2).
//!
//! **Actuation.** The authors' calibrated coil model (models/capsule/, from their public
//! repository): 9 point dipoles whose moments are linear in the 9 currents (27 × 9 matrix). The
//! field at the magnet B(p) = Σ dipole fields; torque m × B and force ∇(m·B) from the analytic
//! gradient (src/physics/coils.rs), applied to the capsule at **every 2 ms physics substep** from
//! its current pose (mj_step1 → wrench → mj_step2). Action: 9 commanded currents in [-1, 1] ×
//! `max_current_a` (5 A, the paper's saturation); the actual currents follow at most
//! `slew_rate_a_s` (0.5 A/s, the paper's limit) per substep and are part of the observation.
//! Control at `control_hz` (5 Hz, the paper's rate; up to 20 Hz, which its controller reached).
//!
//! **Capsule.** A MuJoCo capsule 27 mm long, 11 mm in diameter (the brief's 26–28 × 11 mm;
//! MASCE-class devices), 4.0 g (our figure: shell + camera + battery + magnet at a mean density
//! of ~1.8 g/cm³ over its 2.2 cm³), its body x axis the magnet's axis. The magnet: an axially
//! magnetised NdFeB cylinder Ø6 × 6 mm, grade N45 (Br ≈ 1.35 T): m = Br·V/μ0 =
//! 1.35 · 1.70e-7 / 1.2566e-6 ≈ 0.18 A·m², rounded to **0.2 A·m²** (`magnet_moment_am2`; the
//! brief's range 0.1–0.4). At ±5 A the array makes ~20 mT at the workspace (tested), so
//! torques reach ~4e-3 N·m and gradient forces a few 1e-2 N against the capsule's 0.039 N weight.
//!
//! **Stomachs** (src/physics/stomach.rs): seeded heightfield bowls with rugae; `train-0…4`,
//! `test-0…11`, and the 7 × 6 cm `glass-box` at `box_position` 0…5. Friction, contact softness
//! and viscous drag vary per stomach within documented ranges; the drag is applied with the
//! magnetic wrench.
//!
//! **Task.** Desired poses follow random motions inside the stomach's region: each motion lasts
//! 2–5 s at a constant rate drawn uniformly within the paper's limits (|v_x|, |v_y| ≤
//! 2.30 cm/s; |ω_x|, |ω_y| ≤ 0.52 rad/s), shortened or reversed to stay inside the region and
//! within ±`max_tilt_rad` of horizontal. `motion`: "rotation" (position held, the desired axis
//! turns), "translation" (axis held, position moves) or "combined" — the paper's curriculum.
//! The desired position rides on the floor (z = floor + capsule radius).
//!
//! **Orientation.** A field cannot act on the roll about the magnet axis, and a dipole's field
//! does not reveal it, so the pose tracked is the position and the unit **axis** w (a point on
//! the sphere: no discontinuities). ‖w − w′‖ = 2 sin(Δ/2) ≈ Δ, the angle between the axes.
//!
//! **Reward (eq. 2)** in centimetres: r = −(‖p − p′‖ + α‖w − w′‖ + β‖p_t − p_{t−1}‖ +
//! θ·1[‖v‖ ≥ v_safe]), v_safe = 2.3 cm/s and θ = 5 as the paper. α = 6 cm: the paper's training
//! criterion pairs 3.0 mm with 0.05 rad, and α = 0.3 cm / 0.05 rad weighs the two equally.
//! β = 0.5: the step term damps jerky motion, and below 1 following a moving target (cost β·|Δp|)
//! stays cheaper than falling behind (cost |Δp| more error every step). Reward and errors always
//! use the true pose (the paper evaluated with Optitrack).
//!
//! **Localisation.** `optitrack`: the observation holds the true pose. `hall`: the pose
//! estimated from 64 three-axis Hall sensors 6 cm above the workspace (σ = 2 µT per axis,
//! `hall_noise_t`), by separable least squares on the dipole field (src/physics/hall.rs);
//! velocities from differences of successive fixes.
//!
//! | Action (9) | commanded coil currents in [-1, 1] × max_current_a |
//! |---|---|
//! | **Observation (36)** | position (cm, from the workspace centre; z from its plane), axis, velocity (cm/s), angular velocity (rad/s, world), desired position, desired velocity, desired axis, desired axis rate, desired − actual position (cm), actual currents / max_current_a |
//! | **Info** | the four reward terms; translational_error_mm, orientational_error_rad, speed_cm_s, field_T, force_N, torque_Nm (magnitudes at the last substep), motion_id, localization_error_mm, x_cm, y_cm |
//! | **Episode end** | truncation after episode_s (60 s = 300 steps at 5 Hz); terminated (`left_workspace`) if the capsule leaves the workspace by 2 cm or the floor; MuJoCo blow-ups truncate with `unstable:<warning>` |
//!
//! Version history: v0 — first version.

pub mod coils;
pub mod hall;
pub mod stomach;

use std::sync::Arc;

use rand::Rng;

use super::{
    parse_config, run_controlled_substeps, run_substeps, EndReason, Env, EnvConfig, EnvContext, EnvEntry,
    EnvSpec, EpisodeClock, InfoSpec, StepOutcome, TensorSpec,
};
use crate::rng::EnvRng;
use crate::mujoco::{BodyId, Data, Model};
use crate::physics::rotation::{add, cross, mv, norm, qexp, qrot, scale, sub, V3};
use coils::{CoilArray, N_COILS};
use hall::HallArray;
use stomach::{Stomach, StomachId, GLASS_BOX_M, WORKSPACE_HALF_M, WORKSPACE_Z_M};
use crate::{env_config, Error, Result};

/// Registry entry.
pub const ENTRY: EnvEntry = EnvEntry {
    id: "capsule-track",
    summary: "magnetic capsule endoscope steered by 9 coils over seeded stomach floors, tracking random poses (paper 000)",
    config_schema: CapsuleTrackConfig::schema,
    make: |ctx, config| Ok(Box::new(CapsuleTrackEnv::new(ctx, parse_config("capsule-track", config)?)?)),
};

/// Physics time step (s).
pub const PHYSICS_DT: f64 = 0.002;
/// Capsule radius (m): 11 mm diameter.
pub const CAPSULE_RADIUS_M: f64 = 0.0055;
/// Half-length of the capsule's cylindrical part (m): (27 − 11)/2 mm.
pub const CAPSULE_HALF_CYL_M: f64 = 0.008;
/// Capsule mass (kg).
pub const CAPSULE_MASS_KG: f64 = 0.004;

env_config! {
    /// Config of the `capsule-track` env.
    pub struct CapsuleTrackConfig {
        /// Floor: "train-0"…"train-4", "test-0"…"test-11" or "glass-box".
        pub stomach: String = "train-0".to_string(), unit = "none";
        /// Position of the glass box, 0…5 (3 × 2 grid over the workspace; with "glass-box").
        pub box_position: u32 = 0, unit = "none";
        /// Curriculum stage: "rotation", "translation" or "combined".
        pub motion: String = "combined".to_string(), unit = "none";
        /// Pose feedback: "optitrack" (exact) or "hall" (64 Hall sensors, least squares).
        pub localization: String = "optitrack".to_string(), unit = "none";
        /// Control rate; 500 Hz / control_hz must be a whole number of physics steps.
        pub control_hz: f64 = 5.0, unit = "Hz";
        /// Current saturation (the paper: 5 A).
        pub max_current_a: f64 = 5.0, unit = "A";
        /// Slew-rate limit of the currents (the paper: 0.5 A/s).
        pub slew_rate_a_s: f64 = 0.5, unit = "A/s";
        /// Dipole moment of the capsule magnet.
        pub magnet_moment_am2: f64 = 0.2, unit = "A·m²";
        /// Episode length.
        pub episode_s: f64 = 60.0, unit = "s";
        /// Trajectory limit on |v_x| and |v_y| (the paper: 2.30 cm/s).
        pub max_speed_cm_s: f64 = 2.3, unit = "cm/s";
        /// Trajectory limit on |ω_x| and |ω_y| (the paper: 0.52 rad/s).
        pub max_rate_rad_s: f64 = 0.52, unit = "rad/s";
        /// Shortest motion.
        pub motion_min_s: f64 = 2.0, unit = "s";
        /// Longest motion.
        pub motion_max_s: f64 = 5.0, unit = "s";
        /// Largest tilt of the desired axis out of the horizontal plane.
        pub max_tilt_rad: f64 = 0.5, unit = "rad";
        /// Eq. 2's α: weight of the axis error (cm per unit of ‖w − w′‖ ≈ rad).
        pub alpha_cm: f64 = 6.0, unit = "cm";
        /// Eq. 2's β: weight of the step length.
        pub beta: f64 = 0.5, unit = "none";
        /// Eq. 2's θ: penalty for exceeding v_safe (the paper: 5).
        pub theta: f64 = 5.0, unit = "cm";
        /// Eq. 2's v_safe (the paper: 2.3 cm/s).
        pub v_safe_cm_s: f64 = 2.3, unit = "cm/s";
        /// Hall sensor noise, standard deviation per axis.
        pub hall_noise_t: f64 = 2e-6, unit = "T";
    }
}

impl EnvConfig for CapsuleTrackConfig {
    fn schema() -> Vec<super::ConfigField> {
        Self::schema_fields()
    }
    fn validate(&self) -> std::result::Result<(), String> {
        StomachId::parse(&self.stomach, self.box_position).map_err(|e| e.to_string())?;
        if !["rotation", "translation", "combined"].contains(&self.motion.as_str()) {
            return Err(format!("motion must be \"rotation\", \"translation\" or \"combined\", got {:?}", self.motion));
        }
        if !["optitrack", "hall"].contains(&self.localization.as_str()) {
            return Err(format!("localization must be \"optitrack\" or \"hall\", got {:?}", self.localization));
        }
        let sub = 1.0 / (self.control_hz * PHYSICS_DT);
        if !(self.control_hz >= 1.0 && self.control_hz <= 20.0 && (sub - sub.round()).abs() < 1e-6) {
            return Err(format!("control_hz must be in [1, 20] with 500/control_hz whole (5, 10, 20, …), got {}", self.control_hz));
        }
        let ranges = [
            ("max_current_a", self.max_current_a, 0.01, 50.0),
            ("slew_rate_a_s", self.slew_rate_a_s, 1e-3, 1e6),
            ("magnet_moment_am2", self.magnet_moment_am2, 0.0, 2.0),
            ("episode_s", self.episode_s, 1.0, 3600.0),
            ("max_speed_cm_s", self.max_speed_cm_s, 0.0, 10.0),
            ("max_rate_rad_s", self.max_rate_rad_s, 0.0, 5.0),
            ("motion_min_s", self.motion_min_s, 0.2, 60.0),
            ("max_tilt_rad", self.max_tilt_rad, 0.0, 1.4),
            ("alpha_cm", self.alpha_cm, 0.0, 1e3),
            ("beta", self.beta, 0.0, 1e3),
            ("theta", self.theta, 0.0, 1e3),
            ("v_safe_cm_s", self.v_safe_cm_s, 0.0, 100.0),
            ("hall_noise_t", self.hall_noise_t, 0.0, 1e-3),
        ];
        for (name, v, lo, hi) in ranges {
            if !(v.is_finite() && (lo..=hi).contains(&v)) {
                return Err(format!("{name} must be in [{lo}, {hi}], got {v}"));
            }
        }
        if !(self.motion_max_s >= self.motion_min_s && self.motion_max_s <= 60.0) {
            return Err(format!("motion_max_s must be in [motion_min_s, 60], got {}", self.motion_max_s));
        }
        Ok(())
    }
}

/// Info indices.
const I_POS: usize = 0;
const I_ORI: usize = 1;
const I_STEP: usize = 2;
const I_SPEED: usize = 3;
const I_ETRANS: usize = 4;
const I_EORI: usize = 5;
const I_VEL: usize = 6;
const I_FIELD: usize = 7;
const I_FORCE: usize = 8;
const I_TORQUE: usize = 9;
const I_MOTION: usize = 10;
const I_LOC: usize = 11;
const I_X: usize = 12;
const I_Y: usize = 13;

/// The MJCF of a floor with the capsule above it (the heightfield's data is written after
/// loading).
pub fn scene_xml(stomach: &Stomach) -> String {
    let p = &stomach.params;
    let contact = format!(r#"friction="{} 0.005 0.0001" solref="{} 1""#, p.friction, p.contact_timeconst_s);
    let floor = if stomach.is_glass_box() {
        let c = p.centre_m;
        let (hx, hy, t, h) = (GLASS_BOX_M[0] / 2.0, GLASS_BOX_M[1] / 2.0, 0.003, 0.02);
        format!(
            r#"<geom name="floor" type="box" size="0.2 0.15 0.005" pos="0 0 {z0}" {contact}/>
    <geom name="wall_xp" type="box" size="{t} {wy} {h}" pos="{xp} {cy} {zw}" {contact}/>
    <geom name="wall_xn" type="box" size="{t} {wy} {h}" pos="{xn} {cy} {zw}" {contact}/>
    <geom name="wall_yp" type="box" size="{wx} {t} {h}" pos="{cx} {yp} {zw}" {contact}/>
    <geom name="wall_yn" type="box" size="{wx} {t} {h}" pos="{cx} {yn} {zw}" {contact}/>"#,
            z0 = WORKSPACE_Z_M - 0.005,
            zw = WORKSPACE_Z_M + h,
            wy = hy + 2.0 * t,
            wx = hx + 2.0 * t,
            xp = c[0] + hx + t,
            xn = c[0] - hx - t,
            yp = c[1] + hy + t,
            yn = c[1] - hy - t,
            cx = c[0],
            cy = c[1],
        )
    } else {
        format!(r#"<geom name="floor" type="hfield" hfield="stomach" pos="0 0 {WORKSPACE_Z_M}" {contact}/>"#)
    };
    let asset = if stomach.is_glass_box() {
        String::new()
    } else {
        format!(
            r#"<asset><hfield name="stomach" nrow="{}" ncol="{}" size="{} {} {} 0.01"/></asset>"#,
            stomach.nrow,
            stomach.ncol,
            stomach.half_m[0],
            stomach.half_m[1],
            stomach.max_height().max(1e-4)
        )
    };
    format!(
        r#"<mujoco model="capsule-track">
  <option timestep="{PHYSICS_DT}" gravity="0 0 -9.81" integrator="Euler"/>
  {asset}
  <worldbody>
    {floor}
    <body name="capsule" pos="0 0 {z}">
      <freejoint name="capsule_free"/>
      <geom name="shell" type="capsule" fromto="-{CAPSULE_HALF_CYL_M} 0 0 {CAPSULE_HALF_CYL_M} 0 0" size="{CAPSULE_RADIUS_M}" mass="{CAPSULE_MASS_KG}" {contact}/>
    </body>
  </worldbody>
</mujoco>"#,
        z = WORKSPACE_Z_M + 0.05
    )
}

fn load_model(ctx: &EnvContext, stomach: &Stomach) -> Result<Arc<Model>> {
    ctx.cached(&format!("capsule-track:{}", stomach.id.name()), || {
        let mut m = Model::from_xml_string(&scene_xml(stomach), ctx.load_options())?;
        if !stomach.is_glass_box() {
            let top = stomach.max_height().max(1e-4);
            let data = m.hfield_data_mut(0);
            // MuJoCo's heightfield rows run along y from −size_y, columns along x.
            for (dst, h) in data.iter_mut().zip(&stomach.heights) {
                *dst = (h / top) as f32;
            }
        }
        Ok(m)
    })
}

/// One motion of the desired trajectory.
#[derive(Clone, Copy, Debug, Default)]
struct Motion {
    start_p: [f64; 2],
    start_w: V3,
    v: [f64; 2],
    omega: [f64; 2],
    duration: f64,
    elapsed: f64,
}

impl Motion {
    fn position(&self, t: f64) -> [f64; 2] {
        [self.start_p[0] + self.v[0] * t, self.start_p[1] + self.v[1] * t]
    }
    fn axis(&self, t: f64) -> V3 {
        qrot(qexp([self.omega[0] * t, self.omega[1] * t, 0.0]), self.start_w)
    }
}

/// The env.
pub struct CapsuleTrackEnv {
    config: CapsuleTrackConfig,
    spec: EnvSpec,
    data: Data,
    stomach: Arc<Stomach>,
    coils: CoilArray,
    hall: HallArray,
    capsule: BodyId,
    substeps: u32,
    clock: EpisodeClock,
    currents: [f64; N_COILS],
    motion: Motion,
    motion_id: u32,
    prev_p: V3,
    est_p: V3,
    est_w: V3,
    est_v: V3,
    est_omega: V3,
    last_wrench: (V3, V3, V3),
    last_obs: Vec<f32>,
}

impl CapsuleTrackEnv {
    /// Builds the env.
    ///
    /// # Errors
    /// Invalid configs (checked by [`parse_config`]) and MuJoCo errors.
    pub fn new(ctx: &EnvContext, config: CapsuleTrackConfig) -> Result<Self> {
        let id = StomachId::parse(&config.stomach, config.box_position)?;
        let stomach = Arc::new(Stomach::generate(id));
        let model = load_model(ctx, &stomach)?;
        let capsule = model.body("capsule")?;
        let substeps = (1.0 / (config.control_hz * PHYSICS_DT)).round() as u32;
        let max_steps = (config.episode_s * config.control_hz).round().max(1.0) as u32;
        let inf = (f32::NEG_INFINITY, f32::INFINITY);
        let pos_b = vec![(-25.0, 25.0), (-25.0, 25.0), (-10.0, 20.0)];
        let unit = vec![(-1.0, 1.0); 3];
        let observation = TensorSpec::from_fields(
            "observation",
            vec![
                ("position".into(), "capsule position (cm): x, y from the workspace centre, z above its plane".into(), pos_b.clone()),
                ("axis".into(), "unit magnet axis (world)".into(), unit.clone()),
                ("velocity".into(), "capsule velocity (cm/s)".into(), vec![inf; 3]),
                ("angular_velocity".into(), "capsule angular velocity (rad/s, world)".into(), vec![inf; 3]),
                ("desired_position".into(), "desired position (cm)".into(), pos_b),
                ("desired_velocity".into(), "desired velocity (cm/s)".into(), vec![inf; 3]),
                ("desired_axis".into(), "desired unit axis".into(), unit),
                ("desired_axis_rate".into(), "rate of the desired axis (1/s)".into(), vec![inf; 3]),
                ("position_error".into(), "desired − actual position (cm)".into(), vec![inf; 3]),
                ("currents".into(), "actual coil currents / max_current_a".into(), vec![(-1.0, 1.0); N_COILS]),
            ],
        );
        let action = TensorSpec::from_fields(
            "action",
            vec![("currents".into(), format!("commanded coil currents in [-1, 1] × {} A", config.max_current_a), vec![(-1.0, 1.0); N_COILS])],
        );
        let spec = EnvSpec {
            id: "capsule-track".into(),
            observation,
            action,
            info: vec![
                InfoSpec::reward("reward_position", "−‖p − p′‖ (cm)"),
                InfoSpec::reward("reward_orientation", "−α‖w − w′‖"),
                InfoSpec::reward("reward_step", "−β‖p_t − p_(t−1)‖ (cm)"),
                InfoSpec::reward("reward_speed", "−θ when ‖v‖ ≥ v_safe"),
                InfoSpec::metric("translational_error_mm", "mm", "‖p − p′‖, true pose"),
                InfoSpec::metric("orientational_error_rad", "rad", "angle between the capsule axis and the desired axis"),
                InfoSpec::metric("speed_cm_s", "cm/s", "capsule speed ‖v‖"),
                InfoSpec::metric("field_T", "T", "|B| of the coils at the capsule (last substep)"),
                InfoSpec::metric("force_N", "N", "|∇(m·B)| on the capsule (last substep)"),
                InfoSpec::metric("torque_Nm", "N·m", "|m × B| on the capsule (last substep)"),
                InfoSpec::metric("motion_id", "", "index of the desired motion in the episode"),
                InfoSpec::metric("localization_error_mm", "mm", "‖estimated − true position‖ (0 with optitrack)"),
                InfoSpec::metric("x_cm", "cm", "true x from the workspace centre"),
                InfoSpec::metric("y_cm", "cm", "true y from the workspace centre"),
            ],
            control_period_s: 1.0 / config.control_hz,
            physics_steps_per_step: substeps,
            max_episode_steps: max_steps,
            reward_max_per_step: Some(0.0),
        };
        Ok(CapsuleTrackEnv {
            last_obs: vec![0.0; spec.observation.size()],
            hall: HallArray::new(config.hall_noise_t),
            clock: EpisodeClock::new(max_steps),
            data: Data::new(model),
            coils: CoilArray::paper(),
            config,
            spec,
            stomach,
            capsule,
            substeps,
            currents: [0.0; N_COILS],
            motion: Motion::default(),
            motion_id: 0,
            prev_p: [0.0; 3],
            est_p: [0.0; 3],
            est_w: [1.0, 0.0, 0.0],
            est_v: [0.0; 3],
            est_omega: [0.0; 3],
            last_wrench: ([0.0; 3], [0.0; 3], [0.0; 3]),
        })
    }

    /// The floor.
    pub fn stomach(&self) -> &Stomach {
        &self.stomach
    }

    /// The actual coil currents (A).
    pub fn currents(&self) -> [f64; N_COILS] {
        self.currents
    }

    /// The capsule's position (m, coil frame) and unit magnet axis.
    pub fn pose(&self) -> (V3, V3) {
        let b = self.capsule.index();
        let x = &self.data.xmat()[9 * b..9 * b + 9];
        (self.data.body_pos(self.capsule), [x[0], x[3], x[6]])
    }

    /// The capsule's linear (m/s) and angular (rad/s, world) velocity.
    pub fn velocity(&self) -> (V3, V3) {
        let q = self.data.qvel();
        let b = self.capsule.index();
        let x = &self.data.xmat()[9 * b..9 * b + 9];
        let r: [f64; 9] = std::array::from_fn(|i| x[i]);
        ([q[0], q[1], q[2]], mv(r, [q[3], q[4], q[5]]))
    }

    /// The desired position (m) and axis now.
    pub fn desired(&self) -> (V3, V3) {
        let t = self.motion.elapsed;
        let xy = self.motion.position(t);
        ([xy[0], xy[1], self.floor_z(xy) + CAPSULE_RADIUS_M], self.motion.axis(t))
    }

    /// The magnet's dipole moment (A·m²).
    pub fn magnet_moment(&self) -> V3 {
        scale(self.pose().1, self.config.magnet_moment_am2)
    }

    /// The coil array.
    pub fn coils(&self) -> &CoilArray {
        &self.coils
    }

    /// Places the capsule at rest at `p` with its axis at `yaw` (horizontal), for tests.
    pub fn place(&mut self, p: V3, yaw: f64) {
        let q = self.data.qpos_mut();
        q[0..3].copy_from_slice(&p);
        let h = 0.5 * yaw;
        q[3..7].copy_from_slice(&[h.cos(), 0.0, 0.0, h.sin()]);
        self.data.qvel_mut().fill(0.0);
        self.data.kinematics();
        self.prev_p = p;
    }

    fn floor_z(&self, xy: [f64; 2]) -> f64 {
        WORKSPACE_Z_M + self.stomach.height_at(xy[0], xy[1])
    }

    fn draw_motion(&mut self, rng: &mut EnvRng, start_p: [f64; 2], start_w: V3) {
        let c = &self.config;
        let (translate, rotate) = match c.motion.as_str() {
            "rotation" => (false, true),
            "translation" => (true, false),
            _ => (true, true),
        };
        let (centre, half) = self.stomach.region;
        let mut duration = rng.gen_range(c.motion_min_s..=c.motion_max_s);
        let s = c.max_speed_cm_s * 0.01;
        let mut v = if translate { [rng.gen_range(-s..=s), rng.gen_range(-s..=s)] } else { [0.0; 2] };
        let w = c.max_rate_rad_s;
        let mut omega = if rotate { [rng.gen_range(-w..=w), rng.gen_range(-w..=w)] } else { [0.0; 2] };
        // Stay inside the region: reverse a velocity component that would leave it soon, then
        // shorten the motion to the time it takes to reach the border.
        for k in 0..2 {
            let (lo, hi) = (centre[k] - half[k], centre[k] + half[k]);
            let p = start_p[k].clamp(lo, hi);
            let room = if v[k] > 0.0 { hi - p } else { p - lo };
            if v[k] != 0.0 && room / v[k].abs() < c.motion_min_s {
                v[k] = -v[k];
            }
            let room = if v[k] > 0.0 { hi - p } else { p - lo };
            if v[k] != 0.0 {
                duration = duration.min((room / v[k].abs()).max(0.0));
            }
        }
        // Keep the desired axis within ±max_tilt of horizontal: the time (checked every 50 ms)
        // until it would leave; reverse the rotation when that is shorter than a motion.
        let max_z = c.max_tilt_rad.sin() + 1e-12;
        let tilt_limit = |m: &Motion| {
            (0..=(duration / 0.05) as usize)
                .map(|k| k as f64 * 0.05)
                .find(|&t| m.axis(t)[2].abs() > max_z)
                .map_or(duration, |t| (t - 0.05).max(0.0))
        };
        let mut limit = tilt_limit(&Motion { start_p, start_w, v, omega, duration, elapsed: 0.0 });
        if limit < c.motion_min_s.min(duration) {
            omega = [-omega[0], -omega[1]];
            limit = tilt_limit(&Motion { start_p, start_w, v, omega, duration, elapsed: 0.0 });
        }
        duration = duration.min(limit).max(1.0 / c.control_hz);
        self.motion = Motion { start_p, start_w, v, omega, duration, elapsed: 0.0 };
    }

    fn measure(&mut self, rng: &mut EnvRng, first: bool) {
        let (p, w) = self.pose();
        let (v, omega) = self.velocity();
        if self.config.localization == "hall" {
            let m = scale(w, self.config.magnet_moment_am2);
            if first {
                self.hall.restart(p);
            }
            let readings = self.hall.read(&self.coils, &self.currents, p, m, rng);
            let fix = self.hall.locate(&self.coils, &self.currents, &readings);
            let w_hat = {
                let n = norm(fix.moment);
                if n > 1e-9 { scale(fix.moment, 1.0 / n) } else { self.est_w }
            };
            let dt = self.spec.control_period_s;
            if first {
                self.est_v = [0.0; 3];
                self.est_omega = [0.0; 3];
            } else {
                self.est_v = scale(sub(fix.position, self.est_p), 1.0 / dt);
                self.est_omega = scale(cross(self.est_w, w_hat), 1.0 / dt);
            }
            self.est_p = fix.position;
            self.est_w = w_hat;
        } else {
            (self.est_p, self.est_w, self.est_v, self.est_omega) = (p, w, v, omega);
        }
    }

    fn write_obs(&mut self, obs: &mut [f32]) {
        let cm = |p: V3| [p[0] * 100.0, p[1] * 100.0, (p[2] - WORKSPACE_Z_M) * 100.0];
        let (dp, dw) = self.desired();
        let m = &self.motion;
        let dz_rate = {
            let t = m.elapsed;
            let a = m.position(t);
            let b = m.position(t + 0.01);
            (self.floor_z(b) - self.floor_z(a)) / 0.01
        };
        let dv = [m.v[0] * 100.0, m.v[1] * 100.0, dz_rate * 100.0];
        let dw_rate = cross([m.omega[0], m.omega[1], 0.0], dw);
        let p = cm(self.est_p);
        let d = cm(dp);
        let mut k = 0;
        let mut put = |vals: &[f64]| {
            for &x in vals {
                obs[k] = x as f32;
                k += 1;
            }
        };
        put(&p);
        put(&self.est_w);
        put(&scale(self.est_v, 100.0));
        put(&self.est_omega);
        put(&d);
        put(&dv);
        put(&dw);
        put(&dw_rate);
        put(&sub(d, p));
        let cur: Vec<f64> = self.currents.iter().map(|i| i / self.config.max_current_a).collect();
        put(&cur);
        self.last_obs.copy_from_slice(obs);
    }

    /// Writes the info row; returns the reward.
    fn write_info(&self, info: &mut [f32], with_reward: bool) -> f32 {
        let c = &self.config;
        let (p, w) = self.pose();
        let (v, _) = self.velocity();
        let (dp, dw) = self.desired();
        let e_p = norm(sub(p, dp)) * 100.0;
        let e_w = norm(sub(w, dw));
        let step = norm(sub(p, self.prev_p)) * 100.0;
        let speed = norm(v) * 100.0;
        let terms = [-e_p, -c.alpha_cm * e_w, -c.beta * step, if speed >= c.v_safe_cm_s { -c.theta } else { 0.0 }];
        info.fill(0.0);
        if with_reward {
            for (k, t) in terms.iter().enumerate() {
                info[k] = *t as f32;
            }
        }
        info[I_ETRANS] = (e_p * 10.0) as f32;
        info[I_EORI] = (2.0 * (0.5 * e_w).clamp(-1.0, 1.0).asin()) as f32;
        info[I_VEL] = speed as f32;
        info[I_FIELD] = norm(self.last_wrench.0) as f32;
        info[I_FORCE] = norm(self.last_wrench.1) as f32;
        info[I_TORQUE] = norm(self.last_wrench.2) as f32;
        info[I_MOTION] = self.motion_id as f32;
        info[I_LOC] = (norm(sub(self.est_p, p)) * 1000.0) as f32;
        info[I_X] = (p[0] * 100.0) as f32;
        info[I_Y] = (p[1] * 100.0) as f32;
        if with_reward {
            (info[I_POS] + info[I_ORI] + info[I_STEP] + info[I_SPEED]) as f32
        } else {
            0.0
        }
    }

    fn out_of_bounds(&self) -> bool {
        let (p, _) = self.pose();
        let floor = self.floor_z([p[0], p[1]]);
        p[0].abs() > WORKSPACE_HALF_M[0] + 0.02
            || p[1].abs() > WORKSPACE_HALF_M[1] + 0.02
            || p[2] < floor - 0.01
            || p[2] > WORKSPACE_Z_M + 0.1
    }
}

/// The magnetic wrench plus drag, written into the capsule's xfrc_applied; returns (B, F, τ).
fn apply_wrench(d: &mut Data, capsule: usize, coils: &CoilArray, currents: &[f64], moment: f64, drag: (f64, f64)) -> (V3, V3, V3) {
    let p = [d.xpos()[3 * capsule], d.xpos()[3 * capsule + 1], d.xpos()[3 * capsule + 2]];
    let x = &d.xmat()[9 * capsule..9 * capsule + 9];
    let axis = [x[0], x[3], x[6]];
    let r: [f64; 9] = std::array::from_fn(|i| x[i]);
    let m = scale(axis, moment);
    let (b, f, tau) = coils.field_and_wrench(p, m, currents);
    let q = d.qvel();
    let v = [q[0], q[1], q[2]];
    let w = mv(r, [q[3], q[4], q[5]]);
    let fd = add(f, scale(v, -drag.0));
    let td = add(tau, scale(w, -drag.1));
    let x = &mut d.xfrc_applied_mut()[6 * capsule..6 * capsule + 6];
    x[..3].copy_from_slice(&fd);
    x[3..].copy_from_slice(&td);
    (b, f, tau)
}

impl Env for CapsuleTrackEnv {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn physics_data(&self) -> &Data {
        &self.data
    }

    fn reset(&mut self, rng: &mut EnvRng, obs: &mut [f32], info: &mut [f32]) -> Result<()> {
        self.data.reset();
        self.currents = [0.0; N_COILS];
        let (centre, half) = self.stomach.region;
        let xy = [centre[0] + rng.gen_range(-half[0]..=half[0]), centre[1] + rng.gen_range(-half[1]..=half[1])];
        let yaw = rng.gen_range(-std::f64::consts::PI..std::f64::consts::PI);
        self.place([xy[0], xy[1], self.floor_z(xy) + CAPSULE_RADIUS_M + 0.002], yaw);
        // Settle onto the floor with the coils off.
        let cap = self.capsule.index();
        let drag = (self.stomach.params.linear_damping, self.stomach.params.angular_damping);
        let (coils, moment) = (&self.coils, self.config.magnet_moment_am2);
        let zero = [0.0; N_COILS];
        if let Some(w) = run_substeps(&mut self.data, 150, |d| {
            let _ = apply_wrench(d, cap, coils, &zero, moment, drag);
        }) {
            return Err(Error::Internal(format!("capsule-track: the capsule did not settle on {} ({w:?})", self.stomach.id.name())));
        }
        self.data.xfrc_applied_mut().fill(0.0);
        let (p, w) = self.pose();
        self.prev_p = p;
        self.motion_id = 0;
        self.draw_motion(rng, [p[0], p[1]], w);
        self.clock.restart();
        self.last_wrench = ([0.0; 3], [0.0; 3], [0.0; 3]);
        self.measure(rng, true);
        self.write_obs(obs);
        let _ = self.write_info(info, false);
        Ok(())
    }

    fn step(&mut self, action: &[f32], rng: &mut EnvRng, obs: &mut [f32], info: &mut [f32]) -> Result<StepOutcome> {
        self.spec.action.check_input(action)?;
        let c = &self.config;
        let command: [f64; N_COILS] = std::array::from_fn(|k| f64::from(action[k].clamp(-1.0, 1.0)) * c.max_current_a);
        let max_delta = c.slew_rate_a_s * PHYSICS_DT;
        let cap = self.capsule.index();
        let drag = (self.stomach.params.linear_damping, self.stomach.params.angular_damping);
        let (coils, moment) = (&self.coils, c.magnet_moment_am2);
        let currents = &mut self.currents;
        let last = &mut self.last_wrench;
        self.prev_p = {
            let b = cap;
            [self.data.xpos()[3 * b], self.data.xpos()[3 * b + 1], self.data.xpos()[3 * b + 2]]
        };
        let unstable = run_controlled_substeps(&mut self.data, self.substeps, |d| {
            for (i, cmd) in currents.iter_mut().zip(&command) {
                *i += (cmd - *i).clamp(-max_delta, max_delta);
            }
            *last = apply_wrench(d, cap, coils, currents, moment, drag);
        });
        if let Some(w) = unstable {
            obs.copy_from_slice(&self.last_obs);
            info.fill(0.0);
            return Ok(StepOutcome::unstable(w));
        }
        // Advance the desired trajectory; a finished motion starts the next from where the
        // desired pose is.
        let dt = self.spec.control_period_s;
        self.motion.elapsed += dt;
        if self.motion.elapsed >= self.motion.duration - 1e-9 {
            let t = self.motion.duration;
            let (p_end, w_end) = (self.motion.position(t), self.motion.axis(t));
            self.motion_id += 1;
            self.draw_motion(rng, p_end, w_end);
        }
        self.measure(rng, false);
        self.write_obs(obs);
        let reward = self.write_info(info, true);
        let time_up = self.clock.tick();
        let terminated = self.out_of_bounds();
        let end = if terminated {
            Some(EndReason::Terminated("left_workspace"))
        } else {
            time_up.then_some(EndReason::TimeLimit)
        };
        Ok(StepOutcome { reward, terminated, truncated: !terminated && time_up, end })
    }
}
