//! The generic `mjcf` env and the env contract: seeding, bad input, path safety, blow-ups.

mod common;

use ferrogym::envs::{self, EndReason, Env, EnvContext};
use ferrogym::mujoco::Warning;
use ferrogym::rng::seeded_rng;
use ferrogym::Error;
use serde_json::json;

fn ctx() -> EnvContext {
    EnvContext::new(common::models_dir())
}

fn rollout(env: &mut dyn Env, seed: u64, steps: usize) -> Vec<f32> {
    let spec = env.spec().clone();
    let mut rng = seeded_rng(seed);
    let mut obs = vec![0.0; spec.observation.size()];
    let mut info = vec![0.0; spec.info.len()];
    env.reset(&mut rng, &mut obs, &mut info).unwrap();
    let mut out = obs.clone();
    for t in 0..steps {
        let a: Vec<f32> = (0..spec.action.size()).map(|i| ((t + i) as f32 * 0.37).sin()).collect();
        let o = env.step(&a, &mut rng, &mut obs, &mut info).unwrap();
        out.extend_from_slice(&obs);
        out.push(o.reward);
    }
    out
}

#[test]
fn same_seed_same_trajectory_other_seed_differs() {
    let c = ctx();
    let mut a = envs::make(&c, "mjcf", &json!({})).unwrap();
    let mut b = envs::make(&c, "mjcf", &json!({})).unwrap();
    let ta = rollout(a.as_mut(), 7, 200);
    let tb = rollout(b.as_mut(), 7, 200);
    assert_eq!(ta, tb);
    let tc = rollout(b.as_mut(), 8, 200);
    assert_ne!(ta, tc);
    // Resetting the same env with the same seed replays the same trajectory.
    assert_eq!(rollout(a.as_mut(), 7, 200), ta);
}

#[test]
fn spec_matches_the_model_and_actions_map_to_ctrlrange() {
    let c = ctx();
    let env = envs::make(&c, "mjcf", &json!({"frame_skip": 4})).unwrap();
    let spec = env.spec();
    assert_eq!(spec.observation.shape, vec![4], "cartpole: nq 2 + nv 2");
    assert_eq!(spec.action.shape, vec![1]);
    assert_eq!((spec.action.low[0], spec.action.high[0]), (-1.0, 1.0));
    assert!((spec.control_period_s - 0.04).abs() < 1e-12, "4 × 0.01 s");
    assert_eq!(envs::scale_action(1.0, -3.0, 5.0), 5.0);
    assert_eq!(envs::scale_action(-1.0, -3.0, 5.0), -3.0);
    assert_eq!(envs::scale_action(0.0, -3.0, 5.0), 1.0);
    assert_eq!(envs::scale_action(7.0, -3.0, 5.0), 5.0, "clipped");
}

#[test]
fn forward_reward_terms_sum_to_the_reward_and_match_the_velocity() {
    let c = ctx();
    let mut env =
        envs::make(&c, "mjcf", &json!({"forward_body": "cart", "ctrl_cost_weight": 0.5, "reset_noise_scale": 0.0}))
            .unwrap();
    let spec = env.spec().clone();
    let mut rng = seeded_rng(0);
    let mut obs = vec![0.0; 4];
    let mut info = vec![0.0; spec.info.len()];
    env.reset(&mut rng, &mut obs, &mut info).unwrap();
    let mut x = obs[0];
    for _ in 0..20 {
        let o = env.step(&[0.8], &mut rng, &mut obs, &mut info).unwrap();
        let terms: f32 = spec.info.iter().zip(&info).filter(|(s, _)| s.reward_term).map(|(_, v)| v).sum();
        assert_eq!(terms, o.reward);
        let v = (obs[0] - x) as f64 / spec.control_period_s;
        assert!((f64::from(info[2]) - v).abs() < 1e-3, "x_velocity {} vs {v}", info[2]);
        assert!((info[1] + 0.5 * 0.64).abs() < 1e-6, "ctrl cost");
        x = obs[0];
    }
    assert!(x > 0.0, "pushing +x moves the cart +x");
}

#[test]
fn time_limit_truncates() {
    let c = ctx();
    let mut env = envs::make(&c, "mjcf", &json!({"max_episode_steps": 5})).unwrap();
    let mut rng = seeded_rng(0);
    let (mut obs, mut info) = (vec![0.0; 4], vec![0.0; 3]);
    env.reset(&mut rng, &mut obs, &mut info).unwrap();
    for t in 1..=5 {
        let o = env.step(&[0.0], &mut rng, &mut obs, &mut info).unwrap();
        assert!(!o.terminated);
        assert_eq!(o.truncated, t == 5);
        assert_eq!(o.end, (t == 5).then_some(EndReason::TimeLimit));
    }
}

#[test]
fn bad_actions_are_rejected_and_change_nothing() {
    let c = ctx();
    let mut env = envs::make(&c, "mjcf", &json!({})).unwrap();
    let mut rng = seeded_rng(0);
    let (mut obs, mut info) = (vec![0.0; 4], vec![0.0; 3]);
    env.reset(&mut rng, &mut obs, &mut info).unwrap();
    let before = obs.clone();
    for bad in [vec![], vec![0.0, 0.0], vec![f32::NAN], vec![f32::INFINITY], vec![f32::NEG_INFINITY]] {
        let err = env.step(&bad, &mut rng, &mut obs, &mut info).unwrap_err();
        assert!(matches!(err, Error::InvalidAction(_)), "{err}");
        assert_eq!(obs, before, "a rejected action leaves the outputs alone");
    }
    // The env still works afterwards.
    env.step(&[0.5], &mut rng, &mut obs, &mut info).unwrap();
    assert_ne!(obs, before);
}

