//! The child side of a sandboxed compile: `ferrogym compile-model` (hidden), run by
//! [`super::Compiler`]. It reads one [`Request`] on stdin, limits itself, compiles, and writes
//! one [`Reply`] line (and the MJB) to stdout. It is single-threaded, which is what makes it safe
//! to replace MuJoCo's process-wide error handler and allocator here.

use std::ffi::{c_char, c_void};
use std::io::{Read, Write};
use std::sync::atomic::{AtomicU64, AtomicU8, Ordering};

use super::super::{init, message_text, sys, LoadOptions, MjError, Model};
use super::{Reply, Request, READY};

/// What the child is doing, for the error handler: compiling, measuring one mjData, saving.
static PHASE: AtomicU8 = AtomicU8::new(PHASE_COMPILE);
const PHASE_COMPILE: u8 = 0;
const PHASE_MEASURE: u8 = 1;
const PHASE_SAVE: u8 = 2;
/// The size of the last allocation MuJoCo asked for that failed (0: none).
static FAILED_BYTES: AtomicU64 = AtomicU64::new(0);
/// Bytes MuJoCo asked for while measuring one mjData (the struct, its buffer, its stack).
static MEASURED_BYTES: AtomicU64 = AtomicU64::new(0);
/// The compiled model's size, for a reply written from the error handler.
static MODEL_BYTES: AtomicU64 = AtomicU64::new(0);

/// Runs one compile as the child process, then ends the process at once (exit status 0 whenever
/// a reply was written; the reply says how the compile went). It never returns: ending with
/// `_exit` skips the static destructors of the libraries the binary links (libtorch's take a
/// tenth of a second), which the parent would otherwise wait for.
pub fn child_main() -> ! {
    let code = compile_one();
    // SAFETY: _exit ends the process; stdout was flushed by `reply`, nothing else is pending.
    unsafe { libc::_exit(code) }
}

fn compile_one() -> i32 {
    // Started (the binary's libraries loaded): from here on the compile's time limit runs.
    {
        let mut out = std::io::stdout().lock();
        if out.write_all(READY).and_then(|()| out.flush()).is_err() {
            return 0; // nobody listens
        }
    }
    let mut text = String::new();
    if std::io::stdin().take(1 << 20).read_to_string(&mut text).is_err() {
        return 2;
    }
    if text.trim().is_empty() {
        return 0; // a spare whose server went away before using it
    }
    let request: Request = match serde_json::from_str(&text) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("ferrogym compile-model: bad request: {e}");
            return 2;
        }
    };
    if let Err(e) = init() {
        reply(&Reply::Fatal { message: e.to_string() }, &[]);
        return 0;
    }
    limit_self(request.memory_bytes, request.cpu_seconds);
    install_handlers();

    let options = LoadOptions { max_nconmax: request.max_nconmax, max_njmax: request.max_njmax };
    let model = match Model::from_xml(&request.path, &options) {
        Ok(m) => m,
        Err(e) => {
            let message = match e {
                MjError::Load { message, .. } => message,
                other => other.to_string(),
            };
            // The compiler turns MuJoCo's own errors into messages ("engine error: Could not
            // allocate memory", e.g. for the mjData it makes to finish the model): an allocation
            // that failed is the memory limit, not a bad model.
            let failed = FAILED_BYTES.load(Ordering::SeqCst);
            let r =
                if failed > 0 { Reply::OutOfMemory { bytes: failed, message } } else { Reply::Rejected { message } };
            return reply(&r, &[]);
        }
    };
    // The XML compiler's copy of the model (kept for mj_saveLastXML) is not needed any more.
    super::super::load::free_last_xml();
    let model_bytes = model.bytes() as u64;
    MODEL_BYTES.store(model_bytes, Ordering::SeqCst);

    PHASE.store(PHASE_MEASURE, Ordering::SeqCst);
    let data_bytes = model.data_bytes() as u64;
    PHASE.store(PHASE_SAVE, Ordering::SeqCst);
    let mjb = match model.to_mjb() {
        Ok(b) => b,
        Err(e) => return reply(&Reply::Fatal { message: e.to_string() }, &[]),
    };
    let compiled =
        Reply::Compiled { model_bytes, data_bytes, requested: model.requested_sizes(), mjb_bytes: mjb.len() as u64 };
    reply(&compiled, &mjb)
}

/// Writes the reply line and `mjb` to stdout; returns the exit status 0.
fn reply(reply: &Reply, mjb: &[u8]) -> i32 {
    let mut out = std::io::stdout().lock();
    let line = serde_json::to_string(reply).expect("replies serialise");
    let _ = writeln!(out, "{line}").and_then(|()| out.write_all(mjb)).and_then(|()| out.flush());
    0
}

