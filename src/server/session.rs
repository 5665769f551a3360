//! Sessions: a batch per client session, with caps and idle reclamation.
//!
//! Every operation on a session's batch is blocking work (MuJoCo, worker threads) and is called
//! from `tokio::task::spawn_blocking`, never on the async runtime's threads.

use std::collections::HashMap;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use crate::batch::{AutoresetMode, Batch, BatchOptions};
use crate::envs::{EnvContext, EnvSpec};
use crate::{Error, Result};

/// Server-wide caps. Every field has a command-line flag of the same name.
#[derive(Clone, Debug)]
pub struct Limits {
    /// Most open sessions. Default 64.
    pub max_sessions: usize,
    /// Most envs in one session. Default 1024.
    pub max_envs_per_session: usize,
    /// Most envs over all sessions. Default 4096.
    pub max_total_envs: usize,
    /// Largest request or response message (bytes). Default 64 MiB.
    pub max_message_bytes: usize,
    /// A session untouched for this long is closed and its memory freed (s). Default 600.
    pub idle_timeout: Duration,
    /// Most simulation threads one session may ask for. Default: the machine's cores.
    pub max_threads_per_session: usize,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_sessions: 64,
            max_envs_per_session: 1024,
            max_total_envs: 4096,
            max_message_bytes: 64 << 20,
            idle_timeout: Duration::from_secs(600),
            max_threads_per_session: crate::sysinfo::available_cores(),
        }
    }
}

/// One client session.
pub struct Session {
    /// Its id.
    pub id: String,
    /// The env's spec.
    pub spec: EnvSpec,
    /// Number of envs.
    pub num_envs: usize,
    /// Seed applied at the first reset when the reset names none.
    pub initial_seed: Mutex<Option<u64>>,
    /// The batch (one call at a time).
    pub batch: Mutex<Batch>,
    /// Scratch for decoded actions.
    pub actions: Mutex<Vec<f32>>,
    last_used: Mutex<Instant>,
    busy: AtomicUsize,
}

impl Session {
    /// Marks the session used now; the guard keeps it from being reclaimed while a call runs.
    pub fn enter(self: &Arc<Self>) -> BusyGuard {
        self.busy.fetch_add(1, Ordering::SeqCst);
        *self.last_used.lock().unwrap_or_else(|e| e.into_inner()) = Instant::now();
        BusyGuard(Arc::clone(self))
    }
}

/// Held while a call works on a session.
pub struct BusyGuard(Arc<Session>);

impl Drop for BusyGuard {
    fn drop(&mut self) {
        *self.0.last_used.lock().unwrap_or_else(|e| e.into_inner()) = Instant::now();
        self.0.busy.fetch_sub(1, Ordering::SeqCst);
    }
}

/// All sessions of a server.
pub struct Sessions {
    models_dir: std::path::PathBuf,
    limits: Limits,
    map: Mutex<HashMap<String, Arc<Session>>>,
    total_envs: AtomicUsize,
}

impl Sessions {
    /// An empty registry.
    pub fn new(models_dir: std::path::PathBuf, limits: Limits) -> Self {
        Sessions { models_dir, limits, map: Mutex::new(HashMap::new()), total_envs: AtomicUsize::new(0) }
    }

    /// The caps.
    pub fn limits(&self) -> &Limits {
        &self.limits
    }

    /// (open sessions, envs over all sessions).
    pub fn usage(&self) -> (usize, usize) {
        (self.map.lock().unwrap_or_else(|e| e.into_inner()).len(), self.total_envs.load(Ordering::SeqCst))
    }

