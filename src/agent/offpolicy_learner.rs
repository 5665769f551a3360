//! The off-policy learners behind one face for the training loop in [`super::offpolicy`]: SAC
//! ([`Sac`]) or DDPG/TD3 ([`Td3`]), built from a trainer config, acting with exploration,
//! updating on replay minibatches, naming the networks a checkpoint holds besides the actor, and
//! reporting each update as metrics.csv's loss columns (their per-learner meanings are
//! documented on [`super::run_dir::IterationMetrics`]).

use tch::{nn, Tensor};

use super::config::{AlgoConfig, TrainConfig};
use super::loss::UpdateStats;
use super::replay::ReplaySample;
use super::run_dir::PolicyKind;
use super::sac::{Sac, SacBatch, SacParams};
use super::td3::{Td3, Td3Params, Variant};
use crate::Result;

/// One of the off-policy learners.
pub enum OffPolicyLearner {
    /// Soft actor-critic.
    Sac(Sac),
    /// DDPG or TD3 (by its [`Variant`]).
    Td3(Td3),
}

/// One update's values of metrics.csv's loss columns (`None`: the update did not measure it).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LossColumns {
    /// `policy_loss`.
    pub policy_loss: Option<f64>,
    /// `value_loss`.
    pub value_loss: Option<f64>,
    /// `entropy`.
    pub entropy: Option<f64>,
    /// `approx_kl`.
    pub approx_kl: Option<f64>,
    /// `clip_fraction`.
    pub clip_fraction: Option<f64>,
    /// `explained_variance`.
    pub explained_variance: Option<f64>,
}

impl LossColumns {
    /// The columns in a fixed order.
    fn values(&self) -> [Option<f64>; 6] {
        [self.policy_loss, self.value_loss, self.entropy, self.approx_kl, self.clip_fraction, self.explained_variance]
    }
}

/// Sums of the loss columns over an iteration's updates, each with its own count.
#[derive(Default)]
pub struct LossSums {
    sums: [f64; 6],
    counts: [usize; 6],
}

impl LossSums {
    /// Adds one update's columns.
    pub fn add(&mut self, columns: &LossColumns) {
        for (k, value) in columns.values().into_iter().enumerate() {
            if let Some(v) = value {
                self.sums[k] += v;
                self.counts[k] += 1;
            }
        }
    }

    /// The means as the on-policy learners report theirs, NaN where no update measured the
    /// column (`action_std` always: an off-policy actor's σ depends on the state).
    pub fn mean(&self) -> UpdateStats {
        let m = |k: usize| if self.counts[k] == 0 { f64::NAN } else { self.sums[k] / self.counts[k] as f64 };
        UpdateStats {
            policy_loss: m(0),
            value_loss: m(1),
            entropy: m(2),
            approx_kl: m(3),
            clip_fraction: m(4),
            explained_variance: m(5),
            action_std: f64::NAN,
        }
    }
}

impl OffPolicyLearner {
    /// Fresh networks for `cfg.algo()` (DDPG, TD3 or SAC) with its fields, for observations of
    /// `obs_dim` and actions bounded by `low` and `high`.
    ///
    /// # Errors
    /// [`crate::Error::InvalidArgument`] for an on-policy algorithm and for what the learners'
    /// constructors reject.
    pub fn new(cfg: &TrainConfig, obs_dim: usize, low: &[f32], high: &[f32]) -> Result<OffPolicyLearner> {
        // DDPG has no target policy smoothing: its noise fields are unused (Td3::update).
        let (variant, ddpg, smoothing) = match &cfg.learner {
            AlgoConfig::Sac(c) => {
                let params = SacParams {
                    hidden: cfg.actor_hidden.clone(),
                    gamma: cfg.gamma,
                    tau: c.replay.tau,
                    policy_lr: c.replay.policy_lr,
                    q_lr: c.replay.q_lr,
                    autotune: c.autotune,
                    init_alpha: c.init_alpha,
                };
                return Ok(OffPolicyLearner::Sac(Sac::new(&params, obs_dim, low, high)?));
            }
            AlgoConfig::Ddpg(c) => (Variant::Ddpg, c, (0.0, 0.0)),
            AlgoConfig::Td3(c) => (Variant::Td3, &c.ddpg, (c.target_policy_noise, c.target_noise_clip)),
            other => {
                let name = other.algo().name();
                return Err(crate::Error::InvalidArgument(format!("{name} is not an off-policy learner")));
            }
        };
        let params = Td3Params {
            variant,
            hidden: cfg.actor_hidden.clone(),
            gamma: cfg.gamma,
            tau: ddpg.replay.tau,
            policy_lr: ddpg.replay.policy_lr,
            q_lr: ddpg.replay.q_lr,
            exploration_noise: ddpg.exploration_noise,
            policy_frequency: ddpg.policy_frequency,
            target_policy_noise: smoothing.0,
            target_noise_clip: smoothing.1,
        };
        Ok(OffPolicyLearner::Td3(Td3::new(&params, obs_dim, low, high)?))
    }

