//! Tunes capsule-track-v1's model-predictive yardstick (`--policy mpc`, src/control/capsule_mpc):
//! runs it with changed settings and prints the last 100 motions' errors (the mean along each
//! motion, as the criterion reads them, and at their ends); `VERBOSE=1` prints every step of
//! the first episode: the error, the velocity beside the one the plan predicted, the tilt, the
//! field and the floor's contacts. `PUSH_MN=F` instead holds, open loop, the currents that
//! push the resting capsule across its axis with F mN, and prints its velocity beside the
//! quasi-static model's (the coils' force and gravity along the rest-height slope over the
//! drag; sliding along the axis against μ(mg − F_z)).
//!
//! `PLANNER=shooting` runs the shooting planner over the env's own physics
//! (src/control/capsule_shooting.rs) instead, its settings given as `sim.NAME=value`
//! (horizon, samples, noise, pos_tol_m, ang_tol_rad, current_weight; the linear planner's
//! under their own names).
//!
//! ```sh
//! cargo run --release --example capsule_mpc -- [FLOOR] [MOTION] [EPISODES] [setting=value …] [env.key=value …]
//! cargo run --release --example capsule_mpc -- train-0 translation 10 field_t=0.001
//! ```

use ferrogym::control::capsule_mpc::{CapsuleMpc, CorrectedMpc, MpcSettings, Plant};
use ferrogym::control::capsule_shooting::{CapsuleShooting, ShootingSettings};
use ferrogym::envs::capsule_track::{config_for, CapsuleTrackEnv};
use ferrogym::envs::{Env, EnvContext};
use ferrogym::rng::seeded_rng;

/// Sets one of the controller's settings by name.
fn set(s: &mut MpcSettings, key: &str, v: f64) {
    match key {
        "horizon" => s.horizon = v as usize,
        "field_t" => s.field_t = v,
        "pos_tol_m" => s.pos_tol_m = v,
        "ang_tol_rad" => s.ang_tol_rad = v,
        "field_mag_weight" => s.field_mag_weight = v,
        "slew_weight" => s.slew_weight = v,
        "current_weight" => s.current_weight = v,
        "stick_weight" => s.stick_weight = v,
        "catch_up_s" => s.catch_up_s = v,
        "stick_speed_m_s" => s.stick_speed_m_s = v,
        "speed_weight_s" => s.speed_weight_s = v,
        "max_learned_n" => s.max_learned_n = v,
        "lead_gain" => s.lead_gain = v,
        "observer_gain" => s.observer_gain = v,
        "floor_tilt" => s.floor_tilt = v,
        "iterations" => s.iterations = v as usize,
        "corrections" => s.corrections = v as usize,
        _ => panic!("unknown setting {key}"),
    }
}

/// Sets one of the shooting planner's own settings by name.
fn set_sim(s: &mut ShootingSettings, key: &str, v: f64) {
    match key {
        "horizon" => s.horizon = v as usize,
        "samples" => s.samples = v as usize,
        "noise" => s.noise = v,
        "pos_tol_m" => s.pos_tol_m = v,
        "ang_tol_rad" => s.ang_tol_rad = v,
        "current_weight" => s.current_weight = v,
        "speed_weight_s" => s.speed_weight_s = v,
        "scales" => s.scales = vec![0.5 * v, v, 1.5 * v, 2.0 * v],
        _ => panic!("unknown shooting setting {key}"),
    }
}

