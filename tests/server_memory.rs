//! Untrusted models under limits, memory budgets, compiles that block no one, and memory that
//! comes back (issue 18 findings 1, 2 and 4), against a real server process.

mod common;

use std::path::Path;
use std::time::{Duration, Instant};

use common::server::*;
use ferrogym::proto::v1 as pb;
use tonic::Code;

type Client = pb::ferro_gym_client::FerroGymClient<tonic::transport::Channel>;

const MIB: u64 = 1 << 20;

/// A models directory with the example cart-pole, `big.xml` (the same cart-pole without its
/// `<size>`: MuJoCo 2.2.2's default arena, ~12.6 MiB of mjData per env, so that budgets of a few
/// hundred MiB are crossed by tens of envs) and `extra` (file name, XML) models.
fn models_dir(extra: &[(&str, String)]) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let cartpole = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/examples/cartpole.xml");
    let xml = std::fs::read_to_string(cartpole).unwrap();
    std::fs::write(dir.path().join("cartpole.xml"), &xml).unwrap();
    let big: String = xml.lines().filter(|l| !l.trim_start().starts_with("<size")).map(|l| format!("{l}\n")).collect();
    assert_ne!(big, xml, "the example cart-pole sizes its arena");
    std::fs::write(dir.path().join("big.xml"), big).unwrap();
    for (name, xml) in extra {
        std::fs::write(dir.path().join(name), xml).unwrap();
    }
    dir
}

