//! Gravity compensation Ĝ(q): the joint torques that hold a chain still against gravity.
//!
//! For a hinge joint with world axis `a` through anchor `p`, whose body roots a subtree of mass
//! `M` with centre of mass `c`, gravity `g` exerts the generalised force `a · ((c − p) × M g)`;
//! holding still takes the opposite torque. For a slide joint the force is `a · (M g)`. Both use
//! only the model's masses and the current poses (MuJoCo's `subtree_com`, `xanchor`, `xaxis`),
//! so Ĝ is computed from the model at every call, never tabulated. It equals MuJoCo's bias force
//! `qfrc_bias` at zero velocity (tested), at O(njnt) cost instead of a full RNE pass.

use nalgebra::Vector3;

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
        let g = Vector3::new(g[0], g[1], g[2]);
        for (o, &(j, b, hinge)) in out.iter_mut().zip(&self.joints) {
            let a = Vector3::from_column_slice(&axis[3 * j..3 * j + 3]);
            let f = g * mass[b];
            let generalized = if hinge {
                let r = Vector3::from_column_slice(&com[3 * b..3 * b + 3])
                    - Vector3::from_column_slice(&anchor[3 * j..3 * j + 3]);
                a.dot(&r.cross(&f))
            } else {
                a.dot(&f)
            };
            *o = -generalized;
        }
    }
}
