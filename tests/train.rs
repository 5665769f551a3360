//! `ferrogym train`, `curves`, `eval RUN` and `rollout --policy RUN`, run as real processes on
//! panda-reach (the in-process batch engine, libtorch on the CPU).
#![cfg(feature = "torch")]

mod common;

use common::{ferrogym, ferrogym_ok as ok};

use std::path::Path;

fn rows(path: &Path) -> Vec<Vec<String>> {
    std::fs::read_to_string(path).unwrap().lines().skip(1).map(|l| l.split(',').map(str::to_string).collect()).collect()
}

const SMALL: &[&str] = &[
    "--num-envs",
    "4",
    "--hp",
    "n_steps=32",
    "--hp",
    "num_minibatches=4",
    "--hp",
    "update_epochs=2",
    "--hp",
    "checkpoint_every=2",
    "--quiet",
];

#[test]
fn a_run_writes_metrics_checkpoints_and_a_policy_and_resumes_where_it_stopped() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    let r = run.to_str().unwrap();
    let mut args = vec!["train", "panda-reach", "--out", r, "--total-steps", "384", "--seed", "3"];
    args.extend_from_slice(SMALL);
    ok(&args);
    for f in [
        "run.json",
        "metrics.csv",
        "episodes.csv",
        "checkpoint.json",
        "policy.json",
        "policy.safetensors",
        "learning_curve.png",
        "summary.json",
    ] {
        assert!(run.join(f).is_file(), "{f} missing");
    }
    let m = rows(&run.join("metrics.csv"));
    assert_eq!(m.len(), 3, "384 steps / (4 envs × 32) = 3 rollouts");
    assert_eq!(m.last().unwrap()[1], "384");
    let ckpt: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("checkpoint.json")).unwrap()).unwrap();
    assert_eq!(ckpt["iteration"], 3);
    assert!(run.join(ckpt["weights"].as_str().unwrap()).is_file());
    let leftovers: Vec<_> = std::fs::read_dir(&run)
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().to_string())
        .filter(|n| n.contains("tmp") || (n.starts_with("weights-") && n != ckpt["weights"].as_str().unwrap()))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("summary.json")).unwrap()).unwrap();
    let split = &summary["time_split_s"];
    assert!(split["simulation"].as_f64().unwrap() > 0.0 && split["learning"].as_f64().unwrap() > 0.0);

    // Training into a run folder again needs --resume.
    let again = ferrogym(&args);
    assert!(!again.status.success() && String::from_utf8_lossy(&again.stderr).contains("--resume"));

    // Resume and extend: iterations continue, nothing is repeated.
    let mut resume = vec!["train", "panda-reach", "--out", r, "--total-steps", "640", "--resume"];
    resume.extend_from_slice(SMALL);
    ok(&resume);
    let m = rows(&run.join("metrics.csv"));
    let its: Vec<u64> = m.iter().map(|row| row[0].parse().unwrap()).collect();
    assert_eq!(its, vec![1, 2, 3, 4, 5]);
    let event_files: Vec<_> = std::fs::read_dir(&run)
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().to_string())
        .filter(|n| n.starts_with("events.out.tfevents.") && n.ends_with(".ferrogym"))
        .collect();
    assert_eq!(event_files.len(), 1, "one TensorBoard event file, continued by the resume: {event_files:?}");
    let steps: Vec<u64> = rows(&run.join("episodes.csv")).iter().map(|row| row[0].parse().unwrap()).collect();
    assert!(steps.windows(2).all(|w| w[0] <= w[1]), "episodes.csv is in step order");

    // The trained policy evaluates (deterministically) and replays.
    let eval_dir = tmp.path().join("eval");
    let e = eval_dir.to_str().unwrap();
    let a = ok(&["eval", r, "--episodes", "2", "--num-envs", "2", "--threads", "1", "--out", e]);
    assert!(a.contains("return") && a.contains("distance_m"), "{a}");
    let first: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(eval_dir.join("eval.json")).unwrap()).unwrap();
    ok(&["eval", r, "--episodes", "2", "--num-envs", "2", "--threads", "1", "--out", e]);
    let second: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(eval_dir.join("eval.json")).unwrap()).unwrap();
    assert_eq!(first["scenarios"][0]["summary"]["mean_return"], second["scenarios"][0]["summary"]["mean_return"]);
    assert_eq!(first["policy"], r);
    let npz = tmp.path().join("r.npz");
    ok(&["rollout", "panda-reach", "--policy", r, "--num-envs", "2", "--steps", "5", "--out", npz.to_str().unwrap()]);
    assert!(npz.is_file());
    // A policy cannot be replayed on another env.
    let wrong = ferrogym(&[
        "rollout",
        "capsule-track",
        "--policy",
        r,
        "--num-envs",
        "1",
        "--steps",
        "1",
        "--out",
        npz.to_str().unwrap(),
    ]);
    assert!(!wrong.status.success());
}

