//! The servicer's controller, eq. 7–8: a feedback-linearised PD over its 13 DoF.
//!
//! τ = H·[PD₀; PD_m] + C·q̇, with H the servicer block of MuJoCo's mass matrix and C·q̇ its bias
//! forces, is applied as generalised forces (base: force in world axes and torque in body axes,
//! as MuJoCo's free joint; arm: joint torques). The servicer and the target are separate
//! kinematic trees without contacts, so the mass matrix is block-diagonal and the servicer's
//! accelerations are exactly the PD terms: each arm joint obeys ë + K_D ė + K_P e = 0 (tested
//! below against MuJoCo's forward dynamics). PD₀ drives the bus to its synchronised set-point
//! ([`BaseSync::setpoint`]); PD_m drives each joint to its set-point, which the actions' rates
//! move every physics step (eq. 5, [`Controller::advance`]); a locked joint is held by a stiff
//! brake at its initial angle instead.

use nalgebra::{Rotation3, SMatrix, SVector, UnitQuaternion, Vector3};

use crate::mujoco::{BodyId, Data, Model, SiteId};
use crate::physics::rotation::{quat_from_mujoco, quat_from_rotation, vec3};
use crate::Result;

/// Controller gains, eq. 8: stiffness of the base PD (1/s²).
pub const KP_BASE: f64 = 0.4;
/// Eq. 8: damping of the base PD (1/s).
pub const KD_BASE: f64 = 0.3;
/// Eq. 8: stiffness of the arm PD (1/s²).
pub const KP_ARM: f64 = 2.5;
/// Eq. 8: damping of the arm PD (1/s).
pub const KD_ARM: f64 = 1.25;
/// Brake of a locked joint: ω_n = 5 rad/s, ζ = 1.
const KP_LOCK: f64 = 25.0;
const KD_LOCK: f64 = 10.0;

/// The servicer's DoF: 6 of the bus's free joint, then the 7 arm joints; first in qvel.
pub(super) const SERVICER_DOF: usize = 13;
/// The arm's joints.
pub(super) const ARM_JOINTS: usize = 7;

/// Where the servicer's and the target's coordinates sit in qpos and qvel, and the bodies and the
/// site the env reads.
pub(super) struct Layout {
    pub base_q: usize,
    pub base_v: usize,
    pub arm_q: usize,
    pub arm_v: usize,
    pub target_q: usize,
    pub target_v: usize,
    /// link4–link7: with the end-effector, the points of the collision check.
    pub arm_bodies: [BodyId; 4],
    pub target_body: BodyId,
    /// The end-effector site.
    pub ee: SiteId,
    /// Each arm joint's range (rad).
    pub joint_ranges: [(f64, f64); ARM_JOINTS],
}

/// The target's pose and angular velocity.
pub(super) struct TargetState {
    /// Centre (m, world).
    pub pos: Vector3<f64>,
    pub rot: Rotation3<f64>,
    /// Angular velocity (rad/s, world).
    pub w: Vector3<f64>,
}

/// The bus's pose and velocities, as MuJoCo's free joint holds them.
pub(super) struct BaseState {
    /// Centre (m, world).
    pub pos: Vector3<f64>,
    pub quat: UnitQuaternion<f64>,
    /// Linear velocity (m/s, world).
    pub vel: Vector3<f64>,
    /// Angular velocity (rad/s, bus frame).
    pub w_body: Vector3<f64>,
}

impl BaseState {
    /// The bus attitude as a matrix.
    pub fn rot(&self) -> Rotation3<f64> {
        self.quat.to_rotation_matrix()
    }
}

/// Desired bus pose and angular velocity.
pub(super) struct BaseSetpoint {
    /// Centre (m, world).
    pub pos: Vector3<f64>,
    pub rot: Rotation3<f64>,
    /// Angular velocity (rad/s, world).
    pub w: Vector3<f64>,
}

