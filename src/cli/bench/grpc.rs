//! `ferrogym bench --grpc ADDR`: the same steps against a running server, as unary Step calls
//! and as messages of one StepStream, interleaved with in-process rounds, plus the round trip of
//! a 1-env cart-pole step.

use std::time::Instant;

use ferrogym::batch::AutoresetMode;

use super::replay::random_actions;
use super::{median, BenchArgs};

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
pub(super) fn measure_grpc(args: &BenchArgs, addr: &str) -> anyhow::Result<GrpcReport> {
    use ferrogym::proto::v1 as pb;
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build()?;
    let env = args.env.resolve()?;
    let mut batch = args.env.batch(&env.id, &env.config, AutoresetMode::NextStep)?;
    let spec = batch.spec().clone();
    let (n, a) = (batch.num_envs(), spec.action.size());
    let actions = random_actions(args.seed, args.steps, n, &spec.action);
    rt.block_on(async {
        let token = super::super::common::read_token(args.token_file.as_deref())?;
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

/// Runs `bench --grpc ADDR` and prints its report.
pub(super) fn run(args: &BenchArgs, addr: &str) -> anyhow::Result<()> {
    let g = measure_grpc(args, addr)?;
    if args.json {
        println!("{}", serde_json::to_string(&g)?);
        return Ok(());
    }
    println!("{} × {} envs: gRPC to {addr} beside in-process, {} rounds", args.env.env, args.env.num_envs, args.rounds);
    println!("  in-process       {:>12.0} env steps/s", g.in_process_env_steps_per_s);
    println!("  gRPC (Step)      {:>12.0} env steps/s   ratio {:.3}", g.grpc_env_steps_per_s, g.grpc_ratio);
    println!("  gRPC (StepStream){:>12.0} env steps/s   ratio {:.3}", g.stream_env_steps_per_s, g.stream_ratio);
    println!(
        "  round trip       {:>12.1} µs per Step call (1 cart-pole env, 1 physics step); in-process {:.1} µs; overhead {:.1} µs",
        g.round_trip_us, g.in_process_step_us, g.overhead_per_call_us
    );
    println!("  round trip       {:>12.1} µs per StepStream message (the same step)", g.stream_round_trip_us);
    Ok(())
}
