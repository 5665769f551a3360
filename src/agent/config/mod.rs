//! The trainer's hyperparameters: one TOML table (`ferrogym train --train-config FILE.toml`,
//! then `--hp KEY=VALUE` overrides merged into it), every field optional, defaults per algorithm
//! documented on each field.

use serde::{Deserialize, Serialize};

use crate::{Error, Result};

#[cfg(test)]
mod tests;
mod validate;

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

/// Hyperparameters. Defaults are CleanRL's ppo_continuous_action values (for A2C:
/// Stable-Baselines3's A2C values; for SAC: CleanRL's sac_continuous_action values) adapted to
/// a vectorised batch; see [`TrainConfig::for_algo`]. Fields marked PPO/A2C are unused by SAC
/// and the SAC fields are unused by PPO and A2C.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainConfig {
    /// Learning rule. Default: set by `--algo` (ppo).
    pub algo: Algo,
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
    /// GAE λ. Default 0.95 (PPO, TRPO), 1.0 (A2C, ACKTR: n-step returns bootstrapped at the
    /// rollout's end).
    pub gae_lambda: f64,
    /// Learning rate: Adam's (PPO, A2C), the critic's Adam (TRPO), K-FAC's momentum SGD (ACKTR).
    /// Default 3e-4 (PPO), 7e-4 (A2C), 0.25 (ACKTR), 1e-3 (TRPO).
    pub learning_rate: f64,
    /// Anneal the learning rate linearly to 0 over the run (SB2's `lr_schedule` linear), else
    /// constant. Default true (PPO, ACKTR), false (A2C, TRPO).
    pub anneal_lr: bool,
    /// PPO epochs over each rollout; TRPO: the critic's epochs (SB3-contrib's
    /// `n_critic_updates`). Default 10 (A2C, ACKTR: 1, fixed).
    pub update_epochs: usize,
    /// PPO minibatches per epoch; TRPO: the critic's minibatches per epoch. Default 32 (TRPO:
    /// 16, SB3-contrib's batch of 128 from 2048 samples; A2C, ACKTR: 1, fixed).
    pub num_minibatches: usize,
    /// PPO surrogate clip ε. Default 0.2.
    pub clip_coef: f64,
    /// Clip the value loss around the rollout's values (by `clip_coef`). Default true.
    pub clip_vloss: bool,
    /// Entropy bonus coefficient (unused by TRPO). Default 0.0 (ACKTR: 0.01).
    pub ent_coef: f64,
    /// Value loss coefficient (unused by TRPO). Default 0.5 (ACKTR: 0.25).
    pub vf_coef: f64,
    /// Global gradient-norm clip (PPO, A2C, ACKTR). Default 0.5.
    pub max_grad_norm: f64,
    /// PPO: stop an update's epochs early once approx_kl exceeds this (null: never), default
    /// null. TRPO: the KL bound of the line search (required), default 0.01.
    pub target_kl: Option<f64>,
    /// Normalise advantages per minibatch. Default true (PPO), false (A2C).
    pub norm_adv: bool,
    /// Running mean/variance normalisation of observations (saved with the checkpoint), clipped
    /// to ±`obs_clip`. Default true (SAC: false, and true is refused).
    pub norm_obs: bool,
    /// Clip of normalised observations. Default 10.
    pub obs_clip: f64,
    /// Scale rewards by the running std of the discounted return (gym's NormalizeReward),
    /// clipped to ±`reward_clip`. Default true (SAC: false, and true is refused).
    pub norm_reward: bool,
    /// Clip of scaled rewards. Default 10.
    pub reward_clip: f64,
    /// Hidden layer sizes of the policy (actor) network. Default [64, 64]. SAC, DDPG, TD3: of the
    /// actor and of each critic (ReLU, whatever `activation` says), default [256, 256].
    pub actor_hidden: Vec<usize>,
    /// Hidden layer sizes of the value (critic) network. Default [64, 64].
    pub critic_hidden: Vec<usize>,
    /// Hidden-layer activation. Default tanh.
    pub activation: Activation,
    /// One trunk (the actor's hidden layers) feeding both heads instead of two networks.
    /// Default false.
    pub shared_trunk: bool,
    /// Initial log standard deviation of the Gaussian policy (state-independent). Default 0.0.
    pub init_log_std: f64,
    /// Checkpoint every this many rollouts (and at the end). Default 10.
    pub checkpoint_every: usize,
    /// Episodes averaged for the progress bar's and metrics.csv's mean return. Default 20.
    pub return_window: usize,
    /// SAC, DDPG, TD3: replay buffer capacity (transitions, summed over envs). Default 1 000 000.
    pub buffer_size: usize,
    /// SAC, DDPG, TD3: transitions per gradient step (minibatch). Default 256.
    pub batch_size: usize,
    /// SAC, DDPG, TD3: env steps (summed over envs) of uniform random actions before the policy
    /// acts; the updates wait until the replay buffer holds this many transitions. Default 5 000
    /// (DDPG, TD3: 25 000, CleanRL's).
    pub learning_starts: u64,
    /// SAC: soft update rate τ of the target critics per gradient step; DDPG/TD3: of the target
    /// actor and critics per actor step. Default 0.005.
    pub tau: f64,
    /// SAC, DDPG, TD3: Adam learning rate of the actor. Default 3e-4.
    pub policy_lr: f64,
    /// SAC: Adam learning rate of the critics and of log α. Default 1e-3 (DDPG, TD3: of the
    /// critics, default 3e-4, CleanRL's).
    pub q_lr: f64,
    /// SAC: learn the temperature α towards the entropy −|A|. Default true.
    pub autotune: bool,
    /// SAC: α at the start (fixed without `autotune`). Default 1.0 (CleanRL's log α = 0).
    pub init_alpha: f64,
    /// SAC, DDPG, TD3: update-to-data ratio, gradient steps per env step (transition); fractional values
    /// accumulate across batch steps. Default 1.0 (CleanRL: one update per step of one env).
    pub updates_per_step: f64,
    /// ACKTR: the trust region, the largest quadratic KL estimate lr² gᵀF⁻¹g a step may have;
    /// larger natural-gradient steps are scaled down to it. Default 0.001 (SB2's `kfac_clip`).
    pub kfac_clip: f64,
    /// ACKTR: weight of the value head's Gaussian Fisher term in the joint Fisher loss the
    /// K-FAC statistics are taken from. Default 1.0 (SB2).
    pub vf_fisher_coef: f64,
    /// ACKTR: damping ε added to the products of the factors' eigenvalues before inverting.
    /// Default 0.01 (SB2's KfacOptimizer `epsilon`).
    pub kfac_damping: f64,
    /// ACKTR: momentum of the update (SGD with momentum on the scaled natural gradient).
    /// Default 0.9 (SB2).
    pub kfac_momentum: f64,
    /// ACKTR: decay of the factors' running averages per update. Default 0.99 (SB2's
    /// `stats_decay`).
    pub kfac_stats_decay: f64,
    /// ACKTR: recompute the factors' eigendecompositions every this many updates. Default 1
    /// (SB2's `kfac_update`).
    pub kfac_update: usize,
    /// ACKTR: updates at the start that accumulate statistics and take plain gradient steps
    /// (at the learning rate, scaled by 1 − momentum) before natural-gradient steps begin.
    /// Default 10 (SB2's `cold_iter`).
    pub kfac_cold_iter: usize,
    /// TRPO: most conjugate-gradient iterations per update. Default 15 (SB3-contrib).
    pub cg_max_steps: usize,
    /// TRPO: damping added to the Fisher-vector products (F + damping·I). Default 0.1
    /// (SB3-contrib).
    pub cg_damping: f64,
    /// TRPO: step shrink factor of the backtracking line search. Default 0.8 (SB3-contrib).
    pub line_search_shrinking_factor: f64,
    /// TRPO: most line-search steps; the update is rejected (policy unchanged) when none
    /// satisfies the KL bound and improves the surrogate. Default 10 (SB3-contrib).
    pub line_search_max_iter: usize,
    /// DDPG/TD3: standard deviation of the Gaussian exploration noise, as a fraction of the
    /// action half-range. Default 0.1 (CleanRL).
    pub exploration_noise: f64,
    /// DDPG/TD3: update the actor (and move the targets) every this many critic updates.
    /// Default 2 (CleanRL's `policy_frequency`, for DDPG too).
    pub policy_frequency: usize,
    /// TD3: standard deviation of the target policy smoothing noise, as a fraction of the
    /// action half-range. Default 0.2 (CleanRL).
    pub target_policy_noise: f64,
    /// TD3: clip of the target policy smoothing noise, as a fraction of the action half-range.
    /// Default 0.5 (CleanRL's `noise_clip`).
    pub target_noise_clip: f64,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            algo: Algo::Ppo,
            total_steps: 200_000,
            num_envs: 8,
            threads: 0,
            torch_threads: 1,
            n_steps: 256,
            gamma: 0.99,
            gae_lambda: 0.95,
            learning_rate: 3e-4,
            anneal_lr: true,
            update_epochs: 10,
            num_minibatches: 32,
            clip_coef: 0.2,
            clip_vloss: true,
            ent_coef: 0.0,
            vf_coef: 0.5,
            max_grad_norm: 0.5,
            target_kl: None,
            norm_adv: true,
            norm_obs: true,
            obs_clip: 10.0,
            norm_reward: true,
            reward_clip: 10.0,
            actor_hidden: vec![64, 64],
            critic_hidden: vec![64, 64],
            activation: Activation::Tanh,
            shared_trunk: false,
            init_log_std: 0.0,
            checkpoint_every: 10,
            return_window: 20,
            buffer_size: 1_000_000,
            batch_size: 256,
            learning_starts: 5_000,
            tau: 0.005,
            policy_lr: 3e-4,
            q_lr: 1e-3,
            autotune: true,
            init_alpha: 1.0,
            updates_per_step: 1.0,
            kfac_clip: 0.001,
            vf_fisher_coef: 1.0,
            kfac_damping: 0.01,
            kfac_momentum: 0.9,
            kfac_stats_decay: 0.99,
            kfac_update: 1,
            kfac_cold_iter: 10,
            cg_max_steps: 15,
            cg_damping: 0.1,
            line_search_shrinking_factor: 0.8,
            line_search_max_iter: 10,
            exploration_noise: 0.1,
            policy_frequency: 2,
            target_policy_noise: 0.2,
            target_noise_clip: 0.5,
        }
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
        let base = TrainConfig { algo, ..TrainConfig::default() };
        match algo {
            Algo::Ppo => base,
            Algo::A2c => TrainConfig {
                n_steps: 5,
                gae_lambda: 1.0,
                learning_rate: 7e-4,
                anneal_lr: false,
                update_epochs: 1,
                num_minibatches: 1,
                norm_adv: false,
                ..base
            },
            Algo::Acktr => TrainConfig {
                n_steps: 20,
                gae_lambda: 1.0,
                learning_rate: 0.25,
                anneal_lr: true,
                update_epochs: 1,
                num_minibatches: 1,
                ent_coef: 0.01,
                vf_coef: 0.25,
                norm_adv: false,
                ..base
            },
            Algo::Trpo => TrainConfig {
                n_steps: 256,
                learning_rate: 1e-3,
                anneal_lr: false,
                update_epochs: 10,
                num_minibatches: 16,
                target_kl: Some(0.01),
                ..base
            },
            Algo::Ddpg | Algo::Td3 => {
                TrainConfig { learning_starts: 25_000, policy_lr: 3e-4, q_lr: 3e-4, ..TrainConfig::for_algo(Algo::Sac) }
                    .with_algo(algo)
            }
            Algo::Sac => TrainConfig {
                n_steps: 16,
                norm_obs: false,
                norm_reward: false,
                actor_hidden: vec![256, 256],
                critic_hidden: vec![256, 256],
                activation: Activation::Relu,
                ..base
            },
        }
    }

    /// The same config for another learner.
    fn with_algo(self, algo: Algo) -> TrainConfig {
        TrainConfig { algo, ..self }
    }

    /// Parses a TOML document over the defaults of `algo` (see [`TrainConfig::from_table`]).
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] for TOML syntax errors, unknown fields, wrong types or values
    /// out of range.
    pub fn from_toml(algo: Algo, text: &str) -> Result<TrainConfig> {
        let table: toml::Table = toml::from_str(text).map_err(|e| invalid(format!("{e}")))?;
        TrainConfig::from_table(algo, table)
    }

    /// A table of fields over the defaults of `algo` (a field `algo` in the table wins).
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] for unknown fields, wrong types or values out of range.
    pub fn from_table(algo: Algo, table: toml::Table) -> Result<TrainConfig> {
        let algo = match table.get("algo") {
            Some(v) => Algo::deserialize(v.clone()).map_err(|e| invalid(format!("algo: {e}")))?,
            None => algo,
        };
        let mut merged = toml::Table::try_from(TrainConfig::for_algo(algo)).expect("config serialises");
        merged.extend(table);
        let config = TrainConfig::deserialize(toml::Value::Table(merged)).map_err(|e| invalid(format!("{e}")))?;
        config.validate()?;
        Ok(config)
    }

    /// Rollout size: `num_envs × n_steps` samples (SAC: env steps per iteration; the minibatch
    /// is the `batch_size` field).
    pub fn batch_size(&self) -> usize {
        self.num_envs * self.n_steps
    }

    /// Samples per gradient step (SAC: the `batch_size` field).
    pub fn minibatch_size(&self) -> usize {
        match self.algo {
            Algo::Ppo | Algo::Trpo => self.batch_size() / self.num_minibatches,
            Algo::A2c | Algo::Acktr => self.batch_size(),
            Algo::Ddpg | Algo::Td3 | Algo::Sac => self.batch_size,
        }
    }

    /// Rollouts in the run.
    pub fn iterations(&self) -> u64 {
        self.total_steps.div_ceil(self.batch_size() as u64)
    }
}
