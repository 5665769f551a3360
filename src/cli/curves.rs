//! `ferrogym curves`: training sessions side by side (the figures and statistics are
//! ferrogym::experiment::curves').

use std::path::PathBuf;

use clap::Args;
use ferrogym::experiment::curves::{plot_sessions, runs_in, CurveOptions, XAxis};
use ferrogym::experiment::records;

/// Arguments of `ferrogym curves`.
#[derive(Args, Debug)]
pub struct CurvesArgs {
    /// Groups as LABEL=DIR: DIR is a `--sessions` folder (its session-* runs) or one run; a label
    /// given again adds DIR's runs to its group.
    /// Example: "with GC=runs/gc" "without GC=runs/nogc" "PPO=runs/ppo-s0" "PPO=runs/ppo-s1"
    #[arg(required = true)]
    pub groups: Vec<String>,
    /// Figure title.
    #[arg(long, default_value = "training sessions")]
    pub title: String,
    /// Output folder for sessions_reward.png, sessions_regret.png and curves.json.
    #[arg(long)]
    pub out: PathBuf,
    /// Compare the first N env steps of every run (runs trained longer are cut there), e.g. to
    /// put learners trained for different budgets side by side at equal steps.
    #[arg(long, value_name = "N")]
    pub steps: Option<u64>,
    /// The return level whose first crossing by each group's mean curve curves.json reports.
    #[arg(long, default_value_t = 30_000.0)]
    pub level: f64,
    /// What the x axis counts: env steps, or finished episodes (then --steps counts episodes and
    /// the crossings in curves.json are episode numbers).
    #[arg(long, value_enum, default_value_t = XAxis::Steps)]
    pub x: XAxis,
}

/// Runs `ferrogym curves`.
pub fn run(args: CurvesArgs) -> anyhow::Result<()> {
    let mut groups = Vec::new();
    for g in &args.groups {
        let (label, dir) = g.split_once('=').ok_or_else(|| anyhow::anyhow!("expected LABEL=DIR, got {g:?}"))?;
        let dir = PathBuf::from(dir);
        let runs = runs_in(&dir)?;
        anyhow::ensure!(!runs.is_empty(), "{} holds no training runs", dir.display());
        match groups.iter_mut().find(|(l, _): &&mut (String, Vec<PathBuf>)| l == label) {
            Some((_, existing)) => existing.extend(runs),
            None => groups.push((label.to_string(), runs)),
        }
    }
    let report = plot_sessions(
        &groups,
        &args.out,
        &args.title,
        CurveOptions { steps: args.steps, level: args.level, x: args.x },
    )?;
    records::write(&args.out.join("curves.json"), &report)?;
    println!("{}", serde_json::to_string_pretty(&report)?);
    println!("wrote {}", args.out.display());
    Ok(())
}
