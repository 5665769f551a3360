//! The two learning rules' losses on one minibatch, as plain functions of tensors so they can be
//! checked against hand-computed values, and [`UpdateStats`], what an update reports of them.

use tch::{Kind, Tensor};

/// What one update reports (means over its gradient steps).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct UpdateStats {
    /// Policy (surrogate) loss.
    pub policy_loss: f64,
    /// Value loss.
    pub value_loss: f64,
    /// Policy entropy.
    pub entropy: f64,
    /// Approximate KL between the rollout policy and the updated one (TRPO: the accepted step's
    /// mean KL, 0 when rejected).
    pub approx_kl: f64,
    /// Fraction of clipped ratios (PPO; 0 for A2C; TRPO: failed line-search trials / most trials).
    pub clip_fraction: f64,
    /// Explained variance of the value targets by the rollout's values.
    pub explained_variance: f64,
    /// Mean σ of the policy after the update.
    pub action_std: f64,
}

impl UpdateStats {
    /// The seven values in the order of [`crate::agent::run_dir::metrics::LEGACY_COLUMNS`], which
    /// [`crate::agent::run_dir::metrics::from_legacy`] names per learner.
    pub fn columns(&self) -> [f64; 7] {
        [
            self.policy_loss,
            self.value_loss,
            self.entropy,
            self.approx_kl,
            self.clip_fraction,
            self.explained_variance,
            self.action_std,
        ]
    }
}

/// One minibatch's inputs: the rollout's stored quantities and the current networks' outputs.
pub struct LossInput<'a> {
    /// log π_θ(a|s) under the current parameters [B].
    pub new_log_prob: &'a Tensor,
    /// Entropy under the current parameters [B].
    pub entropy: &'a Tensor,
    /// V_θ(s) under the current parameters [B].
    pub new_value: &'a Tensor,
    /// log π(a|s) when the action was taken [B].
    pub old_log_prob: &'a Tensor,
    /// V(s) when the action was taken [B].
    pub old_value: &'a Tensor,
    /// GAE advantages [B].
    pub advantages: &'a Tensor,
    /// Value targets (advantages + old values) [B].
    pub returns: &'a Tensor,
}

/// The loss to minimise and its parts (for the logs).
pub struct Loss {
    /// Total: policy − ent_coef·entropy + vf_coef·value.
    pub total: Tensor,
    /// Policy (surrogate) loss.
    pub policy: f64,
    /// Value loss.
    pub value: f64,
    /// Mean entropy.
    pub entropy: f64,
    /// Approximate KL(old‖new), the (r − 1) − log r estimator.
    pub approx_kl: f64,
    /// Fraction of samples whose ratio left [1 − ε, 1 + ε].
    pub clip_fraction: f64,
}

/// PPO's coefficients.
#[derive(Clone, Copy, Debug)]
pub struct PpoCoefs {
    /// ε.
    pub clip: f64,
    /// Clip the value loss too.
    pub clip_vloss: bool,
    /// Entropy coefficient.
    pub ent: f64,
    /// Value coefficient.
    pub vf: f64,
    /// Normalise the advantages over the minibatch.
    pub norm_adv: bool,
}

fn normalise(adv: &Tensor, on: bool) -> Tensor {
    if on && adv.size()[0] > 1 {
        (adv - adv.mean(Kind::Float)) / (adv.std(true) + 1e-8)
    } else {
        adv.shallow_clone()
    }
}

fn scalar(t: &Tensor) -> f64 {
    t.double_value(&[])
}

