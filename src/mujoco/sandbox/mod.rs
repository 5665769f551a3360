//! Compiling untrusted MJCF in a child process, under a memory and a time limit.
//!
//! A model can ask MuJoCo for more memory than the machine has (`<size nuserdata="200000000"/>`,
//! a 100000×100000 heightfield) or compile for minutes (a huge composite). MuJoCo 2.2.2 answers a
//! failed allocation with `mju_error`, after which the process cannot go on, and its XML compiler
//! is not thread-safe (hence [`super::load`]'s process-wide lock). So the server never compiles a
//! client's model itself: [`Compiler::compile_file`] hands the file to a child process — the
//! same binary's hidden `compile-model` command ([`child_main`]) —, which
//!
//! 1. limits itself: address space (`RLIMIT_AS`) to what it already maps plus the memory
//!    allowance, CPU time (`RLIMIT_CPU`) to the time limit, no core dumps, and asks the kernel's
//!    OOM killer to pick it first (`oom_score_adj` 1000);
//! 2. compiles the file, measures one `mjData` of the result (making and deleting it), and
//! 3. writes one JSON line ([`Reply`]) and, on success, the model in MuJoCo's binary MJB format to
//!    its stdout.
//!
//! The parent kills the child when the time limit passes on the wall clock too (a child that
//! blocks, e.g. on a FIFO), and turns every ending into a typed error: MuJoCo's compile message
//! ([`MjError::Load`]), or [`MjError::ResourceLimit`] naming the limit that was hit. Each compile
//! runs in its own process, so no lock is held across it and compiles run in parallel.
//!
//! The binary links libtorch, whose start-up takes ~0.5 s; one child is therefore started ahead
//! (a spare that waits for its request on stdin), so that a compile only waits for the compile.

mod child;

use std::ffi::OsString;
use std::io::{BufRead, Read, Write};
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdout, Command, ExitStatus, Stdio};
use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

pub use child::child_main;

use super::{LoadOptions, MjError, Model};

/// The limits of one compile.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CompileLimits {
    /// Most bytes the compile may allocate (beyond what the child process maps before it starts).
    pub memory_bytes: u64,
    /// Longest the compile may take, in CPU time and on the wall clock.
    pub time: Duration,
}

/// What the parent sends the child (one JSON document on its stdin).
#[derive(Debug, serde::Serialize, serde::Deserialize)]
struct Request {
    /// The model file (a real, absolute path).
    path: PathBuf,
    max_nconmax: i32,
    max_njmax: i32,
    memory_bytes: u64,
    cpu_seconds: u64,
}

/// The byte a child writes to stdout first, once it has started and reads its request: the
/// compile's wall-clock limit runs from there (starting the binary is not the model's doing).
const READY: &[u8] = b"R";

/// Longest a child may take to start (load its libraries) before it is given up on.
const START_TIMEOUT: Duration = Duration::from_secs(60);

/// What the child answers (after [`READY`]: one JSON line on its stdout, then `mjb_bytes` bytes
/// of MJB).
#[derive(Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "outcome", rename_all = "snake_case")]
enum Reply {
    /// Compiled; the MJB follows.
    Compiled { model_bytes: u64, data_bytes: u64, requested: (i32, i32, i32), mjb_bytes: u64 },
    /// Compiled, but one `mjData` did not fit in the child's memory limit; no MJB follows.
    DataTooLarge { model_bytes: u64, data_bytes_at_least: u64 },
    /// MuJoCo's compiler rejected the model.
    Rejected { message: String },
    /// An allocation of `bytes` failed: the memory limit.
    OutOfMemory { bytes: u64, message: String },
    /// MuJoCo raised another fatal error.
    Fatal { message: String },
}

/// A model compiled by a child process: its sizes, and its MJB bytes when one `mjData` of it
/// fitted in the child's memory limit.
#[derive(Debug)]
pub struct Compiled {
    /// Bytes the model occupies once loaded ([`Model::bytes`]).
    pub model_bytes: u64,
    /// Bytes one `mjData` of it reserves ([`Model::data_bytes`]); a lower bound when
    /// `mjb` is `None`.
    pub data_bytes: u64,
    requested: (i32, i32, i32),
    mjb: Option<Vec<u8>>,
    memory_limit: u64,
}

