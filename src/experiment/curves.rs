//! The figures and statistics of training runs: one run's learning curve, and a group of
//! sessions' mean ± std of the episodic reward and cumulative regret ([`GroupStats`], as
//! sessions.json, curves.json and a study's cells report them).

use std::path::{Path, PathBuf};

use anyhow::Context;

use super::records::{self, GroupRecord};
use super::report::{binned_returns, cumulative_regret, first_reaching, mean, mean_std};
use super::stats::mean_interval;
use crate::agent::{RunDir, RunInfo};
use crate::plot;

/// A run's episodes as (global step at the end, return).
fn episodes(run: &RunDir) -> anyhow::Result<Vec<(u64, f64)>> {
    Ok(run.read_episodes()?.into_iter().map(|e| (e.global_step, e.episode_return)).collect())
}

/// Per-run figure: episodic returns (binned, and each episode) against env steps.
pub fn plot_run(run: &RunDir, info: &RunInfo) -> anyhow::Result<()> {
    let eps = episodes(run)?;
    let bins = 50usize;
    let curve: Vec<(f64, f64, f64)> =
        binned_returns(&eps, info.train.total_steps, bins).into_iter().map(|(x, y)| (x, y, 0.0)).collect();
    let raw: Vec<(f64, f64, f64)> = eps.iter().map(|&(s, r)| (s as f64, r, 0.0)).collect();
    let title = format!("{} {} seed {}: episodic reward", info.env, info.train.algo().name(), info.seed);
    let mut series = vec![
        ("episodes".to_string(), raw),
        (format!("mean per {} steps", info.train.total_steps / bins as u64), curve),
    ];
    series.retain(|s| !s.1.is_empty());
    plot::lines_png(
        &run.path().join("learning_curve.png"),
        &title,
        "env steps",
        "episodic reward",
        &series,
        info.optimal_episode_return.map(|o| (o, "maximum")),
    )?;
    Ok(())
}

/// What the curves' x axis counts.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum XAxis {
    /// Env steps (agent steps over all envs).
    #[default]
    Steps,
    /// Finished episodes, in the order they ended (paper 001's Figs 4 and 7 count episodes).
    Episodes,
}

impl XAxis {
    /// The axis label.
    pub fn label(self) -> &'static str {
        match self {
            XAxis::Steps => "env steps",
            XAxis::Episodes => "episodes",
        }
    }
}

/// What [`plot_sessions`] compares, besides the runs.
#[derive(Clone, Copy, Debug)]
pub struct CurveOptions {
    /// Compare the first this many env steps (or episodes, with `x` = episodes) only (episodes
    /// ending later are left out, the bins span [0, steps]); None: each run's own `total_steps`
    /// (or its episode count).
    pub steps: Option<u64>,
    /// The return level whose first crossing by the mean curve the report gives.
    pub level: f64,
    /// What the x axis counts.
    pub x: XAxis,
}

impl Default for CurveOptions {
    fn default() -> Self {
        CurveOptions { steps: None, level: 30_000.0, x: XAxis::Steps }
    }
}

/// What one group of training sessions gave, as paper 002 compares them.
#[derive(Clone, Debug)]
pub struct GroupStats {
    /// The group's label.
    pub label: String,
    /// Sessions in the group.
    pub sessions: usize,
    /// Mean ± std over sessions of the binned episodic reward, against env steps.
    pub reward: Vec<(f64, f64, f64)>,
    /// The mean binned reward's bootstrap confidence band (x, low, high), at `reward`'s x
    /// ([`super::stats::mean_interval`]).
    pub reward_band: Vec<(f64, f64, f64)>,
    /// Mean ± std over sessions of the cumulative regret (empty when the env has no optimum).
    pub regret: Vec<(f64, f64, f64)>,
    /// Each session's last binned return.
    pub finals: Vec<f64>,
    /// Each session's cumulative regret at the end of the span.
    pub regret_finals: Vec<f64>,
    /// Each session's first step where its own binned curve reaches the level.
    pub session_reach: Vec<Option<f64>>,
    /// Each session's span: the env steps (or episodes) its bins cover.
    pub session_spans: Vec<f64>,
    /// Each session's wall time (s).
    pub wall_s: Vec<f64>,
    /// Each session's env steps/s.
    pub steps_per_s: Vec<f64>,
    /// The env's optimal episodic reward, when it has one.
    pub optimal: Option<f64>,
    /// The level of `options`.
    pub level: f64,
}

