//! `capsule-track` — a magnetically actuated soft capsule endoscope steered by 9
//! electromagnetic coils over a stomach floor, tracking desired poses along random trajectories,
//! after "Learning to Navigate Endoscopic Capsule Robots" (`shared/papers/000…`, sections
//! II.A–B, III.A–D, eq. 2).
//!
//! **Actuation.** The authors' calibrated coil model (models/capsule/, from their public
//! repository): 9 point dipoles whose moments are linear in the 9 currents (27 × 9 matrix). The
//! field at the magnet B(p) = Σ dipole fields; torque m × B and force ∇(m·B) from the analytic
//! gradient ([`coils`]), applied to the capsule at **every 2 ms physics substep** from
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
//! **Stomachs** ([`stomach`]): seeded heightfield bowls with rugae; `train-0…4`,
//! `test-0…11`, and the 7 × 6 cm `glass-box` at `box_position` 0…5. Friction, contact softness
//! and viscous drag vary per stomach within documented ranges; the drag is applied with the
//! magnetic wrench. The floors' sliding friction (`tissue_friction`, default "wet") is μ ∈
//! [0.005, 0.05], the range measured for sleds on wet porcine bowel mucosa (sources at
//! [`TissueFriction`]); v0's unsourced [0.2, 0.5] ("dry") was ten times that, and with it the
//! coils cannot slide the capsule along its axis, one way or the other, at most places of the
//! workspace (tools/capsule_coil_authority.py).
//!
//! **Task.** Desired poses follow random motions inside the stomach's region: each motion lasts
//! 2–5 s at a constant rate drawn uniformly within the paper's limits (|v_x|, |v_y| ≤
//! 2.30 cm/s; each axis-rate component ≤ 0.52 rad/s), shortened or reversed to stay inside the
//! region and within ±`max_tilt_rad` of horizontal. `motion`: "rotation" (position held, the
//! desired axis turns), "translation" (axis held, position moves) or "combined" — the paper's
//! curriculum. `rotation_axes`: about which world axes rotations turn — "tilt" (x and y, the
//! default: the axis tilts and swings), "heading" (z only: heading changes in the horizontal
//! plane, as the paper's curriculum describes its rotations "in the xy-plane") or "all"; with
//! `motion = "combined"` the drawn rotation and translation run at once, whichever the axes.
//! The desired position rides on the floor (z = floor + capsule radius). The desired axis keeps
//! its motion's tilt (`desired_tilt = "start"`, the default) or takes the floor's: the tilt of
//! the chord a capsule resting at the desired position and heading lies on (`"floor"`,
//! [`rest`]; ferrogym's choice either way, the paper does not say).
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
//! `hall_noise_t`), by separable least squares on the dipole field ([`hall`]);
//! velocities from differences of successive fixes.
//!
//! | Action (9) | commanded coil currents in [-1, 1] × max_current_a; with `action_mode = "slew"`, each current's change over the step in [-1, 1] × slew_rate_a_s / control_hz |
//! |---|---|
//! | **Observation (36)** | position (cm, from the workspace centre; z from its plane), axis, velocity (cm/s), angular velocity (rad/s, world), desired position, desired velocity, desired axis, desired axis rate, desired − actual position (cm), actual currents / max_current_a |
//! | **Info** | the four reward terms; translational_error_mm, orientational_error_rad, speed_cm_s, field_T, force_N, torque_Nm (magnitudes at the last substep), motion_id, localization_error_mm, x_cm, y_cm, angular_speed_rad_s |
//! | **Episode end** | truncation after episode_s (60 s = 300 steps at 5 Hz); terminated (`left_workspace`) if the capsule leaves the workspace by 2 cm or the floor; MuJoCo blow-ups truncate with `unstable:<warning>` |
//!
//! **Where each figure comes from.** [000] the paper: 9 electromagnetic coils (their calibrated
//! dipole model from the authors' public repository), 5 A saturation, 0.5 A/s slew limit, 5 Hz
//! control (up to 20 Hz), the 30 × 20 cm workspace and its 600 heatmap cells, 5 training and 12
//! test stomachs, guided training in a glass box, the motion limits 2.30 cm/s and 0.52 rad/s,
//! eq. 2's form with v_safe = 2.3 cm/s and θ = 5, 64 three-axis Hall sensors above the workspace
//! beside Optitrack, and the 3.0 mm / 0.05 rad criterion over the last 100 motions. **Ours**
//! (the paper gives none of them): the capsule's size (27 × 11 mm) and mass (4.0 g), the magnet
//! (Ø6 × 6 mm N45, 0.2 A·m²), the stomach floors (seeded heightfields with rugae) and their
//! contact softness and viscous drag, the glass's friction (0.15), eq. 2's weights α = 6 cm and
//! β = 0.5, the Hall sensors' height (6 cm) and noise (σ = 2 µT), motion durations of 2–5 s, the
//! ±0.5 rad tilt band, 60 s episodes and the workspace-exit termination. The tissue's friction
//! range is taken from bowel-mucosa tribology (cited at [`TissueFriction`]).
//!
//! The config (its fields, enums and checks) is in `config.rs`; the desired motions are drawn in
//! `trajectory.rs`, the scene (capsule body, floor geoms, model cache) is built in `scene.rs`;
//! `observe.rs` measures the pose and writes the observation and the info row with the reward;
//! `snapshot.rs` holds the env's state in snapshots.
//!
//! **User-defined paths** (`path`, paper 000 Figs 8–9): timed poses instead of random motions;
//! `ferrogym track` runs a policy along a path file and plots it against the desired path.
//!
//! **v1** (`capsule-track-v1`, issue 33: the task as the paper describes it). The same env with
//! `version = 1` and these defaults (a client's fields still replace them; the v0 id keeps every
//! v0 default, so results trained on it reproduce):
//!
//! | | v0 (`capsule-track`) | v1 (`capsule-track-v1`) | source |
//! |---|---|---|---|
//! | floors | bowl 10–25 mm deep, 4–8 folds 1–3 mm high every 15–35 mm: slope median 0.27–0.41, 90th percentile 0.52–0.81, max 0.87–1.58 over the trajectory region | bowl 3–8 mm deep, 3–6 folds 0.3–1.0 mm every 25–50 mm: median 0.067–0.108 (training stomachs 0.081–0.108), 90th percentile 0.13–0.21, max 0.23–0.35 | ferrogym's choice (below) |
//! | rotation drag about the capsule's own axis | the angular drag, 10–100× what rolling costs | what rolling costs: linear drag × r² | ferrogym's choice: the paper's one-magnet capsule rolls easily |
//! | glass friction | 0.15 | 0.02 (`glass_friction`) | ferrogym's low guess for wetted glass under a soft capsule (no measurement at hand) |
//! | magnet | 0.2 A·m² (Ø6 × 6 mm N45 rounded up: 0.157 A·m²/g) | 0.30 A·m² on 2.12 g: an axially magnetised N45 cylinder Ø6 × 10 mm (Br 1.35 T, 0.283 cm³, m = Br·V/μ0 = 0.304 A·m²); refused above 0.15 A·m²/g or 3 g | ferrogym's choice within NdFeB's limit |
//! | desired motions | each component of v and ω uniform within ±2.3 cm/s, ±0.52 rad/s (mean speed 1.5–1.7 cm/s), 2–5 s, chained from the previous desired pose | speed and rate from N(0.75, 0.27) cm/s and N(0.40, 0.20) rad/s truncated to (0, 2.3] and (0, 0.52] (means 0.75 cm/s, 0.32 rad/s), heading uniform, 5–10 s, each starting from the capsule's pose | [000]: executed 0.72 ± 0.28 / 0.81 ± 0.26 cm/s and 0.42 ± 0.29 / 0.31 ± 0.18 rad/s (guided / curriculum), limits 2.30 cm/s and 0.52 rad/s; lengths ferrogym's |
//! | rotations | about x and y (`tilt`) | about z (`heading`: the axis turns in the horizontal plane) | [000]'s curriculum: "rotational motions in xy-plane" |
//! | errors | per step; the criterion's mean along each motion | the same, and each motion's error at its end (`ferrogym eval` prints both; the criterion uses the mean along the motion, the strictest reading of "executed motions") | [000]: 3.0 mm / 0.05 rad over the last 100 motions |
//!
//! Kept: 5 A, 0.5 A/s, 5 Hz (the paper's), the coil model, the capsule's 27 × 11 mm and 4.0 g,
//! the wet tissue friction, eq. 2. Why the gentler floors: the real stomachs lay open in a glass
//! bowl, where the paper reports millimetre tracking at the speeds above; on v0's median slope
//! gravity pulls 12–16 mN along the floor, while the coils change their horizontal force by only
//! 0.4–2.4 mN/s under the slew limit, so the capsule sat in valleys. At v1's median slope of
//! about 0.09 the pull is 3.5 mN, which the coils can take up within a motion. The fold heights
//! (a mucosa spread and slightly stretched in a bowl; rugae flatten as the stomach distends)
//! and the bowl depths are ours; `Stomach::slopes` computes the statistics above (tested in
//! tests/capsule_v1.rs, which prints them per stomach). v1's floors come from the same draws as
//! v0's, mapped onto its ranges, so each keeps its friction, contact and drag.
//!
//! The magnet stays axially magnetised (along the capsule's long axis), as v0's: the pose
//! tracked is that axis, and an axial magnet turns the capsule, camera and all, to the field's
//! direction, the way the paper's capsule with "one cylindrical permanent magnet" is pointed; a
//! diametral one would roll under a rotating field but leave the axis's heading to friction.
//!
//! On a motion's last step v1's info scores the motion that ended (its id, and the errors and
//! reward against its end pose); the observation already shows the next motion, drawn from the
//! capsule's pose.
//!
//! Version history: v0 — first version; `rotation_axes` added (default "tilt", the v0 motions;
//! snapshots from before it restore with no rotation about z); `path` added (default empty: the
//! random motions as before); `tissue_friction` added (default "wet", μ ∈ [0.005, 0.05] on the
//! stomachs; "dry" is v0's floors, which runs from before it trained on — set it to reproduce
//! them); `action_mode` added (default "currents", as before); `version`, `glass_friction`,
//! `magnet_mass_g` and the v1 motion statistics added (defaults: v0 as before); `fold_scale` added
//! (default 1: the folds as before). v1 — see above.

