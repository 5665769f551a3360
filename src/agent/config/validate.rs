//! The trainer config's range checks: the shared fields, then the learner's own.

use super::{invalid, AlgoConfig, TrainConfig};
use crate::Result;

/// x > 0 (false for NaN).
fn is_positive(x: f64) -> bool {
    x > 0.0
}

/// Err naming `name` unless `value` is positive and finite.
fn positive(name: &str, value: f64) -> Result<()> {
    if is_positive(value) && value.is_finite() {
        Ok(())
    } else {
        Err(invalid(format!("{name} must be positive, got {value}")))
    }
}

/// Err naming `name` unless `value` is ≥ 0 and finite.
fn non_negative(name: &str, value: f64) -> Result<()> {
    if value >= 0.0 && value.is_finite() {
        Ok(())
    } else {
        Err(invalid(format!("{name} must be ≥ 0, got {value}")))
    }
}

impl TrainConfig {
    /// Checks ranges.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`](crate::Error::InvalidConfig) naming the field.
    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(invalid(m));
        if self.num_envs == 0 || self.n_steps == 0 || self.total_steps == 0 {
            return bad("num_envs, n_steps and total_steps must be at least 1".into());
        }
        if !(0.0..=1.0).contains(&self.gamma) {
            return bad(format!("gamma must lie in [0, 1], got {}", self.gamma));
        }
        if self.actor_hidden.is_empty() || self.actor_hidden.contains(&0) {
            return bad("actor_hidden needs at least one layer and no layer may have 0 units".into());
        }
        if !is_positive(self.obs_clip) || !is_positive(self.reward_clip) {
            return bad("obs_clip and reward_clip must be positive".into());
        }
        if self.checkpoint_every == 0 || self.return_window == 0 {
            return bad("checkpoint_every and return_window must be at least 1".into());
        }
        if let Some(ac) = self.learner.actor_critic() {
            if !(0.0..=1.0).contains(&ac.gae_lambda) {
                return bad(format!("gae_lambda must lie in [0, 1], got {}", ac.gae_lambda));
            }
            positive("learning_rate", ac.learning_rate)?;
            if ac.critic_hidden.contains(&0) {
                return bad("no layer of critic_hidden may have 0 units".into());
            }
        }
        if let Some(loss) = self.learner.joint_loss() {
            positive("max_grad_norm", loss.max_grad_norm)?;
        }
        match &self.learner {
            AlgoConfig::Ppo(c) => {
                self.check_minibatches(c.update_epochs, c.num_minibatches)?;
                positive("clip_coef", c.clip_coef)?;
                if let Some(kl) = c.target_kl {
                    positive("target_kl", kl)?;
                }
            }
            AlgoConfig::A2c(_) => {}
            AlgoConfig::Acktr(c) => {
                positive("kfac_clip", c.kfac_clip)?;
                positive("kfac_damping", c.kfac_damping)?;
                non_negative("vf_fisher_coef", c.vf_fisher_coef)?;
                for (name, value) in [("kfac_momentum", c.kfac_momentum), ("kfac_stats_decay", c.kfac_stats_decay)] {
                    if !(0.0..1.0).contains(&value) {
                        return bad(format!("{name} must lie in [0, 1), got {value}"));
                    }
                }
                if c.kfac_update == 0 {
                    return bad("kfac_update must be at least 1".into());
                }
            }
            AlgoConfig::Trpo(c) => {
                self.check_minibatches(c.update_epochs, c.num_minibatches)?;
                positive("target_kl (TRPO's KL bound)", c.target_kl)?;
                if c.cg_max_steps == 0 || c.line_search_max_iter == 0 {
                    return bad("cg_max_steps and line_search_max_iter must be at least 1".into());
                }
                non_negative("cg_damping", c.cg_damping)?;
                let shrink = c.line_search_shrinking_factor;
                if !(is_positive(shrink) && shrink < 1.0) {
                    return bad(format!("line_search_shrinking_factor must lie in (0, 1), got {shrink}"));
                }
            }
            AlgoConfig::Ddpg(_) | AlgoConfig::Td3(_) | AlgoConfig::Sac(_) => self.validate_replay()?,
        }
        Ok(())
    }

    /// PPO's epochs and minibatches, TRPO's critic's: at least one of each, no more
    /// minibatches than samples.
    fn check_minibatches(&self, update_epochs: usize, num_minibatches: usize) -> Result<()> {
        if update_epochs == 0 || num_minibatches == 0 || num_minibatches > self.rollout_size() {
            return Err(invalid(format!(
                "update_epochs ≥ 1 and 1 ≤ num_minibatches ≤ num_envs·n_steps = {} required",
                self.rollout_size()
            )));
        }
        Ok(())
    }

    /// Checks the replay learners' fields (DDPG, TD3, SAC).
    fn validate_replay(&self) -> Result<()> {
        let bad = |m: String| Err(invalid(m));
        let r = self.learner.replay().expect("a replay learner");
        if r.buffer_size == 0 || r.batch_size == 0 {
            return bad(format!(
                "buffer_size and batch_size must be at least 1, got {} and {}",
                r.buffer_size, r.batch_size
            ));
        }
        positive("policy_lr", r.policy_lr)?;
        positive("q_lr", r.q_lr)?;
        if !(is_positive(r.tau) && r.tau <= 1.0) {
            return bad(format!("tau must lie in (0, 1], got {}", r.tau));
        }
        positive("updates_per_step", r.updates_per_step)?;
        if self.norm_obs || self.norm_reward {
            let algo = self.algo().name();
            return bad(format!("norm_obs and norm_reward are not supported with {algo} (set them false)"));
        }
        let ddpg = match &self.learner {
            AlgoConfig::Sac(c) => return positive("init_alpha", c.init_alpha),
            AlgoConfig::Ddpg(c) => c,
            AlgoConfig::Td3(c) => {
                non_negative("target_policy_noise", c.target_policy_noise)?;
                non_negative("target_noise_clip", c.target_noise_clip)?;
                &c.ddpg
            }
            _ => unreachable!("validate_replay is called for DDPG, TD3 and SAC"),
        };
        if ddpg.policy_frequency == 0 {
            return bad("policy_frequency must be at least 1".into());
        }
        non_negative("exploration_noise", ddpg.exploration_noise)
    }
}