#[test]
fn sessions_and_curves_plot_mean_std_and_regret() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("s");
    let o = out.to_str().unwrap();
    let mut args = vec!["train", "panda-reach", "--out", o, "--total-steps", "256", "--sessions", "2", "--algo", "a2c"];
    args.extend_from_slice(&["--num-envs", "4", "--hp", "n_steps=8", "--quiet", "--set", "max_episode_steps=20"]);
    let text = ok(&args);
    assert!(out.join("session-0/policy.json").is_file() && out.join("session-1/policy.json").is_file());
    assert!(out.join("sessions_reward.png").is_file() && out.join("sessions_regret.png").is_file());
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("sessions.json")).unwrap()).unwrap();
    // Regret: 130 · 20 − return per episode, summed; every return is below the maximum.
    assert!(report[0]["cumulative_regret_mean"].as_f64().unwrap() > 0.0, "{text}");
    let run: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("session-1/run.json")).unwrap()).unwrap();
    assert_eq!(run["seed"], 1);
    assert_eq!(run["train"]["algo"], "a2c");
    assert_eq!(run["optimal_episode_return"], 2600.0);
    assert!(report[0]["final_binned_return_mean"].as_f64().unwrap() < 2600.0);
    let fig = tmp.path().join("fig");
    ok(&[
        "curves",
        &format!("a={o}"),
        &format!("b={}", out.join("session-0").display()),
        &format!("b={}", out.join("session-1").display()),
        "--out",
        fig.to_str().unwrap(),
        "--steps",
        "128",
        "--level=-1e9",
    ]);
    assert!(fig.join("sessions_reward.png").is_file());
    let curves: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(fig.join("curves.json")).unwrap()).unwrap();
    // Cut at 128 of the 256 steps: the bins end at 128, and any mean crosses a level of −1e9 in
    // the first bin that has an episode (episodes last 20 steps, 4 envs: by step 128).
    let reached = curves[1]["first_step_mean_reaches_level"].as_f64().unwrap();
    assert!(reached <= 128.0, "{curves}");
    assert!(curves[1]["steps_per_s_mean"].as_f64().unwrap() > 0.0);
    assert_eq!(curves[0]["sessions"], 2);
    assert_eq!(curves[1]["sessions"], 2, "a label given twice gathers both runs");
    // Against episodes: each session finished about 12 episodes of 20 steps (256 steps over 4
    // envs); the first 5 are compared, so the crossing is an episode number ≤ 5, not a step.
    ok(&[
        "curves",
        &format!("a={o}"),
        "--out",
        fig.to_str().unwrap(),
        "--x",
        "episodes",
        "--steps",
        "5",
        "--level=-1e9",
    ]);
    let curves: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(fig.join("curves.json")).unwrap()).unwrap();
    let reached = curves[0]["first_step_mean_reaches_level"].as_f64().unwrap();
    assert!(reached > 0.0 && reached <= 5.0, "{curves}");
}

#[test]
fn bad_trainer_configs_are_rejected_with_the_field_named() {
    let tmp = tempfile::tempdir().unwrap();
    let r = tmp.path().join("x");
    for (algo, hp, needle) in [
        ("ppo", "learning_rate=-1", "learning_rate"),
        ("ppo", "no_such_field=1", "no_such_field"),
        ("ppo", "num_minibatches=0", "num_minibatches"),
        ("sac", "clip_coef=0.1", "`clip_coef` is not a field of sac: it belongs to ppo"),
        ("trpo", "shared_trunk=true", "`shared_trunk` is not a field of trpo: it belongs to ppo, a2c, acktr"),
    ] {
        let out = ferrogym(&["train", "panda-reach", "--algo", algo, "--out", r.to_str().unwrap(), "--hp", hp]);
        assert!(!out.status.success());
        assert!(
            String::from_utf8_lossy(&out.stderr).contains(needle),
            "{hp}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(!r.join("run.json").exists(), "nothing written for a bad config");
    }
}

#[test]
fn trainer_and_env_configs_come_from_files_with_hp_and_set_on_top() {
    let tmp = tempfile::tempdir().unwrap();
    // A multi-line array in the file, replaced as a whole by --hp.
    let train_cfg = tmp.path().join("ppo.toml");
    std::fs::write(
        &train_cfg,
        "learning_rate = 1e-3\nactor_hidden = [\n    32,\n    32,\n]\nn_steps = 8\n[unused_table_would_fail]\n",
    )
    .unwrap();
    let env_cfg = tmp.path().join("env.json");
    std::fs::write(&env_cfg, r#"{"max_episode_steps": 20, "gravity_compensation": false}"#).unwrap();
    let run = tmp.path().join("run");
    let r = run.to_str().unwrap();
    let (t, e) = (train_cfg.to_str().unwrap(), env_cfg.to_str().unwrap());
    let base =
        ["train", "panda-reach", "--out", r, "--total-steps", "32", "--num-envs", "2", "--quiet", "--train-config", t];
    // The file's table is a field the trainer does not know: named in the error.
    let bad = ferrogym(&base);
    assert!(!bad.status.success() && String::from_utf8_lossy(&bad.stderr).contains("unused_table_would_fail"));
    std::fs::write(&train_cfg, "learning_rate = 1e-3\nactor_hidden = [\n    32,\n    32,\n]\nn_steps = 8\n").unwrap();
    let mut args = base.to_vec();
    args.extend_from_slice(&["--hp", "actor_hidden=[16]", "--hp", "num_minibatches=2", "--hp", "update_epochs=1"]);
    args.extend_from_slice(&["--env-config", e, "--set", "max_episode_steps=10"]);
    ok(&args);
    let info: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("run.json")).unwrap()).unwrap();
    assert_eq!(info["train"]["actor_hidden"], serde_json::json!([16]));
    assert_eq!(info["net"]["actor_hidden"], serde_json::json!([16]));
    assert_eq!(info["train"]["learning_rate"], 1e-3);
    assert_eq!(info["train"]["n_steps"], 8);
    assert_eq!(info["env_config"], serde_json::json!({"max_episode_steps": 10, "gravity_compensation": false}));
    // Episodes of 10 steps: 2 envs × 16 steps end 2 × 1 episodes.
    let eps = rows(&run.join("episodes.csv"));
    assert_eq!(eps.len(), 2, "{eps:?}");
    assert!(eps.iter().all(|row| row[3] == "10"));
    // `--config` meant different things in different commands; it is gone.
    let old = ferrogym(&["train", "panda-reach", "--config", t, "--out", tmp.path().join("old").to_str().unwrap()]);
    assert!(!old.status.success() && String::from_utf8_lossy(&old.stderr).contains("--config"));
}

