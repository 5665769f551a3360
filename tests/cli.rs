//! The `ferrogym` command line, run as a real process.

mod common;

use std::process::Command;

fn ferrogym(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_ferrogym"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run ferrogym")
}

#[test]
fn every_command_has_help() {
    for args in [
        vec!["--help"],
        vec!["envs", "--help"],
        vec!["check", "--help"],
        vec!["rollout", "--help"],
        vec!["bench", "--help"],
        vec!["eval", "--help"],
        vec!["serve", "--help"],
        vec!["train", "--help"],
        vec!["curves", "--help"],
        vec!["track", "--help"],
    ] {
        let out = ferrogym(&args);
        assert!(out.status.success(), "{args:?}");
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(text.contains("Usage"), "{args:?}: {text}");
    }
}

#[test]
fn envs_lists_specs_and_config_fields() {
    let out = ferrogym(&["envs", "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let mjcf = doc.as_array().unwrap().iter().find(|e| e["id"] == "mjcf").expect("mjcf listed");
    assert_eq!(mjcf["default_spec"]["observation"]["shape"][0], 4);
    let fields: Vec<&str> = mjcf["config"].as_array().unwrap().iter().map(|f| f["name"].as_str().unwrap()).collect();
    assert!(fields.contains(&"frame_skip") && fields.contains(&"model"), "{fields:?}");
    let text = ferrogym(&["envs"]);
    assert!(String::from_utf8_lossy(&text.stdout).contains("frame_skip"));
}

#[test]
fn check_reports_counts_memory_and_speed() {
    let out = ferrogym(&["check", "models/examples/cartpole.xml", "--steps", "2000", "--threads", "2", "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let r: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(r["counts"]["nbody"], 3);
    assert_eq!(r["counts"]["nu"], 1);
    assert_eq!(r["threads"], 2);
    assert!(r["steps_per_s_total"].as_f64().unwrap() > 0.0);
    assert!(r["reserved_mb_per_data"].as_f64().unwrap() < 60.0);
    let text = ferrogym(&["check", "models/examples/cartpole.xml", "--steps", "100"]);
    let text = String::from_utf8_lossy(&text.stdout);
    assert!(text.contains("steps/s") && text.contains("MB reserved per mjData"), "{text}");
}

#[test]
fn check_fails_cleanly_on_bad_models() {
    let out = ferrogym(&["check", "no/such/model.xml"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no/such/model.xml"));
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.xml");
    std::fs::write(&bad, "<mujoco><worldbody><geom type=\"box\"/></mujoco>").unwrap();
    let out = ferrogym(&["check", bad.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("MuJoCo could not load") && err.contains("XML"), "{err}");
    let out = ferrogym(&["check", "models/examples/cartpole.xml", "--threads", "0"]);
    assert!(!out.status.success());
}

#[test]
fn eval_writes_success_rates_and_the_stretch_histogram() {
    let dir = tempfile::tempdir().unwrap();
    let out = ferrogym(&[
        "eval",
        "servicer-sync",
        "--episodes",
        "3",
        "--num-envs",
        "3",
        "--policy",
        "zero",
        "--set",
        "episode_s=6",
        "--scenario",
        "baseline",
        "--scenario",
        "locked-joint-2",
        "--out",
        dir.path().to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("{5.0 cm, 5 deg}") && text.contains("{5.0 cm, 10 deg}"), "{text}");
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("eval.json")).unwrap()).unwrap();
    assert_eq!(report["scenarios"].as_array().unwrap().len(), 2);
    assert_eq!(report["scenarios"][1]["config"]["locked_joint"], 2);
    let png = std::fs::read(dir.path().join("longest_stretch.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    let bad = ferrogym(&["eval", "servicer-sync", "--scenario", "nope", "--out", dir.path().to_str().unwrap()]);
    assert!(!bad.status.success() && String::from_utf8_lossy(&bad.stderr).contains("multi-axis"));
}

#[test]
fn env_configs_take_the_same_flags_in_every_command() {
    for cmd in ["rollout", "eval", "bench", "train"] {
        let help = String::from_utf8_lossy(&ferrogym(&[cmd, "--help"]).stdout).to_string();
        assert!(help.contains("--env-config <FILE>") && help.contains("--set <KEY=VALUE>"), "{cmd}: {help}");
        assert!(!help.contains("--config <"), "{cmd}: {help}");
    }
    let help = String::from_utf8_lossy(&ferrogym(&["train", "--help"]).stdout).to_string();
    assert!(help.contains("--train-config <FILE>") && help.contains("--hp <KEY=VALUE>"), "{help}");

    let dir = tempfile::tempdir().unwrap();
    let toml_cfg = dir.path().join("env.toml");
    std::fs::write(&toml_cfg, "gravity_compensation = false\ntask = \"task2\"\n").unwrap();
    let json_cfg = dir.path().join("env.json");
    std::fs::write(&json_cfg, r#"{"gravity_compensation": false, "task": "task2"}"#).unwrap();
    let rollout = |name: &str, extra: &[&str]| -> Vec<u8> {
        let out = dir.path().join(name);
        let mut args = vec![
            "rollout",
            "panda-reach",
            "--num-envs",
            "2",
            "--threads",
            "1",
            "--steps",
            "5",
            "--seed",
            "3",
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        let run = ferrogym(&args);
        assert!(run.status.success(), "{extra:?}: {}", String::from_utf8_lossy(&run.stderr));
        std::fs::read(out).unwrap()
    };
    let from_toml = rollout("toml.npz", &["--env-config", toml_cfg.to_str().unwrap()]);
    let from_json = rollout("json.npz", &["--env-config", json_cfg.to_str().unwrap()]);
    let from_sets = rollout("sets.npz", &["--set", "gravity_compensation=false", "--set", "task=task2"]);
    let defaults = rollout("defaults.npz", &[]);
    assert!(from_toml == from_json && from_json == from_sets, "the same config three ways");
    assert!(from_toml != defaults);
    // --set applies after the file.
    let over = ferrogym(&[
        "rollout",
        "panda-reach",
        "--env-config",
        toml_cfg.to_str().unwrap(),
        "--set",
        "task=task9",
        "--steps",
        "1",
        "--out",
        "/tmp/never.npz",
    ]);
    assert!(!over.status.success() && String::from_utf8_lossy(&over.stderr).contains("task9"));
    let old = ferrogym(&[
        "rollout",
        "panda-reach",
        "--config",
        toml_cfg.to_str().unwrap(),
        "--steps",
        "1",
        "--out",
        "/tmp/never.npz",
    ]);
    assert!(!old.status.success() && String::from_utf8_lossy(&old.stderr).contains("--config"));
}

#[test]
fn eval_sweeps_a_config_key_with_the_envs_own_metrics() {
    let dir = tempfile::tempdir().unwrap();
    let out = ferrogym(&[
        "eval",
        "capsule-track",
        "--episodes",
        "2",
        "--num-envs",
        "2",
        "--policy",
        "random",
        "--set",
        "episode_s=4",
        "--sweep",
        "stomach=test-0,test-1",
        "--out",
        dir.path().to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("eval.json")).unwrap()).unwrap();
    let sweep = report["sweep"].as_array().unwrap();
    assert_eq!(sweep.len(), 2);
    assert_eq!(sweep[1]["value"], "test-1");
    // capsule-track's metrics (declared by its registry entry) ran for each value.
    assert!(sweep[0]["metrics"]["motions"].as_u64().unwrap() > 0, "{}", sweep[0]);
    assert!(report["scenarios"][0]["metrics"]["translational_error_mm"].as_f64().unwrap() > 0.0);
    for png in ["sweep.png", "reward_heatmap_baseline.png", "reward_heatmap_stomach-test-1.png"] {
        assert_eq!(&std::fs::read(dir.path().join(png)).unwrap()[..8], b"\x89PNG\r\n\x1a\n", "{png}");
    }
    let bad = ferrogym(&["eval", "capsule-track", "--sweep", "stomach", "--out", dir.path().to_str().unwrap()]);
    assert!(!bad.status.success() && String::from_utf8_lossy(&bad.stderr).contains("KEY=V1"));
}

/// The bytes and header of one array of an .npz written by `rollout`.
fn npz_array(path: &std::path::Path, name: &str) -> (String, Vec<u8>) {
    use std::io::Read;
    let mut zip = zip::ZipArchive::new(std::fs::File::open(path).unwrap()).unwrap();
    let mut bytes = Vec::new();
    zip.by_name(&format!("{name}.npy")).unwrap().read_to_end(&mut bytes).unwrap();
    let header_len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    (String::from_utf8_lossy(&bytes[10..10 + header_len]).to_string(), bytes[10 + header_len..].to_vec())
}

#[test]
fn rollout_saves_snapshots_that_restore() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("states.npz");
    let args = ["rollout", "mjcf", "--num-envs", "2", "--threads", "1", "--steps", "5", "--seed", "3"];
    let run = ferrogym(&[&args[..], &["--save-states", "--save-every", "2", "--out", out.to_str().unwrap()]].concat());
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let (header, steps) = npz_array(&out, "state_steps");
    assert!(header.contains("(3,)"), "{header}");
    assert_eq!(steps, [0u32, 2, 4].iter().flat_map(|s| s.to_le_bytes()).collect::<Vec<_>>());
    let (header, states) = npz_array(&out, "states");
    assert!(header.contains("'|u1'") && header.contains("(3, 2, "), "{header}");
    let len = states.len() / 6;
    // The last row (after 4 steps) restores into a fresh batch of the same env and config.
    let ctx = ferrogym::envs::EnvContext::new(common::models_dir());
    let mut batch = ferrogym::batch::Batch::new(&ctx, "mjcf", &serde_json::json!({}), 2, Default::default()).unwrap();
    let rows: Vec<&[u8]> = states[4 * len..].chunks(len).collect();
    let restored = batch.set_states(None, &rows).unwrap();
    assert_eq!(restored.rows, 2);
    assert!(ferrogym::batch::Batch::new(&ctx, "mjcf", &serde_json::json!({}), 1, Default::default())
        .unwrap()
        .set_states(None, &rows[..1])
        .is_ok());
}

#[test]
fn a_closed_stdout_ends_a_printing_command_quietly() {
    // `ferrogym envs | head -0`: the reader is gone before the command prints.
    for args in [vec!["envs"], vec!["envs", "--json"]] {
        let mut child = Command::new(env!("CARGO_BIN_EXE_ferrogym"))
            .args(&args)
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        drop(child.stdout.take());
        let out = child.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(0), "{args:?}: {stderr}");
        assert!(!stderr.contains("panicked") && !stderr.contains("Broken pipe"), "{args:?}: {stderr}");
    }
}

#[test]
fn a_busy_port_is_reported_once() {
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = taken.local_addr().unwrap().to_string();
    let out = ferrogym(&["serve", "--addr", &addr]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains(&format!("binding {addr}")), "{stderr}");
    assert_eq!(stderr.matches("os error").count(), 1, "the OS error once: {stderr}");
}

#[test]
fn track_runs_a_path_file_and_writes_the_desired_path_beside_the_achieved_one() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("path.txt");
    std::fs::write(&path, "# t x y heading\n0 -4 -2 0\n2 -2 -2 0\n4 -2 0 90\n").unwrap();
    let out_dir = dir.path().join("out");
    let (p, o) = (path.to_str().unwrap(), out_dir.to_str().unwrap());
    let args = ["track", "capsule-track", "--path", p, "--out", o, "--hold-s", "1", "--set", "stomach=train-3"];
    let out = ferrogym(&args);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let doc: serde_json::Value = serde_json::from_slice(&std::fs::read(out_dir.join("track.json")).unwrap()).unwrap();
    // 4 s of path and 1 s held at 5 Hz: 25 steps, the start row besides.
    assert_eq!(doc["steps"], 25, "{doc}");
    assert_eq!(doc["poses"], 3);
    let csv = std::fs::read_to_string(out_dir.join("track.csv")).unwrap();
    let rows: Vec<Vec<f64>> = csv.lines().skip(1).map(|l| l.split(',').map(|x| x.parse().unwrap()).collect()).collect();
    assert_eq!(rows.len(), 26);
    // The desired position passes through each pose at its time and holds the last.
    for (t, x, y) in [(0.0, -4.0, -2.0), (1.0, -3.0, -2.0), (2.0, -2.0, -2.0), (4.0, -2.0, 0.0), (5.0, -2.0, 0.0)] {
        let r = rows.iter().find(|r| (r[0] - t).abs() < 1e-6).unwrap();
        assert!((r[1] - x).abs() < 1e-3 && (r[2] - y).abs() < 1e-3, "t = {t}: {r:?}");
    }
    // With the coils off the capsule stays put while the desired pose moves away: the error
    // grows to about the 2.8 cm the path travelled.
    let last = rows.last().unwrap();
    assert!(last[5] > 20.0 && last[5] < 40.0, "final error {} mm", last[5]);
    for png in ["track_path.png", "track_errors.png"] {
        assert!(std::fs::metadata(out_dir.join(png)).unwrap().len() > 1000, "{png}");
    }
    // A bad pose is named, and nothing but capsule-track is accepted.
    std::fs::write(&path, "0 0 0 0\n2 0 30 0\n").unwrap();
    let out = ferrogym(&args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("path pose 2") && err.contains("outside"), "{err}");
    let out = ferrogym(&["track", "panda-reach", "--path", p, "--out", o]);
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("capsule-track"));
}

#[test]
fn a_path_that_is_no_run_folder_is_named_as_such_not_as_an_unknown_env() {
    let tmp = tempfile::tempdir().unwrap();
    for (arg, want) in
        [("models/policies/nope".to_string(), "no such folder"), (tmp.path().display().to_string(), "has no run.json")]
    {
        let out = ferrogym(&["eval", &arg, "--episodes", "1", "--out", tmp.path().join("e").to_str().unwrap()]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success());
        assert!(err.contains("is not a training run folder") && err.contains(want), "{arg}: {err}");
        assert!(!err.contains("unknown env"), "{err}");
    }
}
