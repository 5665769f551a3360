//! [`Data`]: the simulation state of one environment (`mjData`).

use std::ptr::NonNull;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use super::arena::ArenaUse;
use super::ids::{BodyId, GeomId, SiteId};
use super::{raw_slice, raw_slice_mut, sys, thread_warning_messages, MjError, Model, Warning, Warnings};

/// One detected contact, copied out of MuJoCo's contact list.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contact {
    /// Signed distance between the geoms (m); negative means penetration.
    pub dist: f64,
    /// Contact point, midway between the geoms (m, world frame).
    pub pos: [f64; 3],
    /// Contact normal, pointing from geom1 to geom2 (world frame).
    pub normal: [f64; 3],
    /// First geom.
    pub geom1: GeomId,
    /// Second geom.
    pub geom2: GeomId,
}

/// The simulation state of one environment.
///
/// Owns its `mjData` and an `Arc` of its [`Model`], so the model outlives it. `Send` (move it to
/// a worker thread) but not `Sync`: every MuJoCo call that writes the state takes `&mut self`.
pub struct Data {
    pub(super) raw: NonNull<sys::mjData>,
    pub(super) model: Arc<Model>,
    warning_totals: [u64; Warning::ALL.len()],
    warning_messages: u64,
    step_ns: u64,
}

/// Whether [`Data`]'s steps time themselves (see [`set_step_timing`]).
static STEP_TIMING: AtomicBool = AtomicBool::new(false);

/// Turns on (or off) timing of the MuJoCo calls that advance the simulation (`mj_step`,
/// `mj_step1`/`mj_step2` and the calls of [`Data::step_with_control`]) in every [`Data`] of the
/// process; [`Data::step_ns`] then accumulates their wall time. Off by default: benchmarks turn
/// it on to measure how much of a batch run is spent inside MuJoCo (two clock reads per call,
/// tens of ns beside a step's microseconds).
pub fn set_step_timing(on: bool) {
    STEP_TIMING.store(on, Ordering::Relaxed);
}

#[inline]
fn clock() -> Option<Instant> {
    STEP_TIMING.load(Ordering::Relaxed).then(Instant::now)
}

// SAFETY: an mjData is heap memory with no thread affinity; moving it to another thread is sound.
// The Arc<Model> it holds is Send + Sync. `Data` is deliberately not Sync: MuJoCo writes the
// data during step/forward, and the safe layer only calls those through `&mut self`.
unsafe impl Send for Data {}

impl Drop for Data {
    fn drop(&mut self) {
        // SAFETY: `raw` came from mj_makeData and is freed exactly once, here.
        unsafe { sys::mj_deleteData(self.raw.as_ptr()) }
    }
}

