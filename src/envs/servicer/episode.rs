//! Drawing an episode's randomisation (section 6, eq. 9) and placing the bodies at its start.
//!
//! The draws come from the env's RNG in a fixed order (tumble, grasp point, distance offset,
//! sync error, observation offsets, then the arm's angles with their collision redraws), so a
//! seed fixes the episode.

use std::f64::consts::{PI, TAU};

use nalgebra::{Rotation3, Vector3};
use rand::Rng;
use rand_distr::StandardNormal;

use super::control::{BaseSync, Layout, TargetState, ARM_JOINTS};
use super::target::{target_inertia, TARGET_HALF_HEIGHT};
use super::{ServicerConfig, GRASP_OFFSET_M, NOMINAL_DISTANCE_M, NOMINAL_Q, OBS_SIZE};
use crate::mujoco::Data;
use crate::physics::rotation::{quat_from_rotation, quat_to_mujoco, rotation_from_axes};
use crate::rng::EnvRng;

const DEG: f64 = PI / 180.0;
/// Draws of the initial joint angles before the last one is kept, collision or not.
const ARM_DRAWS: usize = 50;

/// The end-effector's goal, fixed to the target.
#[derive(Clone, Copy, Debug)]
pub(super) struct Goal {
    /// The grasp point (m, target frame), on the face toward the servicer.
    pub grasp_t: Vector3<f64>,
    /// That face's outward normal (target frame).
    pub normal_t: Vector3<f64>,
    /// The end-effector's goal attitude (target frame): tool x into the face, tool y along the
    /// target's y.
    pub rot_t: Rotation3<f64>,
}

/// Where the end-effector should be for a target state.
pub(super) struct GoalState {
    /// Position (m, world): 35 cm off the grasp point along the face normal.
    pub pos: Vector3<f64>,
    pub rot: Rotation3<f64>,
    /// Velocity (m/s, world): moving with the target.
    pub vel: Vector3<f64>,
}

impl Goal {
    /// The goal for the target's state.
    pub fn state(&self, target: &TargetState) -> GoalState {
        let pos = target.pos + target.rot * (self.grasp_t + self.normal_t * GRASP_OFFSET_M);
        GoalState { pos, rot: target.rot * self.rot_t, vel: target.w.cross(&(pos - target.pos)) }
    }
}

/// One episode's draw.
#[derive(Clone, Copy, Debug)]
pub(super) struct Episode {
    /// The target's initial angular velocity (rad/s; its body frame is the world frame at t = 0).
    pub target_spin: Vector3<f64>,
    pub sync: BaseSync,
    pub goal: Goal,
    /// Per-episode offset of each observation component (`nav_noise`, `joint_noise`,
    /// `ee_noise`; the component's unit).
    pub noise_offset: [f64; OBS_SIZE],
}

impl Default for Episode {
    /// No tumble, no offsets, identity attitudes: what the env holds until its first reset.
    fn default() -> Episode {
        Episode {
            target_spin: Vector3::zeros(),
            sync: BaseSync {
                l_hat: Vector3::z(),
                distance: NOMINAL_DISTANCE_M,
                sync_rate: 0.0,
                offset: Rotation3::identity(),
            },
            goal: Goal {
                grasp_t: Vector3::z() * TARGET_HALF_HEIGHT,
                normal_t: Vector3::z(),
                rot_t: Rotation3::identity(),
            },
            noise_offset: [0.0; OBS_SIZE],
        }
    }
}

impl Episode {
    /// Draws an episode: the target's tumble (major-axis spin, or eq. 9 with `multi_axis`), the
    /// grasp point uniform on the face toward the servicer, the bus's distance offset and sync
    /// error, and the observation offsets.
    pub fn draw(c: &ServicerConfig, rng: &mut EnvRng) -> Episode {
        let target_spin = if c.multi_axis {
            let wz: f64 = rng.gen_range(1.0..=3.0) * if rng.gen_bool(0.5) { 1.0 } else { -1.0 };
            let wy = rng.gen_range(0.10..=0.15) * wz.abs() * if rng.gen_bool(0.5) { 1.0 } else { -1.0 };
            Vector3::new(0.0, wy * DEG, wz * DEG)
        } else {
            Vector3::new(0.0, 0.0, uniform(rng, c.tumble_rate_max_deg_s) * DEG)
        };
        // The target starts at the origin with the identity attitude: body frame = world frame.
        let l_hat = target_inertia(c.target_radius_m)
            .component_mul(&target_spin)
            .try_normalize(1e-12)
            .unwrap_or_else(Vector3::z);
        // The face toward the servicer: the one whose normal points along L̂.
        let face = if l_hat.z >= 0.0 { 1.0 } else { -1.0 };
        let normal_t = Vector3::new(0.0, 0.0, face);
        let rho = c.target_radius_m * rng.gen::<f64>().sqrt();
        let phi = rng.gen_range(0.0..TAU);
        let grasp_t = Vector3::new(rho * phi.cos(), rho * phi.sin(), face * TARGET_HALF_HEIGHT);
        let (gx, gy) = (-normal_t, Vector3::y());
        let goal = Goal { grasp_t, normal_t, rot_t: rotation_from_axes(gx, gy, gx.cross(&gy)) };
        // Bus attitude: x toward the target (−L̂), y as close to the target's y as possible.
        let bx = -l_hat;
        let by = (gy - bx * gy.dot(&bx)).try_normalize(1e-12).unwrap_or_else(Vector3::x);
        let distance = NOMINAL_DISTANCE_M + uniform(rng, c.distance_offset_max_m);
        let sync_rate = uniform(rng, c.sync_error_deg_s) * DEG;
        // R_T(0) = I: the bus attitude is its offset from the target's.
        let sync = BaseSync { l_hat, distance, sync_rate, offset: rotation_from_axes(bx, by, bx.cross(&by)) };
        // The navigation-noise offsets are drawn last, after the arm's start (see
        // `draw_noise_offsets`), so that noise changes what the policy sees, never the episode.
        Episode { target_spin, sync, goal, noise_offset: [0.0; OBS_SIZE] }
    }

