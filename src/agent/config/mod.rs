//! The trainer's hyperparameters: one TOML table (`ferrogym train --train-config FILE.toml`,
//! then `--hp KEY=VALUE` overrides merged into it), every field optional, defaults per algorithm
//! documented on each field.

use serde::{Deserialize, Serialize};

use crate::{Error, Result};

mod learners;
#[cfg(test)]
mod tests;
mod validate;

pub use learners::{
    A2cConfig, AcktrConfig, ActorCriticConfig, AlgoConfig, DdpgConfig, JointLossConfig, PpoConfig, ReplayConfig,
    SacConfig, Td3Config, TrpoConfig,
};

/// Which learning rule (its lowercase name in configs and on the command line, `--algo`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Algo {
    /// Proximal policy optimisation (clipped surrogate), after CleanRL's ppo_continuous_action.
    Ppo,
    /// Advantage actor-critic: one full-batch gradient step per rollout, no clipping.
    A2c,
    /// Actor-critic using Kronecker-factored trust region: A2C's n-step returns with a K-FAC
    /// natural-gradient step scaled into a KL trust region, after Stable-Baselines' ACKTR
    /// (src/agent/kfac.rs, src/agent/acktr.rs).
    Acktr,
    /// Trust region policy optimisation: conjugate gradient on Fisher-vector products and a
    /// backtracking line search under a KL bound, the value function fitted separately, after
    /// SB3-contrib's TRPO (src/agent/trpo.rs).
    Trpo,
    /// Deep deterministic policy gradient, off-policy from a replay buffer, after CleanRL's
    /// ddpg_continuous_action (src/agent/td3.rs, src/agent/offpolicy.rs).
    Ddpg,
    /// Twin delayed DDPG: twin critics, delayed actor updates, target policy smoothing, after
    /// CleanRL's td3_continuous_action (src/agent/td3.rs, src/agent/offpolicy.rs).
    Td3,
    /// Soft actor-critic with automatic entropy tuning, off-policy from a replay buffer, after
    /// CleanRL's sac_continuous_action (src/agent/sac.rs, src/agent/offpolicy.rs).
    Sac,
}

impl Algo {
    /// Every learner, in the order the CLI lists them.
    pub const ALL: [Algo; 7] = [Algo::Ppo, Algo::A2c, Algo::Acktr, Algo::Trpo, Algo::Ddpg, Algo::Td3, Algo::Sac];

    /// Whether it learns off-policy from a replay buffer (DDPG, TD3, SAC: trained by
    /// `agent::offpolicy`), rather than from fresh rollouts (`agent::trainer`).
    pub fn is_off_policy(self) -> bool {
        matches!(self, Algo::Ddpg | Algo::Td3 | Algo::Sac)
    }

    /// Its lowercase name (the `algo` field's and `--algo`'s spelling).
    pub fn name(self) -> &'static str {
        match self {
            Algo::Ppo => "ppo",
            Algo::A2c => "a2c",
            Algo::Acktr => "acktr",
            Algo::Trpo => "trpo",
            Algo::Ddpg => "ddpg",
            Algo::Td3 => "td3",
            Algo::Sac => "sac",
        }
    }
}

/// Hidden-layer nonlinearity.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Activation {
    /// tanh (CleanRL's and paper 001's choice).
    Tanh,
    /// max(0, x).
    Relu,
}