#[test]
fn a_preset_is_the_first_layer_under_train_config_hp_and_the_shortcuts() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    let r = run.to_str().unwrap();
    let unknown = ferrogym(&["train", "panda-reach", "--preset", "nope", "--out", r]);
    let err = String::from_utf8_lossy(&unknown.stderr);
    assert!(!unknown.status.success(), "{err}");
    for name in ["nope", "001-thesis", "002-ppo2-gc", "002-ppo2-nogc"] {
        assert!(err.contains(name), "{err}");
    }
    let file = tmp.path().join("over.toml");
    std::fs::write(&file, "ent_coef = 0.5\nvf_coef = 2.0\n").unwrap();
    ok(&[
        "train",
        "panda-reach",
        "--preset",
        "002-ppo2-nogc",
        "--train-config",
        file.to_str().unwrap(),
        "--hp",
        "vf_coef=3.0",
        "--hp",
        "n_steps=8",
        "--num-envs",
        "2",
        "--total-steps",
        "16",
        "--set",
        "max_episode_steps=20",
        "--quiet",
        "--out",
        r,
    ]);
    let info: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("run.json")).unwrap()).unwrap();
    let t = &info["train"];
    assert_eq!((t["learning_rate"].as_f64(), t["norm_obs"].as_bool()), (Some(7.2e-4), Some(false)), "the preset");
    assert_eq!((t["update_epochs"].as_u64(), t["num_minibatches"].as_u64()), (Some(4), Some(4)), "the preset");
    assert_eq!(t["ent_coef"], 0.5, "the file over the preset");
    assert_eq!(t["vf_coef"], 3.0, "--hp over the file");
    assert_eq!((t["n_steps"].as_u64(), t["num_envs"].as_u64()), (Some(8), Some(2)), "--hp and --num-envs");
    assert_eq!(rows(&run.join("metrics.csv")).len(), 1);
}

/// A tiny SAC run: 4 envs × 16 batch steps per iteration, warm-up of 64 random steps.
const SAC: &[&str] = &[
    "--algo",
    "sac",
    "--num-envs",
    "4",
    "--hp",
    "learning_starts=64",
    "--hp",
    "batch_size=32",
    "--hp",
    "checkpoint_every=2",
    "--set",
    "max_episode_steps=20",
    "--quiet",
];

#[test]
fn a_sac_run_learns_off_policy_evaluates_its_mean_action_and_resumes() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("sac");
    let r = run.to_str().unwrap();
    let mut args = vec!["train", "panda-reach", "--out", r, "--total-steps", "256", "--seed", "1"];
    args.extend_from_slice(SAC);
    ok(&args);
    for f in ["metrics.csv", "episodes.csv", "checkpoint.json", "policy.json", "policy.safetensors", "summary.json"] {
        assert!(run.join(f).is_file(), "{f} missing");
    }
    let header: Vec<String> = std::fs::read_to_string(run.join("metrics.csv"))
        .unwrap()
        .lines()
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let m = rows(&run.join("metrics.csv"));
    assert_eq!(m.len(), 4, "256 steps / (4 envs × 16 steps) = 4 iterations");
    assert_eq!(m[3][1], "256");
    let (q_loss, alpha): (f64, f64) =
        (m[3][col("losses/qf_loss")].parse().unwrap(), m[3][col("losses/alpha")].parse().unwrap());
    assert!(q_loss.is_finite() && q_loss >= 0.0, "critic loss {q_loss}");
    assert!(alpha > 0.0 && alpha < 1.0, "α tuned down from 1 by the temperature loss: {alpha}");
    let episodes = rows(&run.join("episodes.csv"));
    assert!(episodes.len() >= 12, "64 steps per env, episodes of at most 20: {} rows", episodes.len());
    assert!(episodes.iter().all(|e| e[3].parse::<u32>().unwrap() <= 20));
    let policy: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("policy.json")).unwrap()).unwrap();
    assert_eq!(policy["kind"], "squashed_gaussian");

    // The squashed mean action evaluates deterministically and replays.
    let eval_dir = tmp.path().join("eval");
    let e = eval_dir.to_str().unwrap();
    let eval = ["eval", r, "--episodes", "2", "--num-envs", "2", "--threads", "1", "--out", e];
    ok(&eval);
    let first: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(eval_dir.join("eval.json")).unwrap()).unwrap();
    ok(&eval);
    let second: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(eval_dir.join("eval.json")).unwrap()).unwrap();
    let mean = &first["scenarios"][0]["summary"]["mean_return"];
    assert!(mean.is_number());
    assert_eq!(mean, &second["scenarios"][0]["summary"]["mean_return"]);
    let npz = tmp.path().join("sac.npz");
    ok(&["rollout", "panda-reach", "--policy", r, "--num-envs", "2", "--steps", "5", "--out", npz.to_str().unwrap()]);
    assert!(npz.is_file());

    // A resume continues from the checkpoint with all four networks.
    let mut resume = vec!["train", "panda-reach", "--out", r, "--total-steps", "384", "--resume"];
    resume.extend_from_slice(SAC);
    ok(&resume);
    let m = rows(&run.join("metrics.csv"));
    assert_eq!(m.len(), 6);
    assert_eq!(m[5][1], "384");
    assert!(m[5][col("losses/qf_loss")].parse::<f64>().unwrap().is_finite(), "the refilled buffer trains again");
    for part in ["critic", "target", "alpha"] {
        assert!(run.join(format!("sac-6-{part}.safetensors")).is_file(), "{part}");
        assert!(!run.join(format!("sac-4-{part}.safetensors")).exists(), "older {part} removed");
    }
}

