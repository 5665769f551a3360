//! The Panda scene of `panda-reach`, assembled from robosuite 1.5.2's installed MJCF files (never
//! copied): robot.xml with its visual-only geoms dropped, the mount's collision geoms, and for the
//! "paper" dynamics the PandaGripper welded closed at the hand; then the joint defaults of the
//! chosen [`Dynamics`]. The module docs of [`super`] say why each piece is there.

use std::path::Path;
use std::sync::Arc;

use super::config::Dynamics;
use crate::envs::EnvContext;
use crate::mujoco::Model;
use crate::{assets, Error, Result};

/// Collision geoms of robosuite 1.5.2's `bases/rethink_mount.xml` (the Panda's default mount),
/// in the arm's base frame: robosuite puts the mount's root at base − top_offset = (0, 0, 0.01).
/// The Panda scene's arena: contacts and constraint rows its mjData reserve room for (MuJoCo
/// 2.2.2's defaults, 100 and 500, reserve 12.9 MiB per env, most of it a stack of 5·njmax²).
/// Random torques over 3000 steps of each task and dynamics peak at 10 contacts and 44 rows
/// (tests/arena.rs prints them); these leave 5× and 4.5× of margin, at 2.4 MiB per env. Past
/// them MuJoCo drops contacts with a ContactFull/ConstraintFull warning, which the step reports.
pub const ARENA_NCONMAX: i32 = 50;
/// Constraint rows of the Panda scene's arena (see [`ARENA_NCONMAX`]).
pub const ARENA_NJMAX: i32 = 200;

const MOUNT_GEOMS: &str = r#"
      <geom name="mount_controller_box" type="box" pos="-0.325 0 -0.37" size="0.11 0.2 0.265"/>
      <geom name="mount_pedestal_feet" type="box" pos="-0.1225 0 -0.748" size="0.385 0.35 0.155"/>
      <geom name="mount_pedestal" type="cylinder" pos="-0.02 0 -0.28" size="0.18 0.31"/>"#;

/// Whether a line of robosuite's MJCF is a visual-only mesh geom (group 1, no collisions).
fn is_visual_geom(t: &str) -> bool {
    t.starts_with("<geom") && t.contains("group=\"1\"") && t.contains("contype=\"0\"")
}

/// The value of attribute `name` in one MJCF tag line.
fn attribute<'a>(line: &'a str, name: &str) -> Option<&'a str> {
    let key = format!(" {name}=\"");
    let start = line.find(&key)? + key.len();
    let len = line[start..].find('"')?;
    Some(&line[start..start + len])
}

/// robosuite 1.5.2's PandaGripper (`grippers/panda_gripper.xml`), ready to be welded at the hand.
#[derive(Clone, Debug, PartialEq)]
pub struct GripperParts {
    /// `<mesh>` assets of the kept (collision) geoms, their files as absolute paths.
    pub meshes: String,
    /// The gripper's bodies (`right_gripper` and its children) without the finger joints: the
    /// fingers are welded to the hand at qpos 0, the closed position of both finger slides.
    pub bodies: String,
}

/// Takes the gripper's bodies and collision meshes from panda_gripper.xml: visual-only geoms and
/// their meshes are dropped as for the arm, the two finger slide joints are dropped (fingers
/// held closed), and the file's actuators and force/torque sensors are not taken.
///
/// # Errors
/// [`Error::AssetMissing`] when the file does not have the structure of robosuite 1.5.2's.
pub fn gripper_parts(gripper_xml: &str, grippers_dir: &Path) -> Result<GripperParts> {
    let mut bodies = String::new();
    let mut mesh_lines = Vec::new();
    let (mut in_world, mut finger_joints) = (false, 0);
    for line in gripper_xml.lines() {
        let t = line.trim_start();
        if t.starts_with("<worldbody") || t.starts_with("</worldbody") {
            in_world = t.starts_with("<worldbody");
        } else if t.starts_with("<mesh") {
            mesh_lines.push(line);
        } else if in_world && t.starts_with("<joint") {
            finger_joints += 1;
        } else if in_world && !is_visual_geom(t) {
            bodies.push_str(line);
            bodies.push('\n');
        }
    }
    if finger_joints != 2 || !bodies.contains("<body name=\"right_gripper\"") {
        return Err(Error::AssetMissing(
            "panda_gripper.xml does not look like robosuite 1.5.2's (no right_gripper body with two finger joints)"
                .into(),
        ));
    }
    let mut meshes = String::new();
    for line in mesh_lines {
        let (Some(name), Some(file)) = (attribute(line, "name"), attribute(line, "file")) else {
            return Err(Error::AssetMissing(format!("panda_gripper.xml: a mesh without name or file: {line}")));
        };
        if bodies.contains(&format!("mesh=\"{name}\"")) {
            let path = grippers_dir.join(file);
            meshes.push_str(&format!("    <mesh name=\"{name}\" file=\"{}\"/>\n", path.display()));
        }
    }
    Ok(GripperParts { meshes, bodies })
}