    /// Builds a session (blocking: compiles the model, starts worker threads).
    ///
    /// # Errors
    /// Caps exceeded, unknown env, bad config, model errors.
    pub fn create(
        &self,
        env_id: &str,
        num_envs: usize,
        config: &serde_json::Value,
        autoreset: AutoresetMode,
        threads: usize,
        seed: Option<u64>,
    ) -> Result<Arc<Session>> {
        let l = &self.limits;
        if num_envs == 0 {
            return Err(Error::InvalidArgument("num_envs must be at least 1".into()));
        }
        if num_envs > l.max_envs_per_session {
            return Err(Error::LimitExceeded(format!(
                "num_envs {num_envs} exceeds this server's max_envs_per_session {}",
                l.max_envs_per_session
            )));
        }
        if threads > l.max_threads_per_session {
            return Err(Error::LimitExceeded(format!(
                "threads {threads} exceeds this server's max_threads_per_session {}",
                l.max_threads_per_session
            )));
        }
        // Reserve the envs before building, so concurrent creates cannot overshoot the cap.
        let before = self.total_envs.fetch_add(num_envs, Ordering::SeqCst);
        let release = || self.total_envs.fetch_sub(num_envs, Ordering::SeqCst);
        if before.saturating_add(num_envs) > l.max_total_envs {
            release();
            return Err(Error::LimitExceeded(format!(
                "{num_envs} more envs would exceed this server's max_total_envs {} ({before} in use)",
                l.max_total_envs
            )));
        }
        if self.usage().0 >= l.max_sessions {
            release();
            return Err(Error::LimitExceeded(format!(
                "this server already holds max_sessions {} sessions; close one first",
                l.max_sessions
            )));
        }
        let ctx = EnvContext::new(&self.models_dir);
        let threads = if threads == 0 { l.max_threads_per_session } else { threads };
        let batch = match Batch::new(&ctx, env_id, config, num_envs, BatchOptions { threads, autoreset }) {
            Ok(b) => b,
            Err(e) => {
                release();
                return Err(e);
            }
        };
        let id = format!("{:032x}", rand::random::<u128>());
        let session = Arc::new(Session {
            id: id.clone(),
            spec: batch.spec().clone(),
            num_envs,
            initial_seed: Mutex::new(seed),
            actions: Mutex::new(Vec::with_capacity(num_envs * batch.spec().action.size())),
            batch: Mutex::new(batch),
            last_used: Mutex::new(Instant::now()),
            busy: AtomicUsize::new(0),
        });
        let mut map = self.map.lock().unwrap_or_else(|e| e.into_inner());
        if map.len() >= l.max_sessions {
            drop(map);
            release();
            return Err(Error::LimitExceeded(format!("max_sessions {} reached", l.max_sessions)));
        }
        map.insert(id, Arc::clone(&session));
        Ok(session)
    }

    /// The session with this id.
    ///
    /// # Errors
    /// [`Error::UnknownSession`].
    pub fn get(&self, id: &str) -> Result<Arc<Session>> {
        self.map
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .get(id)
            .cloned()
            .ok_or_else(|| Error::UnknownSession(id.to_string()))
    }

    /// Removes a session; its batch (threads, MuJoCo memory) is freed when the last call using
    /// it returns. Returns the removed session so the caller can drop it off the async runtime.
    ///
    /// # Errors
    /// [`Error::UnknownSession`].
    pub fn remove(&self, id: &str) -> Result<Arc<Session>> {
        let s = self
            .map
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .remove(id)
            .ok_or_else(|| Error::UnknownSession(id.to_string()))?;
        self.total_envs.fetch_sub(s.num_envs, Ordering::SeqCst);
        Ok(s)
    }

    /// Removes sessions idle for longer than the idle timeout (not those inside a call).
    pub fn reap_idle(&self) -> Vec<Arc<Session>> {
        let now = Instant::now();
        let expired: Vec<String> = self
            .map
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .values()
            .filter(|s| {
                s.busy.load(Ordering::SeqCst) == 0
                    && now.duration_since(*s.last_used.lock().unwrap_or_else(|e| e.into_inner()))
                        > self.limits.idle_timeout
            })
            .map(|s| s.id.clone())
            .collect();
        expired.iter().filter_map(|id| self.remove(id).ok()).collect()
    }

    /// Removes every session (shutdown).
    pub fn drain(&self) -> Vec<Arc<Session>> {
        let ids: Vec<String> = self.map.lock().unwrap_or_else(|e| e.into_inner()).keys().cloned().collect();
        ids.iter().filter_map(|id| self.remove(id).ok()).collect()
    }
}