    /// Draws the per-episode navigation-noise offset of each observation component
    /// (`ServicerConfig::noise_std`); none where the std is 0.
    pub fn draw_noise_offsets(&mut self, c: &ServicerConfig, rng: &mut impl Rng) {
        for (i, o) in self.noise_offset.iter_mut().enumerate() {
            let s = c.noise_std(i);
            *o = if s > 0.0 {
                let z: f64 = rng.sample(StandardNormal);
                s * z
            } else {
                0.0
            };
        }
    }

    /// Writes the start state into `d` (after a reset; the arm's angles are left to
    /// [`draw_arm`]): the target at the origin with the identity attitude and its spin, the bus
    /// at its synchronised set-point, time 0.
    pub fn place(&self, d: &mut Data, l: &Layout) {
        let s = &self.sync;
        let w_base = s.offset.inverse_transform_vector(&(self.target_spin + s.l_hat * s.sync_rate));
        let qpos = d.qpos_mut();
        qpos[l.base_q..l.base_q + 3].copy_from_slice((s.l_hat * s.distance).as_slice());
        qpos[l.base_q + 3..l.base_q + 7].copy_from_slice(&quat_to_mujoco(&quat_from_rotation(&s.offset)));
        qpos[l.target_q..l.target_q + 3].fill(0.0);
        qpos[l.target_q + 3..l.target_q + 7].copy_from_slice(&[1.0, 0.0, 0.0, 0.0]);
        let qvel = d.qvel_mut();
        qvel.fill(0.0);
        qvel[l.base_v + 3..l.base_v + 6].copy_from_slice(w_base.as_slice());
        qvel[l.target_v + 3..l.target_v + 6].copy_from_slice(self.target_spin.as_slice());
        d.set_time(0.0);
    }
}

/// Draws the initial joint angles, each the nominal angle + U[−p, p] (`joint_perturbation_deg`)
/// within its range, redrawn while `collides` finds the arm in collision (at most
/// [`ARM_DRAWS`] draws; the last is kept). Leaves them in `d` with its poses current.
pub(super) fn draw_arm(
    c: &ServicerConfig,
    rng: &mut EnvRng,
    d: &mut Data,
    l: &Layout,
    collides: impl Fn(&Data) -> bool,
) -> [f64; ARM_JOINTS] {
    let p = c.joint_perturbation_deg * DEG;
    let mut q0 = NOMINAL_Q;
    for _ in 0..ARM_DRAWS {
        q0 = NOMINAL_Q;
        for (q, &(lo, hi)) in q0.iter_mut().zip(&l.joint_ranges) {
            if p > 0.0 {
                *q += rng.gen_range(-p..=p);
            }
            *q = q.clamp(lo, hi);
        }
        d.qpos_mut()[l.arm_q..l.arm_q + ARM_JOINTS].copy_from_slice(&q0);
        d.kinematics();
        if !collides(d) {
            break;
        }
    }
    q0
}

/// U[−m, m], or 0 without a draw when m is 0.
fn uniform(rng: &mut EnvRng, m: f64) -> f64 {
    if m > 0.0 {
        rng.gen_range(-m..=m)
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::seeded_rng;

    #[test]
    fn drawn_frames_face_the_target_along_its_angular_momentum() {
        for (seed, multi_axis) in [(1, false), (2, false), (3, true), (4, true)] {
            let c = ServicerConfig { multi_axis, sync_error_deg_s: 0.5, ..Default::default() };
            let e = Episode::draw(&c, &mut seeded_rng(seed));
            let s = &e.sync;
            let l = target_inertia(c.target_radius_m).component_mul(&e.target_spin);
            assert!(l.cross(&s.l_hat).norm() < 1e-12 * l.norm() && l.dot(&s.l_hat) > 0.0, "L̂ ∥ Iω");
            assert!((s.l_hat.norm() - 1.0).abs() < 1e-15);
            // The bus x axis points at the target (−L̂), its frame right-handed and orthonormal.
            let m = s.offset.matrix();
            assert!((m.column(0) + s.l_hat).norm() < 1e-15);
            assert!(
                (m.transpose() * m - nalgebra::Matrix3::identity()).norm() < 1e-14
                    && (m.determinant() - 1.0).abs() < 1e-14
            );
            // The goal: tool x into the face toward the servicer, the grasp point on that face.
            let g = &e.goal;
            assert!(g.normal_t.dot(&s.l_hat) > 0.0);
            assert!(
                (g.rot_t.matrix().column(0) + g.normal_t).norm() < 1e-15
                    && (g.rot_t.matrix().determinant() - 1.0).abs() < 1e-15
            );
            assert!(
                g.grasp_t.xy().norm() <= c.target_radius_m && (g.grasp_t.z.abs() - TARGET_HALF_HEIGHT).abs() < 1e-15
            );
            assert!((s.distance - NOMINAL_DISTANCE_M).abs() <= c.distance_offset_max_m);
            assert!(s.sync_rate.abs() <= 0.5 * DEG);
            assert!(e.noise_offset.iter().all(|&o| o == 0.0), "no nav_noise, no offsets");
        }
    }
}
