//! `ferrogym eval`: Monte Carlo evaluation of a policy, per scenario, with figures.
//!
//! Generic over envs: the scenarios and the env's own metrics (success rates, tracking errors,
//! heatmaps) come from its registry entry (src/envs/evaluation.rs), never from a match on its id.

use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::Args;
use ferrogym::batch::{AutoresetMode, Batch};
use ferrogym::envs::evaluation::{EpisodeHistogram, Metrics, MetricsReport};
use ferrogym::envs::{lookup, EnvEntry, EnvSpec};
use ferrogym::eval::{run_episodes, summarize, EpisodeRecord, Moment};
use indicatif::{ProgressBar, ProgressStyle};
use serde_json::json;

use super::common::{make_actor, EnvArgs, PolicyChoice, VideoArgs};

/// Arguments of `ferrogym eval`.
#[derive(Args, Debug)]
pub struct EvalArgs {
    /// The env (id, or a training run folder: `ferrogym eval runs/NAME` evaluates that run's
    /// policy on its env and env config).
    #[command(flatten)]
    pub env: EnvArgs,
    /// Episodes per scenario.
    #[arg(long, default_value_t = 500)]
    pub episodes: usize,
    /// Policy: zero, random, or a training run folder (default: the run given as the env, else
    /// zero). Trained policies act deterministically: the Gaussian's mean (PPO, A2C, ACKTR, TRPO),
    /// SAC's squashed mean, DDPG's and TD3's actor output, clipped to the action bounds.
    #[arg(long)]
    pub policy: Option<PolicyChoice>,
    /// Scenario (repeatable): `baseline`, a named config patch the env offers (`ferrogym envs`
    /// lists them; e.g. servicer-sync's robustness cases locked-joint-3 or multi-axis), or `all`.
    #[arg(long = "scenario", default_value = "baseline")]
    pub scenarios: Vec<String>,
    /// Seed: env i of a scenario's batch is seeded with SEED + i.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Folder for eval.json and the figures.
    #[arg(long, default_value = "runs/eval")]
    pub out: PathBuf,
    /// After the scenarios, evaluate through these values of one env config key in turn and plot
    /// the reward per step against simulated time, e.g. capsule-track's adaptation to new
    /// stomachs (paper 000 Fig. 10): `--sweep stomach=test-0,test-1,test-2`. A frozen policy
    /// shows how it transfers; train with `ferrogym train --init-from RUN` to see it adapt.
    #[arg(long, value_name = "KEY=V1,V2,…")]
    pub sweep: Option<String>,
    /// Write MP4 videos of the first episode of envs 0..K (--videos) of each scenario into
    /// DIR/SCENARIO/episode-I.mp4.
    #[arg(long, value_name = "DIR")]
    pub video: Option<PathBuf>,
    /// With --video: how many episodes to record (one per env, so at most --num-envs).
    #[arg(long, default_value_t = 1)]
    pub videos: usize,
    /// How the videos look.
    #[command(flatten)]
    pub look: VideoArgs,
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
    args: &'a EvalArgs,
    entry: &'static EnvEntry,
    choice: PolicyChoice,
    policy_name: String,
}

impl Evaluator<'_> {
    /// Runs `--episodes` episodes of the env with `config`.
    fn evaluate(&self, config: &serde_json::Value, label: &str) -> anyhow::Result<Evaluation> {
        let mut batch = self.args.env.batch(self.entry.id, config, AutoresetMode::NextStep)?;
        let spec = batch.spec().clone();
        let mut metrics = self.entry.metrics.map(|make| make(&spec, batch.num_envs()));
        let bar = ProgressBar::new(self.args.episodes as u64).with_style(
            ProgressStyle::with_template(&format!(
                "{{spinner}} {label:<16} {{bar:40}} {{pos}}/{{len}} episodes  eta {{eta}}"
            ))
            .expect("valid template"),
        );
        let mut actor = make_actor(&self.choice, &spec, self.args.seed ^ 0xE7A1)?;
        let mut steps = 0u64;
        let mut ends = Vec::new();
        let mut videos = match &self.args.video {
            Some(dir) => Some(ferrogym::video::EpisodeVideos::new(
                &batch,
                self.args.videos,
                &dir.join(label),
                self.args.look.request(),
                self.args.look.overlay,
            )?),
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
            self.args.episodes,
            self.args.seed,
            actor.as_mut(),
            metrics.as_deref_mut().map(|m| m as &mut dyn Metrics),
            &mut observe,
            |d| bar.set_position(d as u64),
        )?;
        if let Some(e) = video_error {
            return Err(e.into());
        }
        if let Some(v) = videos {
            for path in v.finish()? {
                eprintln!("wrote {}", path.display());
            }
        }
        bar.finish_and_clear();
        Ok(Evaluation { records, metrics, spec, ends })
    }

    /// The env's metrics report for a finished evaluation (empty when the env has none).
    fn metrics_report(&self, e: &Evaluation, name: &str) -> anyhow::Result<MetricsReport> {
        Ok(match &e.metrics {
            Some(m) => m.report(name, &self.args.out, &self.policy_name)?,
            None => MetricsReport::default(),
        })
    }
}

/// The scenarios named on the command line, from the env's own list.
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