/// How the bus keeps synchronised with the target; drawn per episode (see `episode.rs`).
#[derive(Clone, Copy, Debug)]
pub(super) struct BaseSync {
    /// The target's angular-momentum direction L̂ (world; constant, the target is torque-free).
    pub l_hat: Vector3<f64>,
    /// The bus centre's distance from the target's along L̂ (m).
    pub distance: f64,
    /// The bus's rotation rate about L̂ relative to the target: the sync error (rad/s).
    pub sync_rate: f64,
    /// R_T(0)ᵀ R_0(0): the bus attitude relative to the target's.
    pub offset: Rotation3<f64>,
}

impl Layout {
    /// Finds the servicer's joints, bodies and site in the scene.
    pub fn new(model: &Model) -> Result<Layout> {
        let base = model.joint("servicer_free")?;
        let target = model.joint("target_free")?;
        let j1 = model.joint("j1")?;
        let mut joint_ranges = [(0.0, 0.0); ARM_JOINTS];
        for (i, r) in joint_ranges.iter_mut().enumerate() {
            *r = model.joint_range(model.joint(&format!("j{}", i + 1))?).expect("the arm's joints are limited");
        }
        let link = |i: usize| model.body(&format!("link{i}"));
        let layout = Layout {
            base_q: model.joint_qposadr(base),
            base_v: model.joint_dofadr(base),
            arm_q: model.joint_qposadr(j1),
            arm_v: model.joint_dofadr(j1),
            target_q: model.joint_qposadr(target),
            target_v: model.joint_dofadr(target),
            arm_bodies: [link(4)?, link(5)?, link(6)?, link(7)?],
            target_body: model.body("target")?,
            ee: model.site("ee")?,
            joint_ranges,
        };
        assert_eq!(
            (layout.base_v, layout.arm_v, layout.target_v),
            (0, 6, SERVICER_DOF),
            "servicer dofs first, then the target"
        );
        Ok(layout)
    }

    /// The target's state in `d`.
    pub fn target_state(&self, d: &Data) -> TargetState {
        let (q, v) = (d.qpos(), d.qvel());
        let (tq, tv) = (self.target_q, self.target_v);
        let rot = quat_from_mujoco(&q[tq + 3..]).to_rotation_matrix();
        TargetState { pos: vec3(&q[tq..]), rot, w: rot * vec3(&v[tv + 3..]) }
    }

    /// The bus's state in `d`.
    pub fn base_state(&self, d: &Data) -> BaseState {
        let (q, v) = (d.qpos(), d.qvel());
        let (bq, bv) = (self.base_q, self.base_v);
        BaseState {
            pos: vec3(&q[bq..]),
            quat: quat_from_mujoco(&q[bq + 3..]),
            vel: vec3(&v[bv..]),
            w_body: vec3(&v[bv + 3..]),
        }
    }

    /// The points the collision check tests (m, world): the origins of link4–link7 and the
    /// end-effector; current after `kinematics` or `forward`.
    pub fn arm_points<'a>(&'a self, d: &'a Data) -> impl Iterator<Item = Vector3<f64>> + 'a {
        self.arm_bodies
            .iter()
            .map(|&b| Vector3::from(d.body_pos(b)))
            .chain(std::iter::once(Vector3::from(d.site_pos(self.ee))))
    }
}

impl BaseSync {
    /// The bus set-point for the target's state at time `t` (s): the centre on L̂ at `distance`,
    /// the attitude rotating with the target's (plus the sync-error rotation about L̂).
    pub fn setpoint(&self, target: &TargetState, t: f64) -> BaseSetpoint {
        let spin = UnitQuaternion::from_scaled_axis(self.l_hat * (self.sync_rate * t)).to_rotation_matrix();
        BaseSetpoint {
            pos: target.pos + self.l_hat * self.distance,
            rot: spin * (target.rot * self.offset),
            w: target.w + self.l_hat * self.sync_rate,
        }
    }
}