pub mod coils;
mod config;
mod entries;
pub mod evaluation;
pub mod hall;
mod layout;
mod observe;
pub mod physics;
pub mod rest;
mod scene;
mod snapshot;
pub mod stomach;
mod trajectory;

use std::sync::Arc;

use nalgebra::{Vector2, Vector3};
use rand::Rng;

use super::{run_substeps, EndReason, Env, EnvContext, EnvSpec, EpisodeClock, StepOutcome};
use crate::mujoco::render::{CameraView, Marker, NamedCamera};
use crate::mujoco::Data;
use crate::rng::EnvRng;
use crate::{Error, Result};
use coils::{CoilArray, Currents};
pub use config::{ActionMode, CapsuleTrackConfig, DesiredTilt, Localization};
use entries::IDS;
pub use entries::{config_for, ENTRY, ENTRY_V1};
use hall::{HallArray, PoseEstimate};
pub use layout::OBS_SIZE;
use scene::{CapsuleBody, Drag, MagneticLoad};
pub use scene::{CAPSULE_HALF_CYL_M, CAPSULE_MASS_KG, CAPSULE_RADIUS_M, PHYSICS_DT};
pub use stomach::TissueFriction;
use stomach::{Stomach, WORKSPACE_Z_M};
use trajectory::RateDraw;
pub use trajectory::{Motion, MotionKind, MotionLimits, PathPose, RotationAxes, UserPath};

