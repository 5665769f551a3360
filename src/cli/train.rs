//! `ferrogym train`: PPO or A2C on the in-process batch engine, with a progress bar, metrics.csv,
//! learning curves, atomic checkpoints (`--resume`), and `--sessions K` seeds with mean ± std and
//! cumulative regret.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::{Args, ValueEnum};
use ferrogym::agent::report::{binned_returns, cumulative_regret, first_reaching, mean_std, read_episodes_csv};
use ferrogym::agent::trainer::{read_json, CheckpointState, IterationMetrics, Trainer};
use ferrogym::agent::{net::NetSpec, write_atomic, Algo, RunInfo, TrainConfig};
use ferrogym::batch::AutoresetMode;
use indicatif::{ProgressBar, ProgressStyle};
use serde_json::json;

use super::common::{config_as_sets, EnvArgs};

/// Learning rule.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum AlgoArg {
    /// Proximal policy optimisation.
    Ppo,
    /// Advantage actor-critic.
    A2c,
}

/// Arguments of `ferrogym train`.
#[derive(Args, Debug)]
pub struct TrainArgs {
    /// Registered env id, e.g. panda-reach.
    pub env: String,
    /// Learning rule (the trainer config's `algo` field wins when it sets one).
    #[arg(long, value_enum, default_value_t = AlgoArg::Ppo)]
    pub algo: AlgoArg,
    /// Trainer config (TOML) over the algorithm's defaults; see src/agent/config.rs or the README
    /// for every field.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// A trainer field as KEY=VALUE (TOML value), applied after --config; repeatable.
    /// Example: --hp learning_rate=1e-4 --hp 'actor_hidden=[300,300,300]'
    #[arg(long = "hp", value_name = "KEY=VALUE")]
    pub hp: Vec<String>,
    /// Env config file (TOML or JSON).
    #[arg(long)]
    pub env_config: Option<PathBuf>,
    /// An env config field as KEY=VALUE; repeatable. Example: --set gravity_compensation=false
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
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
    /// Start from the final policy of another run (same env and network shape), e.g. a
    /// capsule policy moving to a new stomach: `--init-from runs/capsule --set stomach=test-0`.
    #[arg(long)]
    pub init_from: Option<PathBuf>,
    /// No progress bar (log one line per checkpoint instead).
    #[arg(long)]
    pub quiet: bool,
}

fn train_config(args: &TrainArgs) -> anyhow::Result<TrainConfig> {
    let algo = match args.algo {
        AlgoArg::Ppo => Algo::Ppo,
        AlgoArg::A2c => Algo::A2c,
    };
    let mut text = match &args.config {
        Some(p) => std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?,
        None => String::new(),
    };
    let mut extra = Vec::new();
    for kv in &args.hp {
        let (k, v) = kv.split_once('=').ok_or_else(|| anyhow::anyhow!("--hp expects KEY=VALUE, got {kv:?}"))?;
        extra.push(format!("{} = {}", k.trim(), v.trim()));
    }
    if let Some(n) = args.total_steps {
        extra.push(format!("total_steps = {n}"));
    }
    if let Some(n) = args.num_envs {
        extra.push(format!("num_envs = {n}"));
    }
    // Later keys win: drop earlier definitions of the same key from the file's text.
    let keys: Vec<String> = extra.iter().map(|l| l.split('=').next().unwrap_or("").trim().to_string()).collect();
    text = text
        .lines()
        .filter(|l| !keys.iter().any(|k| l.split('=').next().is_some_and(|lk| lk.trim() == k)))
        .collect::<Vec<_>>()
        .join("\n");
    text.push('\n');
    text.push_str(&extra.join("\n"));
    Ok(TrainConfig::from_toml(algo, &text)?)
}

fn env_config(args: &TrainArgs) -> anyhow::Result<serde_json::Value> {
    EnvArgs {
        env: args.env.clone(),
        config: args.env_config.clone(),
        set: args.set.clone(),
        models_dir: args.models_dir.clone(),
        num_envs: 1,
        threads: 1,
    }
    .config_value()
}

fn make_batch(info: &RunInfo, models_dir: &Path) -> anyhow::Result<ferrogym::batch::Batch> {
    let env_args = EnvArgs {
        env: info.env.clone(),
        config: None,
        set: config_as_sets(&info.env_config),
        models_dir: models_dir.to_path_buf(),
        num_envs: info.train.num_envs,
        threads: info.train.threads,
    };
    env_args.batch(AutoresetMode::SameStep)
}

