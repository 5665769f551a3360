//! `ferrogym train`: PPO, A2C or SAC on the in-process batch engine, with named presets, a progress
//! bar, metrics.csv (and its TensorBoard event file), learning curves, atomic checkpoints
//! (`--resume`), and `--sessions K` seeds with mean ± std and cumulative regret. The run folder's
//! files are ferrogym::agent::run_dir's; the figures are cli/curves.rs's.

use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::builder::{PossibleValue, PossibleValuesParser};
use clap::{Args, ValueEnum};
use ferrogym::agent::config::set_field;
use ferrogym::agent::net::NetSpec;
use ferrogym::agent::offpolicy::OffPolicyTrainer;
use ferrogym::agent::presets::{self, PRESETS};
use ferrogym::agent::run_dir::{IterationMetrics, ReachedTarget, Summary};
use ferrogym::agent::trainer::Trainer;
use ferrogym::agent::{Algo, RunDir, RunInfo, TrainConfig};
use ferrogym::batch::{AutoresetMode, Batch, BatchOptions};
use ferrogym::envs::EnvContext;
use indicatif::{ProgressBar, ProgressStyle};

use super::common::EnvConfigArgs;
use super::curves::{plot_run, plot_sessions, CurveOptions};

/// Learning rule.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum AlgoArg {
    /// Proximal policy optimisation.
    Ppo,
    /// Advantage actor-critic.
    A2c,
    /// Actor-critic using Kronecker-factored trust region.
    Acktr,
    /// Trust region policy optimisation.
    Trpo,
    /// Deep deterministic policy gradient (off-policy, replay buffer).
    Ddpg,
    /// Twin delayed DDPG (off-policy, replay buffer).
    Td3,
    /// Soft actor-critic (off-policy, replay buffer).
    Sac,
}

/// A run being trained: the on-policy [`Trainer`] or the off-policy [`OffPolicyTrainer`].
trait Session {
    /// The run's description.
    fn info(&self) -> &RunInfo;
    /// Iterations done.
    fn iteration(&self) -> u64;
    /// Env steps done.
    fn global_step(&self) -> u64;
    /// Iterations in the run.
    fn total_iterations(&self) -> u64;
    /// One iteration.
    fn iterate(&mut self) -> ferrogym::Result<IterationMetrics>;
    /// Writes a checkpoint.
    fn save_checkpoint(&self) -> ferrogym::Result<()>;
    /// Writes the final policy.
    fn save_policy(&self) -> ferrogym::Result<()>;
    /// Writes the replay buffer for a run that continues this one (`--save-replay`); on-policy
    /// runs keep none, and write nothing.
    fn save_replay(&self) -> ferrogym::Result<()> {
        Ok(())
    }
}

/// Implements [`Session`] for a trainer type with those methods and fields.
macro_rules! session {
    ($t:ty, replay) => {
        session!($t, fn save_replay(&self) -> ferrogym::Result<()> {
            <$t>::save_replay(self)
        });
    };
    ($t:ty $(, $extra:item)?) => {
        impl Session for $t {
            fn info(&self) -> &RunInfo {
                &self.info
            }
            fn iteration(&self) -> u64 {
                self.iteration
            }
            fn global_step(&self) -> u64 {
                self.global_step
            }
            fn total_iterations(&self) -> u64 {
                <$t>::total_iterations(self)
            }
            fn iterate(&mut self) -> ferrogym::Result<IterationMetrics> {
                <$t>::iterate(self)
            }
            fn save_checkpoint(&self) -> ferrogym::Result<()> {
                <$t>::save_checkpoint(self)
            }
            fn save_policy(&self) -> ferrogym::Result<()> {
                <$t>::save_policy(self)
            }
            $($extra)?
        }
    };
}
session!(Trainer);
session!(OffPolicyTrainer, replay);

