//! Monte Carlo evaluation of a policy on an env, per scenario and through a sweep of one config
//! key: [`evaluate`] takes an [`EvalRequest`], writes eval.json ([`EvalReport`]) and the figures
//! into the request's folder, and tells a [`EvalEvent`] callback what happens on the way.
//!
//! Generic over envs: the scenarios and the env's own metrics (success rates, tracking errors,
//! heatmaps) come from its registry entry (src/envs/evaluation.rs), never from a match on its id.

use std::path::{Path, PathBuf};

use anyhow::Context;
use serde_json::json;

use super::policy::{make_actor, PolicyChoice};
use super::records::{self, EvalReport, ScenarioRecord, SweepRecord};
use crate::batch::{AutoresetMode, Batch, BatchOptions};
use crate::envs::evaluation::{EpisodeHistogram, Metrics, MetricsReport};
use crate::envs::{lookup, EnvContext, EnvEntry, EnvSpec};
use crate::eval::{run_episodes, summarize, EpisodeRecord, Moment, Summary};
use crate::frames::FrameRequest;

/// Videos of an evaluation's first episodes.
#[derive(Clone, Debug)]
pub struct VideoRequest {
    /// Folder: DIR/SCENARIO/episode-I.mp4.
    pub dir: PathBuf,
    /// Episodes recorded per scenario (one per env, so at most the batch's envs).
    pub count: usize,
    /// Camera, size and shadows of the frames.
    pub frame: FrameRequest,
    /// Write the step, last reward and return over each frame.
    pub overlay: bool,
}

/// One evaluation: a policy on an env, per scenario, and optionally through a sweep.
#[derive(Clone, Debug)]
pub struct EvalRequest {
    /// Registered env id.
    pub env: String,
    /// The env's config (each scenario patches it).
    pub config: serde_json::Value,
    /// Models directory the `mjcf` env may load from.
    pub models_dir: PathBuf,
    /// Envs in each scenario's batch.
    pub num_envs: usize,
    /// Worker threads (0: one per core).
    pub threads: usize,
    /// Episodes per scenario (and per sweep value).
    pub episodes: usize,
    /// The policy that acts (deterministically for a trained one).
    pub policy: PolicyChoice,
    /// Scenario names: `baseline`, a patch the env offers, or `all`.
    pub scenarios: Vec<String>,
    /// Seed: env i of a scenario's batch is seeded SEED + i.
    pub seed: u64,
    /// Folder for eval.json and the figures.
    pub out: PathBuf,
    /// After the scenarios, these values of one config key in turn (reward per step against
    /// simulated time, sweep.png).
    pub sweep: Option<(String, Vec<serde_json::Value>)>,
    /// Videos of the first episodes, if wanted.
    pub video: Option<VideoRequest>,
}

impl EvalRequest {
    /// A request for `episodes` episodes of `policy` on `env` with `config`, baseline scenario
    /// only, one env per episode up to 16, seed 0, no sweep or videos, models from "models".
    pub fn new(env: &str, config: serde_json::Value, policy: PolicyChoice, episodes: usize, out: &Path) -> Self {
        EvalRequest {
            env: env.to_string(),
            config,
            models_dir: PathBuf::from("models"),
            num_envs: episodes.clamp(1, 16),
            threads: 0,
            episodes,
            policy,
            scenarios: vec!["baseline".into()],
            seed: 0,
            out: out.to_path_buf(),
            sweep: None,
            video: None,
        }
    }
}

/// What [`evaluate`] tells its caller on the way.
pub enum EvalEvent<'a> {
    /// A scenario (or sweep value) `label` starts: `episodes` episodes.
    Started {
        /// Its label.
        label: &'a str,
        /// Episodes it runs.
        episodes: usize,
    },
    /// Episodes done in the running scenario.
    Progress(usize),
    /// The running scenario's episodes are done.
    Finished,
    /// A scenario's results.
    Scenario {
        /// The record written to eval.json.
        record: &'a ScenarioRecord,
        /// The env's spec (names and units of the info scalars of `summary.final_info_mean`).
        spec: &'a EnvSpec,
        /// The lines the env's metrics report.
        lines: &'a [String],
    },
    /// A sweep value's results.
    SweepValue {
        /// Its label.
        label: &'a str,
        /// Returns and lengths.
        summary: &'a Summary,
        /// The lines the env's metrics report.
        lines: &'a [String],
    },
    /// A file was written.
    Wrote(&'a Path),
}

