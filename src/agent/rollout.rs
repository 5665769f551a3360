//! The rollout storage, after CleanRL's: `n_steps × num_envs` rows (time-major, row
//! `t * num_envs + i` for env i at step t) of what the policy saw and did, allocated once for the
//! whole run. [`Rollout::collect`] fills it from the batch (which must be in same-step autoreset
//! mode, so that a truncated episode's last observation is at hand), and [`Rollout::bootstrap`]
//! turns it into GAE advantages and value targets.
//!
//! Nothing in the step loop allocates on the Rust side: observations are normalised in place in
//! the storage, network outputs are copied into it, and the finished episodes go to a list
//! reserved for one per row. (libtorch allocates the tensors of each forward pass.)

use std::time::Instant;

use tch::Tensor;

use super::gae::{compute_gae, GaeInput};
use super::net::{copy_into, gaussian_log_prob, tensor2, ActorCritic};
use super::normalize::Normalizers;
use super::run_dir::EpisodeRow;
use super::timings::Timings;
use crate::batch::Batch;
use crate::{Error, Result};

/// One rollout's storage and the scratch space collecting it needs.
pub struct Rollout {
    num_envs: usize,
    obs_dim: usize,
    act_dim: usize,
    steps: usize,
    action_low: Vec<f32>,
    action_high: Vec<f32>,
    /// Global step after the last collected rollout (for messages and episode rows).
    end_step: u64,
    /// Normalised observations the policy acted on [T, N, O].
    obs: Vec<f32>,
    /// Actions sampled from the policy, before clipping to the bounds [T, N, A].
    actions: Vec<f32>,
    /// log π(a|s) of the sampled actions [T, N].
    log_probs: Vec<f32>,
    /// Rewards, after the reward scaling [T, N].
    rewards: Vec<f32>,
    /// The episode ended at this step in a terminal state [T, N].
    terminated: Vec<bool>,
    /// The episode was cut at this step (time limit, unstable physics) [T, N].
    truncated: Vec<bool>,
    /// V(s_t) [T, N].
    values: Vec<f32>,
    /// The value each step bootstraps on [T, N]: V(final observation) of truncated episodes,
    /// written while collecting; the next observation's value elsewhere, by `bootstrap`.
    next_values: Vec<f32>,
    /// GAE advantages [T, N].
    advantages: Vec<f32>,
    /// Value targets: advantages + values [T, N].
    returns: Vec<f32>,
    /// Episodes that finished during the rollout, in step order.
    episodes: Vec<EpisodeRow>,
    /// The raw observations the next step acts on [N, O].
    next_obs: Vec<f32>,
    /// Clipped actions sent to the batch [N, A].
    clipped: Vec<f32>,
    /// Normalised observations of one forward pass besides the policy's: the truncated rows'
    /// final observations, or the next observations after the last step [N, O].
    extra_obs: Vec<f32>,
    /// Rows (envs) whose final observation is in `extra_obs`.
    extra_rows: Vec<usize>,
    /// Values of `extra_obs` [N].
    extra_values: Vec<f32>,
}

impl Rollout {
    /// Storage for `steps` steps of `num_envs` envs with observations of `obs_dim` and actions
    /// of `action_low.len()` components (clipped to [action_low, action_high] when sent).
    pub fn new(num_envs: usize, steps: usize, obs_dim: usize, action_low: &[f32], action_high: &[f32]) -> Rollout {
        let (n, o, a) = (num_envs, obs_dim, action_low.len());
        let len = n * steps;
        Rollout {
            num_envs,
            obs_dim,
            act_dim: a,
            steps,
            action_low: action_low.to_vec(),
            action_high: action_high.to_vec(),
            end_step: 0,
            obs: vec![0.0; len * o],
            actions: vec![0.0; len * a],
            log_probs: vec![0.0; len],
            rewards: vec![0.0; len],
            terminated: vec![false; len],
            truncated: vec![false; len],
            values: vec![0.0; len],
            next_values: vec![0.0; len],
            advantages: vec![0.0; len],
            returns: vec![0.0; len],
            episodes: Vec::with_capacity(len),
            next_obs: vec![0.0; n * o],
            clipped: vec![0.0; n * a],
            extra_obs: vec![0.0; n * o],
            extra_rows: Vec::with_capacity(n),
            extra_values: vec![0.0; n],
        }
    }

    /// Sets the observations the next step acts on (after a reset of the batch).
    ///
    /// # Panics
    /// When `obs` is not `num_envs × obs_dim` long.
    pub fn start(&mut self, obs: &[f32]) {
        self.next_obs.copy_from_slice(&obs[..self.num_envs * self.obs_dim]);
    }

