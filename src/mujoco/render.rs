//! Offscreen rendering of a [`Data`] with MuJoCo's own OpenGL renderer on a headless EGL context.
//!
//! Debian's libmujoco 2.2.2 links no GL library: it draws with whatever OpenGL context the caller
//! made current. A [`Renderer`] owns one EGL context (no window, no display server: the
//! EGL device platform where a GPU driver offers one, Mesa's surfaceless platform with the llvmpipe
//! software rasteriser otherwise), MuJoCo's `mjrContext` (the model's meshes and textures uploaded
//! to GL) and an `mjvScene`. The context is made current only for the duration of one
//! [`Renderer::render`] call and released after it, so a renderer can be used from any thread,
//! one call at a time (it is `Send`, not `Sync`).
//!
//! MuJoCo 2.2.2 has no `mjr_resizeOffscreen`: the offscreen framebuffer is sized from the model's
//! `visual/global/offwidth, offheight` when the context is made. The renderer makes its context
//! from a bitwise copy of the `mjModel` struct with those two fields (and `offsamples`) changed,
//! and remakes it when a frame larger than the framebuffer is asked for.
//!
//! libEGL is loaded at run time (`libEGL.so.1`), so a machine without it runs everything else and
//! gets [`MjError::Render`] with the Debian packages to install when it asks for a frame.

use std::ffi::{c_char, c_void, CStr};
use std::sync::{Arc, OnceLock};

use khronos_egl as egl;

use super::{sys, BodyId, Data, MjError, Model};

/// Largest width or height of a frame, pixels (GL implementations guarantee at least 4096 for
/// renderbuffers under GL 3+; larger frames are refused before GL sees them).
pub const MAX_FRAME_SIDE: usize = 4096;

/// Where a camera looks from.
#[derive(Clone, Debug, PartialEq)]
pub enum CameraView {
    /// A camera declared in the model (`<camera>`), by index.
    Model(usize),
    /// A free camera looking at `lookat` (m) from `distance` (m), turned `azimuth` degrees about
    /// the vertical axis and raised `elevation` degrees (negative looks down).
    Free {
        /// Point looked at, world frame, m.
        lookat: [f64; 3],
        /// Distance from the point, m.
        distance: f64,
        /// Degrees about +z (0 looks along +x).
        azimuth: f64,
        /// Degrees; negative looks down.
        elevation: f64,
    },
    /// A camera that follows a body's centre of mass at a fixed distance and angle (MuJoCo's
    /// tracking camera).
    Tracking {
        /// The body followed.
        body: BodyId,
        /// Distance from the body, m.
        distance: f64,
        /// Degrees about +z.
        azimuth: f64,
        /// Degrees; negative looks down.
        elevation: f64,
    },
}

/// A camera an env offers, by name.
#[derive(Clone, Debug, PartialEq)]
pub struct NamedCamera {
    /// Name clients ask for (e.g. "front").
    pub name: String,
    /// What it shows.
    pub view: CameraView,
}

impl NamedCamera {
    /// A camera called `name` showing `view`.
    pub fn new(name: &str, view: CameraView) -> Self {
        NamedCamera { name: name.to_string(), view }
    }
}

/// Image quality switches; the defaults are the fast ones (a software frame at 320×240 costs
/// about 2 ms on this project's 2-core VM without shadows and multisampling, about 15–50 ms with
/// shadows).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RenderQuality {
    /// Shadow mapping (default off).
    pub shadows: bool,
    /// Multisample anti-aliasing samples, 0 (default, off) to 16.
    pub samples: u32,
    /// Reflections of reflective materials (default off).
    pub reflections: bool,
    /// The model's skybox texture (default on; models without one draw a black background).
    pub skybox: bool,
}

impl Default for RenderQuality {
    fn default() -> Self {
        RenderQuality { shadows: false, samples: 0, reflections: false, skybox: true }
    }
}

/// A sphere drawn into the scene only (no physics): goals, reference points.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Marker {
    /// Centre, world frame, m.
    pub pos: [f64; 3],
    /// Radius, m.
    pub radius: f64,
    /// Colour and opacity, each 0 to 1.
    pub rgba: [f32; 4],
}

