//! [`PhysicsState`]: a copy of one [`Data`]'s integration state, restorable bit for bit.
//!
//! MuJoCo 2.2.2 has no `mj_getState`/`mj_setState`. What a step reads from the previous one is:
//! time, qpos, qvel, act, the solver's warmstart `qacc_warmstart`, and the user inputs ctrl,
//! qfrc_applied, xfrc_applied, mocap_pos/quat and userdata. Everything else in `mjData` is
//! recomputed from those by the next step's forward pass. Without the warmstart a restored run
//! drifts (measured: 4e-16 after 500 contact-rich steps); `mj_forward` overwrites the warmstart, so
//! [`Data::restore_state`] writes the state back after the forward pass it runs to make poses and
//! other derived quantities current.

use super::{raw_slice, raw_slice_mut, Data, MjError};

/// The names of [`PhysicsState::arrays`], in order.
const STATE_ARRAYS: [&str; 10] = [
    "qpos",
    "qvel",
    "act",
    "qacc_warmstart",
    "ctrl",
    "qfrc_applied",
    "xfrc_applied",
    "mocap_pos",
    "mocap_quat",
    "userdata",
];

/// The integration state of one [`Data`]: what the next step depends on.
#[derive(Clone, Debug, PartialEq)]
pub struct PhysicsState {
    /// Simulation time (s).
    pub time: f64,
    /// The arrays named by [`PhysicsState::NAMES`], in that order, each as long as the model
    /// makes it.
    pub arrays: [Vec<f64>; 10],
}

impl PhysicsState {
    /// The array names, in [`PhysicsState::arrays`] order.
    pub const NAMES: [&'static str; 10] = STATE_ARRAYS;
}

impl Data {
    /// The length of each state array for this data's model, in [`PhysicsState::NAMES`] order.
    pub fn state_lengths(&self) -> [usize; 10] {
        let m = self.model().raw();
        let n = |x: i32| x.max(0) as usize;
        [
            n(m.nq),
            n(m.nv),
            n(m.na),
            n(m.nv),
            n(m.nu),
            n(m.nv),
            6 * n(m.nbody),
            3 * n(m.nmocap),
            4 * n(m.nmocap),
            n(m.nuserdata),
        ]
    }

    fn state_pointers(&self) -> [*mut f64; 10] {
        let d = self.raw();
        [
            d.qpos,
            d.qvel,
            d.act,
            d.qacc_warmstart,
            d.ctrl,
            d.qfrc_applied,
            d.xfrc_applied,
            d.mocap_pos,
            d.mocap_quat,
            d.userdata,
        ]
    }

    /// A copy of the integration state.
    pub fn save_state(&self) -> PhysicsState {
        let lengths = self.state_lengths();
        let pointers = self.state_pointers();
        // SAFETY: each pointer is an array mj_makeData allocated with exactly the length
        // `state_lengths` gives for this data's model (kept alive by `self`); `&self` rules out
        // writers while it is copied.
        let arrays = std::array::from_fn(|k| unsafe { raw_slice(pointers[k], lengths[k]) }.to_vec());
        PhysicsState { time: self.time(), arrays }
    }

    /// Writes `state` back: the next step continues exactly as it would have from the saved
    /// data. Derived quantities (poses, forces, …) are recomputed by `mj_forward`, after which the
    /// state is written again (the forward pass overwrites `qacc_warmstart`).
    ///
    /// # Errors
    /// [`MjError::Invalid`] when an array's length differs from this model's or a value is not
    /// finite; the data is then unchanged.
    pub fn restore_state(&mut self, state: &PhysicsState) -> Result<(), MjError> {
        let lengths = self.state_lengths();
        for (k, (array, len)) in state.arrays.iter().zip(lengths).enumerate() {
            if array.len() != len {
                return Err(MjError::Invalid(format!(
                    "state array {} has {} values, this model needs {len}",
                    STATE_ARRAYS[k],
                    array.len()
                )));
            }
            if let Some(i) = array.iter().position(|v| !v.is_finite()) {
                return Err(MjError::Invalid(format!("state array {}[{i}] is {}", STATE_ARRAYS[k], array[i])));
            }
        }
        if !state.time.is_finite() {
            return Err(MjError::Invalid(format!("state time is {}", state.time)));
        }
        self.write_state(state);
        let _ = self.forward();
        self.write_state(state);
        Ok(())
    }

    /// Writes `state` into the data without recomputing what derives from it: all that a
    /// replay needs right before `mj_step`, which recomputes poses and forces from the state
    /// itself (a state saved just before a step, written back, gives that step bit for bit).
    /// Cheaper than [`Data::restore_state`] (no `mj_forward`); positions, contacts and other
    /// derived fields are stale until the next step or forward pass.
    ///
    /// # Errors
    /// [`MjError::Invalid`] when an array's length differs from this model's; the data is then
    /// unchanged.
    pub fn write_state_for_step(&mut self, state: &PhysicsState) -> Result<(), MjError> {
        for (k, (array, len)) in state.arrays.iter().zip(self.state_lengths()).enumerate() {
            if array.len() != len {
                return Err(MjError::Invalid(format!(
                    "state array {} has {} values, this model needs {len}",
                    STATE_ARRAYS[k],
                    array.len()
                )));
            }
        }
        self.write_state(state);
        Ok(())
    }

    /// Copies `state` (lengths checked by the caller) into the data.
    fn write_state(&mut self, state: &PhysicsState) {
        let lengths = self.state_lengths();
        let pointers = self.state_pointers();
        for (k, array) in state.arrays.iter().enumerate() {
            // SAFETY: as in `save_state`; the ten arrays are distinct allocations inside the
            // data's buffer, so each mutable borrow is the only one into its array, and `&mut
            // self` rules out any other reference into the data. `array` has `lengths[k]` values
            // (checked by `restore_state`).
            unsafe { raw_slice_mut(pointers[k], lengths[k]) }.copy_from_slice(array);
        }
        self.set_time(state.time);
    }
}
