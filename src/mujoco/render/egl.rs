//! The process-wide EGL display (a GPU's EGL device, else Mesa's surfaceless platform) and the
//! lock that serialises all GL work of the process.

use std::ffi::{c_char, c_void, CStr};
use std::sync::OnceLock;

use khronos_egl as egl;

use crate::mujoco::MjError;

/// The process-wide EGL display (initialised once, never terminated: other renderers may use it).
pub(super) struct EglDisplay {
    pub(super) egl: egl::DynamicInstance<egl::EGL1_5>,
    display: usize,
    config: usize,
    /// "device N (extensions)" or "surfaceless", for messages.
    pub(super) platform: String,
}

// SAFETY: the EGL display and config handles are process-wide values that EGL allows any thread to
// use concurrently (EGL 1.5 §3.8: calls on one display from several threads are thread-safe);
// the dynamically loaded instance is Send + Sync itself.
unsafe impl Send for EglDisplay {}
// SAFETY: see Send above.
unsafe impl Sync for EglDisplay {}

static DISPLAY: OnceLock<Result<EglDisplay, String>> = OnceLock::new();

/// Serialises all GL work of the process. MuJoCo 2.2.2 keeps its GL entry points in process-wide
/// globals that `mjr_makeContext` rewrites (its glad loader), so two renderers making contexts on
/// two threads at once race (measured here: the process aborts). One frame at a time costs little:
/// a software frame uses the cores through llvmpipe's own threads.
pub(super) static GL_LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());

const EGL_PLATFORM_DEVICE_EXT: egl::Enum = 0x313F;
const EGL_PLATFORM_SURFACELESS_MESA: egl::Enum = 0x31DD;
const EGL_EXTENSIONS: egl::Int = 0x3055;
type QueryDevices = unsafe extern "system" fn(egl::Int, *mut *mut c_void, *mut egl::Int) -> egl::Boolean;
type QueryDeviceString = unsafe extern "system" fn(*mut c_void, egl::Int) -> *const c_char;

const MISSING_EGL: &str = "headless rendering needs EGL with an OpenGL driver: install Debian's libegl1, \
                           libgl1, libegl-mesa0 and libgl1-mesa-dri (scripts/setup.sh does)";

pub(super) fn display() -> Result<&'static EglDisplay, MjError> {
    DISPLAY.get_or_init(open_display).as_ref().map_err(|e| MjError::Render(e.clone()))
}

