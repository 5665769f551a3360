//! The target satellite: its mass properties for a cylinder radius, the scene with it, and the
//! geometric collision check of the arm against it (physical contacts are off in the scene).

use std::sync::Arc;

use nalgebra::Vector3;

use super::control::{Layout, TargetState};
use super::SERVICER_XML;
use crate::envs::EnvContext;
use crate::mujoco::{Data, LoadOptions, Model};
use crate::Result;

/// Half the height of the target's cylinder (m); its circular faces hold the grasp points.
pub(super) const TARGET_HALF_HEIGHT: f64 = 0.3;
/// Mass of the cylinder (kg).
const TARGET_MASS_CYL: f64 = 800.0;
/// Mass of each panel (kg).
const PANEL_MASS: f64 = 30.0;
/// Half-sizes of each panel (m).
const PANEL_HALF: [f64; 3] = [1.0, 0.5, 0.01];
/// Distance from the target within which the arm counts as collided (m).
const COLLISION_MARGIN: f64 = 0.05;

/// Principal inertia (kg m²) of the target for a cylinder radius (panels attached at its rim).
pub fn target_inertia(radius: f64) -> Vector3<f64> {
    let h = 2.0 * TARGET_HALF_HEIGHT;
    let (m, r) = (TARGET_MASS_CYL, radius);
    let cyl_axis = 0.5 * m * r * r;
    let cyl_trans = m * (3.0 * r * r + h * h) / 12.0;
    let [a, b, c] = [2.0 * PANEL_HALF[0], 2.0 * PANEL_HALF[1], 2.0 * PANEL_HALF[2]];
    let d = r + PANEL_HALF[0];
    let p = PANEL_MASS;
    Vector3::new(
        cyl_trans + 2.0 * p * (b * b + c * c) / 12.0,
        cyl_trans + 2.0 * (p * (a * a + c * c) / 12.0 + p * d * d),
        cyl_axis + 2.0 * (p * (a * a + b * b) / 12.0 + p * d * d),
    )
}

/// The scene with the target of `radius` (m): its cylinder, panels and inertia; cached per radius.
pub(super) fn load_model(ctx: &EnvContext, radius: f64) -> Result<Arc<Model>> {
    ctx.cached(&format!("servicer-sync:r={radius}"), || {
        let mut m = Model::from_xml_string(SERVICER_XML, &LoadOptions::default())?;
        let target = m.body("target")?.index();
        m.body_inertia_mut()[3 * target..3 * target + 3].copy_from_slice(target_inertia(radius).as_slice());
        let cyl = m.geom("target_body")?.index();
        m.geom_size_mut()[3 * cyl] = radius;
        for (name, sign) in [("panel_pos", 1.0), ("panel_neg", -1.0)] {
            let g = m.geom(name)?.index();
            m.geom_pos_mut()[3 * g] = sign * (radius + PANEL_HALF[0]);
        }
        Ok(m)
    })
}

/// Whether an arm link origin or the end-effector is within `COLLISION_MARGIN` of the target's
/// cylinder (of `radius`) or panels; reads the poses in `d` (current after `kinematics`).
pub(super) fn arm_collides(d: &Data, l: &Layout, radius: f64) -> bool {
    let target = l.target_state(d);
    l.arm_points(d).any(|p| near_target(&target, radius, &p))
}

/// Whether the world point `p` (m) is within `COLLISION_MARGIN` of the target's cylinder (of
/// `radius`) or panels.
fn near_target(target: &TargetState, radius: f64, p: &Vector3<f64>) -> bool {
    let x = target.rot.inverse_transform_vector(&(p - target.pos));
    let in_cyl = x.z.abs() <= TARGET_HALF_HEIGHT + COLLISION_MARGIN && x.xy().norm() <= radius + COLLISION_MARGIN;
    let cx = radius + PANEL_HALF[0];
    let in_panel = (x.x.abs() - cx).abs() <= PANEL_HALF[0] + COLLISION_MARGIN
        && x.y.abs() <= PANEL_HALF[1] + COLLISION_MARGIN
        && x.z.abs() <= PANEL_HALF[2] + COLLISION_MARGIN;
    in_cyl || in_panel
}

#[cfg(test)]
mod tests {
    use nalgebra::{Rotation3, Vector3};

    use super::*;

    #[test]
    fn the_inertia_is_the_scenes_and_grows_with_the_radius() {
        // The figures of models/servicer/servicer.xml (cylinder plus panels by parallel axes).
        let i = target_inertia(0.5);
        assert!((i - Vector3::new(79.002, 229.002, 260.0)).norm() < 1e-9, "{i:?}");
        let big = target_inertia(0.6);
        assert!(big.iter().zip(i.iter()).all(|(b, s)| b > s));
    }

    #[test]
    fn the_collision_check_follows_the_targets_pose_and_margin() {
        // Rotated 90° about y: the target's z axis (the cylinder's) along world x.
        let target = TargetState {
            pos: Vector3::new(1.0, 2.0, 3.0),
            rot: Rotation3::from_axis_angle(&Vector3::y_axis(), std::f64::consts::FRAC_PI_2),
            w: Vector3::zeros(),
        };
        let at = |local: Vector3<f64>| near_target(&target, 0.5, &(target.pos + target.rot * local));
        let m = COLLISION_MARGIN;
        // Off a circular face along the axis, on the rim, at a panel's tip; just in and just out.
        for (surface, outward) in [
            (Vector3::new(0.0, 0.0, TARGET_HALF_HEIGHT), Vector3::z()),
            (Vector3::new(0.0, -0.5, 0.0), -Vector3::y()),
            (Vector3::new(0.5 + 2.0 * PANEL_HALF[0], 0.0, 0.0), Vector3::x()),
            (Vector3::new(1.5, 0.0, PANEL_HALF[2]), Vector3::z()),
        ] {
            assert!(at(surface + outward * (m - 1e-6)), "{surface:?} inside the margin");
            assert!(!at(surface + outward * (m + 1e-6)), "{surface:?} outside the margin");
        }
        // 0.4 m along world x is beyond the face (it would be inside the cylinder unrotated).
        assert!(!near_target(&target, 0.5, &(target.pos + Vector3::new(0.4, 0.0, 0.0))));
        assert!(near_target(&target, 0.5, &(target.pos + Vector3::new(0.0, 0.0, 0.4))));
    }
}
