//! The safe layer over MuJoCo 2.2.2 — the only module of the crate that contains `unsafe`.
//!
//! * [`Model`] — a compiled `mjModel`: loaded from MJCF, mutable only while it is uniquely owned,
//!   then shared read-only (`Send + Sync`) through `Arc` by any number of [`Data`].
//! * [`Data`] — one `mjData`: owns its buffers, keeps its model alive, `Send` but not `Sync`.
//!   [`Data::step`] reports the warnings MuJoCo raised during the step, so that an env notices
//!   when MuJoCo silently reset a blown-up simulation (`mj_checkPos/Vel/Acc`).
//! * [`PhysicsState`] — a copy of one [`Data`]'s integration state (time, qpos, qvel, act, the
//!   warmstart, controls, applied forces, mocap poses, userdata): restoring it continues the run
//!   bit for bit (MuJoCo 2.2.2 has no `mj_getState`).
//! * [`Data::tune_model`] — the model parameters domain randomisation changes (masses, friction,
//!   damping, gains, gravity, timestep), on a data's own copy of its model (copy on write).
//! * [`sandbox`] — compiling untrusted MJCF in a child process under memory and time limits,
//!   handing the model back in MuJoCo's binary format (the server's way to load client models).
//! * [`render`] — offscreen frames (RGB, depth) through MuJoCo's renderer on a headless EGL
//!   context.
//! * [`allocator`] — makes the C allocator return freed `mjData` arenas to the system.
//! * [`library`] — which build of MuJoCo 2.2.2 is loaded (`official`, `debian`), and switching.
//! * [`init`] — called once before anything else (every constructor calls it too): checks the
//!   library version against the headers and installs error and warning handlers.

// The one place `unsafe` is allowed (the crate root denies it everywhere else).
#![allow(unsafe_code)]

pub mod allocator;
mod arena;
mod data;
mod error;
mod ids;
pub mod library;
mod load;
mod model;
pub mod render;
pub mod sandbox;
mod state;
mod sys;
mod tuning;

use std::ffi::{c_char, CStr};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::OnceLock;

pub use arena::ArenaUse;
pub use data::{set_step_timing, Contact, Data};
pub use error::MjError;
pub use ids::{ActuatorId, BodyId, GeomId, JointId, ObjKind, SensorId, SiteId};
pub use load::LoadOptions;
pub use model::{JointKind, Model, ModelCounts};
pub use state::PhysicsState;
pub use tuning::{BIAS_PARAMS, GAIN_PARAMS};

/// The MuJoCo version of the headers the crate was built with (`mjVERSION_HEADER`, e.g. 222).
pub const HEADER_VERSION: i32 = sys::mjVERSION_HEADER as i32;

/// Size in bytes of one `mjtNum` (MuJoCo is built in double precision).
pub const MJTNUM_BYTES: usize = std::mem::size_of::<sys::mjtNum>();

static INIT: OnceLock<Result<(), MjError>> = OnceLock::new();
static WARNING_MESSAGES: AtomicU64 = AtomicU64::new(0);

thread_local! {
    /// Warning messages MuJoCo printed on this thread; `Data::step` reads it before and after.
    static THREAD_WARNINGS: std::cell::Cell<u64> = const { std::cell::Cell::new(0) };
}

/// Checks the library version and installs the error and warning handlers, once per process.
///
/// MuJoCo's default error handler prints, waits for Enter and exits; ours logs MuJoCo's message
/// and aborts at once (MuJoCo's state is undefined after `mju_error`, so there is nothing to
/// recover). The warning handler logs each message and counts it.
///
/// # Errors
/// [`MjError::VersionMismatch`] when `mj_version()` differs from [`HEADER_VERSION`].
pub fn init() -> Result<(), MjError> {
    let outcome = INIT.get_or_init(|| {
        // SAFETY: mj_version has no preconditions; it returns a compile-time constant.
        let library = unsafe { sys::mj_version() };
        if library != HEADER_VERSION {
            return Err(MjError::VersionMismatch { library, headers: HEADER_VERSION });
        }
        check_library_file()?;
        // SAFETY: the two handler pointers are process-wide globals read by MuJoCo when it reports
        // an error or warning. They are written exactly once, here, inside OnceLock's
        // initialisation (so no other thread runs this concurrently), before any model exists,
        // hence before MuJoCo can read them. Both handlers are `extern "C"`, never unwind, and
        // only read the NUL-terminated message MuJoCo passes.
        unsafe {
            sys::mju_user_error = Some(on_mujoco_error);
            sys::mju_user_warning = Some(on_mujoco_warning);
        }
        Ok(())
    });
    outcome.clone()
}

/// The official build's file must be the official build: a file in `.mujoco/official/` whose
/// SHA-256 is not [`library::OFFICIAL_SHA256`] is refused (a partial download, another version).
fn check_library_file() -> Result<(), MjError> {
    let lib = library::loaded().map_err(MjError::Library)?;
    let official = std::fs::canonicalize(library::folder_of("official").join(library::FILE_NAME)).ok();
    if official.as_deref() == Some(lib.path.as_path()) && lib.name != "official" {
        return Err(MjError::Library(format!(
            "{} has SHA-256 {}, not the official MuJoCo 2.2.2 build's {}: run scripts/setup.sh again",
            lib.path.display(),
            lib.sha256,
            library::OFFICIAL_SHA256
        )));
    }
    Ok(())
}

