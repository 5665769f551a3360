//! `ferrogym study`: a small grid trained by real `ferrogym train` processes on panda-reach, then
//! resumed, extended, refused and repaired.
#![cfg(feature = "torch")]

mod common;

use common::{ferrogym, ferrogym_ok as ok};

use std::path::Path;
use std::process::Command;

/// 2 × 2 cells, 2 sessions each, of 10 rollouts of 2 envs × 16 steps, episodes of 40 steps.
fn study_text(sessions: usize, lr_a: &str) -> String {
    format!(
        r#"
env = "panda-reach"
seed = 5
level = 500
[base]
sessions = {sessions}
algo = "ppo"
total_steps = 320
env = {{ max_episode_steps = 40, dynamics = "paper" }}
hp = {{ num_envs = 2, n_steps = 16, num_minibatches = 2, update_epochs = 1, checkpoint_every = 5 }}
[[axis]]
name = "lr"
values = [{{ label = "a", hp = {{ learning_rate = {lr_a} }} }}, {{ label = "b", hp = {{ learning_rate = 3e-4 }} }}]
[[axis]]
name = "gc"
values = [{{ label = "gc", env = {{ gravity_compensation = "zero-gravity" }} }},
          {{ label = "nogc", env = {{ gravity_compensation = "off" }} }}]
[[rule]]
when = {{ lr = "b", gc = "nogc" }}
env = {{ task = "task2" }}
[[figure]]
name = "curves"
rows = "lr"
series = "gc"
[[ranking]]
name = "rank"
series = "gc"
"#
    )
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn mtime(path: &Path) -> std::time::SystemTime {
    std::fs::metadata(path).unwrap().modified().unwrap()
}

#[test]
fn a_study_trains_its_grid_reports_it_and_resumes_without_retraining() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("s.toml");
    std::fs::write(&file, study_text(2, "1e-3")).unwrap();
    let out = tmp.path().join("out");
    let (f, o) = (file.to_str().unwrap(), out.to_str().unwrap());

    let plan = ok(&["study", f, "--out", o, "--dry-run"]);
    assert!(plan.contains("4 cells"), "{plan}");
    assert!(!out.join("a-gc").exists(), "a dry run trains nothing");

    ok(&["study", f, "--out", o, "--jobs", "2"]);
    let report = json(&out.join("study.json"));
    let cells = report["cells"].as_array().unwrap();
    let names: Vec<&str> = cells.iter().map(|c| c["name"].as_str().unwrap()).collect();
    assert_eq!(names, ["a-gc", "a-nogc", "b-gc", "b-nogc"]);
    for c in cells {
        assert_eq!(c["state"], "done", "{c}");
        assert_eq!(c["stats"]["sessions"], 2);
        assert_eq!(c["stats"]["first_step_reaching_level_per_session"].as_array().unwrap().len(), 2);
        assert!(c["stats"]["cumulative_regret_mean"].as_f64().unwrap() > 0.0, "{c}");
    }
    // Each cell's settings reached its trainer, and its sessions are seeded SEED + k.
    for (cell, gc, task, lr) in
        [("a-gc", "zero-gravity", None, 1e-3), ("b-nogc", "off", Some("task2"), 3e-4), ("a-nogc", "off", None, 1e-3)]
    {
        for k in 0..2 {
            let info = json(&out.join(cell).join(format!("session-{k}/run.json")));
            assert_eq!(info["seed"], 5 + k, "{cell}");
            assert_eq!(info["env_config"]["gravity_compensation"], gc, "{cell}");
            assert_eq!(info["env_config"].get("task").and_then(|t| t.as_str()), task, "{cell}: only the rule sets it");
            assert_eq!(info["env_config"]["dynamics"], "paper", "{cell}");
            assert_eq!(info["train"]["learning_rate"].as_f64().unwrap(), lr, "{cell}");
            assert_eq!(info["train"]["total_steps"], 320, "{cell}");
        }
    }
    // The ranking lists each series' cells in ascending mean regret.
    let md = std::fs::read_to_string(out.join("study.md")).unwrap();
    for line in md.lines().filter(|l| l.starts_with("gc:") || l.starts_with("nogc:")) {
        let regrets: Vec<f64> =
            line.split("; ").map(|item| item.split_whitespace().nth_back(2).unwrap().parse().unwrap()).collect();
        assert!(regrets.windows(2).all(|w| w[0] <= w[1]), "{line}");
    }
    assert!(md.contains("| a-gc | done |"), "{md}");
    // Statistics: each cell's intervals hold their estimate, which is the cell's mean; the pairs
    // compared are those that differ on one axis, earlier label first.
    for c in cells {
        let st = &c["statistics"];
        for outcome in ["cumulative_regret", "steps_to_level", "final_binned_return", "wall_s"] {
            let i = &st[outcome];
            let (lo, est, hi) =
                (i["low"].as_f64().unwrap(), i["estimate"].as_f64().unwrap(), i["high"].as_f64().unwrap());
            assert!(lo <= est && est <= hi, "{} {outcome}: {i}", c["name"]);
        }
        let regret_mean = c["stats"]["cumulative_regret_mean"].as_f64().unwrap();
        assert!((st["cumulative_regret"]["estimate"].as_f64().unwrap() - regret_mean).abs() <= 1e-9 * regret_mean);
    }
    let pairs: Vec<(String, String, String)> = report["comparisons"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| (c["axis"].as_str().unwrap().into(), c["a"].as_str().unwrap().into(), c["b"].as_str().unwrap().into()))
        .collect();
    let want = [("gc", "a-gc", "a-nogc"), ("lr", "a-gc", "b-gc"), ("lr", "a-nogc", "b-nogc"), ("gc", "b-gc", "b-nogc")];
    assert_eq!(pairs, want.map(|(x, a, b)| (x.to_string(), a.to_string(), b.to_string())));
    for c in report["comparisons"].as_array().unwrap() {
        for o in c["outcomes"].as_array().unwrap() {
            // Two sessions a cell: 6 relabellings, enumerated, so p is a multiple of 1/6.
            if let Some(p) = o["p_value"].as_f64() {
                assert!((p * 6.0 - (p * 6.0).round()).abs() < 1e-9 && p > 0.0 && p <= 1.0, "{o}");
            }
        }
    }
    assert!(md.contains("## Comparisons") && md.contains("| a-gc | a-nogc | cumulative regret"), "{md}");
    // The ranking's verdict: setting by setting (lr a, lr b), how often nogc's regret is lower.
    let regret = |name: &str| {
        cells.iter().find(|c| c["name"] == name).unwrap()["stats"]["cumulative_regret_mean"].as_f64().unwrap()
    };
    let lower = ["a", "b"].iter().filter(|lr| regret(&format!("{lr}-nogc")) < regret(&format!("{lr}-gc"))).count();
    assert!(md.contains(&format!("setting by setting, lower in {lower} of 2,")), "{md}");
    assert!(md.contains("nogc against gc: lower mean regret at "), "{md}");
    for png in ["curves.png", "rank.png"] {
        assert!(std::fs::metadata(out.join(png)).unwrap().len() > 10_000, "{png}");
    }

    // Again: nothing is retrained.
    let metrics = out.join("a-gc/session-0/metrics.csv");
    let before = mtime(&metrics);
    let again = ok(&["study", f, "--out", o]);
    assert!(again.contains("4 cell(s) already done"), "{again}");
    assert_eq!(mtime(&metrics), before);
    // A copy of the study folder continues where the original stood (the cells' remembered
    // commands name the old --out).
    let copy = tmp.path().join("copy");
    assert!(std::process::Command::new("cp").arg("-r").arg(&out).arg(&copy).status().unwrap().success());
    std::fs::remove_dir_all(copy.join("b-nogc/session-1")).unwrap();
    let moved = ok(&["study", f, "--out", copy.to_str().unwrap()]);
    assert!(moved.contains("3 cell(s) already done"), "{moved}");
    assert!(copy.join("b-nogc/session-1/policy.json").is_file(), "the unfinished cell trained on");

    // More sessions: only the new ones train.
    std::fs::write(&file, study_text(3, "1e-3")).unwrap();
    ok(&["study", f, "--out", o, "--only", "b-gc"]);
    assert!(out.join("b-gc/session-2/policy.json").is_file());
    assert!(!out.join("a-gc/session-2").exists(), "--only keeps the other cells as they are");
    assert_eq!(mtime(&metrics), before);
    assert_eq!(json(&out.join("b-gc/session-2/run.json"))["seed"], 7);

    // Other settings for a started cell are refused, naming the cell.
    std::fs::write(&file, study_text(3, "2e-3")).unwrap();
    let refused = ferrogym(&["study", f, "--out", o, "--only", "a-gc"]);
    assert!(!refused.status.success());
    let err = String::from_utf8_lossy(&refused.stderr).to_string() + &String::from_utf8_lossy(&refused.stdout);
    assert!(err.contains("a-gc was started with other settings"), "{err}");

    // A session stopped before its first checkpoint starts again.
    std::fs::write(&file, study_text(2, "1e-3")).unwrap();
    let s1 = out.join("b-nogc/session-1");
    for f in ["checkpoint.json", "policy.json", "summary.json"] {
        std::fs::remove_file(s1.join(f)).unwrap();
    }
    ok(&["study", f, "--out", o, "--only", "b-nogc"]);
    assert!(s1.join("policy.json").is_file());
    let rows = std::fs::read_to_string(s1.join("metrics.csv")).unwrap().lines().count() - 1;
    assert_eq!(rows, 10, "retrained from the start, not appended to");
}

