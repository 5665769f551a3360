//! Soft actor-critic with automatic entropy tuning (Haarnoja et al. 2018), after CleanRL's
//! sac_continuous_action: a tanh-squashed Gaussian actor, twin Q critics with target copies
//! moved by soft (Polyak) updates, and a learned temperature α aiming at the entropy −|A|.
//!
//! One [`Sac::update`] on a minibatch from the replay buffer, in CleanRL's order:
//! 1. TD target y = r + γ (1 − terminated) (min Q′(s′, a′) − α log π(a′|s′)), a′ ~ π(·|s′),
//!    with the target critics and without gradients (truncated transitions bootstrap);
//! 2. critics: minimise Σ_i mean (Q_i(s, a) − y)²;
//! 3. actor: minimise mean (α log π(ã|s) − min Q(s, ã)), ã ~ π(·|s) reparameterised;
//! 4. temperature: minimise mean (−α (log π(ã|s) + target entropy)) over log α, with log π of
//!    the updated actor at the same noise;
//! 5. targets: θ′ ← τ θ + (1 − τ) θ′.
//!
//! Departures from CleanRL: the actor and α are updated at every step (CleanRL updates them
//! twice every second step, the same count on average), and α's loss reuses the actor step's
//! noise (CleanRL draws a fresh sample). The networks are in [`super::sac_net`]; the
//! off-policy training loop over the batch engine is [`super::offpolicy`].

use tch::nn::{self, OptimizerConfig};
use tch::{Device, Kind, Tensor};

use super::net::torch_err;
use super::replay::ReplaySample;
use super::sac_net::{soft_update, SquashedGaussianActor, TwinQ};
use crate::{Error, Result};

/// SAC's hyperparameters. Defaults are CleanRL's sac_continuous_action values.
#[derive(Clone, Debug, PartialEq)]
pub struct SacParams {
    /// Hidden layer sizes (ReLU) of the actor and of each critic. Default [256, 256].
    pub hidden: Vec<usize>,
    /// Discount γ per env step. Default 0.99.
    pub gamma: f64,
    /// Soft update rate τ of the target critics, per update. Default 0.005.
    pub tau: f64,
    /// Adam learning rate of the actor. Default 3e-4.
    pub policy_lr: f64,
    /// Adam learning rate of the critics and of log α. Default 1e-3.
    pub q_lr: f64,
    /// Learn α towards the target entropy −|A|. Default true.
    pub autotune: bool,
    /// α at the start (learned from there with `autotune`, fixed without). Default 1.0 (log α = 0;
    /// CleanRL's fixed α is 0.2).
    pub init_alpha: f64,
}

impl Default for SacParams {
    fn default() -> Self {
        SacParams {
            hidden: vec![256, 256],
            gamma: 0.99,
            tau: 0.005,
            policy_lr: 3e-4,
            q_lr: 1e-3,
            autotune: true,
            init_alpha: 1.0,
        }
    }
}

/// A replay minibatch as tensors.
pub struct SacBatch {
    /// s [B, O].
    pub obs: Tensor,
    /// a [B, A].
    pub actions: Tensor,
    /// r [B].
    pub rewards: Tensor,
    /// s′ [B, O].
    pub next_obs: Tensor,
    /// 1 where the episode terminated (no bootstrap), else 0 [B]; truncation is not stored
    /// here since the target bootstraps through it.
    pub terminated: Tensor,
}

impl SacBatch {
    /// The tensors of a sampled minibatch.
    pub fn from_sample(s: &ReplaySample) -> SacBatch {
        let b = s.batch as i64;
        SacBatch {
            obs: Tensor::from_slice(&s.obs).view([b, -1]),
            actions: Tensor::from_slice(&s.actions).view([b, -1]),
            rewards: Tensor::from_slice(&s.rewards),
            next_obs: Tensor::from_slice(&s.next_obs).view([b, -1]),
            terminated: Tensor::from_slice(&s.terminated),
        }
    }
}

/// What one update reports.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SacStats {
    /// Mean of the two critics' squared TD errors (before their step).
    pub q_loss: f64,
    /// Mean Q1(s, a) of the minibatch.
    pub q_mean: f64,
    /// Actor loss: mean (α log π − min Q) (before its step).
    pub actor_loss: f64,
    /// α used in this update.
    pub alpha: f64,
    /// Temperature loss (0 without `autotune`).
    pub alpha_loss: f64,
    /// Policy entropy estimate: −mean log π(ã|s).
    pub entropy: f64,
}

