//! `ferrogym eval`: Monte Carlo evaluation of a policy, per scenario, with figures (the
//! evaluation is ferrogym::experiment::evaluate's; this file parses, asks and prints).

use std::path::PathBuf;

use clap::Args;
use ferrogym::experiment::evaluate::{evaluate, EvalEvent, EvalRequest, VideoRequest};
use ferrogym::experiment::policy::PolicyChoice;
use indicatif::{ProgressBar, ProgressStyle};

use super::common::{EnvArgs, VideoArgs};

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
    /// Policy: zero, random, mpc (the env's model-based controller: capsule-track's
    /// model-predictive yardstick), lp-mpc (capsule-track's receding-horizon linear programme),
    /// or a training run folder (default: the run given as the
    /// env, else zero). Trained policies act deterministically: the Gaussian's mean (PPO, A2C, ACKTR, TRPO),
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

impl EvalArgs {
    /// The evaluation these arguments ask for.
    pub fn request(&self) -> anyhow::Result<EvalRequest> {
        let env = self.env.resolve()?;
        Ok(EvalRequest {
            policy: PolicyChoice::or_run(self.policy.clone(), env.run.as_deref()),
            env: env.id,
            config: env.config,
            models_dir: self.env.models_dir.clone(),
            num_envs: self.env.num_envs,
            threads: self.env.threads,
            episodes: self.episodes,
            scenarios: self.scenarios.clone(),
            seed: self.seed,
            out: self.out.clone(),
            sweep: self.sweep.as_deref().map(parse_sweep).transpose()?,
            video: self.video.as_ref().map(|dir| VideoRequest {
                dir: dir.clone(),
                count: self.videos,
                frame: self.look.request(),
                overlay: self.look.overlay,
            }),
        })
    }
}

/// Prints what an evaluation reports as it goes: a progress bar per scenario, its summary lines
/// (returns, lengths, task metrics at the end), the files written.
pub fn printer() -> impl FnMut(EvalEvent<'_>) {
    let mut bar = ProgressBar::hidden();
    move |event| match event {
        EvalEvent::Started { label, episodes } => {
            bar = ProgressBar::new(episodes as u64).with_style(
                ProgressStyle::with_template(&format!(
                    "{{spinner}} {label:<16} {{bar:40}} {{pos}}/{{len}} episodes  eta {{eta}}"
                ))
                .expect("valid template"),
            );
        }
        EvalEvent::Progress(done) => bar.set_position(done as u64),
        EvalEvent::Finished => bar.finish_and_clear(),
        EvalEvent::Scenario { record, spec, lines } => {
            let s = &record.summary;
            println!(
                "{:<16} {} episodes  return {:>10.2} ± {:<9.2} length {:>7.1}",
                record.scenario, s.episodes, s.mean_return, s.std_return, s.mean_length
            );
            let at_end: Vec<String> = spec
                .info
                .iter()
                .zip(&s.final_info_mean)
                .filter(|(i, _)| !i.reward_term)
                .map(|(i, v)| {
                    format!(
                        "{} {v:.4}{}",
                        i.name,
                        if i.unit.is_empty() { String::new() } else { format!(" {}", i.unit) }
                    )
                })
                .collect();
            if !at_end.is_empty() {
                println!("{:<16} at episode end (mean): {}", "", at_end.join(", "));
            }
            for line in lines {
                println!("{:<16} {line}", "");
            }
        }
        EvalEvent::SweepValue { label, summary, lines } => {
            println!("{label:<16} mean reward per step {:.3}", summary.mean_return / summary.mean_length.max(1.0));
            for line in lines {
                println!("{:<16} {line}", "");
            }
        }
        EvalEvent::Wrote(path) => {
            if path.extension().is_some_and(|e| e == "mp4") {
                eprintln!("wrote {}", path.display());
            } else {
                println!("wrote {}", path.display());
            }
        }
    }
}

/// Runs the command.
pub fn run(args: EvalArgs) -> anyhow::Result<()> {
    anyhow::ensure!(args.episodes >= 1, "--episodes must be at least 1");
    evaluate(&args.request()?, &mut printer())?;
    Ok(())
}