/// PPO's clipped surrogate (Schulman et al. 2017, eq. 7) with CleanRL's value clipping:
/// L = mean(max(−A·r, −A·clip(r, 1−ε, 1+ε))) + c_v·½·mean(max((V−R)², (V_old + clip(V−V_old, ±ε) − R)²))
///     − c_e·mean(H).
pub fn ppo_loss(x: &LossInput<'_>, c: PpoCoefs) -> Loss {
    let log_ratio = x.new_log_prob - x.old_log_prob;
    let ratio = log_ratio.exp();
    let (approx_kl, clip_fraction) = tch::no_grad(|| {
        let kl = ((&ratio - 1.0) - &log_ratio).mean(Kind::Float);
        let cf = (&ratio - 1.0).abs().gt(c.clip).to_kind(Kind::Float).mean(Kind::Float);
        (scalar(&kl), scalar(&cf))
    });
    let adv = normalise(x.advantages, c.norm_adv);
    let pg1 = -&adv * &ratio;
    let pg2 = -&adv * ratio.clamp(1.0 - c.clip, 1.0 + c.clip);
    let policy = pg1.max_other(&pg2).mean(Kind::Float);
    let unclipped = (x.new_value - x.returns).pow_tensor_scalar(2);
    let value = if c.clip_vloss {
        let clipped_v = x.old_value + (x.new_value - x.old_value).clamp(-c.clip, c.clip);
        let clipped = (clipped_v - x.returns).pow_tensor_scalar(2);
        unclipped.max_other(&clipped).mean(Kind::Float) * 0.5
    } else {
        unclipped.mean(Kind::Float) * 0.5
    };
    let entropy = x.entropy.mean(Kind::Float);
    let total = &policy - &entropy * c.ent + &value * c.vf;
    Loss { policy: scalar(&policy), value: scalar(&value), entropy: scalar(&entropy), approx_kl, clip_fraction, total }
}