impl Compiled {
    /// Loads the compiled model into this process (`mj_loadModel`, no lock needed).
    ///
    /// # Errors
    /// [`MjError::ResourceLimit`] when one `mjData` did not fit in the compile's memory limit
    /// (callers check the sizes against their budget first, which normally refuses it earlier);
    /// [`MjError::Load`] when MuJoCo cannot read the bytes.
    pub fn load(self, source: String) -> Result<Model, MjError> {
        let Some(mjb) = self.mjb else {
            return Err(MjError::ResourceLimit(format!(
                "one mjData of model {source} needs at least {} bytes, more than the {} bytes its compile \
                 could use",
                self.data_bytes, self.memory_limit
            )));
        };
        let model = Model::from_mjb(&mjb, source, self.requested)?;
        model.set_data_bytes(self.data_bytes as usize);
        Ok(model)
    }
}

/// Runs compiles in child processes of `program args…` (see the module documentation).
#[derive(Debug)]
pub struct Compiler {
    launcher: Arc<Launcher>,
}

/// Starts child processes, and keeps one started ahead.
struct Launcher {
    program: PathBuf,
    args: Vec<OsString>,
    /// A child started ahead, waiting for its request.
    spare: Mutex<Option<Child>>,
}

impl std::fmt::Debug for Launcher {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Launcher").field("program", &self.program).field("args", &self.args).finish()
    }
}

/// Most bytes of a child's stderr kept for an error message.
const STDERR_BYTES: u64 = 16 << 10;

/// A compile still running after this long starts the next spare beside it, for compiles that
/// arrive meanwhile. Shorter compiles (the usual) start it when they are done, so that its
/// start-up (~0.5 s of CPU) does not compete with them for the cores.
const SPARE_DELAY: Duration = Duration::from_millis(200);

impl Compiler {
    /// Compiles with `program args…`, which must run [`child_main`].
    pub fn new(program: impl Into<PathBuf>, args: impl IntoIterator<Item = impl Into<OsString>>) -> Compiler {
        let launcher = Launcher {
            program: program.into(),
            args: args.into_iter().map(Into::into).collect(),
            spare: Mutex::new(None),
        };
        Compiler { launcher: Arc::new(launcher) }
    }

    /// Compiles with this very binary's hidden `compile-model` command.
    ///
    /// # Errors
    /// When the path of the running executable cannot be found.
    pub fn this_program() -> std::io::Result<Compiler> {
        Ok(Compiler::new(std::env::current_exe()?, ["compile-model"]))
    }

    /// Starts the spare child now, if there is none, so that the next compile finds it ready.
    pub fn prewarm(&self) {
        self.launcher.prewarm();
    }
}

impl Launcher {
    fn spawn(&self) -> std::io::Result<Child> {
        Command::new(&self.program)
            .args(&self.args)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
    }

    /// Starts the spare child now, if there is none, so that the next compile finds it ready.
    pub fn prewarm(&self) {
        let mut spare = self.spare.lock().unwrap_or_else(|e| e.into_inner());
        if spare.is_none() {
            match self.spawn() {
                Ok(child) => *spare = Some(child),
                Err(e) => tracing::warn!("could not start a model compiler process: {e}"),
            }
        }
    }

    /// The spare child if it is still waiting, else a new one.
    fn take(&self) -> Result<Child, MjError> {
        let spare = self.spare.lock().unwrap_or_else(|e| e.into_inner()).take();
        let child = match spare {
            Some(mut c) => match c.try_wait() {
                Ok(None) => c,
                _ => {
                    let _ = c.wait();
                    self.spawn().map_err(|e| self.spawn_error(e))?
                }
            },
            None => self.spawn().map_err(|e| self.spawn_error(e))?,
        };
        Ok(child)
    }

    fn spawn_error(&self, e: std::io::Error) -> MjError {
        MjError::Compiler(format!("could not start {}: {e}", self.program.display()))
    }
}

impl Drop for Launcher {
    fn drop(&mut self) {
        if let Some(mut spare) = self.spare.get_mut().unwrap_or_else(|e| e.into_inner()).take() {
            let _ = spare.kill();
            let _ = spare.wait();
        }
    }
}

impl Compiler {
    /// Compiles the MJCF file at `path` (a real, absolute path) in a child process under
    /// `limits`, with `options`' buffer caps applied as an in-process load would.
    ///
    /// # Errors
    /// [`MjError::Load`] with MuJoCo's message when the compiler rejects the model (or the
    /// compiler crashed on it); [`MjError::ResourceLimit`] naming the memory or time limit the
    /// compile ran into; [`MjError::Compiler`] when the child cannot be run.
    pub fn compile_file(
        &self,
        path: &Path,
        options: &LoadOptions,
        limits: &CompileLimits,
    ) -> Result<Compiled, MjError> {
        let started = Instant::now();
        let outcome = self.compile_in_child(path, options, limits);
        tracing::debug!(model = %path.display(), elapsed = ?started.elapsed(), ok = outcome.is_ok(), "compiled in a child");
        // The next spare, started beside the caller's remaining work rather than before it.
        let launcher = Arc::clone(&self.launcher);
        std::thread::spawn(move || launcher.prewarm());
        outcome
    }