/// Tiny DDPG/TD3 runs: 4 envs × 16 batch steps per iteration, warm-up of 64 random steps.
fn deterministic_args(algo: &'static str) -> Vec<&'static str> {
    vec![
        "--algo",
        algo,
        "--num-envs",
        "4",
        "--hp",
        "learning_starts=64",
        "--hp",
        "batch_size=32",
        "--hp",
        "checkpoint_every=2",
        "--set",
        "max_episode_steps=20",
        "--quiet",
    ]
}

#[test]
fn td3_and_ddpg_runs_learn_off_policy_evaluate_their_deterministic_actor_and_resume() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("td3");
    let r = run.to_str().unwrap();
    let mut args = vec!["train", "panda-reach", "--out", r, "--total-steps", "256", "--seed", "1"];
    args.extend(deterministic_args("td3"));
    ok(&args);
    let policy: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("policy.json")).unwrap()).unwrap();
    assert_eq!(policy["kind"], "deterministic");
    let m = ferrogym::agent::RunDir::new(&run).read_metrics().unwrap();
    assert_eq!(m.len(), 4, "256 steps / (4 envs × 16 steps) = 4 iterations");
    // The delayed actor steps' loss and the critics'; DDPG and TD3 have no entropy or α.
    let (actor_loss, q_loss) = (m[3].scalar("losses/actor_loss").unwrap(), m[3].scalar("losses/qf_loss").unwrap());
    assert!(actor_loss.is_finite() && q_loss.is_finite() && q_loss >= 0.0, "{:?}", m[3]);
    assert!(m[3].scalar("losses/qf1_values").is_some_and(f64::is_finite));
    assert!(m[3].scalar("losses/entropy").is_none() && m[3].scalar("losses/alpha").is_none());

    // The deterministic actor evaluates reproducibly and replays.
    let eval_dir = tmp.path().join("eval");
    let e = eval_dir.to_str().unwrap();
    let eval = ["eval", r, "--episodes", "2", "--num-envs", "2", "--threads", "1", "--out", e];
    let returns: Vec<serde_json::Value> = (0..2)
        .map(|_| {
            ok(&eval);
            let v: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(eval_dir.join("eval.json")).unwrap()).unwrap();
            v["scenarios"][0]["summary"]["mean_return"].clone()
        })
        .collect();
    assert!(returns[0].is_number() && returns[0] == returns[1]);
    let npz = tmp.path().join("td3.npz");
    ok(&["rollout", "panda-reach", "--policy", r, "--num-envs", "2", "--steps", "5", "--out", npz.to_str().unwrap()]);
    assert!(npz.is_file());

    // A resume loads the critics and both targets and trains on.
    let mut resume = vec!["train", "panda-reach", "--out", r, "--total-steps", "384", "--resume"];
    resume.extend(deterministic_args("td3"));
    ok(&resume);
    let m = rows(&run.join("metrics.csv"));
    assert_eq!((m.len(), m[5][1].as_str()), (6, "384"));
    assert!(m[5][9].parse::<f64>().unwrap().is_finite(), "the refilled buffer trains again");
    for part in ["critic", "target_actor", "target_critic"] {
        assert!(run.join(format!("td3-6-{part}.safetensors")).is_file(), "{part}");
        assert!(!run.join(format!("td3-4-{part}.safetensors")).exists(), "older {part} removed");
    }

    // DDPG: two sessions, one critic (TD3's q2 absent from the checkpoint's critic file).
    let out = tmp.path().join("ddpg");
    let mut args =
        vec!["train", "panda-reach", "--out", out.to_str().unwrap(), "--total-steps", "128", "--sessions", "2"];
    args.extend(deterministic_args("ddpg"));
    ok(&args);
    for session in ["session-0", "session-1"] {
        let dir = out.join(session);
        let policy: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("policy.json")).unwrap()).unwrap();
        assert_eq!(policy["kind"], "deterministic");
        let critic = std::fs::read(dir.join("ddpg-2-critic.safetensors")).unwrap();
        let (ddpg, td3) =
            (String::from_utf8_lossy(&critic), std::fs::read(run.join("td3-6-critic.safetensors")).unwrap());
        assert!(ddpg.contains("q1.out.weight") && !ddpg.contains("q2."), "one critic");
        assert!(String::from_utf8_lossy(&td3).contains("q2.out.weight"), "twin critics");
    }
    assert!(out.join("sessions_reward.png").is_file());
}

#[test]
fn bad_sac_fields_are_rejected_with_the_field_named() {
    let tmp = tempfile::tempdir().unwrap();
    let r = tmp.path().join("x");
    for (hp, needle) in [
        ("tau=2", "tau"),
        ("updates_per_step=0", "updates_per_step"),
        ("q_lr=0", "q_lr"),
        ("norm_obs=true", "norm_obs"),
    ] {
        let out = ferrogym(&["train", "panda-reach", "--algo", "sac", "--out", r.to_str().unwrap(), "--hp", hp]);
        assert!(!out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{hp}: {err}");
        assert!(!r.join("run.json").exists(), "nothing written for a bad config");
    }
}

#[test]
fn acktr_with_the_002_preset_takes_cold_then_trust_region_steps_over_sessions_and_evaluates() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("acktr");
    let o = out.to_str().unwrap();
    // 4 envs × 8 steps = 32 samples per update; 14 updates: 10 cold, 4 natural-gradient steps.
    let args = [
        "train",
        "panda-reach",
        "--preset",
        "002-acktr-gc",
        "--out",
        o,
        "--total-steps",
        "448",
        "--sessions",
        "2",
        "--hp",
        "n_steps=8",
        "--set",
        "max_episode_steps=20",
        "--quiet",
    ];
    ok(&args);
    let run = out.join("session-1");
    let info: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("run.json")).unwrap()).unwrap();
    assert_eq!((info["train"]["algo"].as_str(), info["train"]["learning_rate"].as_f64()), (Some("acktr"), Some(0.05)));
    let header: Vec<String> = std::fs::read_to_string(run.join("metrics.csv"))
        .unwrap()
        .lines()
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    let col = header.iter().position(|h| h == "losses/trust_region_scale").unwrap();
    let m = rows(&run.join("metrics.csv"));
    assert_eq!(m.len(), 14);
    for (i, row) in m.iter().enumerate() {
        let scale: f64 = row[col].parse().unwrap();
        if i < 10 {
            assert!(scale.is_nan(), "update {i} is a cold step: {scale}");
        } else {
            assert!(scale > 0.0 && scale <= 1.0, "update {i}: trust-region scale {scale}");
        }
    }
    let policy: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("policy.json")).unwrap()).unwrap();
    assert_eq!(policy["kind"], "gaussian");
    let e = tmp.path().join("eval");
    ok(&["eval", run.to_str().unwrap(), "--episodes", "2", "--num-envs", "2", "--out", e.to_str().unwrap()]);
    assert!(e.join("eval.json").is_file());
    assert!(out.join("sessions_reward.png").is_file());
}

