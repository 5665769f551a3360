//! Domain randomisation as config (`randomise`): draws fixed by the seed, applied to the env's
//! own model, checked against closed forms of the dynamics, kept by snapshots, refused when a
//! draw could make the model invalid.

mod common;

use ferrogym::batch::{Batch, BatchOptions};
use ferrogym::envs::{self, Env, EnvContext};
use ferrogym::rng::seeded_rng;
use serde_json::{json, Value};

/// A 2 kg block on a slide joint along x, pushed by a motor of 3 N at full control, and a 1 kg
/// ball on a slide joint along z falling under gravity; semi-implicit Euler at 1 ms.
const SLIDERS_XML: &str = r#"
<mujoco>
  <option timestep="0.001" gravity="0 0 -9.81" integrator="Euler"/>
  <worldbody>
    <body name="block" pos="0 0 0">
      <joint name="push" type="slide" axis="1 0 0"/>
      <geom type="box" size="0.1 0.1 0.1" mass="2" contype="0" conaffinity="0"/>
    </body>
    <body name="ball" pos="0 1 10">
      <joint name="fall" type="slide" axis="0 0 1"/>
      <geom type="sphere" size="0.1" mass="1" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="motor" joint="push" gear="3" ctrllimited="true" ctrlrange="-1 1"/>
  </actuator>
</mujoco>"#;

const FRAME_SKIP: u32 = 10;
const H: f64 = 0.001;

struct Models(tempfile::TempDir);

impl Models {
    fn new() -> Models {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("sliders.xml"), SLIDERS_XML).unwrap();
        Models(dir)
    }
    fn ctx(&self) -> EnvContext {
        EnvContext::new(self.0.path())
    }
}

fn config(table: Value) -> Value {
    json!({"model": "sliders.xml", "frame_skip": FRAME_SKIP, "reset_noise_scale": 0.0, "randomise": table})
}

fn info_of(env: &dyn Env, info: &[f32], name: &str) -> f64 {
    let i = env.spec().info_index(name).unwrap_or_else(|| panic!("no info field {name}: {:?}", env.spec().info));
    f64::from(info[i])
}

/// Resets with `seed`, then steps `steps` times with `action`: the info row of the reset and the
/// observations after each step.
fn run(env: &mut dyn Env, seed: u64, action: f32, steps: usize) -> (Vec<f32>, Vec<Vec<f32>>) {
    let spec = env.spec().clone();
    let mut rng = seeded_rng(seed);
    let mut obs = vec![0.0; spec.observation.size()];
    let mut info = vec![0.0; spec.info.len()];
    env.reset(&mut rng, &mut obs, &mut info).unwrap();
    let reset_info = info.clone();
    let mut out = Vec::new();
    for _ in 0..steps {
        env.step(&[action], &mut rng, &mut obs, &mut info).unwrap();
        out.push(obs.clone());
    }
    (reset_info, out)
}

/// Semi-implicit Euler from rest under constant acceleration `a`: x after n steps of h.
fn euler_distance(a: f64, n: u32) -> f64 {
    let n = f64::from(n);
    a * H * H * n * (n + 1.0) / 2.0
}

