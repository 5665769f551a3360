//! `ferrogym behaviour`, run as a real process on tiny panda-reach training runs.
#![cfg(feature = "torch")]

mod common;

use common::ferrogym_ok as ok;

use std::path::Path;

/// A tiny PPO training on panda-reach: 2 envs × 640 steps, so each env finishes one 500-step
/// episode and episodes.csv has returns to select on.
fn train(out: &Path, extra: &[&str]) {
    let mut args = vec!["train", "panda-reach", "--out", out.to_str().unwrap(), "--total-steps", "1280"];
    args.extend_from_slice(&["--num-envs", "2", "--hp", "n_steps=64", "--hp", "num_minibatches=2"]);
    args.extend_from_slice(&["--hp", "update_epochs=1", "--quiet"]);
    args.extend_from_slice(extra);
    ok(&args);
}

fn behaviour(run: &Path, out: &Path, threshold: &str) -> (String, serde_json::Value) {
    behaviour_by(run, out, threshold, "training")
}

fn behaviour_by(run: &Path, out: &Path, threshold: &str, select: &str) -> (String, serde_json::Value) {
    let (r, o) = (run.to_str().unwrap(), out.to_str().unwrap());
    let text = ok(&["behaviour", r, "--episodes", "2", "--threshold", threshold, "--select", select, "--out", o]);
    let json = serde_json::from_str(&std::fs::read_to_string(out.join("behaviour.json")).unwrap()).unwrap();
    (text, json)
}

/// The highest training episode return in a run's episodes.csv, read independently of the CLI.
fn max_training_return(run: &Path) -> f64 {
    let mut r = csv::Reader::from_path(run.join("episodes.csv")).unwrap();
    let col = r.headers().unwrap().iter().position(|h| h == "episode_return").unwrap();
    r.records().map(|row| row.unwrap()[col].parse::<f64>().unwrap()).fold(f64::NEG_INFINITY, f64::max)
}

