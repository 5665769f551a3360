//! The `capsule-track` config: [`CapsuleTrackConfig`] (its fields' doc comments are the schema),
//! what an action means ([`ActionMode`]), where the observed pose comes from ([`Localization`]),
//! what the desired axis's tilt follows ([`DesiredTilt`]), the checks on it, and the
//! user-defined path it may name.

use super::scene::PHYSICS_DT;
use super::stomach::{StomachName, TissueFriction, WORKSPACE_HALF_M};
use super::trajectory::{MotionKind, RotationAxes, UserPath};
use crate::env_config;
use crate::envs::{ConfigField, EnvConfig};

crate::config_enum! {
    /// What the desired axis's tilt out of the horizontal follows.
    pub enum DesiredTilt {
        /// The tilt the motion started with (a capsule's pose, in v1).
        Start = "start",
        /// The floor's: the rest chord's at the desired position and heading.
        Floor = "floor",
    }
}

crate::config_enum! {
    /// What an action means.
    pub enum ActionMode {
        /// The commanded coil currents, a × max_current_a (the paper's action); the actual
        /// currents follow at the slew limit.
        Currents = "currents",
        /// The change of each coil's current over the step, a × slew_rate_a_s / control_hz from
        /// the actual current (clamped to ±max_current_a): ±1 is the slew limit's full swing,
        /// so every action is reached by the step's end. Not the paper's; a rescaling for
        /// learners, since under the 0.5 A/s limit a commanded current acts only through the
        /// sign of its distance from the actual one.
        Slew = "slew",
    }
}

crate::config_enum! {
    /// Where the observed pose comes from.
    pub enum Localization {
        /// The true pose, as the paper's Optitrack gives it.
        Optitrack = "optitrack",
        /// Estimated from the 64 Hall sensors by least squares ([`hall`](super::hall)).
        Hall = "hall",
    }
}