/// A2C (Mnih et al. 2016) as Stable-Baselines3 writes it:
/// L = −mean(A·log π) + c_v·mean((R − V)²) − c_e·mean(H).
pub fn a2c_loss(x: &LossInput<'_>, ent: f64, vf: f64, norm_adv: bool) -> Loss {
    let adv = normalise(x.advantages, norm_adv);
    let policy = -(&adv * x.new_log_prob).mean(Kind::Float);
    let value = (x.returns - x.new_value).pow_tensor_scalar(2).mean(Kind::Float);
    let entropy = x.entropy.mean(Kind::Float);
    let total = &policy - &entropy * ent + &value * vf;
    let (approx_kl, _) = tch::no_grad(|| {
        let lr = x.new_log_prob - x.old_log_prob;
        (scalar(&((lr.exp() - 1.0) - &lr).mean(Kind::Float)), ())
    });
    Loss {
        policy: scalar(&policy),
        value: scalar(&value),
        entropy: scalar(&entropy),
        approx_kl,
        clip_fraction: 0.0,
        total,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t(v: &[f32]) -> Tensor {
        Tensor::from_slice(v)
    }

    /// Two samples, ε = 0.2, no advantage normalisation, values clipped.
    /// Sample 0: log r = ln 1.5 (r = 1.5), A = 2 → min(1.5·2, 1.2·2) = 2.4 → loss −2.4, clipped.
    /// Sample 1: log r = ln 0.9 (r = 0.9), A = −1 → min(−0.9, −0.9) = −0.9 → loss 0.9, not clipped.
    /// Policy loss: (−2.4 + 0.9)/2 = −0.75. Clip fraction 0.5.
    /// Values: V_new = (1.0, 0.0), V_old = (0.5, 0.1), R = (2.0, −1.0):
    ///   sample 0: unclipped (1−2)² = 1; clipped V = 0.5 + 0.2 = 0.7 → (0.7−2)² = 1.69 → 1.69
    ///   sample 1: unclipped (0+1)² = 1; clipped V = 0.1 − 0.1 = 0.0 → 1 → 1
    ///   value loss ½·(1.69 + 1)/2 = 0.6725.
    /// Entropy (1.0, 2.0) → 1.5. Total with c_v 0.5, c_e 0.01: −0.75 − 0.015 + 0.33625 = −0.42875.
    /// approx KL: mean((r − 1) − log r) = ((0.5 − ln 1.5) + (−0.1 − ln 0.9))/2.
    #[test]
    fn ppo_loss_matches_hand_computed_values() {
        let old = t(&[0.0, 0.0]);
        let new = t(&[1.5f32.ln(), 0.9f32.ln()]);
        let x = LossInput {
            new_log_prob: &new,
            entropy: &t(&[1.0, 2.0]),
            new_value: &t(&[1.0, 0.0]),
            old_log_prob: &old,
            old_value: &t(&[0.5, 0.1]),
            advantages: &t(&[2.0, -1.0]),
            returns: &t(&[2.0, -1.0]),
        };
        let l = ppo_loss(&x, PpoCoefs { clip: 0.2, clip_vloss: true, ent: 0.01, vf: 0.5, norm_adv: false });
        assert!((l.policy + 0.75).abs() < 1e-6, "policy {}", l.policy);
        assert!((l.value - 0.6725).abs() < 1e-6, "value {}", l.value);
        assert!((l.entropy - 1.5).abs() < 1e-6);
        assert!((l.total.double_value(&[]) + 0.42875).abs() < 1e-6, "total {}", l.total.double_value(&[]));
        assert!((l.clip_fraction - 0.5).abs() < 1e-9);
        let kl = ((0.5 - 1.5f64.ln()) + (-0.1 - 0.9f64.ln())) / 2.0;
        assert!((l.approx_kl - kl).abs() < 1e-6, "kl {} vs {kl}", l.approx_kl);

        // Without value clipping: ½·(1 + 1)/2 = 0.5.
        let l = ppo_loss(&x, PpoCoefs { clip: 0.2, clip_vloss: false, ent: 0.0, vf: 1.0, norm_adv: false });
        assert!((l.value - 0.5).abs() < 1e-6);
        // Normalised advantages (2, −1) → (±1/√2·…): mean 0.5, std (unbiased) 2.1213 → (0.7071, −0.7071).
        // Sample 0: min(1.5·0.7071, 1.2·0.7071) = 0.8485; sample 1: min(−0.6364, −0.6364).
        let l = ppo_loss(&x, PpoCoefs { clip: 0.2, clip_vloss: false, ent: 0.0, vf: 0.0, norm_adv: true });
        let a = 1.5f64 / (4.5f64).sqrt();
        let want = -(1.2 * a - 0.9 * a) / 2.0;
        assert!((l.policy - want).abs() < 1e-5, "{} vs {want}", l.policy);
    }

    #[test]
    fn ppo_gradient_is_zero_where_the_ratio_is_clipped_in_the_advantages_favour() {
        let new = t(&[1.5f32.ln(), 0.9f32.ln()]).set_requires_grad(true);
        let zero = t(&[0.0, 0.0]);
        let x = LossInput {
            new_log_prob: &new,
            entropy: &zero,
            new_value: &zero,
            old_log_prob: &zero,
            old_value: &zero,
            advantages: &t(&[2.0, -1.0]),
            returns: &zero,
        };
        let l = ppo_loss(&x, PpoCoefs { clip: 0.2, clip_vloss: false, ent: 0.0, vf: 0.0, norm_adv: false });
        l.total.backward();
        let g = Vec::<f32>::try_from(&new.grad()).unwrap();
        // d/d logp of −A·r/2 = −A·r/2: sample 0 clipped → 0; sample 1 → −(−1)(0.9)/2 = 0.45.
        assert!(g[0].abs() < 1e-7 && (g[1] - 0.45).abs() < 1e-6, "{g:?}");
    }

    #[test]
    fn a2c_loss_matches_hand_computed_values() {
        let x = LossInput {
            new_log_prob: &t(&[-1.0, -2.0]),
            entropy: &t(&[1.0, 3.0]),
            new_value: &t(&[1.0, 0.0]),
            old_log_prob: &t(&[-1.0, -2.0]),
            old_value: &t(&[1.0, 0.0]),
            advantages: &t(&[2.0, -1.0]),
            returns: &t(&[3.0, -1.0]),
        };
        // policy −((2)(−1) + (−1)(−2))/2 = 0; value ((3−1)² + (−1−0)²)/2 = 2.5; entropy 2.
        let l = a2c_loss(&x, 0.1, 0.5, false);
        assert!(l.policy.abs() < 1e-7 && (l.value - 2.5).abs() < 1e-6 && (l.entropy - 2.0).abs() < 1e-6);
        assert!((l.total.double_value(&[]) - (0.0 - 0.2 + 1.25)).abs() < 1e-6);
    }
}
