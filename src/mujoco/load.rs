//! Compiling MJCF into a [`Model`]: from a file or from text in memory, with the buffer caps of
//! [`LoadOptions`] applied so that no model makes each `mjData` reserve gigabytes.

use std::ffi::{c_char, CStr, CString};
use std::path::Path;
use std::ptr::NonNull;
use std::sync::Mutex;

use super::{init, sys, MjError, Model};

/// MuJoCo 2.2.2's XML loader keeps process-wide state (the last loaded model, for
/// `mj_saveLastXML`); loads in this process are serialised so two threads never run it at once.
/// The server compiles client-named models in child processes instead ([`super::sandbox`]), so
/// this lock is never held across an untrusted compile: only the built-in envs' own models (and
/// the command-line tools') are compiled here.
static LOAD_LOCK: Mutex<()> = Mutex::new(());

/// Frees the XML compiler's copy of the last loaded model (kept for `mj_saveLastXML`).
pub(super) fn free_last_xml() {
    let _guard = LOAD_LOCK.lock().unwrap_or_else(|e| e.into_inner());
    // SAFETY: mj_freeLastXML has no preconditions; the lock keeps loads from running meanwhile.
    unsafe { sys::mj_freeLastXML() }
}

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

impl LoadOptions {
    /// These caps, lowered to `nconmax` and `njmax` where those are smaller: an env that knows
    /// its scene's contacts and constraint rows sizes its arena to them (a cap ≤ 0 is no cap).
    pub fn tightened(&self, nconmax: i32, njmax: i32) -> LoadOptions {
        let low = |cap: i32, own: i32| if cap > 0 { cap.min(own) } else { own };
        LoadOptions { max_nconmax: low(self.max_nconmax, nconmax), max_njmax: low(self.max_njmax, njmax) }
    }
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
        let mut error = [0 as c_char; 1024];
        let raw = with_vfs_file(c"model.xml", xml.as_bytes(), |name, vfs| {
            let _guard = LOAD_LOCK.lock().unwrap_or_else(|e| e.into_inner());
            // SAFETY: `name` names the file staged in `vfs`, both valid for the call; `error` is
            // a writable buffer whose length we pass, and MuJoCo NUL-terminates what it writes.
            unsafe { sys::mj_loadXML(name, vfs, error.as_mut_ptr(), error.len() as i32) }
        })?;
        Self::finish_load(raw, &error, "<string>".to_string(), options)
    }

    /// The model in MuJoCo's binary MJB format (`mj_saveModel`): what a compile in a child
    /// process hands back ([`super::sandbox`]).
    ///
    /// # Errors
    /// [`MjError::Invalid`] for a model of 2 GiB or more (MuJoCo sizes MJB buffers with `int`).
    pub(super) fn to_mjb(&self) -> Result<Vec<u8>, MjError> {
        // SAFETY: the model is valid and only read.
        let size = unsafe { sys::mj_sizeModel(self.as_ptr()) };
        let len = usize::try_from(size).map_err(|_| MjError::Invalid("the model is larger than 2 GiB".into()))?;
        let mut buffer = vec![0u8; len];
        // SAFETY: a null file name means "write into the buffer"; `buffer` holds exactly the
        // `size` bytes mj_sizeModel asked for, and MuJoCo writes no more than `size`.
        unsafe { sys::mj_saveModel(self.as_ptr(), std::ptr::null(), buffer.as_mut_ptr().cast(), size) };
        Ok(buffer)
    }

    /// Loads a model from MJB bytes made by [`Model::to_mjb`] of the same MuJoCo version. The
    /// bytes carry the sizes as capped at compile time; `requested` is what the XML asked for.
    ///
    /// MuJoCo answers a malformed buffer with `mju_error` (ending the process), so only bytes
    /// this binary's own [`Model::to_mjb`] wrote belong here; the header is checked first.
    ///
    /// # Errors
    /// [`MjError::Load`] when the bytes do not start with an MJB header of this build.
    pub(super) fn from_mjb(mjb: &[u8], source: String, requested: (i32, i32, i32)) -> Result<Model, MjError> {
        init()?;
        // MuJoCo 2.2.2's MJB header: the id 54321, then sizeof(mjtNum), then three counts.
        let int = |i: usize| mjb.get(4 * i..4 * i + 4).map(|b| i32::from_ne_bytes([b[0], b[1], b[2], b[3]]));
        if int(0) != Some(54321) || int(1) != Some(super::MJTNUM_BYTES as i32) || mjb.len() < 4 * 5 {
            return Err(MjError::Load {
                source_name: source,
                message: "the compiled model (MJB) the compiler process returned has no valid header".into(),
            });
        }
        let raw = with_vfs_file(c"model.mjb", mjb, |name, vfs| {
            // SAFETY: `name` names the file staged in `vfs`, both valid for the call. mj_loadModel
            // touches no process-wide state, so it needs no lock.
            unsafe { sys::mj_loadModel(name, vfs) }
        })?;
        let Some(raw) = NonNull::new(raw) else {
            return Err(MjError::Load {
                source_name: source,
                message: "MuJoCo could not read the compiled model (MJB) the compiler process returned".into(),
            });
        };
        // SAFETY: `raw` came from mj_loadModel just now and nothing else holds it.
        Ok(unsafe { Model::from_raw(raw, source, requested) })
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
        // SAFETY: `raw` came from mj_loadXML just now and nothing else holds it.
        let mut model = unsafe { Model::from_raw(raw, source, requested) };
        model.apply_size_caps(options);
        Ok(model)
    }

    pub(super) fn apply_size_caps(&mut self, options: &LoadOptions) {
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
}