/// The MuJoCo library version as a string, e.g. "2.2.2".
pub fn version_string() -> String {
    // SAFETY: mj_versionString returns a pointer to a static NUL-terminated string.
    unsafe { message_text(sys::mj_versionString()) }
}

fn thread_warning_messages() -> u64 {
    THREAD_WARNINGS.with(|c| c.get())
}

/// # Safety
/// `msg` must be null or point to a NUL-terminated string valid for the call.
unsafe fn message_text(msg: *const c_char) -> String {
    if msg.is_null() {
        return String::from("(no message)");
    }
    // SAFETY: non-null and NUL-terminated per the caller's contract.
    unsafe { CStr::from_ptr(msg) }.to_string_lossy().trim().to_string()
}

extern "C" fn on_mujoco_error(msg: *const c_char) {
    // SAFETY: MuJoCo passes a NUL-terminated message buffer that lives for the call.
    let text = unsafe { message_text(msg) };
    tracing::error!("MuJoCo fatal error: {text}");
    eprintln!("ferrogym: MuJoCo fatal error: {text} — aborting (MuJoCo cannot continue after mju_error)");
    std::process::abort();
}

extern "C" fn on_mujoco_warning(msg: *const c_char) {
    // SAFETY: as above.
    let text = unsafe { message_text(msg) };
    WARNING_MESSAGES.fetch_add(1, Ordering::Relaxed);
    THREAD_WARNINGS.with(|c| c.set(c.get() + 1));
    tracing::warn!("MuJoCo warning: {text}");
}

/// One kind of MuJoCo runtime warning (`mjtWarning`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Warning {
    /// (Near) singular inertia matrix.
    Inertia,
    /// Too many contacts for the contact buffer (`nconmax`); extra contacts were dropped.
    ContactFull,
    /// Too many constraint rows (`njmax`); extra constraints were dropped.
    ConstraintFull,
    /// Too many visual geoms (only from visualisation).
    VisualGeomFull,
    /// NaN, Inf or huge value in qpos: MuJoCo reset the data.
    BadQpos,
    /// NaN, Inf or huge value in qvel: MuJoCo reset the data.
    BadQvel,
    /// NaN, Inf or huge value in qacc: MuJoCo reset the data.
    BadQacc,
    /// NaN, Inf or huge value in ctrl: MuJoCo zeroed the controls.
    BadCtrl,
}

impl Warning {
    /// All warnings, in `mjtWarning` order.
    pub const ALL: [Warning; 8] = [
        Warning::Inertia,
        Warning::ContactFull,
        Warning::ConstraintFull,
        Warning::VisualGeomFull,
        Warning::BadQpos,
        Warning::BadQvel,
        Warning::BadQacc,
        Warning::BadCtrl,
    ];

    /// True for the warnings after which MuJoCo has reset the simulation state
    /// (`mj_checkPos`, `mj_checkVel`, `mj_checkAcc` call `mj_resetData`).
    pub fn resets_state(self) -> bool {
        matches!(self, Warning::BadQpos | Warning::BadQvel | Warning::BadQacc)
    }

    /// Short stable name, e.g. "bad_qacc".
    pub fn name(self) -> &'static str {
        match self {
            Warning::Inertia => "inertia",
            Warning::ContactFull => "contact_full",
            Warning::ConstraintFull => "constraint_full",
            Warning::VisualGeomFull => "visual_geom_full",
            Warning::BadQpos => "bad_qpos",
            Warning::BadQvel => "bad_qvel",
            Warning::BadQacc => "bad_qacc",
            Warning::BadCtrl => "bad_ctrl",
        }
    }
}

/// The set of warnings raised during one call (a bit set over [`Warning`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[must_use = "a step may have blown up and been reset by MuJoCo; check `instability()`"]
pub struct Warnings(u8);

impl Warnings {
    fn insert(&mut self, w: Warning) {
        self.0 |= 1 << (w as u8);
    }
    /// True when nothing was raised.
    pub fn is_empty(self) -> bool {
        self.0 == 0
    }
    /// True when `w` was raised.
    pub fn contains(self, w: Warning) -> bool {
        self.0 & (1 << (w as u8)) != 0
    }
    /// The raised warnings, in `mjtWarning` order.
    pub fn iter(self) -> impl Iterator<Item = Warning> {
        Warning::ALL.into_iter().filter(move |w| self.contains(*w))
    }
    /// The first raised warning after which MuJoCo reset the state, if any: the simulation blew up.
    pub fn instability(self) -> Option<Warning> {
        self.iter().find(|w| w.resets_state())
    }
}

/// Borrows `len` elements at `ptr` as a slice; an empty slice when `len` is 0.
///
/// # Safety
/// When `len > 0`, `ptr` must point to `len` initialised `T` that stay valid and unmodified
/// (except through the returned borrow) for `'a`.
unsafe fn raw_slice<'a, T>(ptr: *const T, len: usize) -> &'a [T] {
    if len == 0 || ptr.is_null() {
        &[]
    } else {
        // SAFETY: per the caller's contract.
        unsafe { std::slice::from_raw_parts(ptr, len) }
    }
}

/// Mutable counterpart of [`raw_slice`].
///
/// # Safety
/// As [`raw_slice`], and no other reference to the elements may exist for `'a`.
unsafe fn raw_slice_mut<'a, T>(ptr: *mut T, len: usize) -> &'a mut [T] {
    if len == 0 || ptr.is_null() {
        &mut []
    } else {
        // SAFETY: per the caller's contract.
        unsafe { std::slice::from_raw_parts_mut(ptr, len) }
    }
}
