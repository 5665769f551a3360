//! The actor-critic learner: the networks, their Adam optimiser, and one update from a collected
//! [`Rollout`] — PPO's epochs of shuffled minibatches, A2C's single full-batch step, ACKTR's
//! K-FAC step ([`super::acktr`]), or TRPO's trust-region step and separate critic fit
//! ([`super::trpo`]).

use tch::nn::OptimizerConfig;
use tch::{Kind, Tensor};

use super::acktr::Acktr;
use super::config::{AlgoConfig, TrainConfig};
use super::gae::explained_variance;
use super::loss::{a2c_loss, ppo_loss, LossInput, PpoCoefs, UpdateStats};
use super::net::{gaussian_entropy, gaussian_log_prob, tensor2, torch_err, ActorCritic, NetSpec};
use super::rollout::Rollout;
use super::trpo::{Trpo, TrpoBatch};
use crate::{Error, Result};

/// Running sums of the losses' parts over an update's gradient steps.
#[derive(Default)]
struct LossSums {
    policy: f64,
    value: f64,
    entropy: f64,
    approx_kl: f64,
    clip_fraction: f64,
    steps: usize,
}

/// The networks being trained and their optimiser.
pub struct Learner {
    /// The Gaussian actor-critic (its `vs` holds the weights checkpoints save).
    pub net: ActorCritic,
    opt: tch::nn::Optimizer,
    /// The update rule, with the state of its own (ACKTR's K-FAC, TRPO's critic optimiser).
    rule: Rule,
    /// The learning rate of the next update.
    lr: f64,
    cfg: TrainConfig,
}

/// How a [`Learner`] updates.
enum Rule {
    /// PPO's clipped epochs or A2C's single full-batch step, on the shared Adam.
    Gradient,
    /// ACKTR: a K-FAC natural-gradient step instead of Adam's.
    Acktr(Acktr),
    /// TRPO: a trust-region step of the policy, the critic fitted by its own Adam.
    Trpo(Trpo),
}

impl Learner {
    /// Fresh networks for observations of `obs_dim` and actions of `act_dim` (initialised from
    /// libtorch's generator) and Adam (ε = 1e-5) at the config's learning rate (TRPO updates
    /// with its own state instead, the critic's Adam: see [`Trpo::new`]).
    ///
    /// # Errors
    /// libtorch errors building the optimiser; TRPO with a shared trunk; an off-policy `algo`
    /// (agent::offpolicy trains those).
    pub fn new(cfg: &TrainConfig, obs_dim: usize, act_dim: usize) -> Result<Learner> {
        let Some(ac) = cfg.learner.actor_critic() else {
            let algo = cfg.algo().name();
            return Err(Error::InvalidArgument(format!("{algo} is off-policy: agent::offpolicy trains it")));
        };
        let lr = ac.learning_rate;
        let net = ActorCritic::new(NetSpec::new(cfg, obs_dim, act_dim));
        let opt = tch::nn::Adam::default().eps(1e-5).build(&net.vs, lr).map_err(torch_err)?;
        let rule = match &cfg.learner {
            AlgoConfig::Acktr(c) => Rule::Acktr(Acktr::new(c, &net)),
            AlgoConfig::Trpo(_) => Rule::Trpo(Trpo::new(cfg, &net)?),
            _ => Rule::Gradient,
        };
        Ok(Learner { net, opt, rule, lr, cfg: cfg.clone() })
    }

    /// Sets the optimiser's learning rate (TRPO: the critic's).
    pub fn set_learning_rate(&mut self, lr: f64) {
        self.opt.set_lr(lr);
        self.lr = lr;
        if let Rule::Trpo(trpo) = &mut self.rule {
            trpo.set_learning_rate(lr);
        }
    }

