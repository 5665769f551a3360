//! servicer-sync against conservation laws, closed forms and the paper's rules.

mod common;

use std::sync::Arc;

use ferrogym::envs::servicer::{longest_stretch_s, ServicerConfig, ServicerEnv, KD_ARM, KP_ARM, SERVICER_XML};
use ferrogym::envs::{Env, EnvContext};
use ferrogym::mujoco::{Data, LoadOptions, Model};
use ferrogym::rng::seeded_rng;
use rand::Rng;

fn env(config: ServicerConfig) -> ServicerEnv {
    ServicerEnv::new(&EnvContext::new(common::models_dir()), config).unwrap()
}

fn run(e: &mut ServicerEnv, steps: usize, mut action: impl FnMut(usize) -> [f32; 7]) -> Vec<Vec<f32>> {
    let mut rng = seeded_rng(1);
    let mut obs = vec![0.0; 26];
    let mut info = vec![0.0; e.spec().info.len()];
    let mut trace = Vec::new();
    for t in 0..steps {
        e.step(&action(t), &mut rng, &mut obs, &mut info).unwrap();
        trace.push(info.clone());
    }
    trace
}

fn reset(e: &mut ServicerEnv, seed: u64) {
    let mut obs = vec![0.0; 26];
    let mut info = vec![0.0; e.spec().info.len()];
    e.reset(&mut seeded_rng(seed), &mut obs, &mut info).unwrap();
}

#[test]
fn the_free_target_conserves_momentum_and_energy_over_an_episode() {
    for multi_axis in [false, true] {
        let mut e = env(ServicerConfig { multi_axis, ..Default::default() });
        reset(&mut e, 3);
        let (l0, k0) = e.target_momentum_energy();
        assert!(k0 > 0.0);
        run(&mut e, 1400, |t| [((t as f32) * 0.1).sin(); 7]); // the arm moves; 420 s
        assert!((e.data().time() - 420.0).abs() < 1e-6);
        let (l1, k1) = e.target_momentum_energy();
        let dl = ((l1[0] - l0[0]).powi(2) + (l1[1] - l0[1]).powi(2) + (l1[2] - l0[2]).powi(2)).sqrt();
        let nl = (l0[0].powi(2) + l0[1].powi(2) + l0[2].powi(2)).sqrt();
        assert!(dl / nl < 1e-6, "multi_axis {multi_axis}: |ΔL|/|L| = {:e}", dl / nl);
        assert!(((k1 - k0) / k0).abs() < 1e-6, "multi_axis {multi_axis}: ΔE/E = {:e}", (k1 - k0) / k0);
    }
}

fn spin_departure_deg(axis: usize) -> f64 {
    // The bare target: spin 3 deg/s about one principal axis, 1 % perturbations on the others.
    let m = Arc::new(Model::from_xml_string(SERVICER_XML, &LoadOptions::default()).unwrap());
    let mut d = Data::new(Arc::clone(&m));
    let tv = m.joint_dofadr(m.joint("target_free").unwrap());
    let w = 3.0f64.to_radians();
    let mut omega = [0.01 * w, 0.01 * w, 0.01 * w];
    omega[axis] = w;
    d.qvel_mut()[tv + 3..tv + 6].copy_from_slice(&omega);
    let mut worst: f64 = 0.0;
    for _ in 0..8400 {
        let _ = d.step();
        let v = &d.qvel()[tv + 3..tv + 6];
        let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        worst = worst.max((v[axis].abs() / n).clamp(-1.0, 1.0).acos().to_degrees());
    }
    worst
}

#[test]
fn spin_about_the_intermediate_axis_departs_while_the_major_axis_is_stable() {
    let major = spin_departure_deg(2);
    let intermediate = spin_departure_deg(1);
    assert!(major < 3.0, "major axis: the spin axis wanders {major}°");
    assert!(intermediate > 45.0, "intermediate axis: the spin axis only wandered {intermediate}°");
}