/// Keeps the CSV's header and the rows whose first column is ≤ `keep_upto` (rows written after
/// the checkpoint a resumed run restarts from are dropped).
fn truncate_csv(path: &Path, keep_upto: u64) -> anyhow::Result<()> {
    if !path.exists() {
        return Ok(());
    }
    let text = std::fs::read_to_string(path)?;
    let mut kept = String::new();
    for (i, line) in text.lines().enumerate() {
        let first = line.split(',').next().and_then(|v| v.parse::<u64>().ok());
        if i == 0 || first.is_some_and(|v| v <= keep_upto) {
            kept.push_str(line);
            kept.push('\n');
        }
    }
    write_atomic(path, kept.as_bytes())?;
    Ok(())
}

fn append(path: &Path, header: &str, rows: &[String]) -> anyhow::Result<()> {
    let new = !path.exists();
    let mut f = std::fs::OpenOptions::new().create(true).append(true).open(path)?;
    if new {
        writeln!(f, "{header}")?;
    }
    for r in rows {
        writeln!(f, "{r}")?;
    }
    Ok(())
}

/// Per-run figure: episodic returns (binned, and each episode) against env steps.
fn plot_run(dir: &Path, info: &RunInfo) -> anyhow::Result<()> {
    let eps = read_episodes_csv(&dir.join("episodes.csv"))?;
    let bins = 50usize;
    let curve: Vec<(f64, f64, f64)> = binned_returns(&eps, info.train.total_steps, bins).into_iter().map(|(x, y)| (x, y, 0.0)).collect();
    let raw: Vec<(f64, f64, f64)> = eps.iter().map(|&(s, r)| (s as f64, r, 0.0)).collect();
    let title = format!("{} {:?} seed {}: episodic reward", info.env, info.train.algo, info.seed);
    let mut series = vec![("episodes".to_string(), raw), (format!("mean per {} steps", info.train.total_steps / bins as u64), curve)];
    series.retain(|s| !s.1.is_empty());
    ferrogym::plot::lines_png(
        &dir.join("learning_curve.png"),
        &title,
        "env steps",
        "episodic reward",
        &series,
        info.optimal_episode_return.map(|o| (o, "maximum")),
    )?;
    Ok(())
}