/// The arm's joint set-points and the controller's scratch space (allocated once).
pub(super) struct Controller {
    /// Angle set-points (rad).
    pub q: [f64; ARM_JOINTS],
    /// Rate set-points (rad/s).
    pub qd: [f64; ARM_JOINTS],
    /// The locked joint (index 0–6) and the angle its brake holds (rad).
    pub lock: Option<(usize, f64)>,
    /// MuJoCo's full mass matrix, nv × nv row-major.
    mass: Vec<f64>,
}

impl Controller {
    /// A controller holding the angles `q` at rest, for a model with `nv` DoF.
    pub fn new(nv: usize, q: [f64; ARM_JOINTS]) -> Controller {
        Controller { q, qd: [0.0; ARM_JOINTS], lock: None, mass: vec![0.0; nv * nv] }
    }

    /// Starts an episode at rest at the angles `q0`, with `locked_joint` (1–7, 0 for none)
    /// braked at its angle in `q0`.
    pub fn restart(&mut self, q0: [f64; ARM_JOINTS], locked_joint: u32) {
        self.q = q0;
        self.qd = [0.0; ARM_JOINTS];
        self.lock = (locked_joint > 0).then(|| (locked_joint as usize - 1, q0[locked_joint as usize - 1]));
    }

    /// Eq. 5: moves the angle set-points at `rates` (rad/s) for `dt` (s), within the joint
    /// ranges; a set-point stopped at its range's end gets a zero rate.
    pub fn advance(&mut self, rates: &[f64; ARM_JOINTS], dt: f64, ranges: &[(f64, f64); ARM_JOINTS]) {
        for (i, &(lo, hi)) in ranges.iter().enumerate() {
            let next = self.q[i] + rates[i] * dt;
            self.q[i] = next.clamp(lo, hi);
            self.qd[i] = if next == self.q[i] { rates[i] } else { 0.0 };
        }
    }

    /// The accelerations [PD₀; PD_m] the servicer's 13 DoF should have in the state `d`: the
    /// bus's toward its set-point (force part in world axes, torque part in bus axes), the arm's
    /// toward the joint set-points.
    pub fn accelerations(&self, d: &Data, l: &Layout, sync: &BaseSync) -> SVector<f64, SERVICER_DOF> {
        let base = l.base_state(d);
        let set = sync.setpoint(&l.target_state(d), d.time());
        let pos_err = set.pos - base.pos;
        let att_err = (base.quat.inverse() * quat_from_rotation(&set.rot)).scaled_axis();
        let w_err = base.rot().inverse_transform_vector(&set.w) - base.w_body;
        let mut acc = SVector::<f64, SERVICER_DOF>::zeros();
        acc.fixed_rows_mut::<3>(0).copy_from(&(KP_BASE * pos_err + KD_BASE * (Vector3::zeros() - base.vel)));
        acc.fixed_rows_mut::<3>(3).copy_from(&(KP_BASE * att_err + KD_BASE * w_err));
        let (q, qd) = (&d.qpos()[l.arm_q..l.arm_q + ARM_JOINTS], &d.qvel()[l.arm_v..l.arm_v + ARM_JOINTS]);
        for (i, a) in acc.iter_mut().skip(6).enumerate() {
            *a = match self.lock {
                Some((j, angle)) if j == i => KP_LOCK * (angle - q[i]) + KD_LOCK * (0.0 - qd[i]),
                _ => KP_ARM * (self.q[i] - q[i]) + KD_ARM * (self.qd[i] - qd[i]),
            };
        }
        acc
    }