/// Arguments of `ferrogym train`.
#[derive(Args, Debug, Clone)]
pub struct TrainArgs {
    /// Registered env id, e.g. panda-reach.
    pub env: String,
    /// Learning rule (the trainer config's `algo` field wins when it sets one).
    #[arg(long, value_enum, default_value_t = AlgoArg::Ppo)]
    pub algo: AlgoArg,
    /// A named trainer config shipped in the repository's presets/ folder (its file says where
    /// every number comes from), applied first: --train-config and --hp override its fields.
    /// `--help` describes each; an unknown name (e.g. `list`) fails listing their names.
    #[arg(long, value_name = "NAME", value_parser = preset_names())]
    pub preset: Option<String>,
    /// Trainer config file (TOML) over the algorithm's defaults and the preset; see
    /// src/agent/config.rs or the README for every field.
    #[arg(long, value_name = "FILE")]
    pub train_config: Option<PathBuf>,
    /// A trainer config field as KEY=VALUE (VALUE a TOML value, else taken as a string), applied
    /// after --train-config, replacing the file's value; repeatable.
    /// Example: --hp learning_rate=1e-4 --hp 'actor_hidden=[300,300,300]'
    #[arg(long = "hp", value_name = "KEY=VALUE")]
    pub hp: Vec<String>,
    /// The env's config.
    #[command(flatten)]
    pub env_config: EnvConfigArgs,
    /// Models directory the `mjcf` env may load from.
    #[arg(long, default_value = "models")]
    pub models_dir: PathBuf,
    /// Shortcut for --hp total_steps=N.
    #[arg(long)]
    pub total_steps: Option<u64>,
    /// Shortcut for --hp num_envs=N.
    #[arg(long)]
    pub num_envs: Option<usize>,
    /// Seed (session k uses SEED + k).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Run folder (with --sessions: the folder of session-0 … session-K−1 and the summary).
    #[arg(long)]
    pub out: PathBuf,
    /// Continue the run(s) in --out from their latest checkpoint (their saved configs apply;
    /// --total-steps may extend them).
    #[arg(long)]
    pub resume: bool,
    /// Train K sessions with seeds SEED … SEED+K−1 and plot mean ± std and cumulative regret.
    #[arg(long, default_value_t = 1)]
    pub sessions: usize,
    /// Report when the mean episodic return first reaches this level (steps and wall time).
    #[arg(long)]
    pub target_return: Option<f64>,
    /// Start from another run (same env and network shape), e.g. a capsule policy moving to a
    /// new stomach: `--init-from runs/capsule --set stomach=test-0`. On-policy learners take its
    /// final policy (weights and observation statistics); DDPG, TD3 and SAC its last checkpoint
    /// (actor, critics, targets, temperature), from a run of the same learner, and its replay
    /// buffer and count of env steps where it was trained with --save-replay.
    #[arg(long)]
    pub init_from: Option<PathBuf>,
    /// DDPG, TD3, SAC: write the replay buffer to OUT/replay.bin at the end, for a run that
    /// continues this one with --init-from (schedules do this between stages). It takes
    /// (2·observation + action + 1) × 4 + 2 bytes per transition. On-policy learners ignore it.
    #[arg(long)]
    pub save_replay: bool,
    /// No progress bar (log one line per checkpoint instead).
    #[arg(long)]
    pub quiet: bool,
    /// Train through a schedule of stages instead (a TOML file: each stage's env config fields
    /// and length in simulated hours, each starting from the policy of the stage before; see
    /// schedules/, e.g. paper 000's guided and curriculum training). OUT/KK-NAME holds stage k.
    #[arg(long, value_name = "FILE")]
    pub schedule: Option<PathBuf>,
    /// With --schedule: episodes of the evaluation after each milestone stage.
    #[arg(long, default_value_t = 64)]
    pub milestone_episodes: usize,
}

/// The names --preset accepts, with their summaries for --help.
fn preset_names() -> PossibleValuesParser {
    PossibleValuesParser::new(PRESETS.iter().map(|p| PossibleValue::new(p.name).help(p.summary())))
}

/// The trainer config: the algorithm's defaults, the preset's fields, the --train-config file's
/// fields, each --hp, then the --total-steps and --num-envs shortcuts (each layer replacing the
/// values of the keys it names).
pub(super) fn train_config(args: &TrainArgs) -> anyhow::Result<TrainConfig> {
    let algo = match args.algo {
        AlgoArg::Ppo => Algo::Ppo,
        AlgoArg::A2c => Algo::A2c,
        AlgoArg::Acktr => Algo::Acktr,
        AlgoArg::Trpo => Algo::Trpo,
        AlgoArg::Ddpg => Algo::Ddpg,
        AlgoArg::Td3 => Algo::Td3,
        AlgoArg::Sac => Algo::Sac,
    };
    let mut table = match &args.preset {
        Some(name) => presets::find(name)?.table()?,
        None => toml::Table::new(),
    };
    if let Some(p) = &args.train_config {
        let text = std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
        table.extend(toml::from_str::<toml::Table>(&text).with_context(|| format!("parsing {} as TOML", p.display()))?);
    }
    for kv in &args.hp {
        set_field(&mut table, kv).with_context(|| format!("--hp {kv}"))?;
    }
    if let Some(n) = args.total_steps {
        table.insert("total_steps".into(), toml::Value::Integer(i64::try_from(n)?));
    }
    if let Some(n) = args.num_envs {
        table.insert("num_envs".into(), toml::Value::Integer(i64::try_from(n)?));
    }
    Ok(TrainConfig::from_table(algo, table)?)
}

