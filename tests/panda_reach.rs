//! panda-reach against the paper (Tables 1–2, eq. 5, 6, 13) and against physics.

mod common;

use ferrogym::control::GravityCompensation;
use ferrogym::envs::panda_reach::{PandaReachConfig, PandaReachEnv, Task, TASK1_Q_MEAN, TASK23_Q_MEAN};
use ferrogym::envs::{Env, EnvContext};
use ferrogym::mujoco::Data;
use ferrogym::rng::seeded_rng;
use rand::Rng;

fn env(config: PandaReachConfig) -> PandaReachEnv {
    PandaReachEnv::new(&EnvContext::new(common::models_dir()), config).expect("panda-reach builds")
}

fn reset(e: &mut PandaReachEnv, seed: u64) -> Vec<f32> {
    let mut obs = vec![0.0; e.spec().observation.size()];
    let mut info = vec![0.0; 3];
    e.reset(&mut seeded_rng(seed), &mut obs, &mut info).unwrap();
    obs
}

fn dist_cm(a: [f64; 3], b_cm: [f64; 3]) -> f64 {
    ((a[0] * 100.0 - b_cm[0]).powi(2) + (a[1] * 100.0 - b_cm[1]).powi(2) + (a[2] * 100.0 - b_cm[2]).powi(2)).sqrt()
}

#[test]
fn mean_initial_poses_reproduce_table_2() {
    for (task, x_ini) in [
        (Task::Task1, [44.48, 0.00, 10.81]),
        (Task::Task2, [43.70, -43.64, 31.78]),
        (Task::Task3, [43.70, -43.64, 31.78]),
    ] {
        let mut e = env(PandaReachConfig { task, init_variance_rad2: Some(0.0), ..Default::default() });
        reset(&mut e, 0);
        let ee = e.end_effector();
        let err = dist_cm(ee, x_ini);
        assert!(err < 1.5, "{task}: end-effector {ee:?} m vs Table 2 {x_ini:?} cm: {err:.2} cm");
    }
    let mut e = env(PandaReachConfig { task: Task::Task1, init_variance_rad2: Some(0.0), ..Default::default() });
    reset(&mut e, 0);
    assert_eq!(e.data().qpos(), &TASK1_Q_MEAN[..]);
    let mut e = env(PandaReachConfig { task: Task::Task2, init_variance_rad2: Some(0.0), ..Default::default() });
    reset(&mut e, 0);
    assert_eq!(e.data().qpos(), &TASK23_Q_MEAN[..]);
    assert_eq!(e.goal(), [0.40, 0.40, 0.0]);
}

#[test]
fn initial_pose_spread_matches_table_1_variance() {
    let mut e = env(PandaReachConfig { task: Task::Task2, ..Default::default() });
    let n = 400;
    let mut sum2 = 0.0;
    for s in 0..n {
        reset(&mut e, s);
        sum2 += (e.data().qpos()[2] - TASK23_Q_MEAN[2]).powi(2);
    }
    let var = sum2 / n as f64;
    assert!((var - 0.0025).abs() < 0.0025 * 0.25, "sample variance {var} vs 0.0025");
}

#[test]
fn gravity_compensation_equals_mujocos_bias_at_rest() {
    let e = env(PandaReachConfig::default());
    let model = e.physics_model().clone();
    let joints: Vec<_> = (1..=7).map(|i| model.joint(&format!("joint{i}")).unwrap()).collect();
    let gc = GravityCompensation::new(&model, &joints).unwrap();
    let mut d = Data::new(model);
    let mut rng = seeded_rng(3);
    let mut max_shoulder: f64 = 0.0;
    for _ in 0..20 {
        for q in d.qpos_mut() {
            *q = rng.gen_range(-1.5..1.5);
        }
        d.qvel_mut().fill(0.0);
        let _ = d.forward();
        let mut g = [0.0; 7];
        gc.compute(&d, &mut g);
        for (i, (gi, bias)) in g.iter().zip(d.qfrc_bias()).enumerate() {
            assert!((gi - bias).abs() < 1e-9, "joint {i}: {gi} vs RNE {bias}");
        }
        max_shoulder = max_shoulder.max(g[1].abs());
    }
    assert!(max_shoulder > 5.0, "the shoulder carries real load: {max_shoulder} N·m");
}

fn hold(gravity_compensation: bool) -> (f64, [f64; 3], [f64; 3]) {
    let mut e = env(PandaReachConfig { gravity_compensation, init_variance_rad2: Some(0.0), ..Default::default() });
    reset(&mut e, 0);
    let start = e.end_effector();
    let mut obs = vec![0.0; 14];
    let mut info = vec![0.0; 3];
    let mut rng = seeded_rng(0);
    for _ in 0..20 {
        // 20 steps × 0.1 s = 2 s
        e.step(&[0.0; 7], &mut rng, &mut obs, &mut info).unwrap();
    }
    let end = e.end_effector();
    let drift = ((end[0] - start[0]).powi(2) + (end[1] - start[1]).powi(2) + (end[2] - start[2]).powi(2)).sqrt();
    (drift, start, end)
}

