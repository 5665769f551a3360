//! The sharp edges of the protocol against a real server process (issue 18): shutdown with an
//! open stream, async misuse, client-given shapes and counts, huge echoed inputs, duplicate
//! config keys, model files outside the models directory, tokens and health.

mod common;

use std::time::{Duration, Instant};

use common::server::*;
use ferrogym::proto::v1 as pb;
use tonic::Code;

type Client = pb::ferro_gym_client::FerroGymClient<tonic::transport::Channel>;

fn step_req(id: &str, shape: Vec<u32>, data: &[f32], env_ids: Vec<u32>, batch_size: Option<u32>) -> pb::StepRequest {
    let mut actions = f32_tensor(vec![data.len() as u32], data);
    actions.shape = shape;
    pb::StepRequest { session_id: id.into(), actions: Some(actions), env_ids, batch_size }
}

/// A receive-only request: no env_ids, no actions, batch_size k.
fn recv_req(id: &str, k: u32) -> pb::StepRequest {
    pb::StepRequest { session_id: id.into(), actions: None, env_ids: vec![], batch_size: Some(k) }
}

async fn step_raw(c: &mut Client, req: pb::StepRequest) -> Result<pb::StepResult, tonic::Status> {
    c.step(req).await.map(|r| r.into_inner().result.unwrap())
}

#[tokio::test]
async fn sigterm_with_an_open_stream_ends_it_with_unavailable_after_the_grace_and_exits_0() {
    let mut server = ServerProcess::start(&["--shutdown-grace-s", "1"]);
    let mut c = server.client().await;
    let s = create(&mut c, "mjcf", 1, "{}", pb::AutoresetMode::NextStep).await.unwrap();
    reset(&mut c, &s.session_id, Some(0)).await.unwrap();
    let (tx, rx) = tokio::sync::mpsc::channel(4);
    let mut stream = c.step_stream(tokio_stream::wrappers::ReceiverStream::new(rx)).await.unwrap().into_inner();
    let one = || step_req(&s.session_id, vec![1, 1], &[0.1], vec![], None);
    tx.send(one()).await.unwrap();
    assert!(stream.message().await.unwrap().is_some(), "the stream works");

    let pid = server.child.id().to_string();
    assert!(std::process::Command::new("kill").args(["-TERM", &pid]).status().unwrap().success());
    let signalled = Instant::now();
    // Within the grace period the open stream still serves.
    tokio::time::sleep(Duration::from_millis(200)).await;
    tx.send(one()).await.unwrap();
    assert!(stream.message().await.unwrap().is_some(), "the stream still works during the grace period");
    // Then it ends with UNAVAILABLE, although the client keeps it open (tx is alive).
    // (The bounds below are for a server that hangs, not windows a loaded machine must hit.)
    let ended = tokio::time::timeout(Duration::from_secs(60), stream.message()).await.expect("the stream ended");
    let status = ended.expect_err("the stream ends with a status");
    assert_eq!(status.code(), Code::Unavailable, "{}", status.message());
    let waited = signalled.elapsed();
    assert!(waited >= Duration::from_millis(900), "ended after the grace period, not before: {waited:?}");
    // And the process exits 0 soon after.
    let code = tokio::task::spawn_blocking(move || {
        let t0 = Instant::now();
        loop {
            if let Some(s) = server.child.try_wait().unwrap() {
                return s.code();
            }
            assert!(t0.elapsed() < Duration::from_secs(60), "the server did not exit");
            std::thread::sleep(Duration::from_millis(20));
        }
    })
    .await
    .unwrap();
    assert_eq!(code, Some(0));
    println!("exit {:?} after SIGTERM (grace 1 s)", signalled.elapsed());
    drop(tx);
}

/// Receives whatever is in flight, then checks a sync step works: the session is not wedged.
async fn still_works(c: &mut Client, id: &str, in_flight: u32, what: &str) {
    if in_flight > 0 {
        let r = step_raw(c, recv_req(id, in_flight)).await.unwrap_or_else(|e| panic!("{what}: recv: {e:?}"));
        assert_eq!(r.env_ids.len() as u32, in_flight, "{what}");
    }
    step(c, id, 3, 1, &[0.0; 3]).await.unwrap_or_else(|e| panic!("{what}: sync step afterwards: {e:?}"));
}