#[test]
fn blow_up_truncates_with_its_reason() {
    let c = ctx();
    let mut env = ferrogym::envs::mjcf::MjcfEnv::new(&c, Default::default()).unwrap();
    let mut rng = seeded_rng(0);
    let (mut obs, mut info) = (vec![0.0; 4], vec![0.0; 3]);
    env.reset(&mut rng, &mut obs, &mut info).unwrap();
    env.step(&[0.0], &mut rng, &mut obs, &mut info).unwrap();
    let last = obs.clone();
    env.data_mut().qvel_mut()[1] = 1e15;
    let o = env.step(&[0.0], &mut rng, &mut obs, &mut info).unwrap();
    assert!(o.truncated && !o.terminated);
    assert_eq!(o.end, Some(EndReason::Unstable(Warning::BadQvel)));
    assert_eq!(o.end.unwrap().describe(), "unstable:bad_qvel");
    assert_eq!(obs, last, "the last valid observation, not MuJoCo's silent reset");
    assert!(obs.iter().all(|v| v.is_finite()));
}

#[test]
fn configs_reject_unknown_keys_and_bad_values() {
    let c = ctx();
    for (cfg, needle) in [
        (json!({"frame_skp": 3}), "unknown field"),
        (json!({"frame_skip": 0}), "frame_skip"),
        (json!({"frame_skip": "five"}), "invalid type"),
        (json!({"reset_noise_scale": -1.0}), "reset_noise_scale"),
        (json!([1, 2]), "map"),
    ] {
        let err = envs::make(&c, "mjcf", &cfg).err().expect("rejected");
        assert!(matches!(err, Error::InvalidConfig { .. }), "{err}");
        assert!(err.to_string().contains(needle), "{err} should mention {needle}");
    }
    let err = envs::make(&c, "mjcf", &json!({"forward_body": "nope"})).err().unwrap();
    assert!(err.to_string().contains("nope"));
    let err = envs::make(&c, "no-such-env", &json!({})).err().unwrap();
    assert!(matches!(err, Error::UnknownEnv { .. }));
    assert!(err.to_string().contains("mjcf"), "lists the known ids: {err}");
}

#[test]
fn model_paths_cannot_escape_the_models_directory() {
    let root = tempfile::tempdir().unwrap();
    let models = root.path().join("models");
    std::fs::create_dir(&models).unwrap();
    let cartpole = std::fs::read_to_string(common::models_dir().join("examples/cartpole.xml")).unwrap();
    std::fs::write(models.join("ok.xml"), &cartpole).unwrap();
    std::fs::write(root.path().join("secret.xml"), &cartpole).unwrap();
    std::os::unix::fs::symlink(root.path().join("secret.xml"), models.join("link.xml")).unwrap();
    let c = EnvContext::new(&models);
    assert!(envs::make(&c, "mjcf", &json!({"model": "ok.xml"})).is_ok());
    assert!(envs::make(&c, "mjcf", &json!({"model": "./ok.xml"})).is_ok());
    let abs = root.path().join("secret.xml").display().to_string();
    for bad in ["../secret.xml", "sub/../../secret.xml", abs.as_str(), "link.xml", ""] {
        let err = envs::make(&c, "mjcf", &json!({ "model": bad })).err().expect("rejected");
        assert!(matches!(err, Error::PathEscape { .. }), "{bad}: {err}");
    }
    let err = envs::make(&c, "mjcf", &json!({"model": "missing.xml"})).err().unwrap();
    assert!(err.to_string().contains("missing.xml"), "{err}");
    std::fs::write(models.join("broken.xml"), "<mujoco><worldbody><body></mujoco>").unwrap();
    let err = envs::make(&c, "mjcf", &json!({"model": "broken.xml"})).err().unwrap();
    assert!(err.to_string().contains("XML"), "MuJoCo's message: {err}");
}

#[test]
fn envs_of_one_context_share_one_model() {
    let c = ctx();
    let a = ferrogym::envs::mjcf::MjcfEnv::new(&c, Default::default()).unwrap();
    let b = ferrogym::envs::mjcf::MjcfEnv::new(&c, Default::default()).unwrap();
    assert!(std::sync::Arc::ptr_eq(a.data().model(), b.data().model()));
}

#[test]
fn robosuite_panda_loads_small() {
    let path = ferrogym::assets::robosuite_panda_xml().expect("scripts/setup.sh installs robosuite");
    let m = std::sync::Arc::new(ferrogym::mujoco::Model::from_xml(&path, &Default::default()).unwrap());
    assert_eq!((m.nq(), m.nv(), m.nu()), (7, 7, 7));
    let d = ferrogym::mujoco::Data::new(m);
    assert!(d.reserved_bytes() < 60_000_000, "{} bytes per mjData", d.reserved_bytes());
}