fn config(model: &str) -> String {
    format!(r#"{{"model": "{model}"}}"#)
}

async fn create_model(c: &mut Client, model: &str, n: u32) -> Result<pb::CreateSessionResponse, tonic::Status> {
    create(c, "mjcf", n, &config(model), pb::AutoresetMode::NextStep).await
}

async fn close(c: &mut Client, id: &str) {
    c.close_session(pb::CloseSessionRequest { session_id: id.into() }).await.unwrap();
}

async fn memory_in_use(c: &mut Client) -> u64 {
    c.get_server_info(pb::GetServerInfoRequest {}).await.unwrap().into_inner().memory_bytes
}

/// Steps `id` (n envs, one action each) once and checks it answered.
async fn steps(c: &mut Client, id: &str, n: u32) {
    let r = step(c, id, n, 1, &vec![0.1; n as usize]).await.expect("the other session keeps stepping");
    assert_eq!(decode_f32(&r.reward).len(), n as usize);
}

fn alive(server: &mut ServerProcess) -> bool {
    server.child.try_wait().unwrap().is_none()
}

/// A model with `n` static sphere geoms: MuJoCo 2.2.2 compiles it in time growing with n² (about
/// 2.5 s for 30 000 on a quiet 2-core machine) in little memory.
fn slow_model(n: usize) -> String {
    let geoms: String = (0..n).map(|i| format!(r#"<geom pos="{} {} 0" size="0.1"/>"#, i % 300, i / 300)).collect();
    format!(r#"<mujoco><worldbody>{geoms}<body><freejoint/><geom size="0.1"/></body></worldbody></mujoco>"#)
}

#[tokio::test]
async fn models_asking_too_much_memory_or_time_are_refused_while_other_sessions_keep_stepping() {
    let nuserdata = r#"<mujoco><size nuserdata="200000000"/><worldbody><body><joint name="j"/>
        <geom size="0.1"/></body></worldbody><actuator><motor joint="j"/></actuator></mujoco>"#;
    let hfield = r#"<mujoco><asset><hfield name="h" nrow="100000" ncol="100000" size="1 1 1 0.1"/></asset>
        <worldbody><geom type="hfield" hfield="h"/><body pos="0 0 1"><freejoint/><geom size="0.1"/></body>
        </worldbody></mujoco>"#;
    let broken = "<mujoco><worldbody><body></mujoco>";
    let models = models_dir(&[
        ("nuserdata.xml", nuserdata.to_string()),
        ("hfield.xml", hfield.to_string()),
        ("broken.xml", broken.to_string()),
        ("slow.xml", slow_model(30_000)),
    ]);
    let dir = models.path().to_str().unwrap().to_string();
    let mut server = ServerProcess::start(&[
        "--models-dir",
        &dir,
        "--max-memory-bytes",
        &(512 * MIB).to_string(),
        "--compile-timeout-s",
        "1",
    ]);
    let mut c = server.client().await;
    let other = create_model(&mut c, "cartpole.xml", 2).await.unwrap();
    reset(&mut c, &other.session_id, Some(0)).await.unwrap();
    steps(&mut c, &other.session_id, 2).await;

    for (model, limit) in
        [("nuserdata.xml", "memory limit"), ("hfield.xml", "memory limit"), ("slow.xml", "time limit")]
    {
        let t0 = Instant::now();
        let e = create_model(&mut c, model, 4).await.expect_err(model);
        println!("{model}: {:?} after {:?}: {}", e.code(), t0.elapsed(), e.message());
        assert_eq!(e.code(), Code::ResourceExhausted, "{model}: {}", e.message());
        assert!(e.message().contains(limit) && e.message().contains(model), "{model}: {}", e.message());
        assert!(!e.message().contains(&dir), "{model}: the models directory's location stays private");
        assert!(alive(&mut server), "the server survived {model}");
        steps(&mut c, &other.session_id, 2).await;
    }
    let e = create_model(&mut c, "broken.xml", 1).await.expect_err("broken");
    assert_eq!(e.code(), Code::InvalidArgument, "{}", e.message());
    assert!(e.message().contains("broken.xml") && e.message().contains("XML"), "MuJoCo's message: {}", e.message());
    assert!(!e.message().contains(&dir), "{}", e.message());
    steps(&mut c, &other.session_id, 2).await;
    assert!(alive(&mut server));
    close(&mut c, &other.session_id).await;
    assert_eq!(memory_in_use(&mut c).await, 0, "refused sessions hold nothing");
}

#[tokio::test]
async fn sessions_over_the_session_or_server_budget_are_refused_until_memory_is_freed() {
    let models = models_dir(&[]);
    let dir = models.path().to_str().unwrap().to_string();
    let (total, per_session) = (512 * MIB, 400 * MIB);
    let server = ServerProcess::start(&[
        "--models-dir",
        &dir,
        "--max-memory-bytes",
        &total.to_string(),
        "--max-session-memory-bytes",
        &per_session.to_string(),
    ]);
    let mut c = server.client().await;
    // What one model and one mjData cost, from the server's own accounting: linear in the envs.
    let one = create_model(&mut c, "big.xml", 1).await.unwrap();
    let bytes_1 = memory_in_use(&mut c).await;
    let two = create_model(&mut c, "big.xml", 2).await.unwrap();
    let bytes_2 = memory_in_use(&mut c).await - bytes_1;
    let data = bytes_2 - bytes_1;
    let model = bytes_1 - data;
    assert!(data > MIB && model > 0 && model < data, "model {model} B, mjData {data} B");
    close(&mut c, &one.session_id).await;
    close(&mut c, &two.session_id).await;
    assert_eq!(memory_in_use(&mut c).await, 0);
    let cost = |n: u64| model + n * data;

    // Over the per-session budget.
    let fits = (per_session - model) / data;
    let e = create_model(&mut c, "big.xml", fits as u32 + 1).await.expect_err("over the session budget");
    assert_eq!(e.code(), Code::ResourceExhausted, "{}", e.message());
    assert!(
        e.message().contains(&format!("({} bytes)", cost(fits + 1)))
            && e.message().contains(&format!("({per_session} bytes)"))
            && e.message().contains("--max-session-memory-bytes")
            && e.message().contains(&format!("; {fits} env(s) of it would fit")),
        "names the bytes asked and allowed, and the envs that fit: {}",
        e.message()
    );
    let big = create_model(&mut c, "big.xml", fits as u32).await.expect("just within the session budget");
    assert_eq!(memory_in_use(&mut c).await, cost(fits));

    // Over the server's budget together with the first session.
    let second = (total - cost(fits) - model) / data + 1;
    let e = create_model(&mut c, "big.xml", second as u32).await.expect_err("over the server budget");
    assert_eq!(e.code(), Code::ResourceExhausted, "{}", e.message());
    assert!(
        e.message().contains(&format!("({} bytes)", cost(second)))
            && e.message().contains(&format!("({} bytes) of this server's memory budget", cost(fits)))
            && e.message().contains(&format!("({total} bytes)")),
        "names the bytes asked, held and allowed: {}",
        e.message()
    );
    reset(&mut c, &big.session_id, Some(0)).await.unwrap();
    steps(&mut c, &big.session_id, fits as u32).await;
    close(&mut c, &big.session_id).await;
    let s = create_model(&mut c, "big.xml", second as u32).await.expect("fits once the first session closed");
    assert_eq!(memory_in_use(&mut c).await, cost(second));
    close(&mut c, &s.session_id).await;
    assert_eq!(memory_in_use(&mut c).await, 0);
}

#[tokio::test]
async fn a_vanished_clients_memory_comes_back_when_its_session_is_reclaimed() {
    let models = models_dir(&[]);
    let dir = models.path().to_str().unwrap().to_string();
    let budget = (256 * MIB).to_string();
    let server = ServerProcess::start(&[
        "--models-dir",
        &dir,
        "--max-memory-bytes",
        &budget,
        "--max-session-memory-bytes",
        &budget,
        "--idle-timeout-s",
        "1",
    ]);
    let mut c = server.client().await;
    let n = 12; // about 160 MB of cart-pole mjData: two such sessions exceed the budget
                // (sessions_over_the_session_or_server_budget_are_refused_until_memory_is_freed checks the
                // refusal itself, on a server without an idle timeout: with 1 s here, a loaded machine can
                // reclaim the first session before a second request arrives.)
    let vanished = create_model(&mut c, "big.xml", n).await.unwrap();
    // The client goes away without closing; once the idle timeout reclaims its session, its
    // memory is free. The bound is for a hung reaper, not a window the machine must hit.
    drop(vanished);
    let t0 = Instant::now();
    while memory_in_use(&mut c).await > 0 {
        assert!(t0.elapsed() < Duration::from_secs(120), "the idle session was not reclaimed");
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
    create_model(&mut c, "big.xml", n).await.expect("fits once the vanished client's session is reclaimed");
}

#[tokio::test]
async fn the_default_budget_keeps_within_the_processs_address_space_limit() {
    // 4 GiB of address space: four envs of a model with 1.6 GB of user data each would have been
    // admitted by a budget of ¾ of the machine's memory, and MuJoCo would have aborted the server.
    const LIMIT: u64 = 4 << 30;
    let nuserdata = r#"<mujoco><size nuserdata="200000000"/><worldbody><body><joint name="j"/>
        <geom size="0.1"/></body></worldbody><actuator><motor joint="j"/></actuator></mujoco>"#;
    let models = models_dir(&[("nuserdata.xml", nuserdata.to_string())]);
    let dir = models.path().to_str().unwrap().to_string();
    let limit = format!("--as={LIMIT}");
    let server = ServerProcess::start_under(&["prlimit", &limit, "--"], &["--models-dir", &dir], &[]);
    let mut c = server.client().await;
    let info = c.get_server_info(pb::GetServerInfoRequest {}).await.unwrap().into_inner();
    let budget = info.limits.unwrap().max_memory_bytes;
    assert!(budget > 0 && budget < LIMIT / 4 * 3, "the budget {budget} ignores RLIMIT_AS {LIMIT}");
    let e = create_model(&mut c, "nuserdata.xml", 4).await.expect_err("past what the process can get");
    assert_eq!(e.code(), Code::ResourceExhausted, "{}", e.message());
    // The server is alive and serves another client.
    let s = create_model(&mut c, "cartpole.xml", 2).await.expect("a small session fits");
    reset(&mut c, &s.session_id, Some(0)).await.unwrap();
    steps(&mut c, &s.session_id, 2).await;
    // prlimit execs the server, so its pid is the server's. The refused session left nothing
    // resident: the process holds a small part of its limit.
    let rss = rss_bytes(server.child.id());
    println!(
        "under RLIMIT_AS {} GiB: budget {} MiB, RSS {} MB after the refusal and a 2-env session",
        LIMIT >> 30,
        budget >> 20,
        rss / 1_000_000
    );
    assert!(rss < LIMIT / 8, "RSS {rss} under a {LIMIT}-byte address space");
}

#[tokio::test]
async fn a_slow_compile_does_not_hold_up_another_clients_session() {
    let models = models_dir(&[("slow.xml", slow_model(30_000))]);
    let dir = models.path().to_str().unwrap().to_string();
    let server = ServerProcess::start(&["--models-dir", &dir]);
    let (mut slow_client, mut c) = (server.client().await, server.client().await);
    let t0 = Instant::now();
    let slow = tokio::spawn(async move {
        let r = create_model(&mut slow_client, "slow.xml", 1).await;
        (r, t0.elapsed())
    });
    tokio::time::sleep(Duration::from_millis(700)).await;
    let t1 = Instant::now();
    let small = create_model(&mut c, "cartpole.xml", 1).await.expect("the small model compiles");
    let small_time = t1.elapsed();
    let finished_first = !slow.is_finished();
    reset(&mut c, &small.session_id, Some(0)).await.unwrap();
    let (r, slow_time) = slow.await.unwrap();
    r.expect("the slow model compiles within the limits");
    println!("small CreateSession {small_time:?} while the slow one took {slow_time:?}");
    assert!(slow_time > Duration::from_secs(1), "the slow model is slow enough to tell: {slow_time:?}");
    assert!(finished_first, "the small session was created while the slow compile still ran");
    assert!(small_time * 3 < slow_time, "small {small_time:?} vs slow {slow_time:?}");
}

fn rss_bytes(pid: u32) -> u64 {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap();
    let line = status.lines().find(|l| l.starts_with("VmRSS:")).unwrap();
    line.split_whitespace().nth(1).unwrap().parse::<u64>().unwrap() * 1024
}

/// One create/reset/step/close cycle of `n` cart-poles.
async fn cycle(c: &mut Client, n: u32, steps_per_cycle: usize) {
    let s = create_model(c, "cartpole.xml", n).await.unwrap();
    reset(c, &s.session_id, Some(0)).await.unwrap();
    for _ in 0..steps_per_cycle {
        step(c, &s.session_id, n, 1, &vec![0.5; n as usize]).await.unwrap();
    }
    close(c, &s.session_id).await;
}

fn big_budget_server(models: &tempfile::TempDir) -> ServerProcess {
    let budget = (16u64 << 30).to_string();
    ServerProcess::start(&[
        "--models-dir",
        models.path().to_str().unwrap(),
        "--max-memory-bytes",
        &budget,
        "--max-session-memory-bytes",
        &budget,
    ])
}

#[tokio::test]
async fn memory_of_closed_sessions_is_returned_to_the_system() {
    let models = models_dir(&[]);
    let server = big_budget_server(&models);
    let pid = server.child.id();
    let mut c = server.client().await;
    let mut after = Vec::new();
    for _ in 0..4 {
        cycle(&mut c, 256, 3).await;
        after.push(rss_bytes(pid));
    }
    let mb: Vec<u64> = after.iter().map(|b| b / 1_000_000).collect();
    println!("RSS after each close of a 256-env session: {mb:?} MB");
    let band = after[0] + after[0] * 3 / 10 + 64 * MIB;
    assert!(after.iter().all(|&r| r <= band), "RSS grew past 1.3 × the first + 64 MiB: {mb:?} MB");
}

/// The long soak (ignored by default): `FERROGYM_SOAK_S` seconds (default 600) of four clients
/// creating, stepping and closing sessions of 1–256 envs; prints RSS at start, end and max.
#[tokio::test]
#[ignore]
async fn soak_rss_stays_in_a_band() {
    let seconds: u64 = std::env::var("FERROGYM_SOAK_S").ok().and_then(|s| s.parse().ok()).unwrap_or(600);
    let models = models_dir(&[]);
    let server = big_budget_server(&models);
    let pid = server.child.id();
    let start = rss_bytes(pid);
    let t0 = Instant::now();
    let mut clients = Vec::new();
    for k in 0..4u32 {
        let mut c = server.client().await;
        clients.push(tokio::spawn(async move {
            let mut cycles = 0u32;
            while t0.elapsed() < Duration::from_secs(seconds) {
                let n = 1 + (cycles * 97 + k * 61) % 256;
                cycle(&mut c, n, 20).await;
                cycles += 1;
            }
            cycles
        }));
    }
    let (mut max, mut first_minute) = (start, 0);
    while !clients.iter().all(|c| c.is_finished()) {
        tokio::time::sleep(Duration::from_secs(1)).await;
        let rss = rss_bytes(pid);
        max = max.max(rss);
        if t0.elapsed() < Duration::from_secs(60) {
            first_minute = first_minute.max(rss);
        }
    }
    let mut cycles = 0;
    for c in clients {
        cycles += c.await.unwrap();
    }
    let end = rss_bytes(pid);
    println!(
        "soak {seconds} s, {cycles} cycles: RSS start {} MB, end {} MB, max {} MB (max in the first minute {} MB)",
        start / 1_000_000,
        end / 1_000_000,
        max / 1_000_000,
        first_minute / 1_000_000
    );
    assert!(end <= start + start * 3 / 10 + 64 * MIB, "RSS after the soak {end} vs at start {start}");
}