#[tokio::test]
async fn async_misuse_is_refused_and_never_wedges_a_session() {
    let server = ServerProcess::start(&[]);
    let mut c = server.client().await;
    let cfg = r#"{"max_episode_steps": 50}"#;
    let a = create(&mut c, "mjcf", 3, cfg, pb::AutoresetMode::NextStep).await.unwrap().session_id;
    let b = create(&mut c, "mjcf", 3, cfg, pb::AutoresetMode::NextStep).await.unwrap().session_id;
    reset(&mut c, &a, Some(7)).await.unwrap();
    reset(&mut c, &b, Some(7)).await.unwrap();
    let act = [0.3, -0.2, 0.9];

    // The old wedge: every env sent with batch_size 0. Sync step, reset and snapshots must wait,
    // a receive-only request gets them all, in two receives, and they equal a sync step's rows.
    let sent = step_raw(&mut c, step_req(&a, vec![3, 1], &act, vec![0, 1, 2], Some(0))).await.unwrap();
    assert!(sent.env_ids.is_empty(), "batch_size 0 returns at once");
    let err = step(&mut c, &a, 3, 1, &act).await.unwrap_err();
    assert_eq!(err.code(), Code::FailedPrecondition, "sync step while in flight: {}", err.message());
    let err = reset(&mut c, &a, None).await.unwrap_err();
    assert_eq!(err.code(), Code::FailedPrecondition, "reset while in flight: {}", err.message());
    let err = c.get_state(pb::GetStateRequest { session_id: a.clone(), env_ids: vec![] }).await.unwrap_err();
    assert_eq!(err.code(), Code::FailedPrecondition, "{}", err.message());
    let err = step_raw(&mut c, recv_req(&a, 4)).await.unwrap_err();
    assert_eq!(err.code(), Code::InvalidArgument, "recv more than in flight: {}", err.message());
    let first = step_raw(&mut c, recv_req(&a, 2)).await.unwrap();
    let second = step_raw(&mut c, recv_req(&a, 1)).await.unwrap();
    let want = step(&mut c, &b, 3, 1, &act).await.unwrap();
    let want_obs = decode_f32(&want.obs);
    let mut got: Vec<u32> = Vec::new();
    for r in [&first, &second] {
        let obs = decode_f32(&r.obs);
        for (row, &env) in r.env_ids.iter().enumerate() {
            let e = env as usize;
            assert_eq!(obs[row * 4..row * 4 + 4], want_obs[e * 4..e * 4 + 4], "env {env} as a sync step");
            got.push(env);
        }
    }
    got.sort();
    assert_eq!(got, vec![0, 1, 2], "every env sent was received once");
    still_works(&mut c, &a, 0, "after the batch_size 0 send").await;

    // Receive with nothing in flight (it would wait forever).
    let err = step_raw(&mut c, recv_req(&a, 1)).await.unwrap_err();
    assert_eq!(err.code(), Code::InvalidArgument, "{}", err.message());
    still_works(&mut c, &a, 0, "after a receive with nothing in flight").await;

    // batch_size 0 without env_ids: neither a send nor a receive.
    let err = step_raw(&mut c, step_req(&a, vec![3, 1], &act, vec![], Some(0))).await.unwrap_err();
    assert_eq!(err.code(), Code::InvalidArgument, "{}", err.message());
    still_works(&mut c, &a, 0, "after batch_size 0 without env_ids").await;

    // The same env sent twice: while in flight, and twice in one request.
    step_raw(&mut c, step_req(&a, vec![1, 1], &[0.5], vec![0], Some(0))).await.unwrap();
    let err = step_raw(&mut c, step_req(&a, vec![1, 1], &[0.5], vec![0], Some(0))).await.unwrap_err();
    assert_eq!(err.code(), Code::FailedPrecondition, "{}", err.message());
    let err = step_raw(&mut c, step_req(&a, vec![2, 1], &[0.5, 0.5], vec![1, 1], Some(0))).await.unwrap_err();
    assert_eq!(err.code(), Code::InvalidArgument, "{}", err.message());
    // A receive-only request carrying actions is refused and receives nothing.
    let err = step_raw(&mut c, step_req(&a, vec![1, 1], &[0.5], vec![], Some(1))).await.unwrap_err();
    assert_eq!(err.code(), Code::InvalidArgument, "{}", err.message());
    // A send whose receive asks for more than would be in flight sends nothing.
    let err = step_raw(&mut c, step_req(&a, vec![1, 1], &[0.5], vec![2], Some(3))).await.unwrap_err();
    assert_eq!(err.code(), Code::InvalidArgument, "{}", err.message());
    still_works(&mut c, &a, 1, "after sending an env twice").await;

    // Receive-only also works on a stream, with an empty [0, 1] tensor.
    step_raw(&mut c, step_req(&a, vec![2, 1], &[0.1, 0.2], vec![2, 0], Some(0))).await.unwrap();
    let reqs = vec![step_req(&a, vec![0, 1], &[], vec![], Some(2))];
    let mut stream = c.step_stream(tokio_stream::iter(reqs)).await.unwrap().into_inner();
    let r = stream.message().await.unwrap().unwrap().result.unwrap();
    assert_eq!(r.env_ids.len(), 2);
    still_works(&mut c, &a, 0, "after a receive on a stream").await;
}