/// The limits the desired motions of an env with `config` respect, over a floor whose
/// trajectory region is `region` ((centre, half extents), m).
pub fn motion_limits(config: &CapsuleTrackConfig, region: ([f64; 2], [f64; 2])) -> MotionLimits {
    let draw = match config.version {
        0 => RateDraw::Uniform,
        _ => RateDraw::Paper {
            speed_m_s: (config.speed_mean_cm_s * 0.01, config.speed_sd_cm_s * 0.01),
            rate_rad_s: (config.rate_mean_rad_s, config.rate_sd_rad_s),
        },
    };
    MotionLimits {
        draw,
        kind: config.motion,
        max_speed_m_s: config.max_speed_cm_s * 0.01,
        max_rate_rad_s: config.max_rate_rad_s,
        axes: config.rotation_axes,
        min_s: config.motion_min_s,
        max_s: config.motion_max_s,
        max_tilt_rad: config.max_tilt_rad,
        shortest_s: 1.0 / config.control_hz,
        region,
    }
}

/// A position (m) and unit axis.
type Pose = (Vector3<f64>, Vector3<f64>);

/// The env.
pub struct CapsuleTrackEnv {
    config: CapsuleTrackConfig,
    spec: EnvSpec,
    data: Data,
    stomach: Arc<Stomach>,
    coils: CoilArray,
    hall: HallArray,
    capsule: CapsuleBody,
    substeps: u32,
    clock: EpisodeClock,
    currents: Currents,
    limits: MotionLimits,
    /// The user-defined path, when the config gives one (else random motions).
    path: Option<UserPath>,
    motion: Motion,
    motion_id: u32,
    /// v1, on the step a motion ended: the desired pose at its end and its id, which this
    /// step's reward and errors score (the next motion starts from the capsule's pose, so its
    /// start says nothing of how the ended one went).
    scored: Option<(Pose, u32)>,
    prev_p: Vector3<f64>,
    estimate: PoseEstimate,
    last_load: MagneticLoad,
    last_obs: Vec<f32>,
}