/// The SAC learner: actor, critics, target critics, log α, and their Adam optimisers.
pub struct Sac {
    /// The actor's variables.
    pub actor_vs: nn::VarStore,
    /// The two critics' variables.
    pub critic_vs: nn::VarStore,
    /// The target critics' variables (frozen: moved by soft updates only).
    pub target_vs: nn::VarStore,
    /// log α's variable.
    pub alpha_vs: nn::VarStore,
    actor: SquashedGaussianActor,
    critic: TwinQ,
    target: TwinQ,
    log_alpha: Tensor,
    target_entropy: f64,
    actor_opt: nn::Optimizer,
    critic_opt: nn::Optimizer,
    alpha_opt: nn::Optimizer,
    params: SacParams,
}

impl Sac {
    /// Fresh networks on the CPU for observations of `obs_dim` and actions bounded by `low` and
    /// `high`; the target critics start as copies of the critics.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] for a non-positive `init_alpha`, and for bounds as
    /// [`SquashedGaussianActor::new`]; libtorch errors building the optimisers.
    pub fn new(params: &SacParams, obs_dim: usize, low: &[f32], high: &[f32]) -> Result<Sac> {
        if !(params.init_alpha.is_finite() && params.init_alpha > 0.0) {
            return Err(Error::InvalidArgument(format!(
                "SAC's init_alpha must be positive, got {}",
                params.init_alpha
            )));
        }
        let act_dim = low.len();
        let actor_vs = nn::VarStore::new(Device::Cpu);
        let actor = SquashedGaussianActor::new(&actor_vs.root(), obs_dim, &params.hidden, low, high)?;
        let critic_vs = nn::VarStore::new(Device::Cpu);
        let critic = TwinQ::new(&critic_vs.root(), obs_dim, act_dim, &params.hidden);
        let mut target_vs = nn::VarStore::new(Device::Cpu);
        let target = TwinQ::new(&target_vs.root(), obs_dim, act_dim, &params.hidden);
        target_vs.copy(&critic_vs).map_err(torch_err)?;
        target_vs.freeze();
        let alpha_vs = nn::VarStore::new(Device::Cpu);
        let log_alpha = alpha_vs.root().var("log_alpha", &[1], nn::Init::Const(params.init_alpha.ln()));
        let actor_opt = nn::Adam::default().build(&actor_vs, params.policy_lr).map_err(torch_err)?;
        let critic_opt = nn::Adam::default().build(&critic_vs, params.q_lr).map_err(torch_err)?;
        let alpha_opt = nn::Adam::default().build(&alpha_vs, params.q_lr).map_err(torch_err)?;
        Ok(Sac {
            actor_vs,
            critic_vs,
            target_vs,
            alpha_vs,
            actor,
            critic,
            target,
            log_alpha,
            target_entropy: -(act_dim as f64),
            actor_opt,
            critic_opt,
            alpha_opt,
            params: params.clone(),
        })
    }

    /// The current temperature α.
    pub fn alpha(&self) -> f64 {
        self.log_alpha.exp().double_value(&[0])
    }

    /// The entropy α is tuned towards: −|A|.
    pub fn target_entropy(&self) -> f64 {
        self.target_entropy
    }

    /// The policy.
    pub fn actor(&self) -> &SquashedGaussianActor {
        &self.actor
    }

    /// Actions [B, A] for observations [B, O], without gradients: sampled, or the mean's when
    /// `deterministic`.
    pub fn act(&self, obs: &Tensor, deterministic: bool) -> Tensor {
        tch::no_grad(|| {
            if deterministic {
                self.actor.mean_action(obs)
            } else {
                let (b, a) = (obs.size()[0], self.actor.act_dim());
                self.actor.sample_with_noise(obs, &Tensor::randn([b, a], (Kind::Float, Device::Cpu))).0
            }
        })
    }

    /// One SAC update on `batch` (see the module docs), drawing the actor's noise from
    /// libtorch's generator.
    ///
    /// # Errors
    /// [`Error::Internal`] on a non-finite loss; the update stops before that loss's step.
    pub fn update(&mut self, batch: &SacBatch) -> Result<SacStats> {
        let shape = batch.actions.size();
        let next_noise = Tensor::randn(shape.as_slice(), (Kind::Float, Device::Cpu));
        let noise = Tensor::randn(shape.as_slice(), (Kind::Float, Device::Cpu));
        self.update_with_noise(batch, &next_noise, &noise)
    }

