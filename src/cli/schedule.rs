//! `ferrogym train ENV --schedule FILE`: a training schedule — stages that each change the env's
//! config (a stomach, a glass-box position, a motion type) and last a number of simulated hours,
//! trained one after another, each starting from the policy the stage before it ended with
//! (paper 000's guided and curriculum training, section III.B and IV). A milestone stage is
//! evaluated when it ends (eval.json and the env's figures, e.g. capsule-track's reward heatmap
//! on its fixed colour scale, so that heatmaps of successive milestones compare).
//!
//! The schedule file (TOML):
//!
//! ```toml
//! description = "what it is and where its numbers come from"
//! set = { motion = "combined" }          # env config fields of every stage (optional)
//! level = -6.0                           # optional: a mean reward per step; each stage reports
//!                                        # the simulated time until its training episodes
//!                                        # (mean of the last 20) reach it (adaptation, Fig. 10)
//!
//! [[stage]]
//! name = "glass-box-0"                   # letters, digits, '-', '_' and '.'
//! hours = 0.3333                         # simulated hours (env steps × control period)
//! set = { stomach = "glass-box", box_position = 0 }
//! phase = "glass box"                    # legend group in schedule_reward.png (default: name)
//! milestone = true                       # evaluate when it ends (the last stage always is)
//! ```
//!
//! `--sessions K` runs the schedule K times into OUT/session-k (seeded SEED + 1000·k) and
//! writes sessions.json and schedule_sessions.png: the reward per step over simulated time,
//! mean ± std over the sessions, and each session's `criterion_met_at_h` (one session writes
//! them too, into OUT, so that comparisons across learners read the same file).
//!
//! Stage k trains in OUT/KK-NAME (a run folder like any other: `ferrogym eval OUT/KK-NAME`
//! works); `--resume` keeps the finished stages and continues the one that stopped. Each stage is
//! its own run started with `--init-from` the one before (on-policy learners: its final policy
//! and observation statistics; DDPG, TD3, SAC: its last checkpoint's networks, its replay buffer
//! and its count of env steps, so that warm-up and replay run on through the stages as in one
//! run), so its learning-rate schedule starts afresh: pass `--hp anneal_lr=false` to keep one
//! rate through the schedule. The replay buffer travels as KK-NAME/replay.bin, removed once the
//! stage after it has finished (the last stage writes none). A stage resumed mid-way
//! (`--resume`) starts with an empty buffer, as any resumed off-policy run.

use std::path::{Path, PathBuf};

use anyhow::Context;
use ferrogym::agent::RunDir;
use ferrogym::batch::{AutoresetMode, Batch, BatchOptions};
use ferrogym::envs::EnvContext;
use serde::Deserialize;
use serde_json::json;

use super::common::{EnvArgs, EnvConfigArgs, VideoArgs};
use super::eval::EvalArgs;
use super::train::{train_config, train_one, TrainArgs};

/// A training schedule file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Schedule {
    /// What the schedule is, and where its numbers come from.
    #[serde(default)]
    pub description: String,
    /// Env config fields every stage gets (a stage's own `set` wins).
    #[serde(default)]
    pub set: toml::Table,
    /// A mean reward per step: each stage reports how long (simulated hours from its start) its
    /// training episodes took to reach it, the mean of the last 20 (none: not reported).
    #[serde(default)]
    pub level: Option<f64>,
    /// The stages, in order.
    pub stage: Vec<Stage>,
}

/// One stage of a schedule.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Stage {
    /// Name (its run folder is KK-NAME).
    pub name: String,
    /// Length in simulated hours (env steps × the env's control period).
    pub hours: f64,
    /// Env config fields of this stage, over the schedule's.
    #[serde(default)]
    pub set: toml::Table,
    /// Legend group of its episodes in schedule_reward.png (default: its name).
    #[serde(default)]
    pub phase: Option<String>,
    /// Evaluate the policy when the stage ends (the last stage always is).
    #[serde(default)]
    pub milestone: bool,
}

impl Schedule {
    /// Parses and checks a schedule file's text.
    ///
    /// # Errors
    /// TOML errors, no stages, bad names or hours.
    pub fn parse(text: &str) -> anyhow::Result<Schedule> {
        let s: Schedule = toml::from_str(text)?;
        anyhow::ensure!(!s.stage.is_empty(), "a schedule needs at least one [[stage]]");
        if let Some(level) = s.level {
            anyhow::ensure!(level.is_finite(), "level must be a finite reward per step, got {level}");
        }
        let mut seen = std::collections::HashSet::new();
        for (k, st) in s.stage.iter().enumerate() {
            let ok = !st.name.is_empty()
                && st.name.chars().all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'))
                && !st.name.starts_with('.');
            anyhow::ensure!(ok, "stage {}: the name {:?} must be letters, digits, '-', '_' or '.'", k + 1, st.name);
            anyhow::ensure!(seen.insert(&st.name), "stage {}: the name {:?} is used twice", k + 1, st.name);
            anyhow::ensure!(
                st.hours.is_finite() && st.hours > 0.0 && st.hours <= 1e4,
                "stage {} ({}): hours must be in (0, 10000], got {}",
                k + 1,
                st.name,
                st.hours
            );
        }
        Ok(s)
    }