#[test]
fn sac_trains_over_sessions_with_one_summary() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("sac");
    let mut args =
        vec!["train", "panda-reach", "--out", out.to_str().unwrap(), "--total-steps", "128", "--sessions", "2"];
    args.extend_from_slice(SAC);
    ok(&args);
    for k in 0..2 {
        let policy: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join(format!("session-{k}/policy.json"))).unwrap())
                .unwrap();
        assert_eq!(policy["kind"], "squashed_gaussian");
    }
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("sessions.json")).unwrap()).unwrap();
    assert_eq!(report[0]["sessions"], 2);
    // Different seeds, different episodes.
    let a = std::fs::read_to_string(out.join("session-0/episodes.csv")).unwrap();
    let b = std::fs::read_to_string(out.join("session-1/episodes.csv")).unwrap();
    assert_ne!(a, b);
}

/// A tiny TRPO run: 4 envs × 32 steps per rollout, the critic's 2 epochs of 4 minibatches.
const TRPO: &[&str] = &[
    "--algo",
    "trpo",
    "--num-envs",
    "4",
    "--hp",
    "n_steps=32",
    "--hp",
    "num_minibatches=4",
    "--hp",
    "update_epochs=2",
    "--hp",
    "checkpoint_every=2",
    "--set",
    "max_episode_steps=20",
    "--quiet",
];

#[test]
fn a_trpo_run_keeps_its_kl_bound_checkpoints_resumes_and_evaluates() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("trpo");
    let r = run.to_str().unwrap();
    let mut args = vec!["train", "panda-reach", "--out", r, "--total-steps", "384", "--seed", "2"];
    args.extend_from_slice(TRPO);
    ok(&args);
    let info: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("run.json")).unwrap()).unwrap();
    assert_eq!((info["train"]["algo"].as_str(), info["train"]["target_kl"].as_f64()), (Some("trpo"), Some(0.01)));
    let header: Vec<String> = std::fs::read_to_string(run.join("metrics.csv"))
        .unwrap()
        .lines()
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let check = |m: &[Vec<String>]| {
        for row in m {
            let value = |name: &str| row[col(name)].parse::<f64>().unwrap();
            let (kl, trials) = (value("losses/kl"), value("losses/line_search_failed_fraction"));
            assert!((0.0..=0.01).contains(&kl), "the accepted step's KL within target_kl: {row:?}");
            assert!((0.0..=1.0).contains(&trials) && (kl > 0.0 || trials == 1.0), "{row:?}");
            let (v, p) = (value("losses/value_loss"), value("losses/policy_loss"));
            assert!(v.is_finite() && v >= 0.0 && p.is_finite());
        }
    };
    let m = rows(&run.join("metrics.csv"));
    assert_eq!(m.len(), 3, "384 steps / (4 envs × 32) = 3 rollouts");
    check(&m);
    assert!(m.iter().any(|row| row[col("losses/kl")].parse::<f64>().unwrap() > 0.0), "some step was accepted");

    let mut resume = vec!["train", "panda-reach", "--out", r, "--total-steps", "640", "--resume"];
    resume.extend_from_slice(TRPO);
    ok(&resume);
    let m = rows(&run.join("metrics.csv"));
    assert_eq!(m.iter().map(|row| row[0].parse::<u64>().unwrap()).collect::<Vec<_>>(), vec![1, 2, 3, 4, 5]);
    check(&m);

    let eval_dir = tmp.path().join("eval");
    let a =
        ok(&["eval", r, "--episodes", "2", "--num-envs", "2", "--threads", "1", "--out", eval_dir.to_str().unwrap()]);
    assert!(a.contains("return"), "{a}");
    let npz = tmp.path().join("trpo.npz");
    ok(&["rollout", "panda-reach", "--policy", r, "--num-envs", "2", "--steps", "5", "--out", npz.to_str().unwrap()]);
    assert!(npz.is_file());

    let bad = tmp.path().join("bad");
    for (hp, needle) in [("shared_trunk=true", "shared_trunk"), ("target_kl=0", "target_kl")] {
        let out = ferrogym(&["train", "panda-reach", "--algo", "trpo", "--out", bad.to_str().unwrap(), "--hp", hp]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success() && err.contains(needle), "{hp}: {err}");
        assert!(!bad.join("run.json").exists(), "nothing written for a bad config");
    }
}

/// The ACKTR policy of results/learners (preset 002-acktr-gc, seed 0, 5×10⁵ steps) still
/// reaches paper 002's level on panda-reach Task 1 with gravity compensation: a mean episodic
/// reward of at least 3×10⁴ (the model, the env and the policy loader all take part).
#[test]
fn the_shipped_acktr_002_policy_reaches_the_papers_level() {
    let tmp = tempfile::tempdir().unwrap();
    let run = Path::new(env!("CARGO_MANIFEST_DIR")).join("results/learners/acktr-002-gc-seed0");
    let e = tmp.path().join("eval");
    ok(&["eval", run.to_str().unwrap(), "--episodes", "4", "--num-envs", "4", "--out", e.to_str().unwrap()]);
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(e.join("eval.json")).unwrap()).unwrap();
    let mean = report["scenarios"][0]["summary"]["mean_return"].as_f64().unwrap();
    assert!(mean >= 3e4, "mean episodic reward {mean}");
}

