//! DDPG (Lillicrap et al. 2016) and TD3 (Fujimoto et al. 2018), after CleanRL's
//! ddpg_continuous_action and td3_continuous_action: a deterministic actor μ(s) (ReLU MLP, tanh
//! output scaled and shifted to the action bounds), Q critics on (s, a), and target copies of
//! both moved by soft (Polyak) updates. TD3 is DDPG with three changes, and one [`Td3`] learner
//! does both ([`Variant`]): twin critics whose minimum forms the target (clipped double Q), noise
//! on the target action (target policy smoothing), and the delayed actor step — which CleanRL's
//! DDPG keeps too (`policy_frequency`, default 2 for both), so here it is shared.
//!
//! Exploration: a = clip(μ(s) + ε, low, high), ε ~ N(0, (σ_explore · h)²), h the half-range
//! (high − low) / 2 per dimension (CleanRL's `action_scale`).
//!
//! One [`Td3::update`] on a minibatch from the replay buffer, in CleanRL's order:
//! 1. target action a′ = μ′(s′) for DDPG; for TD3 a′ = clip(μ′(s′) + clip(σ̃ ξ, −c, c) · h, low,
//!    high) with ξ standard normal, σ̃ = `target_policy_noise`, c = `target_noise_clip`;
//! 2. TD target y = r + γ (1 − terminated) Q′(s′, a′), Q′ the target critic (DDPG) or the
//!    minimum of the two target critics (TD3), without gradients: truncated transitions
//!    bootstrap, terminated ones do not;
//! 3. critics: minimise Σ_i mean (Q_i(s, a) − y)²;
//! 4. every `policy_frequency`-th update: the actor minimises −mean Q1(s, μ(s)), then all
//!    targets move, θ′ ← τ θ + (1 − τ) θ′ (CleanRL moves them on the actor's steps only).
//!
//! Departures from CleanRL: the delay counts this learner's updates (CleanRL counts env steps;
//! the same with one env and one update per step), restarting at zero on resume; the target
//! action is clipped to each dimension's own bounds (CleanRL clips to the first dimension's).
//! The networks are in [`super::td3_net`]; the off-policy loop over the batch engine is
//! [`super::offpolicy`].

use tch::nn::{self, OptimizerConfig};
use tch::{Device, Kind, Tensor};

use super::net::torch_err;
use super::sac::SacBatch;
use super::sac_net::soft_update;
use super::td3_net::{Critics, DeterministicActor};
use crate::{Error, Result};

/// Which of the two learners.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Variant {
    /// One critic, no target smoothing.
    Ddpg,
    /// Twin critics (minimum in the target), target policy smoothing.
    Td3,
}

impl Variant {
    /// "DDPG" or "TD3", for messages.
    pub fn name(self) -> &'static str {
        match self {
            Variant::Ddpg => "DDPG",
            Variant::Td3 => "TD3",
        }
    }
}

/// DDPG's and TD3's hyperparameters. Defaults are CleanRL's td3_continuous_action values.
#[derive(Clone, Debug, PartialEq)]
pub struct Td3Params {
    /// DDPG or TD3. Default TD3.
    pub variant: Variant,
    /// Hidden layer sizes (ReLU) of the actor and of each critic. Default [256, 256].
    pub hidden: Vec<usize>,
    /// Discount γ per env step. Default 0.99.
    pub gamma: f64,
    /// Soft update rate τ of the targets, per actor step. Default 0.005.
    pub tau: f64,
    /// Adam learning rate of the actor. Default 3e-4.
    pub policy_lr: f64,
    /// Adam learning rate of the critics. Default 3e-4.
    pub q_lr: f64,
    /// Standard deviation of the exploration noise, as a fraction of the half-range. Default 0.1.
    pub exploration_noise: f64,
    /// Step the actor and move the targets every this many updates (≥ 1). Default 2.
    pub policy_frequency: usize,
    /// TD3: standard deviation of the target smoothing noise, as a fraction of the half-range.
    /// Default 0.2.
    pub target_policy_noise: f64,
    /// TD3: clip of the target smoothing noise, as a fraction of the half-range. Default 0.5.
    pub target_noise_clip: f64,
}

