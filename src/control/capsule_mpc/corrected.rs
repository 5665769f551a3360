//! The yardstick's correction on the env's own physics: each control step, the linear plan's
//! first step is simulated on [`CapsulePhysics`] (a copy of the env's physics set to the
//! observation's state), the gap between the velocity it ends at and the plan's prediction
//! becomes a disturbance force, and the plan is solved again.

use super::{CapsuleMpc, MpcSettings, Plant};
use crate::envs::capsule_track::coils::Currents;
use crate::envs::capsule_track::physics::{CapsulePhysics, CapsuleState};
use crate::envs::capsule_track::CapsuleTrackConfig;
use crate::Result;

/// The linear plan of [`CapsuleMpc`] corrected on the physics copy: each control step the
/// plan's first step is simulated from the observation, the gap between the velocity it ends
/// at and the plan's prediction becomes (`gain` of) a disturbance force, and the plan is solved
/// again, `iterations` times.
pub struct CorrectedMpc {
    physics: CapsulePhysics,
    linear: CapsuleMpc,
    /// Re-plans per control step (default `MpcSettings::corrections`, 2).
    pub iterations: usize,
    /// Share of the gap each re-plan takes up (default 1).
    pub gain: f64,
}

impl CorrectedMpc {
    /// A planner for envs of `config`.
    ///
    /// # Errors
    /// Those of [`CapsulePhysics::new`].
    pub fn new(config: &CapsuleTrackConfig, settings: MpcSettings) -> Result<CorrectedMpc> {
        let physics = CapsulePhysics::new(config)?;
        let plant = Plant::new(config, physics.stomach().clone());
        let iterations = settings.corrections;
        Ok(CorrectedMpc { physics, linear: CapsuleMpc::new(plant, settings), iterations, gain: 1.0 })
    }

    /// The last plan's current changes (A), the first the one commanded
    /// ([`CapsuleMpc::planned_changes`]).
    pub fn planned_changes(&self) -> Vec<Currents> {
        self.linear.planned_changes()
    }

    /// Forgets the last episode.
    pub fn reset(&mut self) {
        self.linear.reset();
    }

    /// The currents (A) to command after one observation row.
    pub fn next_currents(&mut self, obs: &[f32]) -> Currents {
        let state = CapsuleState::from_observation(obs, self.physics.max_current_a());
        let mut next = self.linear.next_currents(obs);
        for _ in 0..self.iterations {
            self.physics.set_state(&state);
            if !self.physics.step(&next) {
                break;
            }
            let (v, _) = self.physics.velocity();
            next = self.linear.replan_after(obs, v.xy(), self.gain);
        }
        next
    }
}
