//! capsule-track's physics on its own: one control step of slew-limited coil currents and the
//! magnetic wrench at every substep, which the env steps with, and [`CapsulePhysics`], a copy
//! of an env's physics (the same scene, coils, magnet, drag and limits) that planners which
//! know the model set to the state an observation shows and step ahead, without desired
//! motions or rewards (issue 33's shooting yardstick, src/control/capsule_shooting.rs).

use std::sync::Arc;

use nalgebra::{UnitQuaternion, Vector3};

use super::coils::{CoilArray, Currents};
use super::layout::OBS_SIZE;
use super::scene::{self, CapsuleBody, Drag, MagneticLoad, PHYSICS_DT};
use super::stomach::{Stomach, WORKSPACE_Z_M};
use super::{entries, CapsuleTrackConfig};
use crate::envs::{run_controlled_substeps, EnvContext};
use crate::mujoco::{Data, Warning};
use crate::Result;

/// What one control step acts with: the coils, the magnet's moment (A·m²), the drag, the
/// substeps per control step and the largest current change per substep (A).
#[derive(Clone, Copy, Debug)]
pub(super) struct Actuation<'a> {
    pub coils: &'a CoilArray,
    pub moment: f64,
    pub drag: Drag,
    pub substeps: u32,
    pub max_delta_a: f64,
}

impl Actuation<'_> {
    /// One control step: the currents move toward `command` by at most `max_delta_a` per
    /// substep, and the coils' wrench and the drag are applied from each substep's pose.
    /// Returns MuJoCo's instability warning, if any.
    pub fn control_step(
        &self,
        data: &mut Data,
        capsule: CapsuleBody,
        currents: &mut Currents,
        command: &Currents,
        last: &mut MagneticLoad,
    ) -> Option<Warning> {
        run_controlled_substeps(data, self.substeps, |d| {
            for (i, cmd) in currents.iter_mut().zip(command.iter()) {
                *i += (cmd - *i).clamp(-self.max_delta_a, self.max_delta_a);
            }
            *last = capsule.apply_wrench(d, self.coils, currents, self.moment, self.drag);
        })
    }
}

/// The drag of an env of `version` on `stomach`: v1 charges rolling about the capsule's own
/// axis what sliding costs.
pub(super) fn drag_for(version: u32, stomach: &Stomach) -> Drag {
    let (linear, angular) = (stomach.params.linear_damping, stomach.params.angular_damping);
    match version {
        0 => Drag { linear, angular, roll: None },
        _ => Drag::rolling(linear, angular),
    }
}

/// The capsule's state as an observation row shows it (SI units, the coil frame).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CapsuleState {
    /// Position (m).
    pub p: Vector3<f64>,
    /// Unit magnet axis.
    pub w: Vector3<f64>,
    /// Linear velocity (m/s).
    pub v: Vector3<f64>,
    /// Angular velocity (rad/s, world).
    pub omega: Vector3<f64>,
    /// Coil currents (A).
    pub currents: Currents,
}

impl CapsuleState {
    /// The state in an observation row of an env whose saturation is `max_current_a` (A).
    ///
    /// # Panics
    /// When the row is not [`OBS_SIZE`] long.
    pub fn from_observation(obs: &[f32], max_current_a: f64) -> CapsuleState {
        assert_eq!(obs.len(), OBS_SIZE, "a capsule-track observation row");
        let v3 = |k: usize| Vector3::new(f64::from(obs[k]), f64::from(obs[k + 1]), f64::from(obs[k + 2]));
        let p = v3(0) * 0.01 + Vector3::new(0.0, 0.0, WORKSPACE_Z_M);
        CapsuleState {
            p,
            w: v3(3).try_normalize(1e-12).unwrap_or(Vector3::x()),
            v: v3(6) * 0.01,
            omega: v3(9),
            currents: Currents::from_fn(|k, _| f64::from(obs[27 + k]) * max_current_a),
        }
    }
}

