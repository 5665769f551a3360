//! ACKTR, actor-critic using Kronecker-factored trust region (Wu et al. 2017), after
//! Stable-Baselines' ACKTR (stable_baselines/acktr/acktr.py), the implementation paper 002 trained
//! with. One [`Acktr::update`] per rollout:
//! 1. the rollout's n-step returns R (the trainer's GAE with λ = 1, bootstrapped at the rollout's
//!    end and through truncations) and advantages A = R − V, not normalised;
//! 2. the training loss of A2C: −mean(A log π(a|s)) − ent_coef·mean(H) + vf_coef·mean((R − V)²);
//! 3. the Fisher loss the curvature is taken from: −mean(log π(a|s)) over the rollout's actions
//!    (sampled from the policy, so its gradients are Fisher samples) plus
//!    −vf_fisher_coef·mean((V − sg(V + n))²), n ~ N(0, 1), the value head read as a unit-variance
//!    Gaussian (sg: no gradient);
//! 4. K-FAC ([`super::kfac`]): the Fisher loss's gradients at every linear layer's
//!    pre-activations update the Kronecker factors, and the training loss's gradients take one
//!    natural-gradient step scaled into the trust region `kfac_clip`.
//!
//! The learning rate follows the trainer's schedule (constant, or linear to 0 with `anneal_lr`:
//! SB2's `lr_schedule` "constant" / "linear"). The K-FAC statistics and momentum are not
//! checkpointed (nor are SB2's: its `save` stores the trainable parameters only), so a resumed
//! run starts K-FAC's cold start again.

use tch::{Kind, Tensor};

use super::config::AcktrConfig;
use super::gae::explained_variance;
use super::kfac::{gradients, Kfac, KfacParams};
use super::loss::UpdateStats;
use super::loss::{a2c_loss, LossInput};
use super::net::{gaussian_entropy, gaussian_log_prob, tensor2, ActorCritic};
use super::rollout::Rollout;
use crate::{Error, Result};

/// ACKTR's optimiser state: K-FAC over the actor-critic's linear layers and log σ.
pub struct Acktr {
    kfac: Kfac,
    ent_coef: f64,
    vf_coef: f64,
    vf_fisher_coef: f64,
}

/// K-FAC's settings from ACKTR's config.
pub fn kfac_params(cfg: &AcktrConfig) -> KfacParams {
    KfacParams {
        kl_clip: cfg.kfac_clip,
        damping: cfg.kfac_damping,
        momentum: cfg.kfac_momentum,
        stats_decay: cfg.kfac_stats_decay,
        update_every: cfg.kfac_update,
        cold_iter: cfg.kfac_cold_iter,
        max_grad_norm: cfg.loss.max_grad_norm,
    }
}

impl Acktr {
    /// ACKTR over the variables of `net` (its linear layers factored, log σ not).
    pub fn new(cfg: &AcktrConfig, net: &ActorCritic) -> Acktr {
        let layers: Vec<(Tensor, Tensor)> = net
            .linear_layers()
            .iter()
            .map(|l| {
                let bias = l.bs.as_ref().expect("the actor-critic's layers have biases");
                (l.ws.shallow_clone(), bias.shallow_clone())
            })
            .collect();
        Acktr {
            kfac: Kfac::new(kfac_params(cfg), &layers, &[net.log_std().shallow_clone()]),
            ent_coef: cfg.loss.ent_coef,
            vf_coef: cfg.loss.vf_coef,
            vf_fisher_coef: cfg.vf_fisher_coef,
        }
    }