#[test]
fn a_drawn_mass_and_gain_change_the_push_as_f_over_m_predicts() {
    let m = Models::new();
    let ctx = m.ctx();
    let table = json!({
        "body_mass:block": {"dist": "uniform", "low": 0.5, "high": 2.0},
        "actuator_gain:motor": {"dist": "loguniform", "low": 0.5, "high": 2.0}
    });
    let mut env = envs::make(&ctx, "mjcf", &config(table)).unwrap();
    let mut seen = Vec::new();
    for seed in 0..4 {
        let (info, obs) = run(env.as_mut(), seed, 1.0, 20);
        let s_mass = info_of(env.as_ref(), &info, "randomise/body_mass:block");
        let s_gain = info_of(env.as_ref(), &info, "randomise/actuator_gain:motor");
        assert!((0.5..=2.0).contains(&s_mass) && (0.5..=2.0).contains(&s_gain));
        let model = env.physics_model();
        let block = model.body("block").unwrap();
        assert!((model.body_mass(block) - 2.0 * s_mass).abs() < 1e-6 * s_mass, "the model carries the drawn mass");
        let subtree = model.body_subtreemass()[block.index()];
        assert_eq!(subtree, model.body_mass(block), "mj_setConst recomputed the subtree mass");
        // a = gear × gain × ctrl / m, held from rest.
        let a = 3.0 * s_gain / (2.0 * s_mass);
        let x = f64::from(obs[19][0]);
        let want = euler_distance(a, 20 * FRAME_SKIP);
        assert!((x - want).abs() < 1e-5 * want, "seed {seed}: x {x} m, F/m predicts {want} m");
        seen.push(s_mass);
    }
    seen.dedup();
    assert_eq!(seen.len(), 4, "each episode draws afresh: {seen:?}");
}

#[test]
fn drawn_gravity_and_timestep_change_free_fall_and_the_clock_as_predicted() {
    let m = Models::new();
    let ctx = m.ctx();
    let table = json!({
        "gravity:z": {"dist": "normal", "mean": -9.81, "std": 0.5, "low": -11.0, "high": -8.5, "op": "set"},
        "timestep": {"dist": "uniform", "low": 0.8, "high": 1.25}
    });
    let mut env = envs::make(&ctx, "mjcf", &config(table)).unwrap();
    for seed in 0..3 {
        let (info, obs) = run(env.as_mut(), seed, 0.0, 10);
        let g = info_of(env.as_ref(), &info, "randomise/gravity:z");
        let s = info_of(env.as_ref(), &info, "randomise/timestep");
        assert!((-11.0..=-8.5).contains(&g));
        // The info row carries the draw as f32; the model holds it in full.
        let h = env.physics_model().timestep();
        assert!((h - H * s).abs() < 1e-6 * h, "timestep {h} s, drawn factor {s}");
        let n = f64::from(10 * FRAME_SKIP);
        let fall = f64::from(obs[9][1]);
        let want = g * h * h * n * (n + 1.0) / 2.0;
        assert!((fall - want).abs() < 1e-5 * want.abs(), "seed {seed}: fell {fall} m, ½gt² (Euler) predicts {want} m");
        let t = env.physics_data().time();
        assert!((t - n * h).abs() < 1e-9, "time {t} s after {n} steps of {h} s");
    }
}

#[test]
fn drawn_damping_slows_the_block_as_the_implicit_euler_update_predicts() {
    let m = Models::new();
    let ctx = m.ctx();
    let table = json!({"joint_damping:push": {"dist": "uniform", "low": 1.0, "high": 5.0, "op": "set"}});
    let mut cfg = config(table);
    cfg["reset_noise_scale"] = json!(0.5);
    let mut env = envs::make(&ctx, "mjcf", &cfg).unwrap();
    let (info, obs) = run(env.as_mut(), 11, 0.0, 5);
    let b = info_of(env.as_ref(), &info, "randomise/joint_damping:push");
    // After reset the block moves at the noise's v0; recover it from the first step.
    // MuJoCo's Euler integrates joint damping implicitly: v ← v · m / (m + h b) each step.
    let decay = 2.0 / (2.0 + H * b);
    let v = |k: usize| f64::from(obs[k][2]);
    let per_env_step = decay.powi(FRAME_SKIP as i32);
    for k in 1..5 {
        let ratio = v(k) / v(k - 1);
        assert!((ratio - per_env_step).abs() < 1e-6, "step {k}: v ratio {ratio}, m/(m+hb) predicts {per_env_step}");
    }
}

