//! `ferrogym bench`: env steps/s of a batch, beside the physical limit measured in the same run —
//! raw `mj_step` on the very same compiled model, one mjData per thread, on as many threads.
//!
//! Rounds alternate (batch, limit) so that a noisy machine slows both alike; the median round of
//! each is reported. The limit replays the batch's own trajectory with nothing but `mj_step`: an
//! untimed recording run of the batch (same seed, same pre-generated actions, so every timed
//! round repeats it exactly) keeps each env's MuJoCo state before every env step — qpos, qvel,
//! act, warm start, and the controls and applied forces the env set, gravity compensation and
//! magnetic wrenches included — and which steps were resets. The limit's thread t owns envs t,
//! t+K, …; per env step it writes the recorded state (a copy, no forward pass) and runs the env's
//! physics steps, or for a reset writes the reset state and runs `mj_forward`. So both simulate
//! the same motion and contacts (an env that changes its forces inside a step, between physics
//! steps, is replayed with the forces of its step's start); what the limit leaves out is
//! ferrogym's overhead (worker pool, env logic, observations, rewards, buffers).
//!
//! The limit is also measured on every other installed MuJoCo 2.2.2 library (a child process of
//! this binary on it, see `libraries`): the ratio compares the env with its own library's raw
//! mj_step, and the fastest raw figure over the libraries is printed beside it, so a slow build
//! cannot hide a ceiling.

mod grpc;
mod replay;

use std::path::PathBuf;
use std::time::Instant;

use clap::Args;
use ferrogym::batch::AutoresetMode;
use ferrogym::sysinfo::rss_bytes;

use self::replay::{random_actions, Replay};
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
    /// Also measure over gRPC against a running `ferrogym serve` at this address (host:port),
    /// beside the in-process figure, plus the round-trip overhead per call.
    #[arg(long, value_name = "ADDR")]
    pub grpc: Option<String>,
    /// File holding the token for --grpc, when the server needs one (default: $FERROGYM_TOKEN;
    /// there is no --token flag, a command line is visible in the process list).
    #[arg(long, value_name = "FILE")]
    pub token_file: Option<PathBuf>,
    /// Measure the raw limit on the loaded MuJoCo library only (not on the other installed ones).
    #[arg(long)]
    pub this_library_only: bool,
    /// Measure the raw limit only and print it as JSON (what `bench` asks of its children on the
    /// other libraries).
    #[arg(long, hide = true)]
    pub limit_only: bool,
}

/// The raw limit on one MuJoCo library.
#[derive(serde::Serialize, serde::Deserialize, Clone, Debug)]
pub struct LibraryLimit {
    /// `official`, `debian` or `custom`.
    pub mujoco_library: String,
    /// Raw mj_step of the batch's model, states and actions on the batch's threads (median
    /// round).
    pub limit_physics_steps_per_s: f64,
}

/// What `bench --json` prints.
#[derive(serde::Serialize)]
pub struct BenchReport {
    pub env: String,
    /// The MuJoCo library the batch ran on (and its own limit, `limit_physics_steps_per_s`).
    pub mujoco_library: String,
    pub num_envs: usize,
    pub threads: usize,
    pub physics_steps_per_env_step: u32,
    pub env_steps_per_s: f64,
    pub physics_steps_per_s: f64,
    pub limit_physics_steps_per_s: f64,
    pub ratio: f64,
    pub rss_mb: f64,
    pub rounds: usize,
    /// The limit on the batch's own trajectory: physics steps/s if the worker threads did
    /// nothing but the MuJoCo stepping calls they made during the batch run (their time inside
    /// mj_step, per thread).
    pub own_limit_physics_steps_per_s: f64,
    /// physics_steps_per_s / own_limit: the share of the workers' wall time spent inside
    /// MuJoCo's stepping calls (at most 1; the rest is ferrogym: env logic, resets, the batch
    /// engine, idle threads).
    pub own_ratio: f64,
    /// Resident memory the batch added, per env, MB (after the batch is built and reset, less
    /// the process's before).
    pub rss_per_env_mb: f64,
    /// The raw limit on every installed library, the loaded one first.
    pub limits: Vec<LibraryLimit>,
    /// The fastest raw limit over `limits`: the physical limit of this model on this CPU.
    pub fastest_limit_physics_steps_per_s: f64,
    /// The library that gave it.
    pub fastest_library: String,
    /// physics_steps_per_s / fastest_limit_physics_steps_per_s.
    pub ratio_to_fastest: f64,
}

pub(super) fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

/// The raw limit alone on the loaded library: the same batch, seed, actions and recorded
/// trajectory as [`measure`], `rounds` timed replays after a warm-up, the median.
fn measure_limit(args: &BenchArgs) -> anyhow::Result<LibraryLimit> {
    anyhow::ensure!(args.steps >= 1 && args.rounds >= 1, "--steps and --rounds must be at least 1");
    let env = args.env.resolve()?;
    let mut batch = args.env.batch(&env.id, &env.config, AutoresetMode::NextStep)?;
    let actions = random_actions(args.seed, args.steps, batch.num_envs(), &batch.spec().action);
    let replay = Replay::record(&mut batch, args.seed, &actions)?;
    drop(batch);
    let rates = (0..args.rounds).map(|_| replay.physics_steps_per_s()).collect();
    Ok(LibraryLimit {
        mujoco_library: ferrogym::mujoco::library::loaded_name(),
        limit_physics_steps_per_s: median(rates),
    })
}

