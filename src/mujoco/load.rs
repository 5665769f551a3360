//! Compiling MJCF into a [`Model`]: from a file or from text in memory, with the buffer caps of
//! [`LoadOptions`] applied so that no model makes each `mjData` reserve gigabytes.

use std::ffi::{c_char, CStr, CString};
use std::path::Path;
use std::ptr::NonNull;
use std::sync::Mutex;

use super::{init, sys, MjError, Model};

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
        // SAFETY: `raw` came from mj_loadXML just now and nothing else holds it.
        let mut model = unsafe { Model::from_raw(raw, source, requested) };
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
}