    /// One update of `net` from `rollout` (after [`Rollout::bootstrap`]) at learning rate `lr`.
    /// The stats' `approx_kl` is the KL estimate mean((r − 1) − log r) between the rollout's
    /// policy and the updated one on the rollout; `clip_fraction` is the trust-region scale of
    /// the step (1: the natural step fitted the region; NaN: a cold-start step).
    ///
    /// # Errors
    /// A non-finite loss or step.
    pub fn update(&mut self, net: &ActorCritic, rollout: &Rollout, lr: f64) -> Result<UpdateStats> {
        let len = rollout.len();
        let obs = rollout.obs_tensor();
        let actions = tensor2(rollout.actions(), len, rollout.act_dim());
        let old_log_prob = Tensor::from_slice(rollout.log_probs());
        let (mean, log_std, value, traces) = net.forward_traced(&obs);
        let log_prob = gaussian_log_prob(&actions, &mean, &log_std);
        let entropy = gaussian_entropy(&log_std);
        let old_value = Tensor::from_slice(rollout.values());
        let advantages = Tensor::from_slice(rollout.advantages());
        let returns = Tensor::from_slice(rollout.returns());
        let input = LossInput {
            new_log_prob: &log_prob,
            entropy: &entropy,
            new_value: &value,
            old_log_prob: &old_log_prob,
            old_value: &old_value,
            advantages: &advantages,
            returns: &returns,
        };
        let loss = a2c_loss(&input, self.ent_coef, self.vf_coef, false);
        if !loss.total.double_value(&[]).is_finite() {
            return Err(Error::Internal(format!(
                "non-finite ACKTR loss at step {} (policy {}, value {})",
                rollout.end_step(),
                loss.policy,
                loss.value
            )));
        }
        let noisy_value = (&value + value.randn_like()).detach();
        let value_fisher = (&value - noisy_value).pow_tensor_scalar(2).mean(Kind::Float) * -self.vf_fisher_coef;
        let fisher_loss = -log_prob.mean(Kind::Float) + value_fisher;
        let outputs: Vec<Tensor> = traces.iter().map(|t| t.output.shallow_clone()).collect();
        let output_grads = gradients(&fisher_loss, &outputs, true)?;
        let grads = gradients(&loss.total, &self.kfac.parameters(), false)?;
        let batch: Vec<(Tensor, Tensor)> =
            traces.iter().zip(output_grads).map(|(t, dy)| (t.input.shallow_clone(), dy)).collect();
        self.kfac.update_stats(&batch);
        let step = self.kfac.step(&grads, lr)?;
        let (approx_kl, action_std) = tch::no_grad(|| {
            let (mean, log_std, _) = net.forward(&obs);
            let ratio = gaussian_log_prob(&actions, &mean, &log_std) - &old_log_prob;
            let kl = ((ratio.exp() - 1.0) - &ratio).mean(Kind::Float).double_value(&[]);
            (kl, log_std.exp().mean(Kind::Float).double_value(&[]))
        });
        Ok(UpdateStats {
            policy_loss: loss.policy,
            value_loss: loss.value,
            entropy: loss.entropy,
            approx_kl,
            clip_fraction: step.scale,
            explained_variance: explained_variance(rollout.values(), rollout.returns()),
            action_std,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agent::config::{Algo, TrainConfig};
    use crate::agent::net::NetSpec;

    #[test]
    fn traced_forward_equals_forward_and_traces_every_linear_layer() {
        tch::manual_seed(3);
        let mut cfg = TrainConfig { actor_hidden: vec![5, 4], ..TrainConfig::for_algo(Algo::Acktr) };
        cfg.learner.actor_critic_mut().unwrap().critic_hidden = vec![6];
        let net = ActorCritic::new(NetSpec::new(&cfg, 3, 2));
        let obs = Tensor::randn([7, 3], (Kind::Float, tch::Device::Cpu));
        let (m, s, v) = net.forward(&obs);
        let (mt, st, vt, traces) = net.forward_traced(&obs);
        assert!(m.equal(&mt) && s.equal(&st) && v.equal(&vt));
        let layers = net.linear_layers();
        assert_eq!(traces.len(), layers.len());
        assert_eq!(layers.len(), 2 + 1 + 1 + 1);
        for (t, l) in traces.iter().zip(&layers) {
            assert_eq!(t.input.size()[1], l.ws.size()[1]);
            assert_eq!(t.output.size()[1], l.ws.size()[0]);
        }
    }
}
