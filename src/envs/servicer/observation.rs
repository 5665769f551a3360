//! The env's spec (observation, action and info layout) and what fills it: the end-effector's
//! tracking errors in the bus frame (eq. 4), eq. 6's potential, the observation with its
//! navigation noise, and the info row.

use nalgebra::{SMatrix, SVector, Vector3};
use rand::Rng;
use rand_distr::StandardNormal;

use super::control::{Layout, ARM_JOINTS, SERVICER_DOF};
use super::{ServicerConfig, ServicerEnv, OBS_SIZE, PHYSICS_DT, TOLERANCE};
use crate::envs::{EnvSpec, InfoSpec, TensorSpec};
use crate::physics::rotation::{rotation_from_mujoco, rotation_vector};
use crate::rng::EnvRng;

pub(super) const I_POT: usize = 0;
pub(super) const I_TIME: usize = 1;
pub(super) const I_COLL: usize = 2;
const I_POS: usize = 3;
const I_ATT: usize = 4;
const I_IN: usize = 5;
const I_BPOS: usize = 6;
const I_BATT: usize = 7;
const I_U: usize = 8;
const I_GX: usize = 9;
const I_GY: usize = 10;

/// The end-effector's tracking errors in one state, desired − current in the bus frame (the
/// observation's eq. 4 part), and the bus's errors from its set-point.
pub(super) struct TrackingErrors {
    /// Position error r̃ (m).
    r: Vector3<f64>,
    /// Attitude error θ̃: rotation vector of R_goal R_eeᵀ (rad).
    theta: Vector3<f64>,
    /// Velocity error ṽ (m/s).
    v: Vector3<f64>,
    /// Angular-velocity error ω̃ (rad/s).
    w: Vector3<f64>,
    /// Distance of the bus centre from its set-point (m).
    base_pos_err: f64,
    /// Angle of the bus attitude from its set-point (deg).
    base_att_err_deg: f64,
}

impl TrackingErrors {
    /// Eq. 6's potential U = −r̃ + 10/(1 + r̃_ax) + 10/(1 + r̃_tx) + 10/(1 + θ̃).
    pub(super) fn potential(&self) -> f64 {
        // r̃ is in the bus frame: its x component lies along the bus x axis.
        let ax = self.r.x.abs();
        let tx = (self.r.y * self.r.y + self.r.z * self.r.z).sqrt();
        -self.r.norm() + 10.0 / (1.0 + ax) + 10.0 / (1.0 + tx) + 10.0 / (1.0 + self.theta.norm())
    }
}

impl ServicerEnv {
    pub(super) fn make_spec(config: &ServicerConfig, layout: &Layout) -> EnvSpec {
        let substeps = (config.agent_step_s / PHYSICS_DT).round() as u32;
        let max_steps = (config.episode_s / config.agent_step_s).round().max(1.0) as u32;
        let inf = (f32::NEG_INFINITY, f32::INFINITY);
        let mut observation = TensorSpec::from_fields(
            "observation",
            vec![
                (
                    "joint_angles".into(),
                    "arm joint angles (rad)".into(),
                    layout.joint_ranges.iter().map(|(l, h)| (*l as f32, *h as f32)).collect(),
                ),
                ("joint_rates".into(), "arm joint rates (rad/s)".into(), vec![inf; 7]),
                ("position_error".into(), "goal − end-effector position, bus frame (m)".into(), vec![inf; 3]),
                ("attitude_error".into(), "rotation vector of R_goal R_eeᵀ, bus frame (rad)".into(), vec![inf; 3]),
                ("velocity_error".into(), "goal − end-effector velocity, bus frame (m/s)".into(), vec![inf; 3]),
                (
                    "angular_velocity_error".into(),
                    "goal − end-effector angular velocity, bus frame (rad/s)".into(),
                    vec![inf; 3],
                ),
            ],
        );
        if config.noise_std(0) > 0.0 {
            // Noise can push the joint angles past their ranges.
            observation.low[..7].fill(f32::NEG_INFINITY);
            observation.high[..7].fill(f32::INFINITY);
        }
        let action = TensorSpec::from_fields(
            "action",
            vec![(
                "joint_rate_setpoints".into(),
                format!("desired joint rates in [-1, 1] × {} rad/s", config.max_joint_rate_rad_s),
                vec![(-1.0, 1.0); 7],
            )],
        );
        EnvSpec {
            id: "servicer-sync".into(),
            observation,
            action,
            info: vec![
                InfoSpec::reward("reward_potential", "ΔU, or 1.5·ΔU when negative (eq. 6)"),
                InfoSpec::reward("reward_time", "−time_penalty while outside {5 cm, 5 deg}"),
                InfoSpec::reward("reward_collision", "−collision_penalty on a collision"),
                InfoSpec::metric("position_error_m", "m", "end-effector position error ‖r̃‖"),
                InfoSpec::metric("attitude_error_deg", "deg", "end-effector attitude error angle"),
                InfoSpec::metric("in_tolerance", "", "1 within {5 cm, 5 deg}, else 0"),
                InfoSpec::metric("base_position_error_m", "m", "bus position error from its synchronised set-point"),
                InfoSpec::metric(
                    "base_attitude_error_deg",
                    "deg",
                    "bus attitude error from its synchronised set-point",
                ),
                InfoSpec::metric("potential", "", "U of eq. 6"),
                InfoSpec::metric(
                    "grasp_x_m",
                    "m",
                    "the episode's grasp point on the target's face: x in the target's frame",
                ),
                InfoSpec::metric(
                    "grasp_y_m",
                    "m",
                    "the episode's grasp point on the target's face: y in the target's frame",
                ),
            ],
            control_period_s: config.agent_step_s,
            physics_steps_per_step: substeps,
            max_episode_steps: max_steps,
            reward_max_per_step: None,
            pixels: None,
        }
    }