/// Reads the runs in `dirs` and reduces them to a [`GroupStats`].
pub fn group_stats(label: &str, dirs: &[PathBuf], options: CurveOptions) -> anyhow::Result<GroupStats> {
    let bins = 50usize;
    let (mut curves, mut regrets, mut finals, mut regret_finals, mut session_reach) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let (mut wall_s, mut steps_per_s, mut optimal, mut session_spans) = (Vec::new(), Vec::new(), None, Vec::new());
    for d in dirs {
        let run = RunDir::new(d);
        let info = run.read_info().with_context(|| format!("reading the run in {}", d.display()))?;
        let mut eps = episodes(&run)?;
        if options.x == XAxis::Episodes {
            // Renumber the episodes 1, 2, … in the order they ended.
            eps.sort_by_key(|e| e.0);
            eps = eps.iter().enumerate().map(|(k, &(_, r))| (k as u64 + 1, r)).collect();
        }
        let own_span = match options.x {
            XAxis::Steps => info.train.total_steps,
            XAxis::Episodes => eps.len() as u64,
        };
        let span = options.steps.unwrap_or(own_span).max(1);
        session_spans.push(span as f64);
        eps.retain(|&(step, _)| step <= span);
        // A finished run's summary has its time; an unfinished one's last metrics row (a copy of
        // a finished run kept without its metrics.csv, as results/ keeps them, still reports).
        if let Ok(s) = run.read_summary() {
            wall_s.push(s.wall_s);
            steps_per_s.push(s.steps_per_s);
        } else if let Some(last) = run.read_metrics()?.last() {
            wall_s.push(last.time_s);
            steps_per_s.push(last.global_step as f64 / last.time_s);
        }
        let c = binned_returns(&eps, span, bins);
        finals.push(c.last().map_or(f64::NAN, |p| p.1));
        session_reach.push(first_reaching(&c, options.level));
        curves.push(c);
        if let Some(o) = info.optimal_episode_return {
            optimal = Some(o);
            let r = cumulative_regret(&eps, o, span, bins);
            regret_finals.push(r.last().map_or(f64::NAN, |p| p.1));
            regrets.push(r);
        }
    }
    let reward = mean_std(&curves);
    let reward_band = reward
        .iter()
        .filter_map(|&(x, _, _)| {
            let ys: Vec<f64> =
                curves.iter().filter_map(|c| c.iter().find(|p| (p.0 - x).abs() < 1e-9).map(|p| p.1)).collect();
            mean_interval(&ys).map(|i| (x, i.low, i.high))
        })
        .collect();
    Ok(GroupStats {
        label: label.to_string(),
        sessions: dirs.len(),
        reward,
        reward_band,
        regret: mean_std(&regrets),
        finals,
        regret_finals,
        session_reach,
        session_spans,
        wall_s,
        steps_per_s,
        optimal,
        level: options.level,
    })
}

impl GroupStats {
    /// The first step where the mean reward curve reaches the level.
    pub fn mean_reaches_level(&self) -> Option<f64> {
        let mean_curve: Vec<(f64, f64)> = self.reward.iter().map(|p| (p.0, p.1)).collect();
        first_reaching(&mean_curve, self.level)
    }

    /// Each session's env steps to the level, its span when it never reaches it (censored).
    pub fn steps_to_level(&self) -> Vec<f64> {
        self.session_reach.iter().zip(&self.session_spans).map(|(r, span)| r.unwrap_or(*span)).collect()
    }

    /// The group's entry of sessions.json / curves.json / study.json.
    pub fn record(&self) -> GroupRecord {
        // serde_json writes a NaN mean as null; so does the record.
        let finite = |x: f64| x.is_finite().then_some(x);
        GroupRecord {
            format_version: records::FORMAT_VERSION,
            label: self.label.clone(),
            sessions: self.sessions,
            final_binned_return_mean: self.reward.last().and_then(|p| finite(p.1)),
            final_binned_return_std: self.reward.last().and_then(|p| finite(p.2)),
            final_binned_return_per_session: self.finals.clone(),
            cumulative_regret_mean: self.regret.last().and_then(|p| finite(p.1)),
            cumulative_regret_std: self.regret.last().and_then(|p| finite(p.2)),
            cumulative_regret_per_session: self.regret_finals.clone(),
            level: self.level,
            first_step_mean_reaches_level: self.mean_reaches_level(),
            first_step_reaching_level_per_session: self.session_reach.clone(),
            wall_s_mean: mean(&self.wall_s).and_then(finite),
            steps_per_s_mean: mean(&self.steps_per_s).and_then(finite),
        }
    }
}

/// Figures over sessions: mean ± std of the binned episodic reward, and cumulative regret; the
/// report per group has the final binned return, the cumulative regret, the first step where
/// the mean curve reaches `options.level`, and the runs' mean wall time and env steps/s.
pub fn plot_sessions(
    groups: &[(String, Vec<PathBuf>)],
    out: &Path,
    title: &str,
    options: CurveOptions,
) -> anyhow::Result<Vec<GroupRecord>> {
    let mut reward_series = Vec::new();
    let mut regret_series = Vec::new();
    let mut report = Vec::new();
    let mut optimal = None;
    for (label, dirs) in groups {
        let g = group_stats(label, dirs, options)?;
        optimal = optimal.or(g.optimal);
        report.push(g.record());
        reward_series.push((format!("{label} (mean ± std, {} sessions)", dirs.len()), g.reward));
        if !g.regret.is_empty() {
            regret_series.push((label.clone(), g.regret));
        }
    }
    std::fs::create_dir_all(out)?;
    plot::lines_png(
        &out.join("sessions_reward.png"),
        &format!("{title}: episodic reward"),
        options.x.label(),
        "episodic reward",
        &reward_series,
        optimal.map(|o| (o, "maximum")),
    )?;
    if !regret_series.is_empty() {
        plot::lines_png(
            &out.join("sessions_regret.png"),
            &format!("{title}: cumulative regret (optimal − episodic reward, summed)"),
            options.x.label(),
            "cumulative regret",
            &regret_series,
            None,
        )?;
    }
    Ok(report)
}

/// The runs a folder stands for: itself when it holds a run, else the runs directly inside it
/// (a `--sessions` folder's session-0 … session-K−1), sorted by path.
///
/// # Errors
/// The folder cannot be read.
pub fn runs_in(dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    if RunDir::new(dir).holds_run() {
        return Ok(vec![dir.to_path_buf()]);
    }
    let mut runs: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("reading {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| RunDir::new(p).holds_run())
        .collect();
    runs.sort();
    Ok(runs)
}