/// Trains one session to completion; returns its final metrics.
fn train_one(args: &TrainArgs, dir: &Path, seed: u64, resume: bool) -> anyhow::Result<(RunInfo, IterationMetrics, Option<(u64, f64)>)> {
    let run_json = dir.join("run.json");
    let mut trainer = if resume {
        let mut info: RunInfo = read_json(&run_json)?;
        if let Some(n) = args.total_steps {
            info.train.total_steps = n;
        }
        write_atomic(&run_json, serde_json::to_string_pretty(&info)?.as_bytes())?;
        let state: CheckpointState = read_json(&dir.join("checkpoint.json"))?;
        truncate_csv(&dir.join("metrics.csv"), state.iteration)?;
        truncate_csv(&dir.join("episodes.csv"), state.global_step)?;
        let batch = make_batch(&info, &args.models_dir)?;
        Trainer::resume(dir, info, batch)?
    } else {
        anyhow::ensure!(
            !run_json.exists(),
            "{} already holds a run; pass --resume to continue it or choose another --out",
            dir.display()
        );
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        let train = train_config(args)?;
        let env_config = env_config(args)?;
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
        };
        let batch = make_batch(&info, &args.models_dir)?;
        let spec = batch.spec().clone();
        info.net = NetSpec::new(&info.train, spec.observation.size(), spec.action.size());
        info.action_low = spec.action.low.clone();
        info.action_high = spec.action.high.clone();
        info.optimal_episode_return = spec.reward_max_per_step.map(|r| r * f64::from(spec.max_episode_steps));
        write_atomic(&run_json, serde_json::to_string_pretty(&info)?.as_bytes())?;
        let mut t = Trainer::new(dir, info, batch)?;
        if let Some(src) = &args.init_from {
            t.init_from(src)?;
        }
        t
    };
    let info = trainer.info.clone();
    let total = trainer.total_iterations();
    let total_steps = total * info.train.batch_size() as u64;
    let bar = if args.quiet { ProgressBar::hidden() } else { ProgressBar::new(total_steps) };
    bar.set_style(
        ProgressStyle::with_template("{spinner} {prefix} {bar:30} {human_pos}/{human_len} steps  {msg}  eta {eta}").expect("valid template"),
    );
    bar.set_prefix(format!("{} seed {seed}", info.env));
    bar.set_position(trainer.global_step);
    let mut last = IterationMetrics::default();
    let mut reached: Option<(u64, f64)> = None;
    let metrics_path = dir.join("metrics.csv");
    let episodes_path = dir.join("episodes.csv");
    while trainer.iteration < total {
        let m = trainer.iterate()?;
        let eps: Vec<String> = trainer
            .take_new_episodes()
            .iter()
            .map(|e| format!("{},{},{:.4},{}", e.global_step, e.env, e.episode_return, e.length))
            .collect();
        append(&episodes_path, "global_step,env,episode_return,length", &eps)?;
        append(&metrics_path, IterationMetrics::CSV_HEADER, &[m.csv_row()])?;
        if let (Some(level), None) = (args.target_return, reached) {
            if m.mean_return >= level {
                reached = Some((m.global_step, m.time_s));
                let line = format!("  seed {seed}: mean return {:.0} ≥ {level} at {} steps, {:.1} s", m.mean_return, m.global_step, m.time_s);
                if args.quiet {
                    eprintln!("{line}");
                } else {
                    bar.println(line);
                }
            }
        }
        bar.set_position(m.global_step);
        bar.set_message(format!("{:>6.0} steps/s  return {:>9.1}  kl {:.4}", m.steps_per_s, m.mean_return, m.approx_kl));
        if m.iteration % info.train.checkpoint_every as u64 == 0 || m.iteration == total {
            trainer.save_checkpoint()?;
            plot_run(dir, &info)?;
            if args.quiet {
                eprintln!(
                    "{} seed {seed}: {} steps, mean return {:.1}, {:.0} steps/s",
                    info.env, m.global_step, m.mean_return, m.global_step as f64 / m.time_s.max(1e-9)
                );
            }
        }
        last = m;
    }
    trainer.save_policy()?;
    bar.finish_and_clear();
    let summary = json!({
        "env": info.env, "algo": info.train.algo, "seed": seed,
        "global_step": last.global_step, "episodes": last.episodes,
        "final_mean_return": last.mean_return, "return_window": info.train.return_window,
        "wall_s": last.time_s, "steps_per_s": last.global_step as f64 / last.time_s.max(1e-9),
        "time_split_s": {"simulation": last.sim_s, "acting": last.act_s, "learning": last.learn_s,
                          "other": last.time_s - last.sim_s - last.act_s - last.learn_s},
        "target_return": args.target_return,
        "reached_target_at": reached.map(|(s, t)| json!({"global_step": s, "wall_s": t})),
    });
    write_atomic(&dir.join("summary.json"), serde_json::to_string_pretty(&summary)?.as_bytes())?;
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

/// Figures over sessions: mean ± std of the binned episodic reward, and cumulative regret.
pub fn plot_sessions(groups: &[(String, Vec<PathBuf>)], out: &Path, title: &str) -> anyhow::Result<serde_json::Value> {
    let bins = 50usize;
    let mut reward_series = Vec::new();
    let mut regret_series = Vec::new();
    let mut report = Vec::new();
    let mut optimal = None;
    for (label, dirs) in groups {
        let mut curves = Vec::new();
        let mut regrets = Vec::new();
        let mut finals = Vec::new();
        for d in dirs {
            let info: RunInfo = read_json(&d.join("run.json"))?;
            let eps = read_episodes_csv(&d.join("episodes.csv"))?;
            let c = binned_returns(&eps, info.train.total_steps, bins);
            finals.push(c.last().map_or(f64::NAN, |p| p.1));
            curves.push(c);
            if let Some(o) = info.optimal_episode_return {
                optimal = Some(o);
                regrets.push(cumulative_regret(&eps, o, info.train.total_steps, bins));
            }
        }
        let ms = mean_std(&curves);
        let mean_curve: Vec<(f64, f64)> = ms.iter().map(|p| (p.0, p.1)).collect();
        let regret = mean_std(&regrets);
        report.push(json!({
            "label": label, "sessions": dirs.len(),
            "final_binned_return_mean": ms.last().map(|p| p.1), "final_binned_return_std": ms.last().map(|p| p.2),
            "final_binned_return_per_session": finals,
            "cumulative_regret_mean": regret.last().map(|p| p.1), "cumulative_regret_std": regret.last().map(|p| p.2),
            "first_step_mean_reaches_30000": first_reaching(&mean_curve, 30_000.0),
        }));
        reward_series.push((format!("{label} (mean ± std, {} sessions)", dirs.len()), ms));
        if !regret.is_empty() {
            regret_series.push((label.clone(), regret));
        }
    }
    std::fs::create_dir_all(out)?;
    ferrogym::plot::lines_png(
        &out.join("sessions_reward.png"),
        &format!("{title}: episodic reward"),
        "env steps",
        "episodic reward",
        &reward_series,
        optimal.map(|o| (o, "maximum")),
    )?;
    if !regret_series.is_empty() {
        ferrogym::plot::lines_png(
            &out.join("sessions_regret.png"),
            &format!("{title}: cumulative regret (optimal − episodic reward, summed)"),
            "env steps",
            "cumulative regret",
            &regret_series,
            None,
        )?;
    }
    Ok(json!(report))
}