impl Default for Td3Params {
    fn default() -> Self {
        Td3Params {
            variant: Variant::Td3,
            hidden: vec![256, 256],
            gamma: 0.99,
            tau: 0.005,
            policy_lr: 3e-4,
            q_lr: 3e-4,
            exploration_noise: 0.1,
            policy_frequency: 2,
            target_policy_noise: 0.2,
            target_noise_clip: 0.5,
        }
    }
}

/// What one update reports.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Td3Stats {
    /// Mean squared TD error of the critics, averaged over the critics (before their step).
    pub q_loss: f64,
    /// Mean Q1(s, a) of the minibatch.
    pub q_mean: f64,
    /// −mean Q1(s, μ(s)) before the actor's step, where this update stepped the actor.
    pub actor_loss: Option<f64>,
}

/// The DDPG/TD3 learner: actor, critics, their targets, and the Adam optimisers.
pub struct Td3 {
    /// The actor's variables.
    pub actor_vs: nn::VarStore,
    /// The critics' variables.
    pub critic_vs: nn::VarStore,
    /// The target actor's variables (frozen: moved by soft updates only).
    pub target_actor_vs: nn::VarStore,
    /// The target critics' variables (frozen: moved by soft updates only).
    pub target_critic_vs: nn::VarStore,
    actor: DeterministicActor,
    critic: Critics,
    target_actor: DeterministicActor,
    target_critic: Critics,
    actor_opt: nn::Optimizer,
    critic_opt: nn::Optimizer,
    params: Td3Params,
    /// Updates done (the actor steps when this is a multiple of `policy_frequency`).
    updates: u64,
}

impl Td3 {
    /// Fresh networks on the CPU for observations of `obs_dim` and actions bounded by `low` and
    /// `high`; the targets start as copies.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] for `policy_frequency` 0 and for bounds as
    /// [`DeterministicActor::new`]; libtorch errors building the optimisers.
    pub fn new(params: &Td3Params, obs_dim: usize, low: &[f32], high: &[f32]) -> Result<Td3> {
        if params.policy_frequency == 0 {
            return Err(Error::InvalidArgument(format!("{}: policy_frequency must be ≥ 1", params.variant.name())));
        }
        let (hidden, act_dim, twin) = (&params.hidden, low.len(), params.variant == Variant::Td3);
        let actor_vs = nn::VarStore::new(Device::Cpu);
        let actor = DeterministicActor::new(&actor_vs.root(), obs_dim, hidden, low, high)?;
        let mut target_actor_vs = nn::VarStore::new(Device::Cpu);
        let target_actor = DeterministicActor::new(&target_actor_vs.root(), obs_dim, hidden, low, high)?;
        target_actor_vs.copy(&actor_vs).map_err(torch_err)?;
        target_actor_vs.freeze();
        let critic_vs = nn::VarStore::new(Device::Cpu);
        let critic = Critics::new(&critic_vs.root(), obs_dim, act_dim, hidden, twin);
        let mut target_critic_vs = nn::VarStore::new(Device::Cpu);
        let target_critic = Critics::new(&target_critic_vs.root(), obs_dim, act_dim, hidden, twin);
        target_critic_vs.copy(&critic_vs).map_err(torch_err)?;
        target_critic_vs.freeze();
        let actor_opt = nn::Adam::default().build(&actor_vs, params.policy_lr).map_err(torch_err)?;
        let critic_opt = nn::Adam::default().build(&critic_vs, params.q_lr).map_err(torch_err)?;
        Ok(Td3 {
            actor_vs,
            critic_vs,
            target_actor_vs,
            target_critic_vs,
            actor,
            critic,
            target_actor,
            target_critic,
            actor_opt,
            critic_opt,
            params: params.clone(),
            updates: 0,
        })
    }