/// results/paper002-panda keeps per finished session only what the report needs: redrawing it from
/// them gives the committed table, cell by cell.
#[test]
fn the_committed_002_study_is_redrawn_from_its_committed_sessions() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let kept = root.join("results/paper002-panda/fig4-paper");
    let tmp = tempfile::tempdir().unwrap();
    let copy = tmp.path().join("fig4-paper");
    let status = Command::new("cp").arg("-r").arg(&kept).arg(&copy).status().unwrap();
    assert!(status.success());
    ok(&["study", "studies/002-fig4-paper.toml", "--out", copy.to_str().unwrap(), "--report-only"]);
    let (was, now) = (json(&kept.join("study.json")), json(&copy.join("study.json")));
    // Written again from the same sessions, the report is the same file (fixed resampling seed).
    let first = std::fs::read(copy.join("study.json")).unwrap();
    ok(&["study", "studies/002-fig4-paper.toml", "--out", copy.to_str().unwrap(), "--report-only"]);
    assert_eq!(first, std::fs::read(copy.join("study.json")).unwrap());
    // 12 cells on 3 axes (3 tasks × 2 learners × 2 gc): 12 task pairs, 6 learner and 6 gc pairs.
    let axes: Vec<&str> = now["comparisons"].as_array().unwrap().iter().map(|c| c["axis"].as_str().unwrap()).collect();
    for (axis, n) in [("task", 12), ("learner", 6), ("gc", 6)] {
        assert_eq!(axes.iter().filter(|a| **a == axis).count(), n, "{axis}");
    }
    let (was, now) = (was["cells"].as_array().unwrap(), now["cells"].as_array().unwrap());
    assert_eq!(was.len(), 12);
    assert!(was.iter().any(|c| c["state"] == "done"), "at least one finished cell is kept");
    for (w, n) in was.iter().zip(now) {
        assert_eq!(w["name"], n["name"]);
        assert_eq!(w["state"], n["state"], "{}", w["name"]);
        for key in ["final_binned_return_mean", "cumulative_regret_mean", "first_step_mean_reaches_level"] {
            let (a, b) = (w["stats"][key].as_f64(), n["stats"][key].as_f64());
            assert!(
                a.zip(b).is_none_or(|(a, b)| (a - b).abs() <= 1e-6 * a.abs().max(1.0)) && a.is_some() == b.is_some(),
                "{} {key}: {a:?} vs {b:?}",
                w["name"]
            );
        }
    }
}
