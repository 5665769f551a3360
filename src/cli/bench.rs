//! `ferrogym bench`: env steps/s of a batch, beside the physical limit measured in the same run —
//! raw `mj_step` on the very same compiled model, one mjData per thread, on as many threads.
//!
//! Rounds alternate (batch, limit) so that a noisy machine slows both alike; the median round of
//! each is reported. The limit replays the batch's own work with nothing but `mj_step`: its
//! thread t owns copies of the MuJoCo states of envs t, t+K, … taken right after the batch's
//! reset, and drives them with the very same pre-generated actions (scaled to the actuators'
//! ctrlranges, each held for the env's physics steps per env step). Both then simulate the same
//! motion and contacts; what the limit leaves out is ferrogym's overhead (worker pool, env logic
//! such as gravity compensation, observations, rewards, buffers).

use std::sync::{Arc, Barrier};
use std::time::Instant;

use clap::Args;
use ferrogym::batch::AutoresetMode;
use ferrogym::envs::seeded_rng;
use ferrogym::mujoco::Data;
use ferrogym::sysinfo::rss_bytes;
use rand::Rng;

use super::common::EnvArgs;

/// Arguments of `ferrogym bench`.
#[derive(Args, Debug)]
pub struct BenchArgs {
    #[command(flatten)]
    pub env: EnvArgs,
    /// Env steps per env in each timed round.
    #[arg(long, default_value_t = 100)]
    pub steps: usize,
    /// Timed rounds of each kind (medians are reported).
    #[arg(long, default_value_t = 5)]
    pub rounds: usize,
    /// Seed of the batch.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// What `bench --json` prints.
#[derive(serde::Serialize)]
pub struct BenchReport {
    pub env: String,
    pub num_envs: usize,
    pub threads: usize,
    pub physics_steps_per_env_step: u32,
    pub env_steps_per_s: f64,
    pub physics_steps_per_s: f64,
    pub limit_physics_steps_per_s: f64,
    pub ratio: f64,
    pub rss_mb: f64,
    pub rounds: usize,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

/// Raw mj_step: thread t steps copies of envs t, t+threads, … for `steps` env steps with the
/// batch's actions (`actions[step]` is N × a in [-1, 1]), each held for `substeps`. Returns
/// total physics steps/s.
fn raw_limit(starts: &[Data], actions: &[Vec<f32>], a: usize, substeps: u32, threads: usize) -> f64 {
    let model = starts[0].model();
    let ranges: Vec<Option<(f64, f64)>> = model.actuators().map(|u| model.actuator_ctrlrange(u)).collect();
    let n = starts.len();
    let barrier = Barrier::new(threads);
    let start = Instant::now();
    std::thread::scope(|s| {
        for t in 0..threads {
            let (barrier, ranges) = (&barrier, &ranges);
            let mut mine: Vec<(usize, Data)> = (t..n)
                .step_by(threads)
                .map(|i| {
                    let mut d = Data::new(Arc::clone(starts[i].model()));
                    d.copy_from(&starts[i]).expect("same model");
                    (i, d)
                })
                .collect();
            s.spawn(move || {
                barrier.wait();
                for act in actions {
                    for (i, d) in &mut mine {
                        for (u, c) in d.ctrl_mut().iter_mut().enumerate() {
                            let v = act[*i * a + u];
                            *c = match ranges[u] {
                                Some((lo, hi)) => ferrogym::envs::scale_action(v, lo, hi),
                                None => f64::from(v.clamp(-1.0, 1.0)),
                            };
                        }
                        for _ in 0..substeps {
                            let _ = d.step();
                        }
                    }
                }
            });
        }
    });
    (n * actions.len() * substeps as usize) as f64 / start.elapsed().as_secs_f64()
}

/// Runs the benchmark.
pub fn measure(args: &BenchArgs) -> anyhow::Result<BenchReport> {
    anyhow::ensure!(args.steps >= 1 && args.rounds >= 1, "--steps and --rounds must be at least 1");
    let mut batch = args.env.batch(AutoresetMode::NextStep)?;
    let spec = batch.spec().clone();
    let (n, a) = (batch.num_envs(), spec.action.size());
    let threads = batch.threads();
    let substeps = spec.physics_steps_per_step;
    batch.reset(None, Some(args.seed))?;
    // Resident memory of the batch itself, before the limit's state copies exist.
    let rss_mb = rss_bytes().unwrap_or(0) as f64 / 1e6;
    // Pre-generated random actions, so RNG cost is not timed.
    let mut rng = seeded_rng(args.seed);
    let actions: Vec<Vec<f32>> = (0..args.steps)
        .map(|_| (0..n * a).map(|j| rng.gen_range(spec.action.low[j % a]..=spec.action.high[j % a])).collect())
        .collect();
    let starts: Vec<Data> = (0..n).map(|i| batch.physics_snapshot(i)).collect();
    // Warm-up of both.
    raw_limit(&starts, &actions[..actions.len().min(3)], a, substeps, threads);
    batch.reset(None, Some(args.seed))?;
    let (mut env_rates, mut limit_rates) = (Vec::new(), Vec::new());
    for _ in 0..args.rounds {
        batch.reset(None, Some(args.seed))?;
        let t0 = Instant::now();
        for act in &actions {
            batch.step(act)?;
        }
        env_rates.push((args.steps * n) as f64 / t0.elapsed().as_secs_f64());
        limit_rates.push(raw_limit(&starts, &actions, a, substeps, threads));
    }
    // Each round pairs a batch run with a limit run under the same machine load: the ratio is the
    // median of the per-round ratios.
    let ratios: Vec<f64> = env_rates
        .iter()
        .zip(&limit_rates)
        .map(|(e, l)| e * f64::from(substeps) / l)
        .collect();
    let env_steps_per_s = median(env_rates);
    let physics_steps_per_s = env_steps_per_s * f64::from(substeps);
    let limit = median(limit_rates);
    Ok(BenchReport {
        env: spec.id.clone(),
        num_envs: n,
        threads,
        physics_steps_per_env_step: substeps,
        env_steps_per_s,
        physics_steps_per_s,
        limit_physics_steps_per_s: limit,
        ratio: median(ratios),
        rss_mb,
        rounds: args.rounds,
    })
}

/// Runs the command.
pub fn run(args: BenchArgs) -> anyhow::Result<()> {
    let r = measure(&args)?;
    if args.json {
        println!("{}", serde_json::to_string(&r)?);
        return Ok(());
    }
    println!("{} × {} envs on {} threads ({} physics steps per env step)", r.env, r.num_envs, r.threads, r.physics_steps_per_env_step);
    println!("  batch            {:>12.0} env steps/s   {:>12.0} physics steps/s", r.env_steps_per_s, r.physics_steps_per_s);
    println!("  raw mj_step      {:>12}               {:>12.0} physics steps/s  (same model, {} threads: the limit)", "", r.limit_physics_steps_per_s, r.threads);
    println!("  ratio            {:>12.3}", r.ratio);
    println!("  rss              {:>12.1} MB", r.rss_mb);
    Ok(())
}
