//! The off-policy training loop (DDPG, TD3, SAC, after CleanRL's ddpg_, td3_ and
//! sac_continuous_action) over the batch engine in same-step autoreset mode, so that an
//! episode's final observation is at hand for its last transition. The learners are behind
//! [`OffPolicyLearner`]. Each [`OffPolicyTrainer::iterate`] runs `n_steps` batch steps; at every
//! one it
//! 1. acts: uniform random actions within the bounds while the run has done fewer than
//!    `learning_starts` env steps, then the learner's exploring actions (SAC: sampled from the
//!    squashed Gaussian; DDPG/TD3: μ(s) plus Gaussian noise, clipped to the bounds);
//! 2. steps the batch and pushes the `num_envs` transitions into the replay buffer (s′ the final
//!    observation where an episode ended; both end flags kept, so truncation bootstraps);
//! 3. once the buffer holds `max(learning_starts, batch_size)` transitions, does
//!    `updates_per_step × num_envs` updates (fractions carried to the next step) on uniform
//!    minibatches.
//!
//! It then appends one metrics.csv row (columns as [`IterationMetrics`] documents for SAC and
//! DDPG/TD3) and the finished episodes to episodes.csv, like the on-policy
//! [`super::trainer::Trainer`].
//!
//! Checkpoints hold the actor (the checkpoint's weights file, which is also what `eval` of an
//! unfinished run loads) and the learner's other networks, files `ALGO-ITERATION-PART.safetensors`:
//! SAC's `critic`, `target` (critics) and `alpha` (log α); DDPG's/TD3's `critic`, `target_actor`
//! and `target_critic`. Not checkpointed: the replay buffer, Adam's moments and DDPG's/TD3's
//! count of updates towards the next delayed actor step. A resumed run therefore starts with an
//! empty buffer and makes no update until it has refilled `max(learning_starts, batch_size)`
//! transitions — acting with its policy (or randomly while the run is still before
//! `learning_starts`).
//!
//! **Continuing another run** ([`OffPolicyTrainer::init_from`], e.g. the next stage of a training
//! schedule) takes its networks and, where that run saved it ([`OffPolicyTrainer::save_replay`],
//! replay.bin), its replay buffer and its count of env steps. The warm-up then counts those steps:
//! a run that continues one past `learning_starts` acts with its policy from the first step, and
//! one that brings a full enough buffer updates from the first step, as a single run through all
//! the stages would. Without a saved buffer it refills its own before updating.
//!
//! The replay buffer's capacity is `min(buffer_size, total_steps)`, plus the transitions brought
//! from the run it continues: a short run does not allocate CleanRL's million slots.

use std::time::Instant;

use rand::{Rng, SeedableRng};

use super::lifecycle::RunLife;
use super::net::{copy_into, tensor2};
use super::normalize::{RewardScaler, RunningMeanStd};
use super::offpolicy_learner::{LossSums, OffPolicyLearner};
use super::replay::{BatchStep, ReplayBuffer, ReplaySample, REPLAY_FILE};
use super::run_dir::metrics::from_legacy;
use super::run_dir::{CheckpointState, EpisodeRow, IterationMetrics, PolicyFile, RunDir, RunInfo};
use crate::batch::Batch;
use crate::rng::EnvRng;
use crate::{Error, Result};

/// An off-policy (DDPG, TD3 or SAC) run in progress.
pub struct OffPolicyTrainer {
    /// The run's lifecycle: description, folder, batch, counters (an iteration is `n_steps`
    /// batch steps), episodes, time split.
    pub life: RunLife,
    learner: OffPolicyLearner,
    replay: ReplayBuffer,
    sample: ReplaySample,
    /// Draws the random actions and the minibatches.
    rng: EnvRng,
    /// Observations the next step acts on [N, O].
    obs: Vec<f32>,
    /// Actions of the step [N, A].
    actions: Vec<f32>,
    /// Episodes finished in the current iteration.
    finished: Vec<EpisodeRow>,
    /// Updates owed (the fraction of `updates_per_step × num_envs` carried over).
    update_credit: f64,
    /// Env steps the learner took in the runs this one continues (see the module docs).
    prior_steps: u64,
}

impl OffPolicyTrainer {
    /// A fresh off-policy run in `run` (whose run.json holds `info`) on `batch`, which must be in
    /// same-step autoreset mode: seeds libtorch and the trainer's generator with the run's seed,
    /// builds the networks and the replay buffer, resets the batch with the seed.
    ///
    /// # Errors
    /// A batch in another autoreset mode or with unbounded actions, an on-policy `algo`; batch
    /// errors on reset.
    pub fn new(run: RunDir, info: RunInfo, batch: Batch) -> Result<OffPolicyTrainer> {
        let mut life = RunLife::start(run, info, batch)?;
        let (cfg, batch) = (&life.info.train, &mut life.batch);
        let (n, spec) = (batch.num_envs(), batch.spec());
        let (o, a) = (spec.observation.size(), spec.action.size());
        let learner = OffPolicyLearner::new(cfg, o, &spec.action.low, &spec.action.high)?;
        let r = cfg.learner.replay().expect("OffPolicyLearner::new refuses the on-policy learners");
        let capacity = r.buffer_size.min(usize::try_from(cfg.total_steps).unwrap_or(usize::MAX)).max(1);
        let replay = ReplayBuffer::new(capacity, o, a);
        let sample = ReplaySample::new(r.batch_size, o, a);
        let obs = batch.reset(None, Some(life.info.seed))?.obs[..n * o].to_vec();
        Ok(OffPolicyTrainer {
            rng: EnvRng::seed_from_u64(life.info.seed),
            life,
            learner,
            replay,
            sample,
            obs,
            actions: vec![0.0; n * a],
            finished: Vec::with_capacity(n),
            update_credit: 0.0,
            prior_steps: 0,
        })
    }

