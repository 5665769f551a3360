//! `ferrogym eval`: Monte Carlo evaluation of a policy, per scenario, with figures.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use ferrogym::batch::AutoresetMode;
use ferrogym::envs::servicer::SUCCESS_HOLD_S;
use ferrogym::eval::{run_episodes, summarize, TrackingStats, HEAT_NX, HEAT_NY, TOLERANCES};
use indicatif::{ProgressBar, ProgressStyle};
use serde_json::json;

use super::common::{make_actor, EnvArgs, PolicyChoice};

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
    /// zero). Trained policies act deterministically (the Gaussian's mean).
    #[arg(long)]
    pub policy: Option<PolicyChoice>,
    /// Scenario presets (repeatable), applied over the config: for servicer-sync baseline,
    /// sync-error, large-target, nav-noise, locked-joint-1 … locked-joint-7, multi-axis, or all.
    #[arg(long = "scenario", default_value = "baseline")]
    pub scenarios: Vec<String>,
    /// Seed: env i of a scenario's batch is seeded with SEED + i.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Folder for eval.json and the figures.
    #[arg(long, default_value = "runs/eval")]
    pub out: PathBuf,
    /// capsule-track: after the scenarios, move the policy through these stomachs in turn
    /// (comma-separated, e.g. test-0,test-1,test-2; `tests` for all 12) and plot reward against
    /// time (the paper's Fig. 10). A frozen policy shows how it transfers; train with
    /// `ferrogym train --init-from RUN` on a new stomach to see it adapt.
    #[arg(long)]
    pub adaptation: Option<String>,
}

/// One scenario's evaluation: the episodes, tracking statistics where the env has them, the
/// env's spec, and (step, reward per step) at each episode's end.
type ScenarioResult = (Vec<ferrogym::eval::EpisodeRecord>, Option<TrackingStats>, ferrogym::envs::EnvSpec, Vec<(u64, f64)>);

/// One scenario's episodes plus the step count, with tracking statistics where the env has them.
fn evaluate(
    env_args: &EnvArgs,
    env_id: &str,
    config: &serde_json::Value,
    choice: &PolicyChoice,
    episodes: usize,
    seed: u64,
    label: &str,
) -> anyhow::Result<ScenarioResult> {
    let mut batch = env_args.batch(env_id, config, AutoresetMode::NextStep)?;
    let spec = batch.spec().clone();
    let k = spec.info.len();
    let mut tracking = TrackingStats::for_spec(&spec, batch.num_envs());
    let bar = ProgressBar::new(episodes as u64).with_style(
        ProgressStyle::with_template(&format!("{{spinner}} {label:<16} {{bar:40}} {{pos}}/{{len}} episodes  eta {{eta}}")).expect("valid template"),
    );
    let mut actor = make_actor(choice, &spec, seed ^ 0xE7A1)?;
    let mut steps = 0u64;
    let mut ends = Vec::new();
    let mut observe = |out: &ferrogym::batch::BatchOutput| {
        steps += 1;
        if let Some(t) = tracking.as_mut() {
            t.observe(out, k);
        }
        for i in 0..out.rows {
            if (out.terminated[i] || out.truncated[i]) && out.episode_length[i] > 0 {
                ends.push((steps, out.episode_return[i] / f64::from(out.episode_length[i])));
            }
        }
    };
    let records = run_episodes(&mut batch, episodes, seed, actor.as_mut(), &mut observe, |d| bar.set_position(d as u64))?;
    bar.finish_and_clear();
    Ok((records, tracking, spec, ends))
}

