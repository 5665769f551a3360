//! Which build of MuJoCo 2.2.2 this process runs on, and how to run on another one.
//!
//! ferrogym binds MuJoCo 2.2.2 through bindings generated from Debian's headers; any library of
//! that version and ABI (SONAME `libmujoco.so.2.2.2`) can sit under them. Two are known:
//!
//! | name | what | where |
//! |---|---|---|
//! | `official` | the official 2.2.2 build that PyPI's `mujoco==2.2.2` wheel ships (AVX code, self-contained) | `.mujoco/official/` of the repository, installed by `scripts/setup.sh`, checked by [`OFFICIAL_SHA256`] |
//! | `debian` | Debian 12's `libmujoco2.2.2` (built for the baseline x86-64: no AVX) | `/usr/lib/<triplet>/`; `.mujoco/debian/` holds a link to it |
//!
//! Which one a binary loads is set when it is built (`FERROGYM_MUJOCO` for `cargo build`,
//! default `official` when installed; build.rs bakes that folder in as the binary's RUNPATH) and
//! can be changed when it runs: `FERROGYM_MUJOCO=debian ferrogym …` makes the binary start
//! itself again with that folder first on `LD_LIBRARY_PATH` ([`reexec_for_requested`]), which
//! the dynamic loader searches before a RUNPATH. `FERROGYM_MUJOCO` may also name a folder that
//! holds some other `libmujoco.so.2.2.2` (a build of your own); it is reported as `custom`.
//!
//! What was loaded is read off the process's own mappings (`/proc/self/maps`), not assumed:
//! [`loaded`] names it by its SHA-256 and path, and every report (`serve`, `bench`, `check`,
//! `GetServerInfo`, run.json) carries that name.

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use sha2::{Digest, Sha256};

/// SHA-256 of `mujoco/libmujoco.so.2.2.2` in PyPI's
/// `mujoco-2.2.2-cp310-cp310-manylinux_2_17_x86_64.manylinux2014_x86_64.whl` (the same file is in
/// every CPython wheel of 2.2.2 for x86-64 Linux); `scripts/setup.sh` checks the wheel and this
/// file before installing it.
pub const OFFICIAL_SHA256: &str = "63bb16223b4ef9b86485aea53a9c83d61506ed3131dfd4b62c001f24809d4d61";

/// The file name (and SONAME) of every MuJoCo 2.2.2 library.
pub const FILE_NAME: &str = "libmujoco.so.2.2.2";

/// The environment variable that picks the library at run time (`official`, `debian` or a
/// folder); unset: the one the binary was built with, or whatever `LD_LIBRARY_PATH` found.
pub const SELECT_VAR: &str = "FERROGYM_MUJOCO";

/// Set (to the choice) in the environment of a process that [`reexec_for_requested`] started
/// for that choice, so it never loops; a child asked for another choice may still switch.
const REEXEC_VAR: &str = "FERROGYM_MUJOCO_REEXEC";

/// The library this binary was linked to run on (build.rs: `official`, `debian` or a folder).
pub const BUILT_WITH: &str = env!("FERROGYM_MUJOCO_BUILT_WITH");

/// The repository's folder of library choices (`<repo>/.mujoco`), as build.rs saw it.
const LIBRARIES_DIR: &str = env!("FERROGYM_MUJOCO_LIBRARIES_DIR");

/// One MuJoCo 2.2.2 library: its name, the file and the file's SHA-256.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Library {
    /// `official`, `debian` or `custom`.
    pub name: String,
    /// The library file, links resolved.
    pub path: PathBuf,
    /// SHA-256 of the file, lower-case hex.
    pub sha256: String,
}

impl std::fmt::Display for Library {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} ({})", self.name, self.path.display())
    }
}

/// Debian's library file for this architecture (whether or not it is installed).
pub fn debian_path() -> PathBuf {
    let triplet = format!("{}-linux-gnu", std::env::consts::ARCH);
    Path::new("/usr/lib").join(triplet).join(FILE_NAME)
}

/// The folder that holds the library of a choice (`official`, `debian`, or a folder given as is).
pub fn folder_of(choice: &str) -> PathBuf {
    match choice {
        "official" | "debian" => Path::new(LIBRARIES_DIR).join(choice),
        dir => PathBuf::from(dir),
    }
}

fn sha256_hex(path: &Path) -> std::io::Result<String> {
    let bytes = std::fs::read(path)?;
    let digest = Sha256::digest(&bytes);
    Ok(digest.iter().map(|b| format!("{b:02x}")).collect())
}

/// Names a library file: `official` by its hash, `debian` by Debian's path, else `custom`.
pub fn identify(path: &Path) -> std::io::Result<Library> {
    let path = std::fs::canonicalize(path)?;
    let sha256 = sha256_hex(&path)?;
    let debian = std::fs::canonicalize(debian_path()).ok();
    let name = if sha256 == OFFICIAL_SHA256 {
        "official"
    } else if debian.as_deref() == Some(path.as_path()) {
        "debian"
    } else {
        "custom"
    };
    Ok(Library { name: name.to_string(), path, sha256 })
}

/// The MuJoCo library mapped into this process (read from `/proc/self/maps` once).
pub fn loaded() -> Result<&'static Library, String> {
    static LOADED: OnceLock<Result<Library, String>> = OnceLock::new();
    LOADED
        .get_or_init(|| {
            let maps =
                std::fs::read_to_string("/proc/self/maps").map_err(|e| format!("reading /proc/self/maps: {e}"))?;
            let path = maps
                .lines()
                .filter_map(|l| l.split_whitespace().nth(5))
                .find(|p| Path::new(p).file_name().is_some_and(|f| f.to_string_lossy().starts_with("libmujoco.so")))
                .ok_or("no libmujoco is mapped into this process")?;
            identify(Path::new(path)).map_err(|e| format!("reading {path}: {e}"))
        })
        .as_ref()
        .map_err(Clone::clone)
}

