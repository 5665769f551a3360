//! The replay buffer of the off-policy learners (SAC, DDPG, TD3): a ring of `capacity`
//! transitions, allocated once, one contiguous block per field, and uniform sampling into a
//! [`ReplaySample`] that is also allocated once.
//!
//! A transition is (s, a, r, s′, terminated, truncated). Where the episode ended at this step, s′
//! is the episode's final observation (the batch engine's same-step autoreset hands it over in
//! `final_obs`), never the reset observation that starts the next episode: that one is the next
//! transition's s. Both end flags are stored; the TD target bootstraps through a truncation
//! (time limit, blow-up: the state was not terminal) and not through a termination, so it uses
//! (1 − terminated) only.
//!
//! Observations are stored as given (raw or normalised is the caller's choice). Plain Rust: no
//! libtorch here.
//!
//! [`ReplayBuffer::save`] writes the held transitions, oldest first, to a file that
//! [`ReplayBuffer::load`] reads back (little-endian; magic `FGREPLAY`, format version 1, then
//! obs size, action size, transitions and the env steps the learner had taken, each u64; then
//! s, s′, a and r as f32 and the two end flags as bytes, each field in one block). A training
//! schedule hands a stage's buffer to the next stage this way, as one continuous run would keep
//! its replay memory.
//!
//! Files: `mod.rs` (the ring: [`BatchStep`], [`ReplayBuffer`], [`ReplaySample`], push and
//! sampling), `file.rs` (the replay file: [`ReplayBuffer::save`], [`ReplayBuffer::load`],
//! [`REPLAY_FILE`]), `tests.rs` (its unit tests).

mod file;
#[cfg(test)]
mod tests;

use rand::Rng;

use crate::batch::BatchOutput;
use crate::{Error, Result};

pub use file::REPLAY_FILE;

/// One batch step's rows as the replay buffer takes them (`rows` envs, row-major slices).
#[derive(Clone, Copy, Debug)]
pub struct BatchStep<'a> {
    /// Rows (envs) in the step.
    pub rows: usize,
    /// The observations the actions were chosen on [N, O].
    pub obs: &'a [f32],
    /// The actions sent to the batch [N, A].
    pub actions: &'a [f32],
    /// Rewards [N].
    pub rewards: &'a [f32],
    /// The episode reached a terminal state [N].
    pub terminated: &'a [bool],
    /// The episode was cut (time limit, blow-up) [N].
    pub truncated: &'a [bool],
    /// The batch's observations after the step; where an episode ended, the reset observation
    /// of the next episode [N, O].
    pub next_obs: &'a [f32],
    /// The row's episode ended and its final observation is in `final_obs` [N].
    pub has_final: &'a [bool],
    /// The final observations of the episodes that ended, where `has_final` [N, O].
    pub final_obs: &'a [f32],
}

impl<'a> BatchStep<'a> {
    /// The rows of a batch step's output `out`, taken on observations `obs` with `actions`.
    pub fn from_output(obs: &'a [f32], actions: &'a [f32], out: &'a BatchOutput) -> BatchStep<'a> {
        BatchStep {
            rows: out.rows,
            obs,
            actions,
            rewards: &out.reward,
            terminated: &out.terminated,
            truncated: &out.truncated,
            next_obs: &out.obs,
            has_final: &out.has_final,
            final_obs: &out.final_obs,
        }
    }
}

/// The ring of transitions.
pub struct ReplayBuffer {
    capacity: usize,
    obs_dim: usize,
    act_dim: usize,
    /// The slot the next transition is written to.
    next: usize,
    /// Filled slots (at most `capacity`); slots `0..len` hold transitions.
    len: usize,
    /// s [C, O].
    obs: Vec<f32>,
    /// s′: the next observation, or the episode's final one where it ended [C, O].
    next_obs: Vec<f32>,
    /// a, as sent to the env [C, A].
    actions: Vec<f32>,
    /// r [C].
    rewards: Vec<f32>,
    /// The episode reached a terminal state at this step (no bootstrap) [C].
    terminated: Vec<bool>,
    /// The episode was cut at this step (bootstrap on s′) [C].
    truncated: Vec<bool>,
}

/// One sampled minibatch, row-major, with room for `batch` rows: the fields of the sampled
/// transitions, the end flags as 0/1 floats ready for tensors.
#[derive(Clone, Debug, PartialEq)]
pub struct ReplaySample {
    /// Rows.
    pub batch: usize,
    /// The slots sampled [B].
    pub slots: Vec<usize>,
    /// s [B, O].
    pub obs: Vec<f32>,
    /// s′ [B, O].
    pub next_obs: Vec<f32>,
    /// a [B, A].
    pub actions: Vec<f32>,
    /// r [B].
    pub rewards: Vec<f32>,
    /// 1 where the episode terminated at this step, else 0 [B].
    pub terminated: Vec<f32>,
    /// 1 where the episode was truncated at this step, else 0 [B].
    pub truncated: Vec<f32>,
}

impl ReplaySample {
    /// Room for `batch` rows of observations of `obs_dim` and actions of `act_dim`.
    pub fn new(batch: usize, obs_dim: usize, act_dim: usize) -> ReplaySample {
        ReplaySample {
            batch,
            slots: vec![0; batch],
            obs: vec![0.0; batch * obs_dim],
            next_obs: vec![0.0; batch * obs_dim],
            actions: vec![0.0; batch * act_dim],
            rewards: vec![0.0; batch],
            terminated: vec![0.0; batch],
            truncated: vec![0.0; batch],
        }
    }
}

impl ReplayBuffer {
    /// An empty ring of `capacity` transitions (all memory allocated here).
    ///
    /// # Panics
    /// When `capacity` is 0.
    pub fn new(capacity: usize, obs_dim: usize, act_dim: usize) -> ReplayBuffer {
        assert!(capacity > 0, "a replay buffer needs room for at least one transition");
        ReplayBuffer {
            capacity,
            obs_dim,
            act_dim,
            next: 0,
            len: 0,
            obs: vec![0.0; capacity * obs_dim],
            next_obs: vec![0.0; capacity * obs_dim],
            actions: vec![0.0; capacity * act_dim],
            rewards: vec![0.0; capacity],
            terminated: vec![false; capacity],
            truncated: vec![false; capacity],
        }
    }