#[test]
fn the_arm_controller_step_response_matches_its_gains() {
    let mut e = env(ServicerConfig { joint_perturbation_deg: 0.0, tumble_rate_max_deg_s: 3.0, ..Default::default() });
    reset(&mut e, 7);
    let mut q = e.setpoints();
    let q4 = q[3];
    q[3] += 0.1;
    e.set_setpoints(q, [0.0; 7]);
    let (wn, zeta) = (KP_ARM.sqrt(), KD_ARM / (2.0 * KP_ARM.sqrt()));
    let wd = wn * (1.0 - zeta * zeta).sqrt();
    let mut rng = seeded_rng(0);
    let (mut obs, mut info) = (vec![0.0; 26], vec![0.0; e.spec().info.len()]);
    let mut worst: f64 = 0.0;
    let mut overshoot: f64 = 0.0;
    let settle = 4.0 / (zeta * wn); // 2 % settling time of the continuous loop
    let mut late: f64 = 0.0;
    for k in 1..=100 {
        e.step(&[0.0; 7], &mut rng, &mut obs, &mut info).unwrap();
        let t = 0.3 * k as f64;
        let want = 0.1
            * (1.0 - (-zeta * wn * t).exp() * ((wd * t).cos() + zeta / (1.0 - zeta * zeta).sqrt() * (wd * t).sin()));
        let got = e.data().qpos()[7 + 3] - q4;
        worst = worst.max((got - want).abs());
        overshoot = overshoot.max(got - 0.1);
        if t > settle {
            late = late.max((got - 0.1).abs());
        }
    }
    // The controller is a zero-order hold at the 0.05 s physics step, which adds a little phase
    // lag to the continuous second-order response: a few percent of the step.
    assert!(worst < 4e-3, "deviation from the second-order response: {worst} rad (of a 0.1 rad step)");
    assert!(late < 0.1 * 0.03, "settled within 3 % after {settle:.1} s: {late}");
    let predicted = 0.1 * (-std::f64::consts::PI * zeta / (1.0 - zeta * zeta).sqrt()).exp();
    assert!((overshoot - predicted).abs() < 3e-3, "overshoot {overshoot} vs {predicted}");
    // Feedback linearisation decouples: the other joints stay put.
    let others: f64 = (0..7).filter(|&i| i != 3).map(|i| (e.data().qpos()[7 + i] - q[i]).abs()).fold(0.0, f64::max);
    assert!(others < 1e-6, "coupling into other joints: {others}");
}

#[test]
fn zero_action_holds_the_arm_and_the_base_stays_synchronised() {
    let mut e = env(ServicerConfig { sync_error_deg_s: 0.0, ..Default::default() });
    reset(&mut e, 11);
    let q0: Vec<f64> = e.data().qpos()[7..14].to_vec();
    let trace = run(&mut e, 200, |_| [0.0; 7]);
    let q1 = &e.data().qpos()[7..14];
    let drift = q0.iter().zip(q1).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    assert!(drift < 1e-6, "joint drift {drift} rad over 60 s");
    let last = trace.last().unwrap();
    assert!(last[6] < 1e-4 && last[7] < 1e-3, "base errors {} m {} deg", last[6], last[7]);
    // The goal co-rotates with the bus: the errors stay constant.
    let first = &trace[0];
    assert!((first[3] - last[3]).abs() < 1e-4 && (first[4] - last[4]).abs() < 1e-2);
}

#[test]
fn a_locked_joint_stays_locked() {
    let mut e = env(ServicerConfig { locked_joint: 3, ..Default::default() });
    reset(&mut e, 5);
    let q0: Vec<f64> = e.data().qpos()[7..14].to_vec();
    let mut rng = seeded_rng(9);
    run(&mut e, 200, |_| std::array::from_fn(|_| rng.gen_range(-1.0..1.0)));
    let q1 = &e.data().qpos()[7..14];
    assert!((q1[2] - q0[2]).abs() < 1e-4, "locked joint moved {}", (q1[2] - q0[2]).abs());
    let moved = (0..7).filter(|&i| i != 2).map(|i| (q1[i] - q0[i]).abs()).fold(0.0, f64::max);
    assert!(moved > 0.05, "the other joints follow the actions: {moved}");
}

#[test]
fn the_success_detector_on_synthetic_traces() {
    let dt = 0.3;
    // 120 steps (36 s) inside, with one 1-step excursion in attitude at step 50.
    let mut pos = vec![0.03f32; 120];
    let mut att = vec![4.0f32; 120];
    assert!((longest_stretch_s(&pos, &att, dt, 0.05, 5.0) - 36.0).abs() < 1e-9);
    att[50] = 5.5;
    let s = longest_stretch_s(&pos, &att, dt, 0.05, 5.0);
    assert!((s - 69.0 * dt).abs() < 1e-9, "{s}");
    assert!(s < 30.0, "split by the excursion: no 30 s stretch");
    assert!(longest_stretch_s(&pos, &att, dt, 0.05, 10.0) >= 30.0, "looser attitude tolerance");
    pos[10] = 0.051;
    assert!((longest_stretch_s(&pos, &att, dt, 0.05, 10.0) - 109.0 * dt).abs() < 1e-9);
    assert_eq!(longest_stretch_s(&[], &[], dt, 0.05, 5.0), 0.0);
    // Exactly on the tolerance counts as inside.
    assert_eq!(longest_stretch_s(&[0.05], &[5.0], dt, 0.05, 5.0), dt);
}