/// robosuite's robot.xml turned into the physics scene described in the module docs: visual
/// geoms dropped, the mount added, `gripper` (when given) inside the hand body `right_hand`, and
/// gravity switched off when `gravity` is false. With `gripper` None and `gravity` true this is
/// the scene panda-reach has always simulated.
///
/// # Errors
/// [`Error::AssetMissing`] when the file does not have the structure of robosuite 1.5.2's.
pub fn scene_xml(robot_xml: &str, panda_dir: &Path, gripper: Option<&GripperParts>, gravity: bool) -> Result<String> {
    let mut out = String::with_capacity(robot_xml.len());
    let (mut saw_compiler, mut saw_base, mut saw_hand, mut saw_asset) = (false, false, false, false);
    for line in robot_xml.lines() {
        let t = line.trim_start();
        let visual_asset = (t.starts_with("<mesh") && t.contains("obj_meshes/")) || t.starts_with("<material");
        if is_visual_geom(t) || visual_asset {
            continue;
        }
        if t.starts_with("<compiler") {
            saw_compiler = true;
            let gravity = if gravity { "" } else { " gravity=\"0 0 0\"" };
            out.push_str(&format!(
                "  <compiler angle=\"radian\" meshdir=\"{}/\"/>\n  <option timestep=\"0.002\" integrator=\"Euler\"{gravity}/>\n",
                panda_dir.display()
            ));
            continue;
        }
        out.push_str(line);
        out.push('\n');
        if t.starts_with("<body name=\"base\"") {
            saw_base = true;
            out.push_str(MOUNT_GEOMS);
            out.push('\n');
        }
        if let Some(g) = gripper {
            if t.starts_with("<asset>") {
                saw_asset = true;
                out.push_str(&g.meshes);
            }
            if t.starts_with("<body name=\"right_hand\"") {
                saw_hand = true;
                out.push_str(&g.bodies);
            }
        }
    }
    if !(saw_compiler && saw_base) || (gripper.is_some() && !(saw_asset && saw_hand)) {
        return Err(Error::AssetMissing(
            "robot.xml does not look like robosuite 1.5.2's Panda (no <compiler>, <asset>, base or right_hand body)"
                .into(),
        ));
    }
    Ok(out)
}

