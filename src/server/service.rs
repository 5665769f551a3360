//! The gRPC handlers: validate, call the core off the async runtime, map errors once.

use std::future::Future;
use std::pin::Pin;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, OnceLock};
use std::task::{Context, Poll};

use tokio::sync::watch;
use tokio_stream::{Stream, StreamExt};
use tonic::{Request, Response, Status, Streaming};

use super::connection;
use super::convert::{autoreset_from, autoreset_to, decode_actions, env_list, env_spec, step_result};
use super::session::{Session, Sessions};
use crate::envs::registry::listing;
use crate::proto::v1 as pb;
use crate::proto::v1::ferro_gym_server::FerroGym;
use crate::{Error, Result};

/// Protocol version (the `v1` of the package).
pub const PROTOCOL_VERSION: u32 = 1;

/// The FerroGym service.
pub struct Service {
    sessions: Arc<Sessions>,
    capabilities: Vec<String>,
    envs: OnceLock<pb::ListEnvsResponse>,
    end_streams: watch::Receiver<bool>,
    open_streams: Arc<AtomicUsize>,
}

impl Service {
    /// A service over `sessions`; `extra` adds transport facts (tls, token) to the built-in
    /// capabilities. Open StepStreams end with UNAVAILABLE once `end_streams` turns true (the
    /// shutdown deadline); `open_streams` counts the StepStreams whose responses the transport
    /// has not finished with (the shutdown waits for it to reach 0 before its last flush).
    pub fn new(
        sessions: Arc<Sessions>,
        extra: &[&str],
        end_streams: watch::Receiver<bool>,
        open_streams: Arc<AtomicUsize>,
    ) -> Self {
        let mut capabilities: Vec<String> = [
            "sync-step",
            "async-step",
            "step-stream",
            "partial-reset",
            "autoreset:next-step",
            "autoreset:same-step",
            "autoreset:disabled",
            "snapshots",
            "render",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        capabilities.extend(extra.iter().map(|s| s.to_string()));
        Service { sessions, capabilities, envs: OnceLock::new(), end_streams, open_streams }
    }
}

/// Resolves once `end` turns true; never when its sender goes away without turning it.
async fn ended(mut end: watch::Receiver<bool>) {
    if end.wait_for(|&e| e).await.is_err() {
        std::future::pending::<()>().await;
    }
}

/// A StepStream's responses until the shutdown deadline, which ends the stream with UNAVAILABLE
/// (responses not yet taken by the transport are dropped: the session is freed at shutdown).
struct UntilShutdown<S> {
    inner: S,
    end: Pin<Box<dyn Future<Output = ()> + Send>>,
    done: bool,
    /// Counted open until the transport drops the responses (after their last frame).
    _open: OpenStream,
}

/// One count in the server's open StepStreams, for as long as it lives.
struct OpenStream(Arc<AtomicUsize>);

impl OpenStream {
    fn new(count: &Arc<AtomicUsize>) -> OpenStream {
        count.fetch_add(1, Ordering::SeqCst);
        OpenStream(Arc::clone(count))
    }
}

impl Drop for OpenStream {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::SeqCst);
    }
}

impl<S: Stream<Item = Result<pb::StepResponse, Status>> + Unpin> Stream for UntilShutdown<S> {
    type Item = S::Item;

    fn poll_next(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<Option<Self::Item>> {
        let this = &mut *self;
        if this.done {
            return Poll::Ready(None);
        }
        if this.end.as_mut().poll(cx).is_ready() {
            this.done = true;
            return Poll::Ready(Some(Err(Status::unavailable(
                "the server is shutting down: open streams end after its shutdown grace period",
            ))));
        }
        let next = Pin::new(&mut this.inner).poll_next(cx);
        if let Poll::Ready(None) = next {
            this.done = true;
        }
        next
    }
}

/// Runs blocking core work on tokio's blocking pool, never on the async runtime's threads.
async fn blocking<T: Send + 'static>(f: impl FnOnce() -> Result<T> + Send + 'static) -> Result<T, Status> {
    match tokio::task::spawn_blocking(f).await {
        Ok(r) => r.map_err(Status::from),
        Err(e) => Err(Status::internal(super::error::clip_message(&format!("simulation task failed: {e}")))),
    }
}