    /// The env config of stage `k`: `base`, then the schedule's fields, then the stage's.
    fn config(&self, k: usize, base: &serde_json::Value) -> anyhow::Result<serde_json::Value> {
        let mut config = base.clone();
        let map = config.as_object_mut().context("an env config is a table")?;
        for table in [&self.set, &self.stage[k].set] {
            for (key, v) in table {
                map.insert(key.clone(), serde_json::to_value(v)?);
            }
        }
        Ok(config)
    }
}

/// What one stage did, for schedule.json.
struct StageResult {
    dir: PathBuf,
    steps: u64,
    period_s: f64,
    eval: Option<serde_json::Value>,
}

/// The env's control period (s) under `config`, from a one-env batch.
fn control_period(env: &str, config: &serde_json::Value, models_dir: &Path) -> anyhow::Result<f64> {
    let options = BatchOptions { threads: 1, autoreset: AutoresetMode::SameStep };
    let batch = Batch::new(&EnvContext::new(models_dir), env, config, 1, options)?;
    Ok(batch.spec().control_period_s)
}

/// Evaluates the stage's final policy into DIR/eval (kept when there already); returns eval.json.
fn milestone_eval(args: &TrainArgs, dir: &Path) -> anyhow::Result<serde_json::Value> {
    let out = dir.join("eval");
    let path = out.join("eval.json");
    if !path.is_file() {
        super::eval::run(EvalArgs {
            env: EnvArgs {
                env: dir.to_string_lossy().into_owned(),
                config: EnvConfigArgs::default(),
                models_dir: args.models_dir.clone(),
                num_envs: args.milestone_episodes.clamp(1, 16),
                threads: 0,
            },
            episodes: args.milestone_episodes,
            policy: None,
            scenarios: vec!["baseline".into()],
            seed: args.seed,
            out: out.clone(),
            sweep: None,
            video: None,
            videos: 1,
            look: VideoArgs { camera: None, width: 640, height: 480, overlay: false, shadows: false },
        })?;
    }
    let text = std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    Ok(serde_json::from_str(&text)?)
}

/// What one pass through a schedule gave: every training episode as (simulated hours from the
/// start, reward per step), and the first milestone that met the env's criterion.
struct SessionReport {
    episodes: Vec<(f64, f64)>,
    hours: f64,
    criterion_met_at_h: Option<f64>,
}

/// Runs the schedule `file` with the trainer, env and seed of `args` (stage j seeded SEED + j);
/// with `--sessions K`, K times (OUT/session-k seeded SEED + 1000·k, so that no two stages of
/// any sessions share a seed) and their mean ± std.
pub fn run(args: &TrainArgs, file: &Path) -> anyhow::Result<()> {
    anyhow::ensure!(args.total_steps.is_none(), "--schedule gives each stage its length; drop --total-steps");
    anyhow::ensure!(args.milestone_episodes >= 1, "--milestone-episodes must be at least 1");
    train_config(args)?; // the trainer config's errors before any stage starts
    let text = std::fs::read_to_string(file).with_context(|| format!("reading {}", file.display()))?;
    let schedule = Schedule::parse(&text).with_context(|| format!("schedule {}", file.display()))?;
    if args.sessions == 1 {
        // sessions.json too, so that comparisons read one file whatever the session count.
        let report = run_session(args, &schedule, &text)?;
        return write_sessions_report(args, &schedule, &[(args.out.clone(), report)]);
    }
    let mut reports = Vec::new();
    for k in 0..args.sessions {
        let mut one = args.clone();
        one.out = args.out.join(format!("session-{k}"));
        one.seed = args.seed + 1000 * k as u64;
        one.sessions = 1;
        println!("session {k} (seed {})", one.seed);
        reports.push((one.out.clone(), run_session(&one, &schedule, &text)?));
    }
    write_sessions_report(args, &schedule, &reports)
}

