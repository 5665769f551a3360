//! Training schedules (`ferrogym train ENV --schedule FILE`): stages — stages that each change the env's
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
use serde::Deserialize;

use super::evaluate::{evaluate, EvalEvent, EvalRequest};
use super::policy::PolicyChoice;
use super::records::{
    self, CurvePoint, EvalReport, ScheduleReport, ScheduleSession, ScheduleSessions, StageEval, StageRecord,
};
use super::report::sessions_binned;
use super::session::{self, TrainEvent, TrainOptions, TrainRequest};
use crate::agent::{RunDir, TrainConfig};
use crate::batch::{AutoresetMode, Batch, BatchOptions};
use crate::envs::EnvContext;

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
    eval: Option<EvalReport>,
}

/// The env's control period (s) under `config`, from a one-env batch.
fn control_period(env: &str, config: &serde_json::Value, models_dir: &Path) -> anyhow::Result<f64> {
    let options = BatchOptions { threads: 1, autoreset: AutoresetMode::SameStep };
    let batch = Batch::new(&EnvContext::new(models_dir), env, config, 1, options)?;
    Ok(batch.spec().control_period_s)
}

/// Evaluates the stage's final policy into DIR/eval (kept when there already); returns eval.json.
fn milestone_eval(
    req: &ScheduleRequest,
    dir: &Path,
    events: &mut dyn FnMut(ScheduleEvent<'_>),
) -> anyhow::Result<EvalReport> {
    let out = dir.join("eval");
    let path = out.join("eval.json");
    if !path.is_file() {
        let info = RunDir::new(dir).read_info()?;
        let eval = EvalRequest {
            models_dir: req.models_dir.clone(),
            seed: req.seed,
            ..EvalRequest::new(
                &info.env,
                info.env_config,
                PolicyChoice::Run(dir.to_path_buf()),
                req.milestone_episodes,
                &out,
            )
        };
        evaluate(&eval, &mut |e| events(ScheduleEvent::Eval(e)))?;
    }
    records::read(&path)
}

/// What one pass through a schedule gave: every training episode as (simulated hours from the
/// start, reward per step), and the first milestone that met the env's criterion.
struct SessionReport {
    episodes: Vec<(f64, f64)>,
    hours: f64,
    criterion_met_at_h: Option<f64>,
}

/// A schedule to train: the env, the trainer config and seed every stage starts from, where.
#[derive(Clone, Debug)]
pub struct ScheduleRequest {
    /// Registered env id.
    pub env: String,
    /// The env config under every stage's fields.
    pub env_config: serde_json::Value,
    /// The trainer config of every stage (its `total_steps` is each stage's length).
    pub train: TrainConfig,
    /// Seed: stage j of session k is seeded SEED + 1000·k + j.
    pub seed: u64,
    /// Models directory the `mjcf` env may load from.
    pub models_dir: PathBuf,
    /// The run the first stage starts from, if any.
    pub init_from: Option<PathBuf>,
    /// Output folder (OUT/KK-NAME per stage; OUT/session-k/KK-NAME with several sessions).
    pub out: PathBuf,
    /// Keep finished stages and continue the one that stopped.
    pub resume: bool,
    /// Passes through the schedule.
    pub sessions: usize,
    /// Episodes of the evaluation after each milestone stage.
    pub milestone_episodes: usize,
    /// Report when a stage's mean episodic return first reaches this level.
    pub target_return: Option<f64>,
}

/// What [`run`] tells its caller on the way.
pub enum ScheduleEvent<'a> {
    /// A line for the user (a session or stage starting, a stage kept, a report written).
    Line(String),
    /// What the training of a stage says.
    Train(TrainEvent<'a>),
    /// What a milestone's evaluation says.
    Eval(EvalEvent<'a>),
}

/// Runs `schedule` (its file's `text` is kept in each session's folder, so that a resume with
/// another schedule is refused) with the trainer, env and seed of `req` (stage j seeded SEED + j);
/// with several sessions, `req.sessions` times (OUT/session-k seeded SEED + 1000·k, so that no
/// two stages of any sessions share a seed), and their mean ± std.
///
/// # Errors
/// Bad requests, an unbuildable stage config (all are checked before the first stage trains),
/// training, evaluation and I/O errors.
pub fn run(
    req: &ScheduleRequest,
    schedule: &Schedule,
    text: &str,
    events: &mut dyn FnMut(ScheduleEvent<'_>),
) -> anyhow::Result<ScheduleSessions> {
    anyhow::ensure!(req.sessions >= 1, "--sessions must be at least 1");
    anyhow::ensure!(req.milestone_episodes >= 1, "--milestone-episodes must be at least 1");
    if req.sessions == 1 {
        // sessions.json too, so that comparisons read one file whatever the session count.
        let report = run_session(req, schedule, text, events)?;
        return write_sessions_report(req, schedule, &[(req.out.clone(), report)], events);
    }
    let mut reports = Vec::new();
    for k in 0..req.sessions {
        let one = ScheduleRequest {
            out: req.out.join(format!("session-{k}")),
            seed: req.seed + 1000 * k as u64,
            sessions: 1,
            ..req.clone()
        };
        events(ScheduleEvent::Line(format!("session {k} (seed {})", one.seed)));
        reports.push((one.out.clone(), run_session(&one, schedule, text, events)?));
    }
    write_sessions_report(req, schedule, &reports, events)
}

/// One pass through the schedule into `req.out`.
fn run_session(
    req: &ScheduleRequest,
    schedule: &Schedule,
    text: &str,
    events: &mut dyn FnMut(ScheduleEvent<'_>),
) -> anyhow::Result<SessionReport> {
    std::fs::create_dir_all(&req.out).with_context(|| format!("creating {}", req.out.display()))?;
    let kept = req.out.join("schedule.toml");
    if kept.is_file() {
        let before = std::fs::read_to_string(&kept)?;
        anyhow::ensure!(
            before == text,
            "{} was trained with another schedule ({}); choose another --out",
            req.out.display(),
            kept.display()
        );
    }
    // Every stage's env config is built (and so checked) before the first stage trains: a typo
    // in stage 12 must not cost the hours of stages 0–11.
    let mut plans = Vec::new();
    for k in 0..schedule.stage.len() {
        let config = schedule.config(k, &req.env_config)?;
        let period_s = control_period(&req.env, &config, &req.models_dir)
            .with_context(|| format!("stage {} ({})", k + 1, schedule.stage[k].name))?;
        plans.push((config, period_s));
    }
    std::fs::write(&kept, text)?;
    let mut results: Vec<StageResult> = Vec::new();
    for (k, (stage, (config, period_s))) in schedule.stage.iter().zip(plans).enumerate() {
        let dir = req.out.join(format!("{k:02}-{}", stage.name));
        let steps = ((stage.hours * 3600.0 / period_s).round() as u64).max(1);
        let run = RunDir::new(&dir);
        if req.resume && run.is_finished() {
            events(ScheduleEvent::Line(format!("stage {k} {}: finished, kept", stage.name)));
        } else {
            events(ScheduleEvent::Line(format!(
                "stage {k} {}: {} h ({steps} steps) with {}",
                stage.name,
                stage.hours,
                serde_json::to_string(&config)?
            )));
            let mut train = req.train.clone();
            train.total_steps = steps;
            train.validate()?;
            let stage_req = TrainRequest {
                env: req.env.clone(),
                env_config: config,
                train,
                seed: req.seed + k as u64,
                models_dir: req.models_dir.clone(),
                init_from: if k == 0 { req.init_from.clone() } else { Some(results[k - 1].dir.clone()) },
            };
            let options = TrainOptions { target_return: req.target_return, save_replay: k + 1 < schedule.stage.len() };
            let mut s = if req.resume && run.has_checkpoint() {
                session::resume(&dir, &req.models_dir, Some(steps))?
            } else {
                session::start(&dir, &stage_req)?
            };
            session::train(s.as_mut(), &dir, options, &mut |e| events(ScheduleEvent::Train(e)))?;
        }
        if k > 0 {
            // The stage before handed its replay buffer over; this one has finished with it.
            let handed = results[k - 1].dir.join(crate::agent::replay::REPLAY_FILE);
            if handed.is_file() {
                std::fs::remove_file(&handed).with_context(|| format!("removing {}", handed.display()))?;
            }
        }
        let info = run.read_info()?;
        let done = info.train.iterations() * info.train.rollout_size() as u64;
        let last = k + 1 == schedule.stage.len();
        let eval = if stage.milestone || last { Some(milestone_eval(req, &dir, events)?) } else { None };
        results.push(StageResult { dir, steps: done, period_s, eval });
    }
    write_report(req, schedule, &results, events)
}

/// schedule.json (stages, steps, simulated hours, milestone evaluations) and
/// schedule_reward.png (the mean reward per step of the training episodes against simulated
/// hours, a colour per phase).
fn write_report(
    req: &ScheduleRequest,
    schedule: &Schedule,
    results: &[StageResult],
    events: &mut dyn FnMut(ScheduleEvent<'_>),
) -> anyhow::Result<SessionReport> {
    const WINDOW: usize = 20;
    let mut all = Vec::new();
    let mut rows = Vec::new();
    let mut series: Vec<crate::plot::NamedLine> = Vec::new();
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
        let baseline = r.eval.as_ref().and_then(|e| e.scenarios.first());
        if criterion_met_at_h.is_none() && baseline.is_some_and(|m| m.metrics["criterion_met"] == true) {
            criterion_met_at_h = Some(hours);
        }
        rows.push(StageRecord {
            name: stage.name.clone(),
            phase,
            dir: r.dir.clone(),
            hours: stage_hours,
            end_hours: hours,
            steps: r.steps,
            episodes: episodes.len(),
            milestone: r.eval.is_some(),
            level_reached_after_h: reached_h.flatten(),
            eval: baseline.map(|m| StageEval { summary: m.summary.clone(), metrics: m.metrics.clone() }),
        });
    }
    let n = rows.len();
    let doc = ScheduleReport {
        format_version: records::FORMAT_VERSION,
        env: req.env.clone(),
        description: schedule.description.clone(),
        hours,
        level: schedule.level,
        criterion_met_at_h,
        stages: rows,
    };
    records::write(&req.out.join("schedule.json"), &doc)?;
    crate::plot::lines_png(
        &req.out.join("schedule_reward.png"),
        &format!("{}: training episodes through the schedule", req.env),
        "simulated time (h)",
        &format!("mean reward per step (last {WINDOW} episodes)"),
        &series,
        schedule.level.map(|l| (l, "level")),
    )?;
    events(ScheduleEvent::Line(format!(
        "{n} stages, {hours:.2} simulated h; wrote {}/schedule.json, schedule_reward.png",
        req.out.display()
    )));
    Ok(SessionReport { episodes: all, hours, criterion_met_at_h })
}

/// sessions.json (each session's hours and criterion time) and schedule_sessions.png (the
/// sessions' reward per step, binned over simulated time: mean ± std over the sessions).
fn write_sessions_report(
    req: &ScheduleRequest,
    schedule: &Schedule,
    reports: &[(PathBuf, SessionReport)],
    events: &mut dyn FnMut(ScheduleEvent<'_>),
) -> anyhow::Result<ScheduleSessions> {
    const BINS: usize = 50;
    let hours = reports.iter().map(|(_, r)| r.hours).fold(0.0, f64::max).max(1e-9);
    let episodes: Vec<Vec<(f64, f64)>> = reports.iter().map(|(_, r)| r.episodes.clone()).collect();
    let curve = sessions_binned(&episodes, hours, BINS);
    let label = format!("{} sessions, mean ± std", reports.len());
    crate::plot::lines_png(
        &req.out.join("schedule_sessions.png"),
        &format!("{}: training episodes through the schedule", req.env),
        "simulated time (h)",
        "mean reward per step",
        &[(label, curve.clone())],
        schedule.level.map(|l| (l, "level")),
    )?;
    let doc = ScheduleSessions {
        format_version: records::FORMAT_VERSION,
        env: req.env.clone(),
        description: schedule.description.clone(),
        sessions: reports
            .iter()
            .map(|(dir, r)| ScheduleSession {
                dir: dir.clone(),
                hours: r.hours,
                criterion_met_at_h: r.criterion_met_at_h,
            })
            .collect(),
        curve: curve.iter().map(|&(hours, mean, std)| CurvePoint { hours, mean, std }).collect(),
    };
    records::write(&req.out.join("sessions.json"), &doc)?;
    let n = reports.len();
    events(ScheduleEvent::Line(format!(
        "{n} session{}; wrote {}/sessions.json, schedule_sessions.png",
        if n == 1 { "" } else { "s" },
        req.out.display()
    )));
    Ok(doc)
}
