//! `mjcf` — any MJCF model inside the server's models directory, as an env.
//!
//! This is how users bring their own robots, and how ferrogym is compared with other engines on
//! the same XML (e.g. Gymnasium's `ant.xml`).
//!
//! | | |
//! |---|---|
//! | **Action** | one value per actuator in [-1, 1], mapped linearly to the actuator's `ctrlrange` (-1 → low, 1 → high); an actuator without `ctrllimited` takes the value as is. Values outside [-1, 1] are clipped; NaN/Inf are rejected. |
//! | **Observation** | `qpos` (nq) then `qvel` (nv), as f32, unbounded. |
//! | **Reward** | 0 unless configured: `forward_weight · v_x(forward_body) − ctrl_cost_weight · Σ a²`, where `v_x` is the world-x velocity of the body's frame over the env step (m/s), as Gymnasium's Ant/HalfCheetah compute it. |
//! | **Info** | `reward_forward`, `reward_ctrl` (the two reward terms; they sum to the reward), `x_velocity` (m/s, 0 without `forward_body`). |
//! | **Start state** | the model's `qpos0` and zero velocity, plus independent uniform noise in ±`reset_noise_scale` on every qpos and qvel entry (quaternions are renormalised). |
//! | **Episode end** | truncation after `max_episode_steps`, or when MuJoCo reports NaN/Inf/huge state values (it resets the state; the step reports `unstable:<warning>` and the last valid observation). Never terminated. |
//! | **Control period** | `frame_skip` × the model's timestep. |
//!
//! Version history: v0 — first version.

use std::sync::Arc;

use super::evaluation::BASELINE;
use super::{
    parse_config, run_substeps, scale_action, EndReason, Env, EnvConfig, EnvContext, EnvEntry, EnvSpec, EnvState,
    EpisodeClock, InfoSpec, SnapshotReader, SnapshotWriter, StepOutcome, TensorSpec,
};
use crate::mujoco::{BodyId, Data, Model};
use crate::rng::EnvRng;
use crate::{env_config, Result};
use rand::Rng;

/// Registry entry.
pub const ENTRY: EnvEntry = EnvEntry {
    id: "mjcf",
    summary: "any MJCF model inside the models directory; obs qpos+qvel, actions scaled to ctrlrange",
    config_schema: MjcfConfig::schema,
    make: |ctx, config| Ok(Box::new(MjcfEnv::new(ctx, parse_config("mjcf", config)?)?)),
    scenarios: &[BASELINE],
    metrics: None,
    controllers: &[],
};

env_config! {
    /// Config of the `mjcf` env.
    pub struct MjcfConfig {
        /// MJCF file, relative to the server's models directory (no absolute paths, no '..').
        pub model: String = "examples/cartpole.xml".to_string(), unit = "path";
        /// Physics steps per env step (each action is held for this many steps).
        pub frame_skip: u32 = 5, unit = "physics steps";
        /// Env steps per episode before truncation.
        pub max_episode_steps: u32 = 1000, unit = "env steps";
        /// Half-width of the uniform noise added to every qpos and qvel entry at reset.
        pub reset_noise_scale: f64 = 0.1, unit = "qpos/qvel units";
        /// Body whose world-x velocity is rewarded; empty for no forward reward.
        pub forward_body: String = String::new(), unit = "body name";
        /// Weight of the forward-velocity reward.
        pub forward_weight: f64 = 1.0, unit = "reward per m/s";
        /// Weight of the control cost Σ a² (a the action in [-1, 1]).
        pub ctrl_cost_weight: f64 = 0.0, unit = "reward per unit action²";
    }
}

