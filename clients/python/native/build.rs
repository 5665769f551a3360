//! The extension finds the MuJoCo library the way the `ferrogym` binaries do: a RUNPATH to
//! `.mujoco/official` (the official 2.2.2 build, with AVX) when `scripts/setup.sh` installed it,
//! else Debian's from the system path; `LD_LIBRARY_PATH` overrides it (FERROGYM_MUJOCO=debian in
//! scripts/on_library.sh). A dependency's link arguments do not reach a cdylib, hence this file.

use std::path::PathBuf;

fn main() {
    let root = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap()).join("../../..");
    let official = root.join(".mujoco/official");
    println!("cargo:rerun-if-changed={}", official.join("libmujoco.so.2.2.2").display());
    if official.join("libmujoco.so.2.2.2").exists() {
        let dir = official.canonicalize().unwrap();
        println!("cargo:rustc-link-arg=-Wl,--enable-new-dtags");
        println!("cargo:rustc-link-arg=-Wl,-rpath,{}", dir.display());
    }
}
