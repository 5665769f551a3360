//! `panda-reach` — a Franka Emika Panda reaching a point in free space, with or without gravity
//! compensation, as in Fugal et al., "On the Impact of Gravity Compensation on Reinforcement
//! Learning in Goal-Reaching Tasks for Robotic Manipulators", Robotics 10(1):46, 2021
//! (`shared/papers/002…`, sections 3.2 and 4.1–4.3, Tables 1–2, eq. 5, 6, 12, 13).
//!
//! **Model.** Built from robosuite 1.5.2's `robots/panda/robot.xml`, read from the installed
//! package (never copied), as the paper took its simulation parameters from robosuite (section
//! 4.1): the visual-only mesh geoms (group 1, no collisions) are dropped for physics, and the arm
//! stands on robosuite's default Panda mount (`RethinkMount`): its three collision geoms are
//! transcribed from `bases/rethink_mount.xml`, placed as robosuite places them (mount top 1 cm
//! below the arm base). 500 Hz physics (dt = 2 ms, Euler). Two Panda models (`dynamics`, the
//! assembly in [`model`]):
//!
//! | `dynamics` | Joints | Hand | Action → torque command |
//! |---|---|---|---|
//! | `robosuite-1.5` (default) | robot.xml's damping (0.1 N·m·s/rad for joints 1–5, 0.01 for 6–7) plus robosuite 1.5.2's Python-side joint defaults (`models/robots/robot_model.py`): `frictionloss` 0.1 N·m and `armature` 5/(i+1) kg·m² for joint i = 0…6 | no gripper: the paper's task ignores orientation and grasping, and the hand body `right_hand` (0.5 kg in robot.xml) ends the chain | a·(80, 80, 80, 80, 80, 12, 12) N·m, robot.xml's `torq_j*` ctrlranges |
//! | `paper` | robot.xml's damping only: no armature, no frictionloss — the authors' 2019-era robosuite Panda as issue 20 found it in their published code | robosuite 1.5.2's PandaGripper (`grippers/panda_gripper.xml` and `grippers/meshes/panda_gripper/`, read from the installed package) inside `right_hand`, where robosuite attaches it, held closed: the two finger slide joints are dropped, so the fingers are welded at qpos 0 (both slides' closed end), and the gripper's position actuators and force/torque sensors are not taken — the simplest exact "closed" (no servo to tune, no extra dofs: observation and action stay 14 and 7). Collision geoms kept, 0.52 kg in all (hand 0.3, fingers 2 × 0.1, pads 2 × 0.01) | a·(87, 87, 87, 87, 12, 12, 12) N·m (Franka Emika's joint torque limits, as the authors' code scales actions), then clamped to the ctrlranges as MuJoCo clamps ctrl: joints 1–4 get at most ±80 N·m, joint 5 ±12 N·m |
//!
//! `robosuite-1.5` stays the default because every earlier run, preset pairing and the policies
//! shipped in `results/learners` were trained and tested on it (its rollouts are unchanged bit
//! for bit); `paper` is opt-in, for reproducing paper 002 on the authors' simulator (issue 20:
//! removing the armature — several times the distal links' own inertia — and the frictionloss
//! alone moved PPO's Task 1 result by a quarter). The end-effector point below is the same in
//! both, and so is the gripper-less kinematics of the hand: the gripper (centre of mass 14.2 cm
//! beyond the hand's origin along its axis) only adds mass and inertia.
//!
//! **Gravity compensation** (`gravity_compensation`; τ_max the dynamics' action scale above, the
//! motor limits robot.xml's ctrlranges):
//!
//! | Value | Torque applied |
//! |---|---|
//! | `torque` (default; `true` reads as this) | τ = Ĝ(q) + a·τ_max clipped to the motor limits (eq. 5), Ĝ(q) from the model's masses and the current poses at every 2 ms substep ([`crate::control::gravity`]); at saturation the clip takes authority from the policy. ferrogym's reading of eq. 5. |
//! | `off` (`false` reads as this) | τ = a·τ_max clipped to the motor limits (eq. 6). |
//! | `zero-gravity` | gravity switched off in the model (`opt.gravity` = 0), τ = a·τ_max clipped to the motor limits: perfect compensation with the whole torque range left to the policy — what "gravity compensation" is in the authors' code (issue 20). |
//!
//! Every `dynamics` goes with every mode; the authors' two systems are `dynamics = "paper"` with
//! `gravity_compensation = "zero-gravity"` (their GC) and `"off"` (their no-GC).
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
//! | Action (7) | joint torque command a ∈ [-1, 1] per joint, × τ_max of the `dynamics` (table above), combined with gravity compensation as `gravity_compensation` says and clipped to the motor limits ±80 N·m (joints 1–5), ±12 N·m (joints 6–7), robosuite's `torq_j*` ctrlranges. |
//! |---|---|
//! | **Observation (14, +6)** | joint angles scaled to [0, 1] over each joint's range in robot.xml (j1 ±2.8973, j2 ±1.7628, j3 ±2.8973, j4 [−3.0718, −0.0698], j5 ±2.8973, j6 [−0.0175, 3.7525], j7 ±2.8973 rad); joint velocities scaled to [0, 1] over ±the Panda's rated joint speed limits (2.175 rad/s for joints 1–4, 2.61 rad/s for 5–7, Franka Emika's published specification), both clipped to [0, 1] as the paper's observations lie in [0, 1]. With `append_goal_and_ee`: goal then end-effector position (m, paper origin, bounds ±1.25 m). |
//! | **Reward** | eq. 13: 30·(1 − tanh(5d)) + 100·u(0.05 − d), d = ‖x_ee − x_goal‖ in metres, u the unit step (u(0) = 1). Per-step maximum 130, so 65,000 per 500-step episode. |
//! | **Info** | `reward_tanh`, `reward_bonus` (the two terms), `distance_m` (d). |
//! | **Start state** | q ~ N(q_μ, σ² I) (eq. 12, Table 1), clipped into the joint ranges, zero velocity. `task1`: q_μ = (0, π/16, 0, −5π/6, 0, π−0.2, π/4), σ² = 0.0004 rad²; `task2`/`task3`: q_μ = (−π/4, π/16, 0, −4π/6, 0, π−0.2, π/4), σ² = 0.0025 rad². `random`: Task 1's q_μ with σ² = 0.0025. |
//! | **Goal** | Table 2 (cm, paper origin): task1 (60, −20, 40), task2 (40, 40, 0), task3 (30, 30, 50). `random`: the hand position of a joint configuration drawn uniformly within the joint ranges, kept when it lies in front of the robot (x ≥ 0.2 m), above the base (z ≥ 0.05 m) and within 0.8 m of the shoulder — so it is reachable by construction (the paper: the workspace holds a hemisphere of radius 80 cm in x > 0). |
//! | **Episode end** | truncation after 500 steps (50 s); never terminated. A MuJoCo blow-up truncates with `unstable:<warning>`. |
//! | **Control** | 10 Hz: each action is held for 50 physics steps. |
//!
//! Version history: v0 — first version; v1 — `dynamics` and the three `gravity_compensation`
//! modes (issue 20), defaults unchanged.

