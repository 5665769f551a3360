//! Generates the raw MuJoCo 2.2.2 bindings with bindgen, links Debian's libmujoco, and compiles
//! the gRPC protocol in proto/.
//!
//! The headers come from Debian's `libmujoco-dev` (installed by `scripts/setup.sh`); the
//! bindings land in `$OUT_DIR/mujoco_sys.rs` and are included by the private module
//! `src/mujoco/sys.rs`. Nothing else in the crate sees them.

use std::env;
use std::path::{Path, PathBuf};

fn main() {
    let include_dir = env::var("MUJOCO_INCLUDE_DIR").unwrap_or_else(|_| "/usr/include".to_string());
    let header = Path::new(&include_dir).join("mujoco/mujoco.h");
    if !header.exists() {
        panic!(
            "MuJoCo headers not found at {} — install Debian's libmujoco-dev (run scripts/setup.sh), \
             or point MUJOCO_INCLUDE_DIR at the folder that holds mujoco/mujoco.h",
            header.display()
        );
    }
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-env-changed=MUJOCO_INCLUDE_DIR");
    println!("cargo:rerun-if-changed={}", header.display());
    println!("cargo:rustc-link-lib=dylib=mujoco");
    // With the `torch` feature, torch-sys (links = "tch") tells its direct dependents where the
    // libtorch shared libraries are; bake that folder into the binaries' rpath so `ferrogym`
    // runs without LD_LIBRARY_PATH.
    if let Ok(lib) = env::var("DEP_TCH_LIBTORCH_LIB") {
        println!("cargo:rustc-link-arg=-Wl,-rpath,{lib}");
    }

    let bindings = bindgen::Builder::default()
        .header(header.to_string_lossy())
        .clang_arg(format!("-I{include_dir}"))
        // Without an allowlist math.h macros collide; these cover the whole public API.
        .allowlist_function("mj_.*|mju_.*|mjv_.*|mjr_.*|mjd_.*")
        .allowlist_type("mj.*")
        .allowlist_var("mj.*|mjcb_.*|mju_user_.*")
        .derive_default(true)
        .layout_tests(false)
        .generate_comments(false)
        .parse_callbacks(Box::new(bindgen::CargoCallbacks::new()))
        .generate()
        .expect("bindgen failed on the MuJoCo headers");

    let out_dir = PathBuf::from(env::var("OUT_DIR").unwrap());
    bindings.write_to_file(out_dir.join("mujoco_sys.rs")).expect("could not write the MuJoCo bindings");

    // The gRPC protocol (protoc from Debian's protobuf-compiler), plus a descriptor set for
    // server reflection.
    println!("cargo:rerun-if-changed=proto");
    tonic_prost_build::configure()
        .file_descriptor_set_path(out_dir.join("ferrogym_descriptor.bin"))
        .compile_protos(&["proto/ferrogym/v1/ferrogym.proto"], &["proto"])
        .expect("protoc failed on proto/ferrogym/v1/ferrogym.proto (install protobuf-compiler)");
}