impl CapsuleTrackEnv {
    /// Builds the env. Take `config` from [`config_for`], which merges v1's defaults for
    /// `capsule-track-v1`; [`parse_config`] alone gives v0's.
    ///
    /// # Errors
    /// Invalid configs (checked by [`parse_config`]; here only the glass box position) and MuJoCo
    /// errors.
    pub fn new(ctx: &EnvContext, config: CapsuleTrackConfig) -> Result<Self> {
        let stomach = Arc::new(entries::floor(&config)?);
        let model = scene::load_model(ctx, &stomach)?;
        let capsule = CapsuleBody::find(&model)?;
        let substeps = (1.0 / (config.control_hz * PHYSICS_DT)).round() as u32;
        let max_steps = (config.episode_s * config.control_hz).round().max(1.0) as u32;
        let slew_step = (config.action_mode == ActionMode::Slew).then(|| config.slew_rate_a_s / config.control_hz);
        let id_name = IDS[config.version.min(1) as usize];
        let spec = layout::spec(id_name, config.max_current_a, config.control_hz, substeps, max_steps, slew_step);
        let limits = motion_limits(&config, stomach.region);
        let path =
            config.user_path().map_err(|message| Error::InvalidConfig { env: "capsule-track".into(), message })?;
        Ok(CapsuleTrackEnv {
            path,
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
            currents: Currents::zeros(),
            limits,
            motion: Motion::default(),
            motion_id: 0,
            scored: None,
            prev_p: Vector3::zeros(),
            estimate: PoseEstimate::default(),
            last_load: MagneticLoad::default(),
        })
    }

    /// The floor.
    pub fn stomach(&self) -> &Stomach {
        &self.stomach
    }

    /// The actual coil currents (A).
    pub fn currents(&self) -> Currents {
        self.currents
    }

    /// The capsule's position (m, coil frame) and unit magnet axis.
    pub fn pose(&self) -> (Vector3<f64>, Vector3<f64>) {
        self.capsule.pose(&self.data)
    }

    /// The capsule's linear (m/s) and angular (rad/s, world) velocity.
    pub fn velocity(&self) -> (Vector3<f64>, Vector3<f64>) {
        self.capsule.velocity(&self.data)
    }

    /// The desired position (m) and axis now.
    pub fn desired(&self) -> (Vector3<f64>, Vector3<f64>) {
        self.desired_on(&self.motion)
    }