    /// Continues the run in `run` from its checkpoint (dropping the CSV rows written after it):
    /// the actor, the learner's other networks, the counters. The envs start fresh episodes (seeded
    /// with seed + 1 000 003 × iteration); the replay buffer starts empty (see the module docs).
    ///
    /// # Errors
    /// Missing or unreadable checkpoint files, a batch that does not match the run's networks.
    pub fn resume(run: RunDir, info: RunInfo, batch: Batch) -> Result<OffPolicyTrainer> {
        let state = run.resume_point()?;
        let mut t = OffPolicyTrainer::new(run, info, batch)?;
        let own = t.life.run.clone();
        t.load_networks(&own, &state)?;
        t.prior_steps = state.prior_steps;
        let n = t.obs.len();
        let (seed, obs) = t.life.restore(&state, n)?;
        t.obs.copy_from_slice(obs);
        t.rng = EnvRng::seed_from_u64(seed);
        Ok(t)
    }

    /// Starts from another run's last checkpoint: the actor and every other network of the
    /// learner (critics, their targets, SAC's temperature), and its env steps and replay buffer
    /// where it saved one (replay.bin, see [`OffPolicyTrainer::save_replay`] and the module docs).
    /// E.g. the next stage of a training schedule, or a capsule policy moving to a new stomach.
    ///
    /// # Errors
    /// The source is another learner, has other network shapes, has no checkpoint, or its
    /// replay.bin cannot be read or holds other sizes.
    pub fn init_from(&mut self, run: &std::path::Path) -> Result<()> {
        let source = RunDir::new(run);
        let info = source.read_info()?;
        let (theirs, ours) = (info.train.algo(), self.life.info.train.algo());
        if theirs != ours {
            return Err(Error::InvalidArgument(format!(
                "{} is a {} run; a {} run starts only from another {} run",
                run.display(),
                theirs.name(),
                ours.name(),
                ours.name()
            )));
        }
        if info.net != self.life.info.net {
            return Err(Error::InvalidArgument(format!(
                "{} has networks of shape {:?}, this run needs {:?}",
                run.display(),
                info.net,
                self.life.info.net
            )));
        }
        let state = source.read_checkpoint()?;
        self.load_networks(&source, &state)?;
        let file = run.join(REPLAY_FILE);
        self.prior_steps = state.prior_steps + state.global_step;
        if file.is_file() {
            let cfg = &self.life.info.train;
            let own = usize::try_from(cfg.total_steps).unwrap_or(usize::MAX);
            let (o, a) = (self.replay.obs_dim(), self.replay.act_dim());
            let buffer_size = cfg.learner.replay().expect("a replay learner").buffer_size;
            let (replay, steps) = ReplayBuffer::load(&file, buffer_size, own, o, a)?;
            self.replay = replay;
            self.prior_steps = steps;
        }
        Ok(())
    }

    /// Writes the replay buffer to replay.bin in the run folder, with the env steps the learner
    /// has taken (this run's and those it continues), for a run that continues this one
    /// ([`OffPolicyTrainer::init_from`]). Not a checkpoint: a resumed run does not read it.
    ///
    /// # Errors
    /// I/O.
    pub fn save_replay(&self) -> Result<()> {
        self.replay.save(&self.life.run.path().join(REPLAY_FILE), self.prior_steps + self.life.global_step)
    }

    /// Loads the actor and the learner's other networks of checkpoint `state` in `from`.
    fn load_networks(&mut self, from: &RunDir, state: &CheckpointState) -> Result<()> {
        from.load_weights(self.learner.actor_vs_mut(), &state.weights)?;
        let algo = self.life.info.train.algo().name();
        for (part, vs) in self.learner.parts_mut() {
            from.load_weights(vs, &part_file(algo, state.iteration, part))?;
        }
        Ok(())
    }

    /// Iterations the run will do in total.
    pub fn total_iterations(&self) -> u64 {
        self.life.info.train.iterations()
    }