/// Open loop: the currents whose force on the magnet at its rest pose is `push_mn` across its
/// axis (horizontal), with a 0.5 mT field along it, commanded and held; prints the capsule's
/// velocity each step beside the quasi-static model's: the coils' force plus gravity along the
/// floor's slope, over the drag (2c across, rolling; c along, sliding against μ(mg − F_z)).
fn push_test(env: &mut CapsuleTrackEnv, rng: &mut ferrogym::rng::EnvRng, push_mn: f64, plant: &Plant) {
    let moment = plant.moment_am2;
    use ferrogym::envs::capsule_track::coils::{Currents, N_COILS};
    use nalgebra::{SMatrix, SVector, Vector3};
    let (p, w) = env.pose();
    let across = Vector3::new(-w[1], w[0], 0.0).normalize();
    let map = env.coils().wrench_map(&p, &(w * moment));
    let mut a = SMatrix::<f64, 6, N_COILS>::zeros();
    for k in 0..N_COILS {
        let unit = Currents::from_fn(|i, _| if i == k { 1.0 } else { 0.0 });
        a.fixed_view_mut::<3, 1>(0, k).copy_from(&(env.coils().field(&p, &unit) / 0.0005));
        a.fixed_view_mut::<3, 1>(3, k).copy_from(&(map.fixed_view::<3, 1>(0, k) / 0.001));
    }
    let mut y = SVector::<f64, 6>::zeros();
    y.fixed_rows_mut::<3>(0).copy_from(&w);
    y.fixed_rows_mut::<3>(3).copy_from(&(across * push_mn));
    let currents = a.pseudo_inverse(1e-9).expect("pseudo-inverse") * y;
    let action: Vec<f32> = currents.iter().map(|i| (i / 5.0) as f32).collect();
    let spec = env.spec().clone();
    let (mut obs, mut info) = (vec![0.0; spec.observation.size()], vec![0.0; spec.info.len()]);
    let params = env.stomach().params.clone();
    let (c, mu, mg) = (params.linear_damping, params.friction, 0.004 * 9.81);
    for t in 0..40 {
        env.step(&action, rng, &mut obs, &mut info).expect("step");
        let ((q, w), (v, _)) = (env.pose(), env.velocity());
        let along = Vector3::new(w[0], w[1], 0.0).normalize();
        let across = Vector3::new(-along[1], along[0], 0.0);
        let (f, _) = env.coils().wrench(&q, &(w * moment), &env.currents());
        let g2 = plant.slope(&q.xy(), &along.xy());
        let grad = Vector3::new(g2[0], g2[1], 0.0);
        let pull = -grad * (mg - f[2]);
        let net_across = (f + pull).dot(&across);
        let net_along = (f + pull).dot(&along);
        let friction = mu * (mg - f[2]);
        let model_along =
            if net_along.abs() > friction { (net_along - friction * net_along.signum()) / c } else { 0.0 };
        println!(
            "t {:4.1} s | across: v {:6.2} model {:6.2} mm/s (coils {:5.2} slope {:5.2} mN) | along: v {:6.2} model {:6.2} mm/s (net {:5.2}, friction {:4.2} mN) | tilt {:5.3}, floor along axis {:5.3}",
            f64::from(t + 1) * 0.2,
            v.dot(&across) * 1e3,
            net_across / (2.0 * c) * 1e3,
            f.dot(&across) * 1e3,
            pull.dot(&across) * 1e3,
            v.dot(&along) * 1e3,
            model_along * 1e3,
            net_along * 1e3,
            friction * 1e3,
            w[2],
            grad.dot(&along),
        );
    }
}

/// Where `h` steps of `changes` (A per step; the last repeated) from the observation's state take
/// the capsule on the physics copy: (the horizontal distance to the desired position `h` steps on,
/// the axis error there (rad)); None when MuJoCo reports an instability.
fn rollout(
    physics: &mut ferrogym::envs::capsule_track::physics::CapsulePhysics,
    obs: &[f32],
    changes: &[ferrogym::envs::capsule_track::coils::Currents],
    h: usize,
) -> Option<(f64, f64)> {
    use ferrogym::envs::capsule_track::physics::CapsuleState;
    use nalgebra::Vector3;
    let state = CapsuleState::from_observation(obs, physics.max_current_a());
    physics.set_state(&state);
    let v3 = |k: usize| Vector3::new(f64::from(obs[k]), f64::from(obs[k + 1]), f64::from(obs[k + 2]));
    let (pd, vd, wd) = (v3(12) * 0.01, v3(15) * 0.01, v3(18).normalize());
    let mut command = state.currents;
    for k in 0..h {
        command += changes[k.min(changes.len() - 1)];
        if !physics.step(&command) {
            return None;
        }
    }
    let (p, w) = physics.pose();
    let target = pd + vd * (0.2 * h as f64);
    Some(((p.xy() - target.xy()).norm(), w.dot(&wd).clamp(-1.0, 1.0).acos()))
}

