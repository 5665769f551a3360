//! `panda-reach` — a Franka Emika Panda reaching a point in free space, with or without gravity
//! compensation, as in Fugal et al., "On the Impact of Gravity Compensation on Reinforcement
//! Learning in Goal-Reaching Tasks for Robotic Manipulators", Robotics 10(1):46, 2021
//! (`shared/papers/002…`, sections 3.2 and 4.1–4.3, Tables 1–2, eq. 5, 6, 12, 13).
//!
//! **Model.** robosuite 1.5.2's `robots/panda/robot.xml`, read from the installed package
//! (never copied), as the paper took its simulation parameters from robosuite: the visual-only
//! mesh geoms (group 1, no collisions) are dropped for physics, robosuite's Python-side joint
//! defaults are applied (`frictionloss` 0.1 and `armature` 5/(i+1) for joint i = 0…6; damping
//! stays as in robot.xml: 0.1 for joints 1–5, 0.01 for 6–7), and the arm stands on robosuite's
//! default Panda mount (`RethinkMount`): its three collision geoms are transcribed from
//! `bases/rethink_mount.xml`, placed as robosuite places them (mount top 1 cm below the arm
//! base). **No gripper**: the paper's task ignores orientation and grasping, and the hand body
//! `right_hand` (0.5 kg in robot.xml) ends the chain. 500 Hz physics (dt = 2 ms, Euler).
//!
//! **End-effector point and origin.** The paper measures positions in cm from "the center of the
//! base of the robot arm". At Table 1's mean poses, the origin of robot.xml's `right_hand` frame
//! (flange + 10.65 cm) reproduces Table 2's x and y to 0.01/0.00 cm (Task 1) and 0.15/0.21 cm
//! (Tasks 2–3), while its z sits 8.72 and 8.65 cm above the table's values: the paper's origin
//! is 8.7 cm above the arm's base frame (link0's origin, the bottom of the base casting), i.e.
//! inside the base, which matches "the center of the base". So: **end-effector = origin of
//! `right_hand`; origin = base frame + (0, 0, 0.087) m**. Task 1's x_ini then comes out at
//! (44.49, 0.00, 10.83) cm and Tasks 2–3's at (43.85, −43.85, 31.73) cm (tested to 1.5 cm).
//! Goals and the appended positions use the same origin.
//!
//! | Action (7) | joint torque command a ∈ [-1, 1] per joint, × the motor limit: ±80 N·m (joints 1–5), ±12 N·m (joints 6–7), robosuite's `torq_j*` ctrlranges. With `gravity_compensation` the torque is τ = Ĝ(q) + a·τ_max (eq. 5), else τ = a·τ_max (eq. 6); τ is clipped to the motor limits. Ĝ(q) is recomputed from the model at every 2 ms substep. |
//! |---|---|
//! | **Observation (14, +6)** | joint angles scaled to [0, 1] over each joint's range in robot.xml (j1 ±2.8973, j2 ±1.7628, j3 ±2.8973, j4 [−3.0718, −0.0698], j5 ±2.8973, j6 [−0.0175, 3.7525], j7 ±2.8973 rad); joint velocities scaled to [0, 1] over ±the Panda's rated joint speed limits (2.175 rad/s for joints 1–4, 2.61 rad/s for 5–7, Franka Emika's published specification), both clipped to [0, 1] as the paper's observations lie in [0, 1]. With `append_goal_and_ee`: goal then end-effector position (m, paper origin, bounds ±1.25 m). |
//! | **Reward** | eq. 13: 30·(1 − tanh(5d)) + 100·u(0.05 − d), d = ‖x_ee − x_goal‖ in metres, u the unit step (u(0) = 1). Per-step maximum 130, so 65,000 per 500-step episode. |
//! | **Info** | `reward_tanh`, `reward_bonus` (the two terms), `distance_m` (d). |
//! | **Start state** | q ~ N(q_μ, σ² I) (eq. 12, Table 1), clipped into the joint ranges, zero velocity. `task1`: q_μ = (0, π/16, 0, −5π/6, 0, π−0.2, π/4), σ² = 0.0004 rad²; `task2`/`task3`: q_μ = (−π/4, π/16, 0, −4π/6, 0, π−0.2, π/4), σ² = 0.0025 rad². `random`: Task 1's q_μ with σ² = 0.0025. |
//! | **Goal** | Table 2 (cm, paper origin): task1 (60, −20, 40), task2 (40, 40, 0), task3 (30, 30, 50). `random`: the hand position of a joint configuration drawn uniformly within the joint ranges, kept when it lies in front of the robot (x ≥ 0.2 m), above the base (z ≥ 0.05 m) and within 0.8 m of the shoulder — so it is reachable by construction (the paper: the workspace holds a hemisphere of radius 80 cm in x > 0). |
//! | **Episode end** | truncation after 500 steps (50 s); never terminated. A MuJoCo blow-up truncates with `unstable:<warning>`. |
//! | **Control** | 10 Hz: each action is held for 50 physics steps. |
//!
//! Version history: v0 — first version.