    fn compile_in_child(
        &self,
        path: &Path,
        options: &LoadOptions,
        limits: &CompileLimits,
    ) -> Result<Compiled, MjError> {
        let source = path.display().to_string();
        let request = Request {
            path: path.to_path_buf(),
            max_nconmax: options.max_nconmax,
            max_njmax: options.max_njmax,
            memory_bytes: limits.memory_bytes,
            cpu_seconds: limits.time.as_secs_f64().ceil().max(1.0) as u64,
        };
        let mut child = self.launcher.take()?;
        let request = serde_json::to_vec(&request).expect("requests serialise");
        let sent = child.stdin.take().map(|mut stdin| stdin.write_all(&request));
        let (stdout, stderr) = (child.stdout.take(), child.stderr.take());
        // The watchdog kills the child if it does not start, or if the compile outlasts the limit
        // after it started, and reaps it.
        let (events, wake) = mpsc::channel::<()>();
        let time = limits.time;
        let launcher = Arc::clone(&self.launcher);
        let watchdog = std::thread::spawn(move || {
            let started = wake.recv_timeout(START_TIMEOUT).is_ok();
            let mut timed_out = false;
            if started {
                let deadline = Instant::now() + time;
                let mut outcome = wake.recv_timeout(SPARE_DELAY.min(time));
                if matches!(outcome, Err(mpsc::RecvTimeoutError::Timeout)) {
                    launcher.prewarm();
                    outcome = wake.recv_timeout(deadline.saturating_duration_since(Instant::now()));
                }
                timed_out = matches!(outcome, Err(mpsc::RecvTimeoutError::Timeout));
            }
            if timed_out || !started {
                let _ = child.kill();
            }
            (child.wait(), timed_out)
        });
        let out = stdout.map(|s| {
            read_reply(s, limits.memory_bytes, || {
                let _ = events.send(());
            })
        });
        drop(events); // the compile is over: wakes the watchdog
        let not_started = match (sent, out) {
            // The child exits by itself now; the watchdog reaps it (an exit can take ~10 ms).
            (Some(Ok(())), Some(Ok(reply))) => return self.finish(reply, &source, limits),
            (_, out) => matches!(out, Some(Err(ReplyError::NotStarted))),
        };
        let (status, timed_out) = watchdog.join().map_err(|_| MjError::Compiler("watchdog panicked".into()))?;
        let status = status.map_err(|e| MjError::Compiler(format!("waiting for the compile: {e}")))?;
        if not_started && !timed_out {
            return Err(MjError::Compiler(format!(
                "{} ended before it read its request ({status})",
                self.launcher.program.display()
            )));
        }
        let mut err = String::new();
        if let Some(s) = stderr {
            let _ = s.take(STDERR_BYTES).read_to_string(&mut err);
        }
        Err(ended_without_reply(status, timed_out, err.trim(), &source, limits))
    }

    fn finish(&self, reply: (Reply, Vec<u8>), source: &str, limits: &CompileLimits) -> Result<Compiled, MjError> {
        let memory_limit = limits.memory_bytes;
        match reply {
            (Reply::Compiled { model_bytes, data_bytes, requested, .. }, mjb) => {
                Ok(Compiled { model_bytes, data_bytes, requested, mjb: Some(mjb), memory_limit })
            }
            (Reply::DataTooLarge { model_bytes, data_bytes_at_least }, _) => Ok(Compiled {
                model_bytes,
                data_bytes: data_bytes_at_least,
                requested: (0, 0, 0),
                mjb: None,
                memory_limit,
            }),
            (Reply::Rejected { message } | Reply::Fatal { message }, _) => {
                Err(MjError::Load { source_name: source.to_string(), message })
            }
            (Reply::OutOfMemory { bytes, message }, _) => {
                Err(memory_limit_error(source, limits, &format!("MuJoCo could not allocate {bytes} bytes ({message})")))
            }
        }
    }
}

/// Why no reply could be read.
#[derive(Debug)]
enum ReplyError {
    /// The child ended before it started reading its request.
    NotStarted,
    /// The child started but its answer is missing or garbled.
    Garbled,
}

