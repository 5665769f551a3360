//! Each learner's own settings: [`AlgoConfig`], one variant per learner, beside the fields every
//! run shares in [`TrainConfig`](super::TrainConfig). In TOML files, `--hp` and run.json they sit
//! flat beside the shared fields, the `algo` field naming the variant; a field of another learner
//! is refused by name ([`TrainConfig::from_table`](super::TrainConfig::from_table)).
//!
//! Fields that two or more learners share are grouped once: [`ActorCriticConfig`] (the four
//! on-policy learners), [`JointLossConfig`] (PPO, A2C, ACKTR: one loss over actor and critic),
//! [`ReplayConfig`] (DDPG, TD3, SAC), [`DdpgConfig`] (inside TD3's). Defaults are each learner's
//! reference implementation's (CleanRL's ppo/ddpg/td3/sac_continuous_action, Stable-Baselines3's
//! A2C, Stable-Baselines' ACKTR, SB3-contrib's TRPO) adapted to a vectorised batch.

use serde::{Deserialize, Serialize};

use super::Algo;

/// One learner's settings (serialised flat, tagged by `algo`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "algo", rename_all = "lowercase")]
pub enum AlgoConfig {
    /// PPO's.
    Ppo(PpoConfig),
    /// A2C's.
    A2c(A2cConfig),
    /// ACKTR's.
    Acktr(AcktrConfig),
    /// TRPO's.
    Trpo(TrpoConfig),
    /// DDPG's.
    Ddpg(DdpgConfig),
    /// TD3's.
    Td3(Td3Config),
    /// SAC's.
    Sac(SacConfig),
}

impl AlgoConfig {
    /// The defaults of `algo`.
    pub fn for_algo(algo: Algo) -> AlgoConfig {
        match algo {
            Algo::Ppo => AlgoConfig::Ppo(PpoConfig::default()),
            Algo::A2c => AlgoConfig::A2c(A2cConfig::default()),
            Algo::Acktr => AlgoConfig::Acktr(AcktrConfig::default()),
            Algo::Trpo => AlgoConfig::Trpo(TrpoConfig::default()),
            Algo::Ddpg => AlgoConfig::Ddpg(DdpgConfig::default()),
            Algo::Td3 => AlgoConfig::Td3(Td3Config::default()),
            Algo::Sac => AlgoConfig::Sac(SacConfig::default()),
        }
    }

    /// Which learner.
    pub fn algo(&self) -> Algo {
        match self {
            AlgoConfig::Ppo(_) => Algo::Ppo,
            AlgoConfig::A2c(_) => Algo::A2c,
            AlgoConfig::Acktr(_) => Algo::Acktr,
            AlgoConfig::Trpo(_) => Algo::Trpo,
            AlgoConfig::Ddpg(_) => Algo::Ddpg,
            AlgoConfig::Td3(_) => Algo::Td3,
            AlgoConfig::Sac(_) => Algo::Sac,
        }
    }

    /// The on-policy learners' shared settings (None for DDPG, TD3, SAC).
    pub fn actor_critic(&self) -> Option<&ActorCriticConfig> {
        match self {
            AlgoConfig::Ppo(c) => Some(&c.actor_critic),
            AlgoConfig::A2c(c) => Some(&c.actor_critic),
            AlgoConfig::Acktr(c) => Some(&c.actor_critic),
            AlgoConfig::Trpo(c) => Some(&c.actor_critic),
            AlgoConfig::Ddpg(_) | AlgoConfig::Td3(_) | AlgoConfig::Sac(_) => None,
        }
    }

    /// The joint actor-critic loss's settings (PPO, A2C, ACKTR; None for the others).
    pub fn joint_loss(&self) -> Option<&JointLossConfig> {
        match self {
            AlgoConfig::Ppo(c) => Some(&c.loss),
            AlgoConfig::A2c(c) => Some(&c.loss),
            AlgoConfig::Acktr(c) => Some(&c.loss),
            _ => None,
        }
    }

    /// The replay learners' shared settings (None for the on-policy learners).
    pub fn replay(&self) -> Option<&ReplayConfig> {
        match self {
            AlgoConfig::Ddpg(c) => Some(&c.replay),
            AlgoConfig::Td3(c) => Some(&c.ddpg.replay),
            AlgoConfig::Sac(c) => Some(&c.replay),
            _ => None,
        }
    }

