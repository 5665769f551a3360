//! The environment contract: [`Env`] (a spec, a reset and a step into caller-owned buffers),
//! what a step produces ([`StepOutcome`]) and why an episode ends ([`EndReason`]).

use std::sync::Arc;

use super::{EnvSpec, EnvState};
use crate::mujoco::render::{CameraView, Marker, NamedCamera};
use crate::mujoco::{Data, Model, Warning};
use crate::rng::EnvRng;
use crate::Result;

/// Why an episode ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EndReason {
    /// The task reached a terminal state (success or failure); named by the env.
    Terminated(&'static str),
    /// The episode reached `max_episode_steps`.
    TimeLimit,
    /// MuJoCo found NaN/Inf/huge values and reset the state; the episode is truncated.
    Unstable(Warning),
}

impl EndReason {
    /// Short stable name, e.g. "time_limit" or "unstable:bad_qacc".
    pub fn describe(&self) -> String {
        match self {
            EndReason::Terminated(why) => format!("terminated:{why}"),
            EndReason::TimeLimit => "time_limit".into(),
            EndReason::Unstable(w) => format!("unstable:{}", w.name()),
        }
    }
}

/// What one env step produced besides the observation and info.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepOutcome {
    /// Reward of the transition.
    pub reward: f32,
    /// The task reached a terminal state: do not bootstrap.
    pub terminated: bool,
    /// The episode was cut short (time limit, physics blow-up): bootstrap.
    pub truncated: bool,
    /// Why the episode ended, when it did.
    pub end: Option<EndReason>,
}

impl StepOutcome {
    /// The outcome of a step during which MuJoCo found a blow-up and reset the state: no
    /// reward, truncated with the warning as the reason.
    pub fn unstable(w: Warning) -> Self {
        StepOutcome { reward: 0.0, terminated: false, truncated: true, end: Some(EndReason::Unstable(w)) }
    }
}

/// A simulated task.
///
/// Buffers: `obs` has `spec().observation.size()` elements, `info` has `spec().info.len()`.
/// `step` must be called after `reset`; after an outcome with `terminated` or `truncated`, call
/// `reset` before stepping again (the batch engine's autoreset does this).
pub trait Env: Send + EnvState {
    /// What this instance observes, accepts and reports.
    fn spec(&self) -> &EnvSpec;

    /// The MuJoCo state this env steps (read-only), for benchmarks that replay raw `mj_step`
    /// from the very same state beside the env (the physical limit) and for tests.
    fn physics_data(&self) -> &Data;

    /// The MuJoCo model this env steps.
    fn physics_model(&self) -> &Arc<Model> {
        self.physics_data().model()
    }

    /// Starts an episode, drawing the start state from `rng`; writes the first observation and
    /// an info row (reward terms zero).
    ///
    /// # Errors
    /// Env-specific failures (none for well-formed envs); buffers of the wrong size panic.
    fn reset(&mut self, rng: &mut EnvRng, obs: &mut [f32], info: &mut [f32]) -> Result<()>;

    /// Applies `action` for one control period.
    ///
    /// # Errors
    /// [`crate::Error::InvalidAction`] for a wrong length or a non-finite value; the env's state
    /// is then unchanged. Values outside the action bounds are clipped to them.
    fn step(&mut self, action: &[f32], rng: &mut EnvRng, obs: &mut [f32], info: &mut [f32]) -> Result<StepOutcome>;

    /// The cameras this env can be rendered from, the default first. Unless an env names its
    /// own: the model's cameras, then [`default_cameras`]'s free and tracking views.
    fn cameras(&self) -> Vec<NamedCamera> {
        let model = self.physics_model();
        let mut cams: Vec<NamedCamera> = model
            .camera_names()
            .into_iter()
            .enumerate()
            .map(|(i, name)| NamedCamera::new(&name, CameraView::Model(i)))
            .collect();
        cams.extend(default_cameras(model));
        cams
    }

    /// The image observation of the last reset or step (`spec().pixels`' layout), where the env
    /// observes pixels; None otherwise.
    fn pixels(&self) -> Option<&[u8]> {
        None
    }

    /// Render-only spheres showing what the task aims at now (a goal, a reference pose); none
    /// unless the env names some.
    fn markers(&self) -> Vec<Marker> {
        Vec::new()
    }
}

/// Views of any model: "free", MuJoCo's default overview (the model's centre from 1.5 extents,
/// 45° down), and "track", following the first body below the world at 2 extents.
pub fn default_cameras(model: &Model) -> Vec<NamedCamera> {
    let extent = model.extent().max(1e-3);
    let mut cams = vec![NamedCamera::new(
        "free",
        CameraView::Free { lookat: model.center(), distance: 1.5 * extent, azimuth: 90.0, elevation: -45.0 },
    )];
    if let Some(body) = model.bodies().nth(1) {
        cams.push(NamedCamera::new(
            "track",
            CameraView::Tracking { body, distance: 2.0 * extent, azimuth: 90.0, elevation: -20.0 },
        ));
    }
    cams
}