#[tokio::test]
async fn client_shapes_and_counts_are_checked_exactly_without_overflow() {
    let server = ServerProcess::start(&["--max-envs-per-session", "8"]);
    let mut c = server.client().await;
    let id = create(&mut c, "mjcf", 2, "{}", pb::AutoresetMode::NextStep).await.unwrap().session_id;
    reset(&mut c, &id, Some(0)).await.unwrap();
    let big = 1u32 << 31;
    let shapes: Vec<(Vec<u32>, usize, Vec<u32>)> = vec![
        (vec![2, 1, 1], 2, vec![]),        // extra dimension, same element count
        (vec![2], 2, vec![]),              // missing dimension
        (vec![1, 2], 2, vec![]),           // transposed
        (vec![big, big], 2, vec![]),       // 2^62 elements: overflowed before
        (vec![big, big, 4], 2, vec![]),    // 2^64 × 4 bytes wraps to 0 …
        (vec![0, big, big, 4], 0, vec![]), // … and no data
        (vec![u32::MAX; 40], 2, vec![]),   // many huge dimensions
        (vec![1, 1, 1], 1, vec![0]),       // async, extra dimension
        (vec![big, big], 1, vec![0]),      // async, overflow
    ];
    for (shape, values, env_ids) in shapes {
        let what = format!("{shape:?} with env_ids {env_ids:?}");
        let err = step_raw(&mut c, step_req(&id, shape, &vec![0.0; values], env_ids, None)).await.unwrap_err();
        assert_eq!(err.code(), Code::InvalidArgument, "{what}: {}", err.message());
        assert!(err.message().contains("shape"), "{what}: {}", err.message());
        assert!(err.message().len() < 400, "{what}: {}", err.message());
        step(&mut c, &id, 2, 1, &[0.1, 0.2]).await.expect("a good step afterwards");
    }
    // Counts: each refused with its own code, and the server keeps serving.
    let err = step_raw(&mut c, step_req(&id, vec![1, 1], &[0.0], vec![u32::MAX], None)).await.unwrap_err();
    assert_eq!(err.code(), Code::InvalidArgument, "{}", err.message());
    let err = step_raw(&mut c, step_req(&id, vec![1, 1], &[0.0], vec![0], Some(u32::MAX))).await.unwrap_err();
    assert_eq!(err.code(), Code::InvalidArgument, "{}", err.message());
    let err = step_raw(&mut c, recv_req(&id, u32::MAX)).await.unwrap_err();
    assert_eq!(err.code(), Code::InvalidArgument, "{}", err.message());
    let err = create(&mut c, "mjcf", u32::MAX, "{}", pb::AutoresetMode::NextStep).await.unwrap_err();
    assert_eq!(err.code(), Code::ResourceExhausted, "{}", err.message());
    let many_threads =
        pb::CreateSessionRequest { env_id: "mjcf".into(), num_envs: 1, threads: u32::MAX, ..Default::default() };
    assert_eq!(c.create_session(many_threads).await.unwrap_err().code(), Code::ResourceExhausted);
    // The largest seed: env i gets seed + i, wrapping.
    reset(&mut c, &id, Some(u64::MAX)).await.expect("seed u64::MAX + 1 wraps");
    step(&mut c, &id, 2, 1, &[0.1, 0.2]).await.unwrap();
}

