//! The trainer config's range checks, per learner family.

use super::{invalid, Algo, TrainConfig};
use crate::Result;

/// x > 0 (false for NaN).
fn is_positive(x: f64) -> bool {
    x > 0.0
}

impl TrainConfig {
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
        if matches!(self.algo, Algo::Ppo | Algo::Trpo) {
            if self.update_epochs == 0 || self.num_minibatches == 0 || self.num_minibatches > self.batch_size() {
                return bad(format!(
                    "update_epochs ≥ 1 and 1 ≤ num_minibatches ≤ num_envs·n_steps = {} required",
                    self.batch_size()
                ));
            }
            if self.algo == Algo::Ppo && !is_positive(self.clip_coef) {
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
        match self.algo {
            Algo::Acktr => self.validate_acktr()?,
            Algo::Trpo => self.validate_trpo()?,
            Algo::Ddpg | Algo::Td3 | Algo::Sac => self.validate_off_policy()?,
            Algo::Ppo | Algo::A2c => {}
        }
        Ok(())
    }

    /// Checks ACKTR's fields.
    fn validate_acktr(&self) -> Result<()> {
        for (name, value) in [("kfac_clip", self.kfac_clip), ("kfac_damping", self.kfac_damping)] {
            if !(is_positive(value) && value.is_finite()) {
                return Err(invalid(format!("{name} must be positive, got {value}")));
            }
        }
        if !(self.vf_fisher_coef >= 0.0 && self.vf_fisher_coef.is_finite()) {
            return Err(invalid(format!("vf_fisher_coef must be ≥ 0, got {}", self.vf_fisher_coef)));
        }
        for (name, value) in [("kfac_momentum", self.kfac_momentum), ("kfac_stats_decay", self.kfac_stats_decay)] {
            if !(0.0..1.0).contains(&value) {
                return Err(invalid(format!("{name} must lie in [0, 1), got {value}")));
            }
        }
        if self.kfac_update == 0 {
            return Err(invalid("kfac_update must be at least 1".into()));
        }
        Ok(())
    }

    /// Checks TRPO's fields.
    fn validate_trpo(&self) -> Result<()> {
        match self.target_kl {
            Some(kl) if is_positive(kl) && kl.is_finite() => {}
            other => return Err(invalid(format!("target_kl (TRPO's KL bound) must be positive, got {other:?}"))),
        }
        if self.shared_trunk {
            return Err(invalid(
                "shared_trunk must be false for TRPO (the critic is fitted apart from the policy)".into(),
            ));
        }
        if self.cg_max_steps == 0 || self.line_search_max_iter == 0 {
            return Err(invalid("cg_max_steps and line_search_max_iter must be at least 1".into()));
        }
        if !(self.cg_damping >= 0.0 && self.cg_damping.is_finite()) {
            return Err(invalid(format!("cg_damping must be ≥ 0, got {}", self.cg_damping)));
        }
        let shrink = self.line_search_shrinking_factor;
        if !(is_positive(shrink) && shrink < 1.0) {
            return Err(invalid(format!("line_search_shrinking_factor must lie in (0, 1), got {shrink}")));
        }
        Ok(())
    }

    /// Checks the off-policy learners' fields (DDPG, TD3, SAC).
    fn validate_off_policy(&self) -> Result<()> {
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
            let algo = self.algo.name();
            return bad(format!("norm_obs and norm_reward are not supported with {algo} (set them false)"));
        }
        if matches!(self.algo, Algo::Ddpg | Algo::Td3) {
            if self.policy_frequency == 0 {
                return bad("policy_frequency must be at least 1".into());
            }
            for (name, value) in [
                ("exploration_noise", self.exploration_noise),
                ("target_policy_noise", self.target_policy_noise),
                ("target_noise_clip", self.target_noise_clip),
            ] {
                if !(value >= 0.0 && value.is_finite()) {
                    return bad(format!("{name} must be ≥ 0, got {value}"));
                }
            }
        }
        Ok(())
    }
}
