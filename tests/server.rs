//! The gRPC server as a real process on 127.0.0.1:0, driven by a real tonic client.

mod common;

use common::server::*;
use ferrogym::batch::{AutoresetMode, Batch, BatchOptions};
use ferrogym::envs::EnvContext;
use ferrogym::proto::v1 as pb;
use tonic::Code;

#[tokio::test]
async fn round_trip_for_every_registered_env() {
    let server = ServerProcess::start(&[]);
    let mut c = server.client().await;
    let info = c.get_server_info(pb::GetServerInfoRequest {}).await.unwrap().into_inner();
    assert_eq!(info.protocol_version, 1);
    assert_eq!(info.mujoco_version, "2.2.2");
    // The server names the library it loaded, the same one this test process loaded (the server
    // inherits FERROGYM_MUJOCO and LD_LIBRARY_PATH).
    let here = ferrogym::mujoco::library::loaded().unwrap();
    assert_eq!(info.mujoco_library, here.name);
    assert_eq!(info.mujoco_library_sha256, here.sha256);
    assert!(info.capabilities.iter().any(|c| c == "async-step"));
    let envs = c.list_envs(pb::ListEnvsRequest {}).await.unwrap().into_inner().envs;
    assert!(envs.len() >= 2);
    for e in &envs {
        let spec = e.default_spec.as_ref().unwrap_or_else(|| panic!("{}: {}", e.id, e.default_spec_error));
        assert!(!e.config.is_empty());
        let s = create(&mut c, &e.id, 2, "", pb::AutoresetMode::NextStep).await.unwrap();
        assert_eq!(s.spec.as_ref().unwrap(), spec);
        let a = spec.action.as_ref().unwrap().shape[0];
        let o = spec.observation.as_ref().unwrap().shape[0] as usize;
        let r = reset(&mut c, &s.session_id, Some(1)).await.unwrap();
        assert_eq!(decode_f32(&r.obs).len(), 2 * o);
        let r = step(&mut c, &s.session_id, 2, a, &vec![0.1; 2 * a as usize]).await.unwrap();
        assert_eq!(r.env_ids, vec![0, 1]);
        assert_eq!(decode_f32(&r.reward).len(), 2);
        assert_eq!(r.info.as_ref().unwrap().shape, vec![2, spec.info.len() as u32]);
        c.close_session(pb::CloseSessionRequest { session_id: s.session_id.clone() }).await.unwrap();
        let err = reset(&mut c, &s.session_id, None).await.unwrap_err();
        assert_eq!(err.code(), Code::NotFound);
    }
}

fn in_process(env: &str, config: &str, n: usize, seed: u64, steps: usize, a: usize) -> Vec<Vec<f32>> {
    let ctx = EnvContext::new(common::models_dir());
    let cfg: serde_json::Value = serde_json::from_str(config).unwrap();
    let mut b =
        Batch::new(&ctx, env, &cfg, n, BatchOptions { threads: 1, autoreset: AutoresetMode::NextStep }).unwrap();
    let mut out = vec![b.reset(None, Some(seed)).unwrap().obs.clone()];
    for t in 0..steps {
        let act: Vec<f32> = (0..n * a).map(|k| ((t + k) as f32 * 0.13).sin()).collect();
        let o = b.step(&act).unwrap();
        let mut row = o.obs.clone();
        row.extend(&o.reward);
        out.push(row);
    }
    out
}

async fn over_grpc(
    c: &mut ferrogym::proto::v1::ferro_gym_client::FerroGymClient<tonic::transport::Channel>,
    env: &str,
    config: &str,
    n: usize,
    seed: u64,
    steps: usize,
    a: usize,
) -> Vec<Vec<f32>> {
    let s = create(c, env, n as u32, config, pb::AutoresetMode::NextStep).await.unwrap();
    let mut out = vec![decode_f32(&reset(c, &s.session_id, Some(seed)).await.unwrap().obs)];
    for t in 0..steps {
        let act: Vec<f32> = (0..n * a).map(|k| ((t + k) as f32 * 0.13).sin()).collect();
        let r = step(c, &s.session_id, n as u32, a as u32, &act).await.unwrap();
        let mut row = decode_f32(&r.obs);
        row.extend(decode_f32(&r.reward));
        out.push(row);
    }
    out
}