use std::sync::Arc;

use rand::Rng;
use rand_distr::StandardNormal;

use super::evaluation::BASELINE;
use super::{
    parse_config, run_controlled_substeps, EndReason, Env, EnvConfig, EnvContext, EnvEntry, EnvSpec, EnvState,
    EpisodeClock, InfoSpec, SnapshotReader, SnapshotWriter, StepOutcome, TensorSpec,
};
use crate::control::GravityCompensation;
use crate::mujoco::{BodyId, Data, JointId, Model};
use crate::rng::EnvRng;
use crate::{assets, env_config, Error, Result};

/// Registry entry.
pub const ENTRY: EnvEntry = EnvEntry {
    id: "panda-reach",
    summary:
        "Franka Panda (robosuite 1.5.2) reaching a goal by joint torques, with/without gravity compensation (paper 002)",
    config_schema: PandaReachConfig::schema,
    make: |ctx, config| Ok(Box::new(PandaReachEnv::new(ctx, parse_config("panda-reach", config)?)?)),
    scenarios: &[BASELINE],
    metrics: None,
};

env_config! {
    /// Config of the `panda-reach` env.
    pub struct PandaReachConfig {
        /// Which task: "task1", "task2", "task3" (the paper's Tables 1–2) or "random"
        /// (a reachable goal drawn per episode).
        pub task: Task = Task::Task1, unit = "none";
        /// Add Ĝ(q) to the policy's torques (eq. 5); false for plain torque control (eq. 6).
        pub gravity_compensation: bool = true, unit = "none";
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
    fn schema() -> Vec<super::ConfigField> {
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

const PI: f64 = std::f64::consts::PI;
/// Table 1, Task 1 mean pose (rad).
pub const TASK1_Q_MEAN: [f64; 7] = [0.0, PI / 16.0, 0.0, -5.0 * PI / 6.0, 0.0, PI - 0.2, PI / 4.0];
/// Table 1, Tasks 2–3 mean pose (rad).
pub const TASK23_Q_MEAN: [f64; 7] = [-PI / 4.0, PI / 16.0, 0.0, -4.0 * PI / 6.0, 0.0, PI - 0.2, PI / 4.0];
/// Height of the paper's origin above the arm's base frame (m); see the module docs.
pub const ORIGIN_HEIGHT_M: f64 = 0.087;
/// Motor torque limits (N·m), robosuite's `torq_j1…7` ctrlranges.
pub const TORQUE_LIMITS: [f64; 7] = [80.0, 80.0, 80.0, 80.0, 80.0, 12.0, 12.0];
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

/// Collision geoms of robosuite 1.5.2's `bases/rethink_mount.xml` (the Panda's default mount),
/// in the arm's base frame: robosuite puts the mount's root at base − top_offset = (0, 0, 0.01).
const MOUNT_GEOMS: &str = r#"
      <geom name="mount_controller_box" type="box" pos="-0.325 0 -0.37" size="0.11 0.2 0.265"/>
      <geom name="mount_pedestal_feet" type="box" pos="-0.1225 0 -0.748" size="0.385 0.35 0.155"/>
      <geom name="mount_pedestal" type="cylinder" pos="-0.02 0 -0.28" size="0.18 0.31"/>"#;

/// robosuite's robot.xml turned into the physics scene described in the module docs.
///
/// # Errors
/// [`Error::AssetMissing`] when the file does not have the structure of robosuite 1.5.2's.
pub fn scene_xml(robot_xml: &str, panda_dir: &std::path::Path) -> Result<String> {
    let mut out = String::with_capacity(robot_xml.len());
    let mut saw_compiler = false;
    let mut saw_base = false;
    for line in robot_xml.lines() {
        let t = line.trim_start();
        let visual_geom = t.starts_with("<geom") && t.contains("group=\"1\"") && t.contains("contype=\"0\"");
        let visual_asset = (t.starts_with("<mesh") && t.contains("obj_meshes/")) || t.starts_with("<material");
        if visual_geom || visual_asset {
            continue;
        }
        if t.starts_with("<compiler") {
            saw_compiler = true;
            out.push_str(&format!(
                "  <compiler angle=\"radian\" meshdir=\"{}/\"/>\n  <option timestep=\"0.002\" integrator=\"Euler\"/>\n",
                panda_dir.display()
            ));
            continue;
        }
        out.push_str(line);
        out.push('\n');
        if t.starts_with("<body name=\"base\"") {
            saw_base = true;
            out.push_str(MOUNT_GEOMS);
            out.push('\n');
        }
    }
    if !(saw_compiler && saw_base) {
        return Err(Error::AssetMissing(
            "robot.xml does not look like robosuite 1.5.2's Panda (no <compiler> or base body)".into(),
        ));
    }
    Ok(out)
}

/// Loads the Panda scene once per context and applies robosuite's joint defaults.
fn load_model(ctx: &EnvContext) -> Result<Arc<Model>> {
    let path = assets::robosuite_panda_xml()?;
    ctx.cached("panda-reach:robosuite-1.5.2", || {
        let text = std::fs::read_to_string(&path)
            .map_err(|source| Error::Io { context: format!("reading {}", path.display()), source })?;
        let dir = path.parent().expect("robot.xml has a parent folder");
        let mut model = Model::from_xml_string(&scene_xml(&text, dir)?, ctx.load_options())?;
        if (model.nq(), model.nv(), model.nu()) != (7, 7, 7) {
            return Err(Error::AssetMissing(format!(
                "expected a 7-joint, 7-motor Panda, got nq {} nu {}",
                model.nq(),
                model.nu()
            )));
        }
        // robosuite's RobotModel defaults (robot_model.py): frictionloss 0.1, armature 5/(i+1).
        model.dof_frictionloss_mut().fill(0.1);
        for (i, a) in model.dof_armature_mut().iter_mut().enumerate() {
            *a = 5.0 / (i as f64 + 1.0);
        }
        Ok(model)
    })
}

/// The Panda reaching env.
pub struct PandaReachEnv {
    config: PandaReachConfig,
    task: Task,
    spec: EnvSpec,
    data: Data,
    gravity: GravityCompensation,
    hand: BodyId,
    joint_ranges: [(f64, f64); 7],
    goal: [f64; 3],
    clock: EpisodeClock,
    last_obs: Vec<f32>,
    torque: [f64; 7],
}

const INFO_TANH: usize = 0;
const INFO_BONUS: usize = 1;
const INFO_DIST: usize = 2;

impl PandaReachEnv {
    /// Builds the env (the model is loaded once per context and shared).
    ///
    /// # Errors
    /// robosuite not installed, or an invalid config.
    pub fn new(ctx: &EnvContext, config: PandaReachConfig) -> Result<Self> {
        let task = config.task;
        let model = load_model(ctx)?;
        let joints: Vec<JointId> =
            (1..=7).map(|i| model.joint(&format!("joint{i}"))).collect::<std::result::Result<_, _>>()?;
        let gravity = GravityCompensation::new(&model, &joints)?;
        let hand = model.body("right_hand")?;
        let mut joint_ranges = [(0.0, 0.0); 7];
        for (r, j) in joint_ranges.iter_mut().zip(&joints) {
            *r = model.joint_range(*j).expect("robot.xml limits every Panda joint");
        }
        let unit = |n: usize| vec![(0.0_f32, 1.0_f32); n];
        let mut fields = vec![
            ("joint_angles".to_string(), "joint angles, scaled from each joint's range to [0, 1]".to_string(), unit(7)),
            (
                "joint_velocities".to_string(),
                "joint velocities, scaled from ±rated speed to [0, 1] (clipped)".to_string(),
                unit(7),
            ),
        ];
        if config.append_goal_and_ee {
            fields.push(("goal".into(), "goal position (m, paper origin)".into(), vec![(-1.25, 1.25); 3]));
            fields.push(("end_effector".into(), "hand position (m, paper origin)".into(), vec![(-1.25, 1.25); 3]));
        }
        let observation = TensorSpec::from_fields("observation", fields);
        let action = TensorSpec::from_fields(
            "action",
            vec![(
                "joint_torques".into(),
                "torque commands in [-1, 1] × (80, 80, 80, 80, 80, 12, 12) N·m".into(),
                vec![(-1.0, 1.0); 7],
            )],
        );
        let spec = EnvSpec {
            id: "panda-reach".into(),
            observation,
            action,
            info: vec![
                InfoSpec::reward("reward_tanh", "30·(1 − tanh(5·d))"),
                InfoSpec::reward("reward_bonus", "100 when d ≤ 0.05 m, else 0"),
                InfoSpec::metric("distance_m", "m", "end-effector to goal distance d"),
            ],
            control_period_s: model.timestep() * f64::from(config.frame_skip),
            physics_steps_per_step: config.frame_skip,
            max_episode_steps: config.max_episode_steps,
            reward_max_per_step: Some(130.0),
        };
        let obs_len = spec.observation.size();
        Ok(PandaReachEnv {
            goal: task.goal().unwrap_or([0.5, 0.0, 0.3]),
            clock: EpisodeClock::new(config.max_episode_steps),
            data: Data::new(model),
            config,
            task,
            spec,
            gravity,
            hand,
            joint_ranges,
            last_obs: vec![0.0; obs_len],
            torque: [0.0; 7],
        })
    }

    /// The end-effector (hand frame origin) in the paper's frame (m), for the current poses.
    pub fn end_effector(&self) -> [f64; 3] {
        let p = self.data.body_pos(self.hand);
        [p[0], p[1], p[2] - ORIGIN_HEIGHT_M]
    }

    /// The episode's goal (m, paper origin).
    pub fn goal(&self) -> [f64; 3] {
        self.goal
    }

    /// The simulation state (read-only).
    pub fn data(&self) -> &Data {
        &self.data
    }

    /// The joint torques applied in the last physics substep (N·m).
    pub fn last_torque(&self) -> [f64; 7] {
        self.torque
    }

    fn distance(&self) -> f64 {
        let e = self.end_effector();
        ((e[0] - self.goal[0]).powi(2) + (e[1] - self.goal[1]).powi(2) + (e[2] - self.goal[2]).powi(2)).sqrt()
    }

    fn draw_random_goal(&mut self, rng: &mut EnvRng) -> [f64; 3] {
        let shoulder = [0.0, 0.0, 0.333 - ORIGIN_HEIGHT_M];
        let mut last = [0.5, 0.0, 0.3];
        for _ in 0..1000 {
            for (q, (lo, hi)) in self.data.qpos_mut().iter_mut().zip(self.joint_ranges) {
                *q = rng.gen_range(lo..=hi);
            }
            self.data.kinematics();
            let p = self.end_effector();
            last = p;
            let r = ((p[0] - shoulder[0]).powi(2) + (p[1] - shoulder[1]).powi(2) + (p[2] - shoulder[2]).powi(2)).sqrt();
            if p[0] >= 0.2 && p[2] >= 0.05 && r <= 0.8 {
                return p;
            }
        }
        last
    }

    fn write_obs(&mut self, obs: &mut [f32]) {
        for i in 0..7 {
            let (lo, hi) = self.joint_ranges[i];
            let q = self.data.qpos()[i];
            obs[i] = ((q - lo) / (hi - lo)).clamp(0.0, 1.0) as f32;
            let v = self.data.qvel()[i];
            obs[7 + i] = ((v + VELOCITY_LIMITS[i]) / (2.0 * VELOCITY_LIMITS[i])).clamp(0.0, 1.0) as f32;
        }
        if self.config.append_goal_and_ee {
            let e = self.end_effector();
            for k in 0..3 {
                obs[14 + k] = self.goal[k] as f32;
                obs[17 + k] = e[k] as f32;
            }
        }
        self.last_obs.copy_from_slice(obs);
    }

    fn write_reward(&self, info: &mut [f32]) -> f32 {
        let d = self.distance();
        let tanh = 30.0 * (1.0 - (5.0 * d).tanh());
        let bonus = if d <= 0.05 { 100.0 } else { 0.0 };
        info[INFO_TANH] = tanh as f32;
        info[INFO_BONUS] = bonus as f32;
        info[INFO_DIST] = d as f32;
        info[INFO_TANH] + info[INFO_BONUS]
    }
}

impl EnvState for PandaReachEnv {
    fn config_json(&self) -> serde_json::Value {
        serde_json::to_value(&self.config).expect("configs serialise")
    }
    fn physics_data_mut(&mut self) -> &mut Data {
        &mut self.data
    }
    fn termination_reasons(&self) -> &'static [&'static str] {
        &[]
    }
    /// The goal, the episode clock, the last observation and the last substep's torques.
    fn save_state(&self, w: &mut SnapshotWriter) {
        w.f64s(&self.goal);
        self.clock.save_state(w);
        w.f32s(&self.last_obs);
        w.f64s(&self.torque);
    }
    fn restore_state(&mut self, r: &mut SnapshotReader<'_>) -> Result<()> {
        self.goal = r.f64_array("goal")?;
        self.clock.restore_state(r)?;
        r.f32s_into("last observation", &mut self.last_obs)?;
        self.torque = r.f64_array("torque")?;
        Ok(())
    }
}

impl Env for PandaReachEnv {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn physics_data(&self) -> &Data {
        &self.data
    }

    fn reset(&mut self, rng: &mut EnvRng, obs: &mut [f32], info: &mut [f32]) -> Result<()> {
        self.data.reset();
        self.goal = match self.task.goal() {
            Some(g) => g,
            None => self.draw_random_goal(rng),
        };
        let (mean, task_var) = self.task.initial_pose();
        let sigma = self.config.init_variance_rad2.unwrap_or(task_var).sqrt();
        for (i, q) in self.data.qpos_mut().iter_mut().enumerate() {
            let z: f64 = rng.sample(StandardNormal);
            let (lo, hi) = self.joint_ranges[i];
            *q = (mean[i] + sigma * z).clamp(lo, hi);
        }
        self.data.qvel_mut().fill(0.0);
        let _ = self.data.forward();
        self.clock.restart();
        self.torque = [0.0; 7];
        self.write_obs(obs);
        let _ = self.write_reward(info);
        info[INFO_TANH] = 0.0;
        info[INFO_BONUS] = 0.0;
        Ok(())
    }

    fn step(&mut self, action: &[f32], _rng: &mut EnvRng, obs: &mut [f32], info: &mut [f32]) -> Result<StepOutcome> {
        self.spec.action.check_input(action)?;
        let mut command = [0.0; 7];
        for i in 0..7 {
            command[i] = f64::from(action[i].clamp(-1.0, 1.0)) * TORQUE_LIMITS[i];
        }
        let compensate = self.config.gravity_compensation;
        let gravity = &self.gravity;
        let torque = &mut self.torque;
        let mut g = [0.0; 7];
        let unstable = run_controlled_substeps(&mut self.data, self.config.frame_skip, |d| {
            if compensate {
                gravity.compute(d, &mut g);
            }
            for i in 0..7 {
                torque[i] = (g[i] + command[i]).clamp(-TORQUE_LIMITS[i], TORQUE_LIMITS[i]);
            }
            d.ctrl_mut().copy_from_slice(torque);
        });
        let time_up = self.clock.tick();
        let end = match unstable {
            Some(w) => {
                obs.copy_from_slice(&self.last_obs);
                info.fill(0.0);
                return Ok(StepOutcome::unstable(w));
            }
            None => time_up.then_some(EndReason::TimeLimit),
        };
        self.write_obs(obs);
        let reward = self.write_reward(info);
        Ok(StepOutcome { reward, terminated: false, truncated: end.is_some(), end })
    }
}