    /// y = r + γ (1 − terminated) (min Q′(s′, a′) − α log π(a′|s′)) [B], with a′ drawn at
    /// `next_noise`, without gradients.
    fn td_target(&self, batch: &SacBatch, next_noise: &Tensor) -> Tensor {
        tch::no_grad(|| {
            let (next_action, next_log_prob) = self.actor.sample_with_noise(&batch.next_obs, next_noise);
            let soft_value = self.target.min(&batch.next_obs, &next_action) - next_log_prob * self.alpha();
            &batch.rewards + (1.0 - &batch.terminated) * soft_value * self.params.gamma
        })
    }

    /// The critics' loss Σ_i mean (Q_i(s, a) − y)² and mean Q1(s, a).
    fn critic_loss(&self, batch: &SacBatch, target: &Tensor) -> (Tensor, Tensor) {
        let q1 = self.critic.q1.forward(&batch.obs, &batch.actions);
        let q2 = self.critic.q2.forward(&batch.obs, &batch.actions);
        let loss = q1.mse_loss(target, tch::Reduction::Mean) + q2.mse_loss(target, tch::Reduction::Mean);
        (loss, q1.mean(Kind::Float))
    }

    /// [`Sac::update`] with the noise of the next actions and of the actor's actions given.
    fn update_with_noise(&mut self, batch: &SacBatch, next_noise: &Tensor, noise: &Tensor) -> Result<SacStats> {
        let alpha = self.alpha();
        let target = self.td_target(batch, next_noise);
        let (q_loss, q_mean) = self.critic_loss(batch, &target);
        finite("critic", &q_loss)?;
        self.critic_opt.zero_grad();
        q_loss.backward();
        self.critic_opt.step();

        let (action, log_prob) = self.actor.sample_with_noise(&batch.obs, noise);
        let actor_loss = (&log_prob * alpha - self.critic.min(&batch.obs, &action)).mean(Kind::Float);
        finite("actor", &actor_loss)?;
        self.actor_opt.zero_grad();
        actor_loss.backward();
        self.actor_opt.step();

        let mut alpha_loss = 0.0;
        if self.params.autotune {
            let new_log_prob = tch::no_grad(|| self.actor.sample_with_noise(&batch.obs, noise).1);
            let loss = (-self.log_alpha.exp() * (new_log_prob + self.target_entropy)).mean(Kind::Float);
            finite("temperature", &loss)?;
            self.alpha_opt.zero_grad();
            loss.backward();
            self.alpha_opt.step();
            alpha_loss = loss.double_value(&[]);
        }

        soft_update(&self.target_vs, &self.critic_vs, self.params.tau)?;
        Ok(SacStats {
            q_loss: q_loss.double_value(&[]) / 2.0,
            q_mean: q_mean.double_value(&[]),
            actor_loss: actor_loss.double_value(&[]),
            alpha,
            alpha_loss,
            entropy: -log_prob.mean(Kind::Float).double_value(&[]),
        })
    }
}

