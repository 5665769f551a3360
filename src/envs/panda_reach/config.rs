//! The `panda-reach` config: the paper's tasks (Tables 1–2), which Panda is simulated
//! (`dynamics`) and how gravity is compensated (`gravity_compensation`); see the module docs of
//! [`super`] for what each value means and where it comes from.

use crate::env_config;
use crate::envs::{ConfigField, EnvConfig};

env_config! {
    /// Config of the `panda-reach` env.
    pub struct PandaReachConfig {
        /// Which task: "task1", "task2", "task3" (the paper's Tables 1–2) or "random"
        /// (a reachable goal drawn per episode).
        pub task: Task = Task::Task1, unit = "none";
        /// "torque": τ = Ĝ(q) + a·τ_max clipped to the motor limits (eq. 5); "off": τ = a·τ_max
        /// (eq. 6); "zero-gravity": gravity switched off in the model (perfect compensation, as
        /// the authors' code does it). `true` and `false` are accepted for "torque" and "off".
        pub gravity_compensation: GravityCompensationMode = GravityCompensationMode::Torque, unit = "none";
        /// Which Panda: "robosuite-1.5" (robosuite 1.5.2's joint armature and friction, no
        /// gripper, actions × the motor limits; the default, kept for existing runs and
        /// policies) or "paper" (the authors' 2019-era robosuite Panda: damping only, the
        /// PandaGripper held closed, actions × ±87/±12 N·m clamped to the motor limits).
        pub dynamics: Dynamics = Dynamics::Robosuite15, unit = "none";
        /// Append the goal and end-effector positions (6 values, m) to the observation.
        pub append_goal_and_ee: bool = false, unit = "none";
        /// Override of the initial-pose variance σ² (null: the task's value from Table 1).
        pub init_variance_rad2: Option<f64> = None, unit = "rad²";
        /// Physics steps each action is held for (50 gives the paper's 10 Hz at 500 Hz).
        pub frame_skip: u32 = 50, unit = "physics steps";
        /// Env steps per episode before truncation (the paper: 500).
        pub max_episode_steps: u32 = 500, unit = "env steps";
    }
}

impl EnvConfig for PandaReachConfig {
    fn schema() -> Vec<ConfigField> {
        Self::schema_fields()
    }
    fn validate(&self) -> std::result::Result<(), String> {
        if let Some(v) = self.init_variance_rad2 {
            if !(v.is_finite() && (0.0..=1.0).contains(&v)) {
                return Err(format!("init_variance_rad2 must be in [0, 1] rad², got {v}"));
            }
        }
        if !(1..=1000).contains(&self.frame_skip) {
            return Err(format!("frame_skip must be in 1..=1000, got {}", self.frame_skip));
        }
        if self.max_episode_steps == 0 {
            return Err("max_episode_steps must be at least 1".into());
        }
        Ok(())
    }
}

crate::config_enum! {
    /// The paper's tasks (Tables 1–2), or a reachable goal drawn per episode.
    pub enum Task {
        /// Table 1–2, Task 1.
        Task1 = "task1",
        /// Table 1–2, Task 2.
        Task2 = "task2",
        /// Table 1–2, Task 3.
        Task3 = "task3",
        /// A reachable goal drawn per episode.
        Random = "random",
    }
}

crate::config_enum! {
    /// Which Panda model is simulated (the module docs give both, with their sources).
    pub enum Dynamics {
        /// robosuite 1.5.2's Panda: robot.xml with robosuite's joint defaults (armature 5/(i+1)
        /// kg·m², frictionloss 0.1 N·m), no gripper, actions × the motor limits (80/12 N·m).
        Robosuite15 = "robosuite-1.5",
        /// The authors' 2019-era robosuite Panda: robot.xml's damping only, the PandaGripper
        /// welded closed at the hand, actions × (87, 87, 87, 87, 12, 12, 12) N·m.
        Paper = "paper",
    }
}

const PI: f64 = std::f64::consts::PI;
/// Table 1, Task 1 mean pose (rad).
pub const TASK1_Q_MEAN: [f64; 7] = [0.0, PI / 16.0, 0.0, -5.0 * PI / 6.0, 0.0, PI - 0.2, PI / 4.0];
/// Table 1, Tasks 2–3 mean pose (rad).
pub const TASK23_Q_MEAN: [f64; 7] = [-PI / 4.0, PI / 16.0, 0.0, -4.0 * PI / 6.0, 0.0, PI - 0.2, PI / 4.0];
/// Height of the paper's origin above the arm's base frame (m); see the module docs.
pub const ORIGIN_HEIGHT_M: f64 = 0.087;
/// Motor torque limits (N·m), robosuite's `torq_j1…7` ctrlranges (the same in both dynamics).
pub const TORQUE_LIMITS: [f64; 7] = [80.0, 80.0, 80.0, 80.0, 80.0, 12.0, 12.0];
/// The authors' action scale (N·m per unit action): Franka Emika's published joint torque limits.
pub const PAPER_ACTION_SCALE: [f64; 7] = [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0];
/// Rated joint speed limits (rad/s), Franka Emika's Panda specification.
pub const VELOCITY_LIMITS: [f64; 7] = [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61];