    /// Actions [B, A] for observations [B, O], without gradients: μ(s) plus the exploration
    /// noise (drawn from libtorch's generator) clipped to the bounds, or μ(s) itself when not
    /// `explore`.
    pub fn act(&self, obs: &Tensor, explore: bool) -> Tensor {
        if !explore {
            return tch::no_grad(|| self.actor.forward(obs));
        }
        let shape = [obs.size()[0], self.actor.scale().size()[0]];
        self.explore_with_noise(obs, &Tensor::randn(shape, (Kind::Float, Device::Cpu)))
    }

    /// clip(μ(s) + σ_explore · h · `noise`, low, high), `noise` standard normals [B, A].
    fn explore_with_noise(&self, obs: &Tensor, noise: &Tensor) -> Tensor {
        tch::no_grad(|| {
            let scaled = noise * self.actor.scale() * self.params.exploration_noise;
            self.actor.clip(&(self.actor.forward(obs) + scaled))
        })
    }

    /// One update on `batch` (see the module docs), TD3's smoothing noise drawn from libtorch's
    /// generator.
    ///
    /// # Errors
    /// [`Error::Internal`] on a non-finite loss; the update stops before that loss's step.
    pub fn update(&mut self, batch: &SacBatch) -> Result<Td3Stats> {
        let noise = match self.params.variant {
            Variant::Td3 => Some(Tensor::randn(batch.actions.size().as_slice(), (Kind::Float, Device::Cpu))),
            Variant::Ddpg => None,
        };
        self.update_with_noise(batch, noise.as_ref())
    }

    /// The target action a′ [B, A] on `next_obs`: μ′(s′), plus, given `noise` (standard normals
    /// [B, A]), the clipped smoothing noise clip(σ̃ ξ, −c, c) · h, clipped to the bounds.
    fn target_action(&self, next_obs: &Tensor, noise: Option<&Tensor>) -> Tensor {
        let action = self.target_actor.forward(next_obs);
        match noise {
            None => action,
            Some(xi) => {
                let c = self.params.target_noise_clip;
                let smoothing = (xi * self.params.target_policy_noise).clamp(-c, c) * self.target_actor.scale();
                self.target_actor.clip(&(action + smoothing))
            }
        }
    }

    /// y = r + γ (1 − terminated) Q′(s′, a′) [B], without gradients.
    fn td_target(&self, batch: &SacBatch, noise: Option<&Tensor>) -> Tensor {
        tch::no_grad(|| {
            let next_action = self.target_action(&batch.next_obs, noise);
            let next_value = self.target_critic.value(&batch.next_obs, &next_action);
            &batch.rewards + (1.0 - &batch.terminated) * next_value * self.params.gamma
        })
    }

    /// The critics' loss Σ_i mean (Q_i(s, a) − y)², the number of critics, and mean Q1(s, a).
    fn critic_loss(&self, batch: &SacBatch, target: &Tensor) -> (Tensor, f64, Tensor) {
        let q1 = self.critic.q1.forward(&batch.obs, &batch.actions);
        let q1_loss = q1.mse_loss(target, tch::Reduction::Mean);
        let (loss, count) = match &self.critic.q2 {
            Some(q2) => (q1_loss + q2.forward(&batch.obs, &batch.actions).mse_loss(target, tch::Reduction::Mean), 2.0),
            None => (q1_loss, 1.0),
        };
        (loss, count, q1.mean(Kind::Float))
    }

    /// [`Td3::update`] with TD3's smoothing noise given (standard normals [B, A]; `None`: none).
    fn update_with_noise(&mut self, batch: &SacBatch, noise: Option<&Tensor>) -> Result<Td3Stats> {
        let target = self.td_target(batch, noise);
        let (q_loss, critics, q_mean) = self.critic_loss(batch, &target);
        self.finite("critic", &q_loss)?;
        self.critic_opt.zero_grad();
        q_loss.backward();
        self.critic_opt.step();
        self.updates += 1;

        let mut actor_loss = None;
        if self.updates.is_multiple_of(self.params.policy_frequency as u64) {
            let loss = -self.critic.q1.forward(&batch.obs, &self.actor.forward(&batch.obs)).mean(Kind::Float);
            self.finite("actor", &loss)?;
            self.actor_opt.zero_grad();
            loss.backward();
            self.actor_opt.step();
            actor_loss = Some(loss.double_value(&[]));
            soft_update(&self.target_actor_vs, &self.actor_vs, self.params.tau)?;
            soft_update(&self.target_critic_vs, &self.critic_vs, self.params.tau)?;
        }
        Ok(Td3Stats { q_loss: q_loss.double_value(&[]) / critics, q_mean: q_mean.double_value(&[]), actor_loss })
    }

