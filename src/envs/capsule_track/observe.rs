//! What `capsule-track` reports each step: the pose measurement (true or from the Hall sensors),
//! the observation, the info row with eq. 2's reward terms, and the workspace-exit check.

use nalgebra::Vector3;

use super::hall::PoseEstimate;
use super::layout::{
    I_ANG, I_EORI, I_ETRANS, I_FIELD, I_FORCE, I_LOC, I_MOTION, I_ORI, I_POS, I_SPEED, I_STEP, I_TORQUE, I_VEL, I_X,
    I_Y,
};
use super::stomach::{WORKSPACE_HALF_M, WORKSPACE_Z_M};
use super::{CapsuleTrackEnv, Localization};
use crate::rng::EnvRng;

impl CapsuleTrackEnv {
    pub(super) fn measure(&mut self, rng: &mut EnvRng, first: bool) {
        let (p, w) = self.pose();
        let (v, omega) = self.velocity();
        self.estimate = match self.config.localization {
            Localization::Optitrack => PoseEstimate { position: p, axis: w, velocity: v, angular_velocity: omega },
            Localization::Hall => {
                if first {
                    self.hall.restart(p);
                }
                let m = w * self.config.magnet_moment_am2;
                let readings = self.hall.read(&self.coils, &self.currents, &p, &m, rng);
                let fix = self.hall.locate(&self.coils, &self.currents, &readings);
                self.estimate.follow(&fix, (!first).then_some(self.spec.control_period_s))
            }
        };
    }

    pub(super) fn write_obs(&mut self, obs: &mut [f32]) {
        let cm = |p: &Vector3<f64>| Vector3::new(p[0] * 100.0, p[1] * 100.0, (p[2] - WORKSPACE_Z_M) * 100.0);
        let (dp, dw) = self.desired();
        let m = &self.motion;
        let dz_rate = {
            let t = m.elapsed;
            let a = m.position(t);
            let b = m.position(t + 0.01);
            (self.floor_z(&b) - self.floor_z(&a)) / 0.01
        };
        let dv = Vector3::new(m.v[0] * 100.0, m.v[1] * 100.0, dz_rate * 100.0);
        let dw_rate = m.omega.cross(&dw);
        let e = &self.estimate;
        let p = cm(&e.position);
        let d = cm(&dp);
        let (v, error) = (e.velocity * 100.0, d - p);
        let currents = self.currents / self.config.max_current_a;
        let parts: [&[f64]; 10] = [
            p.as_slice(),
            e.axis.as_slice(),
            v.as_slice(),
            e.angular_velocity.as_slice(),
            d.as_slice(),
            dv.as_slice(),
            dw.as_slice(),
            dw_rate.as_slice(),
            error.as_slice(),
            currents.as_slice(),
        ];
        for (o, x) in obs.iter_mut().zip(parts.into_iter().flatten()) {
            *o = *x as f32;
        }
        self.last_obs.copy_from_slice(obs);
    }

    /// Writes the info row; returns the reward.
    pub(super) fn write_info(&self, info: &mut [f32], with_reward: bool) -> f32 {
        let c = &self.config;
        let (p, w) = self.pose();
        let (v, omega) = self.velocity();
        let ((dp, dw), motion_id) = self.scored.unwrap_or_else(|| (self.desired(), self.motion_id));
        let e_p = (p - dp).norm() * 100.0;
        let e_w = (w - dw).norm();
        let step = (p - self.prev_p).norm() * 100.0;
        let speed = v.norm() * 100.0;
        let terms = [-e_p, -c.alpha_cm * e_w, -c.beta * step, if speed >= c.v_safe_cm_s { -c.theta } else { 0.0 }];
        info.fill(0.0);
        if with_reward {
            for (k, t) in terms.iter().enumerate() {
                info[k] = *t as f32;
            }
        }
        info[I_ETRANS] = (e_p * 10.0) as f32;
        info[I_EORI] = (2.0 * (0.5 * e_w).clamp(-1.0, 1.0).asin()) as f32;
        info[I_VEL] = speed as f32;
        info[I_FIELD] = self.last_load.field.norm() as f32;
        info[I_FORCE] = self.last_load.force.norm() as f32;
        info[I_TORQUE] = self.last_load.torque.norm() as f32;
        info[I_MOTION] = motion_id as f32;
        info[I_LOC] = ((self.estimate.position - p).norm() * 1000.0) as f32;
        info[I_X] = (p[0] * 100.0) as f32;
        info[I_Y] = (p[1] * 100.0) as f32;
        info[I_ANG] = omega.norm() as f32;
        if with_reward {
            info[I_POS] + info[I_ORI] + info[I_STEP] + info[I_SPEED]
        } else {
            0.0
        }
    }

    pub(super) fn out_of_bounds(&self) -> bool {
        let (p, _) = self.pose();
        let floor = self.floor_z(&p.xy());
        p[0].abs() > WORKSPACE_HALF_M[0] + 0.02
            || p[1].abs() > WORKSPACE_HALF_M[1] + 0.02
            || p[2] < floor - 0.01
            || p[2] > WORKSPACE_Z_M + 0.1
    }
}
