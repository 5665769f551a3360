//! The environment contract, its spec types, the registry, and one file per environment.
//!
//! An [`Env`] is a spec, a reset and a step. It writes observations and info into buffers the
//! caller owns (the batch engine's contiguous arrays), so stepping allocates nothing. Randomness
//! comes only from the [`EnvRng`](crate::rng::EnvRng) the caller passes in, so a seed fixes a trajectory.
//! Terminated (the task ended) and truncated (time limit, or the physics blew up) are kept apart:
//! learners bootstrap on truncation and not on termination.
//!
//! env.rs holds the contract ([`Env`], [`StepOutcome`], [`EndReason`]); this file the helpers
//! every env uses (the episode clock, substeps, action scaling).

pub mod capsule_track;
pub mod config;
mod env;
pub mod evaluation;
pub mod memory;
pub mod mjcf;
pub mod model_files;
pub mod panda_reach;
pub mod pixels;
pub mod randomise;
pub mod registry;
pub mod servicer;
pub mod snapshot;
pub mod spec;

pub use config::{parse_config, ConfigField, ConfigType, EnvConfig};
pub use registry::{lookup, make, registry, split_common_config, CommonConfig, Controller, EnvContext, EnvEntry};
pub use snapshot::{EnvState, SnapshotReader, SnapshotWriter};
pub use spec::{EnvSpec, FieldSpec, InfoSpec, PixelSpec, TensorSpec};

pub use env::{default_cameras, EndReason, Env, StepOutcome};

use crate::mujoco::{Data, Warning};
use crate::Result;

/// Counts env steps in an episode and says when the time limit is reached.
#[derive(Clone, Copy, Debug)]
pub struct EpisodeClock {
    steps: u32,
    limit: u32,
}

impl EpisodeClock {
    /// A clock that truncates after `limit` steps.
    pub fn new(limit: u32) -> Self {
        EpisodeClock { steps: 0, limit }
    }
    /// Back to step 0.
    pub fn restart(&mut self) {
        self.steps = 0;
    }
    /// Counts one step; true when the limit is reached with it.
    pub fn tick(&mut self) -> bool {
        self.steps += 1;
        self.steps >= self.limit
    }
    /// Steps taken in this episode.
    pub fn steps(&self) -> u32 {
        self.steps
    }
    /// Writes the step count (the limit is config).
    pub fn save_state(&self, w: &mut SnapshotWriter) {
        w.u32(self.steps);
    }
    /// Reads the step count back.
    ///
    /// # Errors
    /// A malformed snapshot, or a count past the limit.
    pub fn restore_state(&mut self, r: &mut SnapshotReader<'_>) -> Result<()> {
        let steps = r.u32("episode clock")?;
        if steps > self.limit {
            return Err(crate::Error::InvalidArgument(format!(
                "bad snapshot: episode clock at step {steps}, past this env's limit {}",
                self.limit
            )));
        }
        self.steps = steps;
        Ok(())
    }
}

impl EndReason {
    /// The reason [`EndReason::describe`] named, given the env's termination reasons.
    ///
    /// # Errors
    /// [`crate::Error::InvalidArgument`] for a name this env does not produce.
    pub fn from_description(name: &str, terminations: &[&'static str]) -> Result<EndReason> {
        if name == "time_limit" {
            return Ok(EndReason::TimeLimit);
        }
        if let Some(w) = name.strip_prefix("unstable:").and_then(|w| Warning::ALL.into_iter().find(|x| x.name() == w)) {
            return Ok(EndReason::Unstable(w));
        }
        if let Some(t) = name.strip_prefix("terminated:").and_then(|t| terminations.iter().find(|x| **x == t)) {
            return Ok(EndReason::Terminated(t));
        }
        Err(crate::Error::InvalidArgument(format!("bad snapshot: end reason {name:?} is not one this env gives")))
    }
}

/// Runs `n` physics steps, calling `before_each` ahead of each (to apply controls or forces that
/// depend on the current state). Stops at the first step after which MuJoCo reset a blown-up
/// state and returns that warning.
///
/// Afterwards body and site poses are recomputed from the final qpos (`mj_kinematics`): after
/// `mj_step` MuJoCo's poses describe the start of the last step, and observations and rewards
/// built from them would lag qpos by one physics step.
pub fn run_substeps(data: &mut Data, n: u32, mut before_each: impl FnMut(&mut Data)) -> Option<Warning> {
    for _ in 0..n {
        before_each(data);
        if let Some(bad) = data.step().instability() {
            return Some(bad);
        }
    }
    data.kinematics();
    None
}

/// Runs `n` physics steps split as MuJoCo's `mj_step1` / `mj_step2`, calling `control` in
/// between: `control` sees poses, centres of mass and bias forces of the *current* state (not
/// the previous step's) and sets ctrl / qfrc_applied / xfrc_applied for this step. This is
/// MuJoCo's documented way to run state-feedback controllers; it requires the Euler integrator
/// (MuJoCo falls back to Euler otherwise). Stops at the first blow-up as [`run_substeps`] does,
/// and recomputes poses from the final qpos at the end.
pub fn run_controlled_substeps(data: &mut Data, n: u32, mut control: impl FnMut(&mut Data)) -> Option<Warning> {
    for _ in 0..n {
        if let Some(bad) = data.step1().instability() {
            return Some(bad);
        }
        control(data);
        if let Some(bad) = data.step2().instability() {
            return Some(bad);
        }
    }
    data.kinematics();
    None
}

/// Maps actions in [-1, 1] to a range `(low, high)`: -1 → low, 1 → high; values outside
/// [-1, 1] are clipped first.
pub fn scale_action(a: f32, low: f64, high: f64) -> f64 {
    let a = f64::from(a.clamp(-1.0, 1.0));
    0.5 * (high + low) + 0.5 * (high - low) * a
}
