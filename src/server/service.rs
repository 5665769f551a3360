//! The gRPC handlers: validate, call the core off the async runtime, map errors once.

use std::pin::Pin;
use std::sync::{Arc, OnceLock};

use tokio_stream::{Stream, StreamExt};
use tonic::{Request, Response, Status, Streaming};

use super::convert::{autoreset_from, autoreset_to, decode_actions, env_list, env_spec, step_result};
use super::session::{Session, Sessions};
use crate::envs::registry::listing;
use crate::envs::EnvContext;
use crate::proto::v1 as pb;
use crate::proto::v1::ferro_gym_server::FerroGym;
use crate::{Error, Result};

/// Protocol version (the `v1` of the package).
pub const PROTOCOL_VERSION: u32 = 1;

/// The FerroGym service.
pub struct Service {
    sessions: Arc<Sessions>,
    models_dir: std::path::PathBuf,
    capabilities: Vec<String>,
    envs: OnceLock<pb::ListEnvsResponse>,
}

impl Service {
    /// A service over `sessions`; `capabilities` adds transport facts (tls, token) to the
    /// built-in list.
    pub fn new(sessions: Arc<Sessions>, models_dir: std::path::PathBuf, extra: &[&str]) -> Self {
        let mut capabilities: Vec<String> = [
            "sync-step",
            "async-step",
            "step-stream",
            "partial-reset",
            "autoreset:next-step",
            "autoreset:same-step",
            "autoreset:disabled",
            "snapshots",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        capabilities.extend(extra.iter().map(|s| s.to_string()));
        Service { sessions, models_dir, capabilities, envs: OnceLock::new() }
    }
}

/// Runs blocking core work on tokio's blocking pool, never on the async runtime's threads.
async fn blocking<T: Send + 'static>(f: impl FnOnce() -> Result<T> + Send + 'static) -> Result<T, Status> {
    match tokio::task::spawn_blocking(f).await {
        Ok(r) => r.map_err(Status::from),
        Err(e) => Err(Status::internal(format!("simulation task failed: {e}"))),
    }
}

fn ids(v: &[u32]) -> Vec<usize> {
    v.iter().map(|&i| i as usize).collect()
}

/// One Step request against a session (blocking).
fn step_session(session: &Arc<Session>, req: &pb::StepRequest) -> Result<pb::StepResponse> {
    let _busy = session.enter();
    let mut batch = session.batch.lock().unwrap_or_else(|e| e.into_inner());
    let mut actions = session.actions.lock().unwrap_or_else(|e| e.into_inner());
    let a = session.spec.action.size();
    let tensor =
        req.actions.as_ref().ok_or_else(|| Error::InvalidAction("the request has no actions tensor".into()))?;
    let out = if req.env_ids.is_empty() {
        decode_actions(tensor, session.num_envs, a, &mut actions)?;
        batch.step(&actions)?
    } else {
        let env_ids = ids(&req.env_ids);
        decode_actions(tensor, env_ids.len(), a, &mut actions)?;
        let batch_size = req.batch_size.unwrap_or(env_ids.len() as u32) as usize;
        // Check the receive before sending, so a bad request starts nothing.
        if batch_size > batch.in_flight() + env_ids.len() {
            return Err(Error::InvalidArgument(format!(
                "batch_size {batch_size} exceeds the {} steps that would be in flight",
                batch.in_flight() + env_ids.len()
            )));
        }
        batch.send(&env_ids, &actions)?;
        match batch_size {
            0 => return Ok(pb::StepResponse { result: Some(pb::StepResult::default()) }),
            k => batch.recv(k)?,
        }
    };
    Ok(pb::StepResponse { result: Some(step_result(out, &session.spec)) })
}

#[tonic::async_trait]
impl FerroGym for Service {
    async fn get_server_info(&self, _: Request<pb::GetServerInfoRequest>) -> Result<Response<pb::ServerInfo>, Status> {
        let l = self.sessions.limits();
        let (sessions, total_envs) = self.sessions.usage();
        Ok(Response::new(pb::ServerInfo {
            ferrogym_version: env!("CARGO_PKG_VERSION").to_string(),
            mujoco_version: crate::mujoco::version_string(),
            protocol_version: PROTOCOL_VERSION,
            capabilities: self.capabilities.clone(),
            limits: Some(pb::Limits {
                max_sessions: l.max_sessions as u32,
                max_envs_per_session: l.max_envs_per_session as u32,
                max_total_envs: l.max_total_envs as u32,
                max_message_bytes: l.max_message_bytes as u64,
                idle_timeout_s: l.idle_timeout.as_secs_f64(),
                max_threads_per_session: l.max_threads_per_session as u32,
            }),
            sessions: sessions as u32,
            total_envs: total_envs as u32,
        }))
    }