env_config! {
    /// Config of the `capsule-track` env.
    pub struct CapsuleTrackConfig {
        /// Which mechanics run: 0 (`capsule-track`, v0) or 1 (`capsule-track-v1`: gentle
        /// floors, rolling as cheap as sliding, motions drawn as speed and heading and
        /// re-anchored at the capsule; see the module docs' version table). Each id runs its
        /// own and refuses the other's, naming the id that runs it.
        pub version: u32 = 0, unit = "none";
        /// Floor: "train-0"…"train-4", "test-0"…"test-11" or "glass-box".
        pub stomach: StomachName = StomachName::Train(0), unit = "none";
        /// Sliding friction of the stomach floors: "wet" (μ in [0.005, 0.05], as measured on
        /// wet porcine mucosa; see [`TissueFriction`]) or "dry" (v0's [0.2, 0.5]). The glass
        /// box is 0.15 under both.
        pub tissue_friction: TissueFriction = TissueFriction::Wet, unit = "none";
        /// Sliding friction of the glass box's floor and walls (v0: 0.15; v1: 0.02, a low guess
        /// for wetted glass under a soft capsule).
        pub glass_friction: f64 = 0.15, unit = "none";
        /// Height of the stomach floors' folds, as a share of the version's (1: v0's 1–3 mm or
        /// v1's 0.3–1.0 mm; 0: the bowl alone). The slew limit's force budget against the
        /// folds' demand is in results/paper000-capsule ("What the folds ask of the coils").
        pub fold_scale: f64 = 1.0, unit = "none";
        /// Position of the glass box, 0…5 (3 × 2 grid over the workspace; with "glass-box").
        pub box_position: u32 = 0, unit = "none";
        /// Curriculum stage: "rotation", "translation" or "combined".
        pub motion: MotionKind = MotionKind::Combined, unit = "none";
        /// Pose feedback: "optitrack" (exact) or "hall" (64 Hall sensors, least squares).
        pub localization: Localization = Localization::Optitrack, unit = "none";
        /// Control rate; 500 Hz / control_hz must be a whole number of physics steps.
        pub control_hz: f64 = 5.0, unit = "Hz";
        /// Current saturation (the paper: 5 A).
        pub max_current_a: f64 = 5.0, unit = "A";
        /// Slew-rate limit of the currents (the paper: 0.5 A/s).
        pub slew_rate_a_s: f64 = 0.5, unit = "A/s";
        /// What an action means: "currents" (commanded currents, the paper's) or "slew" (each
        /// current's change over the step, ±1 the slew limit's full swing).
        pub action_mode: ActionMode = ActionMode::Currents, unit = "none";
        /// Dipole moment of the capsule magnet (v0: 0.2; v1: 0.30, an axially magnetised N45
        /// NdFeB cylinder Ø6 × 10 mm).
        pub magnet_moment_am2: f64 = 0.2, unit = "A·m²";
        /// Mass of the capsule's magnet, part of the capsule's 4 g (v0: 1.27, a Ø6 × 6 mm
        /// cylinder at NdFeB's 7.5 g/cm³; v1: 2.12, Ø6 × 10 mm). v1 refuses a moment above
        /// 0.15 A·m² per gram of it (N52's remanence, the strongest sintered grade) or a magnet
        /// over 3 g (the shell, camera and battery need 1 g).
        pub magnet_mass_g: f64 = 1.27, unit = "g";
        /// Episode length.
        pub episode_s: f64 = 60.0, unit = "s";
        /// Trajectory speed limit (the paper: 2.30 cm/s): v0 on |v_x| and |v_y| each, v1 on the
        /// speed.
        pub max_speed_cm_s: f64 = 2.3, unit = "cm/s";
        /// Trajectory rate limit (the paper: 0.52 rad/s): v0 on each drawn component of the axis
        /// rate, v1 on the rate.
        pub max_rate_rad_s: f64 = 0.52, unit = "rad/s";
        /// v1: mean of the desired speeds, drawn from a normal distribution truncated to
        /// (0, max_speed_cm_s] (the paper's executed motions: 0.72 ± 0.28 cm/s guided, 0.81 ±
        /// 0.26 curriculum). v0 draws each velocity component uniformly.
        pub speed_mean_cm_s: f64 = 0.75, unit = "cm/s";
        /// v1: standard deviation of that normal distribution.
        pub speed_sd_cm_s: f64 = 0.27, unit = "cm/s";
        /// v1: mean of the normal distribution the desired axis rates are drawn from,
        /// truncated to (0, max_rate_rad_s] (mean 0.32 rad/s after truncation at 0.52; the
        /// paper: 0.42 ± 0.29 rad/s guided, 0.31 ± 0.18 curriculum).
        pub rate_mean_rad_s: f64 = 0.4, unit = "rad/s";
        /// v1: standard deviation of the axis rates.
        pub rate_sd_rad_s: f64 = 0.2, unit = "rad/s";
        /// About which world axes desired rotations turn: "tilt" (x and y: the axis tilts and
        /// swings), "heading" (z: heading changes in the horizontal plane, the paper's
        /// "rotations in the xy-plane") or "all".
        pub rotation_axes: RotationAxes = RotationAxes::Tilt, unit = "none";
        /// The desired axis's tilt: "start" (the tilt its motion started with, kept while the
        /// motion turns the heading; what every committed figure used) or "floor" (the tilt of
        /// the chord a capsule resting at the desired position and heading lies on, so that the
        /// desired axis follows the floor as the desired height does). A path's own tilts give
        /// way to the floor's under "floor", and the observation's desired axis rate leaves out
        /// the tilt's change.
        pub desired_tilt: DesiredTilt = DesiredTilt::Start, unit = "none";
        /// Shortest motion (v1: 5).
        pub motion_min_s: f64 = 2.0, unit = "s";
        /// Longest motion (v1: 10).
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
        /// A user-defined desired trajectory instead of random motions (paper 000 Figs 8–9):
        /// timed poses `t x y heading [tilt]` (s from the start, the first 0; cm from the
        /// workspace centre, within ±13 × ±8 cm; degrees of the axis's heading from +x towards
        /// +y and of its tilt above the horizontal), one per line or separated by `;`. The
        /// capsule starts at the first pose; the desired pose moves at constant rates from pose
        /// to pose and holds the last; `motion`, the motion limits and `rotation_axes` do not
        /// apply. Empty (the default): random motions.
        pub path: String = String::new(), unit = "none";
    }
}

