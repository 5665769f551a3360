//! An on-policy training run in progress: the run's lifecycle ([`RunLife`]: batch, counters,
//! episodes, time split), the rollout storage, the learner and the running normalisers. Each [`Trainer::iterate`] collects
//! one rollout, bootstraps it, updates the networks and appends its rows to the run folder;
//! checkpoints and the final policy are written when asked.

use std::path::Path;
use std::time::Instant;

use super::config::ActorCriticConfig;
use super::learner::Learner;
use super::lifecycle::RunLife;
use super::normalize::Normalizers;
use super::rollout::Rollout;
use super::run_dir::metrics::from_legacy;
use super::run_dir::{IterationMetrics, PolicyFile, PolicyKind, RunDir, RunInfo};
use crate::batch::Batch;
use crate::{Error, Result};

/// An on-policy run in progress.
pub struct Trainer {
    /// The run's lifecycle: description, folder, batch, counters, episodes, time split.
    pub life: RunLife,
    rollout: Rollout,
    learner: Learner,
    norm: Normalizers,
}

impl Trainer {
    /// A fresh run in `run` (whose run.json holds `info`) on `batch`, which must be in
    /// same-step autoreset mode: seeds libtorch with the run's seed, builds the networks, resets
    /// the batch with the seed and folds its first observations into the statistics.
    ///
    /// # Errors
    /// A batch in another autoreset mode; batch errors on reset.
    pub fn new(run: RunDir, info: RunInfo, batch: Batch) -> Result<Trainer> {
        if info.train.learner.actor_critic().is_none() {
            let algo = info.train.algo().name();
            return Err(Error::InvalidArgument(format!("{algo} trains with agent::offpolicy::OffPolicyTrainer")));
        }
        let mut life = RunLife::start(run, info, batch)?;
        let (cfg, batch) = (&life.info.train, &mut life.batch);
        let (n, spec) = (batch.num_envs(), batch.spec());
        let o = spec.observation.size();
        let learner = Learner::new(cfg, o, spec.action.size())?;
        let mut rollout = Rollout::new(n, cfg.n_steps, o, &spec.action.low, &spec.action.high);
        let mut norm = Normalizers::new(cfg, o, n);
        let obs = &batch.reset(None, Some(life.info.seed))?.obs[..n * o];
        rollout.start(obs);
        norm.observe(obs);
        Ok(Trainer { life, rollout, learner, norm })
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
        t.life.run.load_weights(&mut t.learner.net.vs, &state.weights)?;
        t.norm.obs = state.obs_rms.clone();
        t.norm.reward = state.reward_scaler.clone();
        let n = t.life.batch.num_envs() * t.rollout.obs_dim();
        let (_, obs) = t.life.restore(&state, n)?;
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
        self.life.total_iterations()
    }

    /// The learning rate of the next update: annealed linearly to 0 over the run, or constant.
    fn learning_rate(&self) -> f64 {
        let ac = self.actor_critic();
        if ac.anneal_lr {
            ac.learning_rate * (1.0 - self.life.iteration as f64 / self.total_iterations() as f64).max(0.0)
        } else {
            ac.learning_rate
        }
    }

    /// The on-policy learner's shared settings (there are some: checked by [`Trainer::new`]).
    fn actor_critic(&self) -> &ActorCriticConfig {
        self.life.info.train.learner.actor_critic().expect("an on-policy learner")
    }

    /// One rollout of `n_steps` per env and one update; appends the finished episodes to
    /// episodes.csv and the returned metrics to metrics.csv.
    ///
    /// # Errors
    /// Batch errors (e.g. an env that cannot be built), non-finite rewards or losses, I/O.
    pub fn iterate(&mut self) -> Result<IterationMetrics> {
        let start = self.life.begin();
        let lr = self.learning_rate();
        self.learner.set_learning_rate(lr);
        let life = &mut self.life;
        self.rollout.collect(
            &mut life.batch,
            &self.learner.net,
            &mut self.norm,
            life.global_step,
            &mut life.timings,
        )?;
        life.episodes.record(self.rollout.episodes());
        life.global_step = self.rollout.end_step();
        let learn_start = Instant::now();
        let cfg = &life.info.train;
        let gae_lambda = cfg.learner.actor_critic().expect("an on-policy learner").gae_lambda;
        self.rollout.bootstrap(&self.learner.net, &self.norm, cfg.gamma, gae_lambda);
        let stats = self.learner.update(&self.rollout)?;
        life.timings.learn += learn_start.elapsed().as_secs_f64();
        let scalars = from_legacy(life.info.train.algo(), stats.columns());
        life.finish(start, self.rollout.len(), lr, scalars, self.rollout.episodes())
    }

    /// Writes the weights and checkpoint.json (see [`RunDir::save_checkpoint`]).
    ///
    /// # Errors
    /// I/O and libtorch errors.
    pub fn save_checkpoint(&self) -> Result<()> {
        let state = self.life.checkpoint(self.norm.obs.clone(), self.norm.reward.clone(), 0);
        self.life.run.save_checkpoint(&self.learner.net.vs, &state)
    }

    /// Writes the final policy: policy.safetensors and policy.json (the network's shape and the
    /// observation statistics).
    ///
    /// # Errors
    /// I/O and libtorch errors.
    pub fn save_policy(&self) -> Result<()> {
        let cfg = &self.life.info.train;
        let meta = PolicyFile {
            kind: PolicyKind::Gaussian,
            net: self.learner.net.spec().clone(),
            obs_rms: cfg.norm_obs.then(|| self.norm.obs.clone()),
            obs_clip: cfg.obs_clip,
            weights: "policy.safetensors".into(),
            global_step: self.life.global_step,
        };
        self.life.run.save_policy(&self.learner.net.vs, &meta)
    }
}
