//! [`Model`]: a compiled MuJoCo model, shared read-only once built.

use std::ffi::CString;
use std::ptr::NonNull;
use std::sync::OnceLock;

use super::ids::{ActuatorId, BodyId, GeomId, JointId, ObjKind, SensorId, SiteId};
use super::{raw_slice, raw_slice_mut, sys, MjError};

/// The kind of a joint (`mjtJoint`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    /// 6-dof free joint (7 qpos).
    Free,
    /// 3-dof ball joint (4 qpos).
    Ball,
    /// 1-dof translation.
    Slide,
    /// 1-dof rotation.
    Hinge,
}

/// How many objects of each kind a model has.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub struct ModelCounts {
    /// Generalised coordinates.
    pub nq: usize,
    /// Degrees of freedom.
    pub nv: usize,
    /// Actuators.
    pub nu: usize,
    /// Activation states.
    pub na: usize,
    /// Bodies, including the world body.
    pub nbody: usize,
    /// Joints.
    pub njnt: usize,
    /// Geoms.
    pub ngeom: usize,
    /// Sites.
    pub nsite: usize,
    /// Meshes.
    pub nmesh: usize,
    /// Sensor outputs (scalars).
    pub nsensordata: usize,
    /// Contact buffer size in effect.
    pub nconmax: usize,
    /// Constraint buffer size in effect.
    pub njmax: usize,
    /// Stack size in effect (mjtNums).
    pub nstack: usize,
}

/// A compiled MuJoCo model (`mjModel`).
///
/// Build it, adjust it through the `&mut self` methods while you own it alone, then put it in an
/// `Arc` and hand it to as many [`super::Data`] as you like: every `&self` method and every
/// MuJoCo routine the safe layer calls with it only reads it.
pub struct Model {
    pub(super) raw: NonNull<sys::mjModel>,
    pub(super) source: String,
    pub(super) requested: (i32, i32, i32),
    /// Bytes one `mjData` of this model reserves, measured once (see [`Model::data_bytes`]).
    pub(super) data_bytes: OnceLock<usize>,
}

// SAFETY: an mjModel is a self-contained block of heap memory with no thread affinity. Shared
// access (`&Model`) only reads it: the safe layer passes it to MuJoCo as `const mjModel*`, which
// MuJoCo's simulation routines never write, so concurrent readers on many threads are sound.
// Writes need `&mut Model`, which the borrow checker makes exclusive (and impossible once the
// model sits in a shared `Arc`).
unsafe impl Send for Model {}
// SAFETY: see `Send` above — `&Model` gives read-only access only.
unsafe impl Sync for Model {}

impl Drop for Model {
    fn drop(&mut self) {
        // SAFETY: `raw` came from mj_loadXML or mj_loadModel, is non-null and is freed exactly
        // once, here.
        unsafe { sys::mj_deleteModel(self.raw.as_ptr()) }
    }
}

impl std::fmt::Debug for Model {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Model").field("source", &self.source).field("counts", &self.counts()).finish()
    }
}