    /// Rows: `n_steps × num_envs`.
    pub fn len(&self) -> usize {
        self.rewards.len()
    }

    /// True when the storage has no rows.
    pub fn is_empty(&self) -> bool {
        self.rewards.is_empty()
    }

    /// Observation size.
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    /// Action size.
    pub fn act_dim(&self) -> usize {
        self.act_dim
    }

    /// Global step at the end of the last collected rollout.
    pub fn end_step(&self) -> u64 {
        self.end_step
    }

    /// Normalised observations the policy acted on [T·N, O].
    pub fn obs(&self) -> &[f32] {
        &self.obs
    }

    /// Sampled actions (unclipped) [T·N, A].
    pub fn actions(&self) -> &[f32] {
        &self.actions
    }

    /// log π(a|s) at sampling time [T·N].
    pub fn log_probs(&self) -> &[f32] {
        &self.log_probs
    }

    /// V(s) at sampling time [T·N].
    pub fn values(&self) -> &[f32] {
        &self.values
    }

    /// GAE advantages (after [`Rollout::bootstrap`]) [T·N].
    pub fn advantages(&self) -> &[f32] {
        &self.advantages
    }

    /// Value targets (after [`Rollout::bootstrap`]) [T·N].
    pub fn returns(&self) -> &[f32] {
        &self.returns
    }

    /// Episodes that finished during the last rollout, in step order.
    pub fn episodes(&self) -> &[EpisodeRow] {
        &self.episodes
    }

    /// Runs the policy `net` (sampling from its Gaussian) for `n_steps` batch steps from the
    /// current observations, normalising observations and scaling rewards with `norm` (whose
    /// statistics it updates step by step), starting at global step `start_step`; adds the time
    /// spent to `timings`.
    ///
    /// # Errors
    /// Batch errors; a non-finite reward.
    pub fn collect(
        &mut self,
        batch: &mut Batch,
        net: &ActorCritic,
        norm: &mut Normalizers,
        start_step: u64,
        timings: &mut Timings,
    ) -> Result<()> {
        let (n, o, a) = (self.num_envs, self.obs_dim, self.act_dim);
        let env_id = batch.spec().id.clone();
        self.next_values.fill(0.0);
        self.episodes.clear();
        for step in 0..self.steps {
            let (rows, obs_rows, act_rows) =
                (step * n..(step + 1) * n, step * n * o..(step + 1) * n * o, step * n * a..(step + 1) * n * a);
            let t0 = Instant::now();
            let x = &mut self.obs[obs_rows];
            x.copy_from_slice(&self.next_obs);
            norm.normalize_obs(x);
            tch::no_grad(|| {
                let (mean, log_std, value) = net.forward(&tensor2(x, n, o));
                let act = &mean + log_std.exp() * mean.randn_like();
                let logp = gaussian_log_prob(&act, &mean, &log_std);
                copy_into(&act, &mut self.actions[act_rows.clone()]);
                copy_into(&logp, &mut self.log_probs[rows.clone()]);
                copy_into(&value, &mut self.values[rows.clone()]);
            });
            for (j, (dst, x)) in self.clipped.iter_mut().zip(&self.actions[act_rows]).enumerate() {
                *dst = x.clamp(self.action_low[j % a], self.action_high[j % a]);
            }
            timings.act += t0.elapsed().as_secs_f64();
            let t1 = Instant::now();
            let out = batch.step(&self.clipped)?;
            timings.sim += t1.elapsed().as_secs_f64();
            let t2 = Instant::now();
            self.rewards[rows.clone()].copy_from_slice(&out.reward[..n]);
            self.terminated[rows.clone()].copy_from_slice(&out.terminated[..n]);
            self.truncated[rows.clone()].copy_from_slice(&out.truncated[..n]);
            self.extra_rows.clear();
            for i in 0..n {
                if out.terminated[i] || out.truncated[i] {
                    self.episodes.push(EpisodeRow {
                        global_step: start_step + ((step + 1) * n) as u64,
                        env: i as u32,
                        episode_return: out.episode_return[i],
                        length: out.episode_length[i],
                    });
                }
                if out.truncated[i] && !out.terminated[i] && out.has_final[i] {
                    self.extra_rows.push(i);
                }
            }
            if !self.extra_rows.is_empty() {
                let k = self.extra_rows.len();
                for (j, &i) in self.extra_rows.iter().enumerate() {
                    self.extra_obs[j * o..(j + 1) * o].copy_from_slice(&out.final_obs[i * o..(i + 1) * o]);
                }
                let fin = &mut self.extra_obs[..k * o];
                norm.normalize_obs(fin);
                tch::no_grad(|| copy_into(&net.value(&tensor2(fin, k, o)), &mut self.extra_values[..k]));
                for (j, &i) in self.extra_rows.iter().enumerate() {
                    self.next_values[step * n + i] = self.extra_values[j];
                }
            }
            if self.rewards[rows.clone()].iter().any(|r| !r.is_finite()) {
                return Err(Error::Internal(format!("non-finite reward from {env_id} at step {start_step}")));
            }
            norm.scale_rewards(&mut self.rewards[rows.clone()], &self.terminated[rows.clone()], &self.truncated[rows]);
            self.next_obs.copy_from_slice(&out.obs[..n * o]);
            norm.observe(&self.next_obs);
            timings.act += t2.elapsed().as_secs_f64();
        }
        self.end_step = start_step + self.len() as u64;
        Ok(())
    }

