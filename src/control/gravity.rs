//! Gravity compensation Ĝ(q): the joint torques that hold a chain still against gravity.
//!
//! For a hinge joint with world axis `a` through anchor `p`, whose body roots a subtree of mass
//! `M` with centre of mass `c`, gravity `g` exerts the generalised force `a · ((c − p) × M g)`;
//! holding still takes the opposite torque. For a slide joint the force is `a · (M g)`. Both use
//! only the model's masses and the current poses (MuJoCo's `subtree_com`, `xanchor`, `xaxis`),
//! so Ĝ is computed from the model at every call, never tabulated. It equals MuJoCo's bias force
//! `qfrc_bias` at zero velocity (tested), at O(njnt) cost instead of a full RNE pass.

use crate::mujoco::{Data, JointId, JointKind, Model};
use crate::{Error, Result};

/// Gravity-compensation torques for a set of hinge/slide joints.
#[derive(Clone, Debug)]
pub struct GravityCompensation {
    joints: Vec<(usize, usize, bool)>, // (joint index, body index, is_hinge)
}

impl GravityCompensation {
    /// Prepares Ĝ for `joints` (in output order).
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] for free or ball joints (not supported).
    pub fn new(model: &Model, joints: &[JointId]) -> Result<Self> {
        let joints = joints
            .iter()
            .map(|&j| match model.joint_kind(j) {
                JointKind::Hinge => Ok((j.index(), model.joint_body(j).index(), true)),
                JointKind::Slide => Ok((j.index(), model.joint_body(j).index(), false)),
                kind => Err(Error::InvalidConfig {
                    env: "gravity compensation".into(),
                    message: format!("joint {} is {kind:?}; only hinge and slide joints are supported", j.index()),
                }),
            })
            .collect::<Result<_>>()?;
        Ok(GravityCompensation { joints })
    }

    /// Writes Ĝ(q) (N·m or N) into `out`, one value per joint, for the poses currently in
    /// `data` (valid after `forward`, `step1` or `kinematics` + com; `subtree_com` must be current).
    pub fn compute(&self, data: &Data, out: &mut [f64]) {
        let model = data.model();
        let g = model.gravity();
        let mass = model.body_subtreemass();
        let com = data.subtree_com();
        let anchor = data.xanchor();
        let axis = data.xaxis();
        for (o, &(j, b, hinge)) in out.iter_mut().zip(&self.joints) {
            let a = &axis[3 * j..3 * j + 3];
            let f = [mass[b] * g[0], mass[b] * g[1], mass[b] * g[2]];
            let generalized = if hinge {
                let r = [
                    com[3 * b] - anchor[3 * j],
                    com[3 * b + 1] - anchor[3 * j + 1],
                    com[3 * b + 2] - anchor[3 * j + 2],
                ];
                let torque = [
                    r[1] * f[2] - r[2] * f[1],
                    r[2] * f[0] - r[0] * f[2],
                    r[0] * f[1] - r[1] * f[0],
                ];
                a[0] * torque[0] + a[1] * torque[1] + a[2] * torque[2]
            } else {
                a[0] * f[0] + a[1] * f[1] + a[2] * f[2]
            };
            *o = -generalized;
        }
    }
}