    /// One update from `rollout` (after [`Rollout::bootstrap`]): PPO runs `update_epochs`
    /// epochs over a fresh permutation, in minibatches of `minibatch_size` (a last minibatch
    /// of one sample is skipped), stopping early past `target_kl`; A2C one full-batch step;
    /// ACKTR as [`Acktr::update`]; TRPO as [`Trpo::update`].
    ///
    /// # Errors
    /// A non-finite loss.
    pub fn update(&mut self, rollout: &Rollout) -> Result<UpdateStats> {
        match &mut self.rule {
            Rule::Gradient => {}
            Rule::Acktr(acktr) => return acktr.update(&self.net, rollout, self.lr),
            Rule::Trpo(trpo) => return update_trpo(trpo, &self.net, rollout),
        }
        let cfg = &self.cfg;
        let len = rollout.len();
        let explained_variance = explained_variance(rollout.values(), rollout.returns());
        let obs_t = rollout.obs_tensor();
        let act_t = tensor2(rollout.actions(), len, rollout.act_dim());
        let (logp_t, val_t, adv_t, ret_t) = (
            Tensor::from_slice(rollout.log_probs()),
            Tensor::from_slice(rollout.values()),
            Tensor::from_slice(rollout.advantages()),
            Tensor::from_slice(rollout.returns()),
        );
        let mb = cfg.minibatch_size();
        let ppo = match &cfg.learner {
            AlgoConfig::Ppo(c) => Some(c),
            _ => None,
        };
        let loss_cfg = cfg.learner.joint_loss().expect("PPO and A2C have a joint loss");
        let epochs = ppo.map_or(1, |c| c.update_epochs);
        let mut sums = LossSums::default();
        'epochs: for _ in 0..epochs {
            let perm = if ppo.is_some() {
                Tensor::randperm(len as i64, (Kind::Int64, tch::Device::Cpu))
            } else {
                Tensor::arange(len as i64, (Kind::Int64, tch::Device::Cpu))
            };
            let mut epoch_kl = 0.0;
            let mut epoch_n = 0usize;
            for start in (0..len).step_by(mb) {
                let end = (start + mb).min(len);
                if end - start < 2 && len >= 2 {
                    continue;
                }
                let idx = perm.narrow(0, start as i64, (end - start) as i64);
                let (mean, log_std, value) = self.net.forward(&obs_t.index_select(0, &idx));
                let new_logp = gaussian_log_prob(&act_t.index_select(0, &idx), &mean, &log_std);
                let entropy = gaussian_entropy(&log_std);
                let x = LossInput {
                    new_log_prob: &new_logp,
                    entropy: &entropy,
                    new_value: &value,
                    old_log_prob: &logp_t.index_select(0, &idx),
                    old_value: &val_t.index_select(0, &idx),
                    advantages: &adv_t.index_select(0, &idx),
                    returns: &ret_t.index_select(0, &idx),
                };
                let loss = match &cfg.learner {
                    AlgoConfig::Ppo(c) => ppo_loss(
                        &x,
                        PpoCoefs {
                            clip: c.clip_coef,
                            clip_vloss: c.clip_vloss,
                            ent: c.loss.ent_coef,
                            vf: c.loss.vf_coef,
                            norm_adv: c.norm_adv,
                        },
                    ),
                    AlgoConfig::A2c(c) => a2c_loss(&x, c.loss.ent_coef, c.loss.vf_coef, c.norm_adv),
                    // ACKTR and TRPO returned above; the replay learners have no Learner.
                    _ => unreachable!("only PPO and A2C take gradient steps here"),
                };
                if !loss.total.double_value(&[]).is_finite() {
                    return Err(Error::Internal(format!(
                        "non-finite loss at step {} (policy {}, value {})",
                        rollout.end_step(),
                        loss.policy,
                        loss.value
                    )));
                }
                self.opt.zero_grad();
                loss.total.backward();
                self.opt.clip_grad_norm(loss_cfg.max_grad_norm);
                self.opt.step();
                sums.policy += loss.policy;
                sums.value += loss.value;
                sums.entropy += loss.entropy;
                sums.approx_kl += loss.approx_kl;
                sums.clip_fraction += loss.clip_fraction;
                sums.steps += 1;
                epoch_kl += loss.approx_kl;
                epoch_n += 1;
            }
            if let Some(kl) = ppo.and_then(|c| c.target_kl) {
                if epoch_n > 0 && epoch_kl / epoch_n as f64 > kl {
                    break 'epochs;
                }
            }
        }
        let c = sums.steps.max(1) as f64;
        let action_std =
            tch::no_grad(|| self.net.forward(&obs_t.narrow(0, 0, 1)).1.exp().mean(Kind::Float).double_value(&[]));
        Ok(UpdateStats {
            policy_loss: sums.policy / c,
            value_loss: sums.value / c,
            entropy: sums.entropy / c,
            approx_kl: sums.approx_kl / c,
            clip_fraction: sums.clip_fraction / c,
            explained_variance,
            action_std,
        })
    }
}

/// TRPO's update from `rollout`, its statistics in [`UpdateStats`]' fields (metrics.csv names
/// them per learner): `policy_loss` is −L of the parameters kept, `approx_kl` the accepted step's
/// mean KL (0 when rejected), `clip_fraction` the line search's failed trials /
/// `line_search_max_iter` (1: rejected).
fn update_trpo(trpo: &mut Trpo, net: &ActorCritic, rollout: &Rollout) -> Result<UpdateStats> {
    let len = rollout.len();
    let obs = rollout.obs_tensor();
    let actions = tensor2(rollout.actions(), len, rollout.act_dim());
    let (old_log_prob, advantages, returns) = (
        Tensor::from_slice(rollout.log_probs()),
        Tensor::from_slice(rollout.advantages()),
        Tensor::from_slice(rollout.returns()),
    );
    let batch = TrpoBatch {
        obs: &obs,
        actions: &actions,
        old_log_prob: &old_log_prob,
        advantages: &advantages,
        returns: &returns,
    };
    let s = trpo.update(net, &batch)?;
    Ok(UpdateStats {
        policy_loss: -s.policy.surrogate_after,
        value_loss: s.value_loss,
        entropy: s.entropy,
        approx_kl: s.policy.kl,
        clip_fraction: s.policy.failed_trials as f64 / trpo.region().max_trials as f64,
        explained_variance: explained_variance(rollout.values(), rollout.returns()),
        action_std: s.action_std,
    })
}
