//! Locating third-party assets that are installed, never committed: robosuite 1.5.2's robot
//! models (the Panda arm's and the PandaGripper's MJCF and meshes), which `scripts/setup.sh`
//! installs into the project's virtualenv.

use std::path::{Path, PathBuf};

use crate::{Error, Result};

/// Environment variable that overrides where robosuite's package folder is.
pub const ROBOSUITE_DIR_VAR: &str = "FERROGYM_ROBOSUITE_DIR";

fn venv_candidates(root: &Path) -> Vec<PathBuf> {
    let lib = root.join(".venv/lib");
    let Ok(entries) = std::fs::read_dir(&lib) else {
        return Vec::new();
    };
    entries.filter_map(|e| e.ok()).map(|e| e.path().join("site-packages/robosuite")).collect()
}

/// The installed robosuite package folder (the one holding `models/assets`).
///
/// Looked for, in order: `$FERROGYM_ROBOSUITE_DIR`; the project virtualenv `.venv` under the
/// current directory, under the directories above the running executable, and under the source
/// tree this binary was built from.
///
/// # Errors
/// [`Error::AssetMissing`] with the places searched and how to install it.
pub fn robosuite_dir() -> Result<PathBuf> {
    if let Ok(dir) = std::env::var(ROBOSUITE_DIR_VAR) {
        let dir = PathBuf::from(dir);
        return if dir.join("models/assets").is_dir() {
            Ok(dir)
        } else {
            Err(Error::AssetMissing(format!("${ROBOSUITE_DIR_VAR}={} has no models/assets folder", dir.display())))
        };
    }
    let mut roots: Vec<PathBuf> = Vec::new();
    if let Ok(cwd) = std::env::current_dir() {
        roots.push(cwd);
    }
    if let Ok(exe) = std::env::current_exe() {
        roots.extend(exe.ancestors().skip(1).take(4).map(Path::to_path_buf));
    }
    roots.push(PathBuf::from(env!("CARGO_MANIFEST_DIR")));
    for root in &roots {
        for candidate in venv_candidates(root) {
            if candidate.join("models/assets").is_dir() {
                return Ok(candidate);
            }
        }
    }
    Err(Error::AssetMissing(format!(
        "robosuite 1.5.2 is not installed in a .venv under {}; run scripts/setup.sh \
         (it installs robosuite==1.5.2 --no-deps into .venv) or set ${ROBOSUITE_DIR_VAR}",
        roots.iter().map(|r| r.display().to_string()).collect::<Vec<_>>().join(", ")
    )))
}

/// robosuite's Panda arm MJCF: `models/assets/robots/panda/robot.xml`.
///
/// # Errors
/// [`Error::AssetMissing`] when robosuite is not installed.
pub fn robosuite_panda_xml() -> Result<PathBuf> {
    let path = robosuite_dir()?.join("models/assets/robots/panda/robot.xml");
    if path.is_file() {
        Ok(path)
    } else {
        Err(Error::AssetMissing(format!("{} is missing from the robosuite install", path.display())))
    }
}

/// robosuite's PandaGripper MJCF: `models/assets/grippers/panda_gripper.xml` (its meshes are in
/// `grippers/meshes/panda_gripper/`).
///
/// # Errors
/// [`Error::AssetMissing`] when robosuite is not installed.
pub fn robosuite_panda_gripper_xml() -> Result<PathBuf> {
    let path = robosuite_dir()?.join("models/assets/grippers/panda_gripper.xml");
    if path.is_file() {
        Ok(path)
    } else {
        Err(Error::AssetMissing(format!("{} is missing from the robosuite install", path.display())))
    }
}