    pub(super) fn tracking_errors(&mut self) -> TrackingErrors {
        let target = self.target_state();
        let goal = self.episode.goal.state(&target);
        let ee = self.layout.ee;
        let ee_p = Vector3::from(self.data.site_pos(ee));
        let ee_r = rotation_from_mujoco(&self.data.site_xmat()[9 * ee.index()..]);
        self.data.jac_site(ee, &mut self.jacp, &mut self.jacr).expect("sized 3·nv");
        // The end-effector is on the servicer's tree: its Jacobian is zero in the target's columns.
        let nv = self.data.model().nv();
        let jac = |j: &[f64]| SMatrix::<f64, 3, SERVICER_DOF>::from_fn(|r, c| j[r * nv + c]);
        let qvel = SVector::<f64, SERVICER_DOF>::from_column_slice(&self.data.qvel()[..SERVICER_DOF]);
        let (ee_v, ee_w) = (jac(&self.jacp) * qvel, jac(&self.jacr) * qvel);
        let base = self.layout.base_state(&self.data);
        let base_rot = base.rot();
        let set = self.episode.sync.setpoint(&target, self.data.time());
        let in_bus = |v: Vector3<f64>| base_rot.inverse_transform_vector(&v);
        TrackingErrors {
            r: in_bus(goal.pos - ee_p),
            theta: in_bus(rotation_vector(&(goal.rot * ee_r.inverse()))),
            v: in_bus(goal.vel - ee_v),
            w: in_bus(target.w - ee_w),
            base_pos_err: (set.pos - base.pos).norm(),
            base_att_err_deg: rotation_vector(&(base_rot.inverse() * set.rot)).norm().to_degrees(),
        }
    }

    pub(super) fn write_obs(&mut self, e: &TrackingErrors, rng: &mut EnvRng, obs: &mut [f32]) {
        let (aq, av) = (self.layout.arm_q, self.layout.arm_v);
        let mut vals = [0.0f64; OBS_SIZE];
        vals[..7].copy_from_slice(&self.data.qpos()[aq..aq + ARM_JOINTS]);
        vals[7..14].copy_from_slice(&self.data.qvel()[av..av + ARM_JOINTS]);
        for (k, err) in [e.r, e.theta, e.v, e.w].iter().enumerate() {
            vals[14 + 3 * k..17 + 3 * k].copy_from_slice(err.as_slice());
        }
        for (i, (o, v)) in obs.iter_mut().zip(vals).enumerate() {
            let s = self.config.noise_std(i);
            let noisy = if s > 0.0 {
                let z: f64 = rng.sample(StandardNormal);
                v + self.episode.noise_offset[i] + s * z
            } else {
                v
            };
            *o = noisy as f32;
        }
        self.last_obs.copy_from_slice(obs);
    }

    pub(super) fn write_info(&self, e: &TrackingErrors, info: &mut [f32]) -> bool {
        let pos = e.r.norm();
        let att = e.theta.norm().to_degrees();
        let inside = pos <= TOLERANCE.0 && att <= TOLERANCE.1;
        info[I_POS] = pos as f32;
        info[I_ATT] = att as f32;
        info[I_IN] = inside as u8 as f32;
        info[I_BPOS] = e.base_pos_err as f32;
        info[I_BATT] = e.base_att_err_deg as f32;
        info[I_U] = e.potential() as f32;
        info[I_GX] = self.episode.goal.grasp_t.x as f32;
        info[I_GY] = self.episode.goal.grasp_t.y as f32;
        inside
    }
}