impl Task {
    /// Mean initial pose (rad) and variance (rad²), Table 1.
    pub fn initial_pose(self) -> ([f64; 7], f64) {
        match self {
            Task::Task1 => (TASK1_Q_MEAN, 0.0004),
            Task::Task2 | Task::Task3 => (TASK23_Q_MEAN, 0.0025),
            Task::Random => (TASK1_Q_MEAN, 0.0025),
        }
    }
    /// Fixed goal (m, paper origin), Table 2; `None` for `random`.
    pub fn goal(self) -> Option<[f64; 3]> {
        match self {
            Task::Task1 => Some([0.60, -0.20, 0.40]),
            Task::Task2 => Some([0.40, 0.40, 0.0]),
            Task::Task3 => Some([0.30, 0.30, 0.50]),
            Task::Random => None,
        }
    }
}

impl Dynamics {
    /// Torque per unit action (N·m): τ_max of a·τ_max, before the clip to [`TORQUE_LIMITS`].
    pub fn action_scale(self) -> [f64; 7] {
        match self {
            Dynamics::Robosuite15 => TORQUE_LIMITS,
            Dynamics::Paper => PAPER_ACTION_SCALE,
        }
    }
}

crate::config_enum! {
    /// How gravity is compensated: the `gravity_compensation` field. Written as "off", "torque"
    /// or "zero-gravity"; the booleans `true` and `false` that earlier configs used still read as
    /// "torque" and "off".
    pub enum GravityCompensationMode {
        /// Plain torque control, τ = a·τ_max (eq. 6).
        Off = "off",
        /// τ = Ĝ(q) + a·τ_max, clipped to the motor limits (eq. 5); Ĝ from the model each substep.
        Torque = "torque",
        /// Gravity switched off in the model (`opt.gravity` = 0), τ = a·τ_max.
        ZeroGravity = "zero-gravity",
    }
    aliases { true => Torque, false => Off }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envs::parse_config;
    use serde_json::json;

    fn gc(value: serde_json::Value) -> crate::Result<GravityCompensationMode> {
        parse_config::<PandaReachConfig>("panda-reach", &json!({ "gravity_compensation": value }))
            .map(|c| c.gravity_compensation)
    }

    #[test]
    fn gravity_compensation_reads_its_names_and_the_old_booleans() {
        assert_eq!(gc(json!("off")).unwrap(), GravityCompensationMode::Off);
        assert_eq!(gc(json!("torque")).unwrap(), GravityCompensationMode::Torque);
        assert_eq!(gc(json!("zero-gravity")).unwrap(), GravityCompensationMode::ZeroGravity);
        assert_eq!(gc(json!(true)).unwrap(), GravityCompensationMode::Torque);
        assert_eq!(gc(json!(false)).unwrap(), GravityCompensationMode::Off);
        let err = gc(json!("zero")).unwrap_err().to_string();
        assert!(err.contains("unknown variant `zero`") && err.contains("zero-gravity"), "{err}");
        let err = gc(json!(1)).unwrap_err().to_string();
        assert!(err.contains("true/false"), "{err}");
        // TOML's booleans reach the config as JSON booleans (the CLI reads TOML files into JSON).
        let from_toml: toml::Value = toml::from_str("gravity_compensation = false").unwrap();
        let value = serde_json::to_value(from_toml).unwrap();
        let config: PandaReachConfig = parse_config("panda-reach", &value).unwrap();
        assert_eq!(config.gravity_compensation, GravityCompensationMode::Off);
    }

    #[test]
    fn defaults_are_todays_model_and_configs_round_trip() {
        let d = PandaReachConfig::default();
        assert_eq!((d.dynamics, d.gravity_compensation), (Dynamics::Robosuite15, GravityCompensationMode::Torque));
        let canonical = serde_json::to_value(&d).unwrap();
        assert_eq!(canonical["gravity_compensation"], json!("torque"));
        assert_eq!(canonical["dynamics"], json!("robosuite-1.5"));
        for &mode in GravityCompensationMode::ALL {
            for &dynamics in Dynamics::ALL {
                let c = PandaReachConfig { gravity_compensation: mode, dynamics, ..Default::default() };
                let back: PandaReachConfig = parse_config("panda-reach", &serde_json::to_value(&c).unwrap()).unwrap();
                assert_eq!(back, c);
            }
        }
        let schema = PandaReachConfig::schema();
        let field = |name: &str| schema.iter().find(|f| f.name == name).unwrap().clone();
        assert_eq!(field("gravity_compensation").choices, vec!["off", "torque", "zero-gravity"]);
        assert_eq!(field("gravity_compensation").default, json!("torque"));
        assert_eq!(field("dynamics").choices, vec!["robosuite-1.5", "paper"]);
        assert_eq!(field("dynamics").default, json!("robosuite-1.5"));
    }

    #[test]
    fn the_paper_scales_actions_by_frankas_limits() {
        assert_eq!(Dynamics::Robosuite15.action_scale(), [80.0, 80.0, 80.0, 80.0, 80.0, 12.0, 12.0]);
        assert_eq!(Dynamics::Paper.action_scale(), [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0]);
    }
}
