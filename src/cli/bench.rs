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

use std::path::PathBuf;
use std::sync::{Arc, Barrier};
use std::time::Instant;

use clap::Args;
use ferrogym::batch::AutoresetMode;
use ferrogym::mujoco::{Data, PhysicsState};
use ferrogym::rng::seeded_rng;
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

/// What `bench --grpc --json` adds.
#[derive(serde::Serialize)]
pub struct GrpcReport {
    pub grpc_env_steps_per_s: f64,
    pub in_process_env_steps_per_s: f64,
    pub grpc_ratio: f64,
    pub round_trip_us: f64,
    pub in_process_step_us: f64,
    pub overhead_per_call_us: f64,
    /// The same steps as messages of one StepStream (no call set-up, headers or trailers per
    /// step), env steps/s.
    pub stream_env_steps_per_s: f64,
    /// `stream_env_steps_per_s` over the in-process figure of the same round (median).
    pub stream_ratio: f64,
    /// Round trip of one cart-pole step over the StepStream (µs).
    pub stream_round_trip_us: f64,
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

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

/// The batch's own trajectory, recorded for the limit's replay.
struct Tape {
    /// `states[k][i]`: env i's MuJoCo state before env step k (k = 0 ..= steps: the last is the
    /// state after the last step).
    states: Vec<Vec<PhysicsState>>,
    /// `resets[k][i]`: env step k reset env i (autoreset) instead of stepping it.
    resets: Vec<Vec<bool>>,
}

impl Tape {
    /// Env steps recorded.
    fn steps(&self) -> usize {
        self.resets.len()
    }
}

/// Runs the batch (reset with `seed`) through `actions`, untimed, keeping every env's state
/// before each step and which steps were resets.
fn record(batch: &mut ferrogym::batch::Batch, seed: u64, actions: &[Vec<f32>]) -> anyhow::Result<Tape> {
    let n = batch.num_envs();
    batch.reset(None, Some(seed))?;
    let save = |batch: &ferrogym::batch::Batch| -> Vec<PhysicsState> {
        (0..n).map(|i| batch.with_physics(i, |d| d.save_state())).collect()
    };
    let mut tape = Tape { states: vec![save(batch)], resets: Vec::with_capacity(actions.len()) };
    for act in actions {
        let out = batch.step(act)?;
        let mut reset = vec![false; n];
        for (row, &id) in out.env_ids.iter().enumerate() {
            reset[id as usize] = out.is_first[row];
        }
        tape.resets.push(reset);
        tape.states.push(save(batch));
    }
    Ok(tape)
}

/// Raw mj_step on the batch's trajectory: thread t replays envs t, t+threads, … for the first
/// `steps` env steps of `tape`, `substeps` physics steps each. Returns total physics steps/s
/// (resets count as the env's physics steps, as in the batch's figure).
fn raw_limit(starts: &[Data], tape: &Tape, steps: usize, substeps: u32, threads: usize) -> f64 {
    let n = starts.len();
    // Each thread's copies of its envs, made before the clock starts (mj_makeData and the first
    // touch of its arena are not stepping).
    let mut per_thread: Vec<Vec<(usize, Data)>> = (0..threads)
        .map(|t| {
            (t..n)
                .step_by(threads)
                .map(|i| {
                    let mut d = Data::new(Arc::clone(starts[i].model()));
                    d.copy_from(&starts[i]).expect("same model");
                    (i, d)
                })
                .collect()
        })
        .collect();
    let barrier = Barrier::new(threads);
    // The wall time is the slowest thread's, each timed from the common start at the barrier.
    let slowest = std::thread::scope(|s| {
        let handles: Vec<_> = per_thread
            .iter_mut()
            .map(|mine| {
                let barrier = &barrier;
                s.spawn(move || {
                    barrier.wait();
                    let t0 = Instant::now();
                    for k in 0..steps {
                        for (i, d) in mine.iter_mut() {
                            if tape.resets[k][*i] {
                                d.write_state_for_step(&tape.states[k + 1][*i]).expect("same model");
                                let _ = d.forward();
                                continue;
                            }
                            d.write_state_for_step(&tape.states[k][*i]).expect("same model");
                            for _ in 0..substeps {
                                let _ = d.step();
                            }
                        }
                    }
                    t0.elapsed().as_secs_f64()
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().expect("a limit thread panicked")).fold(0.0, f64::max)
    });
    (n * steps * substeps as usize) as f64 / slowest.max(1e-12)
}

/// The raw limit alone on the loaded library: the same batch, seed, actions and recorded
/// trajectory as [`measure`], `rounds` timed replays after a warm-up, the median.
fn measure_limit(args: &BenchArgs) -> anyhow::Result<LibraryLimit> {
    anyhow::ensure!(args.steps >= 1 && args.rounds >= 1, "--steps and --rounds must be at least 1");
    let env = args.env.resolve()?;
    let mut batch = args.env.batch(&env.id, &env.config, AutoresetMode::NextStep)?;
    let spec = batch.spec().clone();
    let n = batch.num_envs();
    let actions = random_actions(args.seed, args.steps, n, &spec.action);
    batch.reset(None, Some(args.seed))?;
    let starts: Vec<Data> = (0..n).map(|i| batch.physics_snapshot(i)).collect();
    let tape = record(&mut batch, args.seed, &actions)?;
    let threads = batch.threads();
    drop(batch);
    let substeps = spec.physics_steps_per_step;
    raw_limit(&starts, &tape, tape.steps().min(3), substeps, threads);
    let rates = (0..args.rounds).map(|_| raw_limit(&starts, &tape, tape.steps(), substeps, threads)).collect();
    Ok(LibraryLimit {
        mujoco_library: ferrogym::mujoco::library::loaded_name(),
        limit_physics_steps_per_s: median(rates),
    })
}

/// `steps` rows of N × a actions drawn uniformly in the action space (pre-generated, so RNG
/// cost is not timed).
fn random_actions(seed: u64, steps: usize, n: usize, space: &ferrogym::envs::TensorSpec) -> Vec<Vec<f32>> {
    let a = space.size();
    let mut rng = seeded_rng(seed);
    (0..steps).map(|_| (0..n * a).map(|j| rng.gen_range(space.low[j % a]..=space.high[j % a])).collect()).collect()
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
    let starts: Vec<Data> = (0..n).map(|i| batch.physics_snapshot(i)).collect();
    // The trajectory the limit replays; recording it warms the batch up too.
    let tape = record(&mut batch, args.seed, &actions)?;
    raw_limit(&starts, &tape, tape.steps().min(3), substeps, threads);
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
        limit_rates.push(raw_limit(&starts, &tape, tape.steps(), substeps, threads));
    }
    ferrogym::mujoco::set_step_timing(false);
    // Each round pairs a batch run with a limit run under the same machine load: the ratio is the
    // median of the per-round ratios.
    let ratios: Vec<f64> = env_rates.iter().zip(&limit_rates).map(|(e, l)| e * f64::from(substeps) / l).collect();
    let env_steps_per_s = median(env_rates);
    let physics_steps_per_s = env_steps_per_s * f64::from(substeps);
    let limit = median(limit_rates);
    let own_limit = median(own_limits);
    drop((batch, starts, tape));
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

type Client = ferrogym::proto::v1::ferro_gym_client::FerroGymClient<
    tonic::service::interceptor::InterceptedService<tonic::transport::Channel, Auth>,
>;

/// Adds the bearer token to every call.
#[derive(Clone)]
pub struct Auth(Option<tonic::metadata::MetadataValue<tonic::metadata::Ascii>>);

impl tonic::service::Interceptor for Auth {
    fn call(&mut self, mut req: tonic::Request<()>) -> Result<tonic::Request<()>, tonic::Status> {
        if let Some(v) = &self.0 {
            req.metadata_mut().insert("authorization", v.clone());
        }
        Ok(req)
    }
}

async fn connect(addr: &str, token: Option<&str>) -> anyhow::Result<Client> {
    use anyhow::Context;
    let url = if addr.contains("://") { addr.to_string() } else { format!("http://{addr}") };
    let channel = tonic::transport::Channel::from_shared(url)?
        .connect()
        .await
        .with_context(|| format!("connecting to {addr}"))?;
    let auth = Auth(token.map(|t| format!("Bearer {t}").parse()).transpose()?);
    Ok(ferrogym::proto::v1::ferro_gym_client::FerroGymClient::with_interceptor(channel, auth)
        .max_decoding_message_size(1 << 30)
        .max_encoding_message_size(1 << 30))
}

/// A session over gRPC: create, reset, and time `rounds` × `actions` sync steps.
async fn grpc_session(
    client: &mut Client,
    env: &str,
    config: &serde_json::Value,
    n: usize,
    threads: usize,
    seed: u64,
) -> anyhow::Result<(String, usize)> {
    use ferrogym::proto::v1 as pb;
    let s = client
        .create_session(pb::CreateSessionRequest {
            env_id: env.to_string(),
            num_envs: n as u32,
            seed: Some(seed),
            config_json: config.to_string(),
            autoreset: pb::AutoresetMode::NextStep as i32,
            threads: threads as u32,
        })
        .await?
        .into_inner();
    client
        .reset(pb::ResetRequest { session_id: s.session_id.clone(), env_ids: vec![], seed: Some(seed), seeds: vec![] })
        .await?;
    let a = s.spec.and_then(|s| s.action).map(|t| t.shape.iter().product::<u32>() as usize).unwrap_or(0);
    Ok((s.session_id, a))
}

/// A sync step of all `n` envs of `session` with actions `act` (n × a).
fn sync_step(session: &str, n: usize, a: usize, act: &[f32]) -> ferrogym::proto::v1::StepRequest {
    ferrogym::proto::v1::StepRequest {
        session_id: session.to_string(),
        actions: Some(ferrogym::server::tensor(vec![n as u32, a as u32], act)),
        env_ids: vec![],
        batch_size: None,
    }
}

async fn grpc_steps(
    client: &mut Client,
    session: &str,
    n: usize,
    a: usize,
    actions: &[Vec<f32>],
) -> anyhow::Result<f64> {
    let t0 = Instant::now();
    for act in actions {
        client.step(sync_step(session, n, a, act)).await?;
    }
    Ok(t0.elapsed().as_secs_f64())
}

/// Resets every env of `session` with `seed`.
async fn reset_session(client: &mut Client, session: &str, seed: u64) -> anyhow::Result<()> {
    use ferrogym::proto::v1 as pb;
    let req = pb::ResetRequest { session_id: session.to_string(), env_ids: vec![], seed: Some(seed), seeds: vec![] };
    client.reset(req).await?;
    Ok(())
}

/// Sync steps of every env as messages of one StepStream: each request waits for the previous
/// reply, as a policy's loop would. Returns the seconds for all of `actions`.
async fn stream_steps(
    client: &mut Client,
    session: &str,
    n: usize,
    a: usize,
    actions: &[Vec<f32>],
) -> anyhow::Result<f64> {
    let (tx, rx) = tokio::sync::mpsc::channel(1);
    let mut replies = client.step_stream(tokio_stream::wrappers::ReceiverStream::new(rx)).await?.into_inner();
    let t0 = Instant::now();
    for act in actions {
        tx.send(sync_step(session, n, a, act)).await.map_err(|_| anyhow::anyhow!("the StepStream closed"))?;
        replies.message().await?.ok_or_else(|| anyhow::anyhow!("the StepStream ended early"))?;
    }
    let secs = t0.elapsed().as_secs_f64();
    drop(tx);
    while replies.message().await?.is_some() {}
    Ok(secs)
}

/// gRPC beside in-process, same env, config, sizes and actions, rounds interleaved.
fn measure_grpc(args: &BenchArgs, addr: &str) -> anyhow::Result<GrpcReport> {
    use ferrogym::proto::v1 as pb;
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build()?;
    let env = args.env.resolve()?;
    let mut batch = args.env.batch(&env.id, &env.config, AutoresetMode::NextStep)?;
    let spec = batch.spec().clone();
    let (n, a) = (batch.num_envs(), spec.action.size());
    let actions = random_actions(args.seed, args.steps, n, &spec.action);
    rt.block_on(async {
        let token = super::common::read_token(args.token_file.as_deref())?;
        let mut client = connect(addr, token.as_deref()).await?;
        let (session, _) = grpc_session(&mut client, &env.id, &env.config, n, batch.threads(), args.seed).await?;
        let (mut grpc_rates, mut local_rates, mut stream_rates) = (Vec::new(), Vec::new(), Vec::new());
        grpc_steps(&mut client, &session, n, a, &actions[..actions.len().min(3)]).await?;
        for _ in 0..args.rounds {
            batch.reset(None, Some(args.seed))?;
            let t0 = Instant::now();
            for act in &actions {
                batch.step(act)?;
            }
            local_rates.push((args.steps * n) as f64 / t0.elapsed().as_secs_f64());
            reset_session(&mut client, &session, args.seed).await?;
            let secs = grpc_steps(&mut client, &session, n, a, &actions).await?;
            grpc_rates.push((args.steps * n) as f64 / secs);
            reset_session(&mut client, &session, args.seed).await?;
            let secs = stream_steps(&mut client, &session, n, a, &actions).await?;
            stream_rates.push((args.steps * n) as f64 / secs);
        }
        client.close_session(pb::CloseSessionRequest { session_id: session }).await?;
        let ratios: Vec<f64> = grpc_rates.iter().zip(&local_rates).map(|(g, l)| g / l).collect();
        let stream_ratios: Vec<f64> = stream_rates.iter().zip(&local_rates).map(|(g, l)| g / l).collect();

        // Round-trip overhead on a cheap model: 1 cart-pole env, one physics step per call.
        let cheap = serde_json::json!({"frame_skip": 1, "max_episode_steps": 1_000_000});
        let calls = 2000;
        let zeros = vec![vec![0.0f32]; calls];
        let (cheap_session, _) = grpc_session(&mut client, "mjcf", &cheap, 1, 1, 0).await?;
        grpc_steps(&mut client, &cheap_session, 1, 1, &zeros[..50]).await?;
        let grpc_secs = grpc_steps(&mut client, &cheap_session, 1, 1, &zeros).await?;
        let stream_secs = stream_steps(&mut client, &cheap_session, 1, 1, &zeros).await?;
        client.close_session(pb::CloseSessionRequest { session_id: cheap_session }).await?;
        let ctx = ferrogym::envs::EnvContext::new(&args.env.models_dir);
        let opts = ferrogym::batch::BatchOptions { threads: 1, autoreset: AutoresetMode::NextStep };
        let mut local = ferrogym::batch::Batch::new(&ctx, "mjcf", &cheap, 1, opts)?;
        local.reset(None, Some(0))?;
        let t0 = Instant::now();
        for z in &zeros {
            local.step(z)?;
        }
        let local_secs = t0.elapsed().as_secs_f64();
        let round_trip_us = grpc_secs / calls as f64 * 1e6;
        let in_process_step_us = local_secs / calls as f64 * 1e6;
        Ok(GrpcReport {
            grpc_env_steps_per_s: median(grpc_rates),
            in_process_env_steps_per_s: median(local_rates),
            grpc_ratio: median(ratios),
            round_trip_us,
            in_process_step_us,
            overhead_per_call_us: round_trip_us - in_process_step_us,
            stream_ratio: median(stream_ratios),
            stream_env_steps_per_s: median(stream_rates),
            stream_round_trip_us: stream_secs / calls as f64 * 1e6,
        })
    })
}

/// Runs the command.
pub fn run(args: BenchArgs) -> anyhow::Result<()> {
    if let Some(addr) = args.grpc.clone() {
        let g = measure_grpc(&args, &addr)?;
        if args.json {
            println!("{}", serde_json::to_string(&g)?);
            return Ok(());
        }
        println!(
            "{} × {} envs: gRPC to {addr} beside in-process, {} rounds",
            args.env.env, args.env.num_envs, args.rounds
        );
        println!("  in-process       {:>12.0} env steps/s", g.in_process_env_steps_per_s);
        println!("  gRPC (Step)      {:>12.0} env steps/s   ratio {:.3}", g.grpc_env_steps_per_s, g.grpc_ratio);
        println!("  gRPC (StepStream){:>12.0} env steps/s   ratio {:.3}", g.stream_env_steps_per_s, g.stream_ratio);
        println!(
            "  round trip       {:>12.1} µs per Step call (1 cart-pole env, 1 physics step); in-process {:.1} µs; overhead {:.1} µs",
            g.round_trip_us, g.in_process_step_us, g.overhead_per_call_us
        );
        println!("  round trip       {:>12.1} µs per StepStream message (the same step)", g.stream_round_trip_us);
        return Ok(());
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
