//! The same command, measured again on the other installed MuJoCo 2.2.2 libraries.
//!
//! Two builds of one library cannot share a process (same SONAME, same symbols), so `bench` and
//! `check` find the limit of the other libraries in child processes: this binary again, with
//! `FERROGYM_MUJOCO` naming the library (the child starts itself again onto it, see
//! `ferrogym::mujoco::library`) and the same arguments plus a flag that makes it measure its own
//! library only and print one JSON object.

use std::process::{Command, Stdio};

use anyhow::Context;
use ferrogym::mujoco::library::{self, Library};

/// One other library's answer: the library the child reported and its JSON object.
pub struct OtherLibrary {
    /// The library the child loaded (its own report, not what was asked for).
    pub library: String,
    /// The child's JSON object.
    pub report: serde_json::Value,
}

/// Runs this command again on every installed library other than the loaded one: the original
/// arguments without `--json`, then `extra` (which must make the child print one JSON object
/// with a `mujoco_library` field, and not recurse). The children run one after another, with
/// stderr passed through. A child that fails is an error that names its library.
pub fn run_on_other_libraries(extra: &[&str]) -> anyhow::Result<Vec<OtherLibrary>> {
    let loaded = library::loaded().map_err(anyhow::Error::msg)?;
    let others: Vec<Library> = library::available().into_iter().filter(|l| l.path != loaded.path).collect();
    let exe = std::env::current_exe().context("finding this executable")?;
    let mut answers = Vec::new();
    for lib in others {
        let mut cmd = Command::new(&exe);
        cmd.args(std::env::args_os().skip(1).filter(|a| a != "--json")).args(extra);
        for (k, v) in library::child_env(&lib) {
            cmd.env(k, v);
        }
        let out = cmd
            .stdin(Stdio::null())
            .stderr(Stdio::inherit())
            .output()
            .with_context(|| format!("running {} on the {} library", exe.display(), lib.name))?;
        anyhow::ensure!(
            out.status.success(),
            "the run on the {} library ({}) failed: {}",
            lib.name,
            lib.path.display(),
            out.status
        );
        let text = String::from_utf8_lossy(&out.stdout);
        let report: serde_json::Value = serde_json::from_str(text.trim())
            .with_context(|| format!("reading the {} library's report: {text:?}", lib.name))?;
        let library = report["mujoco_library"].as_str().unwrap_or("unknown").to_string();
        anyhow::ensure!(
            library == lib.name,
            "asked for the {} library ({}), the child ran on {library}",
            lib.name,
            lib.path.display()
        );
        answers.push(OtherLibrary { library, report });
    }
    Ok(answers)
}
