//! Pixel observations for every env: `obs_mode = "state" | "pixels" | "state+pixels"` and a
//! `pixels` table (camera, size, frame stack), rendered by the headless renderer on whichever
//! thread steps the env (the batch's workers) into the step's rows.
//!
//! | key | default | what |
//! |---|---|---|
//! | `obs_mode` | `"state"` | `state`: the env's f32 observation only; `pixels`: images only (the f32 observation is empty); `state+pixels`: both |
//! | `pixels.camera` | the env's default camera | one of the env's cameras (`ferrogym frame ENV --camera all` shows them) |
//! | `pixels.width`, `pixels.height` | 84, 84 | image size, pixels (8 to 1024) |
//! | `pixels.frame_stack` | 1 | consecutive frames stacked along the channels, oldest first (1 to 16); at reset every slot holds the first frame |
//!
//! Each row's image is uint8 `[height, width, 3·frame_stack]`, top row first, as
//! [`PixelSpec`] describes it. The env's render markers (a goal, a desired pose) are drawn: what
//! the task aims at is part of what the agent sees. Shadows and multisampling stay off. Each env
//! owns its renderer (an EGL context, made current only while it draws), so envs with their own
//! model copies (domain randomisation) never make one another's GL state again.

use serde::{Deserialize, Serialize};

use super::{Env, EnvSpec, EnvState, PixelSpec, SnapshotReader, SnapshotWriter, StepOutcome, TensorSpec};
use crate::mujoco::render::{CameraView, Marker, NamedCamera, RenderQuality, Renderer, Shot};
use crate::mujoco::Data;
use crate::rng::EnvRng;
use crate::{Error, Result};

/// What one env's renderer holds, charged to the session's memory budget: measured 13 MB of
/// RSS per pixel-observing cart-pole env under llvmpipe (`ferrogym bench mjcf --set
/// obs_mode=pixels`: the EGL context, MuJoCo's GL state with a token shadow map, the scene's
/// geom buffer), rounded up.
pub const RENDERER_BYTES: u64 = 16 << 20;

/// The config key naming what an env observes.
pub const MODE_KEY: &str = "obs_mode";
/// The config key of the image settings.
pub const PIXELS_KEY: &str = "pixels";

/// What an env observes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum ObsMode {
    /// The env's own f32 observation.
    #[default]
    #[serde(rename = "state")]
    State,
    /// Images only.
    #[serde(rename = "pixels")]
    Pixels,
    /// The f32 observation and images.
    #[serde(rename = "state+pixels")]
    StatePixels,
}

/// The `pixels` table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PixelConfig {
    /// Camera name; empty for the env's default camera.
    pub camera: String,
    /// Image width, pixels (default 84).
    pub width: usize,
    /// Image height, pixels (default 84).
    pub height: usize,
    /// Frames stacked along the channels (default 1).
    pub frame_stack: usize,
}

impl Default for PixelConfig {
    fn default() -> Self {
        PixelConfig { camera: String::new(), width: 84, height: 84, frame_stack: 1 }
    }
}

/// The image settings of a config, where it asks for images.
#[derive(Clone, Debug, PartialEq)]
pub struct PixelRequest {
    /// Whether the f32 observation stays.
    pub mode: ObsMode,
    /// The image settings.
    pub config: PixelConfig,
}

impl PixelRequest {
    /// Bytes of the images one env keeps (a frame and the stack).
    pub fn image_bytes(&self) -> u64 {
        let c = &self.config;
        (c.width * c.height * 3 * (1 + c.frame_stack)) as u64
    }
}

fn config_error(env: &str, message: String) -> Error {
    Error::InvalidConfig { env: env.into(), message }
}

