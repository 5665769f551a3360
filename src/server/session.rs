//! Sessions: a batch per client session, with caps and idle reclamation.
//!
//! Every operation on a session's batch is blocking work (MuJoCo, worker threads) and is called
//! from `tokio::task::spawn_blocking`, never on the async runtime's threads.

use std::collections::HashMap;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use super::connection::Connection;

use crate::batch::{AutoresetMode, Batch, BatchOptions};
use crate::envs::memory::{MemoryBudget, SessionMemory};
use crate::envs::{EnvContext, EnvSpec};
use crate::frames::BatchRenderer;
use crate::mujoco::sandbox::Compiler;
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
    /// A session whose client connection closed this long ago, unused since, is closed and its
    /// memory freed (s; zero: never, only the idle timeout applies). Default 30.
    pub orphan_grace: Duration,
    /// Most simulation threads one session may ask for. Default: the machine's cores.
    pub max_threads_per_session: usize,
    /// Most bytes of MuJoCo models and mjData arenas over all sessions (what MuJoCo reserves, an
    /// upper bound of what it touches). Default: [`default_max_memory_bytes`].
    pub max_memory_bytes: u64,
    /// Most bytes of MuJoCo models and mjData arenas in one session, and the memory a compile of
    /// a client's model may use. Default: half of `max_memory_bytes`.
    pub max_session_memory_bytes: u64,
    /// Longest a compile of a client's model may take (CPU and wall-clock time). Default 30 s.
    pub compile_timeout: Duration,
}

/// Default of [`Limits::max_memory_bytes`]: three quarters of the memory this process may use
/// ([`crate::sysinfo::memory_bytes`]: physical memory, or the container's limit), 8 GiB when that
/// is unknown. The budget counts what MuJoCo reserves, typically several times what it touches;
/// the last quarter stays for the system, the clients and the allocator's slack.
pub fn default_max_memory_bytes() -> u64 {
    crate::sysinfo::memory_bytes().map_or(8 << 30, |m| m / 4 * 3)
}

/// Default of [`Limits::compile_timeout`] in seconds: real robot models compile in well under a
/// second, a model that takes longer than this is a mistake or an attack.
pub const DEFAULT_COMPILE_TIMEOUT_S: f64 = 30.0;

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_sessions: 64,
            max_envs_per_session: 1024,
            max_total_envs: 4096,
            max_message_bytes: 64 << 20,
            idle_timeout: Duration::from_secs(600),
            orphan_grace: Duration::from_secs(30),
            max_threads_per_session: crate::sysinfo::available_cores(),
            max_memory_bytes: default_max_memory_bytes(),
            max_session_memory_bytes: default_max_memory_bytes() / 2,
            compile_timeout: Duration::from_secs_f64(DEFAULT_COMPILE_TIMEOUT_S),
        }
    }
}

/// What the viewer shows of a session: steps, episodes, recent returns, a recent step rate.
#[derive(Debug)]
pub struct SessionStats {
    /// Env steps taken (rows stepped) since the session opened.
    pub steps: u64,
    /// Episodes ended.
    pub episodes: u64,
    /// Returns of the last episodes to end (at most 20, oldest first).
    pub recent_returns: std::collections::VecDeque<f64>,
    mark: (Instant, u64),
    rate: f64,
}

impl Default for SessionStats {
    fn default() -> Self {
        SessionStats {
            steps: 0,
            episodes: 0,
            recent_returns: std::collections::VecDeque::new(),
            mark: (Instant::now(), 0),
            rate: 0.0,
        }
    }
}

impl SessionStats {
    /// Counts the rows of a step's output and the episodes that ended in it.
    pub fn record(&mut self, out: &crate::batch::BatchOutput) {
        self.steps += out.rows as u64;
        for r in 0..out.rows {
            if out.terminated[r] || out.truncated[r] {
                self.episodes += 1;
                if self.recent_returns.len() == 20 {
                    self.recent_returns.pop_front();
                }
                self.recent_returns.push_back(out.episode_return[r]);
            }
        }
    }

    /// Env steps per second over the last second or more (0 when idle for longer).
    pub fn steps_per_s(&mut self) -> f64 {
        let now = Instant::now();
        let dt = now.duration_since(self.mark.0).as_secs_f64();
        if dt >= 1.0 {
            self.rate = (self.steps - self.mark.1) as f64 / dt;
            self.mark = (now, self.steps);
        }
        self.rate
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
    /// The env ids of the request being served, decoded into this one buffer (allocated once per
    /// session, not per step or reset).
    pub env_ids: Mutex<Vec<usize>>,
    /// What the session holds of the server's memory budget (returned when it is dropped).
    pub memory: Arc<SessionMemory>,
    /// The cameras a Render call can name, the default first.
    pub cameras: Vec<String>,
    /// Made at the first Render call (GL state for the session's model), freed with the session.
    pub renderer: Mutex<Option<BatchRenderer>>,
    /// Steps and episodes, for the viewer.
    pub stats: Mutex<SessionStats>,
    last_used: Mutex<Instant>,
    /// The client connection the session was last used on (None: made in this process).
    owner: Mutex<Option<Arc<Connection>>>,
    busy: AtomicUsize,
}

impl Session {
    /// Renders envs `ids` as `req` says into `out`, with the session's renderer (made at the
    /// first frame; the Render call and the viewer share it).
    ///
    /// # Errors
    /// As [`BatchRenderer::render_into`], and no EGL/OpenGL driver on this machine.
    pub fn render_into(
        &self,
        ids: &[usize],
        req: &crate::frames::FrameRequest,
        out: &mut crate::frames::Frames,
    ) -> Result<()> {
        let batch = self.batch.lock().unwrap_or_else(|e| e.into_inner());
        let mut renderer = self.renderer.lock().unwrap_or_else(|e| e.into_inner());
        if renderer.is_none() {
            *renderer = Some(BatchRenderer::new()?);
        }
        renderer.as_mut().expect("made above").render_into(&batch, ids, req, out)
    }

