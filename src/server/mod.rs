//! The gRPC server: thin handlers over sessions of the batch engine.
//!
//! * `service.rs` — the handlers (validate → core off the runtime → one error mapping).
//! * `session.rs` — sessions, caps, idle reclamation.
//! * `convert.rs` — tensors (shape + packed little-endian bytes, one encoder), specs, the env
//!   listing, results.
//! * `error.rs` — `Error` → `Status`, the only place codes are chosen.
//!
//! The standard `grpc.health.v1` health service and server reflection are served beside it.
//! Loopback by default; a non-loopback address needs a token (checked on every FerroGym and
//! reflection call, as `authorization: Bearer TOKEN`) unless `insecure` is set; health is served
//! without it (probes such as Kubernetes' cannot send metadata, and it tells nothing but
//! SERVING). TLS is optional.
//!
//! Shutdown: when the shutdown future resolves the server stops accepting connections and calls;
//! calls in flight finish; open StepStreams get `shutdown_grace` to finish, then end with
//! UNAVAILABLE; every session is freed.

pub mod connection;
mod convert;
pub mod error;
mod service;
pub mod session;
pub mod viewer;

use std::future::Future;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use tonic::service::interceptor::InterceptedService;
use tonic::transport::{Identity, Server, ServerTlsConfig};

pub use convert::{decode_actions, tensor, TensorElement};
pub use service::{Service, PROTOCOL_VERSION};
pub use session::{default_max_memory_bytes, Limits, Sessions, DEFAULT_COMPILE_TIMEOUT_S};

use crate::mujoco::sandbox::Compiler;
use crate::proto::v1 as pb;
use crate::{Error, Result};

/// How to serve.
#[derive(Clone, Debug)]
pub struct ServerConfig {
    /// Address to bind. Default 127.0.0.1:50051 (port 0 picks a free port).
    pub addr: SocketAddr,
    /// Directory clients may name models in. Default `models`.
    pub models_dir: PathBuf,
    /// Token every call must carry (`authorization: Bearer TOKEN`). Default none.
    pub token: Option<String>,
    /// Allow a non-loopback address without a token. Default false.
    pub insecure: bool,
    /// TLS certificate and key (PEM files). Default none (plaintext).
    pub tls: Option<(PathBuf, PathBuf)>,
    /// Caps.
    pub limits: Limits,
    /// Compiles the models clients name in child processes, under the memory and time limits
    /// (`ferrogym serve` uses its own binary: [`Compiler::this_program`]). Default none: they
    /// are compiled in this process, where a model asking for too much memory ends the process.
    pub compiler: Option<Arc<Compiler>>,
    /// After the shutdown signal, how long open streams may go on before they are ended with
    /// UNAVAILABLE. Default 5 s.
    pub shutdown_grace: Duration,
    /// The live viewer's web page (see [`viewer`]); default none. The address follows the same
    /// rule as `addr`: loopback, unless the server has a token or runs insecure.
    pub viewer: Option<viewer::ViewerConfig>,
}

/// Default of [`ServerConfig::shutdown_grace`] (and of `serve --shutdown-grace-s`), in seconds.
pub const DEFAULT_SHUTDOWN_GRACE_S: f64 = 5.0;

/// After the grace period and the end of the open streams, the longest the transport gets to
/// send their last frames (each stream's UNAVAILABLE) before the server stops waiting for its
/// connections. It ends as soon as they are sent; the bound is for a connection that never
/// drains. (It was 1 s: on a loaded machine the last frames of a stream could miss it, and the
/// client saw the stream end without its status.)
const FLUSH_AFTER_GRACE: Duration = Duration::from_secs(10);

/// After the grace period, the longest the server waits for its open streams to take their
/// UNAVAILABLE (a client that stopped reading holds its stream's last frames back).
const STREAMS_END_BOUND: Duration = Duration::from_secs(10);

impl Default for ServerConfig {
    fn default() -> Self {
        ServerConfig {
            addr: "127.0.0.1:50051".parse().expect("valid address"),
            models_dir: PathBuf::from("models"),
            token: None,
            insecure: false,
            tls: None,
            limits: Limits::default(),
            compiler: None,
            shutdown_grace: Duration::from_secs_f64(DEFAULT_SHUTDOWN_GRACE_S),
            viewer: None,
        }
    }
}

/// Whether `given` is the server's `token`, compared without an early exit on the first differing
/// byte (the gRPC interceptor and the viewer both check with it).
pub(crate) fn token_matches(token: &str, given: Option<&str>) -> bool {
    given.is_some_and(|g| {
        g.len() == token.len() && g.bytes().zip(token.bytes()).fold(0u8, |acc, (a, b)| acc | (a ^ b)) == 0
    })
}

