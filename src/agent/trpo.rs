//! Trust region policy optimisation (Schulman et al. 2015) on one rollout, with the update rule
//! of SB3-contrib's `TRPO.train` (sb3_contrib/trpo/trpo.py; its conjugate gradient is
//! `conjugate_gradient_solver` in sb3_contrib/common/utils.py):
//!
//! 1. The surrogate L(θ) = mean(r_θ · Â) over the whole rollout, r_θ = π_θ(a|s) / π_old(a|s),
//!    Â the GAE advantages normalised over the rollout (`norm_adv`), and its gradient g at θ_old
//!    over the policy's parameters (actor trunk, mean head, log σ) flattened into one vector.
//! 2. Fisher-vector products F v: the Hessian of the mean KL(π_old ‖ π_θ) at θ_old times v, by
//!    double backward (the gradient of ∇KL · v), plus `cg_damping` · v.
//! 3. The search direction x ≈ F⁻¹ g by conjugate gradient: at most `cg_max_steps` iterations,
//!    stopping once the squared residual norm is below 1e-10.
//! 4. The largest step β = √(2δ / xᵀFx) (F damped as in 2), δ = `target_kl`: where the
//!    quadratic model of the KL reaches the bound.
//! 5. Backtracking: θ = θ_old + sᵏ β x for k = 0, 1, … below `line_search_max_iter`, s =
//!    `line_search_shrinking_factor`; the first θ whose mean KL(π_old ‖ π_θ) is below δ and whose
//!    surrogate exceeds L(θ_old) is kept. When none is, θ_old is restored, bit for bit.
//! 6. The value function, fitted separately: `update_epochs` epochs (SB3-contrib's
//!    `n_critic_updates`) over shuffled minibatches of `batch_size / num_minibatches` samples
//!    (the last one shorter when they do not divide), mean squared error to the GAE returns, its
//!    own Adam (ε = 1e-5 as SB3's policies, lr `learning_rate`) over the critic's parameters only.
//!
//! Two deliberate differences from SB3-contrib: the KL is KL(π_old ‖ π_θ) as in the paper
//! (eq. 12) and Stable Baselines 2's TRPO, where SB3-contrib takes KL(π_θ ‖ π_old) — the two have
//! the same Hessian at θ_old, so only the line search's KL values differ, at third order; and
//! conjugate gradient starts from x = 0 rather than from 1e-4 · noise, a direction whose xᵀFx is
//! not positive and finite (a zero gradient) being rejected before the line search — the
//! division by zero SB3-contrib's noise guards against. The networks must have separate actor
//! and critic trunks (`shared_trunk = false`), so that fitting the critic cannot move the policy.

use tch::{Kind, Tensor};

use super::config::{AlgoConfig, TrainConfig};
use super::net::{gaussian_entropy, gaussian_log_prob, torch_err, ActorCritic};
use crate::{Error, Result};

/// Conjugate gradient stops once the squared norm of its residual is below this (SB3-contrib's
/// `residual_tol`).
pub const CG_RESIDUAL_TOL: f64 = 1e-10;

/// One rollout as TRPO reads it, B samples.
pub struct TrpoBatch<'a> {
    /// Normalised observations [B, O].
    pub obs: &'a Tensor,
    /// Sampled actions [B, A].
    pub actions: &'a Tensor,
    /// log π_old(a|s) at sampling time [B].
    pub old_log_prob: &'a Tensor,
    /// GAE advantages [B] (normalised here when `norm_adv`).
    pub advantages: &'a Tensor,
    /// Value targets [B].
    pub returns: &'a Tensor,
}

/// The policy step's settings (from the trainer config).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrustRegion {
    /// δ: the bound on the mean KL(π_old ‖ π_θ) of a step (`target_kl`).
    pub max_kl: f64,
    /// Most conjugate-gradient iterations (`cg_max_steps`).
    pub cg_max_steps: usize,
    /// Added to the Fisher-vector products: (F + damping·I) v (`cg_damping`).
    pub cg_damping: f64,
    /// Step shrink factor per line-search trial (`line_search_shrinking_factor`).
    pub shrink: f64,
    /// Line-search trials (`line_search_max_iter`).
    pub max_trials: usize,
    /// Normalise the advantages over the rollout (`norm_adv`).
    pub norm_adv: bool,
}

