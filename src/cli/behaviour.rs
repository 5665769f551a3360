//! `ferrogym behaviour RUN`: the behaviour analysis of paper 002 section 5.3 (Figures S1–S20);
//! see ferrogym::experiment::behaviour for what it selects, records and writes. This file parses,
//! asks and prints.

use std::path::PathBuf;

use clap::Args;
use ferrogym::experiment::behaviour::{analyse, BehaviourRequest, Selection, MOSTLY};

/// Arguments of `ferrogym behaviour`.
#[derive(Args, Debug)]
pub struct BehaviourArgs {
    /// A training run folder, or a `ferrogym train --sessions K` folder (its session-0 …
    /// session-K−1 are searched in that order).
    pub run: PathBuf,
    /// Training episodic return a session must reach (≥) to be selected; default 55000 (reward
    /// units). The paper writes 5.5×10^5, which exceeds panda-reach's maximum episodic reward
    /// (500 steps × 130 = 65,000): 5.5×10^4 is the likely intended value and the default here.
    #[arg(long, default_value_t = 55_000.0)]
    pub threshold: f64,
    /// How the session is chosen (default trained: evaluate each session's final policy in turn).
    #[arg(long, value_enum, default_value_t = Selection::Trained)]
    pub select: Selection,
    /// Episodes to run the selected policy for (default 10, as the paper).
    #[arg(long, default_value_t = 10)]
    pub episodes: usize,
    /// Seed of the env's episodes (default 0); the policy itself is deterministic.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output folder (default: RUN/behaviour).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Histogram bins per panel (default 40).
    #[arg(long, default_value_t = 40)]
    pub bins: usize,
    /// Models directory the `mjcf` env may load from (default: models).
    #[arg(long, default_value = "models")]
    pub models_dir: PathBuf,
}

/// Runs `ferrogym behaviour`.
pub fn run(args: BehaviourArgs) -> anyhow::Result<()> {
    let req = BehaviourRequest {
        out: args.out.clone().unwrap_or_else(|| args.run.join("behaviour")),
        run: args.run,
        threshold: args.threshold,
        select: args.select,
        episodes: args.episodes,
        seed: args.seed,
        bins: args.bins,
        models_dir: args.models_dir,
    };
    let report = analyse(&req, &mut |line| {
        if line.starts_with("selected ") {
            println!("{line}");
        } else {
            eprintln!("{line}");
        }
    })?;
    let e = &report.episodes;
    println!("{} episodes (seed {}): return {:.1} ± {:.1}", e.count, e.seed, e.mean, e.std);
    println!("{:<12} {:>20} {:>18} {:>12}", "joint", "position mean ± std", "at torque limit", "at action bound");
    let pct = |v: Option<f64>| v.map_or("-".to_string(), |f| format!("{:.1} %", 100.0 * f));
    for j in &report.joints {
        let angle = format!("{:.3} ± {:.3}", j.angle.mean, j.angle.std);
        println!(
            "{:<12} {angle:>20} {:>18} {:>12}",
            j.name,
            pct(j.fraction_at_torque_limit),
            pct(j.action.map(|a| a.fraction_at_bound))
        );
    }
    let n = report.joints.len();
    println!(
        "joints at their torque limits (≥ {} % of steps): {} of {n}",
        100.0 * MOSTLY,
        report.joints_at_torque_limit
    );
    if let Some(at_action) = report.joints_at_action_bound {
        println!("joints at their action bounds (≥ {} % of steps): {at_action} of {n}", 100.0 * MOSTLY);
    }
    println!("wrote {}", req.out.display());
    Ok(())
}