/// Stages `bytes` as the file `name` in a fresh MuJoCo VFS, runs `f(name, vfs)` and frees the VFS.
///
/// # Errors
/// [`MjError::Invalid`] for 2 GiB or more, or when MuJoCo cannot add the file.
fn with_vfs_file<R>(
    name: &CStr,
    bytes: &[u8],
    f: impl FnOnce(*const c_char, *const sys::mjVFS) -> R,
) -> Result<R, MjError> {
    let len = i32::try_from(bytes.len()).map_err(|_| MjError::Invalid("the file is larger than 2 GiB".into()))?;
    let layout = std::alloc::Layout::new::<sys::mjVFS>();
    // SAFETY: mjVFS is plain C data for which all-zero bytes is a valid value; the layout is
    // non-zero sized. The allocation is checked for null and freed at the end of this block.
    // mj_makeEmptyFileVFS allocates `len.max(1)` bytes for the new, last file, into which exactly
    // `bytes.len()` bytes are copied.
    unsafe {
        let vfs = std::alloc::alloc_zeroed(layout) as *mut sys::mjVFS;
        if vfs.is_null() {
            std::alloc::handle_alloc_error(layout);
        }
        sys::mj_defaultVFS(vfs);
        let status = sys::mj_makeEmptyFileVFS(vfs, name.as_ptr(), len.max(1));
        let out = if status != 0 {
            None
        } else {
            let index = ((*vfs).nfile - 1) as usize;
            let dst = (*vfs).filedata[index] as *mut u8;
            std::ptr::copy_nonoverlapping(bytes.as_ptr(), dst, bytes.len());
            Some(f(name.as_ptr(), vfs))
        };
        sys::mj_deleteVFS(vfs);
        std::alloc::dealloc(vfs as *mut u8, layout);
        out.ok_or_else(|| MjError::Invalid("could not stage the file in MuJoCo's VFS".into()))
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use super::*;
    use crate::mujoco::Data;

    const PENDULUM: &str = r#"<mujoco><size njmax="5000" nconmax="5000"/><worldbody><body pos="0 0 1">
        <joint name="j" type="hinge" axis="0 1 0"/><geom type="capsule" fromto="0 0 0 0.5 0 0" size="0.05"/>
        </body><geom type="plane" size="5 5 0.1"/></worldbody><actuator><motor joint="j"/></actuator></mujoco>"#;

    #[test]
    fn a_model_through_mjb_keeps_its_caps_sizes_and_physics_bit_for_bit() {
        let options = LoadOptions::default();
        let original = Model::from_xml_string(PENDULUM, &options).unwrap();
        let mjb = original.to_mjb().unwrap();
        let copy = Model::from_mjb(&mjb, "copy".into(), original.requested_sizes()).unwrap();
        assert_eq!(copy.counts(), original.counts(), "the caps applied before saving are kept");
        assert_eq!(copy.counts().njmax, options.max_njmax as usize);
        assert_eq!(copy.requested_sizes().1, 5000);
        assert_eq!(copy.bytes(), original.bytes());
        assert_eq!(copy.data_bytes(), original.data_bytes());
        let (a, b) = (Arc::new(original), Arc::new(copy));
        let (mut da, mut db) = (Data::new(Arc::clone(&a)), Data::new(Arc::clone(&b)));
        assert_eq!(da.reserved_bytes(), a.data_bytes(), "data_bytes is what an mjData reserves");
        da.qpos_mut()[0] = 0.3;
        db.qpos_mut()[0] = 0.3;
        for _ in 0..200 {
            assert!(da.step().is_empty() && db.step().is_empty());
        }
        assert_eq!(da.qpos()[0].to_bits(), db.qpos()[0].to_bits());
        assert!(da.qpos()[0] != 0.3, "the pendulum moved");
    }

    #[test]
    fn bytes_that_are_not_an_mjb_are_refused() {
        for junk in [&b"not a model"[..], &[0u8; 64][..]] {
            let err = Model::from_mjb(junk, "junk".into(), (0, 0, 0)).unwrap_err();
            assert!(matches!(err, MjError::Load { .. }), "{err}");
        }
    }
}