/// The run's batch: its env and env config, the trainer's envs and threads, same-step autoreset.
fn make_batch(info: &RunInfo, models_dir: &Path) -> anyhow::Result<Batch> {
    let ctx = EnvContext::new(models_dir);
    let options = BatchOptions { threads: info.train.threads, autoreset: AutoresetMode::SameStep };
    Ok(Batch::new(&ctx, &info.env, &info.env_config, info.train.num_envs, options)?)
}

/// A fresh run in `dir`: configs from the arguments, run.json written once the batch is built.
fn start_run(args: &TrainArgs, dir: &Path, seed: u64) -> anyhow::Result<Box<dyn Session>> {
    anyhow::ensure!(
        !RunDir::new(dir).holds_run(),
        "{} already holds a run; pass --resume to continue it or choose another --out",
        dir.display()
    );
    let train = train_config(args)?;
    let env_config = args.env_config.value()?;
    let mut info = RunInfo {
        env: args.env.clone(),
        env_config,
        net: NetSpec::new(&train, 0, 0),
        train,
        seed,
        action_low: Vec::new(),
        action_high: Vec::new(),
        optimal_episode_return: None,
        version: env!("CARGO_PKG_VERSION").to_string(),
        mujoco_library: Some(ferrogym::mujoco::library::loaded_name()),
    };
    let batch = make_batch(&info, &args.models_dir)?;
    let spec = batch.spec();
    info.net = NetSpec::new(&info.train, spec.observation.size(), spec.action.size());
    info.action_low = spec.action.low.clone();
    info.action_high = spec.action.high.clone();
    info.optimal_episode_return = spec.reward_max_per_step.map(|r| r * f64::from(spec.max_episode_steps));
    if info.train.algo.is_off_policy() {
        let run = RunDir::create(dir, &info).with_context(|| format!("creating {}", dir.display()))?;
        let mut t = OffPolicyTrainer::new(run, info, batch)?;
        if let Some(src) = &args.init_from {
            t.init_from(src)?;
        }
        return Ok(Box::new(t));
    }
    let run = RunDir::create(dir, &info).with_context(|| format!("creating {}", dir.display()))?;
    let mut t = Trainer::new(run, info, batch)?;
    if let Some(src) = &args.init_from {
        t.init_from(src)?;
    }
    Ok(Box::new(t))
}

/// The run in `dir` continued from its checkpoint (--total-steps may extend it).
fn resume_run(args: &TrainArgs, dir: &Path) -> anyhow::Result<Box<dyn Session>> {
    let run = RunDir::new(dir);
    let mut info = run.read_info()?;
    if let Some(n) = args.total_steps {
        info.train.total_steps = n;
    }
    let library = ferrogym::mujoco::library::loaded_name();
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
    let batch = make_batch(&info, &args.models_dir)?;
    if info.train.algo.is_off_policy() {
        return Ok(Box::new(OffPolicyTrainer::resume(run, info, batch)?));
    }
    Ok(Box::new(Trainer::resume(run, info, batch)?))
}