#[tokio::test]
async fn grpc_results_are_bit_identical_to_in_process_and_sessions_are_isolated() {
    let server = ServerProcess::start(&[]);
    let mut c1 = server.client().await;
    let mut c2 = server.client().await;
    let cfg = r#"{"max_episode_steps": 30}"#;
    let want_a = in_process("mjcf", cfg, 3, 5, 70, 1);
    let want_b = in_process("panda-reach", r#"{"gravity_compensation": false}"#, 2, 9, 12, 7);
    // Two sessions stepped concurrently from two clients.
    let (got_a, got_b) = tokio::join!(
        over_grpc(&mut c1, "mjcf", cfg, 3, 5, 70, 1),
        over_grpc(&mut c2, "panda-reach", r#"{"gravity_compensation": false}"#, 2, 9, 12, 7)
    );
    assert_eq!(got_a, want_a);
    assert_eq!(got_b, want_b);
}

#[tokio::test]
async fn bad_requests_get_their_status_and_the_server_keeps_serving() {
    let models = tempfile::tempdir().unwrap();
    std::fs::copy(common::models_dir().join("examples/cartpole.xml"), models.path().join("cartpole.xml")).unwrap();
    std::fs::write(models.path().join("broken.xml"), "<mujoco><worldbody><body></mujoco>").unwrap();
    let dir = models.path().to_str().unwrap().to_string();
    let server = ServerProcess::start(&["--models-dir", &dir, "--max-envs-per-session", "8", "--max-sessions", "4"]);
    let mut c = server.client().await;
    let good = create(&mut c, "mjcf", 2, r#"{"model": "cartpole.xml"}"#, pb::AutoresetMode::NextStep).await.unwrap();
    let id = good.session_id.clone();
    let check_good = |c: &mut ferrogym::proto::v1::ferro_gym_client::FerroGymClient<tonic::transport::Channel>| {
        let mut c = c.clone();
        let id = id.clone();
        async move {
            reset(&mut c, &id, Some(0)).await.expect("a good reset after a bad request");
            step(&mut c, &id, 2, 1, &[0.1, 0.2]).await.expect("a good step after a bad request");
        }
    };
    let creates: Vec<(&str, u32, &str, Code)> = vec![
        ("no-such-env", 1, "", Code::NotFound),
        ("mjcf", 1, "{not json", Code::InvalidArgument),
        ("mjcf", 1, r#"{"frame_skp": 2}"#, Code::InvalidArgument),
        ("mjcf", 1, r#"{"frame_skip": 0}"#, Code::InvalidArgument),
        ("mjcf", 0, r#"{"model": "cartpole.xml"}"#, Code::InvalidArgument),
        ("mjcf", 9, r#"{"model": "cartpole.xml"}"#, Code::ResourceExhausted),
        ("mjcf", 1, r#"{"model": "../cartpole.xml"}"#, Code::InvalidArgument),
        ("mjcf", 1, r#"{"model": "/etc/passwd"}"#, Code::InvalidArgument),
        ("mjcf", 1, r#"{"model": "missing.xml"}"#, Code::NotFound),
        ("mjcf", 1, r#"{"model": "broken.xml"}"#, Code::InvalidArgument),
    ];
    for (env, n, cfg, code) in creates {
        let err = create(&mut c, env, n, cfg, pb::AutoresetMode::NextStep).await.unwrap_err();
        assert_eq!(err.code(), code, "create {env} {n} {cfg}: {}", err.message());
        assert!(!err.message().is_empty());
        check_good(&mut c).await;
    }
    // Step before reset, on a fresh session.
    let fresh = create(&mut c, "mjcf", 1, r#"{"model": "cartpole.xml"}"#, pb::AutoresetMode::NextStep).await.unwrap();
    let err = step(&mut c, &fresh.session_id, 1, 1, &[0.0]).await.unwrap_err();
    assert_eq!(err.code(), Code::FailedPrecondition, "{}", err.message());
    check_good(&mut c).await;
    let steps: Vec<(pb::StepRequest, Code)> = vec![
        (
            pb::StepRequest {
                session_id: "nope".into(),
                actions: Some(f32_tensor(vec![2, 1], &[0.0, 0.0])),
                env_ids: vec![],
                batch_size: None,
            },
            Code::NotFound,
        ),
        (
            pb::StepRequest {
                session_id: id.clone(),
                actions: Some(f32_tensor(vec![3, 1], &[0.0; 3])),
                env_ids: vec![],
                batch_size: None,
            },
            Code::InvalidArgument,
        ),
        (
            pb::StepRequest {
                session_id: id.clone(),
                actions: Some(f32_tensor(vec![2, 1], &[0.0, f32::NAN])),
                env_ids: vec![],
                batch_size: None,
            },
            Code::InvalidArgument,
        ),
        (
            pb::StepRequest {
                session_id: id.clone(),
                actions: Some(f32_tensor(vec![2, 1], &[f32::INFINITY, 0.0])),
                env_ids: vec![],
                batch_size: None,
            },
            Code::InvalidArgument,
        ),
        (
            pb::StepRequest {
                session_id: id.clone(),
                actions: Some(pb::Tensor { shape: vec![2, 1], dtype: pb::Dtype::Float64 as i32, data: vec![0; 16] }),
                env_ids: vec![],
                batch_size: None,
            },
            Code::InvalidArgument,
        ),
        (
            pb::StepRequest {
                session_id: id.clone(),
                actions: Some(pb::Tensor { shape: vec![2, 1], dtype: pb::Dtype::Float32 as i32, data: vec![0; 5] }),
                env_ids: vec![],
                batch_size: None,
            },
            Code::InvalidArgument,
        ),
        (
            pb::StepRequest { session_id: id.clone(), actions: None, env_ids: vec![], batch_size: None },
            Code::InvalidArgument,
        ),
        (
            pb::StepRequest {
                session_id: id.clone(),
                actions: Some(f32_tensor(vec![1, 1], &[0.0])),
                env_ids: vec![7],
                batch_size: None,
            },
            Code::InvalidArgument,
        ),
        (
            pb::StepRequest {
                session_id: id.clone(),
                actions: Some(f32_tensor(vec![1, 1], &[0.0])),
                env_ids: vec![0],
                batch_size: Some(2),
            },
            Code::InvalidArgument,
        ),
    ];
    for (req, code) in steps {
        let what = format!("{req:?}");
        let err = c.step(req).await.unwrap_err();
        assert_eq!(err.code(), code, "{what}: {}", err.message());
        check_good(&mut c).await;
    }
    // Caps: sessions.
    let _s3 = create(&mut c, "mjcf", 1, r#"{"model": "cartpole.xml"}"#, pb::AutoresetMode::NextStep).await.unwrap();
    let _s4 = create(&mut c, "mjcf", 1, r#"{"model": "cartpole.xml"}"#, pb::AutoresetMode::NextStep).await.unwrap();
    let err = create(&mut c, "mjcf", 1, r#"{"model": "cartpole.xml"}"#, pb::AutoresetMode::NextStep).await.unwrap_err();
    assert_eq!(err.code(), Code::ResourceExhausted);
    check_good(&mut c).await;
}

#[tokio::test]
async fn async_steps_and_the_stream_match_sync() {
    let server = ServerProcess::start(&[]);
    let mut c = server.client().await;
    let want = in_process("mjcf", "{}", 2, 3, 6, 1);
    // Stream: 6 pipelined requests, responses in order.
    let s = create(&mut c, "mjcf", 2, "{}", pb::AutoresetMode::NextStep).await.unwrap();
    reset(&mut c, &s.session_id, Some(3)).await.unwrap();
    let reqs: Vec<pb::StepRequest> = (0..6)
        .map(|t| {
            let act: Vec<f32> = (0..2).map(|k| ((t + k) as f32 * 0.13).sin()).collect();
            pb::StepRequest {
                session_id: s.session_id.clone(),
                actions: Some(f32_tensor(vec![2, 1], &act)),
                env_ids: vec![],
                batch_size: None,
            }
        })
        .collect();
    let mut stream = c.step_stream(tokio_stream::iter(reqs)).await.unwrap().into_inner();
    let mut t = 1;
    while let Some(resp) = stream.message().await.unwrap() {
        let r = resp.result.unwrap();
        let mut row = decode_f32(&r.obs);
        row.extend(decode_f32(&r.reward));
        assert_eq!(row, want[t], "stream response {t}");
        t += 1;
    }
    assert_eq!(t, 7);
    // Async: send env 1 alone, then env 0 with batch_size 2.
    let s = create(&mut c, "mjcf", 2, "{}", pb::AutoresetMode::NextStep).await.unwrap();
    reset(&mut c, &s.session_id, Some(3)).await.unwrap();
    let act: Vec<f32> = (0..2).map(|k| (k as f32 * 0.13).sin()).collect();
    let r = c
        .step(pb::StepRequest {
            session_id: s.session_id.clone(),
            actions: Some(f32_tensor(vec![1, 1], &act[1..])),
            env_ids: vec![1],
            batch_size: Some(0),
        })
        .await
        .unwrap()
        .into_inner()
        .result
        .unwrap();
    assert!(r.env_ids.is_empty());
    let r = c
        .step(pb::StepRequest {
            session_id: s.session_id.clone(),
            actions: Some(f32_tensor(vec![1, 1], &act[..1])),
            env_ids: vec![0],
            batch_size: Some(2),
        })
        .await
        .unwrap()
        .into_inner()
        .result
        .unwrap();
    let obs = decode_f32(&r.obs);
    for (row, &env) in r.env_ids.iter().enumerate() {
        assert_eq!(obs[row * 4..row * 4 + 4], want[1][env as usize * 4..env as usize * 4 + 4]);
    }
}

#[tokio::test]
async fn a_vanished_client_has_its_session_reclaimed() {
    let server = ServerProcess::start(&["--idle-timeout-s", "1"]);
    {
        let mut c = server.client().await;
        let s = create(&mut c, "mjcf", 4, "{}", pb::AutoresetMode::NextStep).await.unwrap();
        reset(&mut c, &s.session_id, Some(0)).await.unwrap();
        // At most this one (a loaded machine may already have reclaimed it after 1 s idle).
        let info = c.get_server_info(pb::GetServerInfoRequest {}).await.unwrap().into_inner();
        assert!(info.sessions <= 1 && info.total_envs <= 4, "{info:?}");
    } // the client goes away without closing its session
    let mut c = server.client().await;
    let t0 = std::time::Instant::now();
    loop {
        let info = c.get_server_info(pb::GetServerInfoRequest {}).await.unwrap().into_inner();
        if (info.sessions, info.total_envs) == (0, 0) {
            break; // reclaimed
        }
        // A bound for a reaper that never runs, not a window a busy machine must hit.
        assert!(t0.elapsed() < std::time::Duration::from_secs(120), "not reclaimed: {info:?}");
        tokio::time::sleep(std::time::Duration::from_millis(200)).await;
    }
    // And the server still serves.
    let s = create(&mut c, "mjcf", 1, "{}", pb::AutoresetMode::NextStep).await.unwrap();
    reset(&mut c, &s.session_id, None).await.unwrap();
}

#[tokio::test]
async fn graceful_shutdown_while_a_client_is_stepping() {
    let mut server = ServerProcess::start(&[]);
    let mut c = server.client().await;
    let s = create(&mut c, "panda-reach", 4, "{}", pb::AutoresetMode::NextStep).await.unwrap();
    reset(&mut c, &s.session_id, Some(0)).await.unwrap();
    let id = s.session_id.clone();
    let stepping = tokio::spawn(async move {
        let mut ok = 0;
        loop {
            match step(&mut c, &id, 4, 7, &[0.0; 28]).await {
                Ok(_) => ok += 1,
                Err(e) => return (ok, e.code()),
            }
        }
    });
    tokio::time::sleep(std::time::Duration::from_millis(500)).await;
    let code = tokio::task::spawn_blocking(move || server.terminate()).await.unwrap();
    assert_eq!(code, Some(0), "exit code 0 after SIGTERM");
    let (ok, last) = stepping.await.unwrap();
    assert!(ok > 0, "steps went through before the shutdown");
    assert!(matches!(last, Code::Unavailable | Code::Cancelled | Code::Unknown | Code::Internal), "{last:?}");
}

#[tokio::test]
async fn tokens_are_checked_on_every_call_and_health_is_served() {
    let server = ServerProcess::start_with_env(&[], &[("FERROGYM_TOKEN", "s3cret")]);
    let mut c = server.client().await;
    let err = c.get_server_info(pb::GetServerInfoRequest {}).await.unwrap_err();
    assert_eq!(err.code(), Code::Unauthenticated);
    let mut req = tonic::Request::new(pb::GetServerInfoRequest {});
    req.metadata_mut().insert("authorization", "Bearer s3cret".parse().unwrap());
    let info = c.get_server_info(req).await.unwrap().into_inner();
    assert!(info.capabilities.iter().any(|c| c == "token-auth"));
    let mut bad = tonic::Request::new(pb::ListEnvsRequest {});
    bad.metadata_mut().insert("authorization", "Bearer s3creX".parse().unwrap());
    assert_eq!(c.list_envs(bad).await.unwrap_err().code(), Code::Unauthenticated);

    let open = ServerProcess::start(&[]);
    let channel = tonic::transport::Channel::from_shared(open.url()).unwrap().connect().await.unwrap();
    let mut health = tonic_health::pb::health_client::HealthClient::new(channel);
    let resp = health
        .check(tonic_health::pb::HealthCheckRequest { service: "ferrogym.v1.FerroGym".into() })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(resp.status, tonic_health::pb::health_check_response::ServingStatus::Serving as i32);
}

#[test]
fn non_loopback_needs_a_token() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_ferrogym"))
        .args(["serve", "--addr", "0.0.0.0:0"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--token"));
}

#[tokio::test]
async fn reflection_lists_the_services() {
    use tonic_reflection::pb::v1::server_reflection_client::ServerReflectionClient;
    use tonic_reflection::pb::v1::server_reflection_request::MessageRequest;
    use tonic_reflection::pb::v1::server_reflection_response::MessageResponse;
    use tonic_reflection::pb::v1::ServerReflectionRequest;
    let server = ServerProcess::start(&[]);
    let channel = tonic::transport::Channel::from_shared(server.url()).unwrap().connect().await.unwrap();
    let mut c = ServerReflectionClient::new(channel);
    let req = ServerReflectionRequest {
        host: String::new(),
        message_request: Some(MessageRequest::ListServices(String::new())),
    };
    let mut stream = c.server_reflection_info(tokio_stream::iter(vec![req])).await.unwrap().into_inner();
    let resp = stream.message().await.unwrap().unwrap();
    let Some(MessageResponse::ListServicesResponse(list)) = resp.message_response else { panic!("{resp:?}") };
    let names: Vec<String> = list.service.into_iter().map(|s| s.name).collect();
    assert!(names.contains(&"ferrogym.v1.FerroGym".to_string()), "{names:?}");
    assert!(names.contains(&"grpc.health.v1.Health".to_string()), "{names:?}");
}

#[tokio::test]
async fn an_oversized_message_is_refused_and_the_server_keeps_serving() {
    let server = ServerProcess::start(&["--max-message-bytes", "4096"]);
    let mut c = server.client().await;
    let s = create(&mut c, "mjcf", 1, "{}", pb::AutoresetMode::NextStep).await.unwrap();
    reset(&mut c, &s.session_id, Some(0)).await.unwrap();
    let big = pb::StepRequest {
        session_id: s.session_id.clone(),
        actions: Some(f32_tensor(vec![2048, 1], &vec![0.0; 2048])),
        env_ids: vec![],
        batch_size: None,
    };
    let err = c.step(big).await.unwrap_err();
    // The transport (tonic) refuses it before any handler runs, with OUT_OF_RANGE and the limit.
    assert_eq!(err.code(), Code::OutOfRange, "{}", err.message());
    assert!(err.message().contains("4096"), "{}", err.message());
    step(&mut c, &s.session_id, 1, 1, &[0.1]).await.expect("a normal step afterwards");
}

async fn reset_with(
    c: &mut ferrogym::proto::v1::ferro_gym_client::FerroGymClient<tonic::transport::Channel>,
    id: &str,
    env_ids: Vec<u32>,
    seed: Option<u64>,
    seeds: Vec<u64>,
) -> Result<pb::StepResult, tonic::Status> {
    c.reset(pb::ResetRequest { session_id: id.into(), env_ids, seed, seeds })
        .await
        .map(|r| r.into_inner().result.unwrap())
}

#[tokio::test]
async fn a_reset_with_seeds_seeds_each_env_exactly_and_a_wrong_count_is_refused() {
    let server = ServerProcess::start(&[]);
    let mut c = server.client().await;
    let seeds = [12u64, 3, u64::MAX];
    // Each env alone: a one-env session reset with the seed (env 0 gets seed + 0), then one step.
    let mut alone = Vec::new();
    for &s in &seeds {
        let one = create(&mut c, "panda-reach", 1, "{}", pb::AutoresetMode::NextStep).await.unwrap();
        let mut obs = decode_f32(&reset(&mut c, &one.session_id, Some(s)).await.unwrap().obs);
        obs.extend(decode_f32(&step(&mut c, &one.session_id, 1, 7, &[0.3; 7]).await.unwrap().obs));
        alone.push(obs);
    }
    let s = create(&mut c, "panda-reach", 3, "{}", pb::AutoresetMode::NextStep).await.unwrap();
    let id = s.session_id.clone();
    let first = decode_f32(&reset_with(&mut c, &id, vec![], None, seeds.to_vec()).await.unwrap().obs);
    let next = decode_f32(&step(&mut c, &id, 3, 7, &[0.3; 21]).await.unwrap().obs);
    for i in 0..3 {
        let mut got = first[i * 14..(i + 1) * 14].to_vec();
        got.extend(&next[i * 14..(i + 1) * 14]);
        assert_eq!(got, alone[i], "env {i} = a session of its own seeded with {}", seeds[i]);
    }
    // A subset, in request order.
    let r = reset_with(&mut c, &id, vec![2, 0], None, vec![3, 12]).await.unwrap();
    assert_eq!(r.env_ids, vec![2, 0]);
    let obs = decode_f32(&r.obs);
    assert_eq!(obs[..14], alone[1][..14]);
    assert_eq!(obs[14..], alone[0][..14]);
    // Refused: a count other than the envs reset, and seed together with seeds.
    let refused = [
        (vec![], None, vec![1, 2], "2 seeds for a reset of 3 envs"),
        (vec![1], None, vec![1, 2], "2 seeds for a reset of 1 envs"),
        (vec![], Some(4), vec![1, 2, 3], "not both"),
    ];
    for (env_ids, seed, seeds, message) in refused {
        let err = reset_with(&mut c, &id, env_ids, seed, seeds).await.unwrap_err();
        assert_eq!(err.code(), Code::InvalidArgument, "{}", err.message());
        assert!(err.message().contains(message), "{}", err.message());
        // The session keeps serving, and the refused reset changed nothing.
        let r = step(&mut c, &id, 3, 7, &[0.0; 21]).await.unwrap();
        assert!(!decode_f32(&r.obs).is_empty());
    }
}

#[tokio::test]
async fn finals_are_empty_unless_a_row_has_one() {
    let server = ServerProcess::start(&[]);
    let mut c = server.client().await;
    let cfg = r#"{"max_episode_steps": 2}"#;
    let next = create(&mut c, "mjcf", 2, cfg, pb::AutoresetMode::NextStep).await.unwrap();
    let same = create(&mut c, "mjcf", 2, cfg, pb::AutoresetMode::SameStep).await.unwrap();
    let k = next.spec.as_ref().unwrap().info.len() as u32;
    reset(&mut c, &next.session_id, Some(4)).await.unwrap();
    reset(&mut c, &same.session_id, Some(4)).await.unwrap();
    // The episodes end at step 2; step 3 is next-step mode's reset and same-step mode's first.
    for t in 1..=3 {
        let act = [0.2, -0.4];
        let n = step(&mut c, &next.session_id, 2, 1, &act).await.unwrap();
        let s = step(&mut c, &same.session_id, 2, 1, &act).await.unwrap();
        // Next-step mode never has finals: empty tensors, not a second copy of the observations.
        assert_eq!(n.final_obs.as_ref().unwrap().shape, vec![0, 4], "step {t}");
        assert_eq!(n.final_info.as_ref().unwrap().shape, vec![0, k], "step {t}");
        assert!(n.final_obs.as_ref().unwrap().data.is_empty() && n.final_info.as_ref().unwrap().data.is_empty());
        if t == 2 {
            // Same-step mode, the ending step: filled finals, the finished episode's last obs
            // (what next-step mode shows as this step's obs) and info.
            assert_eq!(s.has_final.as_ref().unwrap().data, vec![1, 1]);
            assert_eq!(s.final_obs.as_ref().unwrap().shape, vec![2, 4]);
            assert_eq!(s.final_info.as_ref().unwrap().shape, vec![2, k]);
            assert_eq!(decode_f32(&s.final_obs), decode_f32(&n.obs));
            assert_eq!(decode_f32(&s.final_info), decode_f32(&n.info));
            assert_ne!(decode_f32(&s.obs), decode_f32(&n.obs), "obs is the new episode's first");
        } else {
            assert_eq!(s.has_final.as_ref().unwrap().data, vec![0, 0], "step {t}");
            assert_eq!(s.final_obs.as_ref().unwrap().shape, vec![0, 4], "step {t}");
            assert_eq!(s.final_info.as_ref().unwrap().shape, vec![0, k], "step {t}");
        }
    }
}

type Client = ferrogym::proto::v1::ferro_gym_client::FerroGymClient<tonic::transport::Channel>;

/// Steps `steps` times with fixed actions; every obs, reward and flag of every row, as bits.
async fn snapshot_trace(c: &mut Client, id: &str, steps: usize) -> Vec<u32> {
    let mut out = Vec::new();
    for t in 0..steps {
        let r = step(c, id, 2, 1, &[(t as f32 * 0.37).sin(), (t as f32 * 0.91).cos()]).await.unwrap();
        out.extend(decode_f32(&r.obs).iter().chain(&decode_f32(&r.reward)).map(|v| v.to_bits()));
        for flags in [&r.terminated, &r.truncated, &r.is_first] {
            out.extend(flags.as_ref().unwrap().data.iter().map(|&b| u32::from(b)));
        }
    }
    out
}

async fn set_state(
    c: &mut Client,
    id: &str,
    env_ids: Vec<u32>,
    snaps: Vec<Vec<u8>>,
) -> Result<pb::StepResult, tonic::Status> {
    c.set_state(pb::SetStateRequest { session_id: id.into(), env_ids, snapshots: snaps })
        .await
        .map(|r| r.into_inner().result.unwrap())
}

#[tokio::test]
async fn snapshots_restore_across_sessions_and_server_restarts_and_bad_ones_are_refused() {
    let config = r#"{"max_episode_steps": 4}"#;
    let mut server = ServerProcess::start(&[]);
    let mut c = server.client().await;
    let s1 = create(&mut c, "mjcf", 2, config, pb::AutoresetMode::NextStep).await.unwrap().session_id;
    reset(&mut c, &s1, Some(3)).await.unwrap();
    snapshot_trace(&mut c, &s1, 2).await;
    let last = step(&mut c, &s1, 2, 1, &[0.5, -0.5]).await.unwrap();
    let got = c.get_state(pb::GetStateRequest { session_id: s1.clone(), env_ids: vec![] }).await.unwrap().into_inner();
    assert_eq!(got.env_ids, vec![0, 1]);
    let one = c.get_state(pb::GetStateRequest { session_id: s1.clone(), env_ids: vec![1] }).await.unwrap().into_inner();
    assert_eq!((one.env_ids, &one.snapshots[0]), (vec![1], &got.snapshots[1]));
    // 6 steps from the snapshot cross an episode end (4-step episodes) and its autoreset.
    let expected = snapshot_trace(&mut c, &s1, 6).await;
    assert!(expected.len() > 12);

    // Another session of the same env and config.
    let s2 = create(&mut c, "mjcf", 2, config, pb::AutoresetMode::NextStep).await.unwrap().session_id;
    let restored = set_state(&mut c, &s2, vec![], got.snapshots.clone()).await.unwrap();
    assert_eq!(restored.env_ids, vec![0, 1]);
    assert_eq!(decode_f32(&restored.obs), decode_f32(&last.obs), "SetState returns the saved rows");
    assert_eq!(decode_f32(&restored.reward), decode_f32(&last.reward));
    assert_eq!(snapshot_trace(&mut c, &s2, 6).await, expected, "another session continues bit for bit");

    // Bad snapshots: INVALID_ARGUMENT with the reason; the session keeps serving, unchanged.
    set_state(&mut c, &s2, vec![], got.snapshots.clone()).await.unwrap();
    let mut truncated = got.snapshots.clone();
    let half = truncated[1].len() / 2;
    truncated[1].truncate(half);
    let err = set_state(&mut c, &s2, vec![], truncated).await.unwrap_err();
    assert_eq!(err.code(), Code::InvalidArgument);
    assert!(err.message().contains("truncated"), "{}", err.message());
    let err = set_state(&mut c, &s2, vec![0], got.snapshots.clone()).await.unwrap_err();
    assert_eq!(err.code(), Code::InvalidArgument);
    let mut nan = got.snapshots[0].clone();
    let at = nan.windows(10).position(|w| w == b"\x06\0\0\0mujoco").unwrap() + 14;
    nan[at..at + 8].copy_from_slice(&f64::NAN.to_le_bytes());
    let err = set_state(&mut c, &s2, vec![0], vec![nan]).await.unwrap_err();
    assert!(err.code() == Code::InvalidArgument && err.message().contains("NaN"), "{}", err.message());
    let other = create(&mut c, "mjcf", 2, r#"{"max_episode_steps": 5}"#, pb::AutoresetMode::NextStep).await.unwrap();
    let err = set_state(&mut c, &other.session_id, vec![], got.snapshots.clone()).await.unwrap_err();
    assert!(err.code() == Code::InvalidArgument && err.message().contains("max_episode_steps"), "{}", err.message());
    assert_eq!(snapshot_trace(&mut c, &s2, 6).await, expected, "refused restores changed nothing");

    // A fresh server process: the snapshot carries everything.
    drop(c);
    let code = tokio::task::spawn_blocking(move || server.terminate()).await.unwrap();
    assert_eq!(code, Some(0));
    let server = ServerProcess::start(&[]);
    let mut c = server.client().await;
    let s3 = create(&mut c, "mjcf", 2, config, pb::AutoresetMode::NextStep).await.unwrap().session_id;
    set_state(&mut c, &s3, vec![], got.snapshots.clone()).await.unwrap();
    assert_eq!(snapshot_trace(&mut c, &s3, 6).await, expected, "restores after a server restart");
}

#[tokio::test]
async fn create_sessions_seed_seeds_the_first_reset_only() {
    let server = ServerProcess::start(&[]);
    let mut c = server.client().await;
    let seeded = |seed: Option<u64>| pb::CreateSessionRequest {
        env_id: "panda-reach".into(),
        num_envs: 2,
        seed,
        config_json: "{}".into(),
        autoreset: pb::AutoresetMode::NextStep as i32,
        threads: 0,
    };
    let first_obs = |r: &pb::StepResult| decode_f32(&r.obs);
    // The rule's reference: CreateSession's seed 5 taken by an unseeded first reset equals a reset
    // that names seed 5 itself.
    let a = c.create_session(seeded(Some(5))).await.unwrap().into_inner();
    let b = c.create_session(seeded(None)).await.unwrap().into_inner();
    let from_create = first_obs(&reset(&mut c, &a.session_id, None).await.unwrap());
    assert_eq!(from_create, first_obs(&reset(&mut c, &b.session_id, Some(5)).await.unwrap()));
    // A first reset with its own seed replaces CreateSession's, and a later unseeded reset does
    // not fall back to it: it continues the envs' streams.
    let late = c.create_session(seeded(Some(5))).await.unwrap().into_inner();
    let own = first_obs(&reset(&mut c, &late.session_id, Some(9)).await.unwrap());
    assert_ne!(own, from_create);
    let later = first_obs(&reset(&mut c, &late.session_id, None).await.unwrap());
    assert_ne!(later, from_create, "a late unseeded reset used CreateSession's seed");
    assert_ne!(later, own);
}