/// One pass through the schedule into `args.out`.
fn run_session(args: &TrainArgs, schedule: &Schedule, text: &str) -> anyhow::Result<SessionReport> {
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let kept = args.out.join("schedule.toml");
    if kept.is_file() {
        let before = std::fs::read_to_string(&kept)?;
        anyhow::ensure!(
            before == text,
            "{} was trained with another schedule ({}); choose another --out",
            args.out.display(),
            kept.display()
        );
    }
    let base = args.env_config.value()?;
    // Every stage's env config is built (and so checked) before the first stage trains: a typo
    // in stage 12 must not cost the hours of stages 0–11.
    let mut plans = Vec::new();
    for k in 0..schedule.stage.len() {
        let config = schedule.config(k, &base)?;
        let period_s = control_period(&args.env, &config, &args.models_dir)
            .with_context(|| format!("stage {} ({})", k + 1, schedule.stage[k].name))?;
        plans.push((config, period_s));
    }
    std::fs::write(&kept, text)?;
    let mut results: Vec<StageResult> = Vec::new();
    for (k, (stage, (config, period_s))) in schedule.stage.iter().zip(plans).enumerate() {
        let dir = args.out.join(format!("{k:02}-{}", stage.name));
        let steps = ((stage.hours * 3600.0 / period_s).round() as u64).max(1);
        let run = RunDir::new(&dir);
        if args.resume && run.is_finished() {
            println!("stage {k} {}: finished, kept", stage.name);
        } else {
            let mut stage_args = args.clone();
            stage_args.env_config = EnvConfigArgs { env_config: None, set: config_assignments(&config)? };
            stage_args.total_steps = Some(steps);
            stage_args.init_from = if k == 0 { args.init_from.clone() } else { Some(results[k - 1].dir.clone()) };
            stage_args.out = dir.clone();
            stage_args.save_replay = k + 1 < schedule.stage.len();
            println!(
                "stage {k} {}: {} h ({steps} steps) with {}",
                stage.name,
                stage.hours,
                serde_json::to_string(&config)?
            );
            let resume = args.resume && run.has_checkpoint();
            train_one(&stage_args, &dir, args.seed + k as u64, resume)?;
        }
        if k > 0 {
            // The stage before handed its replay buffer over; this one has finished with it.
            let handed = results[k - 1].dir.join(ferrogym::agent::replay::REPLAY_FILE);
            if handed.is_file() {
                std::fs::remove_file(&handed).with_context(|| format!("removing {}", handed.display()))?;
            }
        }
        let info = run.read_info()?;
        let done = info.train.iterations() * info.train.batch_size() as u64;
        let last = k + 1 == schedule.stage.len();
        let eval = if stage.milestone || last { Some(milestone_eval(args, &dir)?) } else { None };
        results.push(StageResult { dir, steps: done, period_s, eval });
    }
    write_report(args, schedule, &results)
}

/// The config as `--set` assignments (JSON values).
fn config_assignments(config: &serde_json::Value) -> anyhow::Result<Vec<String>> {
    let map = config.as_object().context("an env config is a table")?;
    map.iter().map(|(k, v)| Ok(format!("{k}={}", serde_json::to_string(v)?))).collect()
}