/// An error unless the scalar `loss` is finite.
fn finite(what: &str, loss: &Tensor) -> Result<()> {
    let v = loss.double_value(&[]);
    if v.is_finite() {
        Ok(())
    } else {
        Err(Error::Internal(format!("SAC: non-finite {what} loss {v}")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn vector(t: &Tensor) -> Vec<f64> {
        Vec::<f64>::try_from(t.to_kind(Kind::Double).flatten(0, -1)).unwrap()
    }

    /// Three observation values, two actions in [−1, 1], four transitions: row 0 truncated (it
    /// bootstraps), row 1 terminated (it does not).
    fn fixed_batch() -> SacBatch {
        let b = 4;
        let obs: Vec<f32> = (0..b * 3).map(|k| ((k * 7 % 11) as f32 - 5.0) / 5.0).collect();
        let next_obs: Vec<f32> = obs.iter().map(|x| x * 0.9 + 0.1).collect();
        let actions: Vec<f32> = (0..b * 2).map(|k| ((k * 5 % 7) as f32 - 3.0) / 3.0).collect();
        SacBatch {
            obs: Tensor::from_slice(&obs).view([b as i64, 3]),
            actions: Tensor::from_slice(&actions).view([b as i64, 2]),
            rewards: Tensor::from_slice(&[1.0f32, 2.0, -0.5, 0.25]),
            next_obs: Tensor::from_slice(&next_obs).view([b as i64, 3]),
            terminated: Tensor::from_slice(&[0.0f32, 1.0, 0.0, 0.0]),
        }
    }

    fn small_sac() -> Sac {
        let params = SacParams { hidden: vec![16, 16], ..SacParams::default() };
        Sac::new(&params, 3, &[-1.0, -1.0], &[1.0, 1.0]).unwrap()
    }

    #[test]
    fn the_td_target_bootstraps_through_truncation_and_not_through_termination() {
        let sac = small_sac();
        let batch = fixed_batch();
        let next_noise = Tensor::randn([4, 2], (Kind::Float, Device::Cpu));
        let y = vector(&sac.td_target(&batch, &next_noise));
        assert_eq!(y[1], 2.0, "terminated: the reward alone");
        let (a, log_p) = sac.actor.sample_with_noise(&batch.next_obs, &next_noise);
        let soft = vector(&(sac.target.min(&batch.next_obs, &a) - log_p * sac.alpha()));
        for (k, r) in [(0, 1.0), (2, -0.5), (3, 0.25)] {
            assert!((y[k] - (r + 0.99 * soft[k])).abs() < 1e-5, "row {k}: {} vs {}", y[k], r + 0.99 * soft[k]);
        }
        assert!(soft.iter().map(|v| v.abs()).sum::<f64>() > 1e-3, "the bootstrap terms are not all zero");
    }

    #[test]
    fn one_update_decreases_the_critic_loss_on_its_batch_and_moves_the_targets_by_tau() {
        let mut sac = small_sac();
        assert_eq!((sac.alpha(), sac.target_entropy()), (1.0, -2.0));
        let batch = fixed_batch();
        let next_noise = Tensor::randn([4, 2], (Kind::Float, Device::Cpu));
        let noise = Tensor::randn([4, 2], (Kind::Float, Device::Cpu));
        let target = sac.td_target(&batch, &next_noise);
        let before = sac.critic_loss(&batch, &target).0.double_value(&[]);
        let old_target: Vec<f64> = vector(&sac.target_vs.variables()["q1.q0.weight"]);
        let stats = sac.update_with_noise(&batch, &next_noise, &noise).unwrap();
        let after = tch::no_grad(|| sac.critic_loss(&batch, &target).0.double_value(&[]));
        assert!(after < before, "critic loss {before} → {after}");
        assert!((stats.q_loss - before / 2.0).abs() < 1e-6);
        assert_eq!(stats.alpha, 1.0);
        assert!(sac.alpha() != 1.0, "the temperature moved");
        assert!([stats.actor_loss, stats.alpha_loss, stats.entropy, stats.q_mean].iter().all(|v| v.is_finite()));
        // The targets started as copies and moved τ of the way to the stepped critics.
        let critic = vector(&sac.critic_vs.variables()["q1.q0.weight"]);
        let moved = vector(&sac.target_vs.variables()["q1.q0.weight"]);
        for ((c, t0), t1) in critic.iter().zip(&old_target).zip(&moved) {
            assert!((t1 - (0.005 * c + 0.995 * t0)).abs() < 1e-6);
        }
        let action = sac.act(&batch.obs, true);
        assert_eq!(action.size(), [4, 2]);
        let sampled = vector(&sac.act(&batch.obs, false));
        assert!(sampled.iter().all(|a| a.abs() <= 1.0));
    }

    /// A one-step bandit from replay: reward −(a − 0.5)², every episode terminating at once.
    /// The critics learn the parabola and, with a small fixed α (a large one pulls the squashed
    /// mean towards the centre of the box), the actor's mean action moves to its top.
    #[test]
    fn sac_from_replay_finds_the_best_action_of_a_one_step_bandit() {
        use rand::{Rng, SeedableRng};

        let mut rng = crate::rng::EnvRng::seed_from_u64(3);
        let n = 2048;
        let actions: Vec<f32> = (0..n).map(|_| rng.gen_range(-1.0..1.0)).collect();
        let rewards: Vec<f32> = actions.iter().map(|a| -(a - 0.5) * (a - 0.5)).collect();
        let replay = super::super::replay::one_step_bandit(&actions, &rewards);
        let params = SacParams {
            hidden: vec![32, 32],
            policy_lr: 1e-3,
            autotune: false,
            init_alpha: 0.01,
            ..SacParams::default()
        };
        let mut sac = Sac::new(&params, 1, &[-1.0], &[1.0]).unwrap();
        let mut sample = ReplaySample::new(128, 1, 1);
        for _ in 0..600 {
            replay.sample(&mut sample, &mut rng).unwrap();
            sac.update(&SacBatch::from_sample(&sample)).unwrap();
        }
        let best = sac.act(&Tensor::zeros([1, 1], (Kind::Float, Device::Cpu)), true).double_value(&[0, 0]);
        assert!((best - 0.5).abs() < 0.1, "mean action {best}, alpha {}", sac.alpha());
    }
}