/// What the policy step did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PolicyStep {
    /// L(θ_old).
    pub surrogate_before: f64,
    /// L of the parameters kept (L(θ_old) when the step was rejected).
    pub surrogate_after: f64,
    /// Mean KL(π_old ‖ π_θ) of the step kept (0 when rejected).
    pub kl: f64,
    /// Line-search trials that failed before the one accepted (all of them when rejected).
    pub failed_trials: usize,
    /// A step was accepted.
    pub accepted: bool,
    /// Conjugate-gradient iterations done.
    pub cg_iterations: usize,
}

/// What one TRPO update reports.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrpoStats {
    /// The policy step.
    pub policy: PolicyStep,
    /// Mean squared error of the value function over the critic's minibatches.
    pub value_loss: f64,
    /// Entropy of the policy after the update.
    pub entropy: f64,
    /// Mean σ of the policy after the update.
    pub action_std: f64,
}

/// TRPO's state between updates: the trust region and the critic's optimiser.
pub struct Trpo {
    region: TrustRegion,
    policy_params: Vec<Tensor>,
    critic_opt: tch::COptimizer,
    learning_rate: f64,
    critic_epochs: usize,
    critic_minibatch: usize,
}

/// The policy's variables of `net` (`actor{j}.*`, `mean.*`, `log_std`), in name order.
pub fn policy_parameters(net: &ActorCritic) -> Vec<Tensor> {
    parameters(net, true)
}

/// The value function's variables of `net` (`critic{j}.*`, `value.*`), in name order.
pub fn critic_parameters(net: &ActorCritic) -> Vec<Tensor> {
    parameters(net, false)
}

fn parameters(net: &ActorCritic, policy: bool) -> Vec<Tensor> {
    let is_policy = |name: &str| name.starts_with("actor") || name.starts_with("mean.") || name == "log_std";
    let mut named: Vec<(String, Tensor)> =
        net.vs.variables().into_iter().filter(|(name, _)| is_policy(name) == policy).collect();
    named.sort_by(|a, b| a.0.cmp(&b.0));
    named.into_iter().map(|(_, t)| t).collect()
}

/// The tensors concatenated into one vector.
fn flat(tensors: &[Tensor]) -> Tensor {
    Tensor::cat(&tensors.iter().map(|t| t.reshape([-1])).collect::<Vec<_>>(), 0)
}

/// KL(N(μ₀, σ₀²) ‖ N(μ₁, σ₁²)) of diagonal Gaussians, summed over the action dimensions: [B].
/// Written as ½(e^{2d} − 1) − d + (μ₀ − μ₁)² / 2σ₁², d = log σ₀ − log σ₁, which keeps its
/// precision in f32 for the small divergences of a trust region.
pub fn gaussian_kl(mean0: &Tensor, log_std0: &Tensor, mean1: &Tensor, log_std1: &Tensor) -> Tensor {
    let d = log_std0 - log_std1;
    let spread = (&d * 2.0).expm1() * 0.5 - &d;
    let shift = (mean0 - mean1).pow_tensor_scalar(2) / ((log_std1 * 2.0).exp() * 2.0);
    (spread + shift).sum_dim_intlist(-1, false, Kind::Float)
}