    /// An error unless the scalar `loss` is finite.
    fn finite(&self, what: &str, loss: &Tensor) -> Result<()> {
        let v = loss.double_value(&[]);
        if v.is_finite() {
            Ok(())
        } else {
            Err(Error::Internal(format!("{}: non-finite {what} loss {v}", self.params.variant.name())))
        }
    }
}

#[cfg(test)]
mod tests {
    use rand::{Rng, SeedableRng};

    use super::super::replay::{BatchStep, ReplayBuffer, ReplaySample};
    use super::*;
    use crate::rng::EnvRng;

    fn vector(t: &Tensor) -> Vec<f64> {
        Vec::<f64>::try_from(t.to_kind(Kind::Double).flatten(0, -1)).unwrap()
    }

    /// All of `vs`'s variables, flattened, in name order.
    fn all_weights(vs: &nn::VarStore) -> Vec<f64> {
        let mut vars: Vec<_> = vs.variables().into_iter().collect();
        vars.sort_by(|a, b| a.0.cmp(&b.0));
        vars.iter().flat_map(|(_, t)| vector(t)).collect()
    }

    /// Sets the variables of `vs` named in `values` to those values and every other one to 0.
    fn hand_set(vs: &nn::VarStore, values: &[(&str, &[f32])]) {
        tch::no_grad(|| {
            for (name, mut t) in vs.variables() {
                match values.iter().find(|(n, _)| *n == name) {
                    Some((_, v)) => t.copy_(&Tensor::from_slice(v).view_as(&t)),
                    None => drop(t.fill_(0.0)),
                }
            }
        });
    }

    fn learner(variant: Variant, policy_frequency: usize, low: &[f32], high: &[f32]) -> Td3 {
        let params = Td3Params { variant, hidden: vec![16, 16], policy_frequency, ..Td3Params::default() };
        Td3::new(&params, 3, low, high).unwrap()
    }

    /// Three rows pushed once (ongoing, truncated, terminated), 64 draws of them.
    fn sample_with_both_ends() -> ReplaySample {
        let obs: Vec<f32> = (0..9).map(|k| k as f32 / 9.0 - 0.5).collect();
        let step = BatchStep {
            rows: 3,
            obs: &obs,
            actions: &[0.1, -0.2, 0.3, 0.0, -0.5, 0.5],
            rewards: &[1.0, 2.0, -0.5],
            terminated: &[false, false, true],
            truncated: &[false, true, false],
            next_obs: &[0.0; 9],
            has_final: &[false, true, true],
            final_obs: &[0.25; 9],
        };
        let mut replay = ReplayBuffer::new(8, 3, 2);
        replay.push(&step).unwrap();
        let mut sample = ReplaySample::new(64, 3, 2);
        replay.sample(&mut sample, &mut EnvRng::seed_from_u64(5)).unwrap();
        sample
    }