/// Takes `obs_mode` and `pixels` out of a config map: None when the env observes state only.
///
/// # Errors
/// [`Error::InvalidConfig`] for an unknown mode, a malformed table, sizes out of range, or a
/// `pixels` table with `obs_mode = "state"`.
pub fn take_request(env: &str, map: &mut serde_json::Map<String, serde_json::Value>) -> Result<Option<PixelRequest>> {
    let mode = match map.remove(MODE_KEY) {
        None => ObsMode::State,
        Some(v) => serde_json::from_value(v.clone()).map_err(|_| {
            config_error(env, format!("{MODE_KEY} must be \"state\", \"pixels\" or \"state+pixels\", got {v}"))
        })?,
    };
    let table = map.remove(PIXELS_KEY);
    if mode == ObsMode::State {
        return match table {
            Some(_) => Err(config_error(
                env,
                format!(
                    "{PIXELS_KEY} is set but {MODE_KEY} is \"state\": set {MODE_KEY} to \"pixels\" or \"state+pixels\""
                ),
            )),
            None => Ok(None),
        };
    }
    let config: PixelConfig = match table {
        None => PixelConfig::default(),
        Some(v) => serde_json::from_value(v).map_err(|e| config_error(env, format!("{PIXELS_KEY}: {e}")))?,
    };
    for (name, v, lo, hi) in [
        ("width", config.width, 8, 1024),
        ("height", config.height, 8, 1024),
        ("frame_stack", config.frame_stack, 1, 16),
    ] {
        if !(lo..=hi).contains(&v) {
            return Err(config_error(env, format!("{PIXELS_KEY}.{name} must be in {lo}..={hi}, got {v}")));
        }
    }
    Ok(Some(PixelRequest { mode, config }))
}

/// The two fields as env listings show them.
pub fn config_fields() -> Vec<super::ConfigField> {
    vec![
        super::ConfigField {
            name: MODE_KEY,
            type_name: "String",
            default: "state".into(),
            unit: "",
            doc:
                "What the env observes: state (its f32 observation), pixels (uint8 images only) or state+pixels (both)."
                    .into(),
            choices: vec!["state", "pixels", "state+pixels"],
        },
        super::ConfigField {
            name: PIXELS_KEY,
            type_name: "map",
            default: serde_json::to_value(PixelConfig::default()).expect("serialises"),
            unit: "table",
            doc:
                "Images when obs_mode has pixels: camera (\"\": the env's default), width and height (pixels, 8–1024), \
                  frame_stack (1–16 frames along the channels, oldest first)."
                    .into(),
            choices: Vec::new(),
        },
    ]
}

/// An env observed through a camera (see the [module docs](self)).
pub struct Pixels {
    inner: Box<dyn Env>,
    spec: EnvSpec,
    request: PixelRequest,
    camera: CameraView,
    renderer: Renderer,
    /// One rendered frame, `height × width × 3`.
    frame: Vec<u8>,
    /// The stacked image handed out, `height × width × 3·frame_stack`.
    stack: Vec<u8>,
    /// The inner env's observation where `obs_mode = "pixels"` drops it.
    state: Vec<f32>,
}

impl Pixels {
    /// Wraps `inner`, rendering `request`'s camera.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] for a camera the env lacks; a renderer that cannot start (no EGL)
    /// as [`crate::mujoco::MjError::Render`].
    pub fn new(inner: Box<dyn Env>, request: PixelRequest) -> Result<Pixels> {
        let id = inner.spec().id.clone();
        let cameras: Vec<NamedCamera> = inner.cameras();
        let chosen = if request.config.camera.is_empty() {
            cameras.first()
        } else {
            cameras.iter().find(|c| c.name == request.config.camera)
        };
        let chosen = chosen.ok_or_else(|| {
            let names: Vec<&str> = cameras.iter().map(|c| c.name.as_str()).collect();
            config_error(
                &id,
                format!(
                    "{PIXELS_KEY}.camera: {:?} is not one of this env's cameras: {}",
                    request.config.camera,
                    names.join(", ")
                ),
            )
        })?;
        let c = &request.config;
        let mut spec = inner.spec().clone();
        let pixel_spec = PixelSpec {
            height: c.height,
            width: c.width,
            channels: 3 * c.frame_stack,
            frame_stack: c.frame_stack,
            camera: chosen.name.clone(),
        };
        let state = vec![0.0; spec.observation.size()];
        if request.mode == ObsMode::Pixels {
            spec.observation = TensorSpec::from_fields("observation", Vec::new());
        }
        let renderer = Renderer::new(RenderQuality::default())?;
        Ok(Pixels {
            frame: vec![0; c.height * c.width * 3],
            stack: vec![0; pixel_spec.size()],
            camera: chosen.view.clone(),
            spec: EnvSpec { pixels: Some(pixel_spec), ..spec },
            renderer,
            state,
            request,
            inner,
        })
    }

