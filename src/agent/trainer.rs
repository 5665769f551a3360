//! A training run in progress: the batch (same-step autoreset), the rollout storage, the
//! learner, the running normalisers and the run's counters. Each [`Trainer::iterate`] collects
//! one rollout, bootstraps it, updates the networks and appends its rows to the run folder;
//! checkpoints and the final policy are written when asked.

use std::collections::VecDeque;
use std::path::Path;
use std::time::Instant;

use super::learner::Learner;
use super::normalize::Normalizers;
use super::rollout::Rollout;
use super::run_dir::metrics::from_legacy;
use super::run_dir::{CheckpointState, EpisodeRow, IterationMetrics, PolicyFile, PolicyKind, RunDir, RunInfo};
use super::timings::Timings;
use crate::batch::{AutoresetMode, Batch};
use crate::{Error, Result};

/// Finished episodes: how many, and the last `window` of them for the running means (shared
/// with the off-policy trainer).
pub(super) struct EpisodeStats {
    /// Episodes finished.
    pub(super) finished: u64,
    /// The last `window` episodes' returns and lengths.
    pub(super) recent: VecDeque<(f64, u32)>,
    window: usize,
}

impl EpisodeStats {
    pub(super) fn new(window: usize, finished: u64, recent: &[(f64, u32)]) -> EpisodeStats {
        let mut deque = VecDeque::with_capacity(window + 1);
        deque.extend(recent.iter().copied());
        EpisodeStats { finished, recent: deque, window }
    }

    pub(super) fn record(&mut self, rows: &[EpisodeRow]) {
        for row in rows {
            self.finished += 1;
            self.recent.push_back((row.episode_return, row.length));
            if self.recent.len() > self.window {
                self.recent.pop_front();
            }
        }
    }

    /// Mean return of the recent episodes (NaN before the first).
    pub(super) fn mean_return(&self) -> f64 {
        if self.recent.is_empty() {
            return f64::NAN;
        }
        self.recent.iter().map(|r| r.0).sum::<f64>() / self.recent.len() as f64
    }

    /// Mean length of the recent episodes (NaN before the first).
    pub(super) fn mean_length(&self) -> f64 {
        if self.recent.is_empty() {
            return f64::NAN;
        }
        self.recent.iter().map(|r| f64::from(r.1)).sum::<f64>() / self.recent.len() as f64
    }
}

/// A run in progress.
pub struct Trainer {
    /// The run's description.
    pub info: RunInfo,
    /// Rollouts done.
    pub iteration: u64,
    /// Env steps done.
    pub global_step: u64,
    run: RunDir,
    batch: Batch,
    rollout: Rollout,
    learner: Learner,
    norm: Normalizers,
    episodes: EpisodeStats,
    timings: Timings,
}

impl Trainer {
    /// A fresh run in `run` (whose run.json holds `info`) on `batch`, which must be in
    /// same-step autoreset mode: seeds libtorch with the run's seed, builds the networks, resets
    /// the batch with the seed and folds its first observations into the statistics.
    ///
    /// # Errors
    /// A batch in another autoreset mode; batch errors on reset.
    pub fn new(run: RunDir, info: RunInfo, mut batch: Batch) -> Result<Trainer> {
        let cfg = &info.train;
        if batch.autoreset() != AutoresetMode::SameStep {
            return Err(Error::InvalidArgument("the trainer needs a same-step autoreset batch".into()));
        }
        if cfg.algo.is_off_policy() {
            let algo = cfg.algo.name();
            return Err(Error::InvalidArgument(format!("{algo} trains with agent::offpolicy::OffPolicyTrainer")));
        }
        tch::manual_seed(info.seed as i64);
        let threads = if cfg.torch_threads == 0 { crate::sysinfo::available_cores() } else { cfg.torch_threads };
        tch::set_num_threads(threads as i32);
        let (n, spec) = (batch.num_envs(), batch.spec());
        let o = spec.observation.size();
        let learner = Learner::new(cfg, o, spec.action.size())?;
        let mut rollout = Rollout::new(n, cfg.n_steps, o, &spec.action.low, &spec.action.high);
        let mut norm = Normalizers::new(cfg, o, n);
        let obs = &batch.reset(None, Some(info.seed))?.obs[..n * o];
        rollout.start(obs);
        norm.observe(obs);
        Ok(Trainer {
            episodes: EpisodeStats::new(cfg.return_window, 0, &[]),
            info,
            iteration: 0,
            global_step: 0,
            run,
            batch,
            rollout,
            learner,
            norm,
            timings: Timings::default(),
        })
    }

    /// Continues the run in `run` from its checkpoint (dropping the CSV rows written after it):
    /// weights, normaliser statistics, counters. The envs start fresh episodes (seeded with
    /// seed + 1 000 003 × iteration) and Adam's moment estimates restart from zero (libtorch's
    /// optimizer state is not saved by tch).
    ///
    /// # Errors
    /// Missing or unreadable checkpoint files, a batch that does not match the run's network.
    pub fn resume(run: RunDir, info: RunInfo, batch: Batch) -> Result<Trainer> {
        let state = run.resume_point()?;
        let mut t = Trainer::new(run, info, batch)?;
        t.run.load_weights(&mut t.learner.net.vs, &state.weights)?;
        t.norm.obs = state.obs_rms;
        t.norm.reward = state.reward_scaler;
        t.iteration = state.iteration;
        t.global_step = state.global_step;
        t.episodes = EpisodeStats::new(t.info.train.return_window, state.episodes, &state.recent);
        t.timings = state.timings;
        tch::manual_seed((t.info.seed ^ (state.iteration << 20)) as i64);
        let n = t.batch.num_envs() * t.rollout.obs_dim();
        let obs = &t.batch.reset(None, Some(t.info.seed.wrapping_add(state.iteration * 1_000_003)))?.obs[..n];
        t.rollout.start(obs);
        Ok(t)
    }