/// Runs the benchmark.
pub fn measure(args: &BenchArgs) -> anyhow::Result<BenchReport> {
    anyhow::ensure!(args.steps >= 1 && args.rounds >= 1, "--steps and --rounds must be at least 1");
    let env = args.env.resolve()?;
    let rss_before = rss_bytes().unwrap_or(0) as f64 / 1e6;
    let mut batch = args.env.batch(&env.id, &env.config, AutoresetMode::NextStep)?;
    let spec = batch.spec().clone();
    let n = batch.num_envs();
    let threads = batch.threads();
    let substeps = spec.physics_steps_per_step;
    batch.reset(None, Some(args.seed))?;
    // Resident memory of the batch itself, before the limit's state copies exist.
    let rss_mb = rss_bytes().unwrap_or(0) as f64 / 1e6;
    let actions = random_actions(args.seed, args.steps, n, &spec.action);
    // The trajectory the limit replays; recording it warms the batch up too.
    let replay = Replay::record(&mut batch, args.seed, &actions)?;
    let (mut env_rates, mut limit_rates, mut own_limits) = (Vec::new(), Vec::new(), Vec::new());
    let inside_ns =
        |batch: &ferrogym::batch::Batch| (0..n).map(|i| batch.with_physics(i, |d| d.step_ns())).sum::<u64>();
    ferrogym::mujoco::set_step_timing(true);
    for _ in 0..args.rounds {
        batch.reset(None, Some(args.seed))?;
        let before = inside_ns(&batch);
        let t0 = Instant::now();
        for act in &actions {
            batch.step(act)?;
        }
        let wall = t0.elapsed().as_secs_f64();
        // Time inside MuJoCo over all workers, as wall time on `threads` threads.
        let inside = (inside_ns(&batch) - before) as f64 * 1e-9 / threads as f64;
        env_rates.push((args.steps * n) as f64 / wall);
        own_limits.push((args.steps * n) as f64 * f64::from(substeps) / inside.max(1e-12));
        limit_rates.push(replay.physics_steps_per_s());
    }
    ferrogym::mujoco::set_step_timing(false);
    // Each round pairs a batch run with a limit run under the same machine load: the ratio is the
    // median of the per-round ratios.
    let ratios: Vec<f64> = env_rates.iter().zip(&limit_rates).map(|(e, l)| e * f64::from(substeps) / l).collect();
    let env_steps_per_s = median(env_rates);
    let physics_steps_per_s = env_steps_per_s * f64::from(substeps);
    let limit = median(limit_rates);
    let own_limit = median(own_limits);
    drop((batch, replay));
    let mut limits = vec![LibraryLimit {
        mujoco_library: ferrogym::mujoco::library::loaded_name(),
        limit_physics_steps_per_s: limit,
    }];
    if !args.this_library_only {
        for other in super::libraries::run_on_other_libraries(&["--limit-only"])? {
            limits.push(serde_json::from_value(other.report)?);
        }
    }
    let fastest =
        limits.iter().max_by(|x, y| x.limit_physics_steps_per_s.total_cmp(&y.limit_physics_steps_per_s)).cloned();
    let fastest = fastest.expect("the loaded library's limit is there");
    Ok(BenchReport {
        mujoco_library: limits[0].mujoco_library.clone(),
        fastest_limit_physics_steps_per_s: fastest.limit_physics_steps_per_s,
        fastest_library: fastest.mujoco_library,
        ratio_to_fastest: physics_steps_per_s / fastest.limit_physics_steps_per_s,
        limits,
        own_limit_physics_steps_per_s: own_limit,
        own_ratio: physics_steps_per_s / own_limit,
        rss_per_env_mb: (rss_mb - rss_before).max(0.0) / n as f64,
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
    if let Some(addr) = args.grpc.clone() {
        return grpc::run(&args, &addr);
    }
    if args.limit_only {
        println!("{}", serde_json::to_string(&measure_limit(&args)?)?);
        return Ok(());
    }
    let r = measure(&args)?;
    if args.json {
        println!("{}", serde_json::to_string(&r)?);
        return Ok(());
    }
    println!(
        "{} × {} envs on {} threads ({} physics steps per env step), MuJoCo {} ({} library)",
        r.env,
        r.num_envs,
        r.threads,
        r.physics_steps_per_env_step,
        ferrogym::mujoco::version_string(),
        r.mujoco_library
    );
    println!(
        "  batch            {:>12.0} env steps/s   {:>12.0} physics steps/s",
        r.env_steps_per_s, r.physics_steps_per_s
    );
    println!(
        "  raw mj_step      {:>12}               {:>12.0} physics steps/s  (same model, {} threads: the limit)",
        "", r.limit_physics_steps_per_s, r.threads
    );
    println!("  ratio            {:>12.3}   (batch / raw mj_step on its own library)", r.ratio);
    for other in &r.limits[1..] {
        println!(
            "  raw mj_step      {:>12}               {:>12.0} physics steps/s  (same model and threads, {} library)",
            "", other.limit_physics_steps_per_s, other.mujoco_library
        );
    }
    if r.limits.len() > 1 {
        println!(
            "  fastest limit    {:>12}               {:>12.0} physics steps/s  ({} library; batch / fastest {:.3})",
            "", r.fastest_limit_physics_steps_per_s, r.fastest_library, r.ratio_to_fastest
        );
    }
    println!(
        "  inside mj_step   {:>12}               {:>12.0} physics steps/s  (the batch's own trajectory: its \
         workers' time inside MuJoCo)",
        "", r.own_limit_physics_steps_per_s
    );
    println!(
        "  own ratio        {:>12.3}   ({:.1} % of the workers' time outside MuJoCo)",
        r.own_ratio,
        100.0 * (1.0 - r.own_ratio)
    );
    println!("  rss              {:>12.1} MB   ({:.2} MB per env)", r.rss_mb, r.rss_per_env_mb);
    Ok(())
}