#[test]
fn the_same_seed_draws_the_same_values_bit_for_bit_and_other_envs_keep_the_nominal_model() {
    let m = Models::new();
    let ctx = m.ctx();
    let table = json!({
        "body_mass": {"dist": "uniform", "low": 0.5, "high": 1.5},
        "geom_friction": {"dist": "loguniform", "low": 0.5, "high": 2.0},
        "obs_noise:qvel": {"dist": "normal", "mean": 0.0, "std": 0.01},
        "action_delay": {"dist": "uniform", "low": 0, "high": 3}
    });
    let mut a = envs::make(&ctx, "mjcf", &config(table.clone())).unwrap();
    let mut b = envs::make(&ctx, "mjcf", &config(table)).unwrap();
    let plain = envs::make(&ctx, "mjcf", &config(json!({}))).unwrap();
    let (ia, oa) = run(a.as_mut(), 5, 0.7, 30);
    let (ib, ob) = run(b.as_mut(), 5, 0.7, 30);
    assert_eq!(ia, ib, "same seed, same draws");
    assert_eq!(oa, ob, "same seed, same trajectory (noise included)");
    let (ic, _) = run(b.as_mut(), 6, 0.7, 30);
    assert_ne!(ia, ic, "another seed draws otherwise");
    let names: Vec<&str> = a.spec().info.iter().map(|i| i.name.as_str()).collect();
    for want in [
        "randomise/body_mass:block",
        "randomise/body_mass:ball",
        "randomise/geom_friction:geom0",
        "randomise/action_delay",
    ] {
        assert!(names.contains(&want), "{want} missing from {names:?}");
    }
    // The draws live in each env's own model copy; the shared model is untouched.
    let block = plain.physics_model().body("block").unwrap();
    assert_eq!(plain.physics_model().body_mass(block), 2.0);
    assert_eq!(ctx.model("sliders.xml").unwrap().body_mass(block), 2.0);
    let mass_b = b.physics_model().body_mass(block);
    assert!((mass_b - 2.0 * info_of(b.as_ref(), &ic, "randomise/body_mass:block")).abs() < 1e-6);
    assert_ne!(a.physics_model().body_mass(block), mass_b);
    // The config reports the table with its ops filled in.
    assert_eq!(a.config_json()["randomise"]["body_mass"]["op"], "scale");
}

#[test]
fn a_delayed_env_applies_each_action_that_many_steps_late() {
    let m = Models::new();
    let ctx = m.ctx();
    let mut delayed =
        envs::make(&ctx, "mjcf", &config(json!({"action_delay": {"dist": "uniform", "low": 2, "high": 2}}))).unwrap();
    let mut direct = envs::make(&ctx, "mjcf", &config(json!({}))).unwrap();
    let spec = delayed.spec().clone();
    let actions: Vec<f32> = (0..12).map(|t| ((t as f32) * 0.9).sin()).collect();
    // With a delay of 2 the env applies a0, a0, a0, a1, a2, …: the first action until the
    // delayed ones arrive.
    let applied: Vec<f32> = (0..12).map(|t: usize| actions[t.saturating_sub(2)]).collect();
    let (mut rng_a, mut rng_b) = (seeded_rng(1), seeded_rng(1));
    let mut obs_a = vec![0.0; spec.observation.size()];
    let mut obs_b = obs_a.clone();
    let mut info_a = vec![0.0; spec.info.len()];
    let mut info_b = vec![0.0; direct.spec().info.len()];
    delayed.reset(&mut rng_a, &mut obs_a, &mut info_a).unwrap();
    direct.reset(&mut rng_b, &mut obs_b, &mut info_b).unwrap();
    assert_eq!(info_of(delayed.as_ref(), &info_a, "randomise/action_delay"), 2.0);
    for t in 0..12 {
        delayed.step(&[actions[t]], &mut rng_a, &mut obs_a, &mut info_a).unwrap();
        direct.step(&[applied[t]], &mut rng_b, &mut obs_b, &mut info_b).unwrap();
        assert_eq!(obs_a, obs_b, "step {t}");
    }
    // A bad action is refused at once, even though it would only act two steps later.
    assert!(delayed.step(&[f32::NAN], &mut rng_a, &mut obs_a, &mut info_a).is_err());
}