macro_rules! model_array {
    ($(#[$doc:meta])* $get:ident, $field:ident: $ty:ty, $len:ident * $k:expr) => {
        $(#[$doc])*
        pub fn $get(&self) -> &[$ty] {
            let m = self.raw();
            // SAFETY: MuJoCo allocates this array with exactly `$len * $k` elements when it
            // compiles the model; it lives as long as the model and `&self` rules out writers.
            unsafe { raw_slice(m.$field, m.$len as usize * $k) }
        }
    };
}

macro_rules! model_array_mut {
    ($(#[$doc:meta])* $get:ident, $field:ident: $ty:ty, $len:ident * $k:expr) => {
        $(#[$doc])*
        pub fn $get(&mut self) -> &mut [$ty] {
            let m = self.raw();
            // SAFETY: as for the read accessor; `&mut self` makes this the only reference.
            unsafe { raw_slice_mut(m.$field, m.$len as usize * $k) }
        }
    };
}

impl Model {
    /// Wraps a model MuJoCo just compiled from `source`, which asked for `requested`
    /// (nconmax, njmax, nstack) before any caps.
    ///
    /// # Safety
    /// `raw` must come from `mj_loadXML` or `mj_loadModel` and be owned by no one else: the Model
    /// frees it.
    pub(super) unsafe fn from_raw(raw: NonNull<sys::mjModel>, source: String, requested: (i32, i32, i32)) -> Model {
        Model { raw, source, requested, data_bytes: OnceLock::new() }
    }

    pub(super) fn raw(&self) -> &sys::mjModel {
        // SAFETY: `raw` is valid for the life of `self`; shared access only reads.
        unsafe { self.raw.as_ref() }
    }

    pub(super) fn raw_mut(&mut self) -> &mut sys::mjModel {
        // A writer may change the buffer sizes: measure the mjData again when next asked.
        self.data_bytes = OnceLock::new();
        // SAFETY: `&mut self` is the only reference to the model.
        unsafe { self.raw.as_mut() }
    }

    pub(super) fn as_ptr(&self) -> *const sys::mjModel {
        self.raw.as_ptr()
    }

    /// Where the model came from (a path, or `<string>`).
    pub fn source(&self) -> &str {
        &self.source
    }

    /// `(nconmax, njmax, nstack)` the model asked for before [`LoadOptions`] capped them.
    pub fn requested_sizes(&self) -> (i32, i32, i32) {
        self.requested
    }

    /// Bytes the model itself occupies (the `mjModel` struct and its buffer).
    pub fn bytes(&self) -> usize {
        std::mem::size_of::<sys::mjModel>() + self.raw().nbuffer.max(0) as usize
    }

    /// Bytes each [`super::Data`] of this model reserves: its main buffer plus its stack, as
    /// [`super::Data::reserved_bytes`] reports. Measured the first time it is asked by making
    /// one `mjData` and deleting it again (MuJoCo 2.2.2 has no function that only computes the
    /// size), unless the model came from a compile in a child process, which measured it there.
    pub fn data_bytes(&self) -> usize {
        *self.data_bytes.get_or_init(|| {
            // SAFETY: the model is valid and only read; mj_makeData returns a valid pointer or
            // calls mju_error (whose handler does not return), and the data is deleted at once.
            unsafe {
                let d = sys::mj_makeData(self.as_ptr());
                assert!(!d.is_null(), "mj_makeData returned null");
                let bytes = (*d).nbuffer.max(0) as usize + (*d).nstack.max(0) as usize * super::MJTNUM_BYTES;
                sys::mj_deleteData(d);
                bytes
            }
        })
    }

    /// Records what [`Model::data_bytes`] returns, measured elsewhere (in a compile child).
    pub(super) fn set_data_bytes(&self, bytes: usize) {
        let _ = self.data_bytes.set(bytes);
    }

    /// Object counts and buffer sizes.
    pub fn counts(&self) -> ModelCounts {
        let m = self.raw();
        ModelCounts {
            nq: m.nq as usize,
            nv: m.nv as usize,
            nu: m.nu as usize,
            na: m.na as usize,
            nbody: m.nbody as usize,
            njnt: m.njnt as usize,
            ngeom: m.ngeom as usize,
            nsite: m.nsite as usize,
            nmesh: m.nmesh as usize,
            nsensordata: m.nsensordata as usize,
            nconmax: m.nconmax as usize,
            njmax: m.njmax as usize,
            nstack: m.nstack as usize,
        }
    }

    /// Number of generalised coordinates.
    pub fn nq(&self) -> usize {
        self.raw().nq as usize
    }
    /// Number of degrees of freedom.
    pub fn nv(&self) -> usize {
        self.raw().nv as usize
    }
    /// Number of actuators.
    pub fn nu(&self) -> usize {
        self.raw().nu as usize
    }
    /// Number of bodies (including the world).
    pub fn nbody(&self) -> usize {
        self.raw().nbody as usize
    }
    /// Number of joints.
    pub fn njnt(&self) -> usize {
        self.raw().njnt as usize
    }
    /// Number of geoms.
    pub fn ngeom(&self) -> usize {
        self.raw().ngeom as usize
    }
    /// Number of sites.
    pub fn nsite(&self) -> usize {
        self.raw().nsite as usize
    }
    /// Physics timestep (s).
    pub fn timestep(&self) -> f64 {
        self.raw().opt.timestep
    }
    /// Gravity (m/s², world frame).
    pub fn gravity(&self) -> [f64; 3] {
        self.raw().opt.gravity
    }

    fn lookup(&self, kind: ObjKind, name: &str) -> Result<usize, MjError> {
        let unknown = || MjError::UnknownName { kind: kind.name(), name: name.to_string() };
        let c_name = CString::new(name).map_err(|_| unknown())?;
        // SAFETY: the model pointer is valid and only read; `c_name` is NUL-terminated.
        let id = unsafe { sys::mj_name2id(self.as_ptr(), kind.raw() as i32, c_name.as_ptr()) };
        usize::try_from(id).map_err(|_| unknown())
    }

    /// Looks up a body by name.
    ///
    /// # Errors
    /// [`MjError::UnknownName`] when the model has no such body.
    pub fn body(&self, name: &str) -> Result<BodyId, MjError> {
        self.lookup(ObjKind::Body, name).map(BodyId)
    }
    /// Looks up a joint by name.
    ///
    /// # Errors
    /// [`MjError::UnknownName`] when the model has no such joint.
    pub fn joint(&self, name: &str) -> Result<JointId, MjError> {
        self.lookup(ObjKind::Joint, name).map(JointId)
    }
    /// Looks up a geom by name.
    ///
    /// # Errors
    /// [`MjError::UnknownName`] when the model has no such geom.
    pub fn geom(&self, name: &str) -> Result<GeomId, MjError> {
        self.lookup(ObjKind::Geom, name).map(GeomId)
    }
    /// Looks up a site by name.
    ///
    /// # Errors
    /// [`MjError::UnknownName`] when the model has no such site.
    pub fn site(&self, name: &str) -> Result<SiteId, MjError> {
        self.lookup(ObjKind::Site, name).map(SiteId)
    }
    /// Looks up an actuator by name.
    ///
    /// # Errors
    /// [`MjError::UnknownName`] when the model has no such actuator.
    pub fn actuator(&self, name: &str) -> Result<ActuatorId, MjError> {
        self.lookup(ObjKind::Actuator, name).map(ActuatorId)
    }
    /// Looks up a sensor by name.
    ///
    /// # Errors
    /// [`MjError::UnknownName`] when the model has no such sensor.
    pub fn sensor(&self, name: &str) -> Result<SensorId, MjError> {
        self.lookup(ObjKind::Sensor, name).map(SensorId)
    }
    /// All bodies, world body (0) first.
    pub fn bodies(&self) -> impl Iterator<Item = BodyId> {
        (0..self.nbody()).map(BodyId)
    }
    /// All actuators.
    pub fn actuators(&self) -> impl Iterator<Item = ActuatorId> {
        (0..self.nu()).map(ActuatorId)
    }
    /// All joints.
    pub fn joints(&self) -> impl Iterator<Item = JointId> {
        (0..self.njnt()).map(JointId)
    }

    /// Control range `(low, high)` of an actuator, or `None` when it is not ctrl-limited.
    pub fn actuator_ctrlrange(&self, a: ActuatorId) -> Option<(f64, f64)> {
        let limited = self.actuator_ctrllimited()[a.0] != 0;
        let r = &self.actuator_ctrlrange_all()[2 * a.0..2 * a.0 + 2];
        limited.then_some((r[0], r[1]))
    }
    /// Position range `(low, high)` of a joint (rad or m), or `None` when it is unlimited.
    pub fn joint_range(&self, j: JointId) -> Option<(f64, f64)> {
        let limited = self.jnt_limited()[j.0] != 0;
        let r = &self.jnt_range()[2 * j.0..2 * j.0 + 2];
        limited.then_some((r[0], r[1]))
    }
    /// Address of a joint's first coordinate in qpos.
    pub fn joint_qposadr(&self, j: JointId) -> usize {
        self.jnt_qposadr()[j.0] as usize
    }
    /// Address of a joint's first degree of freedom in qvel.
    pub fn joint_dofadr(&self, j: JointId) -> usize {
        self.jnt_dofadr()[j.0] as usize
    }
    /// The kind of a joint.
    pub fn joint_kind(&self, j: JointId) -> JointKind {
        match self.jnt_type()[j.0] as u32 {
            sys::mjtJoint__mjJNT_FREE => JointKind::Free,
            sys::mjtJoint__mjJNT_BALL => JointKind::Ball,
            sys::mjtJoint__mjJNT_SLIDE => JointKind::Slide,
            _ => JointKind::Hinge,
        }
    }
    /// The body a joint moves.
    pub fn joint_body(&self, j: JointId) -> BodyId {
        BodyId(self.jnt_bodyid()[j.0] as usize)
    }
    /// The joint an actuator drives, when its transmission is a joint (`mjTRN_JOINT` or
    /// `mjTRN_JOINTINPARENT`); `None` for tendon, slider-crank, site and body transmissions.
    pub fn actuator_joint(&self, a: ActuatorId) -> Option<JointId> {
        let kind = self.actuator_trntype()[a.0] as u32;
        let joint = kind == sys::mjtTrn__mjTRN_JOINT || kind == sys::mjtTrn__mjTRN_JOINTINPARENT;
        joint.then(|| JointId(self.actuator_trnid()[2 * a.0] as usize))
    }
    /// A joint's name in the model, or `None` when it has none.
    pub fn joint_name(&self, j: JointId) -> Option<String> {
        assert!(j.0 < self.njnt(), "joint {} out of range", j.0);
        // SAFETY: the model pointer is valid and only read; the id is in range (checked above).
        // mj_id2name returns NULL or a pointer to a NUL-terminated string inside the model's
        // `names` block, which lives as long as `self`; it is copied out before `self` is released.
        unsafe {
            let p = sys::mj_id2name(self.as_ptr(), ObjKind::Joint.raw() as i32, j.0 as i32);
            let name = (!p.is_null()).then(|| std::ffi::CStr::from_ptr(p).to_string_lossy().into_owned());
            name.filter(|n| !n.is_empty())
        }
    }
    /// Names of the model's cameras in index order ("camera{i}" for an unnamed one).
    pub fn camera_names(&self) -> Vec<String> {
        let ncam = self.raw().ncam.max(0) as usize;
        (0..ncam)
            .map(|i| {
                // SAFETY: the model pointer is valid and only read; i < ncam. mj_id2name returns NULL
                // or a NUL-terminated string inside the model's names block, copied out at once.
                let name = unsafe {
                    let p = sys::mj_id2name(self.as_ptr(), sys::mjtObj__mjOBJ_CAMERA as i32, i as i32);
                    (!p.is_null()).then(|| std::ffi::CStr::from_ptr(p).to_string_lossy().into_owned())
                };
                name.filter(|n| !n.is_empty()).unwrap_or_else(|| format!("camera{i}"))
            })
            .collect()
    }
    /// The model's extent (`stat.extent`, m): the size MuJoCo scales its default views and clip
    /// planes by.
    pub fn extent(&self) -> f64 {
        self.raw().stat.extent
    }
    /// The model's centre (`stat.center`, m, world frame) at its reference pose.
    pub fn center(&self) -> [f64; 3] {
        self.raw().stat.center
    }
    /// Number of heightfields.
    pub fn nhfield(&self) -> usize {
        self.raw().nhfield as usize
    }
    /// Rows and columns of heightfield `h`.
    ///
    /// # Panics
    /// When `h` is out of range.
    pub fn hfield_shape(&self, h: usize) -> (usize, usize) {
        assert!(h < self.nhfield(), "heightfield {h} out of range");
        let m = self.raw();
        // SAFETY: hfield_nrow/ncol hold nhfield ints (MuJoCo's allocation); h is in range.
        unsafe { (*m.hfield_nrow.add(h) as usize, *m.hfield_ncol.add(h) as usize) }
    }
    /// Elevations of heightfield `h` (row-major, nrow × ncol, each in [0, 1] and scaled by the
    /// hfield's `size[2]`), writable while the model is not shared — e.g. to generate terrain.
    ///
    /// # Panics
    /// When `h` is out of range.
    pub fn hfield_data_mut(&mut self, h: usize) -> &mut [f32] {
        let (rows, cols) = self.hfield_shape(h);
        let m = self.raw();
        // SAFETY: hfield_adr[h] is the offset of heightfield h's rows × cols block inside
        // hfield_data (nhfielddata floats), as MuJoCo lays it out; `&mut self` is the only
        // reference to the model.
        unsafe {
            let adr = *m.hfield_adr.add(h) as usize;
            raw_slice_mut(m.hfield_data.add(adr), rows * cols)
        }
    }
    /// Mass of a body (kg).
    pub fn body_mass(&self, b: BodyId) -> f64 {
        self.body_mass_all()[b.0]
    }

    model_array!(
        /// Reference configuration `qpos0` (nq).
        qpos0, qpos0: f64, nq * 1);
    model_array!(
        /// Joint types (`mjtJoint`, njnt).
        jnt_type, jnt_type: i32, njnt * 1);
    model_array!(
        /// Joint qpos addresses (njnt).
        jnt_qposadr, jnt_qposadr: i32, njnt * 1);
    model_array!(
        /// Joint dof addresses (njnt).
        jnt_dofadr, jnt_dofadr: i32, njnt * 1);
    model_array!(
        /// Joint limited flags (njnt).
        jnt_limited, jnt_limited: u8, njnt * 1);
    model_array!(
        /// Joint ranges, (low, high) per joint (njnt × 2).
        jnt_range, jnt_range: f64, njnt * 2);
    model_array!(
        /// Body of each joint (njnt).
        jnt_bodyid, jnt_bodyid: i32, njnt * 1);
    model_array!(
        /// Body masses in kg (nbody).
        body_mass_all, body_mass: f64, nbody * 1);
    model_array!(
        /// Mass of the subtree rooted at each body, kg (nbody).
        body_subtreemass, body_subtreemass: f64, nbody * 1);
    model_array!(
        /// Parent of each body (nbody).
        body_parentid, body_parentid: i32, nbody * 1);
    model_array!(
        /// Actuator transmission types (`mjtTrn`, nu).
        actuator_trntype, actuator_trntype: i32, nu * 1);
    model_array!(
        /// Actuator transmission targets: (object id, second id or −1) per actuator (nu × 2).
        actuator_trnid, actuator_trnid: i32, nu * 2);
    model_array!(
        /// Actuator ctrl-limited flags (nu).
        actuator_ctrllimited, actuator_ctrllimited: u8, nu * 1);
    model_array!(
        /// Actuator control ranges (nu × 2).
        actuator_ctrlrange_all, actuator_ctrlrange: f64, nu * 2);
    model_array!(
        /// Dof friction loss (nv).
        dof_frictionloss, dof_frictionloss: f64, nv * 1);
    model_array!(
        /// Dof armature inertia (nv).
        dof_armature, dof_armature: f64, nv * 1);
    model_array!(
        /// Dof damping (nv).
        dof_damping, dof_damping: f64, nv * 1);
    model_array!(
        /// Body of each geom (ngeom).
        geom_bodyid, geom_bodyid: i32, ngeom * 1);
    model_array!(
        /// Geom friction (sliding, torsional, rolling) (ngeom × 3).
        geom_friction, geom_friction: f64, ngeom * 3);
    model_array!(
        /// Body principal inertia, kg m² (nbody × 3).
        body_inertia, body_inertia: f64, nbody * 3);
    model_array!(
        /// Body of each site (nsite).
        site_bodyid, site_bodyid: i32, nsite * 1);

    model_array_mut!(
        /// Dof friction loss (nv), writable before the model is shared.
        dof_frictionloss_mut, dof_frictionloss: f64, nv * 1);
    model_array_mut!(
        /// Dof armature (nv), writable before the model is shared.
        dof_armature_mut, dof_armature: f64, nv * 1);
    model_array_mut!(
        /// Dof damping (nv), writable before the model is shared.
        dof_damping_mut, dof_damping: f64, nv * 1);
    model_array_mut!(
        /// Body principal inertia, kg m² (nbody × 3), writable before the model is shared.
        body_inertia_mut, body_inertia: f64, nbody * 3);
    model_array_mut!(
        /// Geom sizes (ngeom × 3), writable before the model is shared.
        geom_size_mut, geom_size: f64, ngeom * 3);
    model_array_mut!(
        /// Geom positions in their body frame (ngeom × 3), writable before the model is shared.
        geom_pos_mut, geom_pos: f64, ngeom * 3);
    model_array_mut!(
        /// Site positions in their body frame (nsite × 3), writable before the model is shared.
        site_pos_mut, site_pos: f64, nsite * 3);
    model_array_mut!(
        /// Geom friction (ngeom × 3), writable before the model is shared.
        geom_friction_mut, geom_friction: f64, ngeom * 3);
}