/// What one frame shows and how big it is.
#[derive(Clone, Copy, Debug)]
pub struct Shot<'a> {
    /// The camera.
    pub camera: &'a CameraView,
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// Text rows (label, value) drawn in the top-left corner.
    pub overlay: &'a [(String, String)],
    /// Spheres added to the scene.
    pub markers: &'a [Marker],
}

impl<'a> Shot<'a> {
    /// A `width × height` frame from `camera`, no overlay, no markers.
    pub fn new(camera: &'a CameraView, width: usize, height: usize) -> Self {
        Shot { camera, width, height, overlay: &[], markers: &[] }
    }
}

/// The process-wide EGL display (initialised once, never terminated: other renderers may use it).
struct EglDisplay {
    egl: egl::DynamicInstance<egl::EGL1_5>,
    display: usize,
    config: usize,
    /// "device N (extensions)" or "surfaceless", for messages.
    platform: String,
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
static GL_LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());

const EGL_PLATFORM_DEVICE_EXT: egl::Enum = 0x313F;
const EGL_PLATFORM_SURFACELESS_MESA: egl::Enum = 0x31DD;
const EGL_EXTENSIONS: egl::Int = 0x3055;
type QueryDevices = unsafe extern "system" fn(egl::Int, *mut *mut c_void, *mut egl::Int) -> egl::Boolean;
type QueryDeviceString = unsafe extern "system" fn(*mut c_void, egl::Int) -> *const c_char;

const MISSING_EGL: &str = "headless rendering needs EGL with an OpenGL driver: install Debian's libegl1, \
                           libgl1, libegl-mesa0 and libgl1-mesa-dri (scripts/setup.sh does)";

fn display() -> Result<&'static EglDisplay, MjError> {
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

/// MuJoCo's GL state for one model at one framebuffer size.
struct Gl {
    /// The model uploaded (kept alive; frames of Data of another model remake this).
    model: Arc<Model>,
    con: Box<sys::mjrContext>,
    scn: Box<sys::mjvScene>,
    opt: Box<sys::mjvOption>,
    width: usize,
    height: usize,
}

/// An offscreen renderer (see the module docs).
pub struct Renderer {
    display: &'static EglDisplay,
    context: usize,
    quality: RenderQuality,
    gl: Option<Gl>,
}

// SAFETY: the EGL context is current on no thread outside `with_current`, which makes it current
// on the calling thread and releases it before returning; `&mut self` keeps two threads from
// doing so at once. MuJoCo's mjrContext/mjvScene are plain heap data touched only inside such a
// call, and the Arc<Model> is Send + Sync.
unsafe impl Send for Renderer {}

impl Renderer {
    /// A renderer with `quality`; the EGL display is opened on first use in the process.
    ///
    /// # Errors
    /// [`MjError::Render`] when libEGL or an OpenGL driver is missing, or EGL refuses a context.
    pub fn new(quality: RenderQuality) -> Result<Renderer, MjError> {
        super::init()?;
        check_samples(quality)?;
        let d = display()?;
        // The client API is per-thread EGL state (OpenGL ES unless bound): bind desktop OpenGL on
        // the thread making the context, whichever opened the display.
        d.egl.bind_api(egl::OPENGL_API).map_err(|e| MjError::Render(format!("eglBindAPI(OpenGL): {e}")))?;
        let ctx = d
            .egl
            .create_context(d.display(), d.config(), None, &[egl::NONE])
            .map_err(|e| MjError::Render(format!("eglCreateContext on {}: {e}", d.platform)))?;
        Ok(Renderer { display: d, context: ctx.as_ptr() as usize, quality, gl: None })
    }

    /// Changes the quality; a different sample count remakes the GL state at the next frame.
    ///
    /// # Errors
    /// [`MjError::Invalid`] for more than 16 samples.
    pub fn set_quality(&mut self, quality: RenderQuality) -> Result<(), MjError> {
        check_samples(quality)?;
        if quality.samples != self.quality.samples {
            if let Some(gl) = self.gl.take() {
                let mut gl = Some(gl);
                self.with_current(|_| {
                    if let Some(gl) = gl.take() {
                        free_gl(gl);
                    }
                    Ok(())
                })?;
            }
        }
        self.quality = quality;
        Ok(())
    }

    /// Which EGL platform renders: "EGL device N" (a GPU) or "surfaceless (software)".
    pub fn platform(&self) -> &str {
        &self.display.platform
    }