/// Trains one session to completion; returns its final metrics.
pub(super) fn train_one(
    args: &TrainArgs,
    dir: &Path,
    seed: u64,
    resume: bool,
) -> anyhow::Result<(RunInfo, IterationMetrics, Option<ReachedTarget>)> {
    let mut trainer = if resume { resume_run(args, dir)? } else { start_run(args, dir, seed)? };
    let run = RunDir::new(dir);
    let info = trainer.info().clone();
    // A resumed run keeps its own seed, whatever --seed says.
    let seed = info.seed;
    let total = trainer.total_iterations();
    let total_steps = total * info.train.batch_size() as u64;
    let bar = if args.quiet { ProgressBar::hidden() } else { ProgressBar::new(total_steps) };
    bar.set_style(
        ProgressStyle::with_template("{spinner} {prefix} {bar:30} {human_pos}/{human_len} steps  {msg}  eta {eta}")
            .expect("valid template"),
    );
    bar.set_prefix(format!("{} seed {seed}", info.env));
    bar.set_position(trainer.global_step());
    let mut last = IterationMetrics::default();
    let mut reached: Option<ReachedTarget> = None;
    while trainer.iteration() < total {
        let m = trainer.iterate()?;
        if let (Some(level), None) = (args.target_return, reached) {
            if m.mean_return >= level {
                reached = Some(ReachedTarget { global_step: m.global_step, wall_s: m.time_s });
                let line = format!(
                    "  seed {seed}: mean return {:.0} ≥ {level} at {} steps, {:.1} s",
                    m.mean_return, m.global_step, m.time_s
                );
                if args.quiet {
                    eprintln!("{line}");
                } else {
                    bar.println(line);
                }
            }
        }
        bar.set_position(m.global_step);
        // SAC's clip_fraction column holds α; DDPG's/TD3's explained_variance the mean Q.
        let (key, value) = match info.train.algo {
            Algo::Sac => ("α", m.clip_fraction),
            Algo::Ddpg | Algo::Td3 => ("Q", m.explained_variance),
            _ => ("kl", m.approx_kl),
        };
        bar.set_message(format!("{:>6.0} steps/s  return {:>9.1}  {key} {value:.4}", m.steps_per_s, m.mean_return));
        if m.iteration % info.train.checkpoint_every as u64 == 0 || m.iteration == total {
            trainer.save_checkpoint()?;
            plot_run(&run, &info)?;
            if args.quiet {
                eprintln!(
                    "{} seed {seed}: {} steps, mean return {:.1}, {:.0} steps/s",
                    info.env,
                    m.global_step,
                    m.mean_return,
                    m.global_step as f64 / m.time_s.max(1e-9)
                );
            }
        }
        last = m;
    }
    trainer.save_policy()?;
    if args.save_replay {
        trainer.save_replay()?;
    }
    bar.finish_and_clear();
    run.write_summary(&Summary::new(&info, &last, args.target_return, reached))?;
    Ok((info, last, reached))
}

fn print_final(label: &str, m: &IterationMetrics) {
    let t = m.time_s.max(1e-9);
    println!(
        "{label}: {} steps, {} episodes, mean return (last episodes) {:.1}; {:.1} s, {:.0} steps/s; simulation {:.1} s ({:.0}%), acting {:.1} s ({:.0}%), learning {:.1} s ({:.0}%)",
        m.global_step, m.episodes, m.mean_return, m.time_s, m.global_step as f64 / t,
        m.sim_s, 100.0 * m.sim_s / t, m.act_s, 100.0 * m.act_s / t, m.learn_s, 100.0 * m.learn_s / t
    );
}

/// Runs the command.
pub fn run(args: TrainArgs) -> anyhow::Result<()> {
    anyhow::ensure!(args.sessions >= 1, "--sessions must be at least 1");
    if let Some(file) = &args.schedule {
        return super::schedule::run(&args, file);
    }
    if args.sessions == 1 && !args.out.join("session-0").exists() {
        let (info, m, _) = train_one(&args, &args.out, args.seed, args.resume)?;
        print_final(&format!("{} {} seed {}", info.env, info.train.algo.name(), args.seed), &m);
        println!("wrote {} (metrics.csv, episodes.csv, learning_curve.png, policy.json)", args.out.display());
        return Ok(());
    }
    let mut dirs = Vec::new();
    let mut reached = Vec::new();
    for k in 0..args.sessions {
        let dir = args.out.join(format!("session-{k}"));
        let seed = args.seed + k as u64;
        let finished = RunDir::new(&dir).is_finished();
        if args.resume && finished {
            println!("session {k}: already finished, kept");
        } else {
            let resume = args.resume && RunDir::new(&dir).has_checkpoint();
            let (info, m, r) = train_one(&args, &dir, seed, resume)?;
            print_final(&format!("session {k} ({} {} seed {seed})", info.env, info.train.algo.name()), &m);
            reached.push(r);
        }
        dirs.push(dir);
    }
    let options =
        CurveOptions { level: args.target_return.unwrap_or(CurveOptions::default().level), ..CurveOptions::default() };
    let report = plot_sessions(&[(args.env.clone(), dirs)], &args.out, &args.env, options)?;
    std::fs::write(args.out.join("sessions.json"), serde_json::to_string_pretty(&report)?)?;
    println!("{}", serde_json::to_string_pretty(&report)?);
    println!("wrote {} (sessions_reward.png, sessions_regret.png, sessions.json)", args.out.display());
    Ok(())
}
