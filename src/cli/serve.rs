//! `ferrogym serve`: the gRPC server.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

use clap::Args;
use ferrogym::mujoco::sandbox::Compiler;
use ferrogym::server::{
    self, default_max_memory_bytes, Limits, ServerConfig, DEFAULT_COMPILE_TIMEOUT_S, DEFAULT_SHUTDOWN_GRACE_S,
};

use super::common::read_token;

/// Arguments of `ferrogym serve`.
#[derive(Args, Debug)]
pub struct ServeArgs {
    /// Address to listen on (port 0 picks a free one; the chosen address is printed).
    #[arg(long, default_value = "127.0.0.1:50051")]
    pub addr: SocketAddr,
    /// Directory clients may name MJCF files in (for the `mjcf` env); nothing outside it.
    #[arg(long, default_value = "models")]
    pub models_dir: PathBuf,
    /// File holding the token every FerroGym and reflection call must present as
    /// `authorization: Bearer TOKEN` (required off loopback unless --insecure); surrounding
    /// whitespace is ignored. Without it the token is $FERROGYM_TOKEN, if set. There is no
    /// --token flag: a command line is visible to every user in the process list. Health
    /// (grpc.health.v1) answers without the token.
    #[arg(long, value_name = "FILE")]
    pub token_file: Option<PathBuf>,
    /// Also serve the live viewer, a web page listing the sessions and streaming frames of a
    /// chosen env, on this address (e.g. 127.0.0.1:8080; loopback unless the server has a token:
    /// then open http://ADDR/?token=TOKEN).
    #[arg(long, value_name = "ADDR")]
    pub viewer: Option<SocketAddr>,
    /// Most frames per second of one viewer stream.
    #[arg(long, default_value_t = 10.0, value_name = "FPS")]
    pub viewer_fps: f64,
    /// Serve a non-loopback address without a token (anyone who reaches it can use it).
    #[arg(long)]
    pub insecure: bool,
    /// TLS certificate (PEM); needs --tls-key.
    #[arg(long, requires = "tls_key")]
    pub tls_cert: Option<PathBuf>,
    /// TLS private key (PEM); needs --tls-cert.
    #[arg(long, requires = "tls_cert")]
    pub tls_key: Option<PathBuf>,
    /// Most open sessions.
    #[arg(long, default_value_t = Limits::default().max_sessions)]
    pub max_sessions: usize,
    /// Most envs in one session.
    #[arg(long, default_value_t = Limits::default().max_envs_per_session)]
    pub max_envs_per_session: usize,
    /// Most envs over all sessions.
    #[arg(long, default_value_t = Limits::default().max_total_envs)]
    pub max_total_envs: usize,
    /// Largest message in bytes.
    #[arg(long, default_value_t = Limits::default().max_message_bytes)]
    pub max_message_bytes: usize,
    /// Seconds after which an untouched session is closed (its client vanished).
    #[arg(long, default_value_t = Limits::default().idle_timeout.as_secs_f64())]
    pub idle_timeout_s: f64,
    /// Seconds after its client's connection closed (the script exited or was killed without
    /// closing it) that a session is closed, unless a request on another connection used it
    /// meanwhile (a client that reconnected). 0: only the idle timeout closes sessions.
    #[arg(long, default_value_t = Limits::default().orphan_grace.as_secs_f64())]
    pub orphan_grace_s: f64,
    /// Async runtime threads that handle requests (simulation runs on separate threads).
    #[arg(long, default_value_t = 1)]
    pub runtime_threads: usize,
    /// Most simulation threads per session (default: the machine's cores).
    #[arg(long, default_value_t = Limits::default().max_threads_per_session)]
    pub max_threads_per_session: usize,
    /// Memory budget over all sessions, in bytes: the MuJoCo models and mjData arenas (what
    /// MuJoCo reserves for them, as `ferrogym check` reports per mjData) of every live session
    /// together. A CreateSession that would exceed it is refused with RESOURCE_EXHAUSTED naming
    /// the bytes asked and held; a session's bytes come back when it closes or is reclaimed.
    /// Default: three quarters of the memory this process may use — the machine's, its
    /// container's limit, or what its own RLIMIT_AS/RLIMIT_DATA still leave, whichever is least.
    #[arg(long, default_value_t = default_max_memory_bytes(), value_name = "BYTES")]
    pub max_memory_bytes: u64,
    /// Memory budget of one session, in bytes (models and mjData arenas, checked before they are
    /// allocated); also the most memory the compile of a client's model may use. Default: half
    /// of --max-memory-bytes, so that no one client can hold the whole server.
    #[arg(long, value_name = "BYTES")]
    pub max_session_memory_bytes: Option<u64>,
    /// Seconds (CPU and wall clock) the compile of a client's model may take; it runs in a child
    /// process, which is killed after this. Past it the CreateSession is RESOURCE_EXHAUSTED.
    #[arg(long, default_value_t = DEFAULT_COMPILE_TIMEOUT_S, value_name = "SECONDS")]
    pub compile_timeout_s: f64,
    /// Seconds that StepStreams still open at SIGINT/SIGTERM may go on; then they end with
    /// UNAVAILABLE and the server exits 0 (calls in flight finish either way).
    #[arg(long, default_value_t = DEFAULT_SHUTDOWN_GRACE_S, value_name = "SECONDS")]
    pub shutdown_grace_s: f64,
    /// Also shut down, as at SIGTERM, when standard input reaches its end. A parent that starts
    /// the server with a pipe on its stdin then takes the server down with it however it exits,
    /// a crash or SIGKILL included (Python's `LocalServer` does). Off by default.
    #[arg(long)]
    pub exit_when_stdin_closes: bool,
}