    /// Starts from another run's final policy (weights and observation statistics), e.g. to
    /// adapt a trained capsule policy to a new stomach.
    ///
    /// # Errors
    /// The run has no policy, or its network's shape differs.
    pub fn init_from(&mut self, run: &Path) -> Result<()> {
        let source = RunDir::new(run);
        let file = source.read_policy()?;
        if &file.net != self.learner.net.spec() {
            return Err(Error::InvalidArgument(format!(
                "{} has a network of shape {:?}, this run needs {:?}",
                run.display(),
                file.net,
                self.learner.net.spec()
            )));
        }
        source.load_weights(&mut self.learner.net.vs, &file.weights)?;
        if let Some(rms) = file.obs_rms {
            self.norm.obs = rms;
        }
        Ok(())
    }

    /// Rollouts the run will do in total.
    pub fn total_iterations(&self) -> u64 {
        self.info.train.iterations()
    }

    /// The learning rate of the next update: annealed linearly to 0 over the run, or constant.
    fn learning_rate(&self) -> f64 {
        let cfg = &self.info.train;
        if cfg.anneal_lr {
            cfg.learning_rate * (1.0 - self.iteration as f64 / self.total_iterations() as f64).max(0.0)
        } else {
            cfg.learning_rate
        }
    }

    /// One rollout of `n_steps` per env and one update; appends the finished episodes to
    /// episodes.csv and the returned metrics to metrics.csv.
    ///
    /// # Errors
    /// Batch errors (e.g. an env that cannot be built), non-finite rewards or losses, I/O.
    pub fn iterate(&mut self) -> Result<IterationMetrics> {
        let start = Instant::now();
        let before = self.timings;
        let lr = self.learning_rate();
        self.learner.set_learning_rate(lr);
        self.rollout.collect(
            &mut self.batch,
            &self.learner.net,
            &mut self.norm,
            self.global_step,
            &mut self.timings,
        )?;
        self.episodes.record(self.rollout.episodes());
        self.global_step = self.rollout.end_step();
        let learn_start = Instant::now();
        self.rollout.bootstrap(&self.learner.net, &self.norm, self.info.train.gamma, self.info.train.gae_lambda);
        let stats = self.learner.update(&self.rollout)?;
        self.timings.learn += learn_start.elapsed().as_secs_f64();
        let elapsed = start.elapsed().as_secs_f64();
        let parts =
            (self.timings.sim - before.sim) + (self.timings.act - before.act) + (self.timings.learn - before.learn);
        self.timings.other += (elapsed - parts).max(0.0);
        self.iteration += 1;
        let metrics = IterationMetrics {
            iteration: self.iteration,
            global_step: self.global_step,
            time_s: self.timings.total(),
            steps_per_s: self.rollout.len() as f64 / elapsed,
            episodes: self.episodes.finished,
            mean_return: self.episodes.mean_return(),
            mean_length: self.episodes.mean_length(),
            learning_rate: lr,
            sim_s: self.timings.sim,
            act_s: self.timings.act,
            learn_s: self.timings.learn,
            learner: from_legacy(self.info.train.algo, stats.columns()),
        };
        self.run.append_episodes(self.rollout.episodes())?;
        self.run.append_metrics(&metrics)?;
        Ok(metrics)
    }

    /// Writes the weights and checkpoint.json (see [`RunDir::save_checkpoint`]).
    ///
    /// # Errors
    /// I/O and libtorch errors.
    pub fn save_checkpoint(&self) -> Result<()> {
        let state = CheckpointState {
            iteration: self.iteration,
            global_step: self.global_step,
            weights: RunDir::checkpoint_weights(self.iteration),
            obs_rms: self.norm.obs.clone(),
            reward_scaler: self.norm.reward.clone(),
            episodes: self.episodes.finished,
            recent: self.episodes.recent.iter().copied().collect(),
            timings: self.timings,
            prior_steps: 0,
        };
        self.run.save_checkpoint(&self.learner.net.vs, &state)
    }

    /// Writes the final policy: policy.safetensors and policy.json (the network's shape and the
    /// observation statistics).
    ///
    /// # Errors
    /// I/O and libtorch errors.
    pub fn save_policy(&self) -> Result<()> {
        let cfg = &self.info.train;
        let meta = PolicyFile {
            kind: PolicyKind::Gaussian,
            net: self.learner.net.spec().clone(),
            obs_rms: cfg.norm_obs.then(|| self.norm.obs.clone()),
            obs_clip: cfg.obs_clip,
            weights: "policy.safetensors".into(),
            global_step: self.global_step,
        };
        self.run.save_policy(&self.learner.net.vs, &meta)
    }
}