    /// Advantages and value targets of the collected rollout: each step bootstraps on the next
    /// row's value within an episode, on V(final observation) when its episode was truncated
    /// (written by `collect`), and after the last step on V(next observation) — computed here
    /// with `net` behind `norm`'s observation normalisation.
    pub fn bootstrap(&mut self, net: &ActorCritic, norm: &Normalizers, gamma: f64, lambda: f64) {
        let (n, o) = (self.num_envs, self.obs_dim);
        let last = &mut self.extra_obs[..n * o];
        last.copy_from_slice(&self.next_obs);
        norm.normalize_obs(last);
        tch::no_grad(|| copy_into(&net.value(&tensor2(last, n, o)), &mut self.extra_values));
        self.advantages_from_last_values(gamma, lambda);
    }

    /// GAE over the storage, `extra_values` holding V(next observation) after the last step.
    fn advantages_from_last_values(&mut self, gamma: f64, lambda: f64) {
        let n = self.num_envs;
        for step in 0..self.steps {
            for i in 0..n {
                let k = step * n + i;
                if !(self.terminated[k] || self.truncated[k]) {
                    self.next_values[k] = if step + 1 < self.steps { self.values[k + n] } else { self.extra_values[i] };
                }
            }
        }
        let input = GaeInput {
            num_envs: n,
            rewards: &self.rewards,
            values: &self.values,
            next_values: &self.next_values,
            terminated: &self.terminated,
            truncated: &self.truncated,
        };
        compute_gae(&input, gamma as f32, lambda as f32, &mut self.advantages, &mut self.returns);
    }

    /// The stored (normalised) observations as a [T·N, O] tensor.
    pub fn obs_tensor(&self) -> Tensor {
        tensor2(&self.obs, self.len(), self.obs_dim)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two envs, two steps, γ = 0.5, λ = 1: env 0 is truncated at t = 0 with V(final) = 4,
    /// env 1 terminates at t = 1; V(next obs) after the last step is 10 and 20.
    #[test]
    fn bootstrap_uses_final_values_on_truncation_next_rows_within_episodes_and_the_last_values() {
        let mut r = Rollout::new(2, 2, 1, &[-1.0], &[1.0]);
        r.rewards.copy_from_slice(&[1.0, 1.0, 1.0, 1.0]);
        r.values.copy_from_slice(&[0.0, 2.0, 6.0, 8.0]);
        r.truncated.copy_from_slice(&[true, false, false, false]);
        r.terminated.copy_from_slice(&[false, false, false, true]);
        r.next_values.copy_from_slice(&[4.0, 0.0, 0.0, 0.0]);
        r.extra_values.copy_from_slice(&[10.0, 20.0]);
        r.advantages_from_last_values(0.5, 1.0);
        // next values: t0e0 truncated → 4; t0e1 → V(t1e1) = 8; t1e0 → last 10; t1e1 terminated.
        assert_eq!(r.next_values, [4.0, 8.0, 10.0, 0.0]);
        // δ: t0e0 = 1 + 2 − 0 = 3 (ended: no carry); t1e0 = 1 + 5 − 6 = 0;
        //    t1e1 = 1 − 8 = −7; t0e1 = 1 + 4 − 2 = 3, A = 3 + 0.5·(−7) = −0.5.
        assert_eq!(r.advantages, [3.0, -0.5, 0.0, -7.0]);
        assert_eq!(r.returns, [3.0, 1.5, 6.0, 1.0]);
    }

    #[test]
    fn storage_is_sized_once_for_the_whole_rollout() {
        let r = Rollout::new(3, 4, 5, &[-1.0, -1.0], &[1.0, 1.0]);
        assert_eq!((r.len(), r.obs().len(), r.actions().len()), (12, 60, 24));
        assert!(r.episodes.capacity() >= 12 && r.extra_rows.capacity() >= 3);
    }
}