    /// Exploring actions [B, A] for observations [B, O]: SAC's sampled squashed Gaussian,
    /// DDPG's/TD3's μ(s) plus Gaussian noise, clipped to the bounds.
    pub fn act(&self, obs: &Tensor) -> Tensor {
        match self {
            OffPolicyLearner::Sac(sac) => sac.act(obs, false),
            OffPolicyLearner::Td3(td3) => td3.act(obs, true),
        }
    }

    /// One update on the minibatch `sample`, as metrics.csv's loss columns.
    ///
    /// # Errors
    /// Non-finite losses ([`crate::Error::Internal`]).
    pub fn update(&mut self, sample: &ReplaySample) -> Result<LossColumns> {
        let batch = SacBatch::from_sample(sample);
        Ok(match self {
            OffPolicyLearner::Sac(sac) => {
                let s = sac.update(&batch)?;
                LossColumns {
                    policy_loss: Some(s.actor_loss),
                    value_loss: Some(s.q_loss),
                    entropy: Some(s.entropy),
                    approx_kl: Some(s.alpha_loss),
                    clip_fraction: Some(s.alpha),
                    explained_variance: Some(s.q_mean),
                }
            }
            OffPolicyLearner::Td3(td3) => {
                let s = td3.update(&batch)?;
                LossColumns {
                    policy_loss: s.actor_loss,
                    value_loss: Some(s.q_loss),
                    explained_variance: Some(s.q_mean),
                    ..LossColumns::default()
                }
            }
        })
    }

    /// The actor's variables (the checkpoint's weights file and the final policy).
    pub fn actor_vs(&self) -> &nn::VarStore {
        match self {
            OffPolicyLearner::Sac(sac) => &sac.actor_vs,
            OffPolicyLearner::Td3(td3) => &td3.actor_vs,
        }
    }

    /// The actor's variables, to load into.
    pub fn actor_vs_mut(&mut self) -> &mut nn::VarStore {
        match self {
            OffPolicyLearner::Sac(sac) => &mut sac.actor_vs,
            OffPolicyLearner::Td3(td3) => &mut td3.actor_vs,
        }
    }

    /// The other networks a checkpoint holds, by file suffix: SAC's critics, target critics and
    /// log α; DDPG's/TD3's critics, target actor and target critics.
    pub fn parts(&self) -> Vec<(&'static str, &nn::VarStore)> {
        match self {
            OffPolicyLearner::Sac(s) => {
                vec![("critic", &s.critic_vs), ("target", &s.target_vs), ("alpha", &s.alpha_vs)]
            }
            OffPolicyLearner::Td3(t) => vec![
                ("critic", &t.critic_vs),
                ("target_actor", &t.target_actor_vs),
                ("target_critic", &t.target_critic_vs),
            ],
        }
    }

    /// [`OffPolicyLearner::parts`], to load into.
    pub fn parts_mut(&mut self) -> Vec<(&'static str, &mut nn::VarStore)> {
        match self {
            OffPolicyLearner::Sac(s) => {
                vec![("critic", &mut s.critic_vs), ("target", &mut s.target_vs), ("alpha", &mut s.alpha_vs)]
            }
            OffPolicyLearner::Td3(t) => vec![
                ("critic", &mut t.critic_vs),
                ("target_actor", &mut t.target_actor_vs),
                ("target_critic", &mut t.target_critic_vs),
            ],
        }
    }

    /// The kind of policy.json the actor is saved as.
    pub fn policy_kind(&self) -> PolicyKind {
        match self {
            OffPolicyLearner::Sac(_) => PolicyKind::SquashedGaussian,
            OffPolicyLearner::Td3(_) => PolicyKind::Deterministic,
        }
    }
}