/// A copy of an env's physics for planning.
pub struct CapsulePhysics {
    data: Data,
    capsule: CapsuleBody,
    coils: CoilArray,
    moment: f64,
    drag: Drag,
    substeps: u32,
    max_delta_a: f64,
    max_current_a: f64,
    currents: Currents,
    stomach: Arc<Stomach>,
}

impl CapsulePhysics {
    /// The physics of an env of `config` (from [`entries::config_for`]).
    ///
    /// # Errors
    /// A glass box position out of range, and MuJoCo's errors.
    pub fn new(config: &CapsuleTrackConfig) -> Result<CapsulePhysics> {
        let stomach = Arc::new(entries::floor(config)?);
        // The scene is generated from the floor: no model files are read.
        let model = scene::load_model(&EnvContext::new("."), &stomach)?;
        let capsule = CapsuleBody::find(&model)?;
        Ok(CapsulePhysics {
            data: Data::new(model),
            capsule,
            coils: CoilArray::paper(),
            moment: config.magnet_moment_am2,
            drag: drag_for(config.version, &stomach),
            substeps: (1.0 / (config.control_hz * PHYSICS_DT)).round() as u32,
            max_delta_a: config.slew_rate_a_s * PHYSICS_DT,
            max_current_a: config.max_current_a,
            currents: Currents::zeros(),
            stomach,
        })
    }

    /// The floor.
    pub fn stomach(&self) -> &Stomach {
        &self.stomach
    }

    /// Current saturation (A).
    pub fn max_current_a(&self) -> f64 {
        self.max_current_a
    }

    /// Puts the capsule in `state`. The roll about the magnet axis is set to none: the capsule,
    /// its inertia and its magnet are symmetric about that axis, so the motion does not depend
    /// on it. The solver's warm start is cleared.
    pub fn set_state(&mut self, state: &CapsuleState) {
        self.capsule.set_state(&mut self.data, &state.p, &state.w, &state.v, &state.omega);
        self.data.qacc_warmstart_mut().fill(0.0);
        self.data.xfrc_applied_mut().fill(0.0);
        self.currents = state.currents;
    }

    /// One control step toward `command` (A, clipped to the saturation). Returns false when
    /// MuJoCo reports an instability.
    pub fn step(&mut self, command: &Currents) -> bool {
        let command = command.map(|c| c.clamp(-self.max_current_a, self.max_current_a));
        let act = Actuation {
            coils: &self.coils,
            moment: self.moment,
            drag: self.drag,
            substeps: self.substeps,
            max_delta_a: self.max_delta_a,
        };
        let mut last = MagneticLoad::default();
        act.control_step(&mut self.data, self.capsule, &mut self.currents, &command, &mut last).is_none()
    }

    /// Position (m) and unit magnet axis.
    pub fn pose(&self) -> (Vector3<f64>, Vector3<f64>) {
        self.capsule.pose(&self.data)
    }

    /// Linear (m/s) and angular (rad/s, world) velocity.
    pub fn velocity(&self) -> (Vector3<f64>, Vector3<f64>) {
        self.capsule.velocity(&self.data)
    }

    /// The actual currents (A).
    pub fn currents(&self) -> Currents {
        self.currents
    }
}

impl CapsuleBody {
    /// Puts the capsule at `p` with its axis along unit `w` (no roll), moving at `v` (m/s) and
    /// `omega` (rad/s, world), and recomputes poses.
    pub fn set_state(self, d: &mut Data, p: &Vector3<f64>, w: &Vector3<f64>, v: &Vector3<f64>, omega: &Vector3<f64>) {
        let turn = UnitQuaternion::rotation_between(&Vector3::x(), w)
            .unwrap_or_else(|| UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI));
        let q = d.qpos_mut();
        q[0..3].copy_from_slice(p.as_slice());
        q[3..7].copy_from_slice(&[turn.w, turn.i, turn.j, turn.k]);
        // A free joint's angular velocity is in the body's frame.
        let local = turn.inverse() * omega;
        let qv = d.qvel_mut();
        qv[0..3].copy_from_slice(v.as_slice());
        qv[3..6].copy_from_slice(local.as_slice());
        d.kinematics();
    }
}