macro_rules! data_array {
    ($(#[$doc:meta])* $get:ident, $get_mut:ident, $field:ident: $ty:ty, $len:ident * $k:expr) => {
        $(#[$doc])*
        pub fn $get(&self) -> &[$ty] {
            let len = self.model.raw().$len as usize * $k;
            // SAFETY: mj_makeData allocates this array with exactly `len` elements of the model
            // this data was made from (which `self.model` keeps alive); `&self` rules out writers.
            unsafe { raw_slice(self.raw().$field, len) }
        }
        $(#[$doc])*
        pub fn $get_mut(&mut self) -> &mut [$ty] {
            let len = self.model.raw().$len as usize * $k;
            // SAFETY: as above; `&mut self` makes this the only reference into the data.
            unsafe { raw_slice_mut(self.raw().$field, len) }
        }
    };
}

macro_rules! data_array_ro {
    ($(#[$doc:meta])* $get:ident, $field:ident: $ty:ty, $len:ident * $k:expr) => {
        $(#[$doc])*
        pub fn $get(&self) -> &[$ty] {
            let len = self.model.raw().$len as usize * $k;
            // SAFETY: as in `data_array!`.
            unsafe { raw_slice(self.raw().$field, len) }
        }
    };
}

impl Data {
    /// Allocates a fresh state for `model`, at the model's reference configuration.
    ///
    /// Buffer sizes follow the model's `nconmax`/`njmax`/`nstack` as capped by
    /// [`super::LoadOptions`].
    pub fn new(model: Arc<Model>) -> Data {
        // SAFETY: the model pointer is valid (kept alive by the Arc stored alongside) and only
        // read. mj_makeData either returns a valid pointer or calls mju_error, whose handler
        // aborts the process, so a null return is not expected; it is still checked.
        let raw = unsafe { sys::mj_makeData(model.as_ptr()) };
        let raw = NonNull::new(raw).expect("mj_makeData returned null");
        let mut data = Data { raw, model, warning_totals: [0; Warning::ALL.len()], warning_messages: 0, step_ns: 0 };
        let _ = data.forward();
        data
    }

    pub(super) fn raw(&self) -> &sys::mjData {
        // SAFETY: `raw` is valid for the life of `self`.
        unsafe { self.raw.as_ref() }
    }

    pub(super) fn raw_mut(&mut self) -> &mut sys::mjData {
        // SAFETY: `&mut self` is the only reference.
        unsafe { self.raw.as_mut() }
    }

    /// The model this state belongs to.
    pub fn model(&self) -> &Arc<Model> {
        &self.model
    }

    fn warning_numbers(&self) -> [i32; Warning::ALL.len()] {
        let d = self.raw();
        std::array::from_fn(|i| d.warning[i].number)
    }

    /// Runs `call` (one or more MuJoCo calls on this data) and returns the warnings MuJoCo raised
    /// during it, adding them to the totals: the one place where warning counters are read.
    fn watch_warnings(&mut self, call: impl FnOnce(&mut Data)) -> Warnings {
        let before = self.warning_numbers();
        let messages_before = thread_warning_messages();
        call(self);
        let after = self.warning_numbers();
        let mut raised = Warnings::default();
        for (i, w) in Warning::ALL.iter().enumerate() {
            // mj_resetData clears the counters; a smaller count means "cleared, then raised".
            let new = if after[i] >= before[i] { after[i] - before[i] } else { after[i] };
            if new > 0 {
                raised.insert(*w);
                self.warning_totals[i] += new as u64;
            }
        }
        self.warning_messages += thread_warning_messages() - messages_before;
        raised
    }

    /// Advances the simulation by one timestep (`mj_step`).
    ///
    /// Returns the warnings MuJoCo raised during the step. When
    /// [`Warnings::instability`] is `Some`, MuJoCo found NaN/Inf/huge values and **reset the
    /// state to the model's reference configuration** — the caller must treat the episode as
    /// ended (ferrogym's envs truncate it with the reason).
    pub fn step(&mut self) -> Warnings {
        self.watch_warnings(|d| {
            let t = clock();
            // SAFETY: model and data are valid and belong together (the data was made from this
            // model); `&mut self` gives exclusive access to the data; the model is only read.
            unsafe { sys::mj_step(d.model.as_ptr(), d.raw.as_ptr()) };
            d.add_step_time(t);
        })
    }

    /// Nanoseconds spent inside MuJoCo's stepping calls while [`set_step_timing`] was on.
    pub fn step_ns(&self) -> u64 {
        self.step_ns
    }

    fn add_step_time(&mut self, t: Option<Instant>) {
        if let Some(t) = t {
            self.step_ns += t.elapsed().as_nanos() as u64;
        }
    }

    /// First half of a step (`mj_step1`): positions, velocities and everything that depends on
    /// them (poses, com, bias forces) for the current state. Set controls or applied forces that
    /// depend on this state, then call [`Data::step2`]. With the Euler integrator the pair equals
    /// one `mj_step`; MuJoCo falls back to Euler for RK4 models.
    pub fn step1(&mut self) -> Warnings {
        self.watch_warnings(|d| {
            let t = clock();
            // SAFETY: as in `step`.
            unsafe { sys::mj_step1(d.model.as_ptr(), d.raw.as_ptr()) };
            d.add_step_time(t);
        })
    }

    /// Second half of a step (`mj_step2`): actuation, acceleration, constraints, integration.
    pub fn step2(&mut self) -> Warnings {
        self.watch_warnings(|d| {
            let t = clock();
            // SAFETY: as in `step`.
            unsafe { sys::mj_step2(d.model.as_ptr(), d.raw.as_ptr()) };
            d.add_step_time(t);
        })
    }

    /// One timestep like `mj_step`, with a controller in the middle: `control` runs after the
    /// forward pass of the *current* state (poses, mass matrix, bias forces are current) and may
    /// set ctrl, qfrc_applied and xfrc_applied; the accelerations are then computed with them and
    /// the state integrated with the model's own integrator. For RK4 models this keeps RK4
    /// (mj_step1/mj_step2 would fall back to Euler); for Euler and implicit models it is exactly
    /// mj_step1, `control`, mj_step2. Either way it costs what one mj_step costs.
    pub fn step_with_control(&mut self, control: impl FnOnce(&mut Data)) -> Warnings {
        let rk4 = self.model.raw().opt.integrator as u32 == sys::mjtIntegrator__mjINT_RK4;
        self.watch_warnings(|data| {
            let (m, d) = (data.model.as_ptr(), data.raw.as_ptr());
            let t = clock();
            // SAFETY: as in `step`: model and data belong together, the data is exclusively borrowed
            // and the model only read. For RK4 these are the first calls mj_step makes, in its
            // order (mj_forward split at the acceleration stage).
            unsafe {
                if rk4 {
                    // mj_forward's position and velocity stages only (its order, sensors and
                    // energy included): the acceleration stage runs once, below, after `control`.
                    // Running it here too (a whole mj_forward) cost one constraint solve more per
                    // RK4 step and changed nothing: it writes no state the second one reads.
                    sys::mj_checkPos(m, d);
                    sys::mj_checkVel(m, d);
                    sys::mj_fwdPosition(m, d);
                    sys::mj_sensorPos(m, d);
                    sys::mj_energyPos(m, d);
                    sys::mj_fwdVelocity(m, d);
                    sys::mj_sensorVel(m, d);
                    sys::mj_energyVel(m, d);
                } else {
                    sys::mj_step1(m, d);
                }
            }
            data.add_step_time(t);
            control(data);
            let (m, d) = (data.model.as_ptr(), data.raw.as_ptr());
            let t = clock();
            // SAFETY: as above. mj_forwardSkip(.., mjSTAGE_VEL, ..) redoes only the acceleration
            // stage, which reads the controls and applied forces `control` may have changed.
            unsafe {
                if rk4 {
                    sys::mj_forwardSkip(m, d, sys::mjtStage__mjSTAGE_VEL as i32, 0);
                    sys::mj_checkAcc(m, d);
                    sys::mj_RungeKutta(m, d, 4);
                } else {
                    sys::mj_step2(m, d);
                }
            }
            data.add_step_time(t);
        })
    }

    /// Recomputes all derived quantities (positions, velocities, forces) without advancing time
    /// (`mj_forward`). Returns the warnings raised.
    pub fn forward(&mut self) -> Warnings {
        self.watch_warnings(|d| {
            // SAFETY: as in `step`.
            unsafe { sys::mj_forward(d.model.as_ptr(), d.raw.as_ptr()) };
        })
    }

    /// Recomputes body, geom and site poses (xpos, xquat, xmat, xipos, site_xpos, …) from the
    /// current qpos (`mj_kinematics`). After [`Data::step`] those poses still describe the state
    /// at the start of the step; call this to make them match qpos again.
    pub fn kinematics(&mut self) {
        // SAFETY: as in `step`.
        unsafe { sys::mj_kinematics(self.model.as_ptr(), self.raw.as_ptr()) };
    }

    /// Resets the state to the model's reference configuration (`mj_resetData`) and recomputes
    /// derived quantities. Cumulative warning totals kept by this wrapper are not cleared.
    pub fn reset(&mut self) {
        // SAFETY: as in `step`.
        unsafe { sys::mj_resetData(self.model.as_ptr(), self.raw.as_ptr()) };
        let _ = self.forward();
    }

    /// Normalises the quaternions of free and ball joints in qpos (`mj_normalizeQuat`).
    pub fn normalize_quaternions(&mut self) {
        let qpos = self.raw().qpos;
        // SAFETY: qpos has nq elements of this model; exclusive access via `&mut self`.
        unsafe { sys::mj_normalizeQuat(self.model.as_ptr(), qpos) };
    }

    /// Simulation time (s).
    pub fn time(&self) -> f64 {
        self.raw().time
    }
    /// Sets the simulation time (s).
    pub fn set_time(&mut self, t: f64) {
        self.raw_mut().time = t;
    }

    /// How often `w` was raised on this data since it was made (survives [`Data::reset`]).
    pub fn warning_total(&self, w: Warning) -> u64 {
        self.warning_totals[w as usize]
    }
    /// Warning messages MuJoCo printed while stepping this data (it prints the first of each
    /// kind per data; the totals above count every occurrence).
    pub fn warning_messages(&self) -> u64 {
        self.warning_messages
    }

    /// Bytes MuJoCo reserved for this data: main buffer plus stack.
    pub fn reserved_bytes(&self) -> usize {
        let d = self.raw();
        d.nbuffer as usize + d.nstack as usize * super::MJTNUM_BYTES
    }

    /// The most of its arena this data has used since it was made: MuJoCo's `maxuse_stack`
    /// (mjtNums), `maxuse_con` (contacts) and `maxuse_efc` (constraint rows), to set against the
    /// model's `nstack`, `nconmax` and `njmax`.
    pub fn peak_use(&self) -> ArenaUse {
        let d = self.raw();
        ArenaUse {
            stack: d.maxuse_stack.max(0) as usize,
            contacts: d.maxuse_con.max(0) as usize,
            constraint_rows: d.maxuse_efc.max(0) as usize,
        }
    }

    /// Number of contacts found by the last step/forward.
    pub fn ncon(&self) -> usize {
        self.raw().ncon.max(0) as usize
    }
    /// Number of scalar constraints in the last step/forward.
    pub fn nefc(&self) -> usize {
        self.raw().nefc.max(0) as usize
    }

    /// The contacts found by the last step/forward.
    pub fn contacts(&self) -> impl Iterator<Item = Contact> + '_ {
        // SAFETY: `contact` holds nconmax entries of which the first `ncon` (≤ nconmax) are
        // filled by the last collision pass; borrowed immutably with `&self`.
        let list = unsafe { raw_slice(self.raw().contact, self.ncon()) };
        list.iter().map(|c| Contact {
            dist: c.dist,
            pos: c.pos,
            normal: [c.frame[0], c.frame[1], c.frame[2]],
            geom1: GeomId(c.geom1 as usize),
            geom2: GeomId(c.geom2 as usize),
        })
    }

    data_array!(
        /// Generalised positions (nq).
        qpos, qpos_mut, qpos: f64, nq * 1);
    data_array!(
        /// Generalised velocities (nv).
        qvel, qvel_mut, qvel: f64, nv * 1);
    data_array!(
        /// Generalised accelerations from the last step/forward (nv).
        qacc, qacc_mut, qacc: f64, nv * 1);
    data_array!(
        /// The constraint solver's warm start: the accelerations it starts from (nv).
        qacc_warmstart, qacc_warmstart_mut, qacc_warmstart: f64, nv * 1);
    data_array!(
        /// Actuator controls (nu).
        ctrl, ctrl_mut, ctrl: f64, nu * 1);
    data_array!(
        /// Applied generalised forces (nv).
        qfrc_applied, qfrc_applied_mut, qfrc_applied: f64, nv * 1);
    data_array!(
        /// Applied Cartesian force and torque per body, world frame, at the body's CoM (nbody × 6).
        xfrc_applied, xfrc_applied_mut, xfrc_applied: f64, nbody * 6);
    data_array_ro!(
        /// Bias forces C(q, q̇)·q̇ + G(q): Coriolis, centrifugal, gravity (nv).
        qfrc_bias, qfrc_bias: f64, nv * 1);
    data_array_ro!(
        /// Body frame positions, world frame (nbody × 3).
        xpos, xpos: f64, nbody * 3);
    data_array_ro!(
        /// Body frame orientations as quaternions w, x, y, z (nbody × 4).
        xquat, xquat: f64, nbody * 4);
    data_array_ro!(
        /// Body frame orientations as row-major 3×3 matrices (nbody × 9).
        xmat, xmat: f64, nbody * 9);
    data_array_ro!(
        /// Body centre-of-mass positions, world frame (nbody × 3).
        xipos, xipos: f64, nbody * 3);
    data_array_ro!(
        /// Body inertia-frame orientations (principal axes of `body_inertia`) as row-major 3×3
        /// matrices, world frame (nbody × 9).
        ximat, ximat: f64, nbody * 9);
    data_array_ro!(
        /// Actuator forces from the last step/forward: gain·ctrl for motors, ctrl clamped to the
        /// ctrlrange of ctrl-limited actuators (nu).
        actuator_force, actuator_force: f64, nu * 1);
    data_array_ro!(
        /// Generalised forces of the actuators, Σ gear·actuator_force per dof (nv).
        qfrc_actuator, qfrc_actuator: f64, nv * 1);
    data_array_ro!(
        /// Joint anchor positions, world frame (njnt × 3).
        xanchor, xanchor: f64, njnt * 3);
    data_array_ro!(
        /// Joint axes, world frame (njnt × 3).
        xaxis, xaxis: f64, njnt * 3);
    data_array_ro!(
        /// Centre of mass of the subtree rooted at each body, world frame (nbody × 3).
        subtree_com, subtree_com: f64, nbody * 3);
    data_array_ro!(
        /// Site positions, world frame (nsite × 3).
        site_xpos, site_xpos: f64, nsite * 3);
    data_array_ro!(
        /// Site orientations as row-major 3×3 matrices (nsite × 9).
        site_xmat, site_xmat: f64, nsite * 9);
    data_array_ro!(
        /// Sensor outputs (nsensordata).
        sensordata, sensordata: f64, nsensordata * 1);

    /// Position of a body frame (m, world).
    pub fn body_pos(&self, b: BodyId) -> [f64; 3] {
        let p = &self.xpos()[3 * b.0..3 * b.0 + 3];
        [p[0], p[1], p[2]]
    }
    /// Position of a site (m, world).
    pub fn site_pos(&self, s: SiteId) -> [f64; 3] {
        let p = &self.site_xpos()[3 * s.0..3 * s.0 + 3];
        [p[0], p[1], p[2]]
    }

    fn check_len(what: &'static str, buf: &[f64], expected: usize) -> Result<(), MjError> {
        if buf.len() == expected {
            Ok(())
        } else {
            Err(MjError::Length { what, expected, got: buf.len() })
        }
    }

    /// Writes the full (dense, row-major) joint-space mass matrix M(q) into `out` (nv × nv),
    /// from the factor computed by the last step/forward (`mj_fullM`).
    ///
    /// # Errors
    /// [`MjError::Length`] when `out` is not nv² long.
    pub fn full_mass_matrix(&self, out: &mut [f64]) -> Result<(), MjError> {
        let nv = self.model.nv();
        Self::check_len("mass matrix", out, nv * nv)?;
        // SAFETY: `out` has nv² elements as mj_fullM writes; qM is the model-sized sparse inertia
        // of this data; the model and data are only read.
        unsafe { sys::mj_fullM(self.model.as_ptr(), out.as_mut_ptr(), self.raw().qM) };
        Ok(())
    }

    /// Translational (`jacp`) and rotational (`jacr`) Jacobians of a body frame, each 3 × nv
    /// row-major (`mj_jacBody`).
    ///
    /// # Errors
    /// [`MjError::Length`] when a buffer is not 3·nv long.
    pub fn jac_body(&self, b: BodyId, jacp: &mut [f64], jacr: &mut [f64]) -> Result<(), MjError> {
        let nv = self.model.nv();
        Self::check_len("jacp", jacp, 3 * nv)?;
        Self::check_len("jacr", jacr, 3 * nv)?;
        assert!(b.0 < self.model.nbody(), "body id from another model");
        // SAFETY: both buffers hold 3·nv values; the id is in range (checked above); mj_jacBody
        // only reads model and data (it takes them as const).
        unsafe {
            sys::mj_jacBody(self.model.as_ptr(), self.raw.as_ptr(), jacp.as_mut_ptr(), jacr.as_mut_ptr(), b.0 as i32)
        };
        Ok(())
    }

    /// Jacobians of a site, each 3 × nv row-major (`mj_jacSite`).
    ///
    /// # Errors
    /// [`MjError::Length`] when a buffer is not 3·nv long.
    pub fn jac_site(&self, s: SiteId, jacp: &mut [f64], jacr: &mut [f64]) -> Result<(), MjError> {
        let nv = self.model.nv();
        Self::check_len("jacp", jacp, 3 * nv)?;
        Self::check_len("jacr", jacr, 3 * nv)?;
        assert!(s.0 < self.model.nsite(), "site id from another model");
        // SAFETY: as in `jac_body`.
        unsafe {
            sys::mj_jacSite(self.model.as_ptr(), self.raw.as_ptr(), jacp.as_mut_ptr(), jacr.as_mut_ptr(), s.0 as i32)
        };
        Ok(())
    }

    /// Copies the full state of `other` (same model) into `self` (`mj_copyData`).
    ///
    /// # Errors
    /// [`MjError::Invalid`] when the two belong to different models.
    pub fn copy_from(&mut self, other: &Data) -> Result<(), MjError> {
        if !Arc::ptr_eq(&self.model, &other.model) {
            return Err(MjError::Invalid("copy_from needs two data of the same model".into()));
        }
        // SAFETY: both data were made from the same model, so their buffers have identical
        // sizes; `other` is only read and `self` is exclusively borrowed.
        unsafe { sys::mj_copyData(self.raw.as_ptr(), self.model.as_ptr(), other.raw.as_ptr()) };
        Ok(())
    }
}