    /// The OpenGL renderer string (e.g. "llvmpipe (LLVM 15.0.6, 256 bits)").
    ///
    /// # Errors
    /// [`MjError::Render`] when the context cannot be made current.
    pub fn gl_renderer(&mut self) -> Result<String, MjError> {
        let get = self.display.egl.get_proc_address("glGetString");
        self.with_current(|_| {
            const GL_RENDERER: u32 = 0x1F01;
            let Some(get) = get else { return Ok("unknown".to_string()) };
            // SAFETY: glGetString(GLenum) -> const GLubyte*, resolved by EGL under its GL name; a
            // context is current; the string is static in the driver and copied out at once.
            unsafe {
                let get =
                    std::mem::transmute::<extern "system" fn(), unsafe extern "system" fn(u32) -> *const c_char>(get);
                let p = get(GL_RENDERER);
                Ok(if p.is_null() { "unknown".to_string() } else { CStr::from_ptr(p).to_string_lossy().into_owned() })
            }
        })
    }

    /// Renders `data` as `shot` says into `rgb` (`height × width × 3` bytes, top row first)
    /// and, when given, `depth` (`height × width` distances from the camera plane, m).
    ///
    /// # Errors
    /// [`MjError::Invalid`] for a size of 0 or above [`MAX_FRAME_SIDE`], or a camera the model
    /// lacks; [`MjError::Length`] for buffers of the wrong length; [`MjError::Render`] when GL
    /// fails.
    pub fn render(
        &mut self,
        data: &Data,
        shot: &Shot<'_>,
        rgb: &mut [u8],
        depth: Option<&mut [f32]>,
    ) -> Result<(), MjError> {
        let (width, height) = (shot.width, shot.height);
        check_size(width, height)?;
        if rgb.len() != width * height * 3 {
            return Err(MjError::Length { what: "rgb frame", expected: width * height * 3, got: rgb.len() });
        }
        if let Some(d) = &depth {
            if d.len() != width * height {
                return Err(MjError::Length { what: "depth frame", expected: width * height, got: d.len() });
            }
        }
        for m in shot.markers {
            if !(m.pos.iter().all(|x| x.is_finite()) && m.radius.is_finite() && m.radius > 0.0) {
                return Err(MjError::Invalid(format!("a marker needs a finite position and a positive radius: {m:?}")));
            }
        }
        let model = data.model();
        let cam = mjv_camera(data, shot.camera)?;
        let quality = self.quality;
        // Remake the GL state for another model, or grow the framebuffer (never shrink it: a
        // batch asking for mixed sizes would otherwise remake it every frame).
        let size = match &self.gl {
            Some(g) if Arc::ptr_eq(&g.model, model) => {
                (g.width < width || g.height < height).then(|| (width.max(g.width), height.max(g.height)))
            }
            _ => Some((width, height)),
        };
        let mut old = if size.is_some() { self.gl.take() } else { None };
        self.with_current(|gl_slot| {
            if let Some(old) = old.take() {
                free_gl(old);
            }
            if let Some((w, h)) = size {
                *gl_slot = Some(make_gl(model, w, h, quality)?);
            }
            let gl = gl_slot.as_mut().expect("made above");
            draw(gl, data, &cam, shot, quality, rgb, depth)
        })
    }

    /// Runs `f` with the context current on this thread, then releases it.
    fn with_current<R>(&mut self, f: impl FnOnce(&mut Option<Gl>) -> Result<R, MjError>) -> Result<R, MjError> {
        let d = self.display;
        let _gl = GL_LOCK.lock().unwrap_or_else(|e| e.into_inner());
        d.egl.bind_api(egl::OPENGL_API).map_err(|e| MjError::Render(format!("eglBindAPI(OpenGL): {e}")))?;
        // SAFETY: the handle was made by eglCreateContext on this display and not destroyed yet.
        let ctx = unsafe { egl::Context::from_ptr(self.context as egl::EGLContext) };
        d.egl
            .make_current(d.display(), None, None, Some(ctx))
            .map_err(|e| MjError::Render(format!("eglMakeCurrent: {e}")))?;
        let out = f(&mut self.gl);
        let _ = d.egl.make_current(d.display(), None, None, None);
        out
    }
}

