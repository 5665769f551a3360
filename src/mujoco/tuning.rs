//! Changing a model's physical parameters while envs run on it: the writable parameter arrays
//! domain randomisation draws into, copying a shared model on write ([`Data::tune_model`]) and
//! recomputing what MuJoCo derives from them (`mj_setConst`).

use std::ptr::NonNull;
use std::sync::{Arc, OnceLock};

use super::{raw_slice, raw_slice_mut, sys, Data, Model};

/// Parameters per actuator in `actuator_gainprm` (`mjNGAIN`).
pub const GAIN_PARAMS: usize = sys::mjNGAIN as usize;
/// Parameters per actuator in `actuator_biasprm` (`mjNBIAS`).
pub const BIAS_PARAMS: usize = sys::mjNBIAS as usize;

impl Clone for Model {
    /// A deep copy (`mj_copyModel`): the same sizes and values in a buffer of its own.
    fn clone(&self) -> Model {
        // SAFETY: `self` is a valid model, only read; with a null destination mj_copyModel
        // allocates a new model of the same sizes and copies every array into it (or calls
        // mju_error, whose handler does not return). The copy is owned by nothing else.
        let raw = unsafe { sys::mj_copyModel(std::ptr::null_mut(), self.as_ptr()) };
        let raw = NonNull::new(raw).expect("mj_copyModel returned null");
        let data_bytes = OnceLock::new();
        if let Some(bytes) = self.data_bytes.get() {
            let _ = data_bytes.set(*bytes);
        }
        Model { raw, source: self.source.clone(), requested: self.requested, data_bytes }
    }
}

impl Model {
    /// Body masses in kg (nbody), writable while the model is not shared. [`Data::tune_model`]
    /// recomputes what derives from them (subtree masses, inverse weights).
    pub fn body_mass_mut(&mut self) -> &mut [f64] {
        let m = self.raw();
        // SAFETY: MuJoCo allocates body_mass with nbody elements; `&mut self` is the only reference.
        unsafe { raw_slice_mut(m.body_mass, m.nbody as usize) }
    }
    /// Actuator gain parameters (nu × [`GAIN_PARAMS`]); `gainprm[0]` is the gain of MuJoCo's
    /// fixed-gain actuators (motor gear force per control, a servo's kp).
    pub fn actuator_gainprm(&self) -> &[f64] {
        let m = self.raw();
        // SAFETY: MuJoCo allocates actuator_gainprm with nu × mjNGAIN elements; `&self` only reads.
        unsafe { raw_slice(m.actuator_gainprm, m.nu as usize * GAIN_PARAMS) }
    }
    /// Actuator gain parameters, writable while the model is not shared.
    pub fn actuator_gainprm_mut(&mut self) -> &mut [f64] {
        let m = self.raw();
        // SAFETY: as for the read accessor; `&mut self` is the only reference.
        unsafe { raw_slice_mut(m.actuator_gainprm, m.nu as usize * GAIN_PARAMS) }
    }
    /// Actuator bias parameters (nu × [`BIAS_PARAMS`]): a position servo's is (0, −kp, 0), a
    /// velocity servo's (0, 0, −kv).
    pub fn actuator_biasprm(&self) -> &[f64] {
        let m = self.raw();
        // SAFETY: MuJoCo allocates actuator_biasprm with nu × mjNBIAS elements; `&self` only reads.
        unsafe { raw_slice(m.actuator_biasprm, m.nu as usize * BIAS_PARAMS) }
    }
    /// Actuator bias parameters, writable while the model is not shared.
    pub fn actuator_biasprm_mut(&mut self) -> &mut [f64] {
        let m = self.raw();
        // SAFETY: as for the read accessor; `&mut self` is the only reference.
        unsafe { raw_slice_mut(m.actuator_biasprm, m.nu as usize * BIAS_PARAMS) }
    }
    /// Sets the physics timestep (s).
    pub fn set_timestep(&mut self, seconds: f64) {
        self.raw_mut().opt.timestep = seconds;
    }
    /// Sets gravity (m/s², world frame).
    pub fn set_gravity(&mut self, g: [f64; 3]) {
        self.raw_mut().opt.gravity = g;
    }
}

impl Data {
    /// Changes this data's model with `change` (its physical parameters: the `&mut Model`
    /// methods), then recomputes the constants MuJoCo derives from them at the reference
    /// configuration (`mj_setConst`: subtree masses, the inverse weights that scale constraint
    /// softness, actuator and tendon lengths at qpos0), keeping the compiler's model statistics
    /// (`mj_setConst` in 2.2.2 would overwrite a model's `<statistic>` with its own estimate).
    ///
    /// When other envs share the model (the context's cache), it is copied first: the change
    /// reaches this data alone. The integration state is saved before and restored after, so a
    /// running simulation continues from where it was, under the new parameters.
    ///
    /// # Panics
    /// When `change` altered the model's sizes (the `&mut Model` methods cannot).
    pub fn tune_model(&mut self, change: impl FnOnce(&mut Model)) {
        let saved = self.save_state();
        let d = self.raw.as_ptr();
        let model = Arc::make_mut(&mut self.model);
        let sizes = model.counts();
        change(model);
        assert_eq!(model.counts(), sizes, "tune_model: the change altered the model's sizes");
        let stat = model.raw().stat;
        // SAFETY: `model` is this data's own model (made unique by make_mut), with the sizes the
        // data was allocated for (checked above: a copy keeps them and `change` did not alter
        // them); `d` is this data's valid mjData, not otherwise borrowed during the call.
        unsafe { sys::mj_setConst(model.raw_mut(), d) };
        model.raw_mut().stat = stat;
        self.restore_state(&saved).expect("a state saved from this data restores into it");
    }
}

impl Model {
    /// The name of object `index` of `kind`, or `None` when it has none (or is out of range).
    pub fn name_of(&self, kind: super::ObjKind, index: usize) -> Option<String> {
        let count = match kind {
            super::ObjKind::Body => self.nbody(),
            super::ObjKind::Joint => self.njnt(),
            super::ObjKind::Geom => self.ngeom(),
            super::ObjKind::Site => self.nsite(),
            super::ObjKind::Actuator => self.nu(),
            super::ObjKind::Sensor => self.raw().nsensor.max(0) as usize,
        };
        if index >= count {
            return None;
        }
        // SAFETY: the model pointer is valid and only read; the index is in range (checked
        // above). mj_id2name returns NULL or a NUL-terminated string inside the model's names
        // block, which lives as long as `self`; it is copied out at once.
        let name = unsafe {
            let p = sys::mj_id2name(self.as_ptr(), kind.raw() as i32, index as i32);
            (!p.is_null()).then(|| std::ffi::CStr::from_ptr(p).to_string_lossy().into_owned())
        };
        name.filter(|n| !n.is_empty())
    }
}
