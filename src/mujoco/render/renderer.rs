//! [`Renderer`]: one EGL context made current only for the duration of a call, the checks before a
//! frame, and the GL state it keeps between frames.

use std::ffi::{c_char, CStr};
use std::sync::Arc;

use khronos_egl as egl;

use super::egl::{display, EglDisplay, GL_LOCK};
use super::scene::{draw, free_gl, make_gl, mjv_camera, Gl};
use super::{RenderQuality, Shot, MAX_FRAME_SIDE};
use crate::mujoco::{Data, MjError};

/// An offscreen renderer (see the [module docs](super)).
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
        crate::mujoco::init()?;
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

    /// Changes the quality; a different sample count, or shadows turned on or off (the shadow
    /// map is only allocated full size with shadows), remakes the GL state at the next frame.
    ///
    /// # Errors
    /// [`MjError::Invalid`] for more than 16 samples.
    pub fn set_quality(&mut self, quality: RenderQuality) -> Result<(), MjError> {
        check_samples(quality)?;
        if quality.samples != self.quality.samples || quality.shadows != self.quality.shadows {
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