impl Drop for Renderer {
    fn drop(&mut self) {
        if let Some(gl) = self.gl.take() {
            let mut gl = Some(gl);
            let _ = self.with_current(|_| {
                if let Some(gl) = gl.take() {
                    free_gl(gl);
                }
                Ok(())
            });
        }
        let d = self.display;
        // SAFETY: the context was made by eglCreateContext on this display; it is current nowhere
        // (with_current released it) and is destroyed once, here.
        let ctx = unsafe { egl::Context::from_ptr(self.context as egl::EGLContext) };
        let _ = d.egl.destroy_context(d.display(), ctx);
    }
}

impl EglDisplay {
    fn display(&self) -> egl::Display {
        // SAFETY: the handle came from eglGetPlatformDisplay and was initialised; it is never
        // terminated.
        unsafe { egl::Display::from_ptr(self.display as egl::EGLDisplay) }
    }
    fn config(&self) -> egl::Config {
        // SAFETY: the handle came from eglChooseConfig on this display.
        unsafe { egl::Config::from_ptr(self.config as egl::EGLConfig) }
    }
}

fn check_samples(quality: RenderQuality) -> Result<(), MjError> {
    if quality.samples > 16 {
        return Err(MjError::Invalid(format!("multisampling takes 0 to 16 samples, not {}", quality.samples)));
    }
    Ok(())
}

fn check_size(width: usize, height: usize) -> Result<(), MjError> {
    if width == 0 || height == 0 || width > MAX_FRAME_SIDE || height > MAX_FRAME_SIDE {
        return Err(MjError::Invalid(format!(
            "a frame is 1 to {MAX_FRAME_SIDE} pixels wide and high, not {width}×{height}"
        )));
    }
    Ok(())
}

fn mjv_camera(data: &Data, view: &CameraView) -> Result<sys::mjvCamera, MjError> {
    let model = data.model();
    let mut cam = std::mem::MaybeUninit::<sys::mjvCamera>::uninit();
    // SAFETY: mjv_defaultCamera writes every field of the struct it is given.
    let mut cam = unsafe {
        sys::mjv_defaultCamera(cam.as_mut_ptr());
        cam.assume_init()
    };
    let finite = |x: f64, what: &str| {
        if x.is_finite() {
            Ok(x)
        } else {
            Err(MjError::Invalid(format!("camera {what} must be finite, not {x}")))
        }
    };
    match view {
        CameraView::Model(i) => {
            let ncam = model.raw().ncam as usize;
            if *i >= ncam {
                return Err(MjError::Invalid(format!("camera {i} out of range: the model has {ncam} cameras")));
            }
            cam.type_ = sys::mjtCamera__mjCAMERA_FIXED as i32;
            cam.fixedcamid = *i as i32;
        }
        CameraView::Free { lookat, distance, azimuth, elevation } => {
            cam.type_ = sys::mjtCamera__mjCAMERA_FREE as i32;
            for (k, v) in lookat.iter().enumerate() {
                cam.lookat[k] = finite(*v, "lookat")?;
            }
            cam.distance = finite(*distance, "distance")?;
            cam.azimuth = finite(*azimuth, "azimuth")?;
            cam.elevation = finite(*elevation, "elevation")?;
        }
        CameraView::Tracking { body, distance, azimuth, elevation } => {
            if body.0 >= model.nbody() {
                return Err(MjError::Invalid(format!("tracked body {} out of range", body.0)));
            }
            cam.type_ = sys::mjtCamera__mjCAMERA_TRACKING as i32;
            cam.trackbodyid = body.0 as i32;
            // MuJoCo's tracking camera moves its look-at point only part of the way to the body
            // each frame (smooth following in the viewer); start it at the body so one frame
            // shows the body.
            let com = &data.subtree_com()[3 * body.0..3 * body.0 + 3];
            cam.lookat.copy_from_slice(com);
            cam.distance = finite(*distance, "distance")?;
            cam.azimuth = finite(*azimuth, "azimuth")?;
            cam.elevation = finite(*elevation, "elevation")?;
        }
    }
    Ok(cam)
}