    /// Transitions held (at most the capacity).
    pub fn len(&self) -> usize {
        self.len
    }

    /// True before the first push.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Transitions the ring holds before it overwrites the oldest.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Observation size.
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    /// Action size.
    pub fn act_dim(&self) -> usize {
        self.act_dim
    }

    /// Adds one batch step's rows, in row order, each overwriting the oldest transition once the
    /// ring is full. Row i's s′ is `step.final_obs` row i where its episode ended and
    /// `step.next_obs` row i elsewhere.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] when the slices do not hold `step.rows` rows of this buffer's
    /// sizes, or when a row's episode ended without its final observation (`has_final` false:
    /// the batch is not in same-step autoreset mode); nothing is written then.
    pub fn push(&mut self, step: &BatchStep<'_>) -> Result<()> {
        let (n, o, a) = (step.rows, self.obs_dim, self.act_dim);
        let sizes = [
            ("obs", step.obs.len(), n * o),
            ("actions", step.actions.len(), n * a),
            ("rewards", step.rewards.len(), n),
            ("terminated", step.terminated.len(), n),
            ("truncated", step.truncated.len(), n),
            ("next_obs", step.next_obs.len(), n * o),
            ("has_final", step.has_final.len(), n),
            ("final_obs", step.final_obs.len(), n * o),
        ];
        for (name, got, want) in sizes {
            if got < want {
                return Err(Error::InvalidArgument(format!(
                    "replay push of {n} rows: {name} holds {got} values, needs {want}"
                )));
            }
        }
        if let Some(i) = (0..n).find(|&i| (step.terminated[i] || step.truncated[i]) && !step.has_final[i]) {
            return Err(Error::InvalidArgument(format!(
                "replay push: row {i} ended its episode without a final observation (the batch must use \
                 same-step autoreset)"
            )));
        }
        for i in 0..n {
            let k = self.next;
            let ended = step.terminated[i] || step.truncated[i];
            let next = if ended { &step.final_obs[i * o..(i + 1) * o] } else { &step.next_obs[i * o..(i + 1) * o] };
            self.obs[k * o..(k + 1) * o].copy_from_slice(&step.obs[i * o..(i + 1) * o]);
            self.next_obs[k * o..(k + 1) * o].copy_from_slice(next);
            self.actions[k * a..(k + 1) * a].copy_from_slice(&step.actions[i * a..(i + 1) * a]);
            self.rewards[k] = step.rewards[i];
            self.terminated[k] = step.terminated[i];
            self.truncated[k] = step.truncated[i];
            self.next = (k + 1) % self.capacity;
            self.len = (self.len + 1).min(self.capacity);
        }
        Ok(())
    }

    /// Fills `out` with `out.batch` transitions drawn uniformly, with replacement, from the
    /// filled slots (the same `rng` state gives the same draw).
    ///
    /// # Errors
    /// [`Error::FailedPrecondition`] on an empty buffer; [`Error::InvalidArgument`] when `out`
    /// was sized for other observation or action sizes.
    pub fn sample<R: Rng>(&self, out: &mut ReplaySample, rng: &mut R) -> Result<()> {
        let (b, o, a) = (out.batch, self.obs_dim, self.act_dim);
        if self.len == 0 {
            return Err(Error::FailedPrecondition("sampling an empty replay buffer".into()));
        }
        if out.obs.len() != b * o || out.actions.len() != b * a || out.slots.len() != b {
            return Err(Error::InvalidArgument(format!(
                "replay sample sized for {} obs and {} action values per row, the buffer has {o} and {a}",
                out.obs.len() / b.max(1),
                out.actions.len() / b.max(1)
            )));
        }
        for j in 0..b {
            let k = rng.gen_range(0..self.len);
            out.slots[j] = k;
            out.obs[j * o..(j + 1) * o].copy_from_slice(&self.obs[k * o..(k + 1) * o]);
            out.next_obs[j * o..(j + 1) * o].copy_from_slice(&self.next_obs[k * o..(k + 1) * o]);
            out.actions[j * a..(j + 1) * a].copy_from_slice(&self.actions[k * a..(k + 1) * a]);
            out.rewards[j] = self.rewards[k];
            out.terminated[j] = f32::from(u8::from(self.terminated[k]));
            out.truncated[j] = f32::from(u8::from(self.truncated[k]));
        }
        Ok(())
    }
}

/// A replay buffer holding one-step bandit transitions (observation 0, one action dimension,
/// each row terminated), for the off-policy learners' tests.
#[cfg(test)]
pub(super) fn one_step_bandit(actions: &[f32], rewards: &[f32]) -> ReplayBuffer {
    let n = actions.len();
    let (zeros, done) = (vec![0.0; n], vec![true; n]);
    let step = BatchStep {
        rows: n,
        obs: &zeros,
        actions,
        rewards,
        terminated: &done,
        truncated: &vec![false; n],
        next_obs: &zeros,
        has_final: &done,
        final_obs: &zeros,
    };
    let mut replay = ReplayBuffer::new(n, 1, 1);
    replay.push(&step).expect("a full batch step fits");
    replay
}