/// Opens the first hardware EGL device (a GPU), else Mesa's surfaceless platform (software).
fn open_display() -> Result<EglDisplay, String> {
    // SAFETY: loads libEGL.so.1 and resolves the EGL 1.5 entry points by name; libglvnd's and
    // Mesa's libEGL implement that ABI.
    let egl =
        unsafe { egl::DynamicInstance::<egl::EGL1_5>::load_required() }.map_err(|e| format!("{MISSING_EGL} ({e})"))?;
    // MuJoCo's GL loader opens libGL.so.1 itself and calls mju_error (which aborts the process)
    // when it cannot: check first, so a missing library is an error, not a crash.
    // SAFETY: dlopen with a NUL-terminated name; the handle is kept open for the process's life
    // (MuJoCo's loader opens the same library and relies on it staying loaded).
    let gl = unsafe { libc::dlopen(c"libGL.so.1".as_ptr(), libc::RTLD_LAZY | libc::RTLD_GLOBAL) };
    if gl.is_null() {
        return Err(format!("{MISSING_EGL} (libGL.so.1 not found)"));
    }
    let mut candidates: Vec<(usize, String)> = Vec::new();
    if let (Some(query), Some(query_string)) =
        (egl.get_proc_address("eglQueryDevicesEXT"), egl.get_proc_address("eglQueryDeviceStringEXT"))
    {
        // SAFETY: both pointers were resolved by EGL under these names, whose signatures are
        // fixed by EGL_EXT_device_enumeration and EGL_EXT_device_query (the aliases above).
        let (query, query_string): (QueryDevices, QueryDeviceString) = unsafe {
            (
                std::mem::transmute::<extern "system" fn(), QueryDevices>(query),
                std::mem::transmute::<extern "system" fn(), QueryDeviceString>(query_string),
            )
        };
        let mut devices = [std::ptr::null_mut::<c_void>(); 16];
        let mut n: egl::Int = 0;
        // SAFETY: `devices` has room for the 16 handles we allow EGL to write; `n` receives the count.
        if unsafe { query(devices.len() as egl::Int, devices.as_mut_ptr(), &mut n) } == egl::TRUE {
            for (i, &dev) in devices.iter().take(n.max(0) as usize).enumerate() {
                // SAFETY: `dev` is a handle EGL just returned; the string is NUL-terminated and
                // owned by EGL for the process's lifetime (copied out at once).
                let ext = unsafe {
                    let p = query_string(dev, EGL_EXTENSIONS);
                    if p.is_null() {
                        String::new()
                    } else {
                        CStr::from_ptr(p).to_string_lossy().into_owned()
                    }
                };
                // A GPU exposes a DRM node (Mesa) or CUDA (NVIDIA); llvmpipe's device has neither.
                if ext.contains("EGL_EXT_device_drm") || ext.contains("EGL_NV_device_cuda") {
                    candidates.push((dev as usize, format!("EGL device {i}")));
                }
            }
        }
    }
    let mut errors = Vec::new();
    let attempts = candidates
        .into_iter()
        .map(|(dev, name)| (EGL_PLATFORM_DEVICE_EXT, dev, name))
        .chain(std::iter::once((EGL_PLATFORM_SURFACELESS_MESA, 0usize, "surfaceless (software)".to_string())));
    for (platform, native, name) in attempts {
        match try_display(&egl, platform, native) {
            Ok((display, config)) => return Ok(EglDisplay { egl, display, config, platform: name }),
            Err(e) => errors.push(format!("{name}: {e}")),
        }
    }
    Err(format!("{MISSING_EGL}; no EGL display worked: {}", errors.join("; ")))
}

fn try_display(
    egl: &egl::DynamicInstance<egl::EGL1_5>,
    platform: egl::Enum,
    native: usize,
) -> Result<(usize, usize), String> {
    // SAFETY: `native` is an EGLDeviceEXT handle from eglQueryDevicesEXT for the device platform,
    // or EGL_DEFAULT_DISPLAY (null) for the surfaceless one; the attribute list is terminated.
    let display = unsafe { egl.get_platform_display(platform, native as egl::NativeDisplayType, &[egl::ATTRIB_NONE]) }
        .map_err(|e| e.to_string())?;
    egl.initialize(display).map_err(|e| format!("eglInitialize: {e}"))?;
    let attrs = [
        egl::RED_SIZE,
        8,
        egl::GREEN_SIZE,
        8,
        egl::BLUE_SIZE,
        8,
        egl::ALPHA_SIZE,
        8,
        egl::DEPTH_SIZE,
        24,
        egl::STENCIL_SIZE,
        8,
        egl::RENDERABLE_TYPE,
        egl::OPENGL_BIT,
        egl::SURFACE_TYPE,
        egl::PBUFFER_BIT,
        egl::NONE,
    ];
    let config = egl
        .choose_first_config(display, &attrs)
        .map_err(|e| format!("eglChooseConfig: {e}"))?
        .ok_or("no RGBA8 + depth24/stencil8 desktop-OpenGL config")?;
    egl.bind_api(egl::OPENGL_API).map_err(|e| format!("eglBindAPI(OpenGL): {e}"))?;
    Ok((display.as_ptr() as usize, config.as_ptr() as usize))
}

impl EglDisplay {
    pub(super) fn display(&self) -> egl::Display {
        // SAFETY: the handle came from eglGetPlatformDisplay and was initialised; it is never
        // terminated.
        unsafe { egl::Display::from_ptr(self.display as egl::EGLDisplay) }
    }
    pub(super) fn config(&self) -> egl::Config {
        // SAFETY: the handle came from eglChooseConfig on this display.
        unsafe { egl::Config::from_ptr(self.config as egl::EGLConfig) }
    }
}
