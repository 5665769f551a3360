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

use std::io::{BufReader, BufWriter, Read, Write};
use std::path::Path;

use rand::Rng;

use crate::batch::BatchOutput;
use crate::{Error, Result};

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

/// The file in a run folder that holds the replay buffer a finished run hands to the run that
/// continues it (`ferrogym train --save-replay`, then `--init-from`).
pub const REPLAY_FILE: &str = "replay.bin";

/// The first bytes of a replay file.
const REPLAY_MAGIC: &[u8; 8] = b"FGREPLAY";
/// Format version of the replay file.
const REPLAY_VERSION: u32 = 1;

/// A replay file's header fields after the magic and version.
struct ReplayHeader {
    obs_dim: usize,
    act_dim: usize,
    len: usize,
    env_steps: u64,
}

impl ReplayBuffer {
    /// The slots of the held transitions, oldest first.
    fn chronological(&self) -> impl Iterator<Item = usize> + '_ {
        let start = if self.len < self.capacity { 0 } else { self.next };
        (0..self.len).map(move |j| (start + j) % self.capacity)
    }

    /// Writes the held transitions, oldest first, to `path` (see the module docs), with
    /// `env_steps`, the env steps the learner has taken up to now (a run continuing from it
    /// counts its warm-up from there).
    ///
    /// # Errors
    /// [`Error::Io`] when the file cannot be written.
    pub fn save(&self, path: &Path, env_steps: u64) -> Result<()> {
        let io = |source| Error::Io { context: format!("writing the replay buffer {}", path.display()), source };
        let file = std::fs::File::create(path).map_err(io)?;
        let mut w = BufWriter::new(file);
        let (o, a) = (self.obs_dim, self.act_dim);
        let mut put = |bytes: &[u8]| w.write_all(bytes).map_err(io);
        put(REPLAY_MAGIC)?;
        put(&REPLAY_VERSION.to_le_bytes())?;
        for v in [o as u64, a as u64, self.len as u64, env_steps] {
            put(&v.to_le_bytes())?;
        }
        for (data, width) in [(&self.obs, o), (&self.next_obs, o), (&self.actions, a), (&self.rewards, 1)] {
            for k in self.chronological() {
                for x in &data[k * width..(k + 1) * width] {
                    put(&x.to_le_bytes())?;
                }
            }
        }
        for data in [&self.terminated, &self.truncated] {
            for k in self.chronological() {
                put(&[u8::from(data[k])])?;
            }
        }
        w.flush().map_err(io)
    }

    /// Reads a replay file written by [`ReplayBuffer::save`] into a new buffer with room for
    /// the file's transitions and `extra` more, at most `max_capacity` (and at least 1); when the
    /// file holds more than that, the newest are kept. Returns the buffer and the env steps the
    /// file records.
    ///
    /// # Errors
    /// [`Error::Io`] when the file cannot be read or is cut short; [`Error::InvalidArgument`]
    /// when it is not a replay file of this version or holds other observation or action sizes
    /// than `obs_dim` and `act_dim`.
    pub fn load(
        path: &Path,
        max_capacity: usize,
        extra: usize,
        obs_dim: usize,
        act_dim: usize,
    ) -> Result<(ReplayBuffer, u64)> {
        let io = |source| Error::Io { context: format!("reading the replay buffer {}", path.display()), source };
        let file = std::fs::File::open(path).map_err(io)?;
        let mut r = BufReader::new(file);
        let mut magic = [0u8; 12];
        r.read_exact(&mut magic).map_err(io)?;
        let version = u32::from_le_bytes(magic[8..12].try_into().expect("4 bytes"));
        if &magic[..8] != REPLAY_MAGIC || version != REPLAY_VERSION {
            return Err(Error::InvalidArgument(format!(
                "{} is not a ferrogym replay file of format version {REPLAY_VERSION}",
                path.display()
            )));
        }
        let mut fields = [0u64; 4];
        for f in &mut fields {
            let mut b = [0u8; 8];
            r.read_exact(&mut b).map_err(io)?;
            *f = u64::from_le_bytes(b);
        }
        let to_usize = |v: u64| usize::try_from(v).unwrap_or(usize::MAX);
        let h = ReplayHeader {
            obs_dim: to_usize(fields[0]),
            act_dim: to_usize(fields[1]),
            len: to_usize(fields[2]),
            env_steps: fields[3],
        };
        if (h.obs_dim, h.act_dim) != (obs_dim, act_dim) {
            return Err(Error::InvalidArgument(format!(
                "{} holds observations of {} and actions of {} values, this run has {obs_dim} and {act_dim}",
                path.display(),
                h.obs_dim,
                h.act_dim
            )));
        }
        let expected = h.len.checked_mul(2 * obs_dim + act_dim + 1).and_then(|f| f.checked_mul(4));
        let size = std::fs::metadata(path).map_err(io)?.len();
        if expected.and_then(|e| e.checked_add(2 * h.len + 44)).map(|e| e as u64) != Some(size) {
            return Err(Error::InvalidArgument(format!(
                "{} is {size} bytes, not the size its header gives for {} transitions",
                path.display(),
                h.len
            )));
        }
        // The newest `keep` transitions go to slots 0..keep, oldest first, as pushes would.
        let mut rb = ReplayBuffer::new(max_capacity.min(h.len.saturating_add(extra)).max(1), obs_dim, act_dim);
        let keep = h.len.min(rb.capacity);
        let skip = h.len - keep;
        let mut block = |width: usize| -> Result<Vec<u8>> {
            let mut bytes = vec![0u8; h.len * width];
            r.read_exact(&mut bytes).map_err(io)?;
            Ok(bytes.split_off(skip * width))
        };
        for (field, width) in
            [(&mut rb.obs, obs_dim), (&mut rb.next_obs, obs_dim), (&mut rb.actions, act_dim), (&mut rb.rewards, 1)]
        {
            for (dst, c) in field.iter_mut().zip(block(4 * width)?.chunks_exact(4)) {
                *dst = f32::from_le_bytes(c.try_into().expect("4 bytes"));
            }
        }
        for field in [&mut rb.terminated, &mut rb.truncated] {
            for (dst, &b) in field.iter_mut().zip(&block(1)?) {
                *dst = b != 0;
            }
        }
        rb.len = keep;
        rb.next = keep % rb.capacity;
        Ok((rb, h.env_steps))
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

#[cfg(test)]
mod tests {
    use rand::SeedableRng;

    use super::*;
    use crate::rng::EnvRng;

    /// Owned rows of one batch step, lent to the buffer as a [`BatchStep`].
    struct Rows {
        obs: Vec<f32>,
        actions: Vec<f32>,
        rewards: Vec<f32>,
        terminated: Vec<bool>,
        truncated: Vec<bool>,
        next_obs: Vec<f32>,
        has_final: Vec<bool>,
        final_obs: Vec<f32>,
    }

    impl Rows {
        /// `n` rows with 1-value observations and actions, no episode ending: obs `s`, action
        /// and reward `s`, next observation `s + 0.5`.
        fn plain(s: &[f32]) -> Rows {
            let n = s.len();
            Rows {
                obs: s.to_vec(),
                actions: s.to_vec(),
                rewards: s.to_vec(),
                terminated: vec![false; n],
                truncated: vec![false; n],
                next_obs: s.iter().map(|x| x + 0.5).collect(),
                has_final: vec![false; n],
                final_obs: vec![0.0; n],
            }
        }

        fn step(&self) -> BatchStep<'_> {
            BatchStep {
                rows: self.rewards.len(),
                obs: &self.obs,
                actions: &self.actions,
                rewards: &self.rewards,
                terminated: &self.terminated,
                truncated: &self.truncated,
                next_obs: &self.next_obs,
                has_final: &self.has_final,
                final_obs: &self.final_obs,
            }
        }
    }

    #[test]
    fn the_ring_overwrites_the_oldest_transitions_in_push_order() {
        let mut rb = ReplayBuffer::new(3, 1, 1);
        rb.push(&Rows::plain(&[0.0, 1.0]).step()).unwrap();
        assert_eq!((rb.len(), &rb.obs[..2]), (2, &[0.0, 1.0][..]));
        rb.push(&Rows::plain(&[2.0, 3.0]).step()).unwrap();
        assert_eq!((rb.len(), rb.next), (3, 1));
        assert_eq!(rb.obs, [3.0, 1.0, 2.0]);
        assert_eq!(rb.next_obs, [3.5, 1.5, 2.5]);
        assert_eq!((rb.actions.as_slice(), rb.rewards.as_slice()), (&[3.0, 1.0, 2.0][..], &[3.0, 1.0, 2.0][..]));
        // A step of more rows than the ring holds keeps its last rows.
        rb.push(&Rows::plain(&[10.0, 11.0, 12.0, 13.0, 14.0]).step()).unwrap();
        assert_eq!((rb.len(), rb.capacity()), (3, 3));
        assert_eq!(rb.obs, [12.0, 13.0, 14.0]);
    }

    /// Env 0 is truncated and env 1 terminates at the first step; both are reset in the same
    /// step, and the second step starts from the reset observations.
    #[test]
    fn ended_rows_keep_their_final_observation_and_only_truncation_bootstraps() {
        let mut rb = ReplayBuffer::new(8, 2, 1);
        let mut first = Rows::plain(&[1.0, 2.0]);
        first.obs = vec![1.0, 1.0, 2.0, 2.0];
        first.next_obs = vec![10.0, 10.0, 20.0, 20.0];
        first.final_obs = vec![5.0, 5.0, 6.0, 6.0];
        first.has_final = vec![true, true];
        first.truncated = vec![true, false];
        first.terminated = vec![false, true];
        rb.push(&first.step()).unwrap();
        let mut second = Rows::plain(&[3.0, 4.0]);
        second.obs = first.next_obs.clone();
        second.next_obs = vec![11.0, 11.0, 21.0, 21.0];
        second.final_obs = vec![0.0; 4];
        rb.push(&second.step()).unwrap();

        assert_eq!(&rb.next_obs[..4], [5.0, 5.0, 6.0, 6.0]);
        assert_eq!(&rb.obs[4..8], [10.0, 10.0, 20.0, 20.0], "the reset observations start the new episodes");
        assert_eq!(&rb.next_obs[4..8], [11.0, 11.0, 21.0, 21.0]);
        for k in 0..2 {
            let next = &rb.next_obs[2 * k..2 * k + 2];
            assert!(next != [10.0, 10.0] && next != [20.0, 20.0], "slot {k}: a reset observation as s′");
        }

        let mut s = ReplaySample::new(64, 2, 1);
        rb.sample(&mut s, &mut EnvRng::seed_from_u64(1)).unwrap();
        for j in 0..s.batch {
            let (mask, next) = (1.0 - s.terminated[j], s.next_obs[2 * j]);
            match s.slots[j] {
                0 => assert_eq!((s.truncated[j], mask, next), (1.0, 1.0, 5.0), "truncated: bootstraps on final"),
                1 => assert_eq!((s.truncated[j], mask, next), (0.0, 0.0, 6.0), "terminated: no bootstrap"),
                _ => assert_eq!((s.truncated[j], mask), (0.0, 1.0)),
            }
        }
        assert!(s.slots.contains(&0) && s.slots.contains(&1));
    }

    #[test]
    fn an_ended_row_without_its_final_observation_is_refused_and_nothing_is_written() {
        let mut rb = ReplayBuffer::new(4, 1, 1);
        let mut rows = Rows::plain(&[1.0, 2.0]);
        rows.truncated[1] = true;
        let err = rb.push(&rows.step()).unwrap_err();
        assert!(matches!(err, Error::InvalidArgument(ref m) if m.contains("row 1")), "{err}");
        assert!(rb.is_empty());
        let short = BatchStep { rows: 3, ..rows.step() };
        assert!(matches!(rb.push(&short), Err(Error::InvalidArgument(_))));
    }

    #[test]
    fn sampling_draws_only_filled_slots_and_copies_their_rows() {
        let mut rb = ReplayBuffer::new(100, 1, 1);
        let mut s = ReplaySample::new(500, 1, 1);
        assert!(matches!(rb.sample(&mut s, &mut EnvRng::seed_from_u64(0)), Err(Error::FailedPrecondition(_))));
        rb.push(&Rows::plain(&[0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0]).step()).unwrap();
        rb.sample(&mut s, &mut EnvRng::seed_from_u64(0)).unwrap();
        for j in 0..s.batch {
            let k = s.slots[j];
            assert!(k < 7, "slot {k} was never written");
            assert_eq!(
                (s.obs[j], s.next_obs[j], s.actions[j], s.rewards[j]),
                (k as f32, k as f32 + 0.5, k as f32, k as f32)
            );
        }
        for k in 0..7 {
            assert!(s.slots.contains(&k), "slot {k} never drawn in 500 draws");
        }
        let mut wrong = ReplaySample::new(4, 2, 1);
        assert!(matches!(rb.sample(&mut wrong, &mut EnvRng::seed_from_u64(0)), Err(Error::InvalidArgument(_))));
    }

    /// A fresh path in the system's temp folder for test `name`.
    fn temp_file(name: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("ferrogym-replay-{}-{name}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir.join("replay.bin")
    }

    #[test]
    fn a_saved_buffer_loads_back_oldest_first_and_a_smaller_one_keeps_the_newest() {
        let mut rb = ReplayBuffer::new(4, 1, 1);
        // Six pushes into four slots: the ring holds 2, 3, 4, 5 with 4 and 5 in slots 0 and 1.
        rb.push(&Rows::plain(&[0.0, 1.0, 2.0]).step()).unwrap();
        let mut ended = Rows::plain(&[3.0, 4.0, 5.0]);
        ended.terminated[1] = true;
        ended.has_final[1] = true;
        ended.final_obs[1] = 9.0;
        rb.push(&ended.step()).unwrap();
        assert_eq!(rb.obs, [4.0, 5.0, 2.0, 3.0]);
        let path = temp_file("roundtrip");
        rb.save(&path, 1234).unwrap();

        let (back, steps) = ReplayBuffer::load(&path, 10, 100, 1, 1).unwrap();
        assert_eq!((steps, back.len(), back.capacity(), back.next), (1234, 4, 10, 4));
        assert_eq!(back.obs[..4], [2.0, 3.0, 4.0, 5.0], "oldest first");
        assert_eq!(back.next_obs[..4], [2.5, 3.5, 9.0, 5.5], "the final observation where 4's episode ended");
        assert_eq!((&back.actions[..4], &back.rewards[..4]), (&[2.0, 3.0, 4.0, 5.0][..], &[2.0, 3.0, 4.0, 5.0][..]));
        assert_eq!(back.terminated[..4], [false, false, true, false]);
        assert_eq!(back.truncated[..4], [false; 4]);

        let (small, _) = ReplayBuffer::load(&path, 3, 100, 1, 1).unwrap();
        assert_eq!((small.len(), small.next), (3, 0));
        assert_eq!(small.obs, [3.0, 4.0, 5.0], "the newest three");
        std::fs::remove_dir_all(path.parent().unwrap()).unwrap();
    }

    #[test]
    fn a_replay_file_of_other_sizes_or_cut_short_or_not_one_is_refused() {
        let mut rb = ReplayBuffer::new(8, 2, 1);
        let mut rows = Rows::plain(&[1.0, 2.0]);
        rows.obs = vec![1.0; 4];
        rows.next_obs = vec![2.0; 4];
        rows.final_obs = vec![0.0; 4];
        rb.push(&rows.step()).unwrap();
        let path = temp_file("refused");
        rb.save(&path, 2).unwrap();
        let err = ReplayBuffer::load(&path, 8, 0, 3, 1).err().unwrap();
        assert!(matches!(err, Error::InvalidArgument(ref m) if m.contains("observations of 2")), "{err}");
        let bytes = std::fs::read(&path).unwrap();
        std::fs::write(&path, &bytes[..bytes.len() - 1]).unwrap();
        let err = ReplayBuffer::load(&path, 8, 0, 2, 1).err().unwrap();
        assert!(matches!(err, Error::InvalidArgument(ref m) if m.contains("bytes")), "{err}");
        std::fs::write(&path, b"not a replay file at all, just text").unwrap();
        let err = ReplayBuffer::load(&path, 8, 0, 2, 1).err().unwrap();
        assert!(matches!(err, Error::InvalidArgument(ref m) if m.contains("not a ferrogym replay file")), "{err}");
        std::fs::write(&path, b"FGR").unwrap();
        assert!(matches!(ReplayBuffer::load(&path, 8, 0, 2, 1), Err(Error::Io { .. })));
        std::fs::remove_dir_all(path.parent().unwrap()).unwrap();
    }

    #[test]
    fn seeded_sampling_is_deterministic() {
        let mut rb = ReplayBuffer::new(50, 1, 1);
        let values: Vec<f32> = (0..50).map(|k| k as f32).collect();
        rb.push(&Rows::plain(&values).step()).unwrap();
        let draw = |seed| {
            let mut s = ReplaySample::new(32, 1, 1);
            rb.sample(&mut s, &mut EnvRng::seed_from_u64(seed)).unwrap();
            s
        };
        assert_eq!(draw(7), draw(7));
        assert_ne!(draw(7).slots, draw(8).slots);
    }
}
