//! The live viewer (`ferrogym serve --viewer ADDR`): one web page listing the server's sessions
//! (env, envs, steps/s, recent episode returns) and showing a chosen env of a chosen session as
//! an MJPEG stream.
//!
//! Frames are rendered only while a stream is open, at most `max_fps` per stream, by the
//! session's own renderer (the one Render calls use). Watching does not count as using a
//! session: a session whose client vanished is still reclaimed after the idle timeout, which
//! ends its streams. Routes:
//! * `GET /` — the page;
//! * `GET /api/sessions` — `{"max_fps": F, "sessions": [...]}` (JSON);
//! * `GET /stream/{session}?env=I&camera=NAME&width=W&height=H` — multipart/x-mixed-replace JPEG;
//! * `GET /frame/{session}?…` — one JPEG (the page asks for one after another, at most
//!   `max_fps` a second, so frames are rendered only while it is open).
//!
//! With a token (required off loopback, as for gRPC) every route needs `?token=TOKEN` or
//! `Authorization: Bearer TOKEN`; the page passes its own `?token=` on.

use std::collections::HashMap;
use std::convert::Infallible;
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::{Duration, Instant};

use axum::body::{Body, Bytes};
use axum::extract::{Path, Query, State};
use axum::http::{header, HeaderMap, StatusCode};
use axum::response::{Html, IntoResponse, Response};
use axum::routing::get;
use axum::Router;
use serde::Serialize;

use super::session::{Session, Sessions};
use crate::frames::{FrameRequest, Frames};
use crate::{Error, Result};

/// How the viewer serves.
#[derive(Clone, Debug)]
pub struct ViewerConfig {
    /// Address of the web page. Loopback unless the server has a token (or runs --insecure).
    pub addr: SocketAddr,
    /// Most frames per second of one stream. Default 10.
    pub max_fps: f64,
}

/// Largest frame side the viewer renders, pixels.
const MAX_SIDE: usize = 1280;

#[derive(Clone)]
struct Viewer {
    sessions: Arc<Sessions>,
    token: Option<Arc<str>>,
    max_fps: f64,
}

/// One row of `/api/sessions`.
#[derive(Serialize)]
struct SessionRow {
    id: String,
    env: String,
    num_envs: usize,
    steps: u64,
    steps_per_s: f64,
    episodes: u64,
    recent_returns: Vec<f64>,
    cameras: Vec<String>,
}

/// Serves the viewer on `listener` until the task is dropped.
pub async fn run(listener: tokio::net::TcpListener, sessions: Arc<Sessions>, token: Option<Arc<str>>, max_fps: f64) {
    let state = Viewer { sessions, token, max_fps: max_fps.clamp(0.1, 60.0) };
    let app = Router::new()
        .route("/", get(page))
        .route("/api/sessions", get(list))
        .route("/stream/{session}", get(stream))
        .route("/frame/{session}", get(frame))
        .with_state(state);
    if let Err(e) = axum::serve(listener, app).await {
        tracing::error!("viewer stopped: {e}");
    }
}

impl Viewer {
    /// Checks the token (constant time) when the server has one.
    fn authorize(&self, query: &HashMap<String, String>, headers: &HeaderMap) -> Result<(), Response> {
        let Some(token) = &self.token else { return Ok(()) };
        let given = query.get("token").map(String::as_str).or_else(|| {
            headers.get(header::AUTHORIZATION).and_then(|v| v.to_str().ok()).and_then(|v| v.strip_prefix("Bearer "))
        });
        if super::token_matches(token, given) {
            Ok(())
        } else {
            Err((StatusCode::UNAUTHORIZED, "this viewer needs the server's token: open /?token=TOKEN").into_response())
        }
    }
}

async fn page(State(v): State<Viewer>, Query(q): Query<HashMap<String, String>>, headers: HeaderMap) -> Response {
    if let Err(r) = v.authorize(&q, &headers) {
        return r;
    }
    Html(PAGE).into_response()
}

async fn list(State(v): State<Viewer>, Query(q): Query<HashMap<String, String>>, headers: HeaderMap) -> Response {
    if let Err(r) = v.authorize(&q, &headers) {
        return r;
    }
    let rows: Vec<SessionRow> = v
        .sessions
        .list()
        .into_iter()
        .map(|s| {
            let mut st = s.stats.lock().unwrap_or_else(|e| e.into_inner());
            SessionRow {
                id: s.id.clone(),
                env: s.spec.id.clone(),
                num_envs: s.num_envs,
                steps: st.steps,
                steps_per_s: st.steps_per_s(),
                episodes: st.episodes,
                recent_returns: st.recent_returns.iter().copied().collect(),
                cameras: s.cameras.clone(),
            }
        })
        .collect();
    axum::Json(serde_json::json!({ "max_fps": v.max_fps, "sessions": rows })).into_response()
}

/// What a stream or frame request asks for.
fn frame_request(q: &HashMap<String, String>, s: &Session) -> Result<(usize, FrameRequest)> {
    let num = |k: &str, default: usize| -> Result<usize> {
        q.get(k)
            .map_or(Ok(default), |v| v.parse().map_err(|_| Error::InvalidArgument(format!("{k}={v} is not a number"))))
    };
    let env = num("env", 0)?;
    if env >= s.num_envs {
        return Err(Error::InvalidArgument(format!("env {env} out of range: the session has envs 0..{}", s.num_envs)));
    }
    let (width, height) = (num("width", 640)?, num("height", 480)?);
    if width == 0 || height == 0 || width > MAX_SIDE || height > MAX_SIDE {
        return Err(Error::InvalidArgument(format!(
            "the viewer renders 1 to {MAX_SIDE} pixels a side, not {width}×{height}"
        )));
    }
    let camera = q.get("camera").filter(|c| !c.is_empty()).cloned();
    Ok((env, FrameRequest { camera, width, height, ..FrameRequest::default() }))
}