    /// The on-policy learners' shared settings, mutable.
    pub fn actor_critic_mut(&mut self) -> Option<&mut ActorCriticConfig> {
        match self {
            AlgoConfig::Ppo(c) => Some(&mut c.actor_critic),
            AlgoConfig::A2c(c) => Some(&mut c.actor_critic),
            AlgoConfig::Acktr(c) => Some(&mut c.actor_critic),
            AlgoConfig::Trpo(c) => Some(&mut c.actor_critic),
            AlgoConfig::Ddpg(_) | AlgoConfig::Td3(_) | AlgoConfig::Sac(_) => None,
        }
    }
}

/// What the four on-policy learners (PPO, A2C, ACKTR, TRPO) share.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ActorCriticConfig {
    /// GAE λ. Default 0.95 (PPO, TRPO), 1.0 (A2C, ACKTR: n-step returns bootstrapped at the
    /// rollout's end).
    pub gae_lambda: f64,
    /// Learning rate: Adam's (PPO, A2C), the critic's Adam (TRPO), K-FAC's momentum SGD (ACKTR).
    /// Default 3e-4 (PPO), 7e-4 (A2C), 0.25 (ACKTR), 1e-3 (TRPO).
    pub learning_rate: f64,
    /// Anneal the learning rate linearly to 0 over the run (SB2's `lr_schedule` linear), else
    /// constant. Default true (PPO, ACKTR), false (A2C, TRPO).
    pub anneal_lr: bool,
    /// Hidden layer sizes of the value (critic) network. Default [64, 64].
    pub critic_hidden: Vec<usize>,
    /// Initial log standard deviation of the Gaussian policy (state-independent). Default 0.0.
    pub init_log_std: f64,
}

impl Default for ActorCriticConfig {
    fn default() -> Self {
        ActorCriticConfig {
            gae_lambda: 0.95,
            learning_rate: 3e-4,
            anneal_lr: true,
            critic_hidden: vec![64, 64],
            init_log_std: 0.0,
        }
    }
}

/// One loss over actor and critic, its gradient clipped: PPO, A2C, ACKTR.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct JointLossConfig {
    /// Entropy bonus coefficient. Default 0.0 (ACKTR: 0.01).
    pub ent_coef: f64,
    /// Value loss coefficient. Default 0.5 (ACKTR: 0.25).
    pub vf_coef: f64,
    /// Global gradient-norm clip (ACKTR: of its cold-start steps). Default 0.5.
    pub max_grad_norm: f64,
    /// One trunk (the actor's hidden layers) feeding both heads instead of two networks.
    /// Default false.
    pub shared_trunk: bool,
}

impl Default for JointLossConfig {
    fn default() -> Self {
        JointLossConfig { ent_coef: 0.0, vf_coef: 0.5, max_grad_norm: 0.5, shared_trunk: false }
    }
}

/// PPO (clipped surrogate), after CleanRL's ppo_continuous_action.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct PpoConfig {
    /// The on-policy learners' shared fields.
    #[serde(flatten)]
    pub actor_critic: ActorCriticConfig,
    /// The joint loss's fields.
    #[serde(flatten)]
    pub loss: JointLossConfig,
    /// Epochs over each rollout. Default 10.
    pub update_epochs: usize,
    /// Minibatches per epoch. Default 32.
    pub num_minibatches: usize,
    /// Surrogate clip ε. Default 0.2.
    pub clip_coef: f64,
    /// Clip the value loss around the rollout's values (by `clip_coef`). Default true.
    pub clip_vloss: bool,
    /// Stop an update's epochs early once the epoch's mean approx_kl exceeds this (null or
    /// absent: never). Default null.
    pub target_kl: Option<f64>,
    /// Normalise advantages per minibatch. Default true.
    pub norm_adv: bool,
}

impl Default for PpoConfig {
    fn default() -> Self {
        PpoConfig {
            actor_critic: ActorCriticConfig::default(),
            loss: JointLossConfig::default(),
            update_epochs: 10,
            num_minibatches: 32,
            clip_coef: 0.2,
            clip_vloss: true,
            target_kl: None,
            norm_adv: true,
        }
    }
}

/// A2C: one full-batch gradient step per rollout, after Stable-Baselines3's A2C.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct A2cConfig {
    /// The on-policy learners' shared fields.
    #[serde(flatten)]
    pub actor_critic: ActorCriticConfig,
    /// The joint loss's fields.
    #[serde(flatten)]
    pub loss: JointLossConfig,
    /// Normalise advantages over the rollout. Default false.
    pub norm_adv: bool,
}