#[test]
fn bad_configs_are_rejected() {
    let ctx = EnvContext::new(common::models_dir());
    for cfg in [
        serde_json::json!({"agent_step_s": 0.33}),
        serde_json::json!({"locked_joint": 8}),
        serde_json::json!({"target_radius_m": 5.0}),
        serde_json::json!({"sync_error_deg_s": -1.0}),
    ] {
        assert!(ferrogym::envs::make(&ctx, "servicer-sync", &cfg).is_err(), "{cfg}");
    }
    // A larger target changes the inertia (and the grasp disk).
    let small = ferrogym::envs::servicer::target_inertia(0.5);
    let large = ferrogym::envs::servicer::target_inertia(0.645);
    assert!((small[2] - 260.0).abs() < 1e-9, "{small:?}");
    assert!(large[2] > small[2] && large[0] > small[0]);
}

/// `ferrogym eval` of a policy folder on `episodes` baseline episodes: the scenario's metrics
/// (success rates at the four tolerances {5 cm, 5°}, {4 cm, 4°}, {3.5 cm, 3.5°}, {5 cm, 10°},
/// held ≥ 30 s, the tolerance sweep, the grasp points) and the figures written.
#[cfg(feature = "torch")]
fn baseline_metrics(policy: &str, episodes: usize) -> (serde_json::Value, Vec<String>) {
    scenario_metrics(policy, episodes, "baseline")
}

/// As [`baseline_metrics`], for a named scenario.
#[cfg(feature = "torch")]
fn scenario_metrics(policy: &str, episodes: usize, scenario: &str) -> (serde_json::Value, Vec<String>) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    let n = episodes.to_string();
    common::ferrogym_ok(&[
        "eval",
        "servicer-sync",
        "--policy",
        policy,
        "--episodes",
        &n,
        "--num-envs",
        &n,
        "--scenario",
        scenario,
        "--out",
        out,
    ]);
    let eval: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("eval.json")).unwrap()).unwrap();
    let mut files: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .filter(|f| f.ends_with(".png"))
        .collect();
    files.sort();
    (eval["scenarios"][0]["metrics"].clone(), files)
}

#[cfg(feature = "torch")]
fn floats(v: &serde_json::Value) -> Vec<f64> {
    v.as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect()
}

#[cfg(feature = "torch")]
#[test]
fn the_shipped_baseline_policy_holds_the_thesis_tolerances_and_a_zero_policy_does_not() {
    // models/policies/servicer-baseline: 100 % at all four tolerances over 500 episodes
    // (its eval-baseline500.json); a broken loader, controller or env would fail these 16.
    let (shipped, files) = baseline_metrics("models/policies/servicer-baseline", 16);
    let rates = floats(&shipped["success_rate"]);
    assert!(rates[0] >= 0.9 && rates[2] >= 0.8, "shipped policy: {rates:?}");
    // The tolerance sweep can only gain success as the tolerance loosens, and the shipped policy
    // holds some tolerance at or under {5 cm, 5 deg} in ≥ 95 % of these episodes.
    let sweep = floats(&shipped["tolerance_sweep_success_rate"]);
    assert!(sweep.windows(2).all(|w| w[0] <= w[1]), "{sweep:?}");
    let tightest = shipped["tightest_tolerance_cm_deg"].as_f64().expect("a tolerance is held");
    assert!(tightest <= 5.0 && (sweep[sweep.len() - 1] - rates[0]).abs() < 1e-12, "{tightest} {sweep:?}");
    // One grasp point per episode, on the 50 cm face, not all the same.
    let grasps = shipped["grasp_points_m"].as_array().unwrap();
    assert_eq!(grasps.len(), 16);
    let radii: Vec<f64> = grasps.iter().map(|g| floats(g)[0].hypot(floats(g)[1])).collect();
    assert!(radii.iter().all(|r| *r <= 0.5 + 1e-6), "{radii:?}");
    assert!(radii.iter().any(|r| (r - radii[0]).abs() > 1e-3), "{radii:?}");
    for f in ["errors_baseline.png", "grasp_baseline.png"] {
        assert!(files.iter().any(|x| x == f), "{f} missing from {files:?}");
    }
    let (zero, _) = baseline_metrics("zero", 16);
    let zero = floats(&zero["success_rate"]);
    assert!(zero[0] < 0.2, "the zero policy should not synchronise: {zero:?}");
}