use rand::Rng;
use rand_distr::StandardNormal;

pub mod config;
pub mod model;

use super::evaluation::BASELINE;
use super::{
    parse_config, run_controlled_substeps, EndReason, Env, EnvConfig, EnvContext, EnvEntry, EnvSpec, EnvState,
    EpisodeClock, InfoSpec, SnapshotReader, SnapshotWriter, StepOutcome, TensorSpec,
};
use crate::control::GravityCompensation;
use crate::mujoco::render::{CameraView, Marker, NamedCamera};
use crate::mujoco::{BodyId, Data, JointId};
use crate::rng::EnvRng;
use crate::Result;

pub use config::{
    Dynamics, GravityCompensationMode, PandaReachConfig, Task, ORIGIN_HEIGHT_M, PAPER_ACTION_SCALE, TASK1_Q_MEAN,
    TASK23_Q_MEAN, TORQUE_LIMITS, VELOCITY_LIMITS,
};
pub use model::{gripper_parts, scene_xml, GripperParts};

/// Registry entry.
pub const ENTRY: EnvEntry = EnvEntry {
    id: "panda-reach",
    summary:
        "Franka Panda (robosuite 1.5.2) reaching a goal by joint torques, with/without gravity compensation (paper 002)",
    config_schema: PandaReachConfig::schema,
    make: |ctx, config| Ok(Box::new(PandaReachEnv::new(ctx, parse_config("panda-reach", config)?)?)),
    scenarios: &[BASELINE],
    metrics: None,
    controllers: &[],
};

/// The Panda reaching env.
pub struct PandaReachEnv {
    config: PandaReachConfig,
    task: Task,
    spec: EnvSpec,
    data: Data,
    gravity: GravityCompensation,
    /// Add Ĝ(q) to the command (`gravity_compensation = "torque"`).
    compensate: bool,
    /// τ_max: torque per unit action (N·m), the dynamics' action scale.
    action_scale: [f64; 7],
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
        let zero_gravity = config.gravity_compensation == GravityCompensationMode::ZeroGravity;
        let model = model::load_model(ctx, config.dynamics, !zero_gravity)?;
        let action_scale = config.dynamics.action_scale();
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
                format!("torque commands in [-1, 1] × ({}) N·m", action_scale.map(|t| t.to_string()).join(", ")),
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
            pixels: None,
        };
        let obs_len = spec.observation.size();
        let compensate = config.gravity_compensation == GravityCompensationMode::Torque;
        Ok(PandaReachEnv {
            goal: task.goal().unwrap_or([0.5, 0.0, 0.3]),
            clock: EpisodeClock::new(config.max_episode_steps),
            data: Data::new(model),
            config,
            task,
            spec,
            gravity,
            compensate,
            action_scale,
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

    /// "front" faces the robot from the goal side (+x), "side" looks along +y; both aim at the
    /// middle of the reach workspace, 0.3 m in front of the base and 0.45 m up.
    fn cameras(&self) -> Vec<NamedCamera> {
        let lookat = [0.3, 0.0, 0.45];
        vec![
            NamedCamera::new("front", CameraView::Free { lookat, distance: 1.5, azimuth: 180.0, elevation: -15.0 }),
            NamedCamera::new("side", CameraView::Free { lookat, distance: 1.5, azimuth: 90.0, elevation: -10.0 }),
        ]
    }

    /// The goal, a green 3 cm sphere (the 5 cm success radius of eq. 13 would hide the hand).
    fn markers(&self) -> Vec<Marker> {
        let g = self.goal;
        vec![Marker { pos: [g[0], g[1], g[2] + ORIGIN_HEIGHT_M], radius: 0.03, axis: None, rgba: [0.1, 0.9, 0.2, 0.8] }]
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
            command[i] = f64::from(action[i].clamp(-1.0, 1.0)) * self.action_scale[i];
        }
        let compensate = self.compensate;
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