    /// `n_steps` batch steps with their updates (see the module docs); appends the finished
    /// episodes to episodes.csv and the returned metrics to metrics.csv.
    ///
    /// # Errors
    /// Batch errors, non-finite rewards or losses, I/O.
    pub fn iterate(&mut self) -> Result<IterationMetrics> {
        let start = self.life.begin();
        let cfg = self.life.info.train.clone();
        let r = cfg.learner.replay().expect("a replay learner");
        let n = self.life.batch.num_envs();
        let obs_dim = self.obs.len() / n;
        let act_dim = self.actions.len() / n;
        let mut stats = LossSums::default();
        self.finished.clear();
        let mut steps = 0usize;
        for _ in 0..cfg.n_steps {
            let t0 = Instant::now();
            if self.prior_steps + self.life.global_step < r.learning_starts {
                let (low, high) = (&self.life.info.action_low, &self.life.info.action_high);
                for (j, dst) in self.actions.iter_mut().enumerate() {
                    *dst = self.rng.gen_range(low[j % act_dim]..high[j % act_dim]);
                }
            } else {
                let actions = self.learner.act(&tensor2(&self.obs, n, obs_dim));
                copy_into(&actions, &mut self.actions);
            }
            self.life.timings.act += t0.elapsed().as_secs_f64();
            let t1 = Instant::now();
            let out = self.life.batch.step(&self.actions)?;
            self.life.timings.sim += t1.elapsed().as_secs_f64();
            let t2 = Instant::now();
            if out.reward[..n].iter().any(|r| !r.is_finite()) {
                let env = &self.life.info.env;
                return Err(Error::Internal(format!("non-finite reward from {env} at step {}", self.life.global_step)));
            }
            self.replay.push(&BatchStep::from_output(&self.obs, &self.actions, out))?;
            self.life.global_step += n as u64;
            steps += n;
            for i in 0..n {
                if out.terminated[i] || out.truncated[i] {
                    self.finished.push(EpisodeRow {
                        global_step: self.life.global_step,
                        env: i as u32,
                        episode_return: out.episode_return[i],
                        length: out.episode_length[i],
                    });
                }
            }
            self.obs.copy_from_slice(&out.obs[..n * obs_dim]);
            self.life.timings.act += t2.elapsed().as_secs_f64();
            if self.replay.len() as u64 >= r.learning_starts.max(r.batch_size as u64) {
                let t3 = Instant::now();
                self.update_credit += r.updates_per_step * n as f64;
                while self.update_credit >= 1.0 {
                    self.update_credit -= 1.0;
                    self.replay.sample(&mut self.sample, &mut self.rng)?;
                    stats.add(&self.learner.update(&self.sample)?);
                }
                self.life.timings.learn += t3.elapsed().as_secs_f64();
            }
        }
        self.life.episodes.record(&self.finished);
        let scalars = from_legacy(cfg.algo(), stats.mean().columns());
        self.life.finish(start, steps, r.policy_lr, scalars, &self.finished)
    }

    /// Writes the learner's networks besides the actor, then the actor and checkpoint.json (see
    /// [`RunDir::save_checkpoint`]), then removes older checkpoints' network files.
    ///
    /// # Errors
    /// I/O and libtorch errors.
    pub fn save_checkpoint(&self) -> Result<()> {
        let algo = self.life.info.train.algo().name();
        for (part, vs) in self.learner.parts() {
            self.life.run.save_weights(vs, &part_file(algo, self.life.iteration, part))?;
        }
        let cfg = &self.life.info.train;
        let (n, o) = (self.life.batch.num_envs(), self.obs.len() / self.life.batch.num_envs());
        let state = self.life.checkpoint(RunningMeanStd::new(o), RewardScaler::new(n, cfg.gamma), self.prior_steps);
        self.life.run.save_checkpoint(self.learner.actor_vs(), &state)?;
        let (prefix, keep) = (format!("{algo}-"), format!("{algo}-{}-", self.life.iteration));
        let dir = self.life.run.path();
        for entry in std::fs::read_dir(dir)
            .map_err(|source| Error::Io { context: format!("listing {}", dir.display()), source })?
            .flatten()
        {
            let name = entry.file_name().to_string_lossy().to_string();
            if name.starts_with(&prefix) && name.ends_with(".safetensors") && !name.starts_with(&keep) {
                let _ = std::fs::remove_file(entry.path());
            }
        }
        Ok(())
    }

    /// Writes the final policy: the actor as policy.safetensors and policy.json (kind
    /// `squashed_gaussian` for SAC, `deterministic` for DDPG/TD3; no observation statistics).
    ///
    /// # Errors
    /// I/O and libtorch errors.
    pub fn save_policy(&self) -> Result<()> {
        let meta = PolicyFile {
            kind: self.learner.policy_kind(),
            net: self.life.info.net.clone(),
            obs_rms: None,
            obs_clip: self.life.info.train.obs_clip,
            weights: "policy.safetensors".into(),
            global_step: self.life.global_step,
        };
        self.life.run.save_policy(self.learner.actor_vs(), &meta)
    }
}

/// The checkpoint file of `algo`'s network `part` at `iteration`.
fn part_file(algo: &str, iteration: u64, part: &str) -> String {
    format!("{algo}-{iteration}-{part}.safetensors")
}