#[test]
fn observation_noise_is_drawn_every_step_on_the_named_field_only() {
    let m = Models::new();
    let ctx = m.ctx();
    let mut env =
        envs::make(&ctx, "mjcf", &config(json!({"obs_noise:qvel": {"dist": "normal", "mean": 0.0, "std": 0.01}})))
            .unwrap();
    let spec = env.spec().clone();
    let mut rng = seeded_rng(2);
    let mut obs = vec![0.0; spec.observation.size()];
    let mut info = vec![0.0; spec.info.len()];
    env.reset(&mut rng, &mut obs, &mut info).unwrap();
    let mut errors = Vec::new();
    for _ in 0..400 {
        env.step(&[0.3], &mut rng, &mut obs, &mut info).unwrap();
        let d = env.physics_data();
        for (o, q) in obs[..2].iter().zip(d.qpos()) {
            assert_eq!(*o, *q as f32, "qpos carries no noise");
        }
        errors.extend(obs[2..].iter().zip(d.qvel()).map(|(o, v)| f64::from(*o) - v));
    }
    let n = errors.len() as f64;
    let std = (errors.iter().map(|e| e * e).sum::<f64>() / n).sqrt();
    assert!((std / 0.01 - 1.0).abs() < 0.1, "noise std {std}, drawn with 0.01");
}

#[test]
fn snapshots_keep_the_draws_and_the_delayed_actions() {
    let m = Models::new();
    let ctx = m.ctx();
    let table = json!({
        "body_mass": {"dist": "uniform", "low": 0.5, "high": 1.5},
        "action_delay": {"dist": "uniform", "low": 1, "high": 3},
        "obs_noise": {"dist": "normal", "mean": 0.0, "std": 0.001}
    });
    let mut batch = Batch::new(&ctx, "mjcf", &config(table), 2, BatchOptions::default()).unwrap();
    batch.reset(None, Some(9)).unwrap();
    let actions = |t: usize| vec![(t as f32 * 0.3).sin(), (t as f32 * 0.5).cos()];
    for t in 0..7 {
        batch.step(&actions(t)).unwrap();
    }
    let states = batch.get_states(None).unwrap();
    let mut first = Vec::new();
    for t in 7..15 {
        first.push(batch.step(&actions(t)).unwrap().obs.clone());
    }
    // A new episode draws other masses and delays; restoring brings the saved ones back.
    batch.reset(None, Some(1234)).unwrap();
    let refs: Vec<&[u8]> = states.iter().map(|s| s.as_slice()).collect();
    batch.set_states(None, &refs).unwrap();
    for (k, t) in (7..15).enumerate() {
        assert_eq!(batch.step(&actions(t)).unwrap().obs, first[k], "step {t} after the restore");
    }
}