    /// Records that a request on `connection` uses the session: it belongs to that connection
    /// now (a client that reconnected keeps its session).
    pub fn used_on(&self, connection: Option<Arc<Connection>>) {
        if let Some(c) = connection {
            *self.owner.lock().unwrap_or_else(|e| e.into_inner()) = Some(c);
        }
    }

    /// True when the connection the session was last used on closed longer than `grace` ago (a
    /// request on another connection since would have made that one its owner).
    fn orphaned(&self, now: Instant, grace: Duration) -> bool {
        let owner = self.owner.lock().unwrap_or_else(|e| e.into_inner());
        let Some(closed) = owner.as_ref().and_then(|c| c.closed_at()) else { return false };
        !grace.is_zero() && now.duration_since(closed) > grace
    }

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
    memory: Arc<MemoryBudget>,
    compiler: Option<Arc<Compiler>>,
}

impl Sessions {
    /// An empty registry. Client-named models are compiled by `compiler` in child processes
    /// (None: in this process, with no limit on the compile itself).
    pub fn new(models_dir: std::path::PathBuf, limits: Limits, compiler: Option<Arc<Compiler>>) -> Self {
        let memory = MemoryBudget::new(limits.max_memory_bytes, limits.max_session_memory_bytes);
        Sessions {
            models_dir,
            limits,
            map: Mutex::new(HashMap::new()),
            total_envs: AtomicUsize::new(0),
            memory,
            compiler,
        }
    }

    /// The server's memory budget (limits and what live sessions hold).
    pub fn memory(&self) -> &MemoryBudget {
        &self.memory
    }

    /// A context for making envs the way this server does: client-named models compiled by its
    /// compiler, nothing charged (e.g. for the env listing).
    pub fn env_context(&self) -> EnvContext {
        let ctx = EnvContext::new(&self.models_dir);
        match &self.compiler {
            Some(c) => ctx.with_compiler(Arc::clone(c), self.limits.compile_timeout),
            None => ctx,
        }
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
        // The models and mjData are charged to the session's memory before they are allocated.
        let memory = Arc::new(SessionMemory::new(Arc::clone(&self.memory)));
        let ctx = self.env_context().with_memory(Arc::clone(&memory), num_envs);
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
            cameras: crate::frames::camera_names(&batch),
            renderer: Mutex::new(None),
            stats: Mutex::new(SessionStats::default()),
            num_envs,
            initial_seed: Mutex::new(seed),
            actions: Mutex::new(Vec::with_capacity(num_envs * batch.spec().action.size())),
            env_ids: Mutex::new(Vec::with_capacity(num_envs)),
            batch: Mutex::new(batch),
            memory,
            last_used: Mutex::new(Instant::now()),
            owner: Mutex::new(None),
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

    /// The open sessions, sorted by id.
    pub fn list(&self) -> Vec<Arc<Session>> {
        let mut v: Vec<Arc<Session>> = self.map.lock().unwrap_or_else(|e| e.into_inner()).values().cloned().collect();
        v.sort_by(|a, b| a.id.cmp(&b.id));
        v
    }

    /// Removes the sessions (not those inside a call) idle for longer than the idle timeout, or
    /// whose client connection closed longer than the orphan grace ago; returns them with the
    /// reason.
    pub fn reap_idle(&self) -> Vec<(Arc<Session>, &'static str)> {
        let now = Instant::now();
        let expired: Vec<(String, &'static str)> = self
            .map
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .values()
            .filter(|s| s.busy.load(Ordering::SeqCst) == 0)
            .filter_map(|s| {
                let idle = now.duration_since(*s.last_used.lock().unwrap_or_else(|e| e.into_inner()));
                if idle > self.limits.idle_timeout {
                    Some((s.id.clone(), "after the idle timeout"))
                } else if s.orphaned(now, self.limits.orphan_grace) {
                    Some((s.id.clone(), "after its client's connection closed"))
                } else {
                    None
                }
            })
            .collect();
        expired.iter().filter_map(|(id, why)| self.remove(id).ok().map(|s| (s, *why))).collect()
    }

    /// Removes every session (shutdown).
    pub fn drain(&self) -> Vec<Arc<Session>> {
        let ids: Vec<String> = self.map.lock().unwrap_or_else(|e| e.into_inner()).keys().cloned().collect();
        ids.iter().filter_map(|id| self.remove(id).ok()).collect()
    }
}