impl EnvConfig for MjcfConfig {
    fn schema() -> Vec<super::ConfigField> {
        Self::schema_fields()
    }
    fn validate(&self) -> std::result::Result<(), String> {
        if !(1..=10_000).contains(&self.frame_skip) {
            return Err(format!("frame_skip must be in 1..=10000, got {}", self.frame_skip));
        }
        if self.max_episode_steps == 0 {
            return Err("max_episode_steps must be at least 1".into());
        }
        for (name, v) in [
            ("reset_noise_scale", self.reset_noise_scale),
            ("forward_weight", self.forward_weight),
            ("ctrl_cost_weight", self.ctrl_cost_weight),
        ] {
            if !v.is_finite() {
                return Err(format!("{name} must be finite, got {v}"));
            }
        }
        if self.reset_noise_scale < 0.0 {
            return Err(format!("reset_noise_scale must be ≥ 0, got {}", self.reset_noise_scale));
        }
        Ok(())
    }
}

const INFO_FORWARD: usize = 0;
const INFO_CTRL: usize = 1;
const INFO_XVEL: usize = 2;

/// The generic MJCF env.
pub struct MjcfEnv {
    config: MjcfConfig,
    spec: EnvSpec,
    data: Data,
    /// Per actuator: `Some((low, high))` to scale into, `None` to pass through.
    ctrl_ranges: Vec<Option<(f64, f64)>>,
    forward_body: Option<BodyId>,
    clock: EpisodeClock,
    last_obs: Vec<f32>,
}

impl MjcfEnv {
    /// Loads the model (shared through the context's cache) and builds the env.
    ///
    /// # Errors
    /// Path outside the models directory, a missing file, MuJoCo's compile error, or an unknown
    /// `forward_body`.
    pub fn new(ctx: &EnvContext, config: MjcfConfig) -> Result<Self> {
        let model = ctx.model(&config.model)?;
        Self::from_model(model, config)
    }

    /// Builds the env over an already loaded model (the config's `model` is then only a label).
    ///
    /// # Errors
    /// An unknown `forward_body`.
    pub fn from_model(model: Arc<Model>, config: MjcfConfig) -> Result<Self> {
        let forward_body = if config.forward_body.is_empty() { None } else { Some(model.body(&config.forward_body)?) };
        let nu = model.nu();
        let ctrl_ranges: Vec<_> = model.actuators().map(|a| model.actuator_ctrlrange(a)).collect();
        let unbounded = (f32::NEG_INFINITY, f32::INFINITY);
        let observation = TensorSpec::from_fields(
            "observation",
            vec![
                ("qpos".into(), "generalised positions (m, rad, quaternions)".into(), vec![unbounded; model.nq()]),
                ("qvel".into(), "generalised velocities (m/s, rad/s)".into(), vec![unbounded; model.nv()]),
            ],
        );
        let action = TensorSpec::from_fields(
            "action",
            vec![(
                "ctrl".into(),
                "actuator commands in [-1, 1], scaled to each actuator's ctrlrange".into(),
                vec![(-1.0, 1.0); nu],
            )],
        );
        let spec = EnvSpec {
            id: "mjcf".into(),
            observation,
            action,
            info: vec![
                InfoSpec::reward("reward_forward", "forward_weight × world-x velocity of forward_body"),
                InfoSpec::reward("reward_ctrl", "−ctrl_cost_weight × Σ a²"),
                InfoSpec::metric("x_velocity", "m/s", "world-x velocity of forward_body over the step"),
            ],
            control_period_s: model.timestep() * f64::from(config.frame_skip),
            physics_steps_per_step: config.frame_skip,
            max_episode_steps: config.max_episode_steps,
            reward_max_per_step: None,
            pixels: None,
        };
        let obs_len = spec.observation.size();
        Ok(MjcfEnv {
            clock: EpisodeClock::new(config.max_episode_steps),
            data: Data::new(model),
            config,
            spec,
            ctrl_ranges,
            forward_body,
            last_obs: vec![0.0; obs_len],
        })
    }

    /// The simulation state (read-only), for tests and tools.
    pub fn data(&self) -> &Data {
        &self.data
    }