impl EnvConfig for CapsuleTrackConfig {
    fn schema() -> Vec<ConfigField> {
        Self::schema_fields()
    }
    fn validate(&self) -> std::result::Result<(), String> {
        self.stomach.at(self.box_position)?;
        if self.version > 1 {
            return Err(format!("version must be 0 or 1, got {}", self.version));
        }
        let sub = 1.0 / (self.control_hz * PHYSICS_DT);
        if !(self.control_hz >= 1.0 && self.control_hz <= 20.0 && (sub - sub.round()).abs() < 1e-6) {
            return Err(format!(
                "control_hz must be in [1, 20] with 500/control_hz whole (5, 10, 20, …), got {}",
                self.control_hz
            ));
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
            ("glass_friction", self.glass_friction, 0.0, 2.0),
            ("fold_scale", self.fold_scale, 0.0, 2.0),
            ("magnet_mass_g", self.magnet_mass_g, 0.0, 4.0),
            ("speed_mean_cm_s", self.speed_mean_cm_s, 0.0, 10.0),
            ("speed_sd_cm_s", self.speed_sd_cm_s, 0.0, 10.0),
            ("rate_mean_rad_s", self.rate_mean_rad_s, 0.0, 5.0),
            ("rate_sd_rad_s", self.rate_sd_rad_s, 0.0, 5.0),
        ];
        crate::envs::config::check_ranges(&ranges)?;
        if !(self.motion_max_s >= self.motion_min_s && self.motion_max_s <= 60.0) {
            return Err(format!("motion_max_s must be in [motion_min_s, 60], got {}", self.motion_max_s));
        }
        if self.version == 1 {
            let per_gram = MAX_MOMENT_PER_GRAM_AM2 * self.magnet_mass_g;
            if self.magnet_moment_am2 > per_gram + 1e-12 {
                return Err(format!(
                    "magnet_moment_am2 {} exceeds what {} g of NdFeB can carry ({per_gram:.3} A·m² at {MAX_MOMENT_PER_GRAM_AM2} A·m²/g)",
                    self.magnet_moment_am2, self.magnet_mass_g
                ));
            }
            if self.magnet_mass_g > MAX_MAGNET_G {
                return Err(format!(
                    "magnet_mass_g must be at most {MAX_MAGNET_G} g of the capsule's 4 g, got {}",
                    self.magnet_mass_g
                ));
            }
        }
        self.user_path()?;
        Ok(())
    }
}

/// The strongest moment per gram of sintered NdFeB: M = Br/μ0 over a density of 7.5 g/cm³;
/// N52's Br of 1.44–1.48 T gives 0.153–0.157, N45's 1.32–1.38 T 0.140–0.146 (A·m²/g).
pub const MAX_MOMENT_PER_GRAM_AM2: f64 = 0.15;
/// The heaviest magnet the 4 g capsule may carry (g): the rest holds shell, camera and battery.
pub const MAX_MAGNET_G: f64 = 3.0;

/// What `capsule-track-v1` changes from the v0 defaults (its registry entry merges a client's
/// config over these): the fields of [`CapsuleTrackConfig`] by name.
pub fn v1_defaults() -> serde_json::Value {
    serde_json::json!({
        "version": 1,
        "glass_friction": 0.02,
        "magnet_moment_am2": 0.30,
        "magnet_mass_g": 2.12,
        "motion_min_s": 5.0,
        "motion_max_s": 10.0,
        "rotation_axes": "heading",
    })
}

/// How far a user-defined path may go from the workspace centre (m): 2 cm inside the walls, so
/// that a capsule on it is not counted as having left (2 cm past them).
const PATH_HALF_M: [f64; 2] = [WORKSPACE_HALF_M[0] - 0.02, WORKSPACE_HALF_M[1] - 0.02];

impl CapsuleTrackConfig {
    /// `capsule-track-v1`'s defaults.
    pub fn v1() -> CapsuleTrackConfig {
        serde_json::from_value(v1_defaults()).expect("v1's defaults are a valid config")
    }

    /// The `path` parsed (None when empty).
    pub(super) fn user_path(&self) -> std::result::Result<Option<UserPath>, String> {
        if self.path.trim().is_empty() {
            return Ok(None);
        }
        UserPath::parse(&self.path, PATH_HALF_M, self.max_tilt_rad).map(Some).map_err(|e| format!("path: {e}"))
    }
}

/// `config` (a map, or null for none) over v1's defaults; anything else is passed on for
/// [`parse_config`](crate::envs::parse_config) to refuse.
pub(super) fn over_v1_defaults(config: &serde_json::Value) -> serde_json::Value {
    let mut merged = v1_defaults();
    match config {
        serde_json::Value::Null => merged,
        serde_json::Value::Object(fields) => {
            let map = merged.as_object_mut().expect("v1's defaults are a map");
            map.extend(fields.iter().map(|(k, v)| (k.clone(), v.clone())));
            merged
        }
        other => other.clone(),
    }
}

/// v1's schema: v0's fields with v1's defaults.
pub(super) fn schema_v1() -> Vec<crate::envs::ConfigField> {
    let defaults = v1_defaults();
    let mut fields = CapsuleTrackConfig::schema();
    for f in &mut fields {
        if let Some(v) = defaults.get(f.name) {
            f.default = v.clone();
        }
    }
    fields
}