#[test]
fn with_gravity_compensation_zero_action_holds_still() {
    let (drift, _, _) = hold(true);
    assert!(drift < 0.005, "drift {drift} m over 2 s");
}

#[test]
fn without_gravity_compensation_the_arm_falls() {
    let (drift, start, end) = hold(false);
    assert!(drift > 0.05, "drift only {drift} m");
    assert!(end[2] < start[2] - 0.05, "it falls down: z {} → {}", start[2], end[2]);
}

#[test]
fn reward_at_known_distances_follows_eq_13() {
    let mut e = env(PandaReachConfig { init_variance_rad2: Some(0.0), ..Default::default() });
    reset(&mut e, 0);
    let mut obs = vec![0.0; 14];
    let mut info = vec![0.0; 3];
    let o = e.step(&[0.0; 7], &mut seeded_rng(0), &mut obs, &mut info).unwrap();
    let d = f64::from(info[2]);
    let ee = e.end_effector();
    let g = e.goal();
    let d_direct = ((ee[0] - g[0]).powi(2) + (ee[1] - g[1]).powi(2) + (ee[2] - g[2]).powi(2)).sqrt();
    assert!((d - d_direct).abs() < 1e-6);
    // Task 1: from (44.5, 0, 10.8) cm to (60, −20, 40) cm: about 38.5 cm.
    assert!((d - 0.385).abs() < 0.01, "d = {d}");
    let expected = 30.0 * (1.0 - (5.0 * d).tanh());
    assert!((f64::from(o.reward) - expected).abs() < 1e-4, "{} vs {expected}", o.reward);
    assert_eq!(info[1], 0.0, "no bonus beyond 5 cm");
    assert_eq!(o.reward, info[0] + info[1]);
    // The closed form at the two ends: 130 at the goal, → 30·(1 − tanh 5) far away.
    assert!((30.0 * (1.0 - (5.0f64 * 0.0).tanh()) + 100.0 - 130.0).abs() < 1e-12);
}

#[test]
fn episodes_truncate_at_500_steps_and_observations_stay_in_bounds() {
    let mut e = env(PandaReachConfig {
        gravity_compensation: false,
        append_goal_and_ee: true,
        task: Task::Random,
        ..Default::default()
    });
    let spec = e.spec().clone();
    assert_eq!(spec.observation.size(), 20);
    let mut obs = reset(&mut e, 5);
    let mut info = vec![0.0; 3];
    let mut rng = seeded_rng(1);
    let goal = e.goal();
    assert!(goal[0] >= 0.2 && goal[2] >= 0.05, "random goal in front and above: {goal:?}");
    for t in 1..=500 {
        let a: Vec<f32> = (0..7).map(|_| rng.gen_range(-1.0..1.0)).collect();
        let o = e.step(&a, &mut rng, &mut obs, &mut info).unwrap();
        assert!(spec.observation.contains(&obs), "obs out of bounds at {t}: {obs:?}");
        assert!(!o.terminated);
        assert_eq!(o.truncated, t == 500, "step {t}");
    }
}

#[test]
fn applied_torques_follow_eq_5_and_6_clipped_to_the_motor_limits() {
    let limits = [80.0, 80.0, 80.0, 80.0, 80.0, 12.0, 12.0];
    let action = [0.5f32, -1.0, 1.0, 0.25, -0.5, 1.0, -0.75];
    // Without compensation (eq. 6): τ = a·τ_max exactly.
    let mut e =
        env(PandaReachConfig { gravity_compensation: false, init_variance_rad2: Some(0.0), ..Default::default() });
    reset(&mut e, 0);
    let (mut obs, mut info) = (vec![0.0; 14], vec![0.0; 3]);
    e.step(&action, &mut seeded_rng(0), &mut obs, &mut info).unwrap();
    for i in 0..7 {
        assert_eq!(e.last_torque()[i], f64::from(action[i]) * limits[i], "joint {}", i + 1);
    }
    // With compensation (eq. 5): τ = clip(Ĝ(q) + a·τ_max), Ĝ at the last substep's pose; a full
    // positive command on a joint that gravity also loads saturates at the limit.
    let mut e =
        env(PandaReachConfig { gravity_compensation: true, init_variance_rad2: Some(0.0), ..Default::default() });
    reset(&mut e, 0);
    e.step(&[0.0; 7], &mut seeded_rng(0), &mut obs, &mut info).unwrap();
    let g0 = e.last_torque();
    assert!(g0[1].abs() > 1.0, "the shoulder carries the arm's weight: Ĝ₂ = {}", g0[1]);
    assert!(g0.iter().zip(&limits).all(|(t, l)| t.abs() <= *l));
    let mut full = [0.0f32; 7];
    full[1] = g0[1].signum() as f32;
    reset(&mut e, 0);
    e.step(&full, &mut seeded_rng(0), &mut obs, &mut info).unwrap();
    assert_eq!(e.last_torque()[1], 80.0 * g0[1].signum(), "Ĝ₂ + 80 N·m clips to the limit");
}
