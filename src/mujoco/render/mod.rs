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
//!
//! Files: `mod.rs` (what a frame shows: cameras, quality, markers, [`Shot`]), `egl.rs` (the
//! process-wide EGL display and the lock on all GL work), `renderer.rs` ([`Renderer`]: its EGL
//! context, the checks before a frame), `scene.rs` (MuJoCo's GL state for one model, the camera,
//! drawing a frame with its markers and overlay, reading RGB and depth back).
//!
//! [`Data`]: super::Data
//! [`MjError::Render`]: super::MjError::Render

mod egl;
mod renderer;
mod scene;

use super::BodyId;

pub use renderer::Renderer;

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
    /// None: a sphere. Some((axis, half_length)): a capsule of `radius` along the unit `axis`
    /// (world frame), its cylinder `half_length` m each side of `pos` — a pose's orientation.
    pub axis: Option<([f64; 3], f64)>,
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
