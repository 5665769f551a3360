//! The choice of MuJoCo 2.2.2 library (src/mujoco/library.rs), through real `ferrogym`
//! processes: `FERROGYM_MUJOCO` switches a built binary, every report names what was loaded, and
//! `check`/`bench` measure the other library beside it.

use std::path::{Path, PathBuf};
use std::process::Command;

use ferrogym::mujoco::library::{self, FILE_NAME, OFFICIAL_SHA256};

fn ferrogym(choice: &str, args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_ferrogym"))
        .args(args)
        .env(library::SELECT_VAR, choice)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run ferrogym")
}

fn json(out: &std::process::Output) -> serde_json::Value {
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&out.stdout)))
}

/// The official build, as scripts/setup.sh installs it (the README's test command runs it first).
fn official() -> PathBuf {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join(".mujoco/official").join(FILE_NAME);
    let lib = library::identify(&file).unwrap_or_else(|e| panic!("{}: {e}; run scripts/setup.sh", file.display()));
    assert_eq!(lib.sha256, OFFICIAL_SHA256, "{} is not the official build", file.display());
    file
}

const CARTPOLE: &str = "models/examples/cartpole.xml";

#[test]
fn each_choice_loads_its_library_and_reports_the_other_beside_it() {
    let official = std::fs::canonicalize(official()).unwrap();
    let debian = std::fs::canonicalize(library::debian_path()).unwrap();
    for (choice, path, other) in [("official", &official, "debian"), ("debian", &debian, "official")] {
        let r = json(&ferrogym(choice, &["check", CARTPOLE, "--steps", "500", "--json"]));
        assert_eq!(r["mujoco_library"], choice, "{r}");
        assert_eq!(r["mujoco_library_path"], path.to_str().unwrap(), "{r}");
        let others = r["other_libraries"].as_array().unwrap();
        assert_eq!(others.len(), 1, "{r}");
        assert_eq!(others[0]["mujoco_library"], other, "{r}");
        let (mine, theirs) =
            (r["steps_per_s_total"].as_f64().unwrap(), others[0]["steps_per_s_total"].as_f64().unwrap());
        assert!(mine > 0.0 && theirs > 0.0, "{r}");
        assert_eq!(r["limit_steps_per_s_total"].as_f64().unwrap(), mine.max(theirs), "the limit is the faster: {r}");
    }
}

#[test]
fn bench_measures_the_raw_limit_on_every_library() {
    for choice in ["official", "debian"] {
        let args = ["bench", "mjcf", "--num-envs", "2", "--threads", "1", "--steps", "20", "--rounds", "1", "--json"];
        let r = json(&ferrogym(choice, &args));
        assert_eq!(r["mujoco_library"], choice, "{r}");
        let limits = r["limits"].as_array().unwrap();
        let names: Vec<&str> = limits.iter().map(|l| l["mujoco_library"].as_str().unwrap()).collect();
        assert_eq!(names.len(), 2, "{r}");
        assert_eq!(names[0], choice, "the loaded library's own limit comes first: {r}");
        assert!(names.contains(&"official") && names.contains(&"debian"), "{r}");
        let own = limits[0]["limit_physics_steps_per_s"].as_f64().unwrap();
        assert_eq!(r["limit_physics_steps_per_s"].as_f64().unwrap(), own, "the ratio is against its own library: {r}");
        let fastest = limits.iter().map(|l| l["limit_physics_steps_per_s"].as_f64().unwrap()).fold(0.0, f64::max);
        assert_eq!(r["fastest_limit_physics_steps_per_s"].as_f64().unwrap(), fastest, "{r}");
    }
}

#[test]
fn another_file_of_the_same_soname_runs_and_is_named_custom() {
    // The official file with one byte appended (past the ELF's last section: the loader never
    // reads it) is the same code under another hash: it loads, and is reported as custom.
    let tmp = tempfile::tempdir().unwrap();
    let mut bytes = std::fs::read(official()).unwrap();
    bytes.push(0);
    std::fs::write(tmp.path().join(FILE_NAME), &bytes).unwrap();
    let dir = tmp.path().to_str().unwrap();
    let r = json(&ferrogym(dir, &["check", CARTPOLE, "--steps", "200", "--json", "--this-library-only"]));
    assert_eq!(r["mujoco_library"], "custom", "{r}");
    assert_eq!(r["mujoco_version"], "2.2.2");
    let canonical = std::fs::canonicalize(tmp.path().join(FILE_NAME)).unwrap();
    assert_eq!(r["mujoco_library_path"], canonical.to_str().unwrap());
    assert_ne!(r["mujoco_library_sha256"], OFFICIAL_SHA256);
}

#[test]
fn a_choice_that_is_not_installed_is_refused_with_the_reason() {
    let out = ferrogym("/no/such/folder", &["check", CARTPOLE, "--steps", "10"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("/no/such/folder/libmujoco.so.2.2.2 does not exist"), "{err}");
}

#[cfg(feature = "torch")]
#[test]
fn a_run_json_names_its_library() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let small =
        ["--num-envs", "2", "--hp", "n_steps=32", "--hp", "num_minibatches=2", "--hp", "update_epochs=1", "--quiet"];
    let mut args = vec!["train", "mjcf", "--out", out.to_str().unwrap(), "--total-steps", "64"];
    args.extend_from_slice(&small);
    let o = ferrogym("debian", &args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let info = || -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(out.join("run.json")).unwrap()).unwrap()
    };
    assert_eq!(info()["mujoco_library"], "debian");
    // Resumed on the other library, the run says it ran on both, in turn, and warns.
    let mut more = vec!["train", "mjcf", "--out", out.to_str().unwrap(), "--total-steps", "128", "--resume"];
    more.extend_from_slice(&small);
    let o = ferrogym("official", &more);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no longer bit-reproducible"), "{o:?}");
    assert_eq!(info()["mujoco_library"], "debian+official");
}