/// `--sweep KEY=V1,V2,…` as the key and its values (each parsed as JSON, else a string).
fn parse_sweep(text: &str) -> anyhow::Result<(String, Vec<serde_json::Value>)> {
    let (key, values) =
        text.split_once('=').ok_or_else(|| anyhow::anyhow!("--sweep expects KEY=V1,V2,…, got {text:?}"))?;
    let values: Vec<serde_json::Value> = values
        .split(',')
        .map(str::trim)
        .filter(|v| !v.is_empty())
        .map(|v| serde_json::from_str(v).unwrap_or_else(|_| serde_json::Value::String(v.to_string())))
        .collect();
    anyhow::ensure!(!values.is_empty(), "--sweep {key}= names no values");
    Ok((key.trim().to_string(), values))
}

/// The lines printed for a scenario's episodes: returns, lengths, task metrics at the end.
fn print_summary(name: &str, e: &Evaluation, s: &ferrogym::eval::Summary, report: &MetricsReport) {
    println!(
        "{name:<16} {} episodes  return {:>10.2} ± {:<9.2} length {:>7.1}",
        s.episodes, s.mean_return, s.std_return, s.mean_length
    );
    let at_end: Vec<String> = e
        .spec
        .info
        .iter()
        .zip(&s.final_info_mean)
        .filter(|(i, _)| !i.reward_term)
        .map(|(i, v)| {
            format!("{} {v:.4}{}", i.name, if i.unit.is_empty() { String::new() } else { format!(" {}", i.unit) })
        })
        .collect();
    if !at_end.is_empty() {
        println!("{:<16} at episode end (mean): {}", "", at_end.join(", "));
    }
    for line in &report.lines {
        println!("{:<16} {line}", "");
    }
}

/// One figure per histogram the env's metrics asked for, a series per scenario.
fn write_histograms(out: &Path, policy: &str, hists: &[(String, EpisodeHistogram)]) -> anyhow::Result<()> {
    let mut files: Vec<&str> = hists.iter().map(|(_, h)| h.file).collect();
    files.sort_unstable();
    files.dedup();
    for file in files {
        let of_file: Vec<&(String, EpisodeHistogram)> = hists.iter().filter(|(_, h)| h.file == file).collect();
        let first = &of_file[0].1;
        let series: Vec<(String, Vec<f64>)> = of_file.iter().map(|(n, h)| (n.clone(), h.values.clone())).collect();
        let max = series.iter().flat_map(|(_, v)| v.iter().copied()).fold(first.x_min_range, f64::max);
        let png = out.join(file);
        ferrogym::plot::histogram_png(
            &png,
            &format!("{} ({policy} policy)", first.title),
            &first.x_label,
            &series,
            30,
            max,
        )?;
        println!("wrote {}", png.display());
    }
    Ok(())
}

/// Runs the command.
pub fn run(args: EvalArgs) -> anyhow::Result<()> {
    anyhow::ensure!(args.episodes >= 1, "--episodes must be at least 1");
    let env = args.env.resolve()?;
    let entry = lookup(&env.id)?;
    let choice = PolicyChoice::or_run(args.policy.clone(), &env);
    let policy_name = choice.name();
    let scenario_list = scenarios(entry, &args.scenarios)?;
    let sweep = args.sweep.as_deref().map(parse_sweep).transpose()?;
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let ev = Evaluator { args: &args, entry, choice, policy_name };
    let mut report = Vec::new();
    let mut hists = Vec::new();
    for (name, patch) in scenario_list {
        let config = patched(&env.config, &patch);
        let e = ev.evaluate(&config, &name)?;
        let s = summarize(&e.records);
        let m = ev.metrics_report(&e, &name)?;
        print_summary(&name, &e, &s, &m);
        if let Some(h) = m.histogram.clone() {
            hists.push((name.clone(), h));
        }
        report
            .push(json!({"scenario": name, "config": config, "summary": s, "metrics": m.json, "episodes": e.records}));
    }
    let mut sweep_report = serde_json::Value::Null;
    if let Some((key, values)) = &sweep {
        let mut series = Vec::new();
        let mut rows = Vec::new();
        let mut t0 = 0.0;
        for value in values {
            let label = value.as_str().map_or_else(|| value.to_string(), str::to_string);
            let config = patched(&env.config, &json!({ key.as_str(): value }));
            let e = ev.evaluate(&config, &label)?;
            let dt = e.spec.control_period_s / 60.0;
            let pts: Vec<(f64, f64, f64)> = e.ends.iter().map(|&(s, r)| (t0 + s as f64 * dt, r, 0.0)).collect();
            t0 = pts.last().map_or(t0, |p| p.0);
            let s = summarize(&e.records);
            let m = ev.metrics_report(&e, &format!("{key}-{label}"))?;
            println!("{label:<16} mean reward per step {:.3}", s.mean_return / s.mean_length.max(1.0));
            for line in &m.lines {
                println!("{:<16} {line}", "");
            }
            rows.push(json!({ "key": key, "value": value, "summary": s, "metrics": m.json }));
            series.push((label, pts));
        }
        let png = args.out.join("sweep.png");
        ferrogym::plot::lines_png(
            &png,
            &format!("{}: reward per step through {key} ({} policy)", env.id, ev.policy_name),
            "simulated time (min)",
            "mean reward per step (episode)",
            &series,
            None,
        )?;
        println!("wrote {}", png.display());
        sweep_report = json!(rows);
    }
    let json_path = args.out.join("eval.json");
    let doc = json!({
        "env": env.id,
        "policy": ev.policy_name,
        "seed": args.seed,
        "mujoco_library": ferrogym::mujoco::library::loaded_name(),
        "scenarios": report,
        "sweep": sweep_report,
    });
    std::fs::write(&json_path, serde_json::to_string_pretty(&doc)?)?;
    println!("wrote {}", json_path.display());
    write_histograms(&args.out, &ev.policy_name, &hists)?;
    Ok(())
}
