//! [`Model`]: a compiled MuJoCo model, shared read-only once built.

use std::ffi::{c_char, CStr, CString};
use std::path::Path;
use std::ptr::NonNull;
use std::sync::Mutex;

use super::ids::{ActuatorId, BodyId, GeomId, JointId, ObjKind, SensorId, SiteId};
use super::{init, raw_slice, raw_slice_mut, sys, MjError};

/// MuJoCo 2.2.2's XML loader keeps process-wide state (the last loaded model, for
/// `mj_saveLastXML`); loads are serialised so two threads never run it at once.
static LOAD_LOCK: Mutex<()> = Mutex::new(());

/// Buffer sizes applied when loading, so that no model makes each `mjData` reserve gigabytes.
///
/// MuJoCo 2.2.2 sizes every `mjData` from the model's `nconmax`, `njmax` and `nstack`; the stack
/// grows with `5·njmax²` (robosuite's `<size nconmax="5000" njmax="5000"/>` asks for ~1.3 GB per
/// `mjData`). A model asking for more than these caps is clamped to them, and the stack shrinks
/// accordingly. When the caps turn out too small for a scene, MuJoCo raises
/// `ContactFull`/`ConstraintFull` warnings, which [`super::Data::step`] reports.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct LoadOptions {
    /// Largest contact buffer (`nconmax`, contacts). Default 100 (MuJoCo 2.2.2's own default).
    pub max_nconmax: i32,
    /// Largest constraint buffer (`njmax`, scalar constraint rows). Default 500 (MuJoCo 2.2.2's
    /// own default).
    pub max_njmax: i32,
}

impl Default for LoadOptions {
    fn default() -> Self {
        LoadOptions { max_nconmax: 100, max_njmax: 500 }
    }
}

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
    raw: NonNull<sys::mjModel>,
    source: String,
    requested: (i32, i32, i32),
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
        // SAFETY: `raw` came from mj_loadXML, is non-null and is freed exactly once, here.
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
    /// Loads and compiles an MJCF (or URDF) file.
    ///
    /// # Errors
    /// [`MjError::FileNotFound`] when `path` is not a regular file; [`MjError::Load`] with
    /// MuJoCo's own message when the compiler rejects it; [`MjError::VersionMismatch`] from
    /// [`init`].
    pub fn from_xml(path: impl AsRef<Path>, options: &LoadOptions) -> Result<Model, MjError> {
        init()?;
        let path = path.as_ref();
        if !path.is_file() {
            return Err(MjError::FileNotFound { path: path.to_path_buf() });
        }
        let c_path = CString::new(path.to_string_lossy().as_bytes())
            .map_err(|_| MjError::Invalid(format!("path {} contains a NUL byte", path.display())))?;
        let source = path.display().to_string();
        let mut error = [0 as c_char; 1024];
        let raw = {
            let _guard = LOAD_LOCK.lock().unwrap_or_else(|e| e.into_inner());
            // SAFETY: `c_path` is NUL-terminated; a null VFS means "read from disk"; `error` is a
            // writable buffer whose length we pass, and MuJoCo NUL-terminates what it writes.
            unsafe { sys::mj_loadXML(c_path.as_ptr(), std::ptr::null(), error.as_mut_ptr(), error.len() as i32) }
        };
        Self::finish_load(raw, &error, source, options)
    }

    /// Compiles MJCF text held in memory. Files the XML names (meshes, includes) are read from
    /// disk: give them absolute paths (e.g. an absolute `<compiler meshdir=…>`).
    ///
    /// # Errors
    /// [`MjError::Load`] with MuJoCo's message when the compiler rejects the text.
    pub fn from_xml_string(xml: &str, options: &LoadOptions) -> Result<Model, MjError> {
        init()?;
        const NAME: &CStr = c"model.xml";
        let bytes = xml.as_bytes();
        let len =
            i32::try_from(bytes.len()).map_err(|_| MjError::Invalid("the XML text is larger than 2 GiB".into()))?;
        let mut error = [0 as c_char; 1024];
        let layout = std::alloc::Layout::new::<sys::mjVFS>();
        // SAFETY: mjVFS is plain C data for which all-zero bytes is a valid value; the layout is
        // non-zero sized. The allocation is checked for null and freed at the end of this block.
        let raw = unsafe {
            let vfs = std::alloc::alloc_zeroed(layout) as *mut sys::mjVFS;
            if vfs.is_null() {
                std::alloc::handle_alloc_error(layout);
            }
            sys::mj_defaultVFS(vfs);
            let status = sys::mj_makeEmptyFileVFS(vfs, NAME.as_ptr(), len.max(1));
            let raw = if status != 0 {
                None
            } else {
                // The file just added is the last one; MuJoCo allocated `len` bytes for it.
                let index = ((*vfs).nfile - 1) as usize;
                let dst = (*vfs).filedata[index] as *mut u8;
                std::ptr::copy_nonoverlapping(bytes.as_ptr(), dst, bytes.len());
                let _guard = LOAD_LOCK.lock().unwrap_or_else(|e| e.into_inner());
                Some(sys::mj_loadXML(NAME.as_ptr(), vfs, error.as_mut_ptr(), error.len() as i32))
            };
            sys::mj_deleteVFS(vfs);
            std::alloc::dealloc(vfs as *mut u8, layout);
            raw
        };
        let raw = raw.ok_or_else(|| MjError::Invalid("could not stage the XML in MuJoCo's VFS".into()))?;
        Self::finish_load(raw, &error, "<string>".to_string(), options)
    }

    fn finish_load(
        raw: *mut sys::mjModel,
        error: &[c_char],
        source: String,
        options: &LoadOptions,
    ) -> Result<Model, MjError> {
        let Some(raw) = NonNull::new(raw) else {
            // SAFETY: `error` is NUL-terminated: MuJoCo writes a terminated string and the
            // buffer started zeroed.
            let message = unsafe { CStr::from_ptr(error.as_ptr()) }.to_string_lossy().trim().to_string();
            let message = if message.is_empty() { "unknown error".to_string() } else { message };
            return Err(MjError::Load { source_name: source, message });
        };
        // SAFETY: `raw` is a valid model just returned by mj_loadXML.
        let m = unsafe { raw.as_ref() };
        let requested = (m.nconmax, m.njmax, m.nstack);
        let mut model = Model { raw, source, requested };
        model.apply_size_caps(options);
        Ok(model)
    }

    fn apply_size_caps(&mut self, options: &LoadOptions) {
        let m = self.raw_mut();
        if options.max_nconmax > 0 && m.nconmax > options.max_nconmax {
            m.nconmax = options.max_nconmax;
        }
        if options.max_njmax > 0 && m.njmax > options.max_njmax {
            let old = i64::from(m.njmax);
            let new = i64::from(options.max_njmax);
            // MuJoCo 2.2.2's compiler sizes the stack as 5·njmax² plus a part linear in the model
            // (measured: 5·njmax² + 70·njmax + 2205 for robosuite's Panda). Keep the model's own
            // remainder and replace the quadratic part; a hand-set smaller stack stays as it was.
            let remainder = i64::from(m.nstack) - 5 * old * old;
            if remainder >= 0 {
                let stack = (5 * new * new + remainder).min(i64::from(m.nstack));
                m.nstack = stack as i32;
            }
            m.njmax = options.max_njmax;
        }
    }

    pub(super) fn raw(&self) -> &sys::mjModel {
        // SAFETY: `raw` is valid for the life of `self`; shared access only reads.
        unsafe { self.raw.as_ref() }
    }

    fn raw_mut(&mut self) -> &mut sys::mjModel {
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