/// What evaluating one config gave.
struct Evaluation {
    records: Vec<EpisodeRecord>,
    metrics: Option<Box<dyn Metrics>>,
    spec: EnvSpec,
    /// (batch step, mean reward per step) of every episode that ended, in order.
    ends: Vec<(u64, f64)>,
}

/// Everything one evaluation needs besides the config.
struct Evaluator<'a> {
    req: &'a EvalRequest,
    entry: &'static EnvEntry,
    policy_name: String,
}

impl Evaluator<'_> {
    /// Runs the request's episodes of the env with `config`.
    fn evaluate(
        &self,
        config: &serde_json::Value,
        label: &str,
        events: &mut dyn FnMut(EvalEvent<'_>),
    ) -> anyhow::Result<Evaluation> {
        let req = self.req;
        let ctx = EnvContext::new(&req.models_dir);
        let options = BatchOptions { threads: req.threads, autoreset: AutoresetMode::NextStep };
        let mut batch = Batch::new(&ctx, self.entry.id, config, req.num_envs, options)?;
        let spec = batch.spec().clone();
        let mut metrics = self.entry.metrics.map(|make| make(&spec, batch.num_envs()));
        events(EvalEvent::Started { label, episodes: req.episodes });
        let mut actor = make_actor(&req.policy, &spec, config, req.seed ^ 0xE7A1)?;
        let mut steps = 0u64;
        let mut ends = Vec::new();
        let mut videos = match &req.video {
            Some(v) => {
                Some(crate::video::EpisodeVideos::new(&batch, v.count, &v.dir.join(label), v.frame.clone(), v.overlay)?)
            }
            None => None,
        };
        let mut video_error = None;
        let mut observe = |moment: Moment, batch: &Batch| {
            if let Some(v) = videos.as_mut().filter(|_| video_error.is_none()) {
                let r = match moment {
                    Moment::Reset => v.start(batch),
                    Moment::Step => v.after_step(batch),
                };
                video_error = r.err();
            }
            if moment == Moment::Reset {
                return;
            }
            let out = batch.output();
            steps += 1;
            for i in 0..out.rows {
                if (out.terminated[i] || out.truncated[i]) && out.episode_length[i] > 0 {
                    ends.push((steps, out.episode_return[i] / f64::from(out.episode_length[i])));
                }
            }
        };
        let records = run_episodes(
            &mut batch,
            req.episodes,
            req.seed,
            actor.as_mut(),
            metrics.as_deref_mut().map(|m| m as &mut dyn Metrics),
            &mut observe,
            |d| events(EvalEvent::Progress(d)),
        )?;
        if let Some(e) = video_error {
            return Err(e.into());
        }
        if let Some(v) = videos {
            for path in v.finish()? {
                events(EvalEvent::Wrote(&path));
            }
        }
        events(EvalEvent::Finished);
        Ok(Evaluation { records, metrics, spec, ends })
    }

    /// The env's metrics report for a finished evaluation (empty when the env has none), its
    /// figures drawn into the request's folder.
    fn metrics_report(
        &self,
        e: &Evaluation,
        name: &str,
        events: &mut dyn FnMut(EvalEvent<'_>),
    ) -> anyhow::Result<MetricsReport> {
        let report = match &e.metrics {
            Some(m) => m.report(name, &self.policy_name)?,
            None => MetricsReport::default(),
        };
        for (file, figure) in &report.figures {
            let path = self.req.out.join(file);
            crate::plot::draw(&path, figure)?;
            events(EvalEvent::Wrote(&path));
        }
        Ok(report)
    }
}

/// The scenarios named, from the env's own list.
fn scenarios(entry: &EnvEntry, names: &[String]) -> anyhow::Result<Vec<(String, serde_json::Value)>> {
    let parse = |patch: &str| serde_json::from_str::<serde_json::Value>(patch).expect("scenario patches are JSON");
    let mut out = Vec::new();
    for name in names {
        if name == "all" {
            out.extend(entry.scenarios.iter().map(|s| (s.name.to_string(), parse(s.patch))));
            continue;
        }
        let s = entry.scenarios.iter().find(|s| s.name == name).ok_or_else(|| {
            let known: Vec<&str> = entry.scenarios.iter().map(|s| s.name).collect();
            anyhow::anyhow!("unknown scenario {name:?} for {}; known: {}, all", entry.id, known.join(", "))
        })?;
        out.push((s.name.to_string(), parse(s.patch)));
    }
    Ok(out)
}

/// `config` with the keys of `patch` replaced.
fn patched(config: &serde_json::Value, patch: &serde_json::Value) -> serde_json::Value {
    let mut config = config.clone();
    if let (Some(c), Some(p)) = (config.as_object_mut(), patch.as_object()) {
        c.extend(p.iter().map(|(k, v)| (k.clone(), v.clone())));
    }
    config
}

/// One figure per histogram the env's metrics asked for, a series per scenario.
fn write_histograms(
    out: &Path,
    policy: &str,
    hists: &[(String, EpisodeHistogram)],
    events: &mut dyn FnMut(EvalEvent<'_>),
) -> anyhow::Result<()> {
    let mut files: Vec<&str> = hists.iter().map(|(_, h)| h.file).collect();
    files.sort_unstable();
    files.dedup();
    for file in files {
        let of_file: Vec<&(String, EpisodeHistogram)> = hists.iter().filter(|(_, h)| h.file == file).collect();
        let first = &of_file[0].1;
        let series: Vec<(String, Vec<f64>)> = of_file.iter().map(|(n, h)| (n.clone(), h.values.clone())).collect();
        let max = series.iter().flat_map(|(_, v)| v.iter().copied()).fold(first.x_min_range, f64::max);
        let png = out.join(file);
        crate::plot::histogram_png(
            &png,
            &format!("{} ({policy} policy)", first.title),
            &first.x_label,
            &series,
            30,
            max,
        )?;
        events(EvalEvent::Wrote(&png));
    }
    Ok(())
}

/// Evaluates `req.policy` on `req.env`: every scenario, then the sweep; writes eval.json, the
/// env's figures, the histograms and sweep.png into `req.out`, and returns the report.
///
/// # Errors
/// No episodes asked, an unknown env or scenario, a policy of another env, env and batch errors,
/// I/O errors.
pub fn evaluate(req: &EvalRequest, events: &mut dyn FnMut(EvalEvent<'_>)) -> anyhow::Result<EvalReport> {
    anyhow::ensure!(req.episodes >= 1, "--episodes must be at least 1");
    let entry = lookup(&req.env)?;
    let policy_name = req.policy.name();
    let scenario_list = scenarios(entry, &req.scenarios)?;
    std::fs::create_dir_all(&req.out).with_context(|| format!("creating {}", req.out.display()))?;
    let ev = Evaluator { req, entry, policy_name };
    let mut report = EvalReport::new(&req.env, &ev.policy_name, req.seed);
    let mut hists = Vec::new();
    for (name, patch) in scenario_list {
        let config = patched(&req.config, &patch);
        let e = ev.evaluate(&config, &name, events)?;
        let summary = summarize(&e.records);
        let m = ev.metrics_report(&e, &name, events)?;
        if let Some(h) = m.histogram.clone() {
            hists.push((name.clone(), h));
        }
        let record = ScenarioRecord { scenario: name, config, summary, metrics: m.json, episodes: e.records };
        events(EvalEvent::Scenario { record: &record, spec: &e.spec, lines: &m.lines });
        report.scenarios.push(record);
    }
    if let Some((key, values)) = &req.sweep {
        let mut series = Vec::new();
        let mut rows = Vec::new();
        let mut t0 = 0.0;
        for value in values {
            let label = value.as_str().map_or_else(|| value.to_string(), str::to_string);
            let config = patched(&req.config, &json!({ key.as_str(): value }));
            let e = ev.evaluate(&config, &label, events)?;
            let dt = e.spec.control_period_s / 60.0;
            let pts: Vec<(f64, f64, f64)> = e.ends.iter().map(|&(s, r)| (t0 + s as f64 * dt, r, 0.0)).collect();
            t0 = pts.last().map_or(t0, |p| p.0);
            let summary = summarize(&e.records);
            let m = ev.metrics_report(&e, &format!("{key}-{label}"), events)?;
            events(EvalEvent::SweepValue { label: &label, summary: &summary, lines: &m.lines });
            rows.push(SweepRecord { key: key.clone(), value: value.clone(), summary, metrics: m.json });
            series.push((label, pts));
        }
        let png = req.out.join("sweep.png");
        crate::plot::lines_png(
            &png,
            &format!("{}: reward per step through {key} ({} policy)", req.env, ev.policy_name),
            "simulated time (min)",
            "mean reward per step (episode)",
            &series,
            None,
        )?;
        events(EvalEvent::Wrote(&png));
        report.sweep = Some(rows);
    }
    let json_path = req.out.join("eval.json");
    records::write(&json_path, &report)?;
    events(EvalEvent::Wrote(&json_path));
    write_histograms(&req.out, &ev.policy_name, &hists, events)?;
    Ok(report)
}