/// Address space: what is mapped now plus `memory_bytes`; CPU time: what was used so far plus
/// `cpu_seconds` (SIGXCPU then, SIGKILL a second later); no core dumps (a killed child must not
/// write gigabytes to disk); and the OOM killer's first pick should memory run out anyway.
fn limit_self(memory_bytes: u64, cpu_seconds: u64) {
    let mapped = std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            let line = s.lines().find(|l| l.starts_with("VmSize:"))?.to_string();
            line.split_whitespace().nth(1)?.parse::<u64>().ok()
        })
        .map_or(0, |kb| kb * 1024);
    let address_space = mapped.saturating_add(memory_bytes);
    // SAFETY: getrusage writes one rusage into the zeroed struct we own.
    let used = unsafe {
        let mut usage: libc::rusage = std::mem::zeroed();
        libc::getrusage(libc::RUSAGE_SELF, &mut usage);
        (usage.ru_utime.tv_sec + usage.ru_stime.tv_sec + 1).max(0) as u64
    };
    let cpu = used.saturating_add(cpu_seconds);
    for (resource, soft, hard) in
        [(libc::RLIMIT_AS, address_space, address_space), (libc::RLIMIT_CPU, cpu, cpu + 1), (libc::RLIMIT_CORE, 0, 0)]
    {
        let limit = libc::rlimit { rlim_cur: soft as libc::rlim_t, rlim_max: hard as libc::rlim_t };
        // SAFETY: setrlimit reads the rlimit struct we pass; lowering our own limits needs no
        // privilege and affects only this process.
        if unsafe { libc::setrlimit(resource, &limit) } != 0 {
            eprintln!("ferrogym compile-model: setrlimit failed: {}", std::io::Error::last_os_error());
        }
    }
    let _ = std::fs::write("/proc/self/oom_score_adj", "1000");
}

/// Replaces MuJoCo's error and warning handlers and its allocator with the child's own.
fn install_handlers() {
    // SAFETY: the four hooks are process-wide globals MuJoCo reads when it allocates or reports.
    // This process is single-threaded and no MuJoCo object exists yet (init() allocated none),
    // so nothing reads them while they change, and no block allocated by MuJoCo's default
    // allocator is freed through ours. The hooks are `extern "C"` and never unwind.
    unsafe {
        sys::mju_user_error = Some(on_error);
        sys::mju_user_warning = Some(on_warning);
        sys::mju_user_malloc = Some(allocate);
        sys::mju_user_free = Some(free);
    }
}

/// MuJoCo's allocations, as its own allocator makes them (64-byte aligned: MuJoCo lays out its
/// model and data buffers assuming that alignment), noting the sizes asked for.
extern "C" fn allocate(bytes: usize) -> *mut c_void {
    if PHASE.load(Ordering::SeqCst) == PHASE_MEASURE {
        MEASURED_BYTES.fetch_add(bytes as u64, Ordering::SeqCst);
    }
    let mut p: *mut c_void = std::ptr::null_mut();
    // SAFETY: posix_memalign writes one pointer into `p`; 64 is a power of two and a multiple of
    // the pointer size. A failure leaves `p` null, which MuJoCo turns into mju_error (below).
    if unsafe { libc::posix_memalign(&mut p, 64, bytes) } != 0 {
        p = std::ptr::null_mut();
    }
    if p.is_null() {
        FAILED_BYTES.store(bytes as u64, Ordering::SeqCst);
    }
    p
}

extern "C" fn free(p: *mut c_void) {
    // SAFETY: every block MuJoCo frees here came from `allocate` (see install_handlers).
    unsafe { libc::free(p) }
}

/// A MuJoCo fatal error: reply with what happened and leave at once (MuJoCo cannot go on).
extern "C" fn on_error(msg: *const c_char) {
    // SAFETY: MuJoCo passes a NUL-terminated message that lives for the call.
    let message = unsafe { message_text(msg) };
    let failed = FAILED_BYTES.load(Ordering::SeqCst);
    let r = match (PHASE.load(Ordering::SeqCst), failed) {
        (PHASE_MEASURE, f) if f > 0 => Reply::DataTooLarge {
            model_bytes: MODEL_BYTES.load(Ordering::SeqCst),
            data_bytes_at_least: MEASURED_BYTES
                .load(Ordering::SeqCst)
                .saturating_sub(std::mem::size_of::<sys::mjData>() as u64),
        },
        (_, f) if f > 0 => Reply::OutOfMemory { bytes: f, message },
        _ => Reply::Fatal { message },
    };
    reply(&r, &[]);
    // SAFETY: _exit ends the process without running destructors, which could touch MuJoCo's
    // state after the error.
    unsafe { libc::_exit(0) }
}

/// Compile warnings are not the parent's business; the reply says what matters.
extern "C" fn on_warning(_msg: *const c_char) {}