/// Makes MuJoCo's GL state for `model` with a `width × height` offscreen framebuffer.
/// A context must be current.
fn make_gl(model: &Arc<Model>, width: usize, height: usize, quality: RenderQuality) -> Result<Gl, MjError> {
    // SAFETY: a bitwise copy of the mjModel struct shares the model's arrays (pointers) without
    // owning them: it is only read by mjr_makeContext during this call, while `model` (and so
    // every array) is alive, and never freed (mjModel has no destructor on the Rust side).
    let mut shallow: sys::mjModel = unsafe { std::ptr::read(model.as_ptr()) };
    shallow.vis.global.offwidth = width as i32;
    shallow.vis.global.offheight = height as i32;
    shallow.vis.quality.offsamples = quality.samples as i32;
    let mut con: Box<sys::mjrContext> = Box::new(unsafe_zeroed());
    let mut scn: Box<sys::mjvScene> = Box::new(unsafe_zeroed());
    let mut opt: Box<sys::mjvOption> = Box::new(unsafe_zeroed());
    // SAFETY: the default* functions initialise the structs they are given; mjv_makeScene
    // allocates the scene's geom buffer (freed by mjv_freeScene in free_gl); mjr_makeContext
    // reads the model (meshes, textures, fonts) and uploads it to the current GL context, which
    // the caller made current, and allocates GL objects freed by mjr_freeContext.
    unsafe {
        sys::mjv_defaultOption(opt.as_mut());
        sys::mjv_defaultScene(scn.as_mut());
        sys::mjr_defaultContext(con.as_mut());
        sys::mjv_makeScene(model.as_ptr(), scn.as_mut(), 10_000);
        sys::mjr_makeContext(&shallow, con.as_mut(), sys::mjtFontScale__mjFONTSCALE_100 as i32);
        sys::mjr_setBuffer(sys::mjtFramebuffer__mjFB_OFFSCREEN as i32, con.as_mut());
    }
    let gl = Gl { model: Arc::clone(model), con, scn, opt, width, height };
    if gl.con.currentBuffer != sys::mjtFramebuffer__mjFB_OFFSCREEN as i32
        || (gl.con.offWidth as usize) < width
        || (gl.con.offHeight as usize) < height
    {
        let e = format!(
            "the GL driver gave a {}×{} offscreen framebuffer for a {width}×{height} request",
            gl.con.offWidth, gl.con.offHeight
        );
        free_gl(gl);
        return Err(MjError::Render(e));
    }
    Ok(gl)
}

fn unsafe_zeroed<T>() -> T {
    // SAFETY: only used for MuJoCo's plain C structs (mjrContext, mjvScene, mjvOption), for which
    // all-zero bytes are a valid value (integers, floats, null pointers); each is initialised by
    // its mj*_default* function right after.
    unsafe { std::mem::zeroed() }
}

/// Frees GL state; a context must be current.
fn free_gl(mut gl: Gl) {
    // SAFETY: con and scn were made by mjr_makeContext/mjv_makeScene (make_gl) and are freed once.
    unsafe {
        sys::mjr_freeContext(gl.con.as_mut());
        sys::mjv_freeScene(gl.scn.as_mut());
    }
}