fn ids(v: &[u32]) -> Vec<usize> {
    v.iter().map(|&i| i as usize).collect()
}

/// `v` as usize ids in `buf` (cleared first; its capacity is the session's env count, so this
/// does not allocate).
fn ids_into<'b>(v: &[u32], buf: &'b mut Vec<usize>) -> &'b [usize] {
    buf.clear();
    buf.extend(v.iter().map(|&i| i as usize));
    buf
}

/// One Step request against a session (blocking). Its forms (see `StepRequest` in the proto):
/// * no `env_ids`, no `batch_size`: a sync step of every env;
/// * `env_ids`: send them (EnvPool's `send`), then receive the first `batch_size` to finish
///   (absent: `len(env_ids)`; 0: receive nothing, return at once);
/// * no `env_ids`, `batch_size` ≥ 1: receive only (EnvPool's `recv`), no actions.
///
/// So whatever was sent can always be received, and a refused request changes nothing.
fn step_session(session: &Arc<Session>, req: &pb::StepRequest) -> Result<pb::StepResponse> {
    let _busy = session.enter();
    let mut batch = session.batch.lock().unwrap_or_else(|e| e.into_inner());
    let mut actions = session.actions.lock().unwrap_or_else(|e| e.into_inner());
    let shape = &session.spec.action.shape;
    let tensor =
        || req.actions.as_ref().ok_or_else(|| Error::InvalidAction("the request has no actions tensor".into()));
    let out = match (req.env_ids.is_empty(), req.batch_size) {
        (true, None) => {
            decode_actions(tensor()?, session.num_envs, shape, &mut actions)?;
            batch.step(&actions)?
        }
        (true, Some(0)) => {
            return Err(Error::InvalidArgument(
                "a Step with batch_size 0 and no env_ids would neither send nor receive: give env_ids to \
                 send, batch_size >= 1 alone to receive, or neither for a sync step"
                    .into(),
            ))
        }
        (true, Some(k)) => {
            if let Some(t) = &req.actions {
                decode_actions(t, 0, shape, &mut actions).map_err(|e| {
                    Error::InvalidArgument(format!(
                        "a receive-only Step (batch_size without env_ids) sends no actions: leave the tensor \
                         out or give it no rows ({e})"
                    ))
                })?;
            }
            check_receivable(k as usize, batch.in_flight())?;
            batch.recv(k as usize)?
        }
        (false, batch_size) => {
            let mut buf = session.env_ids.lock().unwrap_or_else(|e| e.into_inner());
            let env_ids = ids_into(&req.env_ids, &mut buf);
            decode_actions(tensor()?, env_ids.len(), shape, &mut actions)?;
            let batch_size = batch_size.map_or(env_ids.len(), |k| k as usize);
            // Check the receive before sending, so a bad request starts nothing.
            check_receivable(batch_size, batch.in_flight() + env_ids.len())?;
            batch.send(env_ids, &actions)?;
            if batch_size == 0 {
                return Ok(pb::StepResponse { result: Some(pb::StepResult::default()) });
            }
            batch.recv(batch_size)?
        }
    };
    session.stats.lock().unwrap_or_else(|e| e.into_inner()).record(out);
    Ok(pb::StepResponse { result: Some(step_result(out, &session.spec)) })
}

