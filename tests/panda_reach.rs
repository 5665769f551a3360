//! panda-reach against the paper (Tables 1–2, eq. 5, 6, 13) and against physics.

mod common;

use ferrogym::control::GravityCompensation;
use ferrogym::envs::panda_reach::{
    GravityCompensationMode as Gc, PandaReachConfig, PandaReachEnv, Task, TASK1_Q_MEAN, TASK23_Q_MEAN,
};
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

fn hold(gravity_compensation: Gc) -> (f64, [f64; 3], [f64; 3]) {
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
    let (drift, _, _) = hold(Gc::Torque);
    assert!(drift < 0.005, "drift {drift} m over 2 s");
}

#[test]
fn without_gravity_compensation_the_arm_falls() {
    let (drift, start, end) = hold(Gc::Off);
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
        gravity_compensation: Gc::Off,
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
        env(PandaReachConfig { gravity_compensation: Gc::Off, init_variance_rad2: Some(0.0), ..Default::default() });
    reset(&mut e, 0);
    let (mut obs, mut info) = (vec![0.0; 14], vec![0.0; 3]);
    e.step(&action, &mut seeded_rng(0), &mut obs, &mut info).unwrap();
    for i in 0..7 {
        assert_eq!(e.last_torque()[i], f64::from(action[i]) * limits[i], "joint {}", i + 1);
    }
    // With compensation (eq. 5): τ = clip(Ĝ(q) + a·τ_max), Ĝ at the last substep's pose; a full
    // positive command on a joint that gravity also loads saturates at the limit.
    let mut e =
        env(PandaReachConfig { gravity_compensation: Gc::Torque, init_variance_rad2: Some(0.0), ..Default::default() });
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

// ---- Issue 20: the paper's dynamics and the three gravity-compensation modes. ----

use ferrogym::batch::{AutoresetMode, Batch, BatchOptions};
use ferrogym::envs::panda_reach::Dynamics;
use ferrogym::eval::{Actor, RandomActor};
use ferrogym::mujoco::Model;
use std::sync::Arc;

fn paper(gravity_compensation: Gc) -> PandaReachConfig {
    PandaReachConfig {
        dynamics: Dynamics::Paper,
        gravity_compensation,
        init_variance_rad2: Some(0.0),
        ..Default::default()
    }
}

/// The PandaGripper's bodies in robosuite 1.5.2's panda_gripper.xml: hand 0.3 kg with its centre
/// of mass 0.17 m along the hand's z axis, two fingers of 0.1 kg at 0.0524 + 0.05 m, two pads of
/// 0.01 kg at 0.0524 + 0.056 m (±0.0085 m off the axis, symmetric).
const GRIPPER_MASS: f64 = 0.3 + 2.0 * 0.1 + 2.0 * 0.01;
const GRIPPER_COM_ALONG_Z: f64 = (0.3 * 0.17 + 2.0 * 0.1 * 0.1024 + 2.0 * 0.01 * 0.1084) / GRIPPER_MASS;

fn set_pose(d: &mut Data, q: &[f64; 7]) {
    d.qpos_mut().copy_from_slice(q);
    d.qvel_mut().fill(0.0);
    let _ = d.forward();
}

/// M(q)'s diagonal from the bodies alone: for joint j with world axis a through anchor p, the
/// inertia of the subtree it moves about that axis, Σ_b aᵀ(R_b I_b R_bᵀ)a + m_b |(c_b − p) × a|²
/// (parallel-axis theorem), with each body's principal inertia I_b, mass m_b, centre of mass c_b
/// and inertia frame R_b.
fn diagonal_from_bodies(d: &Data) -> [f64; 7] {
    let m = d.model();
    let moved_by = |b: usize, root: usize| {
        let mut x = b;
        while x != 0 && x != root {
            x = m.body_parentid()[x] as usize;
        }
        x == root
    };
    let mut out = [0.0; 7];
    for (j, o) in out.iter_mut().enumerate() {
        let joint = m.joint(&format!("joint{}", j + 1)).unwrap();
        let root = m.joint_body(joint).index();
        let a = &d.xaxis()[3 * joint.index()..3 * joint.index() + 3];
        let p = &d.xanchor()[3 * joint.index()..3 * joint.index() + 3];
        for body in m.bodies().skip(1).filter(|b| moved_by(b.index(), root)) {
            let b = body.index();
            let r = &d.ximat()[9 * b..9 * b + 9];
            let inertia = &m.body_inertia()[3 * b..3 * b + 3];
            // aᵀ R diag(I) Rᵀ a = Σ_k I_k (Rᵀ a)_k², R row-major.
            let rotational: f64 =
                (0..3).map(|k| inertia[k] * (r[k] * a[0] + r[3 + k] * a[1] + r[6 + k] * a[2]).powi(2)).sum();
            let c: Vec<f64> = (0..3).map(|k| d.xipos()[3 * b + k] - p[k]).collect();
            let cross = [c[1] * a[2] - c[2] * a[1], c[2] * a[0] - c[0] * a[2], c[0] * a[1] - c[1] * a[0]];
            *o += rotational + m.body_mass(body) * cross.iter().map(|x| x * x).sum::<f64>();
        }
    }
    out
}

fn mass_diagonal(d: &Data) -> [f64; 7] {
    let mut full = vec![0.0; 49];
    d.full_mass_matrix(&mut full).unwrap();
    std::array::from_fn(|i| full[8 * i])
}

#[test]
fn paper_dynamics_reflect_the_link_inertia_alone() {
    let robosuite = env(PandaReachConfig::default()).physics_model().clone();
    let authors = env(paper(Gc::Torque)).physics_model().clone();
    let damping = [0.1, 0.1, 0.1, 0.1, 0.1, 0.01, 0.01];
    assert_eq!(authors.dof_armature(), &[0.0; 7]);
    assert_eq!(authors.dof_frictionloss(), &[0.0; 7]);
    assert_eq!(authors.dof_damping(), &damping);
    let armature: Vec<f64> = (0..7).map(|i| 5.0 / (i as f64 + 1.0)).collect();
    assert_eq!(robosuite.dof_armature(), &armature[..]);
    assert_eq!(robosuite.dof_frictionloss(), &[0.1; 7]);
    assert_eq!(robosuite.dof_damping(), &damping);
    let mut rng = seeded_rng(20);
    let mut poses = vec![TASK1_Q_MEAN, TASK23_Q_MEAN];
    poses.push(std::array::from_fn(|_| rng.gen_range(-1.5..1.5)));
    for model in [&robosuite, &authors] {
        let mut d = Data::new(Arc::clone(model));
        for q in &poses {
            set_pose(&mut d, q);
            let (m, bodies) = (mass_diagonal(&d), diagonal_from_bodies(&d));
            for j in 0..7 {
                let expected = bodies[j] + model.dof_armature()[j];
                assert!((m[j] - expected).abs() < 1e-9 * expected, "joint {}: M {} vs {expected}", j + 1, m[j]);
            }
            eprintln!("M diagonal {:?}: {m:?}; from the bodies {bodies:?}", model.dof_armature()[0]);
        }
    }
    // Joint 7 by hand: every body it moves has its centre of mass on its axis, so M₇₇ is the sum
    // of their inertias about it — link7 0.05, hand 0.05, gripper hand 0.07 (its principal y,
    // turned onto z), fingers 2 × 0.005, pads 2 × (0.01 + 0.01·0.0085²) — whatever the pose.
    let m77_paper = 0.05 + 0.05 + 0.07 + 2.0 * 0.005 + 2.0 * (0.01 + 0.01 * 0.0085f64.powi(2));
    for q in &poses {
        let mut d = Data::new(Arc::clone(&authors));
        set_pose(&mut d, q);
        assert!((mass_diagonal(&d)[6] - m77_paper).abs() < 1e-9, "{} vs {m77_paper}", mass_diagonal(&d)[6]);
        let mut d = Data::new(Arc::clone(&robosuite));
        set_pose(&mut d, q);
        assert!((mass_diagonal(&d)[6] - (0.1 + 5.0 / 7.0)).abs() < 1e-9, "robosuite M₇₇ {}", mass_diagonal(&d)[6]);
    }
}

#[test]
fn the_grippers_weight_is_in_g_hat() {
    let robosuite = env(PandaReachConfig::default()).physics_model().clone();
    let authors = env(paper(Gc::Torque)).physics_model().clone();
    let extra = authors.body_subtreemass()[0] - robosuite.body_subtreemass()[0];
    assert!((extra - GRIPPER_MASS).abs() < 1e-12, "the gripper adds {extra} kg, not {GRIPPER_MASS}");
    // Task 1's mean pose has q1 = q3 = q5 = 0: the arm lies in the x–z plane, joints 2, 4 and 6
    // turn about ±y, and the gripper's weight loads them by m·g × its horizontal lever arm; the
    // other joints' axes lie in the plane of the weight, which exerts no torque about them.
    let g = -authors.gravity()[2];
    let (mut dr, mut da) = (Data::new(Arc::clone(&robosuite)), Data::new(Arc::clone(&authors)));
    set_pose(&mut dr, &TASK1_Q_MEAN);
    set_pose(&mut da, &TASK1_Q_MEAN);
    let hand = authors.body("right_hand").unwrap();
    let (x, r) = (da.body_pos(hand), &da.xmat()[9 * hand.index()..9 * hand.index() + 9]);
    let com_x = x[0] + GRIPPER_COM_ALONG_Z * r[2]; // r[2]: x of the hand's z axis
    let joints: Vec<_> = (1..=7).map(|i| authors.joint(&format!("joint{i}")).unwrap()).collect();
    let g_hat = |d: &Data| {
        let m = d.model();
        let own: Vec<_> = (1..=7).map(|i| m.joint(&format!("joint{i}")).unwrap()).collect();
        let mut out = [0.0; 7];
        GravityCompensation::new(m, &own).unwrap().compute(d, &mut out);
        out
    };
    let (gr, ga) = (g_hat(&dr), g_hat(&da));
    for (j, joint) in joints.iter().enumerate() {
        let axis = &da.xaxis()[3 * joint.index()..3 * joint.index() + 3];
        let anchor_x = da.xanchor()[3 * joint.index()];
        let expected = if j % 2 == 1 {
            assert!((axis[1].abs() - 1.0).abs() < 1e-9, "joint {} turns about ±y: {axis:?}", j + 1);
            -axis[1] * GRIPPER_MASS * g * (com_x - anchor_x)
        } else {
            0.0
        };
        let (ours, rne) = (ga[j] - gr[j], da.qfrc_bias()[j] - dr.qfrc_bias()[j]);
        assert!((ours - expected).abs() < 1e-6, "joint {}: ΔĜ {ours} vs m·g·lever {expected}", j + 1);
        assert!((rne - expected).abs() < 1e-6, "joint {}: MuJoCo's Δbias {rne} vs {expected}", j + 1);
        eprintln!("joint {}: ΔĜ {ours:.6} N·m, MuJoCo {rne:.6}, closed form {expected:.6}", j + 1);
    }
    assert!((ga[1] - gr[1]).abs() > 0.5, "the shoulder carries the gripper: {}", ga[1] - gr[1]);
}

#[test]
fn paper_actions_scale_to_87_and_12_then_clamp_to_the_ctrlrange() {
    let action = [0.9f32, -0.5, 1.0, -1.0, 1.0, 0.5, -1.0];
    let mut e = env(paper(Gc::Off));
    reset(&mut e, 0);
    let (mut obs, mut info) = (vec![0.0; 14], vec![0.0; 3]);
    e.step(&action, &mut seeded_rng(0), &mut obs, &mut info).unwrap();
    let a = |i: usize| f64::from(action[i]);
    let expected = [a(0) * 87.0, a(1) * 87.0, 80.0, -80.0, 12.0, a(5) * 12.0, -12.0];
    let d = e.data();
    for (i, &want) in expected.iter().enumerate() {
        assert_eq!(e.last_torque()[i], want, "joint {}", i + 1);
        assert_eq!(d.actuator_force()[i], want, "joint {}: MuJoCo's actuator force", i + 1);
        assert_eq!(d.qfrc_actuator()[i], want, "joint {}: generalised force", i + 1);
    }
    eprintln!("paper, a = {action:?}: τ = {:?} N·m", e.last_torque());
    // MuJoCo itself clamps a ctrl of 87 to the 80 N·m ctrlrange, as the authors' simulator did.
    let mut d = Data::new(e.physics_model().clone());
    d.ctrl_mut().copy_from_slice(&[87.0, -87.0, 87.0, 87.0, 12.0, 12.0, 12.0]);
    let _ = d.forward();
    assert_eq!(d.actuator_force(), &[80.0, -80.0, 80.0, 80.0, 12.0, 12.0, 12.0]);
    // robosuite-1.5 gives joint 5 the 80 N·m that the paper's scale withholds.
    let mut e = env(PandaReachConfig { gravity_compensation: Gc::Off, ..Default::default() });
    reset(&mut e, 0);
    e.step(&action, &mut seeded_rng(0), &mut obs, &mut info).unwrap();
    assert_eq!(e.data().actuator_force()[4], 80.0);
}

/// Largest joint motion (rad) and hand drift (m) over 20 zero-action steps (2 s).
fn zero_action_motion(config: PandaReachConfig) -> (f64, f64) {
    let mut e = env(config);
    reset(&mut e, 0);
    let (q0, x0) = (e.data().qpos().to_vec(), e.end_effector());
    let (mut obs, mut info) = (vec![0.0; 14], vec![0.0; 3]);
    for _ in 0..20 {
        e.step(&[0.0; 7], &mut seeded_rng(0), &mut obs, &mut info).unwrap();
    }
    let dq = e.data().qpos().iter().zip(&q0).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    let x = e.end_effector();
    (dq, ((x[0] - x0[0]).powi(2) + (x[1] - x0[1]).powi(2) + (x[2] - x0[2]).powi(2)).sqrt())
}

#[test]
fn zero_gravity_holds_still_and_off_falls() {
    for dynamics in [Dynamics::Paper, Dynamics::Robosuite15] {
        let config = |gravity_compensation| PandaReachConfig { dynamics, ..paper(gravity_compensation) };
        assert_eq!(env(config(Gc::ZeroGravity)).physics_model().gravity(), [0.0; 3]);
        let (dq, drift) = zero_action_motion(config(Gc::ZeroGravity));
        assert!(dq < 1e-9 && drift < 1e-9, "{dynamics}: zero gravity moved {dq} rad, {drift} m");
        eprintln!("{dynamics}: zero-gravity moves {dq:e} rad, {drift:e} m in 2 s");
        let (dq, drift) = zero_action_motion(config(Gc::Torque));
        assert!(drift < 0.005, "{dynamics}: Ĝ(q) holds within 5 mm, drifted {drift} m");
        eprintln!("{dynamics}: torque (Ĝ) drifts {drift:e} m ({dq:e} rad) in 2 s");
        let (dq, drift) = zero_action_motion(config(Gc::Off));
        assert!(drift > 0.05, "{dynamics}: without compensation the arm falls, only {drift} m ({dq} rad)");
        eprintln!("{dynamics}: off falls {drift:.3} m ({dq:.3} rad) in 2 s");
    }
}

/// Env 0 of `ferrogym rollout panda-reach --num-envs 1 --policy random --seed SEED`, replayed
/// through the env API: the observation after `steps` steps.
fn random_rollout(config: PandaReachConfig, seed: u64, steps: usize) -> Vec<f32> {
    let mut e = env(config);
    let mut obs = reset(&mut e, seed);
    let mut actor = RandomActor::new(e.spec(), seed ^ 0x5EED_AC71_0000_0001);
    let (mut action, mut info) = (vec![0.0; 7], vec![0.0; 3]);
    let mut rng = seeded_rng(seed);
    for _ in 0..steps {
        actor.act(&obs.clone(), &mut action);
        e.step(&action, &mut rng, &mut obs, &mut info).unwrap();
    }
    obs
}

#[test]
fn the_default_config_is_the_old_model_bit_for_bit() {
    let old = |model: &Model| (model.nq(), model.nbody(), model.ngeom(), model.dof_armature().to_vec());
    let default = env(PandaReachConfig::default()).physics_model().clone();
    assert_eq!(old(&default), (7, 11, 11, (0..7).map(|i| 5.0 / (i as f64 + 1.0)).collect()));
    let authors = env(paper(Gc::Off)).physics_model().clone();
    assert_eq!((authors.nq(), authors.nbody(), authors.ngeom()), (7, 17, 16), "6 gripper bodies, 5 geoms");
    let explicit: PandaReachConfig = ferrogym::envs::parse_config(
        "panda-reach",
        &serde_json::json!({"dynamics": "robosuite-1.5", "gravity_compensation": true}),
    )
    .unwrap();
    assert_eq!(explicit, PandaReachConfig::default());
    // Observations after 40 random steps, as the binary of commit db3c277 (before issue 20)
    // wrote them: `rollout panda-reach --num-envs 1 --policy random --seed 5 --steps 40`, without
    // and with `--set gravity_compensation=false`.
    for (gravity_compensation, want) in [(Gc::Torque, GOLDEN_GC_BITS), (Gc::Off, GOLDEN_NOGC_BITS)] {
        let got = random_rollout(PandaReachConfig { gravity_compensation, ..Default::default() }, 5, 40);
        let bits: Vec<u32> = got.iter().map(|x| x.to_bits()).collect();
        assert_eq!(bits, want, "{gravity_compensation}: {got:?}");
    }
}

#[test]
fn snapshots_keep_the_dynamics_and_read_the_old_booleans() {
    let ctx = EnvContext::new(common::models_dir());
    let options = BatchOptions { threads: 1, autoreset: AutoresetMode::NextStep };
    let batch = |config| Batch::new(&ctx, "panda-reach", &config, 1, options).unwrap();
    let mut a = batch(serde_json::json!({"dynamics": "paper", "gravity_compensation": "off", "frame_skip": 5}));
    a.reset(None, Some(3)).unwrap();
    a.step(&[0.5; 7]).unwrap();
    let snap = a.get_states(None).unwrap();
    let want = a.step(&[-0.25; 7]).unwrap().obs.clone();
    // The same config written with the old boolean restores and continues bit for bit.
    let mut b = batch(serde_json::json!({"dynamics": "paper", "gravity_compensation": false, "frame_skip": 5}));
    b.set_states(None, &[&snap[0][..]]).unwrap();
    assert_eq!(b.step(&[-0.25; 7]).unwrap().obs, want);
    // Another dynamics is another env: refused, naming the key.
    let mut c = batch(serde_json::json!({"gravity_compensation": false, "frame_skip": 5}));
    let err = c.set_states(None, &[&snap[0][..]]).unwrap_err().to_string();
    assert!(err.contains("dynamics"), "{err}");
}

/// obs[40, 0] (f32 bits) of the pre-issue-20 rollout with the default config; see
/// `the_default_config_is_the_old_model_bit_for_bit`.
const GOLDEN_GC_BITS: [u32; 14] = [
    0x3ec7ffa7, 0x00000000, 0x3df2d969, 0x3eb9758d, 0x3f6b479e, 0x3f7db13e, 0x3f607781, 0x3b85478a, 0x3f1aa510,
    0x3d6c3e6d, 0x00000000, 0x00000000, 0x3ea6b6dd, 0x3eb4166e,
];
/// The same with `gravity_compensation=false`.
const GOLDEN_NOGC_BITS: [u32; 14] = [
    0x3ea3ee44, 0x3f559974, 0x3f1efdba, 0x3e6b534a, 0x3f711195, 0x3f757f4d, 0x3f72f0be, 0x00000000, 0x3dd4012e,
    0x3f23f741, 0x3ef79fcf, 0x3e7bf620, 0x3dc433a2, 0x3ecbdef1,
];