/// Renders env `env` of `session` and encodes it as JPEG (blocking).
fn jpeg(session: &Session, env: usize, req: &FrameRequest, frames: &mut Frames) -> Result<Vec<u8>> {
    session.render_into(&[env], req, frames)?;
    let mut out = Vec::with_capacity(frames.rgb.len() / 8);
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, 80)
        .encode(&frames.rgb, req.width as u32, req.height as u32, image::ColorType::Rgb8)
        .map_err(|e| Error::Internal(format!("JPEG encoding: {e}")))?;
    Ok(out)
}

fn error_response(e: &Error) -> Response {
    let code = match super::error::code_of(e) {
        tonic::Code::NotFound => StatusCode::NOT_FOUND,
        tonic::Code::InvalidArgument => StatusCode::BAD_REQUEST,
        tonic::Code::FailedPrecondition => StatusCode::SERVICE_UNAVAILABLE,
        _ => StatusCode::INTERNAL_SERVER_ERROR,
    };
    (code, super::error::clip_message(&e.to_string())).into_response()
}

/// The token check, the session and what a frame or stream request asks of it.
fn open(
    v: &Viewer,
    id: &str,
    q: &HashMap<String, String>,
    headers: &HeaderMap,
) -> Result<(Arc<Session>, usize, FrameRequest), Response> {
    v.authorize(q, headers)?;
    let session = v.sessions.get(id).map_err(|e| error_response(&e))?;
    let (env, req) = frame_request(q, &session).map_err(|e| error_response(&e))?;
    Ok((session, env, req))
}

async fn frame(
    State(v): State<Viewer>,
    Path(id): Path<String>,
    Query(q): Query<HashMap<String, String>>,
    headers: HeaderMap,
) -> Response {
    let (session, env, req) = match open(&v, &id, &q, &headers) {
        Ok(x) => x,
        Err(r) => return r,
    };
    let result = tokio::task::spawn_blocking(move || jpeg(&session, env, &req, &mut Frames::default()))
        .await
        .unwrap_or_else(|e| Err(Error::Internal(format!("render task failed: {e}"))));
    match result {
        Ok(jpg) => ([(header::CONTENT_TYPE, "image/jpeg"), (header::CACHE_CONTROL, "no-store")], jpg).into_response(),
        Err(e) => error_response(&e),
    }
}

async fn stream(
    State(v): State<Viewer>,
    Path(id): Path<String>,
    Query(q): Query<HashMap<String, String>>,
    headers: HeaderMap,
) -> Response {
    let (session, env, req) = match open(&v, &id, &q, &headers) {
        Ok(x) => x,
        Err(r) => return r,
    };
    // The first frame is rendered before answering, so that a bad request (an unknown camera, a
    // size past the cap) is a 4xx with the reason, not a 200 with an empty stream.
    let first = {
        let (s, r) = (Arc::clone(&session), req.clone());
        tokio::task::spawn_blocking(move || {
            let mut frames = Frames::default();
            let jpg = jpeg(&s, env, &r, &mut frames);
            (jpg, frames)
        })
        .await
    };
    let (first, frames) = match first {
        Ok((Ok(jpg), frames)) => (jpg, frames),
        Ok((Err(e), _)) => return error_response(&e),
        Err(e) => return error_response(&Error::Internal(format!("render task failed: {e}"))),
    };
    let (tx, rx) = tokio::sync::mpsc::channel::<Result<Bytes, Infallible>>(2);
    let period = Duration::from_secs_f64(1.0 / v.max_fps);
    let sessions = Arc::clone(&v.sessions);
    tokio::spawn(async move {
        let (mut frames, mut pending) = (frames, Some(first));
        let mut next = Instant::now();
        // Ends when the viewer goes away (the send fails) or the session is closed or reclaimed.
        while sessions.get(&id).is_ok() {
            let jpg = match pending.take() {
                Some(jpg) => jpg,
                None => {
                    let s = Arc::clone(&session);
                    let r = req.clone();
                    let Ok((result, back)) = tokio::task::spawn_blocking(move || {
                        let jpg = jpeg(&s, env, &r, &mut frames);
                        (jpg, frames)
                    })
                    .await
                    else {
                        break;
                    };
                    frames = back;
                    let Ok(jpg) = result else { break };
                    jpg
                }
            };
            let mut part =
                format!("--frame\r\nContent-Type: image/jpeg\r\nContent-Length: {}\r\n\r\n", jpg.len()).into_bytes();
            part.extend_from_slice(&jpg);
            part.extend_from_slice(b"\r\n");
            if tx.send(Ok(Bytes::from(part))).await.is_err() {
                break;
            }
            next += period;
            let now = Instant::now();
            if next < now {
                next = now;
            }
            tokio::time::sleep_until(next.into()).await;
        }
    });
    let body = Body::from_stream(tokio_stream::wrappers::ReceiverStream::new(rx));
    ([(header::CONTENT_TYPE, "multipart/x-mixed-replace; boundary=frame"), (header::CACHE_CONTROL, "no-store")], body)
        .into_response()
}

/// The page: a table of sessions refreshed every second, and the stream of the chosen one.
const PAGE: &str = include_str!("viewer.html");