fn tracking_report(name: &str, t: &TrackingStats, out: &std::path::Path, policy_name: &str) -> anyhow::Result<serde_json::Value> {
    let (et, eo, n) = t.last_motions(100);
    println!(
        "{:<16} last {n} motions: translational error {et:.2} mm, orientational error {eo:.3} rad (paper's criterion: 3.0 mm and 0.05 rad: {})",
        "",
        if et <= 3.0 && eo <= 0.05 { "met" } else { "not met" }
    );
    let png = out.join(format!("reward_heatmap_{name}.png"));
    ferrogym::plot::heatmap_png(
        &png,
        &format!("{name}: normalised reward over the workspace, 600 cells ({policy_name} policy)"),
        ("x (cm)", "y (cm)"),
        (HEAT_NX, HEAT_NY),
        ((-15.0, 15.0), (-10.0, 10.0)),
        &t.normalized_heatmap(),
    )?;
    println!("wrote {}", png.display());
    Ok(json!({"motions": t.motions.len(), "last_motions": n, "translational_error_mm": et, "orientational_error_rad": eo,
              "criterion_met": et <= 3.0 && eo <= 0.05, "heatmap": png.file_name().map(|f| f.to_string_lossy().to_string())}))
}

const SERVICER_SCENARIOS: &[(&str, &str)] = &[
    ("baseline", "{}"),
    ("sync-error", r#"{"sync_error_deg_s": 0.5}"#),
    ("large-target", r#"{"target_radius_m": 0.645}"#),
    ("nav-noise", r#"{"nav_noise": 0.01}"#),
    ("locked-joint-1", r#"{"locked_joint": 1}"#),
    ("locked-joint-2", r#"{"locked_joint": 2}"#),
    ("locked-joint-3", r#"{"locked_joint": 3}"#),
    ("locked-joint-4", r#"{"locked_joint": 4}"#),
    ("locked-joint-5", r#"{"locked_joint": 5}"#),
    ("locked-joint-6", r#"{"locked_joint": 6}"#),
    ("locked-joint-7", r#"{"locked_joint": 7}"#),
    ("multi-axis", r#"{"multi_axis": true}"#),
];

fn scenarios(env: &str, names: &[String]) -> anyhow::Result<Vec<(String, serde_json::Value)>> {
    let table: &[(&str, &str)] = if env == "servicer-sync" { SERVICER_SCENARIOS } else { &[("baseline", "{}")] };
    let mut out = Vec::new();
    for name in names {
        if name == "all" {
            out.extend(table.iter().map(|(n, c)| (n.to_string(), serde_json::from_str(c).expect("valid preset"))));
            continue;
        }
        let (n, c) = table.iter().find(|(n, _)| n == name).ok_or_else(|| {
            anyhow::anyhow!(
                "unknown scenario {name:?} for {env}; known: {}",
                table.iter().map(|(n, _)| *n).collect::<Vec<_>>().join(", ")
            )
        })?;
        out.push((n.to_string(), serde_json::from_str(c).expect("valid preset")));
    }
    Ok(out)
}

/// Runs the command.
pub fn run(args: EvalArgs) -> anyhow::Result<()> {
    anyhow::ensure!(args.episodes >= 1, "--episodes must be at least 1");
    let env = args.env.resolve()?;
    let choice = args.policy.clone().or(env.run.clone().map(PolicyChoice::Run)).unwrap_or(PolicyChoice::Zero);
    let policy_name = match &choice {
        PolicyChoice::Zero => "zero".to_string(),
        PolicyChoice::Random => "random".to_string(),
        PolicyChoice::Run(p) => p.display().to_string(),
    };
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let base = env.config.clone();
    let mut report = Vec::new();
    let mut stretches = Vec::new();
    for (name, patch) in scenarios(&env.id, &args.scenarios)? {
        let mut config = base.clone();
        for (k, v) in patch.as_object().expect("presets are maps") {
            config.as_object_mut().expect("configs are maps").insert(k.clone(), v.clone());
        }
        let (records, tracking, spec, _) = evaluate(&args.env, &env.id, &config, &choice, args.episodes, args.seed, &name)?;
        let s = summarize(&records, SUCCESS_HOLD_S);
        print!("{name:<16} {} episodes  return {:>10.2} ± {:<9.2} length {:>7.1}", s.episodes, s.mean_return, s.std_return, s.mean_length);
        for ((m, d), r) in TOLERANCES.iter().zip(&s.success_rate) {
            print!("  {{{:.1} cm, {} deg}} {:>5.1}%", m * 100.0, d, r * 100.0);
        }
        println!();
        let metrics: Vec<String> = spec
            .info
            .iter()
            .zip(&s.final_info_mean)
            .filter(|(i, _)| !i.reward_term)
            .map(|(i, v)| format!("{} {v:.4}{}", i.name, if i.unit.is_empty() { String::new() } else { format!(" {}", i.unit) }))
            .collect();
        if !metrics.is_empty() {
            println!("{:<16} at episode end (mean): {}", "", metrics.join(", "));
        }
        if !s.success_rate.is_empty() {
            stretches.push((name.clone(), records.iter().map(|r| r.longest_stretch_s[0]).collect::<Vec<f64>>()));
        }
        let track = match &tracking {
            Some(t) => tracking_report(&name, t, &args.out, &policy_name)?,
            None => serde_json::Value::Null,
        };
        report.push(json!({"scenario": name, "config": config, "summary": s, "tracking": track, "episodes": records}));
    }
    let mut adaptation = serde_json::Value::Null;
    if let Some(list) = &args.adaptation {
        anyhow::ensure!(env.id == "capsule-track", "--adaptation is for capsule-track");
        let stomachs: Vec<String> = if list == "tests" { (0..12).map(|k| format!("test-{k}")).collect() } else { list.split(',').map(|s| s.trim().to_string()).collect() };
        let mut series = Vec::new();
        let mut rows = Vec::new();
        let mut t0 = 0.0;
        for st in &stomachs {
            let mut config = base.clone();
            config.as_object_mut().expect("configs are maps").insert("stomach".into(), json!(st));
            let (records, tracking, spec, ends) = evaluate(&args.env, &env.id, &config, &choice, args.episodes, args.seed, st)?;
            let dt = spec.control_period_s / 60.0;
            let pts: Vec<(f64, f64, f64)> = ends.iter().map(|&(s, r)| (t0 + s as f64 * dt, r, 0.0)).collect();
            t0 = pts.last().map_or(t0, |p| p.0);
            let (et, eo, _) = tracking.as_ref().map_or((f64::NAN, f64::NAN, 0), |t| t.last_motions(100));
            let s = summarize(&records, SUCCESS_HOLD_S);
            println!("{st:<16} mean reward per step {:.3}; last 100 motions {et:.2} mm, {eo:.3} rad", s.mean_return / s.mean_length.max(1.0));
            rows.push(json!({"stomach": st, "mean_return": s.mean_return, "translational_error_mm": et, "orientational_error_rad": eo}));
            series.push((st.clone(), pts));
        }
        let png = args.out.join("adaptation.png");
        ferrogym::plot::lines_png(&png, &format!("capsule-track: reward per step through new stomachs ({policy_name} policy)"), "simulated time (min)", "mean reward per step (episode)", &series, None)?;
        println!("wrote {}", png.display());
        adaptation = json!(rows);
    }
    let json_path = args.out.join("eval.json");
    std::fs::write(&json_path, serde_json::to_string_pretty(&json!({
        "env": env.id, "policy": policy_name, "seed": args.seed,
        "success_hold_s": SUCCESS_HOLD_S, "tolerances_m_deg": TOLERANCES, "scenarios": report, "adaptation": adaptation,
    }))?)?;
    println!("wrote {}", json_path.display());
    if !stretches.is_empty() {
        let png = args.out.join("longest_stretch.png");
        let max = stretches.iter().flat_map(|(_, v)| v.iter().copied()).fold(SUCCESS_HOLD_S * 2.0, f64::max);
        ferrogym::plot::histogram_png(
            &png,
            &format!("{}: longest stretch within {{5 cm, 5 deg}} per episode ({policy_name} policy)", env.id),
            "longest consecutive time within tolerance (s)",
            &stretches,
            30,
            max,
        )?;
        println!("wrote {}", png.display());
    }
    Ok(())
}