impl Default for A2cConfig {
    fn default() -> Self {
        A2cConfig {
            actor_critic: ActorCriticConfig {
                gae_lambda: 1.0,
                learning_rate: 7e-4,
                anneal_lr: false,
                ..ActorCriticConfig::default()
            },
            loss: JointLossConfig::default(),
            norm_adv: false,
        }
    }
}

/// ACKTR: a K-FAC natural-gradient step in a KL trust region on A2C's n-step returns
/// (advantages not normalised), after Stable-Baselines' ACKTR.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct AcktrConfig {
    /// The on-policy learners' shared fields.
    #[serde(flatten)]
    pub actor_critic: ActorCriticConfig,
    /// The joint loss's fields.
    #[serde(flatten)]
    pub loss: JointLossConfig,
    /// The trust region, the largest quadratic KL estimate lr² gᵀF⁻¹g a step may have; larger
    /// natural-gradient steps are scaled down to it. Default 0.001 (SB2's `kfac_clip`).
    pub kfac_clip: f64,
    /// Weight of the value head's Gaussian Fisher term in the joint Fisher loss the K-FAC
    /// statistics are taken from. Default 1.0 (SB2).
    pub vf_fisher_coef: f64,
    /// Damping ε added to the products of the factors' eigenvalues before inverting. Default
    /// 0.01 (SB2's KfacOptimizer `epsilon`).
    pub kfac_damping: f64,
    /// Momentum of the update (SGD with momentum on the scaled natural gradient). Default 0.9
    /// (SB2).
    pub kfac_momentum: f64,
    /// Decay of the factors' running averages per update. Default 0.99 (SB2's `stats_decay`).
    pub kfac_stats_decay: f64,
    /// Recompute the factors' eigendecompositions every this many updates. Default 1 (SB2's
    /// `kfac_update`).
    pub kfac_update: usize,
    /// Updates at the start that accumulate statistics and take plain gradient steps (at the
    /// learning rate, scaled by 1 − momentum) before natural-gradient steps begin. Default 10
    /// (SB2's `cold_iter`).
    pub kfac_cold_iter: usize,
}

impl Default for AcktrConfig {
    fn default() -> Self {
        AcktrConfig {
            actor_critic: ActorCriticConfig { gae_lambda: 1.0, learning_rate: 0.25, ..ActorCriticConfig::default() },
            loss: JointLossConfig { ent_coef: 0.01, vf_coef: 0.25, ..JointLossConfig::default() },
            kfac_clip: 0.001,
            vf_fisher_coef: 1.0,
            kfac_damping: 0.01,
            kfac_momentum: 0.9,
            kfac_stats_decay: 0.99,
            kfac_update: 1,
            kfac_cold_iter: 10,
        }
    }
}

/// TRPO: conjugate gradient on Fisher-vector products and a backtracking line search under a KL
/// bound; the critic (never sharing the actor's trunk) fitted apart, after SB3-contrib's TRPO.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct TrpoConfig {
    /// The on-policy learners' shared fields (`learning_rate`: the critic's Adam).
    #[serde(flatten)]
    pub actor_critic: ActorCriticConfig,
    /// The critic's epochs over each rollout (SB3-contrib's `n_critic_updates`). Default 10.
    pub update_epochs: usize,
    /// The critic's minibatches per epoch. Default 16 (SB3-contrib's batch of 128 from 2048
    /// samples).
    pub num_minibatches: usize,
    /// The KL bound of the line search. Default 0.01 (SB3-contrib).
    pub target_kl: f64,
    /// Normalise advantages over the rollout. Default true.
    pub norm_adv: bool,
    /// Most conjugate-gradient iterations per update. Default 15 (SB3-contrib).
    pub cg_max_steps: usize,
    /// Damping added to the Fisher-vector products (F + damping·I). Default 0.1 (SB3-contrib).
    pub cg_damping: f64,
    /// Step shrink factor of the backtracking line search. Default 0.8 (SB3-contrib).
    pub line_search_shrinking_factor: f64,
    /// Most line-search steps; the update is rejected (policy unchanged) when none satisfies
    /// the KL bound and improves the surrogate. Default 10 (SB3-contrib).
    pub line_search_max_iter: usize,
}

