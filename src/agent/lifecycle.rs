//! The run lifecycle both trainers share: the run's description and folder, the batch, the
//! counters, the episode statistics and the time split, and what happens around every learner's
//! own work — seeding libtorch at the start and again on a resume, restoring the counters from a
//! checkpoint, closing an iteration (time split, one metrics.csv row, the finished episodes) and
//! the common part of a checkpoint. The on-policy [`super::trainer::Trainer`] and the off-policy
//! [`super::offpolicy::OffPolicyTrainer`] each hold one [`RunLife`] and add their learner,
//! rollout or replay buffer.

use std::collections::VecDeque;
use std::time::Instant;

use super::normalize::{RewardScaler, RunningMeanStd};
use super::run_dir::{CheckpointState, EpisodeRow, IterationMetrics, RunDir, RunInfo, Scalar};
use super::timings::Timings;
use crate::batch::{AutoresetMode, Batch};
use crate::{Error, Result};

/// Finished episodes: how many, and the last `window` of them for the running means.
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

/// A run's state besides its learner.
pub struct RunLife {
    /// The run's description.
    pub info: RunInfo,
    /// Iterations done.
    pub iteration: u64,
    /// Env steps done.
    pub global_step: u64,
    pub(super) run: RunDir,
    pub(super) batch: Batch,
    pub(super) episodes: EpisodeStats,
    pub(super) timings: Timings,
}

/// Where an iteration started: its clock and the time split then.
pub(super) struct IterationStart {
    clock: Instant,
    before: Timings,
}

impl RunLife {
    /// A fresh run in `run` (whose run.json holds `info`) on `batch`, which must be in same-step
    /// autoreset mode (an episode's final observation is at hand for its last transition):
    /// seeds libtorch with the run's seed and sets its threads. The learner is built after this.
    ///
    /// # Errors
    /// A batch in another autoreset mode.
    pub(super) fn start(run: RunDir, info: RunInfo, batch: Batch) -> Result<RunLife> {
        if batch.autoreset() != AutoresetMode::SameStep {
            return Err(Error::InvalidArgument("the trainer needs a same-step autoreset batch".into()));
        }
        let cfg = &info.train;
        tch::manual_seed(info.seed as i64);
        let threads = if cfg.torch_threads == 0 { crate::sysinfo::available_cores() } else { cfg.torch_threads };
        tch::set_num_threads(threads as i32);
        Ok(RunLife {
            episodes: EpisodeStats::new(cfg.return_window, 0, &[]),
            info,
            iteration: 0,
            global_step: 0,
            run,
            batch,
            timings: Timings::default(),
        })
    }

    /// Takes the counters, episode statistics and time split of the checkpoint a resume starts
    /// from, seeds libtorch for the iterations to come (seed ^ (iteration << 20), returned for
    /// the trainer's own generators), and starts the envs on fresh episodes (seeded seed +
    /// 1 000 003 × iteration); returns the seed and the batch's first observations [N, O].
    ///
    /// # Errors
    /// Batch errors on reset.
    pub(super) fn restore(&mut self, state: &CheckpointState, obs_len: usize) -> Result<(u64, &[f32])> {
        self.iteration = state.iteration;
        self.global_step = state.global_step;
        self.episodes = EpisodeStats::new(self.info.train.return_window, state.episodes, &state.recent);
        self.timings = state.timings;
        let seed = self.info.seed ^ (state.iteration << 20);
        tch::manual_seed(seed as i64);
        let reset_seed = self.info.seed.wrapping_add(state.iteration * 1_000_003);
        Ok((seed, &self.batch.reset(None, Some(reset_seed))?.obs[..obs_len]))
    }

    /// Rollouts (iterations) the run will do in total.
    pub fn total_iterations(&self) -> u64 {
        self.info.train.iterations()
    }

    /// Marks an iteration's start.
    pub(super) fn begin(&self) -> IterationStart {
        IterationStart { clock: Instant::now(), before: self.timings }
    }

    /// Closes an iteration of `steps` env steps (whose finished `episodes` the trainer has
    /// recorded): books the time not spent simulating, acting or learning as other, counts the
    /// iteration, and appends the episodes and its row (the common columns and the learner's
    /// `scalars`) to the run folder.
    ///
    /// # Errors
    /// I/O errors.
    pub(super) fn finish(
        &mut self,
        start: IterationStart,
        steps: usize,
        learning_rate: f64,
        scalars: Vec<Scalar>,
        episodes: &[EpisodeRow],
    ) -> Result<IterationMetrics> {
        let (elapsed, before) = (start.clock.elapsed().as_secs_f64(), start.before);
        let parts =
            (self.timings.sim - before.sim) + (self.timings.act - before.act) + (self.timings.learn - before.learn);
        self.timings.other += (elapsed - parts).max(0.0);
        self.iteration += 1;
        let metrics = IterationMetrics {
            iteration: self.iteration,
            global_step: self.global_step,
            time_s: self.timings.total(),
            steps_per_s: steps as f64 / elapsed,
            episodes: self.episodes.finished,
            mean_return: self.episodes.mean_return(),
            mean_length: self.episodes.mean_length(),
            learning_rate,
            sim_s: self.timings.sim,
            act_s: self.timings.act,
            learn_s: self.timings.learn,
            learner: scalars,
        };
        self.run.append_episodes(episodes)?;
        self.run.append_metrics(&metrics)?;
        Ok(metrics)
    }

    /// The checkpoint of this moment, with the trainer's normalisers and its count of env steps
    /// taken in the runs it continues.
    pub(super) fn checkpoint(
        &self,
        obs_rms: RunningMeanStd,
        reward_scaler: RewardScaler,
        prior_steps: u64,
    ) -> CheckpointState {
        CheckpointState {
            iteration: self.iteration,
            global_step: self.global_step,
            weights: RunDir::checkpoint_weights(self.iteration),
            obs_rms,
            reward_scaler,
            episodes: self.episodes.finished,
            recent: self.episodes.recent.iter().copied().collect(),
            timings: self.timings,
            prior_steps,
        }
    }
}