    async fn list_envs(&self, _: Request<pb::ListEnvsRequest>) -> Result<Response<pb::ListEnvsResponse>, Status> {
        if let Some(r) = self.envs.get() {
            return Ok(Response::new(r.clone()));
        }
        let dir = self.models_dir.clone();
        let r = blocking(move || Ok(env_list(&listing(&EnvContext::new(&dir))))).await?;
        Ok(Response::new(self.envs.get_or_init(|| r).clone()))
    }

    async fn create_session(
        &self,
        request: Request<pb::CreateSessionRequest>,
    ) -> Result<Response<pb::CreateSessionResponse>, Status> {
        let req = request.into_inner();
        let config: serde_json::Value = if req.config_json.trim().is_empty() {
            serde_json::json!({})
        } else {
            serde_json::from_str(&req.config_json).map_err(|e| {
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
        let threads = session.batch.lock().unwrap_or_else(|e| e.into_inner()).threads();
        tracing::info!(session = %session.id, env = %session.spec.id, num_envs = session.num_envs, "session created");
        Ok(Response::new(pb::CreateSessionResponse {
            session_id: session.id.clone(),
            spec: Some(env_spec(&session.spec)),
            autoreset: autoreset_to(autoreset) as i32,
            num_envs: session.num_envs as u32,
            threads: threads as u32,
        }))
    }

    async fn reset(&self, request: Request<pb::ResetRequest>) -> Result<Response<pb::ResetResponse>, Status> {
        let req = request.into_inner();
        let session = self.sessions.get(&req.session_id)?;
        if req.seed.is_some() && !req.seeds.is_empty() {
            return Err(Error::InvalidArgument(
                "a reset takes seed (env i gets seed + i) or seeds (one per env reset), not both".into(),
            )
            .into());
        }
        let result = blocking(move || {
            let _busy = session.enter();
            let mut batch = session.batch.lock().unwrap_or_else(|e| e.into_inner());
            let env_ids = ids(&req.env_ids);
            let env_ids = if env_ids.is_empty() { None } else { Some(&env_ids[..]) };
            let out = if req.seeds.is_empty() {
                let seed = req.seed.or_else(|| session.initial_seed.lock().unwrap_or_else(|e| e.into_inner()).take());
                batch.reset(env_ids, seed)?
            } else {
                batch.reset_with_seeds(env_ids, &req.seeds)?
            };
            Ok(step_result(out, &session.spec))
        })
        .await?;
        Ok(Response::new(pb::ResetResponse { result: Some(result) }))
    }

    async fn step(&self, request: Request<pb::StepRequest>) -> Result<Response<pb::StepResponse>, Status> {
        let req = request.into_inner();
        let session = self.sessions.get(&req.session_id)?;
        let resp = blocking(move || step_session(&session, &req)).await?;
        Ok(Response::new(resp))
    }

    type StepStreamStream = Pin<Box<dyn Stream<Item = Result<pb::StepResponse, Status>> + Send + 'static>>;

    async fn step_stream(
        &self,
        request: Request<Streaming<pb::StepRequest>>,
    ) -> Result<Response<Self::StepStreamStream>, Status> {
        let mut inbound = request.into_inner();
        let sessions = Arc::clone(&self.sessions);
        let (tx, rx) = tokio::sync::mpsc::channel(16);
        tokio::spawn(async move {
            while let Some(msg) = inbound.next().await {
                let result = match msg {
                    Ok(req) => match sessions.get(&req.session_id) {
                        Ok(session) => blocking(move || step_session(&session, &req)).await,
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
        Ok(Response::new(Box::pin(tokio_stream::wrappers::ReceiverStream::new(rx))))
    }

    async fn get_state(&self, request: Request<pb::GetStateRequest>) -> Result<Response<pb::GetStateResponse>, Status> {
        let req = request.into_inner();
        let session = self.sessions.get(&req.session_id)?;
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
        let req = request.into_inner();
        let session = self.sessions.get(&req.session_id)?;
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

    async fn close_session(
        &self,
        request: Request<pb::CloseSessionRequest>,
    ) -> Result<Response<pb::CloseSessionResponse>, Status> {
        let id = request.into_inner().session_id;
        let session = self.sessions.remove(&id)?;
        // Dropping the batch joins its worker threads: do it off the runtime.
        blocking(move || {
            drop(session);
            Ok(())
        })
        .await?;
        tracing::info!(session = %id, "session closed");
        Ok(Response::new(pb::CloseSessionResponse {}))
    }
}