/// Solves A x = b for a symmetric positive-definite A, given as its product `a_times`, by
/// conjugate gradient from x = 0 (Hestenes and Stiefel 1952; Nocedal and Wright, algorithm 5.2):
/// at most `max_iters` iterations, stopping once ‖b − A x‖² < `residual_tol` or when a direction
/// has no positive curvature. Returns x and the iterations done.
///
/// # Errors
/// Those of `a_times`.
pub fn conjugate_gradient(
    mut a_times: impl FnMut(&Tensor) -> Result<Tensor>,
    b: &Tensor,
    max_iters: usize,
    residual_tol: f64,
) -> Result<(Tensor, usize)> {
    let mut x = b.zeros_like();
    let mut residual = b.copy();
    let mut direction = b.copy();
    let mut rr = residual.dot(&residual).double_value(&[]);
    let mut iters = 0;
    while iters < max_iters && rr >= residual_tol {
        let a_direction = a_times(&direction)?;
        let curvature = direction.dot(&a_direction).double_value(&[]);
        if !(curvature > 0.0 && curvature.is_finite()) {
            break;
        }
        let alpha = rr / curvature;
        x = &x + &direction * alpha;
        residual = &residual - a_direction * alpha;
        let rr_next = residual.dot(&residual).double_value(&[]);
        direction = &residual + direction * (rr_next / rr);
        rr = rr_next;
        iters += 1;
    }
    Ok((x, iters))
}

/// Products with the damped Fisher matrix F + λI of a Gaussian policy at its current
/// parameters: F is the Hessian of the mean KL(π_old ‖ π_θ) at θ = θ_old, applied by
/// differentiating ∇KL · v once more (Pearlmutter 1994).
pub struct FisherProduct<'a> {
    params: &'a [Tensor],
    kl_grad: Tensor,
    damping: f64,
}

impl<'a> FisherProduct<'a> {
    /// From the policy's outputs `mean` and `log_std` [B, A] on a batch (with their graph back
    /// to `params`), damping λ.
    ///
    /// # Errors
    /// libtorch errors (a parameter that does not require gradients).
    pub fn new(mean: &Tensor, log_std: &Tensor, params: &'a [Tensor], damping: f64) -> Result<FisherProduct<'a>> {
        // Copies: `log_std` is a view of the log σ variable, which the line search moves in place.
        let kl = gaussian_kl(&mean.detach().copy(), &log_std.detach().copy(), mean, log_std).mean(Kind::Float);
        let grads = Tensor::f_run_backward(&[&kl], params, true, true).map_err(torch_err)?;
        Ok(FisherProduct { params, kl_grad: flat(&grads), damping })
    }

    /// (F + λI) v for a flat vector v over the parameters.
    ///
    /// # Errors
    /// libtorch errors.
    pub fn apply(&self, v: &Tensor) -> Result<Tensor> {
        let grad_dot_v = (&self.kl_grad * v.detach()).sum(Kind::Float);
        let hv = Tensor::f_run_backward(&[&grad_dot_v], self.params, true, false).map_err(torch_err)?;
        Ok(flat(&hv) + v * self.damping)
    }
}

/// The surrogate and the KL to the old policy on a batch.
struct Objective<'a> {
    batch: &'a TrpoBatch<'a>,
    advantages: Tensor,
    old_mean: Tensor,
    old_log_std: Tensor,
}

impl Objective<'_> {
    /// mean(exp(log π_θ − log π_old) · Â).
    fn surrogate(&self, mean: &Tensor, log_std: &Tensor) -> Tensor {
        let log_ratio = gaussian_log_prob(self.batch.actions, mean, log_std) - self.batch.old_log_prob;
        (log_ratio.exp() * &self.advantages).mean(Kind::Float)
    }

    /// (L(θ), mean KL(π_old ‖ π_θ)) of the current parameters of `net`.
    fn evaluate(&self, net: &ActorCritic) -> (f64, f64) {
        tch::no_grad(|| {
            let (mean, log_std, _) = net.forward(self.batch.obs);
            let kl = gaussian_kl(&self.old_mean, &self.old_log_std, &mean, &log_std).mean(Kind::Float);
            (self.surrogate(&mean, &log_std).double_value(&[]), kl.double_value(&[]))
        })
    }
}

