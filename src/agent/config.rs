//! The trainer's hyperparameters: one TOML table (`ferrogym train --train-config FILE.toml`,
//! then `--hp KEY=VALUE` overrides merged into it), every field optional, defaults per algorithm
//! documented on each field.

use serde::{Deserialize, Serialize};

use crate::{Error, Result};

/// Which learning rule.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Algo {
    /// Proximal policy optimisation (clipped surrogate), after CleanRL's ppo_continuous_action.
    Ppo,
    /// Advantage actor-critic: one full-batch gradient step per rollout, no clipping.
    A2c,
    /// Soft actor-critic with automatic entropy tuning, off-policy from a replay buffer, after
    /// CleanRL's sac_continuous_action (src/agent/sac.rs, src/agent/offpolicy.rs).
    Sac,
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
    /// Env steps per env per rollout. Default 256 (PPO), 5 (A2C). SAC: batch steps per
    /// iteration (one metrics.csv row, the unit of `checkpoint_every`), default 16.
    pub n_steps: usize,
    /// Discount γ per env step. Default 0.99.
    pub gamma: f64,
    /// GAE λ. Default 0.95 (PPO), 1.0 (A2C).
    pub gae_lambda: f64,
    /// Adam learning rate (PPO/A2C). Default 3e-4 (PPO), 7e-4 (A2C).
    pub learning_rate: f64,
    /// Anneal the learning rate linearly to 0 over the run. Default true (PPO), false (A2C).
    pub anneal_lr: bool,
    /// PPO epochs over each rollout. Default 10 (A2C: 1, fixed).
    pub update_epochs: usize,
    /// PPO minibatches per epoch. Default 32 (A2C: 1, fixed).
    pub num_minibatches: usize,
    /// PPO surrogate clip ε. Default 0.2.
    pub clip_coef: f64,
    /// Clip the value loss around the rollout's values (by `clip_coef`). Default true.
    pub clip_vloss: bool,
    /// Entropy bonus coefficient. Default 0.0.
    pub ent_coef: f64,
    /// Value loss coefficient. Default 0.5.
    pub vf_coef: f64,
    /// Global gradient-norm clip. Default 0.5.
    pub max_grad_norm: f64,
    /// Stop an update's epochs early once approx_kl exceeds this (null: never). Default null.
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
    /// Hidden layer sizes of the policy (actor) network. Default [64, 64]. SAC: of the actor and
    /// of each critic (ReLU, whatever `activation` says), default [256, 256].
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
    /// SAC: replay buffer capacity (transitions, summed over envs). Default 1 000 000.
    pub buffer_size: usize,
    /// SAC: transitions per gradient step (minibatch). Default 256.
    pub batch_size: usize,
    /// SAC: env steps (summed over envs) of uniform random actions before the policy acts; the
    /// updates wait until the replay buffer holds this many transitions. Default 5 000.
    pub learning_starts: u64,
    /// SAC: soft update rate τ of the target critics per gradient step. Default 0.005.
    pub tau: f64,
    /// SAC: Adam learning rate of the actor. Default 3e-4.
    pub policy_lr: f64,
    /// SAC: Adam learning rate of the critics and of log α. Default 1e-3.
    pub q_lr: f64,
    /// SAC: learn the temperature α towards the entropy −|A|. Default true.
    pub autotune: bool,
    /// SAC: α at the start (fixed without `autotune`). Default 1.0 (CleanRL's log α = 0).
    pub init_alpha: f64,
    /// SAC: update-to-data ratio, gradient steps per env step (transition); fractional values
    /// accumulate across batch steps. Default 1.0 (CleanRL: one update per step of one env).
    pub updates_per_step: f64,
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
        }
    }
}