/// `PROBE=K`: every 5th step of the first episode, the yardstick's plan (its changes rolled out
/// for 5 steps on the physics copy) beside the best of K constant-rate changes drawn inside the
/// slew box (each current's change uniform within ±0.1 A per step, half of them at the box's
/// corners), scored (distance / 3 mm)² + (axis error / 0.05 rad)² at the end of the 1 s.
/// Prints the two and the share of probed steps the draws beat the plan.
fn probe_step(
    physics: &mut ferrogym::envs::capsule_track::physics::CapsulePhysics,
    obs: &[f32],
    plan: &[ferrogym::envs::capsule_track::coils::Currents],
    k: usize,
    rng: &mut ferrogym::rng::EnvRng,
    slew: f64,
) -> Option<((f64, f64), (f64, f64))> {
    use ferrogym::envs::capsule_track::coils::Currents;
    use rand::Rng;
    let score = |e: (f64, f64)| (e.0 / 0.003).powi(2) + (e.1 / 0.05).powi(2);
    let mine = rollout(physics, obs, plan, 5)?;
    let mut best = rollout(physics, obs, &[Currents::zeros()], 5)?;
    for j in 0..k {
        let delta = Currents::from_fn(|_, _| {
            if j % 2 == 0 {
                if rng.gen_bool(0.5) {
                    slew
                } else {
                    -slew
                }
            } else {
                rng.gen_range(-slew..slew)
            }
        });
        if let Some(e) = rollout(physics, obs, &[delta], 5) {
            if score(e) < score(best) {
                best = e;
            }
        }
    }
    Some((mine, best))
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let floor = args.first().map_or("glass-box", String::as_str);
    let motion = args.get(1).map_or("translation", String::as_str);
    let episodes: u64 = args.get(2).map_or(10, |s| s.parse().expect("EPISODES is a whole number"));
    let mut settings = MpcSettings::default();
    let mut sim = ShootingSettings::default();
    let shooting = std::env::var("PLANNER").is_ok_and(|p| p == "shooting");
    let mut value = serde_json::json!({ "stomach": floor, "motion": motion });
    for kv in args.iter().skip(3) {
        let (k, v) = kv.split_once('=').expect("setting=value");
        match k.strip_prefix("env.") {
            Some(k) => {
                let v = serde_json::from_str(v).unwrap_or_else(|_| serde_json::Value::String(v.into()));
                value.as_object_mut().expect("a table").insert(k.into(), v);
            }
            None => match k.strip_prefix("sim.") {
                Some(k) => set_sim(&mut sim, k, v.parse().expect("a number")),
                None => set(&mut settings, k, v.parse().expect("a number")),
            },
        }
    }
    let config = config_for(1, &value).unwrap_or_else(|e| panic!("{e}"));
    let mut env = CapsuleTrackEnv::new(&EnvContext::new("models"), config.clone()).expect("env");
    let spec = env.spec().clone();
    let plant = Plant::new(&config, env.stomach().clone());
    let verbose = std::env::var("VERBOSE").is_ok();
    if verbose {
        println!("{:?}", env.stomach().params);
    }
    let index = |n: &str| spec.info_index(n).expect("capsule-track info");
    let (et, eo, mi) = (index("translational_error_mm"), index("orientational_error_rad"), index("motion_id"));
    let (mut obs, mut info) = (vec![0.0; spec.observation.size()], vec![0.0; spec.info.len()]);
    let mut motions: Vec<Vec<(f64, f64)>> = Vec::new();
    // Where each episode's first motion (from the coils off) is in `motions`.
    let mut firsts: Vec<usize> = Vec::new();
    for ep in 0..episodes {
        let mut rng = seeded_rng(ep);
        env.reset(&mut rng, &mut obs, &mut info).expect("reset");
        let mut mpc = CapsuleMpc::new(plant.clone(), settings.clone());
        sim.linear = settings.clone();
        let mut shooter = shooting.then(|| CapsuleShooting::new(&config, sim.clone()).expect("planner"));
        let mut corrected =
            (settings.corrections > 0).then(|| CorrectedMpc::new(&config, settings.clone()).expect("planner"));
        if let Ok(push) = std::env::var("PUSH_MN") {
            push_test(&mut env, &mut rng, push.parse().expect("PUSH_MN is a number"), &plant);
            continue;
        }
        let mut current: Option<(u32, Vec<(f64, f64)>)> = None;
        firsts.push(motions.len());
        let probe: Option<usize> = std::env::var("PROBE").ok().map(|k| k.parse().expect("PROBE is a whole number"));
        let mut probe_physics =
            probe.map(|_| ferrogym::envs::capsule_track::physics::CapsulePhysics::new(&config).expect("physics"));
        // The probe's own draws, apart from the env's stream.
        let mut probe_rng = seeded_rng(1_000_000 + ep);
        for t in 0..spec.max_episode_steps {
            let next = match (&mut shooter, &mut corrected) {
                (Some(p), _) => p.next_currents(&obs),
                (None, Some(c)) => c.next_currents(&obs),
                (None, None) => mpc.next_currents(&obs),
            };
            let predicted = mpc.predicted_velocity().unwrap_or_default();
            if let (Some(k), Some(ph), Some(c), 0, 0) = (probe, probe_physics.as_mut(), corrected.as_ref(), ep, t % 5) {
                let slew = config.slew_rate_a_s / config.control_hz;
                if let Some((mine, best)) = probe_step(ph, &obs, &c.planned_changes(), k, &mut probe_rng, slew) {
                    println!(
                        "probe t {:5.1} s: plan ends {:6.2} mm / {:5.3} rad from the desired pose; best of {k} draws {:6.2} mm / {:5.3} rad",
                        f64::from(t) * spec.control_period_s, mine.0 * 1e3, mine.1, best.0 * 1e3, best.1
                    );
                }
            }
            let action: Vec<f32> = next.iter().map(|i| (i / config.max_current_a) as f32).collect();
            let out = env.step(&action, &mut rng, &mut obs, &mut info).expect("step");
            let (id, e) = (info[mi] as u32, (f64::from(info[et]), f64::from(info[eo])));
            if verbose && ep == 0 {
                let ((p, w), (pd, wd), (v, _)) = (env.pose(), env.desired(), env.velocity());
                let b = env.coils().field(&p, &env.currents());
                let d = env.physics_data();
                let contacts: Vec<_> = d.contacts().collect();
                let steepest = contacts.iter().map(|c| c.normal[2].abs()).fold(1.0, f64::min);
                let deepest = contacts.iter().map(|c| -c.dist).fold(0.0, f64::max);
                println!(
                    "t {:5.1} motion {id:3} err {:6.2} mm {:5.3} rad | p−p′ ({:6.2},{:6.2},{:6.2}) mm v ({:6.2},{:6.2}) \
                     predicted ({:6.2},{:6.2}) mm/s \
                     tilt {:6.3} want {:6.3} |B| {:4.2} mT |I|max {:4.2} A | {} contacts, steepest normal n_z {:5.3}, deepest {:5.3} mm",
                    f64::from(t + 1) * spec.control_period_s,
                    e.0,
                    e.1,
                    (p - pd)[0] * 1e3,
                    (p - pd)[1] * 1e3,
                    (p - pd)[2] * 1e3,
                    v[0] * 1e3,
                    v[1] * 1e3,
                    predicted[0] * 1e3,
                    predicted[1] * 1e3,
                    w[2].asin(),
                    wd[2].asin(),
                    b.norm() * 1e3,
                    env.currents().amax(),
                    contacts.len(),
                    steepest,
                    deepest * 1e3,
                );
            }
            match &mut current {
                Some((cid, m)) if *cid == id => m.push(e),
                _ => {
                    motions.extend(current.take().map(|(_, m)| m));
                    current = Some((id, vec![e]));
                }
            }
            if out.terminated || out.truncated {
                break;
            }
        }
        motions.extend(current.take().map(|(_, m)| m));
    }
    let report = |label: &str, all: &[Vec<(f64, f64)>]| {
        let tail = &all[all.len().saturating_sub(100)..];
        // Mean over the motions of their mean (`along`) or last (`!along`) error `k` (0: mm, 1: rad).
        let mean = |k: usize, along: bool| {
            let pick = |s: &(f64, f64)| if k == 0 { s.0 } else { s.1 };
            let per = |m: &Vec<(f64, f64)>| {
                if along {
                    m.iter().map(pick).sum::<f64>() / m.len() as f64
                } else {
                    m.last().map_or(0.0, pick)
                }
            };
            tail.iter().map(per).sum::<f64>() / tail.len().max(1) as f64
        };
        println!(
            "{floor} {motion}: last {} motions{label}: {:.2} mm / {:.4} rad along them, {:.2} mm / {:.4} rad at their ends",
            tail.len(),
            mean(0, true),
            mean(1, true),
            mean(0, false),
            mean(1, false)
        );
    };
    // Each episode's first motion starts from the coils off (the env's reset): the same figures
    // without them show what the start-up costs.
    let later: Vec<Vec<(f64, f64)>> =
        motions.iter().enumerate().filter(|(i, _)| !firsts.contains(i)).map(|(_, m)| m.clone()).collect();
    report(" but each episode's first", &later);
    report("", &motions);
}