#[cfg(feature = "torch")]
#[test]
fn the_shipped_raw_observation_policy_is_insensitive_to_joint_state_noise() {
    // models/policies/servicer-raw-obs (no observation normalisation) keeps the thesis'
    // {5 cm, 5 deg} under σ = 0.01 joint-state noise (100 % of 100 episodes in its eval-noise.json;
    // the normalised baseline policy: 14 %). A broken noise model or loader would fail this.
    let (m, _) = scenario_metrics("models/policies/servicer-raw-obs", 16, "joint-noise-mid");
    let rates = floats(&m["success_rate"]);
    assert!(rates[0] >= 0.8, "raw-observation policy under joint noise: {rates:?}");
}

/// Observations of `steps` zero-action steps after a reset with `seed` (one RNG stream for both,
/// as the batch engine gives an env).
fn observations(config: ServicerConfig, seed: u64, steps: usize) -> Vec<Vec<f32>> {
    let mut e = env(config);
    let mut rng = seeded_rng(seed);
    let mut obs = vec![0.0; 26];
    let mut info = vec![0.0; e.spec().info.len()];
    e.reset(&mut rng, &mut obs, &mut info).unwrap();
    let mut out = vec![obs.clone()];
    for _ in 0..steps {
        e.step(&[0.0; 7], &mut rng, &mut obs, &mut info).unwrap();
        out.push(obs.clone());
    }
    out
}

#[test]
fn joint_noise_and_ee_noise_perturb_only_their_own_observation_components() {
    // Zero actions: the true state does not depend on what the policy sees, and the noise draws
    // come after the episode's own, so the noise-free run is the truth for the noisy ones.
    let truth = observations(ServicerConfig::default(), 7, 20);
    for (config, noisy, clean) in [
        (ServicerConfig { joint_noise: 0.05, ..ServicerConfig::default() }, 0..14, 14..26),
        (ServicerConfig { ee_noise: 0.05, ..ServicerConfig::default() }, 14..26, 0..14),
    ] {
        let seen = observations(config, 7, 20);
        let (mut diff, mut n) = (0.0f64, 0usize);
        for (s, t) in seen.iter().zip(&truth) {
            assert_eq!(&s[clean.clone()], &t[clean.clone()], "the other components are exact");
            for i in noisy.clone() {
                diff += f64::from(s[i] - t[i]).powi(2);
                n += 1;
            }
        }
        // Offset + per-step noise, each σ = 0.05: the rms difference is about 0.05·√2.
        let rms = (diff / n as f64).sqrt();
        assert!((rms - 0.05 * 2f64.sqrt()).abs() < 0.03, "rms noise {rms}");
    }
}

#[test]
fn random_lock_probability_locks_one_random_joint_in_that_share_of_episodes() {
    // Command every joint at 0.1 rad/s for 3 s: a locked joint stays at its start (its brake
    // holds it), the others move by about 0.3 rad.
    let locked_joints = |p: f64, seed: u64| -> Vec<usize> {
        let obs = {
            let mut e = env(ServicerConfig { random_lock_probability: p, ..ServicerConfig::default() });
            let mut rng = seeded_rng(seed);
            let (mut obs, mut info) = (vec![0.0; 26], vec![0.0; e.spec().info.len()]);
            e.reset(&mut rng, &mut obs, &mut info).unwrap();
            let start = obs.clone();
            for _ in 0..10 {
                e.step(&[1.0; 7], &mut rng, &mut obs, &mut info).unwrap();
            }
            (start, obs)
        };
        (0..7).filter(|&j| (obs.1[j] - obs.0[j]).abs() < 0.02).collect()
    };
    let mut joints = std::collections::BTreeSet::new();
    for seed in 0..12 {
        let locked = locked_joints(1.0, seed);
        assert_eq!(locked.len(), 1, "seed {seed}: exactly one joint holds still, got {locked:?}");
        joints.insert(locked[0]);
        assert!(locked_joints(0.0, seed).is_empty(), "seed {seed}: none without the option");
    }
    assert!(joints.len() >= 4, "the locked joint varies between episodes: {joints:?}");
    let some = (0..40).filter(|&seed| !locked_joints(0.5, seed).is_empty()).count();
    assert!((10..=30).contains(&some), "{some} of 40 episodes had a locked joint at p = 0.5");
}