    /// Target critics hand-set to constants (every weight 0, output biases 3 and 2): the target
    /// is r + 0.99 · 3 for DDPG, r + 0.99 · min(3, 2) for TD3, where the row did not terminate.
    #[test]
    fn the_td_target_bootstraps_through_truncation_and_not_through_termination() {
        let sample = sample_with_both_ends();
        let kinds = |flag: &[f32]| flag.iter().filter(|&&f| f == 1.0).count();
        assert!(kinds(&sample.truncated) > 0 && kinds(&sample.terminated) > 0, "both ends drawn");
        let batch = SacBatch::from_sample(&sample);
        for (variant, bootstrap) in [(Variant::Ddpg, 3.0), (Variant::Td3, 2.0)] {
            let td3 = learner(variant, 2, &[-1.0, -1.0], &[1.0, 1.0]);
            hand_set(&td3.target_critic_vs, &[("q1.out.bias", &[3.0]), ("q2.out.bias", &[2.0])]);
            let noise = Tensor::randn([64, 2], (Kind::Float, Device::Cpu));
            let y = vector(&td3.td_target(&batch, (variant == Variant::Td3).then_some(&noise)));
            for (j, y) in y.iter().enumerate() {
                let r = f64::from(sample.rewards[j]);
                let expected = if sample.terminated[j] == 1.0 { r } else { r + 0.99 * bootstrap };
                assert!((y - expected).abs() < 1e-6, "{variant:?} row {j}: y {y}, expected {expected}");
            }
        }
    }

    /// Bounds [−1, 1] × [0, 4] (half-ranges 1 and 2), the target actor hand-set to sit near the
    /// top of dimension 0 and the bottom of dimension 1: the smoothing noise is
    /// clip(0.2 ξ, ±0.5) · h, and the target action is clipped back into the box.
    #[test]
    fn the_smoothing_noise_is_clipped_and_the_target_action_stays_within_the_bounds() {
        let (low, high) = ([-1.0f32, 0.0], [1.0f32, 4.0]);
        let td3 = learner(Variant::Td3, 2, &low, &high);
        hand_set(&td3.target_actor_vs, &[("mu.bias", &[2.0, -2.0])]);
        let xi = [-10.0f32, 10.0, -1.0, 1.0, 0.5, -0.5, 3.0, -3.0, 0.0, 0.0];
        let noise = Tensor::from_slice(&xi).view([5, 2]);
        let next_obs = Tensor::randn([5, 3], (Kind::Float, Device::Cpu));
        let a = vector(&td3.target_action(&next_obs, Some(&noise)));
        let (h, mean) = ([1.0, 2.0], [2.0f64.tanh(), 2.0 - 2.0 * 2.0f64.tanh()]);
        for (k, (&x, got)) in xi.iter().zip(&a).enumerate() {
            let d = k % 2;
            let smoothing = (0.2 * f64::from(x)).clamp(-0.5, 0.5) * h[d];
            let expected = (mean[d] + smoothing).clamp(f64::from(low[d]), f64::from(high[d]));
            assert!((got - expected).abs() < 1e-5, "entry {k}: {got} vs {expected}");
            assert!((f64::from(low[d])..=f64::from(high[d])).contains(got));
        }
        // Row 0: ξ = (−10, 10) clipped to (−0.5, 0.5) · h; rows 2 and 3 are pushed past the top
        // of dimension 0 (mean 0.964) and the bottom of dimension 1 (mean 0.072).
        assert!((a[0] - (mean[0] - 0.5)).abs() < 1e-5 && (a[1] - (mean[1] + 1.0)).abs() < 1e-5);
        assert_eq!([a[4], a[5], a[6], a[7]], [1.0, 0.0, 1.0, 0.0], "clipped to the bounds");
        // Without noise (DDPG) the target action is μ′(s′).
        let plain = vector(&td3.target_action(&next_obs, None));
        assert!(plain.chunks(2).all(|r| (r[0] - mean[0]).abs() < 1e-6 && (r[1] - mean[1]).abs() < 1e-5));
        // Exploration: clip(μ + 0.1 h ξ), inside the bounds even for ξ = ±10.
        let explored = vector(&td3.explore_with_noise(&next_obs, &noise));
        assert!(explored.chunks(2).all(|r| (-1.0..=1.0).contains(&r[0]) && (0.0..=4.0).contains(&r[1])));
    }