impl Default for TrpoConfig {
    fn default() -> Self {
        TrpoConfig {
            actor_critic: ActorCriticConfig { learning_rate: 1e-3, anneal_lr: false, ..ActorCriticConfig::default() },
            update_epochs: 10,
            num_minibatches: 16,
            target_kl: 0.01,
            norm_adv: true,
            cg_max_steps: 15,
            cg_damping: 0.1,
            line_search_shrinking_factor: 0.8,
            line_search_max_iter: 10,
        }
    }
}

/// What the replay learners (DDPG, TD3, SAC) share. Their critics have the actor's hidden
/// sizes (`actor_hidden`) and ReLU, whatever `activation` says.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ReplayConfig {
    /// Replay buffer capacity (transitions, summed over envs). Default 1 000 000.
    pub buffer_size: usize,
    /// Transitions per gradient step (minibatch). Default 256.
    pub batch_size: usize,
    /// Env steps (summed over envs) of uniform random actions before the policy acts; the
    /// updates wait until the replay buffer holds this many transitions. Default 5 000 (SAC),
    /// 25 000 (DDPG, TD3: CleanRL's).
    pub learning_starts: u64,
    /// Soft update rate τ: SAC's of the target critics per gradient step; DDPG's and TD3's of
    /// the target actor and critics per actor step. Default 0.005.
    pub tau: f64,
    /// Adam learning rate of the actor. Default 3e-4.
    pub policy_lr: f64,
    /// Adam learning rate of the critics (SAC: and of log α). Default 1e-3 (SAC), 3e-4 (DDPG,
    /// TD3: CleanRL's).
    pub q_lr: f64,
    /// Update-to-data ratio, gradient steps per env step (transition); fractional values
    /// accumulate across batch steps. Default 1.0 (CleanRL: one update per step of one env).
    pub updates_per_step: f64,
}

impl Default for ReplayConfig {
    fn default() -> Self {
        ReplayConfig {
            buffer_size: 1_000_000,
            batch_size: 256,
            learning_starts: 5_000,
            tau: 0.005,
            policy_lr: 3e-4,
            q_lr: 1e-3,
            updates_per_step: 1.0,
        }
    }
}

impl ReplayConfig {
    /// DDPG's and TD3's defaults (CleanRL's): learning from 25 000 steps, critics at 3e-4.
    fn cleanrl_td3() -> ReplayConfig {
        ReplayConfig { learning_starts: 25_000, q_lr: 3e-4, ..ReplayConfig::default() }
    }
}

/// SAC with automatic entropy tuning, after CleanRL's sac_continuous_action.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SacConfig {
    /// The replay learners' shared fields.
    #[serde(flatten)]
    pub replay: ReplayConfig,
    /// Learn the temperature α towards the entropy −|A|. Default true.
    pub autotune: bool,
    /// α at the start (fixed without `autotune`). Default 1.0 (CleanRL's log α = 0).
    pub init_alpha: f64,
}

impl Default for SacConfig {
    fn default() -> Self {
        SacConfig { replay: ReplayConfig::default(), autotune: true, init_alpha: 1.0 }
    }
}

/// DDPG, after CleanRL's ddpg_continuous_action.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct DdpgConfig {
    /// The replay learners' shared fields.
    #[serde(flatten)]
    pub replay: ReplayConfig,
    /// Standard deviation of the Gaussian exploration noise, as a fraction of the action
    /// half-range. Default 0.1 (CleanRL).
    pub exploration_noise: f64,
    /// Update the actor (and move the targets) every this many critic updates. Default 2
    /// (CleanRL's `policy_frequency`, for DDPG too).
    pub policy_frequency: usize,
}

impl Default for DdpgConfig {
    fn default() -> Self {
        DdpgConfig { replay: ReplayConfig::cleanrl_td3(), exploration_noise: 0.1, policy_frequency: 2 }
    }
}

/// TD3: DDPG's fields plus target policy smoothing, after CleanRL's td3_continuous_action.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Td3Config {
    /// DDPG's fields.
    #[serde(flatten)]
    pub ddpg: DdpgConfig,
    /// Standard deviation of the target policy smoothing noise, as a fraction of the action
    /// half-range. Default 0.2 (CleanRL).
    pub target_policy_noise: f64,
    /// Clip of the target policy smoothing noise, as a fraction of the action half-range.
    /// Default 0.5 (CleanRL's `noise_clip`).
    pub target_noise_clip: f64,
}

impl Default for Td3Config {
    fn default() -> Self {
        Td3Config { ddpg: DdpgConfig::default(), target_policy_noise: 0.2, target_noise_clip: 0.5 }
    }
}