/// One Render request against a session (blocking): checks the size against the message cap
/// before drawing anything, makes the session's renderer at its first frame.
fn render_session(session: &Arc<Session>, req: &pb::RenderRequest, max_bytes: usize) -> Result<pb::RenderResponse> {
    let _busy = session.enter();
    let env_ids: Vec<usize> = if req.env_ids.is_empty() { (0..session.num_envs).collect() } else { ids(&req.env_ids) };
    let (w, h) = (
        if req.width == 0 { crate::frames::DEFAULT_WIDTH } else { req.width as usize },
        if req.height == 0 { crate::frames::DEFAULT_HEIGHT } else { req.height as usize },
    );
    let per_frame = w.saturating_mul(h).saturating_mul(if req.depth { 3 + 4 } else { 3 });
    let bytes = per_frame.saturating_mul(env_ids.len());
    if bytes > max_bytes {
        return Err(Error::LimitExceeded(format!(
            "{} frames of {w}×{h}{} are {bytes} bytes, over this server's max_message_bytes {max_bytes}: ask for \
             fewer envs per call or smaller frames",
            env_ids.len(),
            if req.depth { " with depth" } else { "" }
        )));
    }
    let frame_req = crate::frames::FrameRequest {
        camera: (!req.camera.is_empty()).then(|| req.camera.clone()),
        width: w,
        height: h,
        depth: req.depth,
        markers: !req.no_markers,
        shadows: req.shadows,
        overlay: Vec::new(),
    };
    let in_flight = session.batch.lock().unwrap_or_else(|e| e.into_inner()).in_flight();
    if in_flight > 0 {
        return Err(Error::FailedPrecondition(format!(
            "{in_flight} envs have async steps in flight; recv() them before rendering"
        )));
    }
    let mut frames = crate::frames::Frames::default();
    session.render_into(&env_ids, &frame_req, &mut frames)?;
    let rows = frames.rows as u32;
    Ok(pb::RenderResponse {
        env_ids: env_ids.iter().map(|&i| i as u32).collect(),
        rgb: Some(pb::Tensor {
            shape: vec![rows, h as u32, w as u32, 3],
            dtype: pb::Dtype::Uint8 as i32,
            data: frames.rgb,
        }),
        depth: frames.depth.map(|d| pb::Tensor {
            shape: vec![rows, h as u32, w as u32],
            dtype: pb::Dtype::Float32 as i32,
            data: d.iter().flat_map(|v| v.to_le_bytes()).collect(),
        }),
        camera: frames.camera,
    })
}

/// A receive of `batch_size` must not wait for more envs than are (or will be) in flight: it
/// would wait forever.
fn check_receivable(batch_size: usize, in_flight: usize) -> Result<()> {
    if batch_size > in_flight {
        return Err(Error::InvalidArgument(format!(
            "batch_size {batch_size} exceeds the {in_flight} steps that would be in flight (a receive waits \
             for that many envs to finish)"
        )));
    }
    Ok(())
}

#[tonic::async_trait]
impl FerroGym for Service {
    async fn get_server_info(&self, _: Request<pb::GetServerInfoRequest>) -> Result<Response<pb::ServerInfo>, Status> {
        let l = self.sessions.limits();
        let (sessions, total_envs) = self.sessions.usage();
        Ok(Response::new(pb::ServerInfo {
            ferrogym_version: env!("CARGO_PKG_VERSION").to_string(),
            mujoco_version: crate::mujoco::version_string(),
            mujoco_library: crate::mujoco::library::loaded_name(),
            mujoco_library_sha256: crate::mujoco::library::loaded().map(|l| l.sha256.clone()).unwrap_or_default(),
            protocol_version: PROTOCOL_VERSION,
            capabilities: self.capabilities.clone(),
            limits: Some(pb::Limits {
                max_sessions: l.max_sessions as u32,
                max_envs_per_session: l.max_envs_per_session as u32,
                max_total_envs: l.max_total_envs as u32,
                max_message_bytes: l.max_message_bytes as u64,
                idle_timeout_s: l.idle_timeout.as_secs_f64(),
                max_threads_per_session: l.max_threads_per_session as u32,
                max_memory_bytes: l.max_memory_bytes,
                max_session_memory_bytes: l.max_session_memory_bytes,
                compile_timeout_s: l.compile_timeout.as_secs_f64(),
            }),
            sessions: sessions as u32,
            total_envs: total_envs as u32,
            memory_bytes: self.sessions.memory().used(),
        }))
    }