fn check_token(
    expected: Option<Arc<str>>,
) -> impl FnMut(tonic::Request<()>) -> Result<tonic::Request<()>, tonic::Status> + Clone {
    move |req: tonic::Request<()>| {
        let Some(token) = &expected else { return Ok(req) };
        let given =
            req.metadata().get("authorization").and_then(|v| v.to_str().ok()).and_then(|v| v.strip_prefix("Bearer "));
        if token_matches(token, given) {
            Ok(req)
        } else {
            Err(tonic::Status::unauthenticated(
                "this server needs a token: send metadata 'authorization: Bearer <token>'",
            ))
        }
    }
}

/// The MuJoCo library in use, for logs: "official (/path)" or why it cannot be told.
fn describe_library() -> String {
    crate::mujoco::library::loaded().map_or_else(|e| format!("unknown ({e})"), ToString::to_string)
}

/// Binds, prints `ferrogym listening on ADDR` on stdout, serves until `shutdown` resolves, then
/// lets in-flight calls finish, ends streams still open after `shutdown_grace` with UNAVAILABLE,
/// and frees every session.
///
/// # Errors
/// A non-loopback address without token or `insecure`; bind or TLS failures.
pub async fn serve(config: ServerConfig, shutdown: impl Future<Output = ()> + Send + 'static) -> Result<()> {
    crate::mujoco::init()?;
    let viewer_addr = config.viewer.as_ref().map(|v| v.addr);
    for addr in std::iter::once(config.addr).chain(viewer_addr) {
        if !addr.ip().is_loopback() && config.token.is_none() && !config.insecure {
            return Err(Error::InvalidArgument(format!(
                "refusing to serve on non-loopback address {addr} without a token (--token-file FILE or \
                 $FERROGYM_TOKEN), or pass --insecure to accept anyone who can reach it"
            )));
        }
    }
    let listener = tokio::net::TcpListener::bind(config.addr)
        .await
        .map_err(|source| Error::Io { context: format!("binding {}", config.addr), source })?;
    let local = listener.local_addr().map_err(|source| Error::Io { context: "local address".into(), source })?;

    if let Some(compiler) = &config.compiler {
        compiler.prewarm();
    }
    let sessions = Arc::new(Sessions::new(config.models_dir.clone(), config.limits.clone(), config.compiler.clone()));
    let mut extra = Vec::new();
    if config.tls.is_some() {
        extra.push("tls");
    }
    if config.token.is_some() {
        extra.push("token-auth");
    }
    let max = config.limits.max_message_bytes;
    // Turned true at the shutdown deadline: open StepStreams end with UNAVAILABLE.
    let (end_streams, streams_end) = tokio::sync::watch::channel(false);
    let open_streams = Arc::new(std::sync::atomic::AtomicUsize::new(0));
    let service = pb::ferro_gym_server::FerroGymServer::new(Service::new(
        Arc::clone(&sessions),
        &extra,
        streams_end,
        Arc::clone(&open_streams),
    ))
    .max_decoding_message_size(max)
    .max_encoding_message_size(max);

    let (health_reporter, health_service) = tonic_health::server::health_reporter();
    health_reporter.set_serving::<pb::ferro_gym_server::FerroGymServer<Service>>().await;
    let reflection = tonic_reflection::server::Builder::configure()
        .register_encoded_file_descriptor_set(pb::FILE_DESCRIPTOR_SET)
        .register_encoded_file_descriptor_set(tonic_health::pb::FILE_DESCRIPTOR_SET)
        .build_v1()
        .map_err(|e| Error::Internal(format!("reflection service: {e}")))?;

    let mut builder = Server::builder();
    if let Some((cert, key)) = &config.tls {
        let read = |p: &PathBuf| {
            std::fs::read(p).map_err(|source| Error::Io { context: format!("reading {}", p.display()), source })
        };
        let identity = Identity::from_pem(read(cert)?, read(key)?);
        builder = builder
            .tls_config(ServerTlsConfig::new().identity(identity))
            .map_err(|e| Error::InvalidArgument(format!("TLS configuration: {e}")))?;
    }
    let token: Option<Arc<str>> = config.token.as_deref().map(Arc::from);

    let viewer = match &config.viewer {
        Some(v) => {
            let l = tokio::net::TcpListener::bind(v.addr)
                .await
                .map_err(|source| Error::Io { context: format!("binding the viewer's {}", v.addr), source })?;
            let at = l.local_addr().map_err(|source| Error::Io { context: "viewer address".into(), source })?;
            tracing::info!(%at, "viewer serving");
            Some((at, tokio::spawn(viewer::run(l, Arc::clone(&sessions), token.clone(), v.max_fps))))
        }
        None => None,
    };

    // Idle reclamation.
    let reaper_sessions = Arc::clone(&sessions);
    let l = &config.limits;
    let soonest = if l.orphan_grace.is_zero() { l.idle_timeout } else { l.idle_timeout.min(l.orphan_grace) };
    let period = (soonest / 4).clamp(Duration::from_millis(100), Duration::from_secs(5));
    let reaper = tokio::spawn(async move {
        let mut tick = tokio::time::interval(period);
        loop {
            tick.tick().await;
            let expired = reaper_sessions.reap_idle();
            if !expired.is_empty() {
                for (s, why) in &expired {
                    tracing::info!(session = %s.id, "session reclaimed {why}");
                }
                let _ = tokio::task::spawn_blocking(move || {
                    drop(expired);
                    crate::mujoco::allocator::trim();
                })
                .await;
            }
        }
    });

    {
        // Whoever started the server may have closed stdout after reading this line: not an error.
        use std::io::Write;
        let mut out = std::io::stdout().lock();
        let _ = writeln!(out, "ferrogym listening on {local}").and_then(|()| out.flush());
        if let Some((at, _)) = &viewer {
            let _ = writeln!(out, "ferrogym viewer on http://{at}/").and_then(|()| out.flush());
        }
    }
    tracing::info!(%local, "serving");
    eprintln!("ferrogym: MuJoCo {} on the {} library", crate::mujoco::version_string(), describe_library());

    // The signal, seen by the transport (stop accepting, drain) and by the deadline below.
    let (signalled_tx, signalled) = tokio::sync::watch::channel(false);
    tokio::spawn(async move {
        shutdown.await;
        let _ = signalled_tx.send(true);
    });
    let wait_signal = |mut rx: tokio::sync::watch::Receiver<bool>| async move {
        let _ = rx.wait_for(|&s| s).await;
    };
    // Health answers without the token; the FerroGym service and reflection need it.
    let serving = builder
        .add_service(health_service)
        .add_service(InterceptedService::new(reflection, check_token(token.clone())))
        .add_service(InterceptedService::new(service, check_token(token)))
        .serve_with_incoming_shutdown(
            // TCP_NODELAY: without it Nagle's algorithm and delayed ACKs add ~40 ms to every
            // multi-segment request (measured: a 16-env Step took 43 ms instead of 1).
            connection::tracked(tonic::transport::server::TcpIncoming::from(listener).with_nodelay(Some(true))),
            wait_signal(signalled.clone()),
        );
    tokio::pin!(serving);
    let grace = config.shutdown_grace;
    let result = tokio::select! {
        r = &mut serving => r,
        () = async { wait_signal(signalled).await; tokio::time::sleep(grace).await } => {
            tracing::info!("shutdown grace period over: ending open streams");
            let _ = end_streams.send(true);
            // Every open stream hands its UNAVAILABLE to the transport (its responses are
            // dropped after their last frame), however long a busy machine takes; the bound is
            // for a client that never reads. Only then the last frames get their flush.
            let handed_over = async {
                while open_streams.load(std::sync::atomic::Ordering::SeqCst) > 0 {
                    tokio::time::sleep(Duration::from_millis(10)).await;
                }
            };
            if tokio::time::timeout(STREAMS_END_BOUND, handed_over).await.is_err() {
                tracing::warn!("open streams did not take their end within {STREAMS_END_BOUND:?}");
            }
            match tokio::time::timeout(FLUSH_AFTER_GRACE, &mut serving).await {
                Ok(r) => r,
                Err(_) => {
                    tracing::warn!("connections still open after the grace period; closing them");
                    Ok(())
                }
            }
        }
    };
    reaper.abort();
    if let Some((_, v)) = viewer {
        v.abort();
    }
    let freed = sessions.drain();
    let n = freed.len();
    let _ = tokio::task::spawn_blocking(move || drop(freed)).await;
    tracing::info!("shut down; {n} sessions freed");
    eprintln!("ferrogym: shut down, {n} sessions freed");
    result.map_err(|e| Error::Internal(format!("server error: {e}")))
}

/// Resolves on SIGINT or SIGTERM.
pub async fn shutdown_signal() {
    let ctrl_c = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    let term = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(_) => std::future::pending::<()>().await,
        }
    };
    tokio::select! {
        _ = ctrl_c => {},
        _ = term => {},
    }
}
