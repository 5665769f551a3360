//! Frames of a batch's envs: camera lookup by name, one [`Renderer`] reused across calls, and
//! batch-first RGB (and depth) buffers, for the server's Render call, videos and the viewer.

use crate::batch::Batch;
use crate::mujoco::render::{RenderQuality, Renderer, Shot, MAX_FRAME_SIDE};
use crate::{Error, Result};

/// Default frame width, pixels.
pub const DEFAULT_WIDTH: usize = 320;
/// Default frame height, pixels.
pub const DEFAULT_HEIGHT: usize = 240;

/// What to render.
#[derive(Clone, Debug)]
pub struct FrameRequest {
    /// Camera name; `None` for the env's first (its default).
    pub camera: Option<String>,
    /// Width, pixels (default 320).
    pub width: usize,
    /// Height, pixels (default 240).
    pub height: usize,
    /// Also produce depth (m from the camera plane); default false.
    pub depth: bool,
    /// Draw the env's markers (goal, reference); default true.
    pub markers: bool,
    /// Shadow mapping (about 5–15× slower in software); default false.
    pub shadows: bool,
    /// Text rows (label, value) over every frame; default none.
    pub overlay: Vec<(String, String)>,
}

impl Default for FrameRequest {
    fn default() -> Self {
        FrameRequest {
            camera: None,
            width: DEFAULT_WIDTH,
            height: DEFAULT_HEIGHT,
            depth: false,
            markers: true,
            shadows: false,
            overlay: Vec::new(),
        }
    }
}

/// Rendered frames, batch-first.
#[derive(Clone, Debug, Default)]
pub struct Frames {
    /// The camera used.
    pub camera: String,
    /// Frames rendered.
    pub rows: usize,
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// `rows × height × width × 3` bytes, top row first.
    pub rgb: Vec<u8>,
    /// `rows × height × width` metres, when asked.
    pub depth: Option<Vec<f32>>,
}

/// The camera names env 0 of `batch` offers (every env of a batch has the same), default first.
pub fn camera_names(batch: &Batch) -> Vec<String> {
    batch.with_env(0, |env| env.cameras().into_iter().map(|c| c.name).collect())
}

/// Renders envs of a batch; keeps its GL state between calls.
pub struct BatchRenderer {
    renderer: Renderer,
    quality: RenderQuality,
}

impl BatchRenderer {
    /// A renderer (opens EGL on first use in the process).
    ///
    /// # Errors
    /// [`crate::mujoco::MjError::Render`] when the machine has no EGL/OpenGL driver.
    pub fn new() -> Result<Self> {
        let quality = RenderQuality::default();
        Ok(BatchRenderer { renderer: Renderer::new(quality)?, quality })
    }

    /// "EGL device N" or "surfaceless (software)", and the GL renderer string.
    ///
    /// # Errors
    /// When the context cannot be made current.
    pub fn describe(&mut self) -> Result<String> {
        let gl = self.renderer.gl_renderer()?;
        Ok(format!("{} · {gl}", self.renderer.platform()))
    }

    /// Renders envs `ids` of `batch` as `req` says into `out` (its buffers are reused).
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] for an env id out of range, an unknown camera or a frame size
    /// outside 1..=4096; rendering errors from the GL layer.
    pub fn render_into(&mut self, batch: &Batch, ids: &[usize], req: &FrameRequest, out: &mut Frames) -> Result<()> {
        let (w, h) = (req.width, req.height);
        if w == 0 || h == 0 || w > MAX_FRAME_SIDE || h > MAX_FRAME_SIDE {
            return Err(Error::InvalidArgument(format!(
                "a frame is 1 to {MAX_FRAME_SIDE} pixels wide and high, not {w}×{h}"
            )));
        }
        if let Some(&bad) = ids.iter().find(|&&i| i >= batch.num_envs()) {
            return Err(Error::InvalidArgument(format!(
                "env id {bad} out of range: this batch has envs 0..{}",
                batch.num_envs()
            )));
        }
        let quality = RenderQuality { shadows: req.shadows, ..self.quality };
        self.renderer.set_quality(quality)?;
        out.rows = ids.len();
        out.width = w;
        out.height = h;
        out.rgb.resize(ids.len() * w * h * 3, 0);
        match (&mut out.depth, req.depth) {
            (Some(d), true) => d.resize(ids.len() * w * h, 0.0),
            (d, true) => *d = Some(vec![0.0; ids.len() * w * h]),
            (d, false) => *d = None,
        }
        for (row, &i) in ids.iter().enumerate() {
            let rgb = &mut out.rgb[row * w * h * 3..(row + 1) * w * h * 3];
            let depth = out.depth.as_mut().map(|d| &mut d[row * w * h..(row + 1) * w * h]);
            let renderer = &mut self.renderer;
            let camera = batch.with_env(i, |env| -> Result<String> {
                let cameras = env.cameras();
                let cam = match &req.camera {
                    None => cameras.first(),
                    Some(name) => cameras.iter().find(|c| &c.name == name),
                }
                .ok_or_else(|| {
                    let names: Vec<&str> = cameras.iter().map(|c| c.name.as_str()).collect();
                    Error::InvalidArgument(format!(
                        "unknown camera {}: this env has {}",
                        crate::error::quoted(req.camera.as_deref().unwrap_or("")),
                        names.join(", ")
                    ))
                })?;
                let markers = if req.markers { env.markers() } else { Vec::new() };
                let shot = Shot { camera: &cam.view, width: w, height: h, overlay: &req.overlay, markers: &markers };
                renderer.render(env.physics_data(), &shot, rgb, depth)?;
                Ok(cam.name.clone())
            })?;
            out.camera = camera;
        }
        Ok(())
    }

    /// Renders envs `ids` of `batch` as `req` says.
    ///
    /// # Errors
    /// See [`BatchRenderer::render_into`].
    pub fn render(&mut self, batch: &Batch, ids: &[usize], req: &FrameRequest) -> Result<Frames> {
        let mut out = Frames::default();
        self.render_into(batch, ids, req, &mut out)?;
        Ok(out)
    }
}