/// Sets `params` to `originals` + `step` (a flat vector over them).
fn set_parameters(params: &[Tensor], originals: &[Tensor], step: Option<&Tensor>) {
    tch::no_grad(|| {
        let mut offset = 0;
        for (p, original) in params.iter().zip(originals) {
            let n = original.numel() as i64;
            let value = match step {
                Some(s) => original + s.narrow(0, offset, n).view_as(original),
                None => original.shallow_clone(),
            };
            p.shallow_clone().copy_(&value);
            offset += n;
        }
    });
}

/// Backtracking from `full_step`: the first trial θ_old + sᵏ · step (k below `max_trials`) whose
/// KL is below δ and whose surrogate beats `surrogate_before` is kept, returning (k, L, KL);
/// otherwise the parameters are restored and None returned.
fn line_search(
    net: &ActorCritic,
    params: &[Tensor],
    objective: &Objective<'_>,
    full_step: &Tensor,
    region: &TrustRegion,
    surrogate_before: f64,
) -> Option<(usize, f64, f64)> {
    let originals: Vec<Tensor> = params.iter().map(|p| p.detach().copy()).collect();
    let mut coef = 1.0;
    for k in 0..region.max_trials {
        set_parameters(params, &originals, Some(&(full_step * coef)));
        let (surrogate, kl) = objective.evaluate(net);
        if kl < region.max_kl && surrogate > surrogate_before {
            return Some((k, surrogate, kl));
        }
        coef *= region.shrink;
    }
    set_parameters(params, &originals, None);
    None
}

/// TRPO's policy step (steps 1–5 of the module doc) on `batch`, changing `params` (the
/// policy's, see [`policy_parameters`]) in place when a step is accepted.
///
/// # Errors
/// libtorch errors; a non-finite surrogate.
pub fn policy_step(
    net: &ActorCritic,
    params: &[Tensor],
    batch: &TrpoBatch<'_>,
    region: &TrustRegion,
) -> Result<PolicyStep> {
    let adv = batch.advantages;
    let advantages = if region.norm_adv && adv.size()[0] > 1 {
        (adv - adv.mean(Kind::Float)) / (adv.std(true) + 1e-8)
    } else {
        adv.shallow_clone()
    };
    let (mean, log_std, _) = net.forward(batch.obs);
    // Copies, not views: `log_std` is a view of the log σ variable the line search moves.
    let (old_mean, old_log_std) = (mean.detach().copy(), log_std.detach().copy());
    let objective = Objective { batch, advantages, old_mean, old_log_std };
    let surrogate = objective.surrogate(&mean, &log_std);
    let surrogate_before = surrogate.double_value(&[]);
    if !surrogate_before.is_finite() {
        return Err(Error::Internal(format!("non-finite TRPO surrogate {surrogate_before}")));
    }
    let g = flat(&Tensor::f_run_backward(&[&surrogate], params, true, false).map_err(torch_err)?);
    let fisher = FisherProduct::new(&mean, &log_std, params, region.cg_damping)?;
    let (x, cg_iterations) = conjugate_gradient(|v| fisher.apply(v), &g, region.cg_max_steps, CG_RESIDUAL_TOL)?;
    let x_f_x = x.dot(&fisher.apply(&x)?).double_value(&[]);
    let rejected = PolicyStep {
        surrogate_before,
        surrogate_after: surrogate_before,
        kl: 0.0,
        failed_trials: region.max_trials,
        accepted: false,
        cg_iterations,
    };
    if !(x_f_x > 0.0 && x_f_x.is_finite()) {
        return Ok(rejected);
    }
    let full_step = x * (2.0 * region.max_kl / x_f_x).sqrt();
    Ok(match line_search(net, params, &objective, &full_step, region, surrogate_before) {
        Some((k, surrogate_after, kl)) => {
            PolicyStep { surrogate_after, kl, failed_trials: k, accepted: true, ..rejected }
        }
        None => rejected,
    })
}

