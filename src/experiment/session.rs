//! One training session's lifecycle over a run folder, whichever trainer runs it: [`start`] a
//! fresh run (run.json written once the batch is built) or [`resume`] one from its checkpoint,
//! then [`train`] it to the end — iterations, a checkpoint and learning_curve.png every
//! `checkpoint_every` rollouts, the final policy, summary.json — telling a [`TrainEvent`]
//! callback what happens (the command line draws its progress bar from them).
//!
//! [`Session`] is the contract both trainers meet: the on-policy [`Trainer`] (PPO, A2C, ACKTR,
//! TRPO) and the off-policy [`OffPolicyTrainer`] (DDPG, TD3, SAC).

use std::path::{Path, PathBuf};

use anyhow::Context;

use super::curves::plot_run;
use crate::agent::lifecycle::RunLife;
use crate::agent::net::NetSpec;
use crate::agent::offpolicy::OffPolicyTrainer;
use crate::agent::run_dir::{IterationMetrics, ReachedTarget, Summary};
use crate::agent::trainer::Trainer;
use crate::agent::{RunDir, RunInfo, TrainConfig};
use crate::batch::{AutoresetMode, Batch, BatchOptions};
use crate::envs::EnvContext;

/// A run being trained: its lifecycle ([`RunLife`]: description, counters) and what its learner
/// does each iteration.
pub trait Session {
    /// The run's lifecycle state.
    fn life(&self) -> &RunLife;
    /// One iteration (a rollout and its updates).
    ///
    /// # Errors
    /// Batch or libtorch errors, a non-finite loss.
    fn iterate(&mut self) -> crate::Result<IterationMetrics>;
    /// Writes a checkpoint.
    ///
    /// # Errors
    /// I/O errors.
    fn save_checkpoint(&self) -> crate::Result<()>;
    /// Writes the final policy.
    ///
    /// # Errors
    /// I/O errors.
    fn save_policy(&self) -> crate::Result<()>;
    /// Writes the replay buffer for a run that continues this one; on-policy runs keep none,
    /// and write nothing.
    ///
    /// # Errors
    /// I/O errors.
    fn save_replay(&self) -> crate::Result<()> {
        Ok(())
    }
    /// The run's description.
    fn info(&self) -> &RunInfo {
        &self.life().info
    }
    /// Iterations done.
    fn iteration(&self) -> u64 {
        self.life().iteration
    }
    /// Env steps done.
    fn global_step(&self) -> u64 {
        self.life().global_step
    }
    /// Iterations in the run.
    fn total_iterations(&self) -> u64 {
        self.life().total_iterations()
    }
}

impl Session for Trainer {
    fn life(&self) -> &RunLife {
        &self.life
    }
    fn iterate(&mut self) -> crate::Result<IterationMetrics> {
        Trainer::iterate(self)
    }
    fn save_checkpoint(&self) -> crate::Result<()> {
        Trainer::save_checkpoint(self)
    }
    fn save_policy(&self) -> crate::Result<()> {
        Trainer::save_policy(self)
    }
}

impl Session for OffPolicyTrainer {
    fn life(&self) -> &RunLife {
        &self.life
    }
    fn iterate(&mut self) -> crate::Result<IterationMetrics> {
        OffPolicyTrainer::iterate(self)
    }
    fn save_checkpoint(&self) -> crate::Result<()> {
        OffPolicyTrainer::save_checkpoint(self)
    }
    fn save_policy(&self) -> crate::Result<()> {
        OffPolicyTrainer::save_policy(self)
    }
    fn save_replay(&self) -> crate::Result<()> {
        OffPolicyTrainer::save_replay(self)
    }
}

/// A fresh training run.
#[derive(Clone, Debug)]
pub struct TrainRequest {
    /// Registered env id.
    pub env: String,
    /// The env's config.
    pub env_config: serde_json::Value,
    /// The trainer's config.
    pub train: TrainConfig,
    /// Seed of the run (envs, networks, sampling).
    pub seed: u64,
    /// Models directory the `mjcf` env may load from.
    pub models_dir: PathBuf,
    /// Start from another run's policy (on-policy) or networks and replay buffer (off-policy).
    pub init_from: Option<PathBuf>,
}

/// What [`train`] does besides training.
#[derive(Clone, Copy, Debug, Default)]
pub struct TrainOptions {
    /// Report when the mean episodic return first reaches this level.
    pub target_return: Option<f64>,
    /// Write the replay buffer at the end (off-policy learners), for a run that continues this one.
    pub save_replay: bool,
}

