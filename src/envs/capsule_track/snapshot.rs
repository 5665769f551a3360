//! The capsule env's own state in a snapshot: the coil currents, the desired-motion generator,
//! the localiser (pose estimate and the Hall estimator's start point), the last magnetic load,
//! the previous position, the clock and the last observation.

use nalgebra::{Vector2, Vector3};

use super::coils::Currents;
use super::trajectory::Motion;
use super::CapsuleTrackEnv;
use crate::envs::{EnvState, SnapshotReader, SnapshotWriter};
use crate::mujoco::Data;
use crate::Result;

fn v3(r: &mut SnapshotReader<'_>, what: &str) -> Result<Vector3<f64>> {
    Ok(Vector3::from(r.f64_array::<3>(what)?))
}

fn v2(r: &mut SnapshotReader<'_>, what: &str) -> Result<Vector2<f64>> {
    Ok(Vector2::from(r.f64_array::<2>(what)?))
}

/// The motion's axis rate: 3 components (x, y, z); snapshots written before rotations about z
/// existed hold 2 (x, y), read with ω_z = 0.
fn axis_rate(r: &mut SnapshotReader<'_>) -> Result<Vector3<f64>> {
    let v = r.f64s("motion axis rate")?;
    match v.len() {
        2 => Ok(Vector3::new(v[0], v[1], 0.0)),
        3 => Ok(Vector3::new(v[0], v[1], v[2])),
        n => Err(crate::Error::InvalidArgument(format!(
            "bad snapshot: motion axis rate has {n} components, expected 2 or 3"
        ))),
    }
}

impl EnvState for CapsuleTrackEnv {
    fn config_json(&self) -> serde_json::Value {
        serde_json::to_value(&self.config).expect("configs serialise")
    }
    fn physics_data_mut(&mut self) -> &mut Data {
        &mut self.data
    }
    fn termination_reasons(&self) -> &'static [&'static str] {
        &["left_workspace"]
    }

    fn save_state(&self, w: &mut SnapshotWriter) {
        w.f64s(self.currents.as_slice());
        let m = &self.motion;
        w.f64s(m.start_p.as_slice());
        w.f64s(m.start_w.as_slice());
        w.f64s(m.v.as_slice());
        w.f64s(m.omega.as_slice());
        w.f64(m.duration);
        w.f64(m.elapsed);
        w.u32(self.motion_id);
        w.f64s(self.prev_p.as_slice());
        let e = &self.estimate;
        for v in [&e.position, &e.axis, &e.velocity, &e.angular_velocity] {
            w.f64s(v.as_slice());
        }
        let hall = self.hall.estimator_state();
        w.bool(hall.is_some());
        w.f64s(hall.unwrap_or_default().as_slice());
        let l = &self.last_load;
        for v in [&l.field, &l.force, &l.torque] {
            w.f64s(v.as_slice());
        }
        self.clock.save_state(w);
        w.f32s(&self.last_obs);
    }

    fn restore_state(&mut self, r: &mut SnapshotReader<'_>) -> Result<()> {
        let currents = Currents::from(r.f64_array::<9>("coil currents")?);
        let motion = Motion {
            start_p: v2(r, "motion start position")?,
            start_w: v3(r, "motion start axis")?,
            v: v2(r, "motion velocity")?,
            omega: axis_rate(r)?,
            duration: r.f64("motion duration")?,
            elapsed: r.f64("motion elapsed")?,
        };
        let motion_id = r.u32("motion id")?;
        let prev_p = v3(r, "previous position")?;
        let mut estimate = self.estimate;
        estimate.position = v3(r, "estimated position")?;
        estimate.axis = v3(r, "estimated axis")?;
        estimate.velocity = v3(r, "estimated velocity")?;
        estimate.angular_velocity = v3(r, "estimated angular velocity")?;
        let has_hall = r.bool("Hall estimate flag")?;
        let hall = v3(r, "Hall estimate")?;
        let mut load = self.last_load;
        load.field = v3(r, "field")?;
        load.force = v3(r, "force")?;
        load.torque = v3(r, "torque")?;
        self.clock.restore_state(r)?;
        r.f32s_into("last observation", &mut self.last_obs)?;
        self.currents = currents;
        self.motion = motion;
        self.motion_id = motion_id;
        self.prev_p = prev_p;
        self.estimate = estimate;
        self.hall.set_estimator_state(has_hall.then_some(hall));
        self.last_load = load;
        Ok(())
    }
}