impl Trpo {
    /// TRPO for `net` with the settings of `cfg`: the critic's Adam over the critic's
    /// parameters of `net`.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] for a config of another learner and for a net with a shared
    /// trunk; libtorch errors.
    pub fn new(cfg: &TrainConfig, net: &ActorCritic) -> Result<Trpo> {
        let invalid = |message: &str| Error::InvalidConfig { env: "trainer".into(), message: message.into() };
        let AlgoConfig::Trpo(c) = &cfg.learner else {
            return Err(invalid(&format!("TRPO was given {}'s config", cfg.algo().name())));
        };
        if net.spec().shared_trunk {
            return Err(invalid("shared_trunk must be false for TRPO (the critic is fitted apart from the policy)"));
        }
        let learning_rate = c.actor_critic.learning_rate;
        let mut critic_opt = tch::COptimizer::adam(learning_rate, 0.9, 0.999, 0.0, 1e-5, false).map_err(torch_err)?;
        for p in critic_parameters(net) {
            critic_opt.add_parameters(&p, 0).map_err(torch_err)?;
        }
        Ok(Trpo {
            region: TrustRegion {
                max_kl: c.target_kl,
                cg_max_steps: c.cg_max_steps,
                cg_damping: c.cg_damping,
                shrink: c.line_search_shrinking_factor,
                max_trials: c.line_search_max_iter,
                norm_adv: c.norm_adv,
            },
            policy_params: policy_parameters(net),
            critic_opt,
            learning_rate,
            critic_epochs: c.update_epochs,
            critic_minibatch: cfg.minibatch_size().max(1),
        })
    }

    /// The trust region used.
    pub fn region(&self) -> &TrustRegion {
        &self.region
    }

    /// Sets the critic's learning rate for the next updates.
    pub fn set_learning_rate(&mut self, lr: f64) {
        self.learning_rate = lr;
    }

    /// One update of `net` from `batch`: the policy step, then the critic's fit.
    ///
    /// # Errors
    /// libtorch errors; a non-finite surrogate or value loss.
    pub fn update(&mut self, net: &ActorCritic, batch: &TrpoBatch<'_>) -> Result<TrpoStats> {
        let policy = policy_step(net, &self.policy_params, batch, &self.region)?;
        let value_loss = self.fit_critic(net, batch)?;
        let (entropy, action_std) = tch::no_grad(|| {
            let (_, log_std, _) = net.forward(&batch.obs.narrow(0, 0, 1));
            let entropy = gaussian_entropy(&log_std).mean(Kind::Float).double_value(&[]);
            (entropy, log_std.exp().mean(Kind::Float).double_value(&[]))
        });
        Ok(TrpoStats { policy, value_loss, entropy, action_std })
    }

    /// Step 6: `critic_epochs` epochs of shuffled minibatches, MSE to the returns; the mean
    /// loss over the minibatches.
    fn fit_critic(&mut self, net: &ActorCritic, batch: &TrpoBatch<'_>) -> Result<f64> {
        self.critic_opt.set_learning_rate(self.learning_rate).map_err(torch_err)?;
        let len = batch.obs.size()[0];
        let mb = self.critic_minibatch as i64;
        let (mut sum, mut steps) = (0.0, 0usize);
        for _ in 0..self.critic_epochs {
            let perm = Tensor::randperm(len, (Kind::Int64, tch::Device::Cpu));
            for start in (0..len).step_by(mb as usize) {
                let idx = perm.narrow(0, start, mb.min(len - start));
                let value = net.value(&batch.obs.index_select(0, &idx));
                let loss = (value - batch.returns.index_select(0, &idx)).pow_tensor_scalar(2).mean(Kind::Float);
                let l = loss.double_value(&[]);
                if !l.is_finite() {
                    return Err(Error::Internal(format!("non-finite TRPO value loss {l}")));
                }
                self.critic_opt.zero_grad().map_err(torch_err)?;
                loss.backward();
                self.critic_opt.step().map_err(torch_err)?;
                sum += l;
                steps += 1;
            }
        }
        Ok(sum / steps.max(1) as f64)
    }
}

#[cfg(test)]
mod tests;