    /// Eq. 7 for the state in `d` (forwarded): writes τ = H·[PD₀; PD_m] + C·q̇ into the
    /// servicer's generalised forces, zero into the target's.
    pub fn apply(&mut self, d: &mut Data, l: &Layout, sync: &BaseSync) {
        let acc = self.accelerations(d, l, sync);
        let nv = d.model().nv();
        d.full_mass_matrix(&mut self.mass).expect("sized nv²");
        let h = SMatrix::<f64, SERVICER_DOF, SERVICER_DOF>::from_fn(|r, c| self.mass[r * nv + c]);
        let mut tau = SVector::<f64, SERVICER_DOF>::from_column_slice(&d.qfrc_bias()[..SERVICER_DOF]);
        tau.gemv(1.0, &h, &acc, 1.0); // τ = C·q̇ + H·a
        let f = d.qfrc_applied_mut();
        f[..SERVICER_DOF].copy_from_slice(tau.as_slice());
        f[SERVICER_DOF..].fill(0.0);
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use rand::Rng;

    use super::*;
    use crate::mujoco::LoadOptions;
    use crate::physics::rotation::quat_to_mujoco;
    use crate::rng::seeded_rng;

    /// The scene in a random state: bus anywhere with any attitude and velocity, the arm at random
    /// angles and rates, the target tumbling, and a random sync and set-points.
    fn random_state(seed: u64) -> (Data, Layout, BaseSync, Controller) {
        let model = Arc::new(Model::from_xml_string(super::super::SERVICER_XML, &LoadOptions::default()).unwrap());
        let l = Layout::new(&model).unwrap();
        let mut d = Data::new(Arc::clone(&model));
        let mut rng = seeded_rng(seed);
        let mut u = |s: f64| rng.gen_range(-s..=s);
        let rv = |u: &mut dyn FnMut(f64) -> f64, s: f64| Vector3::new(u(s), u(s), u(s));
        let (base_quat, target_quat) =
            (UnitQuaternion::from_scaled_axis(rv(&mut u, 2.0)), UnitQuaternion::from_scaled_axis(rv(&mut u, 2.0)));
        let (base_pos, base_vel, base_w, target_w) =
            (rv(&mut u, 5.0), rv(&mut u, 0.1), rv(&mut u, 0.05), rv(&mut u, 0.05));
        let q = d.qpos_mut();
        q[l.base_q..l.base_q + 3].copy_from_slice(base_pos.as_slice());
        q[l.base_q + 3..l.base_q + 7].copy_from_slice(&quat_to_mujoco(&base_quat));
        q[l.target_q + 3..l.target_q + 7].copy_from_slice(&quat_to_mujoco(&target_quat));
        for i in 0..ARM_JOINTS {
            q[l.arm_q + i] = u(1.0);
        }
        let v = d.qvel_mut();
        v[l.base_v..l.base_v + 3].copy_from_slice(base_vel.as_slice());
        v[l.base_v + 3..l.base_v + 6].copy_from_slice(base_w.as_slice());
        v[l.target_v + 3..l.target_v + 6].copy_from_slice(target_w.as_slice());
        for i in 0..ARM_JOINTS {
            v[l.arm_v + i] = u(0.2);
        }
        d.set_time(u(50.0).abs());
        let sync = BaseSync {
            l_hat: rv(&mut u, 1.0).normalize(),
            distance: 5.0 + u(0.25),
            sync_rate: u(0.01),
            offset: UnitQuaternion::from_scaled_axis(rv(&mut u, 2.0)).to_rotation_matrix(),
        };
        let mut c = Controller::new(model.nv(), std::array::from_fn(|_| u(1.0)));
        c.qd = std::array::from_fn(|_| u(0.1));
        let _ = d.forward();
        (d, l, sync, c)
    }

    #[test]
    fn the_servicer_accelerations_are_the_pd_terms() {
        for seed in 0..4 {
            let (mut d, l, sync, mut c) = random_state(seed);
            if seed == 3 {
                c.restart(c.q, 3); // joint 3 braked at its set-point angle
                c.qd[0] = 0.05;
            }
            // The arm's PD terms in closed form: K_P e + K_D ė on the set-point errors.
            let arm_pd: [f64; ARM_JOINTS] = std::array::from_fn(|i| {
                let (q, qd) = (d.qpos()[l.arm_q + i], d.qvel()[l.arm_v + i]);
                match c.lock {
                    Some((j, angle)) if j == i => 25.0 * (angle - q) - 10.0 * qd,
                    _ => KP_ARM * (c.q[i] - q) + KD_ARM * (c.qd[i] - qd),
                }
            });
            let want = c.accelerations(&d, &l, &sync);
            for (i, pd) in arm_pd.iter().enumerate() {
                assert!((want[6 + i] - pd).abs() < 1e-12, "seed {seed} joint {i}");
            }
            // The base PD on the pose errors (bus axes for the attitude).
            let base = l.base_state(&d);
            let set = sync.setpoint(&l.target_state(&d), d.time());
            let force_part = KP_BASE * (set.pos - base.pos) - KD_BASE * base.vel;
            assert!((want.fixed_rows::<3>(0) - force_part).norm() < 1e-12, "seed {seed}");
            // MuJoCo's forward dynamics with τ applied give the servicer exactly these accelerations
            // (H⁻¹(τ − C·q̇) = a) and leave the target torque-free.
            c.apply(&mut d, &l, &sync);
            let nv = d.model().nv();
            let tau = SVector::<f64, SERVICER_DOF>::from_column_slice(&d.qfrc_applied()[..SERVICER_DOF]);
            let bias = SVector::<f64, SERVICER_DOF>::from_column_slice(&d.qfrc_bias()[..SERVICER_DOF]);
            let mut mass = vec![0.0; nv * nv];
            d.full_mass_matrix(&mut mass).unwrap();
            let h = SMatrix::<f64, SERVICER_DOF, SERVICER_DOF>::from_fn(|r, c| mass[r * nv + c]);
            let solved = h.cholesky().expect("H is positive definite").solve(&(tau - bias));
            assert!((solved - want).norm() < 1e-9 * (1.0 + want.norm()), "seed {seed}: H⁻¹(τ − C) ≠ a");
            let _ = d.forward();
            let qacc = SVector::<f64, SERVICER_DOF>::from_column_slice(&d.qacc()[..SERVICER_DOF]);
            assert!((qacc - want).norm() < 1e-9 * (1.0 + want.norm()), "seed {seed}: qacc {qacc} vs {want}");
            let target_acc = &d.qacc()[l.target_v + 3..l.target_v + 6];
            let w = vec3(&d.qvel()[l.target_v + 3..]);
            let i_t = vec3(&d.model().body_inertia()[3 * l.target_body.index()..]);
            // Euler's equations of the free target: I ω̇ = −ω × I ω.
            let euler = -w.cross(&i_t.component_mul(&w));
            assert!((vec3(target_acc).component_mul(&i_t) - euler).norm() < 1e-9, "seed {seed}: target disturbed");
        }
    }

    #[test]
    fn set_points_move_at_the_rates_and_stop_at_the_ranges() {
        let ranges = [(-1.0, 1.0); ARM_JOINTS];
        // Binary fractions, so that the sums are exact.
        let mut c = Controller::new(1, [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.8125]);
        let rates = [0.25, -0.25, 0.0, 0.0, 0.0, 0.0, 0.25];
        c.advance(&rates, 0.5, &ranges);
        assert_eq!((&c.q[..2], &c.qd[..2]), (&[0.125, -0.125][..], &[0.25, -0.25][..]));
        assert_eq!((c.q[6], c.qd[6]), (0.9375, 0.25));
        c.advance(&rates, 0.5, &ranges);
        assert_eq!((c.q[6], c.qd[6]), (1.0, 0.0), "stopped at the range's end");
        c.restart([0.3; ARM_JOINTS], 7);
        assert_eq!((c.lock, c.qd), (Some((6, 0.3)), [0.0; ARM_JOINTS]));
    }
}