/// What [`train`] tells its caller on the way.
pub enum TrainEvent<'a> {
    /// Training begins (or continues): the run, its total env steps, the steps already done.
    Started {
        /// The run's description.
        info: &'a RunInfo,
        /// Env steps the run will have done at the end.
        total_steps: u64,
        /// Env steps done before this call.
        global_step: u64,
    },
    /// An iteration ended.
    Iteration(&'a IterationMetrics),
    /// The mean episodic return reached the target for the first time.
    Reached {
        /// When.
        at: ReachedTarget,
        /// The mean return then.
        mean_return: f64,
        /// The target.
        level: f64,
    },
    /// A checkpoint (and learning_curve.png) was written after this iteration.
    Checkpoint(&'a IterationMetrics),
    /// The final policy is written (summary.json follows).
    Finished,
}

/// A finished session: its description, its last iteration's metrics, when it reached the target.
#[derive(Clone, Debug)]
pub struct Trained {
    /// The run's description.
    pub info: RunInfo,
    /// The last iteration's metrics (the default when the run had finished already).
    pub last: IterationMetrics,
    /// When the mean return first reached the target, if it did in this call.
    pub reached: Option<ReachedTarget>,
}

/// The run's batch: its env and env config, the trainer's envs and threads, same-step autoreset.
fn make_batch(info: &RunInfo, models_dir: &Path) -> anyhow::Result<Batch> {
    let ctx = EnvContext::new(models_dir);
    let options = BatchOptions { threads: info.train.threads, autoreset: AutoresetMode::SameStep };
    let batch = Batch::new(&ctx, &info.env, &info.env_config, info.train.num_envs, options)?;
    if batch.spec().pixels.is_some() {
        anyhow::bail!(
            "the in-process learners take the f32 state observation (multi-layer perceptrons); \
             drop obs_mode from the env config, or train from pixels through the Python client \
             (e.g. Stable-Baselines3's CnnPolicy on gym.make(..., obs_mode=\"pixels\"))"
        );
    }
    Ok(batch)
}

/// A fresh run in `dir`, run.json written once the batch is built.
///
/// # Errors
/// `dir` already holds a run; env, batch, trainer or I/O errors; `init_from` unusable.
pub fn start(dir: &Path, req: &TrainRequest) -> anyhow::Result<Box<dyn Session>> {
    anyhow::ensure!(
        !RunDir::new(dir).holds_run(),
        "{} already holds a run; pass --resume to continue it or choose another --out",
        dir.display()
    );
    let mut info = RunInfo {
        env: req.env.clone(),
        env_config: req.env_config.clone(),
        net: NetSpec::new(&req.train, 0, 0),
        train: req.train.clone(),
        seed: req.seed,
        action_low: Vec::new(),
        action_high: Vec::new(),
        optimal_episode_return: None,
        version: env!("CARGO_PKG_VERSION").to_string(),
        mujoco_library: Some(crate::mujoco::library::loaded_name()),
    };
    let batch = make_batch(&info, &req.models_dir)?;
    let spec = batch.spec();
    info.net = NetSpec::new(&info.train, spec.observation.size(), spec.action.size());
    info.action_low = spec.action.low.clone();
    info.action_high = spec.action.high.clone();
    info.optimal_episode_return = spec.reward_max_per_step.map(|r| r * f64::from(spec.max_episode_steps));
    let run = RunDir::create(dir, &info).with_context(|| format!("creating {}", dir.display()))?;
    if info.train.algo().is_off_policy() {
        let mut t = OffPolicyTrainer::new(run, info, batch)?;
        if let Some(src) = &req.init_from {
            t.init_from(src)?;
        }
        return Ok(Box::new(t));
    }
    let mut t = Trainer::new(run, info, batch)?;
    if let Some(src) = &req.init_from {
        t.init_from(src)?;
    }
    Ok(Box::new(t))
}

/// The run in `dir` continued from its checkpoint; `total_steps` may extend it. Its own configs
/// and seed apply. A run resumed on another MuJoCo library records both and warns.
///
/// # Errors
/// No run or checkpoint in `dir`; env, batch, trainer or I/O errors.
pub fn resume(dir: &Path, models_dir: &Path, total_steps: Option<u64>) -> anyhow::Result<Box<dyn Session>> {
    let run = RunDir::new(dir);
    let mut info = run.read_info()?;
    if let Some(n) = total_steps {
        info.train.total_steps = n;
    }
    let library = crate::mujoco::library::loaded_name();
    if info.note_mujoco_library(&library) {
        tracing::warn!(
            "resuming {} on the {library} MuJoCo library; it ran on another before (run.json: mujoco_library {:?}): \
             where the two round differently the run is no longer bit-reproducible from its seed (official and \
             debian agreed bit for bit on every model measured in results/mujoco-libraries; a custom build need not)",
            dir.display(),
            info.mujoco_library.as_deref().unwrap_or("")
        );
    }
    run.write_info(&info)?;
    let batch = make_batch(&info, models_dir)?;
    if info.train.algo().is_off_policy() {
        return Ok(Box::new(OffPolicyTrainer::resume(run, info, batch)?));
    }
    Ok(Box::new(Trainer::resume(run, info, batch)?))
}

/// Trains the session in `dir` to its end: a checkpoint and learning_curve.png every
/// `checkpoint_every` iterations and after the last, then the final policy (and the replay
/// buffer when asked) and summary.json.
///
/// # Errors
/// The session's errors, I/O errors.
pub fn train(
    session: &mut dyn Session,
    dir: &Path,
    options: TrainOptions,
    events: &mut dyn FnMut(TrainEvent<'_>),
) -> anyhow::Result<Trained> {
    let run = RunDir::new(dir);
    let info = session.info().clone();
    let total = session.total_iterations();
    let total_steps = total * info.train.rollout_size() as u64;
    events(TrainEvent::Started { info: &info, total_steps, global_step: session.global_step() });
    let mut last = IterationMetrics::default();
    let mut reached: Option<ReachedTarget> = None;
    while session.iteration() < total {
        let m = session.iterate()?;
        if let (Some(level), None) = (options.target_return, reached) {
            if m.mean_return >= level {
                let at = ReachedTarget { global_step: m.global_step, wall_s: m.time_s };
                reached = Some(at);
                events(TrainEvent::Reached { at, mean_return: m.mean_return, level });
            }
        }
        events(TrainEvent::Iteration(&m));
        if m.iteration % info.train.checkpoint_every as u64 == 0 || m.iteration == total {
            session.save_checkpoint()?;
            plot_run(&run, &info)?;
            events(TrainEvent::Checkpoint(&m));
        }
        last = m;
    }
    session.save_policy()?;
    if options.save_replay {
        session.save_replay()?;
    }
    events(TrainEvent::Finished);
    run.write_summary(&Summary::new(&info, &last, options.target_return, reached))?;
    Ok(Trained { info, last, reached })
}