    async fn list_envs(&self, _: Request<pb::ListEnvsRequest>) -> Result<Response<pb::ListEnvsResponse>, Status> {
        if let Some(r) = self.envs.get() {
            return Ok(Response::new(r.clone()));
        }
        let sessions = Arc::clone(&self.sessions);
        let r = blocking(move || Ok(env_list(&listing(&sessions.env_context())))).await?;
        Ok(Response::new(self.envs.get_or_init(|| r).clone()))
    }

    async fn create_session(
        &self,
        request: Request<pb::CreateSessionRequest>,
    ) -> Result<Response<pb::CreateSessionResponse>, Status> {
        let connection = connection::of(&request);
        let req = request.into_inner();
        let config: serde_json::Value = if req.config_json.trim().is_empty() {
            serde_json::json!({})
        } else {
            crate::envs::config::parse_json(&req.config_json).map_err(|e| {
                Status::from(Error::InvalidConfig {
                    env: req.env_id.clone(),
                    message: format!("config_json is not valid JSON: {e}"),
                })
            })?
        };
        let autoreset = autoreset_from(req.autoreset)?;
        let sessions = Arc::clone(&self.sessions);
        let session = blocking(move || {
            sessions.create(&req.env_id, req.num_envs as usize, &config, autoreset, req.threads as usize, req.seed)
        })
        .await?;
        session.used_on(connection);
        let threads = session.batch.lock().unwrap_or_else(|e| e.into_inner()).threads();
        tracing::info!(session = %session.id, env = %session.spec.id, num_envs = session.num_envs, "session created");
        Ok(Response::new(pb::CreateSessionResponse {
            session_id: session.id.clone(),
            spec: Some(env_spec(&session.spec)),
            autoreset: autoreset_to(autoreset) as i32,
            num_envs: session.num_envs as u32,
            threads: threads as u32,
            cameras: session.cameras.clone(),
        }))
    }

    async fn reset(&self, request: Request<pb::ResetRequest>) -> Result<Response<pb::ResetResponse>, Status> {
        let connection = connection::of(&request);
        let req = request.into_inner();
        let session = self.sessions.get(&req.session_id)?;
        session.used_on(connection);
        if req.seed.is_some() && !req.seeds.is_empty() {
            return Err(Error::InvalidArgument(
                "a reset takes seed (env i gets seed + i) or seeds (one per env reset), not both".into(),
            )
            .into());
        }
        let result = blocking(move || {
            let _busy = session.enter();
            let mut batch = session.batch.lock().unwrap_or_else(|e| e.into_inner());
            let mut buf = session.env_ids.lock().unwrap_or_else(|e| e.into_inner());
            let env_ids = ids_into(&req.env_ids, &mut buf);
            let env_ids = if env_ids.is_empty() { None } else { Some(env_ids) };
            // CreateSession's seed belongs to the session's first reset, whatever that reset
            // names: a first reset with its own seed(s) replaces it, and it never seeds a later one.
            let initial = session.initial_seed.lock().unwrap_or_else(|e| e.into_inner()).take();
            let out = if req.seeds.is_empty() {
                batch.reset(env_ids, req.seed.or(initial))?
            } else {
                batch.reset_with_seeds(env_ids, &req.seeds)?
            };
            Ok(step_result(out, &session.spec))
        })
        .await?;
        Ok(Response::new(pb::ResetResponse { result: Some(result) }))
    }

    async fn step(&self, request: Request<pb::StepRequest>) -> Result<Response<pb::StepResponse>, Status> {
        let connection = connection::of(&request);
        let req = request.into_inner();
        let session = self.sessions.get(&req.session_id)?;
        session.used_on(connection);
        let resp = blocking(move || step_session(&session, &req)).await?;
        Ok(Response::new(resp))
    }

    type StepStreamStream = Pin<Box<dyn Stream<Item = Result<pb::StepResponse, Status>> + Send + 'static>>;