/// x > 0 (false for NaN).
fn is_positive(x: f64) -> bool {
    x > 0.0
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
            Algo::Ppo => self.batch_size() / self.num_minibatches,
            Algo::A2c => self.batch_size(),
            Algo::Sac => self.batch_size,
        }
    }

    /// Rollouts in the run.
    pub fn iterations(&self) -> u64 {
        self.total_steps.div_ceil(self.batch_size() as u64)
    }

    /// Checks ranges.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] naming the field.
    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(invalid(m));
        if self.num_envs == 0 || self.n_steps == 0 || self.total_steps == 0 {
            return bad("num_envs, n_steps and total_steps must be at least 1".into());
        }
        if !(0.0..=1.0).contains(&self.gamma) || !(0.0..=1.0).contains(&self.gae_lambda) {
            return bad("gamma and gae_lambda must lie in [0, 1]".into());
        }
        if !(is_positive(self.learning_rate) && self.learning_rate.is_finite()) {
            return bad(format!("learning_rate must be positive, got {}", self.learning_rate));
        }
        if self.algo == Algo::Ppo {
            if self.update_epochs == 0 || self.num_minibatches == 0 || self.num_minibatches > self.batch_size() {
                return bad(format!(
                    "update_epochs ≥ 1 and 1 ≤ num_minibatches ≤ num_envs·n_steps = {} required",
                    self.batch_size()
                ));
            }
            if !is_positive(self.clip_coef) {
                return bad("clip_coef must be positive".into());
            }
        }
        if self.actor_hidden.is_empty() || self.actor_hidden.contains(&0) || self.critic_hidden.contains(&0) {
            return bad("actor_hidden needs at least one layer and no layer may have 0 units".into());
        }
        if !is_positive(self.max_grad_norm) || !is_positive(self.obs_clip) || !is_positive(self.reward_clip) {
            return bad("max_grad_norm, obs_clip and reward_clip must be positive".into());
        }
        if self.checkpoint_every == 0 || self.return_window == 0 {
            return bad("checkpoint_every and return_window must be at least 1".into());
        }
        if self.algo == Algo::Sac {
            self.validate_sac()?;
        }
        Ok(())
    }

    /// Checks SAC's fields.
    fn validate_sac(&self) -> Result<()> {
        let bad = |m: String| Err(invalid(m));
        if self.buffer_size == 0 || self.batch_size == 0 {
            return bad(format!(
                "buffer_size and batch_size must be at least 1, got {} and {}",
                self.buffer_size, self.batch_size
            ));
        }
        for (name, value) in [("policy_lr", self.policy_lr), ("q_lr", self.q_lr), ("init_alpha", self.init_alpha)] {
            if !(is_positive(value) && value.is_finite()) {
                return bad(format!("{name} must be positive, got {value}"));
            }
        }
        if !(is_positive(self.tau) && self.tau <= 1.0) {
            return bad(format!("tau must lie in (0, 1], got {}", self.tau));
        }
        if !(is_positive(self.updates_per_step) && self.updates_per_step.is_finite()) {
            return bad(format!("updates_per_step must be positive, got {}", self.updates_per_step));
        }
        if self.norm_obs || self.norm_reward {
            return bad("norm_obs and norm_reward are not supported with sac (set them false)".into());
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hp_overrides_replace_multi_line_arrays_and_tables_of_the_file() {
        let file = "learning_rate = 1e-3\nactor_hidden = [\n    32,\n    32,\n]\ncritic_hidden = [16,\n 16]\n";
        let mut table: toml::Table = toml::from_str(file).unwrap();
        set_field(&mut table, "actor_hidden=[8, 8, 8]").unwrap();
        set_field(&mut table, " gamma = 0.9 ").unwrap();
        set_field(&mut table, "algo=a2c").unwrap();
        let cfg = TrainConfig::from_table(Algo::Ppo, table).unwrap();
        assert_eq!(cfg.actor_hidden, vec![8, 8, 8]);
        assert_eq!(cfg.critic_hidden, vec![16, 16]);
        assert_eq!((cfg.learning_rate, cfg.gamma), (1e-3, 0.9));
        assert_eq!(cfg.algo, Algo::A2c);
        assert_eq!(cfg.n_steps, 5, "the defaults of the algo the table names");
        assert!(set_field(&mut toml::Table::new(), "no_equals_sign").is_err());
    }

    #[test]
    fn bad_fields_are_named() {
        let mut table = toml::Table::new();
        set_field(&mut table, "no_such_field=1").unwrap();
        let err = TrainConfig::from_table(Algo::Ppo, table).unwrap_err().to_string();
        assert!(err.contains("no_such_field"), "{err}");
        let mut table = toml::Table::new();
        set_field(&mut table, "learning_rate=fast").unwrap();
        assert!(TrainConfig::from_table(Algo::Ppo, table).is_err());
        assert!(TrainConfig::from_toml(Algo::Ppo, "learning_rate = -1")
            .unwrap_err()
            .to_string()
            .contains("learning_rate"));
    }

    #[test]
    fn sac_has_cleanrl_defaults_and_names_its_bad_fields() {
        let cfg = TrainConfig::for_algo(Algo::Sac);
        assert_eq!((cfg.buffer_size, cfg.batch_size, cfg.learning_starts), (1_000_000, 256, 5_000));
        assert_eq!((cfg.tau, cfg.policy_lr, cfg.q_lr, cfg.gamma), (0.005, 3e-4, 1e-3, 0.99));
        assert!(cfg.autotune && !cfg.norm_obs && !cfg.norm_reward);
        assert_eq!(cfg.minibatch_size(), 256);
        cfg.validate().unwrap();
        for (field, value) in [("tau", "0"), ("q_lr", "-1"), ("updates_per_step", "0"), ("batch_size", "0")] {
            let mut table = toml::Table::new();
            set_field(&mut table, &format!("{field}={value}")).unwrap();
            let err = TrainConfig::from_table(Algo::Sac, table).unwrap_err().to_string();
            assert!(err.contains(field), "{field}: {err}");
        }
    }
}