    /// policy_frequency 3: the critics change at every update; the actor and both targets only
    /// at updates 3 and 6 of 7, the targets by τ of the way to the stepped networks.
    #[test]
    fn the_actor_and_the_targets_move_only_every_policy_frequency_updates() {
        for variant in [Variant::Ddpg, Variant::Td3] {
            let mut td3 = learner(variant, 3, &[-1.0, -1.0], &[1.0, 1.0]);
            let batch = SacBatch::from_sample(&sample_with_both_ends());
            let stores =
                |t: &Td3| [&t.critic_vs, &t.actor_vs, &t.target_actor_vs, &t.target_critic_vs].map(all_weights);
            let mut changes = [0; 4];
            for update in 1..=7 {
                let before = stores(&td3);
                let stats = td3.update(&batch).unwrap();
                let after = stores(&td3);
                let moved = |k: usize| before[k] != after[k];
                for (k, count) in changes.iter_mut().enumerate() {
                    *count += usize::from(moved(k));
                }
                let actor_step = update % 3 == 0;
                assert_eq!(stats.actor_loss.is_some(), actor_step, "{variant:?} update {update}");
                assert!(moved(0), "the critics step at every update");
                assert_eq!([moved(1), moved(2), moved(3)], [actor_step; 3], "{variant:?} update {update}");
                if actor_step {
                    for (source, target) in [(1, 2), (0, 3)] {
                        for ((s, t0), t1) in after[source].iter().zip(&before[target]).zip(&after[target]) {
                            assert!((t1 - (0.005 * s + 0.995 * t0)).abs() < 1e-6);
                        }
                    }
                }
                assert!(stats.q_loss.is_finite() && stats.q_loss >= 0.0 && stats.q_mean.is_finite());
            }
            assert_eq!(changes, [7, 2, 2, 2], "{variant:?}");
        }
    }

    /// A one-step bandit from replay: actions in [−2, 1] (half-range 1.5, centre −0.5, where
    /// the fresh actor's output starts), reward −(a − 0.4)², every episode terminating at once.
    /// The critic learns that parabola and the deterministic action moves 0.9 up to its top.
    /// The tolerance is wider than SAC's test's: the actor follows the gradient of a piecewise
    /// linear (ReLU) critic at one point, where SAC's averages it over its Gaussian (within 0.08
    /// in 32 runs here; the test allows 0.15). The networks' initial weights come from
    /// libtorch's global generator, which the tests running beside this one draw from too, so
    /// the draws it gets depend on their timing: on a loaded machine one training in a few dozen
    /// ended at 0.59, and a median of three once missed beside other tests (2026-12-24). So
    /// each learner trains five times from fresh networks and the median of the five actions is
    /// judged; a broken update misses with all five.
    #[test]
    fn ddpg_and_td3_from_replay_find_the_best_action_of_a_one_step_bandit() {
        let n = 2048;
        let mut rng = EnvRng::seed_from_u64(3);
        let actions: Vec<f32> = (0..n).map(|_| rng.gen_range(-2.0..1.0)).collect();
        let rewards: Vec<f32> = actions.iter().map(|a| -(a - 0.4) * (a - 0.4)).collect();
        let replay = super::super::replay::one_step_bandit(&actions, &rewards);
        for variant in [Variant::Ddpg, Variant::Td3] {
            let params =
                Td3Params { variant, hidden: vec![32, 32], policy_lr: 3e-3, q_lr: 3e-3, ..Td3Params::default() };
            let mut best: Vec<f64> = (0..5)
                .map(|_| {
                    let mut td3 = Td3::new(&params, 1, &[-2.0], &[1.0]).unwrap();
                    let mut sample = ReplaySample::new(256, 1, 1);
                    for _ in 0..800 {
                        replay.sample(&mut sample, &mut rng).unwrap();
                        td3.update(&SacBatch::from_sample(&sample)).unwrap();
                    }
                    td3.act(&Tensor::zeros([1, 1], (Kind::Float, Device::Cpu)), false).double_value(&[0, 0])
                })
                .collect();
            best.sort_by(f64::total_cmp);
            assert!((best[2] - 0.4).abs() < 0.15, "{variant:?}: actions {best:?}, median {}", best[2]);
        }
    }
}