    async fn step_stream(
        &self,
        request: Request<Streaming<pb::StepRequest>>,
    ) -> Result<Response<Self::StepStreamStream>, Status> {
        let connection = connection::of(&request);
        let mut inbound = request.into_inner();
        let sessions = Arc::clone(&self.sessions);
        let (tx, rx) = tokio::sync::mpsc::channel(16);
        let end = self.end_streams.clone();
        tokio::spawn(async move {
            let end = ended(end);
            tokio::pin!(end);
            loop {
                let msg = tokio::select! {
                    biased;
                    () = &mut end => break, // the response side reports UNAVAILABLE
                    msg = inbound.next() => msg,
                };
                let Some(msg) = msg else { break };
                let result = match msg {
                    Ok(req) => match sessions.get(&req.session_id) {
                        Ok(session) => {
                            session.used_on(connection.clone());
                            blocking(move || step_session(&session, &req)).await
                        }
                        Err(e) => Err(Status::from(e)),
                    },
                    Err(status) => Err(status),
                };
                let failed = result.is_err();
                if tx.send(result).await.is_err() || failed {
                    break; // the client went away, or the stream ends with the error
                }
            }
        });
        let responses = UntilShutdown {
            inner: tokio_stream::wrappers::ReceiverStream::new(rx),
            end: Box::pin(ended(self.end_streams.clone())),
            done: false,
            _open: OpenStream::new(&self.open_streams),
        };
        Ok(Response::new(Box::pin(responses)))
    }

    async fn get_state(&self, request: Request<pb::GetStateRequest>) -> Result<Response<pb::GetStateResponse>, Status> {
        let connection = connection::of(&request);
        let req = request.into_inner();
        let session = self.sessions.get(&req.session_id)?;
        session.used_on(connection);
        let resp = blocking(move || {
            let _busy = session.enter();
            let mut batch = session.batch.lock().unwrap_or_else(|e| e.into_inner());
            let env_ids = ids(&req.env_ids);
            let chosen = if env_ids.is_empty() { None } else { Some(&env_ids[..]) };
            let snapshots = batch.get_states(chosen)?;
            let env_ids = if req.env_ids.is_empty() { (0..session.num_envs as u32).collect() } else { req.env_ids };
            Ok(pb::GetStateResponse { env_ids, snapshots })
        })
        .await?;
        Ok(Response::new(resp))
    }

    async fn set_state(&self, request: Request<pb::SetStateRequest>) -> Result<Response<pb::SetStateResponse>, Status> {
        let connection = connection::of(&request);
        let req = request.into_inner();
        let session = self.sessions.get(&req.session_id)?;
        session.used_on(connection);
        let result = blocking(move || {
            let _busy = session.enter();
            let mut batch = session.batch.lock().unwrap_or_else(|e| e.into_inner());
            let env_ids = ids(&req.env_ids);
            let chosen = if env_ids.is_empty() { None } else { Some(&env_ids[..]) };
            let snapshots: Vec<&[u8]> = req.snapshots.iter().map(|s| &s[..]).collect();
            let out = batch.set_states(chosen, &snapshots)?;
            Ok(step_result(out, &session.spec))
        })
        .await?;
        Ok(Response::new(pb::SetStateResponse { result: Some(result) }))
    }

    async fn render(&self, request: Request<pb::RenderRequest>) -> Result<Response<pb::RenderResponse>, Status> {
        let connection = connection::of(&request);
        let req = request.into_inner();
        let session = self.sessions.get(&req.session_id)?;
        session.used_on(connection);
        let max_bytes = self.sessions.limits().max_message_bytes;
        let resp = blocking(move || render_session(&session, &req, max_bytes)).await?;
        Ok(Response::new(resp))
    }

    async fn close_session(
        &self,
        request: Request<pb::CloseSessionRequest>,
    ) -> Result<Response<pb::CloseSessionResponse>, Status> {
        let id = request.into_inner().session_id;
        let session = self.sessions.remove(&id)?;
        // Dropping the batch joins its worker threads: do it off the runtime.
        blocking(move || {
            drop(session);
            // Its small buffers, spread over the heaps of the threads that made them, go back too.
            crate::mujoco::allocator::trim();
            Ok(())
        })
        .await?;
        tracing::info!(session = %id, "session closed");
        Ok(Response::new(pb::CloseSessionResponse {}))
    }
}