#[test]
fn bad_tables_are_config_errors_that_name_the_entry() {
    let m = Models::new();
    let ctx = m.ctx();
    let err = |table: Value| match envs::make(&ctx, "mjcf", &config(table)) {
        Ok(_) => panic!("accepted"),
        Err(e) => {
            assert!(matches!(e, ferrogym::Error::InvalidConfig { .. }), "{e:?}");
            e.to_string()
        }
    };
    let u = |low: f64, high: f64| json!({"dist": "uniform", "low": low, "high": high});
    let e = err(json!({"body_mass:wheel": u(0.5, 1.5)}));
    assert!(e.contains("body_mass:wheel") && e.contains("wheel"), "{e}");
    let e = err(json!({"body_mass:block": {"dist": "uniform", "low": -1.0, "high": 1.0, "op": "set"}}));
    assert!(e.contains("must be > 0"), "negative mass: {e}");
    let e = err(json!({"body_mass:block": u(1.5, 0.5)}));
    assert!(e.contains("inverted"), "{e}");
    let e = err(json!({"body_mass": {"dist": "normal", "mean": 1.0, "std": 0.1}}));
    assert!(e.contains("clip them"), "unbounded normal on a mass: {e}");
    let e = err(json!({"joint_damping": {"dist": "uniform", "low": -2.0, "high": 1.0, "op": "add"}}));
    assert!(e.contains("≥ 0"), "{e}");
    let e = err(json!({"action_delay": u(0.0, 500.0)}));
    assert!(e.contains("[0, 100]"), "{e}");
    let e = err(json!({"obs_noise:qacc": {"dist": "normal", "mean": 0.0, "std": 0.1}}));
    assert!(e.contains("qpos, qvel"), "lists the fields: {e}");
    let e = err(json!({"body_mass": u(0.9, 1.1), "body_mass:block": u(0.9, 1.1)}));
    assert!(e.contains("already drawn"), "{e}");
    let e = err(json!({"gravity:w": u(0.9, 1.1)}));
    assert!(e.contains("axes x, y and z"), "{e}");
}

#[test]
fn every_registered_env_takes_a_table_and_lists_it() {
    let ctx = EnvContext::new(common::models_dir());
    for listing in envs::registry::listing(&ctx) {
        assert!(listing.config.iter().any(|f| f.name == "randomise"), "{} does not list randomise", listing.id);
    }
    let table = json!({
        "body_mass": {"dist": "uniform", "low": 0.9, "high": 1.1},
        "obs_noise": {"dist": "normal", "mean": 0.0, "std": 1e-3},
        "action_delay": {"dist": "uniform", "low": 0, "high": 1}
    });
    for entry in envs::registry() {
        let mut env =
            envs::make(&ctx, entry.id, &json!({"randomise": table})).unwrap_or_else(|e| panic!("{}: {e}", entry.id));
        let spec = env.spec().clone();
        let mut rng = seeded_rng(0);
        let mut obs = vec![0.0; spec.observation.size()];
        let mut info = vec![0.0; spec.info.len()];
        env.reset(&mut rng, &mut obs, &mut info).unwrap();
        let drawn = spec.info.iter().filter(|i| i.name.starts_with("randomise/body_mass:")).count();
        assert!(drawn >= 1, "{}: no mass drawn", entry.id);
        for _ in 0..3 {
            let a = vec![0.0; spec.action.size()];
            env.step(&a, &mut rng, &mut obs, &mut info).unwrap();
        }
        assert!(obs.iter().all(|v| v.is_finite()), "{}", entry.id);
    }
}

#[test]
fn the_model_based_controller_of_a_randomised_env_knows_the_nominal_model() {
    use ferrogym::experiment::policy::{make_actor, PolicyChoice};
    let ctx = EnvContext::new(common::models_dir());
    let config =
        json!({"stomach": "glass-box", "randomise": {"body_mass": {"dist": "uniform", "low": 0.9, "high": 1.1}}});
    let env = envs::make(&ctx, "capsule-track-v1", &config).unwrap();
    // The table is the world's: the controller is built from the env's own keys and still steers.
    let mut actor = make_actor(&PolicyChoice::Mpc, env.spec(), &config, 0).unwrap();
    let mut env = env;
    let spec = env.spec().clone();
    let mut rng = seeded_rng(0);
    let mut obs = vec![0.0; spec.observation.size()];
    let mut info = vec![0.0; spec.info.len()];
    env.reset(&mut rng, &mut obs, &mut info).unwrap();
    let mut action = vec![0.0; spec.action.size()];
    for _ in 0..3 {
        actor.act(&obs, &mut action);
        assert!(action.iter().all(|a| a.is_finite()));
        env.step(&action, &mut rng, &mut obs, &mut info).unwrap();
    }
}