/// The name of the library in use, or "unknown" when it cannot be read.
pub fn loaded_name() -> String {
    loaded().map_or_else(|_| "unknown".to_string(), |l| l.name.clone())
}

/// The choice asked for in [`SELECT_VAR`], if any (empty counts as unset).
pub fn requested() -> Option<String> {
    std::env::var(SELECT_VAR).ok().filter(|v| !v.trim().is_empty()).map(|v| v.trim().to_string())
}

/// True when `lib` is what `choice` names.
fn satisfies(lib: &Library, choice: &str) -> bool {
    match choice {
        "official" | "debian" => lib.name == choice,
        dir => std::fs::canonicalize(Path::new(dir).join(FILE_NAME)).ok().as_deref() == Some(lib.path.as_path()),
    }
}

/// Every library of the known choices that is installed on this machine, the loaded one first.
pub fn available() -> Vec<Library> {
    let mut found: Vec<Library> = loaded().ok().cloned().into_iter().collect();
    for choice in ["official", "debian"] {
        if let Ok(lib) = identify(&folder_of(choice).join(FILE_NAME)) {
            if lib.name == choice && !found.iter().any(|f| f.path == lib.path) {
                found.push(lib);
            }
        }
    }
    found
}

/// The environment for a child of this binary that should run on `lib`: `FERROGYM_MUJOCO` set
/// to its folder, so the child re-executes itself onto it if its RUNPATH found another.
pub fn child_env(lib: &Library) -> Vec<(String, OsString)> {
    let dir = lib.path.parent().map(Path::to_path_buf).unwrap_or_default();
    let choice = if lib.name == "custom" { dir.into_os_string() } else { OsString::from(&lib.name) };
    vec![(SELECT_VAR.to_string(), choice)]
}

/// What [`reexec_for_requested`] decided.
#[derive(Debug, PartialEq, Eq)]
pub enum Selection {
    /// Nothing asked for, or what was asked for is loaded.
    Loaded,
    /// The request cannot be met; the message says why.
    Refused(String),
}

/// Honours `FERROGYM_MUJOCO` for this process: when it asks for a library other than the one
/// loaded, starts this executable again (same arguments, same pid: `execve`) with that
/// library's folder first on `LD_LIBRARY_PATH`. Returns only when nothing needs to change or
/// the request cannot be met. Call it first thing in `main`, before any thread exists.
pub fn reexec_for_requested() -> Selection {
    let Some(choice) = requested() else { return Selection::Loaded };
    let lib = match loaded() {
        Ok(l) => l,
        Err(e) => return Selection::Refused(e),
    };
    if satisfies(lib, &choice) {
        return Selection::Loaded;
    }
    let dir = folder_of(&choice);
    if !dir.join(FILE_NAME).exists() {
        return Selection::Refused(format!(
            "{SELECT_VAR}={choice}: {} does not exist (official and debian are installed by scripts/setup.sh)",
            dir.join(FILE_NAME).display()
        ));
    }
    if std::env::var(REEXEC_VAR).ok().as_deref() == Some(choice.as_str()) {
        return Selection::Refused(format!(
            "{SELECT_VAR}={choice}: started again with {} first on LD_LIBRARY_PATH and still loaded {lib}; \
             for \"official\" the file's SHA-256 must be {OFFICIAL_SHA256}",
            dir.display()
        ));
    }
    let mut path = OsString::from(dir.as_os_str());
    if let Some(old) = std::env::var_os("LD_LIBRARY_PATH").filter(|v| !v.is_empty()) {
        path.push(":");
        path.push(old);
    }
    let exe = match std::env::current_exe() {
        Ok(e) => e,
        Err(e) => return Selection::Refused(format!("{SELECT_VAR}={choice}: cannot find this executable: {e}")),
    };
    use std::os::unix::process::CommandExt;
    let err = std::process::Command::new(exe)
        .args(std::env::args_os().skip(1))
        .env("LD_LIBRARY_PATH", path)
        .env(REEXEC_VAR, &choice)
        .exec();
    Selection::Refused(format!("{SELECT_VAR}={choice}: could not start again on {}: {err}", dir.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_loaded_library_is_named_by_its_file() {
        let lib = loaded().expect("a libmujoco is mapped into the test binary");
        assert_eq!(lib.path.file_name().unwrap(), FILE_NAME);
        assert_eq!(lib.sha256.len(), 64);
        assert_eq!(lib.name == "official", lib.sha256 == OFFICIAL_SHA256);
        // The suite runs under either library; when it says which, that one must be loaded.
        if let Some(choice) = requested() {
            assert!(satisfies(lib, &choice), "{SELECT_VAR}={choice} but {lib} is loaded");
        }
    }

    #[test]
    fn a_file_that_is_neither_build_is_custom() {
        let dir = tempfile::tempdir().unwrap();
        let fake = dir.path().join(FILE_NAME);
        std::fs::write(&fake, b"not a library").unwrap();
        let lib = identify(&fake).unwrap();
        assert_eq!(lib.name, "custom");
        // `printf "not a library" | sha256sum`
        assert_eq!(lib.sha256, "f6bb034ecdd65239971cf2fbc49cb6ecef0dc0a192e40c2884e68e3346503e69");
    }
}