/// Waits for the child's [`READY`] (then calls `started`), and reads the reply line and the MJB
/// bytes it announces (at most `memory_bytes` of them), without waiting for the child to exit.
fn read_reply(stdout: ChildStdout, memory_bytes: u64, started: impl FnOnce()) -> Result<(Reply, Vec<u8>), ReplyError> {
    let mut stdout = std::io::BufReader::new(stdout);
    let mut ready = [0u8; 1];
    if stdout.read_exact(&mut ready).is_err() || ready != READY {
        return Err(ReplyError::NotStarted);
    }
    started();
    let mut line = Vec::new();
    (&mut stdout).take(1 << 20).read_until(b'\n', &mut line).map_err(|_| ReplyError::Garbled)?;
    let reply: Reply = serde_json::from_slice(&line).map_err(|_| ReplyError::Garbled)?;
    let mut mjb = Vec::new();
    if let Reply::Compiled { mjb_bytes, .. } = &reply {
        if *mjb_bytes > memory_bytes {
            return Err(ReplyError::Garbled);
        }
        mjb = vec![0u8; *mjb_bytes as usize];
        stdout.read_exact(&mut mjb).map_err(|_| ReplyError::Garbled)?;
    }
    Ok((reply, mjb))
}

fn memory_limit_error(source: &str, limits: &CompileLimits, detail: &str) -> MjError {
    MjError::ResourceLimit(format!(
        "compiling model {source} needs more than its memory limit of {} bytes ({:.1} MiB; the memory a \
         session may use, serve --max-session-memory-bytes): {detail}",
        limits.memory_bytes,
        limits.memory_bytes as f64 / (1u64 << 20) as f64
    ))
}

/// Names why a child ended without a reply: the time limit, the memory limit, or a crash.
fn ended_without_reply(
    status: ExitStatus,
    timed_out: bool,
    stderr: &str,
    source: &str,
    limits: &CompileLimits,
) -> MjError {
    const SIGKILL: i32 = 9;
    const SIGXCPU: i32 = 24;
    let signal = status.signal();
    if timed_out || signal == Some(SIGXCPU) {
        return MjError::ResourceLimit(format!(
            "compiling model {source} took longer than its time limit of {} s (serve --compile-timeout-s)",
            limits.time.as_secs_f64()
        ));
    }
    let last_line = stderr.lines().last().unwrap_or("").trim();
    let lower = stderr.to_ascii_lowercase();
    if ["bad_alloc", "memory allocation", "allocate memory", "out of memory"].iter().any(|m| lower.contains(m))
        || signal == Some(SIGKILL)
    {
        return memory_limit_error(source, limits, last_line);
    }
    let how = match signal {
        Some(s) => format!("signal {s}"),
        None => format!("exit status {}", status.code().unwrap_or(-1)),
    };
    let detail = if last_line.is_empty() { String::new() } else { format!(": {last_line}") };
    MjError::Load {
        source_name: source.to_string(),
        message: format!("the model compiler process ended without a result ({how}){detail}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn replies_round_trip_through_json() {
        let r = Reply::Compiled { model_bytes: 1, data_bytes: 2, requested: (100, 500, 3), mjb_bytes: 4 };
        let text = serde_json::to_string(&r).unwrap();
        assert!(text.contains("\"outcome\":\"compiled\""), "{text}");
        assert_eq!(serde_json::from_str::<Reply>(&text).unwrap(), r);
    }

    #[test]
    fn endings_without_a_reply_name_the_limit_they_hit() {
        let limits = CompileLimits { memory_bytes: 64 << 20, time: Duration::from_secs(3) };
        let killed = ExitStatus::from_raw(9);
        let xcpu = ExitStatus::from_raw(24);
        let abort = ExitStatus::from_raw(6);
        let time = ended_without_reply(abort, true, "", "m.xml", &limits).to_string();
        assert!(time.contains("time limit of 3 s"), "{time}");
        let cpu = ended_without_reply(xcpu, false, "", "m.xml", &limits).to_string();
        assert!(cpu.contains("time limit"), "{cpu}");
        let oom =
            ended_without_reply(abort, false, "terminate called after throwing 'std::bad_alloc'", "m.xml", &limits);
        assert!(matches!(&oom, MjError::ResourceLimit(m) if m.contains("67108864 bytes")), "{oom}");
        assert!(matches!(ended_without_reply(killed, false, "", "m.xml", &limits), MjError::ResourceLimit(_)));
        let crash = ended_without_reply(ExitStatus::from_raw(11), false, "", "m.xml", &limits);
        assert!(matches!(&crash, MjError::Load { message, .. } if message.contains("signal 11")), "{crash}");
    }
}