/// Runs the server until SIGINT/SIGTERM.
pub fn run(args: ServeArgs) -> anyhow::Result<()> {
    anyhow::ensure!(args.idle_timeout_s.is_finite() && args.idle_timeout_s > 0.0, "--idle-timeout-s must be positive");
    anyhow::ensure!(
        args.orphan_grace_s.is_finite() && args.orphan_grace_s >= 0.0,
        "--orphan-grace-s must be 0 (off) or positive"
    );
    anyhow::ensure!(
        args.shutdown_grace_s.is_finite() && args.shutdown_grace_s >= 0.0,
        "--shutdown-grace-s must be a number of seconds >= 0, got {}",
        args.shutdown_grace_s
    );
    anyhow::ensure!(
        args.compile_timeout_s.is_finite() && args.compile_timeout_s > 0.0,
        "--compile-timeout-s must be a positive number of seconds, got {}",
        args.compile_timeout_s
    );
    let max_session_memory_bytes = args.max_session_memory_bytes.unwrap_or(args.max_memory_bytes / 2);
    anyhow::ensure!(
        max_session_memory_bytes <= args.max_memory_bytes,
        "--max-session-memory-bytes {max_session_memory_bytes} exceeds --max-memory-bytes {}",
        args.max_memory_bytes
    );
    // Freed mjData arenas go back to the system when sessions close (see the function's docs).
    if !ferrogym::mujoco::allocator::return_freed_memory() {
        tracing::warn!("could not tune the allocator: memory of closed sessions may not be returned");
    }
    anyhow::ensure!(args.models_dir.is_dir(), "--models-dir {} is not a directory", args.models_dir.display());
    let config = ServerConfig {
        addr: args.addr,
        models_dir: args.models_dir,
        token: read_token(args.token_file.as_deref())?,
        insecure: args.insecure,
        tls: args.tls_cert.zip(args.tls_key),
        limits: Limits {
            max_sessions: args.max_sessions,
            max_envs_per_session: args.max_envs_per_session,
            max_total_envs: args.max_total_envs,
            max_message_bytes: args.max_message_bytes,
            idle_timeout: Duration::from_secs_f64(args.idle_timeout_s),
            orphan_grace: Duration::from_secs_f64(args.orphan_grace_s),
            max_threads_per_session: args.max_threads_per_session.max(1),
            max_memory_bytes: args.max_memory_bytes,
            max_session_memory_bytes,
            compile_timeout: Duration::from_secs_f64(args.compile_timeout_s),
        },
        // Client-named models are compiled by this binary's hidden `compile-model` command.
        compiler: Some(std::sync::Arc::new(Compiler::this_program()?)),
        shutdown_grace: Duration::from_secs_f64(args.shutdown_grace_s),
        viewer: args.viewer.map(|addr| server::viewer::ViewerConfig { addr, max_fps: args.viewer_fps }),
    };
    // One async thread is plenty for request handling (simulation runs on blocking threads); more
    // only compete with the simulation threads for cores.
    let runtime =
        tokio::runtime::Builder::new_multi_thread().worker_threads(args.runtime_threads.max(1)).enable_all().build()?;
    let stdin_closed = stdin_closed(args.exit_when_stdin_closes)?;
    let shutdown = async move {
        tokio::select! {
            () = server::shutdown_signal() => {},
            () = stdin_closed => tracing::info!("standard input closed: shutting down"),
        }
    };
    let result = runtime.block_on(server::serve(config, shutdown));
    // Simulation work still running on blocking threads (a step a vanished client started) must
    // not hold the exit up.
    runtime.shutdown_timeout(Duration::from_secs(2));
    Ok(result?)
}

/// A future that completes when standard input reaches its end (or fails), read on a thread of
/// its own; one that never completes when `watch` is false.
fn stdin_closed(watch: bool) -> anyhow::Result<std::pin::Pin<Box<dyn std::future::Future<Output = ()> + Send>>> {
    if !watch {
        return Ok(Box::pin(std::future::pending()));
    }
    let (tx, rx) = tokio::sync::oneshot::channel::<()>();
    std::thread::Builder::new().name("ferrogym-stdin".into()).spawn(move || {
        use std::io::Read;
        let mut buf = [0u8; 256];
        let mut stdin = std::io::stdin().lock();
        loop {
            match stdin.read(&mut buf) {
                Ok(0) => break,
                Ok(_) => {}
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(_) => break,
            }
        }
        let _ = tx.send(());
    })?;
    Ok(Box::pin(async move {
        let _ = rx.await;
    }))
}