#[test]
fn a_schedule_trains_its_stages_in_turn_each_from_the_last_and_evaluates_the_milestones() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("schedule.toml");
    // 0.01 simulated h at 5 Hz = 180 steps, in rollouts of 4 envs × 32: 2 rollouts (256 steps).
    std::fs::write(
        &file,
        r#"
description = "test"
set = { episode_s = 1.0, motion = "rotation" }
level = -1e9
[[stage]]
name = "box-0"
hours = 0.01
set = { stomach = "glass-box", box_position = 0 }
[[stage]]
name = "box-3"
hours = 0.01
set = { stomach = "glass-box", box_position = 3 }
milestone = true
phase = "box-0"
[[stage]]
name = "stomach"
hours = 0.01
set = { stomach = "train-1", motion = "combined" }
"#,
    )
    .unwrap();
    let out = tmp.path().join("out");
    let (f, o) = (file.to_str().unwrap(), out.to_str().unwrap());
    let mut args = vec!["train", "capsule-track", "--schedule", f, "--out", o, "--milestone-episodes", "4"];
    args.extend_from_slice(SMALL);
    ok(&args);
    let stages = ["00-box-0", "01-box-3", "02-stomach"];
    let info = |s: &str| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(out.join(s).join("run.json")).unwrap()).unwrap()
    };
    let (a, c) = (info(stages[0]), info(stages[2]));
    assert_eq!(a["env_config"]["box_position"], 0);
    assert_eq!(a["env_config"]["motion"], "rotation", "the schedule's fields reach every stage");
    assert_eq!(c["env_config"]["stomach"], "train-1");
    assert_eq!(c["env_config"]["motion"], "combined", "a stage's own field wins");
    assert_eq!(c["train"]["total_steps"], 180);
    // Each stage starts from the one before: its observation statistics carry on counting.
    let count = |s: &str| -> f64 {
        let p: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join(s).join("policy.json")).unwrap()).unwrap();
        p["obs_rms"]["count"].as_f64().unwrap()
    };
    let counts: Vec<f64> = stages.iter().map(|s| count(s)).collect();
    // 256 stepped observations and the 4 of the first reset; then 256 more per stage (a stage's
    // own first reset is counted before the previous stage's statistics replace its own).
    let near = |x: f64, y: f64| (x - y).abs() < 1e-2;
    assert!(
        near(counts[0], 260.0) && near(counts[1] - counts[0], 256.0) && near(counts[2] - counts[1], 256.0),
        "{counts:?}"
    );
    // Milestones (and the last stage) are evaluated with the env's heatmap; the others are not.
    assert!(!out.join(stages[0]).join("eval").exists());
    for s in &stages[1..] {
        assert!(out.join(s).join("eval/reward_heatmap_baseline.png").is_file(), "{s}");
    }
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("schedule.json")).unwrap()).unwrap();
    let rows = doc["stages"].as_array().unwrap();
    assert_eq!(rows.len(), 3);
    let h = 256.0 * 0.2 / 3600.0;
    assert!((rows[2]["end_hours"].as_f64().unwrap() - 3.0 * h).abs() < 1e-9, "{doc}");
    assert!(rows[1]["eval"]["metrics"].is_object() && rows[0]["eval"].is_null());
    let criterion = doc.get("criterion_met_at_h").expect("schedule.json reports criterion_met_at_h");
    assert!(criterion.is_null(), "256 steps do not track to 3 mm: {doc}");
    // A level every episode clears is reached once a stage's own window of 20 episodes is full:
    // 1 s episodes of 5 steps on 4 envs, so at the 20th episode, 25 steps per env into the stage.
    for row in rows {
        let t = row["level_reached_after_h"].as_f64().unwrap_or_else(|| panic!("{row}"));
        assert!((t - 4.0 * 25.0 * 0.2 / 3600.0).abs() < 1e-9, "{row}");
    }
    assert!(out.join("schedule_reward.png").is_file());
    // One session writes sessions.json too (comparisons read that file whatever the count),
    // its curve over the session's episodes: 1 s episodes, 3 stages of 256 steps on 4 envs.
    let sessions: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("sessions.json")).unwrap()).unwrap();
    assert_eq!(sessions["sessions"].as_array().unwrap().len(), 1);
    assert!(sessions["sessions"][0]["criterion_met_at_h"].is_null(), "{sessions}");
    let curve = sessions["curve"].as_array().unwrap();
    assert!(curve.len() >= 30 && curve.iter().all(|p| p["std"] == 0.0), "one session has no spread: {sessions}");
    // --resume keeps the finished stages; without it the folder is refused; another schedule too.
    assert_eq!(ok(&[&args[..], &["--resume"]].concat()).matches("finished, kept").count(), 3);
    let again = ferrogym(&args);
    assert!(!again.status.success() && String::from_utf8_lossy(&again.stderr).contains("--resume"));
    std::fs::write(&file, "[[stage]]\nname = \"x\"\nhours = 0.01\n").unwrap();
    let other = ferrogym(&[&args[..], &["--resume"]].concat());
    assert!(String::from_utf8_lossy(&other.stderr).contains("another schedule"));
    // A bad env field in a late stage is refused before any stage trains.
    let late = tmp.path().join("late.toml");
    std::fs::write(&late, "[[stage]]\nname = \"x\"\nhours = 0.01\n[[stage]]\nname = \"y\"\nhours = 0.01\nset = { stomack = \"train-1\" }\n")
        .unwrap();
    let fresh = tmp.path().join("fresh");
    let bad =
        ferrogym(&["train", "capsule-track", "--schedule", late.to_str().unwrap(), "--out", fresh.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(!bad.status.success() && err.contains("stage 2 (y)") && err.contains("stomack"), "{err}");
    assert!(!fresh.join("00-x").exists(), "nothing trained");
    std::fs::write(&file, "[[stage]]\nname = \"x\"\nhours = 0\n").unwrap();
    let bad = ferrogym(&["train", "capsule-track", "--schedule", f, "--out", tmp.path().join("b").to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&bad.stderr).contains("stage 1 (x): hours"), "{bad:?}");
}

#[test]
fn the_shipped_guided_capsule_policy_steers_the_axis_along_the_square_path() {
    // results/paper000-capsule: the policy after paper 000's 36 h guided schedule. Its positions are
    // poor, but it turns the axis along the square's sides where coils off leave it at 1.6 rad
    // (`ferrogym track capsule-track --path … --set motion=combined --set rotation_axes=heading`);
    // a broken policy loader, coil model or path would not give the committed figure again.
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("track");
    ok(&[
        "track",
        "results/paper000-capsule/guided/policy",
        "--path",
        "results/paper000-capsule/paths/square.txt",
        "--out",
        out.to_str().unwrap(),
    ]);
    let read = |p: &Path| -> serde_json::Value { serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap() };
    let now = read(&out.join("track.json"));
    let kept = read(Path::new("results/paper000-capsule/track-square/track.json"));
    let rad = now["orientational_error_rad"]["mean"].as_f64().unwrap();
    let mm = now["translational_error_mm"]["mean"].as_f64().unwrap();
    assert!(rad < 1.0, "mean axis error {rad} rad: no better than coils off (1.6)");
    for (key, v) in [("orientational_error_rad", rad), ("translational_error_mm", mm)] {
        let want = kept[key]["mean"].as_f64().unwrap();
        assert!((v - want).abs() <= 0.02 * want, "{key}: {v}, committed {want}");
    }
}

#[test]
fn the_shipped_sac_capsule_policy_turns_the_axis_with_hall_localisation() {
    // models/policies/capsule-sac: SAC after the 36 h guided schedule (results/paper000-capsule
    // sac-policy.sh). On train-4 with Hall localisation it keeps the axis within about 0.5 rad
    // where coils off leave it at 1.4; a broken policy loader (SAC's squashed mean), coil model
    // or localiser would not give the committed brief evaluation again.
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("eval");
    let kept: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string("models/policies/capsule-sac/eval-brief.json").unwrap()).unwrap();
    ok(&[
        "eval",
        "models/policies/capsule-sac",
        "--episodes",
        "8",
        "--num-envs",
        "8",
        "--set",
        "localization=hall",
        "--set",
        "stomach=train-4",
        "--out",
        out.to_str().unwrap(),
    ]);
    let now: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("eval.json")).unwrap()).unwrap();
    let now = &now["scenarios"][0];
    assert_eq!(now["config"]["localization"], "hall");
    let rad = now["metrics"]["orientational_error_rad"].as_f64().unwrap();
    assert!(rad < 0.8, "axis error {rad} rad over the last 100 motions: no better than coils off (1.4)");
    for key in ["orientational_error_rad", "translational_error_mm"] {
        let (v, want) = (now["metrics"][key].as_f64().unwrap(), kept["metrics"][key].as_f64().unwrap());
        assert!((v - want).abs() <= 0.02 * want, "{key}: {v}, committed {want}");
    }
    let (ret, want) =
        (now["summary"]["mean_return"].as_f64().unwrap(), kept["summary"]["mean_return"].as_f64().unwrap());
    assert!((ret - want).abs() <= 0.02 * want.abs(), "mean return {ret}, committed {want}");
}