fn draw(
    gl: &mut Gl,
    data: &Data,
    cam: &sys::mjvCamera,
    shot: &Shot<'_>,
    quality: RenderQuality,
    rgb: &mut [u8],
    depth: Option<&mut [f32]>,
) -> Result<(), MjError> {
    let (width, height, overlay) = (shot.width, shot.height, shot.overlay);
    let flags = &mut gl.scn.flags;
    flags[sys::mjtRndFlag__mjRND_SHADOW as usize] = quality.shadows as u8;
    flags[sys::mjtRndFlag__mjRND_REFLECTION as usize] = quality.reflections as u8;
    flags[sys::mjtRndFlag__mjRND_SKYBOX as usize] = quality.skybox as u8;
    let viewport = sys::mjrRect { left: 0, bottom: 0, width: width as i32, height: height as i32 };
    let mut cam = *cam;
    let mut depth_raw = depth.as_ref().map(|_| vec![0f32; width * height]);
    let labels: Vec<std::ffi::CString> = overlay.iter().map(|(l, _)| cstring(l)).collect();
    let values: Vec<std::ffi::CString> = overlay.iter().map(|(_, v)| cstring(v)).collect();
    let label_text = join_lines(&labels);
    let value_text = join_lines(&values);
    // SAFETY: a context is current (caller); `gl` was made for `data`'s model (checked by the
    // caller with Arc::ptr_eq), so the scene's mesh/texture ids match what was uploaded; the
    // viewport lies inside the offscreen framebuffer (width ≤ gl.width, height ≤ gl.height); `rgb`
    // holds width × height × 3 bytes and `depth_raw` width × height floats, as mjr_readPixels
    // writes for this viewport; the overlay strings are NUL-terminated and outlive the call; a
    // marker is written into the scene's geom buffer only below maxgeom (its allocated length).
    unsafe {
        sys::mjv_updateScene(
            data.model().as_ptr(),
            data.raw() as *const sys::mjData as *mut sys::mjData,
            gl.opt.as_ref(),
            std::ptr::null(),
            &mut cam,
            sys::mjtCatBit__mjCAT_ALL as i32,
            gl.scn.as_mut(),
        );
        for m in shot.markers {
            let scn = gl.scn.as_mut();
            if scn.ngeom >= scn.maxgeom {
                break; // the scene is full: MuJoCo itself drops geoms past maxgeom
            }
            let geom = scn.geoms.add(scn.ngeom as usize);
            let size = [m.radius; 3];
            let eye = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
            sys::mjv_initGeom(
                geom,
                sys::mjtGeom__mjGEOM_SPHERE as i32,
                size.as_ptr(),
                m.pos.as_ptr(),
                eye.as_ptr(),
                m.rgba.as_ptr(),
            );
            (*geom).category = sys::mjtCatBit__mjCAT_DECOR as i32;
            scn.ngeom += 1;
        }
        sys::mjr_render(viewport, gl.scn.as_mut(), gl.con.as_ref());
        if !overlay.is_empty() {
            sys::mjr_overlay(
                sys::mjtFont__mjFONT_NORMAL as i32,
                sys::mjtGridPos__mjGRID_TOPLEFT as i32,
                viewport,
                label_text.as_ptr(),
                value_text.as_ptr(),
                gl.con.as_ref(),
            );
        }
        sys::mjr_readPixels(
            rgb.as_mut_ptr(),
            depth_raw.as_mut().map_or(std::ptr::null_mut(), |d| d.as_mut_ptr()),
            viewport,
            gl.con.as_ref(),
        );
    }
    flip_rows(rgb, width * 3);
    if let (Some(out), Some(raw)) = (depth, depth_raw) {
        // OpenGL's window depth d ∈ [0, 1] of a perspective projection with clip planes n, f
        // (MuJoCo: znear, zfar times the model's extent) is d = (1/n − 1/z)/(1/n − 1/f), so the
        // distance along the view axis is z = n / (1 − d (1 − n/f)).
        let m = data.model().raw();
        let extent = m.stat.extent;
        let near = m.vis.map.znear as f64 * extent;
        let far = m.vis.map.zfar as f64 * extent;
        for (o, &d) in out.iter_mut().zip(&raw) {
            *o = (near / (1.0 - d as f64 * (1.0 - near / far))) as f32;
        }
        flip_rows(out, width);
    }
    Ok(())
}

fn cstring(s: &str) -> std::ffi::CString {
    std::ffi::CString::new(s.replace('\0', " ")).expect("NULs replaced")
}

fn join_lines(lines: &[std::ffi::CString]) -> std::ffi::CString {
    let joined: Vec<&str> = lines.iter().map(|c| c.to_str().unwrap_or("")).collect();
    cstring(&joined.join("\n"))
}

/// GL reads rows bottom first; images are stored top first.
fn flip_rows<T: Copy>(buf: &mut [T], row: usize) {
    let rows = buf.len() / row;
    for r in 0..rows / 2 {
        let (top, bottom) = buf.split_at_mut((rows - 1 - r) * row);
        top[r * row..(r + 1) * row].swap_with_slice(&mut bottom[..row]);
    }
}

#[cfg(test)]
mod tests {
    use super::flip_rows;

    #[test]
    fn flip_rows_reverses_row_order() {
        let mut v = vec![1, 2, 3, 4, 5, 6];
        flip_rows(&mut v, 2);
        assert_eq!(v, vec![5, 6, 3, 4, 1, 2]);
        let mut v = vec![1, 2, 3, 4];
        flip_rows(&mut v, 2);
        assert_eq!(v, vec![3, 4, 1, 2]);
    }
}
