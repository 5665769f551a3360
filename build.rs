//! Generates the raw MuJoCo 2.2.2 bindings with bindgen, links libmujoco 2.2.2, and compiles
//! the gRPC protocol in proto/.
//!
//! The headers come from Debian's `libmujoco-dev` (installed by `scripts/setup.sh`); the
//! bindings land in `$OUT_DIR/mujoco_sys.rs` and are included by the private module
//! `src/mujoco/sys.rs`. Nothing else in the crate sees them.
//!
//! The library: every build of MuJoCo 2.2.2 has the SONAME `libmujoco.so.2.2.2`, so the binaries
//! link Debian's `libmujoco.so` and find, when they run, the one their RUNPATH names first.
//! `FERROGYM_MUJOCO` picks it (src/mujoco/library.rs): `official` (the default when
//! `scripts/setup.sh` has installed it in `.mujoco/official/`: the official 2.2.2 build, with AVX),
//! `debian` (Debian's, no RUNPATH), or a folder holding some other `libmujoco.so.2.2.2`. The
//! RUNPATH (not the old RPATH: `--enable-new-dtags`) lets `LD_LIBRARY_PATH` override it, which is
//! how `FERROGYM_MUJOCO` switches a built binary at run time.

use std::env;
use std::path::{Path, PathBuf};

/// Bakes the chosen MuJoCo library's folder into the binaries' RUNPATH and tells the crate which
/// it is (`FERROGYM_MUJOCO_BUILT_WITH`) and where the choices live (`FERROGYM_MUJOCO_LIBRARIES_DIR`).
fn link_library_choice() {
    let root = PathBuf::from(env::var("CARGO_MANIFEST_DIR").unwrap()).join(".mujoco");
    println!("cargo:rerun-if-env-changed=FERROGYM_MUJOCO");
    println!("cargo:rerun-if-changed={}", root.join("official/libmujoco.so.2.2.2").display());
    let asked = env::var("FERROGYM_MUJOCO").ok().filter(|v| !v.trim().is_empty());
    let choice = asked.clone().unwrap_or_else(|| "official".to_string());
    let dir = match choice.as_str() {
        "debian" => None,
        "official" => Some(root.join("official")),
        other => Some(PathBuf::from(other)),
    };
    let built_with = match dir {
        Some(dir) if dir.join("libmujoco.so.2.2.2").exists() => {
            println!("cargo:rustc-link-arg=-Wl,--enable-new-dtags");
            println!("cargo:rustc-link-arg=-Wl,-rpath,{}", dir.display());
            choice
        }
        Some(dir) if asked.is_some() => panic!(
            "FERROGYM_MUJOCO={choice}: {} is missing (scripts/setup.sh installs the official build)",
            dir.join("libmujoco.so.2.2.2").display()
        ),
        Some(dir) => {
            println!(
                "cargo:warning=the official MuJoCo 2.2.2 build is not installed at {}: linking Debian's \
                 libmujoco (no AVX; run scripts/setup.sh for the official one)",
                dir.display()
            );
            "debian".to_string()
        }
        None => "debian".to_string(),
    };
    println!("cargo:rustc-env=FERROGYM_MUJOCO_BUILT_WITH={built_with}");
    println!("cargo:rustc-env=FERROGYM_MUJOCO_LIBRARIES_DIR={}", root.display());
}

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
    link_library_choice();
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