/// schedule.json (stages, steps, simulated hours, milestone evaluations) and
/// schedule_reward.png (the mean reward per step of the training episodes against simulated
/// hours, a colour per phase).
fn write_report(args: &TrainArgs, schedule: &Schedule, results: &[StageResult]) -> anyhow::Result<SessionReport> {
    const WINDOW: usize = 20;
    let mut all = Vec::new();
    let mut rows = Vec::new();
    let mut series: Vec<ferrogym::plot::NamedLine> = Vec::new();
    let mut hours = 0.0;
    // The first milestone whose evaluation says the env's own criterion is met (capsule-track:
    // 3.0 mm and 0.05 rad over the last 100 motions), in simulated hours from the start.
    let mut criterion_met_at_h: Option<f64> = None;
    for (stage, r) in schedule.stage.iter().zip(results) {
        let episodes = RunDir::new(&r.dir).read_episodes()?;
        let per_step: Vec<f64> = episodes.iter().map(|e| e.episode_return / f64::from(e.length.max(1))).collect();
        all.extend(
            episodes.iter().zip(&per_step).map(|(e, &x)| (hours + e.global_step as f64 * r.period_s / 3600.0, x)),
        );
        let phase = stage.phase.clone().unwrap_or_else(|| stage.name.clone());
        // The window starts afresh in each stage, so that a stage's curve is its own.
        let points: Vec<(f64, f64, f64)> = episodes
            .iter()
            .enumerate()
            .map(|(i, e)| {
                let window = &per_step[i.saturating_sub(WINDOW - 1)..=i];
                (
                    hours + e.global_step as f64 * r.period_s / 3600.0,
                    window.iter().sum::<f64>() / window.len() as f64,
                    0.0,
                )
            })
            .collect();
        let reached_h = schedule.level.map(|level| {
            // Counted once the window is full (a lucky first episode is not a recovery).
            points.iter().skip(WINDOW - 1).find(|p| p.1 >= level).map(|p| p.0 - hours)
        });
        match series.iter_mut().find(|(name, _)| *name == phase) {
            Some((_, v)) => v.extend(points),
            None => series.push((phase.clone(), points)),
        }
        let stage_hours = r.steps as f64 * r.period_s / 3600.0;
        hours += stage_hours;
        let metrics = r.eval.as_ref().map(|e| &e["scenarios"][0]);
        if criterion_met_at_h.is_none() && metrics.is_some_and(|m| m["metrics"]["criterion_met"] == true) {
            criterion_met_at_h = Some(hours);
        }
        rows.push(json!({
            "name": stage.name, "phase": phase, "dir": r.dir, "hours": stage_hours, "end_hours": hours,
            "steps": r.steps, "episodes": episodes.len(), "milestone": r.eval.is_some(),
            "level_reached_after_h": reached_h.flatten(),
            "eval": metrics.map(|m| json!({"summary": m["summary"], "metrics": m["metrics"]})),
        }));
    }
    let doc = json!({
        "env": args.env, "description": schedule.description, "hours": hours, "level": schedule.level,
        "criterion_met_at_h": criterion_met_at_h,
        "stages": rows,
    });
    std::fs::write(args.out.join("schedule.json"), serde_json::to_string_pretty(&doc)? + "\n")?;
    ferrogym::plot::lines_png(
        &args.out.join("schedule_reward.png"),
        &format!("{}: training episodes through the schedule", args.env),
        "simulated time (h)",
        &format!("mean reward per step (last {WINDOW} episodes)"),
        &series,
        schedule.level.map(|l| (l, "level")),
    )?;
    println!(
        "{} stages, {hours:.2} simulated h; wrote {}/schedule.json, schedule_reward.png",
        rows.len(),
        args.out.display()
    );
    Ok(SessionReport { episodes: all, hours, criterion_met_at_h })
}

/// sessions.json (each session's hours and criterion time) and schedule_sessions.png (the
/// sessions' reward per step, binned over simulated time: mean ± std over the sessions).
fn write_sessions_report(
    args: &TrainArgs,
    schedule: &Schedule,
    reports: &[(PathBuf, SessionReport)],
) -> anyhow::Result<()> {
    const BINS: usize = 50;
    let hours = reports.iter().map(|(_, r)| r.hours).fold(0.0, f64::max).max(1e-9);
    let width = hours / BINS as f64;
    // Per bin: each session's mean over its episodes ending in the bin, then mean ± std over
    // the sessions that have one.
    let mut curve = Vec::new();
    for b in 0..BINS {
        let (lo, hi) = (b as f64 * width, (b + 1) as f64 * width);
        let means: Vec<f64> = reports
            .iter()
            .filter_map(|(_, r)| {
                let v: Vec<f64> = r.episodes.iter().filter(|e| e.0 > lo && e.0 <= hi).map(|e| e.1).collect();
                (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
            })
            .collect();
        if means.is_empty() {
            continue;
        }
        let m = means.iter().sum::<f64>() / means.len() as f64;
        let var = means.iter().map(|x| (x - m).powi(2)).sum::<f64>() / means.len() as f64;
        curve.push((0.5 * (lo + hi), m, var.sqrt()));
    }
    let label = format!("{} sessions, mean ± std", reports.len());
    ferrogym::plot::lines_png(
        &args.out.join("schedule_sessions.png"),
        &format!("{}: training episodes through the schedule", args.env),
        "simulated time (h)",
        "mean reward per step",
        &[(label, curve.clone())],
        schedule.level.map(|l| (l, "level")),
    )?;
    let sessions: Vec<_> = reports
        .iter()
        .map(|(dir, r)| json!({"dir": dir, "hours": r.hours, "criterion_met_at_h": r.criterion_met_at_h}))
        .collect();
    let doc = json!({
        "env": args.env, "description": schedule.description, "sessions": sessions,
        "curve": curve.iter().map(|&(h, m, s)| json!({"hours": h, "mean": m, "std": s})).collect::<Vec<_>>(),
    });
    std::fs::write(args.out.join("sessions.json"), serde_json::to_string_pretty(&doc)? + "\n")?;
    let n = reports.len();
    println!(
        "{n} session{}; wrote {}/sessions.json, schedule_sessions.png",
        if n == 1 { "" } else { "s" },
        args.out.display()
    );
    Ok(())
}