    /// The simulation state, writable: for tests that inject a state (e.g. a blow-up).
    pub fn data_mut(&mut self) -> &mut Data {
        &mut self.data
    }

    fn write_obs(&mut self, obs: &mut [f32]) {
        let nq = self.data.model().nq();
        for (o, q) in obs[..nq].iter_mut().zip(self.data.qpos()) {
            *o = *q as f32;
        }
        for (o, v) in obs[nq..].iter_mut().zip(self.data.qvel()) {
            *o = *v as f32;
        }
        self.last_obs.copy_from_slice(obs);
    }

    fn forward_x(&self) -> f64 {
        self.forward_body.map_or(0.0, |b| self.data.body_pos(b)[0])
    }
}

impl EnvState for MjcfEnv {
    fn config_json(&self) -> serde_json::Value {
        serde_json::to_value(&self.config).expect("configs serialise")
    }
    fn physics_data_mut(&mut self) -> &mut Data {
        &mut self.data
    }
    fn termination_reasons(&self) -> &'static [&'static str] {
        &[]
    }
    /// The episode clock and the last observation (repeated on a blow-up).
    fn save_state(&self, w: &mut SnapshotWriter) {
        self.clock.save_state(w);
        w.f32s(&self.last_obs);
    }
    fn restore_state(&mut self, r: &mut SnapshotReader<'_>) -> Result<()> {
        self.clock.restore_state(r)?;
        r.f32s_into("last observation", &mut self.last_obs)
    }
}

impl Env for MjcfEnv {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn physics_data(&self) -> &Data {
        &self.data
    }

    fn reset(&mut self, rng: &mut EnvRng, obs: &mut [f32], info: &mut [f32]) -> Result<()> {
        self.data.reset();
        let s = self.config.reset_noise_scale;
        if s > 0.0 {
            for q in self.data.qpos_mut() {
                *q += rng.gen_range(-s..=s);
            }
            for v in self.data.qvel_mut() {
                *v += rng.gen_range(-s..=s);
            }
            self.data.normalize_quaternions();
        }
        let _ = self.data.forward();
        self.clock.restart();
        info.fill(0.0);
        self.write_obs(obs);
        Ok(())
    }

    fn step(&mut self, action: &[f32], _rng: &mut EnvRng, obs: &mut [f32], info: &mut [f32]) -> Result<StepOutcome> {
        self.spec.action.check_input(action)?;
        for ((c, a), range) in self.data.ctrl_mut().iter_mut().zip(action).zip(&self.ctrl_ranges) {
            *c = match range {
                Some((lo, hi)) => scale_action(*a, *lo, *hi),
                None => f64::from(a.clamp(-1.0, 1.0)),
            };
        }
        let x_before = self.forward_x();
        let unstable = run_substeps(&mut self.data, self.config.frame_skip, |_| {});
        let x_velocity =
            if unstable.is_some() { 0.0 } else { (self.forward_x() - x_before) / self.spec.control_period_s };
        let forward = self.config.forward_weight * x_velocity;
        let ctrl =
            -self.config.ctrl_cost_weight * action.iter().map(|a| f64::from(a.clamp(-1.0, 1.0)).powi(2)).sum::<f64>();
        info[INFO_FORWARD] = forward as f32;
        info[INFO_CTRL] = ctrl as f32;
        info[INFO_XVEL] = x_velocity as f32;
        let time_up = self.clock.tick();
        let end = match unstable {
            Some(w) => {
                // MuJoCo reset the state: report the last valid observation, not the reset one.
                obs.copy_from_slice(&self.last_obs);
                Some(EndReason::Unstable(w))
            }
            None => {
                self.write_obs(obs);
                time_up.then_some(EndReason::TimeLimit)
            }
        };
        Ok(StepOutcome {
            reward: info[INFO_FORWARD] + info[INFO_CTRL],
            terminated: false,
            truncated: end.is_some(),
            end,
        })
    }
}