    /// The desired position (m) and axis of `motion` at its elapsed time.
    fn desired_on(&self, motion: &Motion) -> (Vector3<f64>, Vector3<f64>) {
        let t = motion.elapsed;
        let xy = motion.position(t);
        let axis = motion.axis(t);
        let axis = match (self.config.desired_tilt, axis.xy().try_normalize(1e-9)) {
            (DesiredTilt::Floor, Some(heading)) => {
                let slope = self.stomach.swept_rest(&xy, &heading).slope;
                Vector3::new(heading[0], heading[1], slope).normalize()
            }
            _ => axis,
        };
        (Vector3::new(xy[0], xy[1], self.floor_z(&xy) + CAPSULE_RADIUS_M), axis)
    }

    /// Time since the desired motion in progress started (s): 0 right after a new one is drawn.
    pub fn motion_elapsed_s(&self) -> f64 {
        self.motion.elapsed
    }

    /// The coil array.
    pub fn coils(&self) -> &CoilArray {
        &self.coils
    }

    /// Places the capsule at rest at `p` with its axis at `yaw` (horizontal), for tests.
    pub fn place(&mut self, p: Vector3<f64>, yaw: f64) {
        self.capsule.place(&mut self.data, &p, yaw);
        self.prev_p = p;
    }

    /// The stomach's viscous drag on translation (N·s/m) and rotation (N·m·s/rad); v1's
    /// rolling about the capsule's axis as cheap as sliding.
    fn drag(&self) -> Drag {
        physics::drag_for(self.config.version, &self.stomach)
    }

    fn floor_z(&self, xy: &Vector2<f64>) -> f64 {
        WORKSPACE_Z_M + self.stomach.height_at(xy[0], xy[1])
    }
}

impl Env for CapsuleTrackEnv {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn physics_data(&self) -> &Data {
        &self.data
    }

    /// "top" looks straight down on the 30 cm × 20 cm workspace; "track" follows the capsule from
    /// 10 cm, steeply from above (the container's walls hide it from lower angles).
    fn cameras(&self) -> Vec<NamedCamera> {
        let body = self.physics_model().body("capsule").expect("the scene has a capsule body");
        vec![
            NamedCamera::new(
                "top",
                CameraView::Free { lookat: [0.0, 0.0, WORKSPACE_Z_M], distance: 0.45, azimuth: 90.0, elevation: -90.0 },
            ),
            NamedCamera::new("track", CameraView::Tracking { body, distance: 0.10, azimuth: 90.0, elevation: -70.0 }),
        ]
    }

    /// The desired capsule position now, a translucent green sphere of the capsule's radius.
    fn markers(&self) -> Vec<Marker> {
        // The desired pose as a ghost of the capsule along its desired axis, and a dot at the end
        // the magnet's north points to, so that heading shows as well as position.
        let (p, axis) = self.desired();
        let a = axis.try_normalize(1e-12).unwrap_or(Vector3::x());
        let nose = p + a * (CAPSULE_HALF_CYL_M + CAPSULE_RADIUS_M);
        vec![
            Marker {
                pos: [p.x, p.y, p.z],
                radius: CAPSULE_RADIUS_M,
                axis: Some(([a.x, a.y, a.z], CAPSULE_HALF_CYL_M)),
                rgba: [0.1, 0.9, 0.2, 0.5],
            },
            Marker {
                pos: [nose.x, nose.y, nose.z],
                radius: 0.4 * CAPSULE_RADIUS_M,
                axis: None,
                rgba: [0.95, 0.2, 0.1, 0.9],
            },
        ]
    }