#[test]
fn an_off_policy_run_starts_from_another_runs_networks() {
    // With every step inside the warm-up (learning_starts), run B makes no update: whatever it
    // ends with is what it started from, so its networks must be run A's, byte for byte.
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    let mut args = vec!["train", "panda-reach", "--out", a.to_str().unwrap(), "--total-steps", "256", "--seed", "1"];
    args.extend_from_slice(SAC);
    ok(&args);
    let mut args = vec!["train", "panda-reach", "--out", b.to_str().unwrap(), "--total-steps", "64", "--seed", "2"];
    args.extend_from_slice(SAC);
    args.extend_from_slice(&["--init-from", a.to_str().unwrap(), "--hp", "learning_starts=1000"]);
    ok(&args);
    let tensors = |p: std::path::PathBuf| {
        let mut named = tch::Tensor::read_safetensors(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        named.sort_by(|x, y| x.0.cmp(&y.0));
        named
    };
    let same = |x: std::path::PathBuf, y: std::path::PathBuf, what: &str| {
        let (x, y) = (tensors(x), tensors(y));
        assert_eq!(x.len(), y.len(), "{what}");
        for ((nx, tx), (ny, ty)) in x.iter().zip(&y) {
            assert!(nx == ny && tx.equal(ty), "{what}: {nx} differs");
        }
    };
    same(a.join("policy.safetensors"), b.join("policy.safetensors"), "actor");
    for part in ["critic", "target", "alpha"] {
        same(a.join(format!("sac-4-{part}.safetensors")), b.join(format!("sac-1-{part}.safetensors")), part);
    }
    // Only from the same learner.
    let ppo = tmp.path().join("ppo");
    let mut args = vec!["train", "panda-reach", "--out", ppo.to_str().unwrap(), "--total-steps", "128"];
    args.extend_from_slice(SMALL);
    ok(&args);
    let c = tmp.path().join("c");
    let mut args = vec!["train", "panda-reach", "--out", c.to_str().unwrap(), "--total-steps", "64"];
    args.extend_from_slice(&["--init-from", ppo.to_str().unwrap()]);
    args.extend_from_slice(SAC);
    let out = ferrogym(&args);
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("is a ppo run"), "{out:?}");
}