/// Loads the Panda scene for `dynamics` (with gravity unless `gravity` is false) once per context
/// and applies that dynamics' joint defaults.
pub(super) fn load_model(ctx: &EnvContext, dynamics: Dynamics, gravity: bool) -> Result<Arc<Model>> {
    let path = assets::robosuite_panda_xml()?;
    let key = format!("panda-reach:{dynamics}:{}", if gravity { "gravity" } else { "zero-gravity" });
    ctx.cached(&key, || {
        let read = |path: &Path| {
            std::fs::read_to_string(path)
                .map_err(|source| Error::Io { context: format!("reading {}", path.display()), source })
        };
        let dir = path.parent().expect("robot.xml has a parent folder");
        let gripper = match dynamics {
            Dynamics::Robosuite15 => None,
            Dynamics::Paper => {
                let gripper_path = assets::robosuite_panda_gripper_xml()?;
                let grippers_dir = gripper_path.parent().expect("panda_gripper.xml has a parent folder");
                Some(gripper_parts(&read(&gripper_path)?, grippers_dir)?)
            }
        };
        let xml = scene_xml(&read(&path)?, dir, gripper.as_ref(), gravity)?;
        let options = ctx.load_options().tightened(ARENA_NCONMAX, ARENA_NJMAX);
        let mut model = Model::from_xml_string(&xml, &options)?;
        if (model.nq(), model.nv(), model.nu()) != (7, 7, 7) {
            return Err(Error::AssetMissing(format!(
                "expected a 7-joint, 7-motor Panda, got nq {} nu {}",
                model.nq(),
                model.nu()
            )));
        }
        match dynamics {
            Dynamics::Robosuite15 => {
                // robosuite's RobotModel defaults (robot_model.py): frictionloss 0.1, armature 5/(i+1).
                model.dof_frictionloss_mut().fill(0.1);
                for (i, a) in model.dof_armature_mut().iter_mut().enumerate() {
                    *a = 5.0 / (i as f64 + 1.0);
                }
            }
            // The authors' Panda: robot.xml's own damping, no armature, no frictionloss.
            Dynamics::Paper => {}
        }
        Ok(model)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const GRIPPER: &str = r#"<mujoco model="panda_hand">
    <asset>
        <mesh name="hand" file="meshes/panda_gripper/hand.stl" />
        <mesh name="hand_vis" file="meshes/panda_gripper/hand_vis.stl" />
    </asset>
    <actuator>
        <position joint="finger_joint1" name="gripper_finger_joint1"/>
    </actuator>
    <worldbody>
        <body name="right_gripper" pos="0 0 0">
            <geom type="mesh" contype="0" conaffinity="0" group="1" mesh="hand_vis" name="hand_visual"/>
            <geom type="mesh" mesh="hand" group="0" name="hand_collision"/>
            <body name="leftfinger" pos="0 0 0.0524">
                <joint name="finger_joint1" type="slide"/>
            </body>
            <body name="rightfinger" pos="0 0 0.0524">
                <joint name="finger_joint2" type="slide"/>
            </body>
        </body>
    </worldbody>
</mujoco>"#;

    #[test]
    fn the_gripper_loses_its_visuals_joints_and_actuators() {
        let parts = gripper_parts(GRIPPER, Path::new("/g")).unwrap();
        assert_eq!(parts.meshes, "    <mesh name=\"hand\" file=\"/g/meshes/panda_gripper/hand.stl\"/>\n");
        assert!(parts.bodies.contains("hand_collision") && parts.bodies.contains("rightfinger"));
        for gone in ["hand_visual", "<joint", "<actuator", "<position", "<asset"] {
            assert!(!parts.bodies.contains(gone), "{gone} kept:\n{}", parts.bodies);
        }
        let one_joint = GRIPPER.replace("<joint name=\"finger_joint2\" type=\"slide\"/>", "");
        assert!(gripper_parts(&one_joint, Path::new("/g")).is_err());
    }

    #[test]
    fn scenes_differ_only_where_asked() {
        let robot =
            "<mujoco>\n<compiler angle=\"radian\"/>\n<asset>\n<mesh name=\"link0\" file=\"meshes/link0.stl\"/>\n\
                     </asset>\n<worldbody>\n<body name=\"base\">\n<body name=\"right_hand\">\n</body>\n</body>\n\
                     </worldbody>\n</mujoco>";
        let plain = scene_xml(robot, Path::new("/p"), None, true).unwrap();
        assert!(plain.contains("<option timestep=\"0.002\" integrator=\"Euler\"/>") && !plain.contains("gravity"));
        assert!(plain.contains("mount_pedestal") && !plain.contains("right_gripper"));
        let parts = gripper_parts(GRIPPER, Path::new("/g")).unwrap();
        let paper = scene_xml(robot, Path::new("/p"), Some(&parts), false).unwrap();
        assert!(paper.contains("integrator=\"Euler\" gravity=\"0 0 0\"/>"));
        let hand = paper.find("<body name=\"right_hand\">").unwrap();
        let gripper = paper.find("<body name=\"right_gripper\"").unwrap();
        assert!(gripper > hand && paper[hand..gripper].lines().count() == 2, "the gripper is the hand's child");
        assert!(paper.find("hand.stl").unwrap() < paper.find("</asset>").unwrap());
    }
}