    fn reset(&mut self, rng: &mut EnvRng, obs: &mut [f32], info: &mut [f32]) -> Result<()> {
        self.data.reset();
        self.currents = Currents::zeros();
        let (xy, yaw) = match &self.path {
            Some(path) => {
                let start = path.poses()[0];
                (start.p, start.w[1].atan2(start.w[0]))
            }
            None => {
                let (centre, half) = self.stomach.region;
                let xy = Vector2::new(
                    centre[0] + rng.gen_range(-half[0]..=half[0]),
                    centre[1] + rng.gen_range(-half[1]..=half[1]),
                );
                (xy, rng.gen_range(-std::f64::consts::PI..std::f64::consts::PI))
            }
        };
        self.place(Vector3::new(xy[0], xy[1], self.floor_z(&xy) + CAPSULE_RADIUS_M + 0.002), yaw);
        // Settle onto the floor with the coils off.
        let (cap, drag) = (self.capsule, self.drag());
        let (coils, moment) = (&self.coils, self.config.magnet_moment_am2);
        let zero = Currents::zeros();
        if let Some(w) = run_substeps(&mut self.data, 150, |d| {
            cap.apply_wrench(d, coils, &zero, moment, drag);
        }) {
            return Err(Error::Internal(format!(
                "capsule-track: the capsule did not settle on {} ({w:?})",
                self.stomach.id.name()
            )));
        }
        self.data.xfrc_applied_mut().fill(0.0);
        let (p, w) = self.pose();
        self.prev_p = p;
        self.motion_id = 0;
        self.scored = None;
        self.motion = match &self.path {
            Some(path) => path.segment(0),
            None if self.config.version >= 1 => {
                let (p, w) = Motion::anchor(&self.limits, p.xy(), w);
                Motion::draw(rng, &self.limits, p, w)
            }
            None => Motion::draw(rng, &self.limits, p.xy(), w),
        };
        self.clock.restart();
        self.last_load = MagneticLoad::default();
        self.measure(rng, true);
        self.write_obs(obs);
        let _ = self.write_info(info, false);
        Ok(())
    }

    fn step(&mut self, action: &[f32], rng: &mut EnvRng, obs: &mut [f32], info: &mut [f32]) -> Result<StepOutcome> {
        self.spec.action.check_input(action)?;
        self.prev_p = self.pose().0;
        let c = &self.config;
        let a = |k: usize| f64::from(action[k].clamp(-1.0, 1.0));
        let command = match c.action_mode {
            ActionMode::Currents => Currents::from_fn(|k, _| a(k) * c.max_current_a),
            // The slew limit reaches this target exactly at the step's end.
            ActionMode::Slew => Currents::from_fn(|k, _| {
                (self.currents[k] + a(k) * c.slew_rate_a_s / c.control_hz).clamp(-c.max_current_a, c.max_current_a)
            }),
        };
        let act = physics::Actuation {
            coils: &self.coils,
            moment: c.magnet_moment_am2,
            drag: self.drag(),
            substeps: self.substeps,
            max_delta_a: c.slew_rate_a_s * PHYSICS_DT,
        };
        let unstable =
            act.control_step(&mut self.data, self.capsule, &mut self.currents, &command, &mut self.last_load);
        if let Some(w) = unstable {
            obs.copy_from_slice(&self.last_obs);
            info.fill(0.0);
            return Ok(StepOutcome::unstable(w));
        }
        // Advance the desired trajectory; a finished motion starts the next from where the
        // desired pose is (a random one), or the path's next segment, carrying the time past
        // the pose so that the desired pose keeps to the path's clock.
        let dt = self.spec.control_period_s;
        match &self.path {
            Some(path) => {
                let m = &mut self.motion;
                m.elapsed += dt;
                // Segments shorter than a control period are passed through in one step.
                while m.elapsed >= m.duration - 1e-9 {
                    let carry = (m.elapsed - m.duration).max(0.0);
                    self.motion_id += 1;
                    *m = path.segment(self.motion_id as usize);
                    m.elapsed = carry;
                }
            }
            None => {
                // v1 starts each motion from the capsule's pose, v0 from the desired pose.
                // v1 also scores an ending motion against its end pose (taken before the draw).
                let v1 = (self.config.version >= 1).then(|| {
                    let (p, w) = self.pose();
                    let mut end = self.motion;
                    end.elapsed = (end.elapsed + dt).min(end.duration);
                    ((p.xy(), w), (self.desired_on(&end), self.motion_id))
                });
                self.scored = None;
                if self.motion.advance(dt, rng, &self.limits, v1.map(|(anchor, _)| anchor)) {
                    self.motion_id += 1;
                    self.scored = v1.map(|(_, ended)| ended);
                }
            }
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