#[tokio::test]
async fn huge_client_strings_are_cut_so_the_real_status_arrives() {
    let models = tempfile::tempdir().unwrap();
    std::fs::copy(common::models_dir().join("examples/cartpole.xml"), models.path().join("cartpole.xml")).unwrap();
    let dir = models.path().to_str().unwrap().to_string();
    let server = ServerProcess::start(&["--models-dir", &dir]);
    let mut c = server.client().await;
    let long = "x".repeat(15_000);
    let long_multibyte = "é".repeat(15_000);
    let err = create(&mut c, &long, 1, "", pb::AutoresetMode::NextStep).await.unwrap_err();
    assert_eq!(err.code(), Code::NotFound, "{}", &err.message()[..200.min(err.message().len())]);
    assert!(err.message().contains("… (15000 characters)") && err.message().len() < 1000, "{}", err.message());
    let ids: Vec<&str> = ferrogym::envs::registry().iter().map(|e| e.id).collect();
    let listed = format!("registered envs: {}", ids.join(", "));
    assert!(err.message().ends_with(&listed), "{} does not end with {listed}", err.message());
    assert!(listed.ends_with("capsule-track, capsule-track-v1"), "{listed}");
    let err = create(&mut c, &long_multibyte, 1, "", pb::AutoresetMode::NextStep).await.unwrap_err();
    assert_eq!(err.code(), Code::NotFound);
    assert!(err.message().len() <= 1024, "{}", err.message().len());
    let cases = [
        format!(r#"{{"{long}": 1}}"#),       // an unknown key, echoed by serde
        format!(r#"{{"model": "{long}"}}"#), // a model path
        format!(r#"{{"model": "../{long_multibyte}"}}"#),
        format!(r#"{{"forward_body": "{long}", "model": "cartpole.xml"}}"#),
        format!("{{{long}"), // not JSON
    ];
    for config in &cases {
        let err = create(&mut c, "mjcf", 1, config, pb::AutoresetMode::NextStep).await.unwrap_err();
        assert!(matches!(err.code(), Code::InvalidArgument | Code::NotFound), "{:?}", err.code());
        assert!(err.message().len() <= 1024, "{}", err.message().len());
    }
    let err = reset(&mut c, &long, None).await.unwrap_err();
    assert_eq!(err.code(), Code::NotFound);
    assert!(err.message().contains("(15000 characters)"), "{}", err.message());
    let err = step(&mut c, &long_multibyte, 1, 1, &[0.0]).await.unwrap_err();
    assert_eq!(err.code(), Code::NotFound);
    let err = c.close_session(pb::CloseSessionRequest { session_id: long.clone() }).await.unwrap_err();
    assert_eq!(err.code(), Code::NotFound);
}

#[tokio::test]
async fn duplicate_keys_and_model_files_outside_the_models_directory_are_refused_with_relative_paths() {
    let tmp = tempfile::tempdir().unwrap();
    let models = tmp.path().join("models");
    std::fs::create_dir_all(models.join("robot")).unwrap();
    let cartpole = std::fs::read_to_string(common::models_dir().join("examples/cartpole.xml")).unwrap();
    std::fs::write(tmp.path().join("outside.xml"), &cartpole).unwrap();
    std::fs::write(models.join("cartpole.xml"), &cartpole).unwrap();
    // A model that includes a file inside (a body) works; one including a file outside does not.
    std::fs::write(
        models.join("robot/part.xml"),
        r#"<mujoco><worldbody><body name="extra" pos="0 0 1"><geom type="sphere" size="0.1"/></body></worldbody></mujoco>"#,
    )
    .unwrap();
    let with_include = cartpole.replacen("<worldbody>", r#"<include file="robot/part.xml"/><worldbody>"#, 1);
    std::fs::write(models.join("included.xml"), &with_include).unwrap();
    std::fs::write(models.join("escape.xml"), r#"<mujoco><include file="../outside.xml"/></mujoco>"#).unwrap();
    std::fs::write(
        models.join("robot/mesh.xml"),
        r#"<mujoco><asset><mesh name="m" file="/etc/hostname"/></asset></mujoco>"#,
    )
    .unwrap();
    std::fs::write(models.join("nested.xml"), r#"<mujoco><include file="robot/mesh.xml"/></mujoco>"#).unwrap();
    std::fs::write(models.join("broken.xml"), r#"<mujoco><include file="robot/missing.xml"/></mujoco>"#).unwrap();
    let dir = models.to_str().unwrap().to_string();
    let server = ServerProcess::start(&["--models-dir", &dir]);
    let mut c = server.client().await;
    let ok = create(&mut c, "mjcf", 1, r#"{"model": "included.xml"}"#, pb::AutoresetMode::NextStep).await.unwrap();
    reset(&mut c, &ok.session_id, Some(0)).await.unwrap();
    let tmp_text = tmp.path().to_str().unwrap().to_string();
    let refused: [(&str, Code, &str); 7] = [
        (r#"{"frame_skip": 2, "frame_skip": 3}"#, Code::InvalidArgument, "duplicate key \"frame_skip\""),
        (r#"{"model": "cartpole.xml", "x": {"a": 1, "a": 1}}"#, Code::InvalidArgument, "duplicate key \"a\""),
        (r#"{"model": "escape.xml"}"#, Code::InvalidArgument, "escape.xml: <include file=\"../outside.xml\">"),
        (r#"{"model": "nested.xml"}"#, Code::InvalidArgument, "robot/mesh.xml: <mesh file=\"/etc/hostname\">"),
        (r#"{"model": "../outside.xml"}"#, Code::InvalidArgument, "outside the models directory"),
        (r#"{"model": "missing.xml"}"#, Code::NotFound, "missing.xml"),
        (r#"{"model": "broken.xml"}"#, Code::InvalidArgument, "broken.xml"),
    ];
    for (config, code, needle) in refused {
        let err = create(&mut c, "mjcf", 1, config, pb::AutoresetMode::NextStep).await.unwrap_err();
        assert_eq!(err.code(), code, "{config}: {}", err.message());
        assert!(err.message().contains(needle), "{config}: {}", err.message());
        assert!(!err.message().contains(&tmp_text), "{config}: the message shows an absolute path: {}", err.message());
    }
    step(&mut c, &ok.session_id, 1, 1, &[0.1]).await.expect("still serving");
}

fn health_request() -> tonic_health::pb::HealthCheckRequest {
    tonic_health::pb::HealthCheckRequest { service: "ferrogym.v1.FerroGym".into() }
}

async fn check_token_server(server: &ServerProcess, token: &str) {
    let channel = tonic::transport::Channel::from_shared(server.url()).unwrap().connect().await.unwrap();
    // Health needs no token (probes cannot send metadata).
    let mut health = tonic_health::pb::health_client::HealthClient::new(channel.clone());
    let resp = health.check(health_request()).await.expect("health without a token").into_inner();
    assert_eq!(resp.status, tonic_health::pb::health_check_response::ServingStatus::Serving as i32);
    // FerroGym calls and reflection do.
    let mut c = pb::ferro_gym_client::FerroGymClient::new(channel.clone());
    assert_eq!(c.get_server_info(pb::GetServerInfoRequest {}).await.unwrap_err().code(), Code::Unauthenticated);
    let mut req = tonic::Request::new(pb::GetServerInfoRequest {});
    req.metadata_mut().insert("authorization", format!("Bearer {token}").parse().unwrap());
    let info = c.get_server_info(req).await.expect("with the token").into_inner();
    assert!(info.capabilities.iter().any(|c| c == "token-auth"));
    use tonic_reflection::pb::v1::server_reflection_client::ServerReflectionClient;
    use tonic_reflection::pb::v1::server_reflection_request::MessageRequest;
    let mut r = ServerReflectionClient::new(channel);
    let list = tonic_reflection::pb::v1::ServerReflectionRequest {
        host: String::new(),
        message_request: Some(MessageRequest::ListServices(String::new())),
    };
    let err = r.server_reflection_info(tokio_stream::iter(vec![list])).await.unwrap_err();
    assert_eq!(err.code(), Code::Unauthenticated);
}

#[tokio::test]
async fn the_token_comes_from_a_file_or_the_environment_and_health_needs_none() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("token");
    std::fs::write(&file, "from-a-file\n").unwrap();
    let server = ServerProcess::start(&["--token-file", file.to_str().unwrap()]);
    check_token_server(&server, "from-a-file").await;
    let server = ServerProcess::start_with_env(&[], &[("FERROGYM_TOKEN", "from-the-env")]);
    check_token_server(&server, "from-the-env").await;
    // No token on the command line (it would show in the process list); an empty file is an error.
    let run = |args: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_ferrogym"))
            .args(["serve", "--addr", "127.0.0.1:0"])
            .args(args)
            .env_remove("FERROGYM_TOKEN")
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .output()
            .unwrap()
    };
    let out = run(&["--token", "visible"]);
    assert_eq!(out.status.code(), Some(2), "--token is gone");
    std::fs::write(&file, "  \n").unwrap();
    let out = run(&["--token-file", file.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("is empty"), "{}", String::from_utf8_lossy(&out.stderr));
}

#[tokio::test]
async fn a_session_is_reclaimed_once_its_clients_connection_is_gone_and_kept_while_it_lives() {
    let server = ServerProcess::start(&["--max-sessions", "1", "--orphan-grace-s", "1", "--idle-timeout-s", "3600"]);
    let mut owner = server.client().await;
    let s = create(&mut owner, "mjcf", 2, "{}", pb::AutoresetMode::NextStep).await.unwrap();
    // Longer than the grace with the connection open: the session keeps its slot (how slow the
    // machine is can only lengthen this wait, never make it wrong).
    tokio::time::sleep(Duration::from_secs(3)).await;
    let mut other = server.client().await;
    let e = create(&mut other, "mjcf", 1, "{}", pb::AutoresetMode::NextStep).await.expect_err("the slot is held");
    assert_eq!(e.code(), tonic::Code::ResourceExhausted, "{}", e.message());
    reset(&mut owner, &s.session_id, Some(0)).await.expect("a live connection's session stays");
    // A second connection that uses the session takes it over: the first going away is harmless.
    let mut heir = server.client().await;
    reset(&mut heir, &s.session_id, Some(1)).await.unwrap();
    drop(owner);
    tokio::time::sleep(Duration::from_secs(3)).await;
    reset(&mut heir, &s.session_id, Some(2)).await.expect("the session followed the connection that used it last");
    // Its last user's connection closes: the slot comes back after the grace, not the idle
    // timeout. The bound is for a reaper that never runs, not a window the machine must hit.
    drop(heir);
    let t0 = Instant::now();
    loop {
        match create(&mut other, "mjcf", 1, "{}", pb::AutoresetMode::NextStep).await {
            Ok(_) => break,
            Err(e) => assert_eq!(e.code(), tonic::Code::ResourceExhausted, "{}", e.message()),
        }
        assert!(t0.elapsed() < Duration::from_secs(120), "the orphaned session was never reclaimed");
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
}