/// Hyperparameters: the fields every run shares, and the learner's own ([`AlgoConfig`], in
/// TOML and run.json flat beside them, tagged by `algo`). Defaults are per learner (see
/// [`TrainConfig::for_algo`]); a field of another learner is an error naming it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrainConfig {
    /// Env steps to train for, summed over envs. Default 200 000.
    pub total_steps: u64,
    /// Envs in the training batch. Default 8.
    pub num_envs: usize,
    /// Simulation threads for the batch (0: one per core). Default 0.
    pub threads: usize,
    /// libtorch intra-op threads (0: one per core). Default 1: libtorch's OpenMP threads
    /// busy-wait between calls and steal the cores the simulation threads run on (measured:
    /// 597 vs 1152 env steps/s on 2 cores).
    pub torch_threads: usize,
    /// Env steps per env per rollout. Default 256 (PPO, TRPO), 5 (A2C), 20 (ACKTR). DDPG, TD3,
    /// SAC: batch steps per iteration (one metrics.csv row, the unit of `checkpoint_every`),
    /// default 16.
    pub n_steps: usize,
    /// Discount γ per env step. Default 0.99.
    pub gamma: f64,
    /// Running mean/variance normalisation of observations (saved with the checkpoint), clipped
    /// to ±`obs_clip`. Default true (DDPG, TD3, SAC: false, and true is refused).
    pub norm_obs: bool,
    /// Clip of normalised observations. Default 10.
    pub obs_clip: f64,
    /// Scale rewards by the running std of the discounted return (gym's NormalizeReward),
    /// clipped to ±`reward_clip`. Default true (DDPG, TD3, SAC: false, and true is refused).
    pub norm_reward: bool,
    /// Clip of scaled rewards. Default 10.
    pub reward_clip: f64,
    /// Hidden layer sizes of the policy (actor) network. Default [64, 64]. DDPG, TD3, SAC: of
    /// the actor and of each critic (ReLU, whatever `activation` says), default [256, 256].
    pub actor_hidden: Vec<usize>,
    /// Hidden-layer activation of the on-policy learners' networks. Default tanh (DDPG, TD3,
    /// SAC: relu, the only one they use).
    pub activation: Activation,
    /// Checkpoint every this many rollouts (and at the end). Default 10.
    pub checkpoint_every: usize,
    /// Episodes averaged for the progress bar's and metrics.csv's mean return. Default 20.
    pub return_window: usize,
    /// The learner and its own fields (`algo` names it). Default: set by `--algo` (ppo).
    #[serde(flatten)]
    pub learner: AlgoConfig,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig::for_algo(Algo::Ppo)
    }
}

/// A trainer config error.
fn invalid(message: String) -> Error {
    Error::InvalidConfig { env: "trainer".into(), message }
}

/// Sets one field of a trainer config table from `KEY=VALUE` (`--hp`): VALUE is a TOML value
/// (`1e-4`, `true`, `[300, 300]`, `'ppo'`), else taken as a string. It replaces the whole value
/// of KEY, whatever shape it had (a multi-line array, a table).
///
/// # Errors
/// [`Error::InvalidConfig`] when there is no `=` or KEY is empty.
pub fn set_field(table: &mut toml::Table, assignment: &str) -> Result<()> {
    let (key, value) =
        assignment.split_once('=').ok_or_else(|| invalid(format!("expected KEY=VALUE, got {assignment:?}")))?;
    let (key, value) = (key.trim(), value.trim());
    if key.is_empty() {
        return Err(invalid(format!("expected KEY=VALUE, got {assignment:?}")));
    }
    let parsed = toml::from_str::<toml::Table>(&format!("value = {value}")).ok().and_then(|mut t| t.remove("value"));
    table.insert(key.to_string(), parsed.unwrap_or_else(|| toml::Value::String(value.to_string())));
    Ok(())
}

impl TrainConfig {
    /// The defaults of `algo`.
    pub fn for_algo(algo: Algo) -> TrainConfig {
        let off_policy = algo.is_off_policy();
        TrainConfig {
            total_steps: 200_000,
            num_envs: 8,
            threads: 0,
            torch_threads: 1,
            n_steps: match algo {
                Algo::Ppo | Algo::Trpo => 256,
                Algo::A2c => 5,
                Algo::Acktr => 20,
                Algo::Ddpg | Algo::Td3 | Algo::Sac => 16,
            },
            gamma: 0.99,
            norm_obs: !off_policy,
            obs_clip: 10.0,
            norm_reward: !off_policy,
            reward_clip: 10.0,
            actor_hidden: if off_policy { vec![256, 256] } else { vec![64, 64] },
            activation: if off_policy { Activation::Relu } else { Activation::Tanh },
            checkpoint_every: 10,
            return_window: 20,
            learner: AlgoConfig::for_algo(algo),
        }
    }

    /// Which learner.
    pub fn algo(&self) -> Algo {
        self.learner.algo()
    }

    /// The names of `algo`'s fields (the shared ones and its own, `algo` included), in
    /// serialisation order.
    pub fn fields(algo: Algo) -> Vec<String> {
        TrainConfig::for_algo(algo).to_map().keys().cloned().collect()
    }