    /// Renders the current state into `frame`.
    fn render(&mut self) -> Result<()> {
        let c = &self.request.config;
        let markers: Vec<Marker> = self.inner.markers();
        let shot = Shot { camera: &self.camera, width: c.width, height: c.height, overlay: &[], markers: &markers };
        self.renderer.render(self.inner.physics_data(), &shot, &mut self.frame, None)?;
        Ok(())
    }

    /// Pushes the new frame into the stack (every slot at the start of an episode).
    fn push_frame(&mut self, first: bool) {
        let k = self.request.config.frame_stack;
        let pixel_bytes = 3 * k;
        for (px, rgb) in self.stack.chunks_exact_mut(pixel_bytes).zip(self.frame.chunks_exact(3)) {
            if first {
                for slot in px.chunks_exact_mut(3) {
                    slot.copy_from_slice(rgb);
                }
            } else {
                px.copy_within(3.., 0);
                px[pixel_bytes - 3..].copy_from_slice(rgb);
            }
        }
    }

    fn observe(&mut self, first: bool) -> Result<()> {
        self.render()?;
        self.push_frame(first);
        Ok(())
    }
}

impl EnvState for Pixels {
    fn config_json(&self) -> serde_json::Value {
        let mut config = self.inner.config_json();
        if let serde_json::Value::Object(map) = &mut config {
            map.insert(MODE_KEY.into(), serde_json::to_value(self.request.mode).expect("serialises"));
            map.insert(PIXELS_KEY.into(), serde_json::to_value(&self.request.config).expect("serialises"));
        }
        config
    }
    fn physics_data_mut(&mut self) -> &mut Data {
        self.inner.physics_data_mut()
    }
    fn termination_reasons(&self) -> &'static [&'static str] {
        self.inner.termination_reasons()
    }
    /// The stacked frames (the oldest cannot be rendered again from the current state), then the
    /// inner env's state.
    fn save_state(&self, w: &mut SnapshotWriter) {
        w.u32(self.stack.len() as u32);
        w.raw(&self.stack);
        w.f32s(&self.state);
        self.inner.save_state(w);
    }
    fn restore_state(&mut self, r: &mut SnapshotReader<'_>) -> Result<()> {
        let n = r.u32("frame stack bytes")? as usize;
        if n != self.stack.len() {
            return Err(Error::InvalidArgument(format!(
                "bad snapshot: {n} bytes of stacked frames, this env's images have {}",
                self.stack.len()
            )));
        }
        self.stack.copy_from_slice(r.raw(n, "stacked frames")?);
        r.f32s_into("state observation", &mut self.state)?;
        self.inner.restore_state(r)
    }
}

impl Env for Pixels {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn physics_data(&self) -> &Data {
        self.inner.physics_data()
    }

    fn reset(&mut self, rng: &mut EnvRng, obs: &mut [f32], info: &mut [f32]) -> Result<()> {
        match self.request.mode {
            ObsMode::Pixels => self.inner.reset(rng, &mut self.state, info)?,
            _ => self.inner.reset(rng, obs, info)?,
        }
        self.observe(true)
    }

    fn step(&mut self, action: &[f32], rng: &mut EnvRng, obs: &mut [f32], info: &mut [f32]) -> Result<StepOutcome> {
        let outcome = match self.request.mode {
            ObsMode::Pixels => self.inner.step(action, rng, &mut self.state, info)?,
            _ => self.inner.step(action, rng, obs, info)?,
        };
        self.observe(false)?;
        Ok(outcome)
    }

    fn pixels(&self) -> Option<&[u8]> {
        Some(&self.stack)
    }

    fn cameras(&self) -> Vec<NamedCamera> {
        self.inner.cameras()
    }

    fn markers(&self) -> Vec<Marker> {
        self.inner.markers()
    }
}