fn f(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

/// The CSV of recorded steps: header and rows of numbers.
fn steps(out: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let mut r = csv::Reader::from_path(out.join("behaviour_steps.csv")).unwrap();
    let header = r.headers().unwrap().iter().map(str::to_string).collect();
    let rows = r.records().map(|row| row.unwrap().iter().map(|v| v.parse().unwrap()).collect()).collect();
    (header, rows)
}

#[test]
fn falls_back_to_the_best_session_below_the_threshold_and_takes_the_first_above_it() {
    let tmp = tempfile::tempdir().unwrap();
    let runs = tmp.path().join("runs");
    train(&runs, &["--sessions", "2"]);

    let out = tmp.path().join("none");
    let (text, b) = behaviour(&runs, &out, "1e9");
    assert!(text.contains("THRESHOLD NOT REACHED"), "{text}");
    assert_eq!(b["threshold_reached"], false);
    let best = (0..2).map(|k| max_training_return(&runs.join(format!("session-{k}")))).collect::<Vec<_>>();
    let expect = if best[1] > best[0] { "session-1" } else { "session-0" };
    assert!(b["selected"]["path"].as_str().unwrap().ends_with(expect), "{}: best returns {best:?}", b["selected"]);
    assert!((f(&b["selected"]["max_training_return"]) - best[0].max(best[1])).abs() < 1e-6);

    let joints = b["joints"].as_array().unwrap();
    assert_eq!(joints.len(), 7, "the Panda's seven torque motors drive its seven hinges");
    for j in joints {
        let (lo, hi) = (f(&j["range"][0]), f(&j["range"][1]));
        // MuJoCo's joint limits are soft constraints (solref/solimp): a joint pushed into its limit
        // by a saturated torque penetrates it a little, so allow 0.05 rad beyond the range.
        assert!(f(&j["angle"]["min"]) >= lo - 0.05 && f(&j["angle"]["max"]) <= hi + 0.05, "{j}");
        let at = f(&j["fraction_at_torque_limit"]);
        assert!((0.0..=1.0).contains(&at), "{j}");
        // MuJoCo clamps ctrl to the ctrlrange: the applied force never leaves it.
        let (fl, fh) = (f(&j["torque_limit"][0]), f(&j["torque_limit"][1]));
        assert!(f(&j["force"]["min"]) >= fl - 1e-9 && f(&j["force"]["max"]) <= fh + 1e-9, "{j}");
    }
    let n = b["joints_at_torque_limit"].as_u64().unwrap();
    assert!(n <= 7);
    // 2 episodes of 500 steps (never terminated early), each step recorded once: the reset rows
    // of next-step autoreset carry no action and are skipped.
    assert_eq!(b["episodes"]["count"], 2);
    assert_eq!(b["episodes"]["steps"], 1000);
    assert_eq!(steps(&out).1.len(), 1000);
    for png in ["behaviour_joint_angles.png", "behaviour_torques.png"] {
        assert!(std::fs::metadata(out.join(png)).unwrap().len() > 1000, "{png} is empty");
    }

    let out0 = tmp.path().join("zero");
    let (text, b) = behaviour(&runs, &out0, "0");
    assert_eq!(b["threshold_reached"], true, "{text}");
    assert!(b["selected"]["path"].as_str().unwrap().ends_with("session-0"), "{}", b["selected"]);

    // --select trained judges each session by its final policy: out of reach, every session is
    // run and the best trained mean is taken; within reach, the first is, and the next is not run.
    let (text, b) = behaviour_by(&runs, &tmp.path().join("trained-none"), "1e9", "trained");
    assert_eq!(b["threshold_reached"], false, "{text}");
    let means: Vec<f64> = b["sessions"].as_array().unwrap().iter().map(|s| f(&s["trained_return_mean"])).collect();
    let expect = if means[1] > means[0] { "session-1" } else { "session-0" };
    assert!(b["selected"]["path"].as_str().unwrap().ends_with(expect), "{}: trained means {means:?}", b["selected"]);
    assert!((f(&b["episodes"]["mean"]) - means[0].max(means[1])).abs() < 1e-9);
    let (text, b) = behaviour_by(&runs, &tmp.path().join("trained-zero"), "0", "trained");
    assert_eq!(b["threshold_reached"], true, "{text}");
    assert!(b["selected"]["path"].as_str().unwrap().ends_with("session-0"));
    assert!(b["sessions"][1]["trained_return_mean"].is_null(), "the search stops at the first that qualifies");
}

/// The authors' dynamics scale joints 5–7's actions by 12 N·m (1–4 by 87 N·m) and MuJoCo then
/// clamps to robot.xml's ctrlranges (±80 N·m for joints 1–5, ±12 N·m for 6–7): joint 5 reports a
/// limit of 80 N·m but its force never exceeds 12 N·m, and with zero-gravity (no Ĝ(q) added)
/// every recorded force is exactly clamp(a·scale, ctrlrange).
#[test]
fn paper_dynamics_forces_are_the_scaled_actions_clamped_to_the_ctrlrange() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    train(&run, &["--set", "dynamics=paper", "--set", "gravity_compensation=zero-gravity"]);
    let out = tmp.path().join("behaviour");
    let (_, b) = behaviour(&run, &out, "0");
    assert_eq!(b["threshold_reached"], true);
    let j5 = &b["joints"][4];
    assert_eq!(j5["name"], "joint5");
    assert_eq!((f(&j5["torque_limit"][0]), f(&j5["torque_limit"][1])), (-80.0, 80.0));
    assert!(f(&j5["force"]["min"]) >= -12.0 - 1e-9 && f(&j5["force"]["max"]) <= 12.0 + 1e-9, "{j5}");

    let scale = [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0];
    let limit = [80.0, 80.0, 80.0, 80.0, 80.0, 12.0, 12.0];
    let (header, rows) = steps(&out);
    let col = |name: &str| header.iter().position(|h| h == name).unwrap_or_else(|| panic!("no column {name}"));
    for i in 0..7 {
        let (fc, ac) = (col(&format!("force:joint{}", i + 1)), col(&format!("action:{i}")));
        for row in &rows {
            let expect = (row[ac].clamp(-1.0, 1.0) * scale[i]).clamp(-limit[i], limit[i]);
            assert!((row[fc] - expect).abs() < 1e-9, "joint {}: force {} for action {}", i + 1, row[fc], row[ac]);
        }
    }
}

/// The Task 1 PPO2 policy results/paper002-panda analysed (paper dynamics, no gravity
/// compensation) still behaves as reported: its first two episodes return what behaviour.json
/// says (to 0.5 %), and it holds at least five of the seven torques at their limits (paper 002 §5.3).
#[test]
fn the_shipped_002_task1_policy_holds_five_torques_at_their_limits() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let kept = root.join("results/paper002-panda/behaviour/fig4-paper-task1-ppo2-nogc/behaviour.json");
    let was: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(kept).unwrap()).unwrap();
    let session = root.join("results/paper002-panda/fig4-paper/task1-ppo2-nogc/session-1");
    assert!(was["selected"]["path"].as_str().unwrap().ends_with("task1-ppo2-nogc/session-1"));
    let tmp = tempfile::tempdir().unwrap();
    let (_, now) = behaviour_by(&session, &tmp.path().join("b"), "55000", "trained");
    assert_eq!(now["threshold_reached"], true);
    // behaviour.json was written before evaluation pinned MKL's code path (see main.rs's
    // pin_cpu_numerics), on a machine whose kernels rounded differently: on an AMD EPYC the
    // pinned run returns 60382 and 59386 against the 60378 and 59492 reported, so the file is
    // matched to 0.5 %, not to the last digit. A broken loader, model or env misses by far more.
    for k in 0..2 {
        let (a, b) = (f(&was["episodes"]["returns"][k]), f(&now["episodes"]["returns"][k]));
        assert!((a - b).abs() < 5e-3 * a.abs(), "episode {k}: {a} reported, {b} now");
    }
    assert!(now["joints_at_torque_limit"].as_u64().unwrap() >= 5, "{}", now["joints"]);
}