    /// The config as one flat JSON object (what run.json holds; PPO's unset `target_kl` as null).
    fn to_map(&self) -> serde_json::Map<String, serde_json::Value> {
        match serde_json::to_value(self).expect("a trainer config serialises") {
            serde_json::Value::Object(map) => map,
            _ => unreachable!("a struct serialises to an object"),
        }
    }

    /// Parses a TOML document over the defaults of `algo` (see [`TrainConfig::from_table`]).
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] for TOML syntax errors, unknown or foreign fields, wrong types or
    /// values out of range.
    pub fn from_toml(algo: Algo, text: &str) -> Result<TrainConfig> {
        let table: toml::Table = toml::from_str(text).map_err(|e| invalid(format!("{e}")))?;
        TrainConfig::from_table(algo, table)
    }

    /// A table of fields over the defaults of `algo` (a field `algo` in the table wins).
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] naming the field for a field no learner has, for another
    /// learner's field (naming both learners), for a wrong type and for a value out of range.
    pub fn from_table(algo: Algo, table: toml::Table) -> Result<TrainConfig> {
        let algo = match table.get("algo") {
            Some(v) => Algo::deserialize(v.clone()).map_err(|e| invalid(format!("algo: {e}")))?,
            None => algo,
        };
        let defaults = TrainConfig::for_algo(algo).to_map();
        let mut merged = defaults.clone();
        for (key, value) in table {
            if !defaults.contains_key(&key) {
                return Err(invalid(foreign_field(algo, &key)));
            }
            let value = serde_json::to_value(&value).map_err(|e| invalid(format!("{key}: {e}")))?;
            merged.insert(key, value);
        }
        let config = serde_json::from_value::<TrainConfig>(serde_json::Value::Object(merged.clone()))
            .map_err(|e| invalid(format!("{}{e}", bad_field(&defaults, &merged))))?;
        config.validate()?;
        Ok(config)
    }

    /// Rollout size: `num_envs × n_steps` samples (DDPG, TD3, SAC: env steps per iteration;
    /// their minibatch is the `batch_size` field).
    pub fn rollout_size(&self) -> usize {
        self.num_envs * self.n_steps
    }

    /// Samples per gradient step: PPO's and TRPO's critic's rollout / `num_minibatches`, A2C's
    /// and ACKTR's whole rollout, the replay learners' `batch_size`.
    pub fn minibatch_size(&self) -> usize {
        match &self.learner {
            AlgoConfig::Ppo(c) => self.rollout_size() / c.num_minibatches,
            AlgoConfig::Trpo(c) => self.rollout_size() / c.num_minibatches,
            AlgoConfig::A2c(_) | AlgoConfig::Acktr(_) => self.rollout_size(),
            AlgoConfig::Ddpg(_) | AlgoConfig::Td3(_) | AlgoConfig::Sac(_) => {
                self.learner.replay().expect("a replay learner").batch_size
            }
        }
    }

    /// Rollouts in the run.
    pub fn iterations(&self) -> u64 {
        self.total_steps.div_ceil(self.rollout_size() as u64)
    }
}

/// Why `key` is not a field of `algo`: another learner's (naming them), or no learner's.
fn foreign_field(algo: Algo, key: &str) -> String {
    let owners: Vec<&str> = Algo::ALL
        .iter()
        .filter(|a| **a != algo && TrainConfig::fields(**a).iter().any(|f| f == key))
        .map(|a| a.name())
        .collect();
    let name = algo.name();
    if owners.is_empty() {
        format!("unknown field `{key}` for {name}; its fields are {}", TrainConfig::fields(algo).join(", "))
    } else {
        format!("`{key}` is not a field of {name}: it belongs to {}", owners.join(", "))
    }
}

/// "`key`: " for the first field of `merged` that fails to deserialise on its own over the
/// defaults (serde_json's errors name the type, not the field), else "".
fn bad_field(
    defaults: &serde_json::Map<String, serde_json::Value>,
    merged: &serde_json::Map<String, serde_json::Value>,
) -> String {
    for (key, value) in merged {
        if defaults.get(key) == Some(value) {
            continue;
        }
        let mut probe = defaults.clone();
        probe.insert(key.clone(), value.clone());
        if serde_json::from_value::<TrainConfig>(serde_json::Value::Object(probe)).is_err() {
            return format!("{key}: ");
        }
    }
    String::new()
}