#[test]
fn an_off_policy_run_that_continues_a_saved_one_keeps_its_replay_buffer_and_warm_up() {
    // A trains 256 steps and saves its buffer; A2 the same without saving it. B and C continue
    // them for 64 steps with learning_starts = 200. Counted from A's 256 steps B is past the
    // warm-up, and its buffer (A's 256 transitions and its own) is full enough to update from
    // its first iteration. C's 64 transitions are too few: it makes no update.
    let tmp = tempfile::tempdir().unwrap();
    let dir = |name: &str| tmp.path().join(name);
    for (name, save) in [("a", true), ("a2", false)] {
        let out = dir(name);
        let mut args =
            vec!["train", "panda-reach", "--out", out.to_str().unwrap(), "--total-steps", "256", "--seed", "1"];
        args.extend_from_slice(SAC);
        if save {
            args.push("--save-replay");
        }
        ok(&args);
    }
    assert!(!dir("a2").join("replay.bin").exists(), "written only with --save-replay");
    let bytes = std::fs::read(dir("a").join("replay.bin")).unwrap();
    let field = |k: usize| u64::from_le_bytes(bytes[12 + 8 * k..20 + 8 * k].try_into().unwrap()) as usize;
    let (o, a, len, steps) = (field(0), field(1), field(2), field(3));
    assert_eq!((&bytes[..8], len, steps), (&b"FGREPLAY"[..], 256, 256));
    assert_eq!(bytes.len(), 44 + len * ((2 * o + a + 1) * 4 + 2), "obs {o}, actions {a}");

    let first_update = |from: &str, to: &str| -> (f64, serde_json::Value) {
        let out = dir(to);
        let mut args =
            vec!["train", "panda-reach", "--out", out.to_str().unwrap(), "--total-steps", "64", "--seed", "2"];
        args.extend_from_slice(SAC);
        let src = dir(from);
        args.extend_from_slice(&["--init-from", src.to_str().unwrap(), "--hp", "learning_starts=200"]);
        ok(&args);
        let text = std::fs::read_to_string(out.join("metrics.csv")).unwrap();
        let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
        let col = header.iter().position(|h| *h == "losses/qf_loss").unwrap();
        let m = rows(&out.join("metrics.csv"));
        let checkpoint = serde_json::from_str(&std::fs::read_to_string(out.join("checkpoint.json")).unwrap()).unwrap();
        (m[0][col].parse().unwrap_or(f64::NAN), checkpoint)
    };
    let (loss, checkpoint) = first_update("a", "b");
    assert!(loss.is_finite() && loss >= 0.0, "B updates from its first iteration: critic loss {loss}");
    assert_eq!(checkpoint["prior_steps"], 256, "{checkpoint}");
    let (loss, checkpoint) = first_update("a2", "c");
    assert!(loss.is_nan(), "C makes no update with 64 transitions: critic loss {loss}");
    assert_eq!(checkpoint["prior_steps"], 256, "the steps count without a buffer too: {checkpoint}");
}

#[test]
fn an_off_policy_schedule_hands_each_stage_its_predecessors_replay_buffer_and_removes_it_after() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("schedule.toml");
    std::fs::write(
        &file,
        "set = { episode_s = 1.0, stomach = \"glass-box\" }\n\
         [[stage]]\nname = \"a\"\nhours = 0.01\nmilestone = false\n\
         [[stage]]\nname = \"b\"\nhours = 0.01\nset = { box_position = 2 }\n",
    )
    .unwrap();
    let out = tmp.path().join("sched");
    let (f, o) = (file.to_str().unwrap(), out.to_str().unwrap());
    let mut args = vec!["train", "capsule-track", "--schedule", f, "--out", o, "--milestone-episodes", "2"];
    // SAC's learner flags, without its panda-reach env setting.
    args.extend_from_slice(&SAC[..8]);
    args.push("--quiet");
    ok(&args);
    let read = |p: std::path::PathBuf| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))).unwrap()
    };
    let a = read(out.join("00-a").join("checkpoint.json"));
    let b = read(out.join("01-b").join("checkpoint.json"));
    assert_eq!(a["prior_steps"], 0);
    assert!(a["global_step"].as_u64().unwrap() >= 180, "{a}");
    assert_eq!(b["prior_steps"], a["global_step"], "stage b counts stage a's steps");
    assert!(!out.join("00-a").join("replay.bin").exists(), "removed once stage b finished");
    assert!(!out.join("01-b").join("replay.bin").exists(), "the last stage writes none");
}

#[test]
fn a_schedule_over_sessions_trains_each_seed_and_draws_their_mean_and_spread() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("schedule.toml");
    std::fs::write(
        &file,
        "set = { episode_s = 1.0, stomach = \"glass-box\" }\n\
         [[stage]]\nname = \"a\"\nhours = 0.01\n\
         [[stage]]\nname = \"b\"\nhours = 0.01\nset = { box_position = 2 }\n",
    )
    .unwrap();
    let out = tmp.path().join("out");
    let (f, o) = (file.to_str().unwrap(), out.to_str().unwrap());
    let mut args = vec!["train", "capsule-track", "--schedule", f, "--out", o, "--sessions", "2", "--seed", "5"];
    args.extend_from_slice(&["--milestone-episodes", "2"]);
    args.extend_from_slice(SMALL);
    ok(&args);
    let read = |p: std::path::PathBuf| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))).unwrap()
    };
    for (k, seed) in [(0, 5), (1, 1005)] {
        let run = read(out.join(format!("session-{k}/01-b/run.json")));
        assert_eq!(run["seed"], seed + 1, "session {k}'s stage 1 is seeded SEED + 1000 k + 1");
        assert!(out.join(format!("session-{k}/schedule.json")).is_file());
    }
    let doc = read(out.join("sessions.json"));
    assert_eq!(doc["sessions"].as_array().unwrap().len(), 2);
    let curve = doc["curve"].as_array().unwrap();
    assert!(curve.len() >= 10, "{doc}");
    // Two seeds give two different reward streams: some bin has a spread.
    assert!(curve.iter().any(|p| p["std"].as_f64().unwrap() > 0.0), "{doc}");
    assert!(curve.iter().all(|p| p["mean"].as_f64().unwrap() < 0.0), "eq. 2 rewards are negative");
    assert!(out.join("schedule_sessions.png").is_file());
}
