//! `ferrogym train`: PPO, A2C, ACKTR, TRPO, DDPG, TD3 or SAC on the in-process batch engine,
//! with named presets, a progress bar, `--resume`, `--sessions K` seeds with mean ± std and
//! cumulative regret, and `--schedule` stages. This file parses the arguments into requests and
//! prints; the work is ferrogym::experiment's (session, schedule, curves), the run folder's files
//! ferrogym::agent::run_dir's.

use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::builder::{PossibleValue, PossibleValuesParser};
use clap::Args;
use ferrogym::agent::config::set_field;
use ferrogym::agent::presets::{self, PRESETS};
use ferrogym::agent::run_dir::IterationMetrics;
use ferrogym::agent::{Algo, RunDir, TrainConfig};
use ferrogym::experiment::curves::{plot_sessions, CurveOptions};
use ferrogym::experiment::records;
use ferrogym::experiment::schedule::{self, Schedule, ScheduleEvent, ScheduleRequest};
use ferrogym::experiment::session::{self, TrainEvent, TrainOptions, TrainRequest, Trained};
use indicatif::{ProgressBar, ProgressStyle};

use super::common::EnvConfigArgs;

/// Arguments of `ferrogym train`.
#[derive(Args, Debug, Clone)]
pub struct TrainArgs {
    /// Registered env id, e.g. panda-reach.
    pub env: String,
    /// Learning rule (the trainer config's `algo` field wins when it sets one).
    #[arg(long, value_enum, default_value_t = Algo::Ppo)]
    pub algo: Algo,
    /// A named trainer config shipped in the repository's presets/ folder (its file says where
    /// every number comes from), applied first: --train-config and --hp override its fields.
    /// `--help` describes each; an unknown name (e.g. `list`) fails listing their names.
    #[arg(long, value_name = "NAME", value_parser = preset_names())]
    pub preset: Option<String>,
    /// Trainer config file (TOML) over the algorithm's defaults and the preset; see
    /// src/agent/config/mod.rs or the README for every field.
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
    let algo = args.algo;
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

/// The fresh run these arguments ask for in a folder seeded `seed`.
fn train_request(args: &TrainArgs, seed: u64) -> anyhow::Result<TrainRequest> {
    Ok(TrainRequest {
        env: args.env.clone(),
        env_config: args.env_config.value()?,
        train: train_config(args)?,
        seed,
        models_dir: args.models_dir.clone(),
        init_from: args.init_from.clone(),
    })
}

/// Draws a training session's progress: a bar (or, with `quiet`, a line per checkpoint) and a
/// line when the target return is reached.
fn printer(quiet: bool) -> impl FnMut(TrainEvent<'_>) {
    let mut bar = ProgressBar::hidden();
    let (mut env, mut seed, mut algo) = (String::new(), 0, Algo::Ppo);
    move |event| match event {
        TrainEvent::Started { info, total_steps, global_step } => {
            (env, seed, algo) = (info.env.clone(), info.seed, info.train.algo());
            bar = if quiet { ProgressBar::hidden() } else { ProgressBar::new(total_steps) };
            bar.set_style(
                ProgressStyle::with_template(
                    "{spinner} {prefix} {bar:30} {human_pos}/{human_len} steps  {msg}  eta {eta}",
                )
                .expect("valid template"),
            );
            bar.set_prefix(format!("{env} seed {seed}"));
            bar.set_position(global_step);
        }
        TrainEvent::Reached { at, mean_return, level } => {
            let line = format!(
                "  seed {seed}: mean return {mean_return:.0} ≥ {level} at {} steps, {:.1} s",
                at.global_step, at.wall_s
            );
            if quiet {
                eprintln!("{line}");
            } else {
                bar.println(line);
            }
        }
        TrainEvent::Iteration(m) => {
            bar.set_position(m.global_step);
            let (key, name) = match algo {
                Algo::Sac => ("α", "losses/alpha"),
                Algo::Ddpg | Algo::Td3 => ("Q", "losses/qf1_values"),
                Algo::Trpo => ("kl", "losses/kl"),
                _ => ("kl", "losses/approx_kl"),
            };
            let value = m.scalar(name).unwrap_or(f64::NAN);
            bar.set_message(format!("{:>6.0} steps/s  return {:>9.1}  {key} {value:.4}", m.steps_per_s, m.mean_return));
        }
        TrainEvent::Finished => bar.finish_and_clear(),
        TrainEvent::Checkpoint(m) => {
            if quiet {
                eprintln!(
                    "{env} seed {seed}: {} steps, mean return {:.1}, {:.0} steps/s",
                    m.global_step,
                    m.mean_return,
                    m.global_step as f64 / m.time_s.max(1e-9)
                );
            }
        }
    }
}

/// Trains one session in `dir` to completion (a fresh one seeded `seed`, or the one there
/// continued from its checkpoint); returns it.
fn train_one(args: &TrainArgs, dir: &Path, seed: u64, resume: bool) -> anyhow::Result<Trained> {
    let mut s = if resume {
        session::resume(dir, &args.models_dir, args.total_steps)?
    } else {
        session::start(dir, &train_request(args, seed)?)?
    };
    let options = TrainOptions { target_return: args.target_return, save_replay: args.save_replay };
    let mut show = printer(args.quiet);
    let trained = session::train(s.as_mut(), dir, options, &mut show)?;
    Ok(trained)
}

/// `--schedule FILE`: the schedule's stages one after another (ferrogym::experiment::schedule).
fn run_schedule(args: &TrainArgs, file: &Path) -> anyhow::Result<()> {
    anyhow::ensure!(args.total_steps.is_none(), "--schedule gives each stage its length; drop --total-steps");
    let train = train_config(args)?; // the trainer config's errors before any stage starts
    let text = std::fs::read_to_string(file).with_context(|| format!("reading {}", file.display()))?;
    let schedule = Schedule::parse(&text).with_context(|| format!("schedule {}", file.display()))?;
    let req = ScheduleRequest {
        env: args.env.clone(),
        env_config: args.env_config.value()?,
        train,
        seed: args.seed,
        models_dir: args.models_dir.clone(),
        init_from: args.init_from.clone(),
        out: args.out.clone(),
        resume: args.resume,
        sessions: args.sessions,
        milestone_episodes: args.milestone_episodes,
        target_return: args.target_return,
    };
    let (mut train_show, mut eval_show) = (printer(args.quiet), super::eval::printer());
    schedule::run(&req, &schedule, &text, &mut |event| match event {
        ScheduleEvent::Line(line) => println!("{line}"),
        ScheduleEvent::Train(e) => train_show(e),
        ScheduleEvent::Eval(e) => eval_show(e),
    })?;
    Ok(())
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
        return run_schedule(&args, file);
    }
    if args.sessions == 1 && !args.out.join("session-0").exists() {
        let Trained { info, last: m, .. } = train_one(&args, &args.out, args.seed, args.resume)?;
        print_final(&format!("{} {} seed {}", info.env, info.train.algo().name(), info.seed), &m);
        println!("wrote {} (metrics.csv, episodes.csv, learning_curve.png, policy.json)", args.out.display());
        return Ok(());
    }
    let mut dirs = Vec::new();
    for k in 0..args.sessions {
        let dir = args.out.join(format!("session-{k}"));
        let seed = args.seed + k as u64;
        let finished = RunDir::new(&dir).is_finished();
        if args.resume && finished {
            println!("session {k}: already finished, kept");
        } else {
            let resume = args.resume && RunDir::new(&dir).has_checkpoint();
            let Trained { info, last: m, .. } = train_one(&args, &dir, seed, resume)?;
            print_final(&format!("session {k} ({} {} seed {seed})", info.env, info.train.algo().name()), &m);
        }
        dirs.push(dir);
    }
    let options =
        CurveOptions { level: args.target_return.unwrap_or(CurveOptions::default().level), ..CurveOptions::default() };
    let report = plot_sessions(&[(args.env.clone(), dirs)], &args.out, &args.env, options)?;
    records::write(&args.out.join("sessions.json"), &report)?;
    println!("{}", serde_json::to_string_pretty(&report)?);
    println!("wrote {} (sessions_reward.png, sessions_regret.png, sessions.json)", args.out.display());
    Ok(())
}
