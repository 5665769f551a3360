//! The servicer's own state in a snapshot: the controller's set-points and lock, the episode's
//! draw (tumble, sync, goal, observation offsets), the previous potential, the clock and the last
//! observation.

use nalgebra::{Matrix3, Rotation3, Vector3};

use super::control::ARM_JOINTS;
use super::ServicerEnv;
use crate::envs::{EnvState, SnapshotReader, SnapshotWriter};
use crate::mujoco::Data;
use crate::{Error, Result};

fn write_rotation(w: &mut SnapshotWriter, r: &Rotation3<f64>) {
    w.f64s(r.matrix().as_slice());
}

fn read_rotation(r: &mut SnapshotReader<'_>, what: &str) -> Result<Rotation3<f64>> {
    Ok(Rotation3::from_matrix_unchecked(Matrix3::from_column_slice(&r.f64_array::<9>(what)?)))
}

fn read_vector(r: &mut SnapshotReader<'_>, what: &str) -> Result<Vector3<f64>> {
    Ok(Vector3::from(r.f64_array::<3>(what)?))
}

impl EnvState for ServicerEnv {
    fn config_json(&self) -> serde_json::Value {
        serde_json::to_value(&self.config).expect("configs serialise")
    }
    fn physics_data_mut(&mut self) -> &mut Data {
        &mut self.data
    }
    fn termination_reasons(&self) -> &'static [&'static str] {
        &["collision"]
    }

    fn save_state(&self, w: &mut SnapshotWriter) {
        let c = &self.controller;
        w.f64s(&c.q);
        w.f64s(&c.qd);
        w.bool(c.lock.is_some());
        let (joint, angle) = c.lock.unwrap_or((0, 0.0));
        w.u32(joint as u32);
        w.f64(angle);
        let e = &self.episode;
        w.f64s(e.target_spin.as_slice());
        w.f64s(e.sync.l_hat.as_slice());
        w.f64(e.sync.distance);
        w.f64(e.sync.sync_rate);
        write_rotation(w, &e.sync.offset);
        w.f64s(e.goal.grasp_t.as_slice());
        w.f64s(e.goal.normal_t.as_slice());
        write_rotation(w, &e.goal.rot_t);
        w.f64s(&e.noise_offset);
        w.f64(self.potential);
        self.clock.save_state(w);
        w.f32s(&self.last_obs);
    }

    fn restore_state(&mut self, r: &mut SnapshotReader<'_>) -> Result<()> {
        let q = r.f64_array::<ARM_JOINTS>("joint set-points")?;
        let qd = r.f64_array::<ARM_JOINTS>("joint rate set-points")?;
        let locked = r.bool("lock flag")?;
        let joint = r.u32("locked joint")? as usize;
        let angle = r.f64("lock angle")?;
        if joint >= ARM_JOINTS {
            return Err(Error::InvalidArgument(format!("bad snapshot: locked joint index {joint}, the arm has 7")));
        }
        let mut e = self.episode;
        e.target_spin = read_vector(r, "target spin")?;
        e.sync.l_hat = read_vector(r, "momentum axis")?;
        e.sync.distance = r.f64("sync distance")?;
        e.sync.sync_rate = r.f64("sync rate")?;
        e.sync.offset = read_rotation(r, "sync offset")?;
        e.goal.grasp_t = read_vector(r, "grasp point")?;
        e.goal.normal_t = read_vector(r, "face normal")?;
        e.goal.rot_t = read_rotation(r, "goal attitude")?;
        e.noise_offset = r.f64_array("observation offsets")?;
        let potential = r.f64("potential")?;
        self.clock.restore_state(r)?;
        r.f32s_into("last observation", &mut self.last_obs)?;
        self.controller.q = q;
        self.controller.qd = qd;
        self.controller.lock = locked.then_some((joint, angle));
        self.episode = e;
        self.potential = potential;
        Ok(())
    }
}