/// Runs the command.
pub fn run(args: TrainArgs) -> anyhow::Result<()> {
    anyhow::ensure!(args.sessions >= 1, "--sessions must be at least 1");
    if args.sessions == 1 && !args.out.join("session-0").exists() {
        let (info, m, _) = train_one(&args, &args.out, args.seed, args.resume)?;
        print_final(&format!("{} {:?} seed {}", info.env, info.train.algo, args.seed), &m);
        println!("wrote {} (metrics.csv, episodes.csv, learning_curve.png, policy.json)", args.out.display());
        return Ok(());
    }
    let mut dirs = Vec::new();
    let mut reached = Vec::new();
    for k in 0..args.sessions {
        let dir = args.out.join(format!("session-{k}"));
        let seed = args.seed + k as u64;
        let finished = dir.join("policy.json").exists();
        if args.resume && finished {
            println!("session {k}: already finished, kept");
        } else {
            let resume = args.resume && dir.join("checkpoint.json").exists();
            let (info, m, r) = train_one(&args, &dir, seed, resume)?;
            print_final(&format!("session {k} ({} {:?} seed {seed})", info.env, info.train.algo), &m);
            reached.push(r);
        }
        dirs.push(dir);
    }
    let report = plot_sessions(&[(args.env.clone(), dirs)], &args.out, &args.env)?;
    std::fs::write(args.out.join("sessions.json"), serde_json::to_string_pretty(&report)?)?;
    println!("{}", serde_json::to_string_pretty(&report)?);
    println!("wrote {} (sessions_reward.png, sessions_regret.png, sessions.json)", args.out.display());
    Ok(())
}

/// Arguments of `ferrogym curves`.
#[derive(Args, Debug)]
pub struct CurvesArgs {
    /// Groups as LABEL=DIR: DIR is a `--sessions` folder (its session-* runs) or one run.
    /// Example: "with GC=runs/gc" "without GC=runs/nogc"
    #[arg(required = true)]
    pub groups: Vec<String>,
    /// Figure title.
    #[arg(long, default_value = "training sessions")]
    pub title: String,
    /// Output folder for sessions_reward.png, sessions_regret.png and curves.json.
    #[arg(long)]
    pub out: PathBuf,
}

/// Runs `ferrogym curves`.
pub fn run_curves(args: CurvesArgs) -> anyhow::Result<()> {
    let mut groups = Vec::new();
    for g in &args.groups {
        let (label, dir) = g.split_once('=').ok_or_else(|| anyhow::anyhow!("expected LABEL=DIR, got {g:?}"))?;
        let dir = PathBuf::from(dir);
        let mut runs: Vec<PathBuf> = if dir.join("run.json").exists() {
            vec![dir.clone()]
        } else {
            std::fs::read_dir(&dir)
                .with_context(|| format!("reading {}", dir.display()))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.join("run.json").exists())
                .collect()
        };
        runs.sort();
        anyhow::ensure!(!runs.is_empty(), "{} holds no training runs", dir.display());
        groups.push((label.to_string(), runs));
    }
    let report = plot_sessions(&groups, &args.out, &args.title)?;
    std::fs::write(args.out.join("curves.json"), serde_json::to_string_pretty(&report)?)?;
    println!("{}", serde_json::to_string_pretty(&report)?);
    println!("wrote {}", args.out.display());
    Ok(())
}
