//! Tunes capsule-track-v1's model-predictive yardstick (`--policy mpc`, src/control/capsule_mpc):
//! runs it with changed settings and prints the last 100 motions' errors (the mean along each
//! motion, as the criterion reads them, and at their ends); `VERBOSE=1` prints every step of
//! the first episode: the error, the velocity beside the one the plan predicted, the tilt, the
//! field and the floor's contacts.
//!
//! ```sh
//! cargo run --release --example capsule_mpc -- [FLOOR] [MOTION] [EPISODES] [setting=value …] [env.key=value …]
//! cargo run --release --example capsule_mpc -- train-0 translation 10 field_t=0.001
//! ```

use ferrogym::control::capsule_mpc::{CapsuleMpc, MpcSettings, Plant};
use ferrogym::envs::capsule_track::{CapsuleTrackConfig, CapsuleTrackEnv};
use ferrogym::envs::{parse_config, Env, EnvContext};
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
        _ => panic!("unknown setting {key}"),
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let floor = args.first().map_or("glass-box", String::as_str);
    let motion = args.get(1).map_or("translation", String::as_str);
    let episodes: u64 = args.get(2).map_or(10, |s| s.parse().expect("EPISODES is a whole number"));
    let mut settings = MpcSettings::default();
    let mut value = serde_json::json!({ "stomach": floor, "motion": motion });
    for kv in args.iter().skip(3) {
        let (k, v) = kv.split_once('=').expect("setting=value");
        match k.strip_prefix("env.") {
            Some(k) => {
                let v = serde_json::from_str(v).unwrap_or_else(|_| serde_json::Value::String(v.into()));
                value.as_object_mut().expect("a table").insert(k.into(), v);
            }
            None => set(&mut settings, k, v.parse().expect("a number")),
        }
    }
    // capsule-track-v1's defaults under the fields given, as its registry entry merges them.
    let mut merged = serde_json::json!({
        "version": 1, "glass_friction": 0.02, "magnet_moment_am2": 0.30, "magnet_mass_g": 2.12,
        "motion_min_s": 5.0, "motion_max_s": 10.0, "rotation_axes": "heading",
    });
    merged.as_object_mut().expect("a table").extend(value.as_object().expect("a table").clone());
    let config: CapsuleTrackConfig = parse_config("capsule-track-v1", &merged).unwrap_or_else(|e| panic!("{e}"));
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
    for ep in 0..episodes {
        let mut rng = seeded_rng(ep);
        env.reset(&mut rng, &mut obs, &mut info).expect("reset");
        let mut mpc = CapsuleMpc::new(plant.clone(), settings.clone());
        let mut current: Option<(u32, Vec<(f64, f64)>)> = None;
        for t in 0..spec.max_episode_steps {
            let next = mpc.next_currents(&obs);
            let predicted = mpc.predicted_velocity().unwrap_or_default();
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
                     tilt {:6.3} want {:6.3} |B| {:4.2} mT | {} contacts, steepest normal n_z {:5.3}, deepest {:5.3} mm",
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
    let tail = &motions[motions.len().saturating_sub(100)..];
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
        tail.iter().map(per).sum::<f64>() / tail.len() as f64
    };
    let (along, end) = (|k| mean(k, true), |k| mean(k, false));
    println!(
        "{floor} {motion}: last {} motions: {:.2} mm / {:.4} rad along them, {:.2} mm / {:.4} rad at their ends",
        tail.len(),
        along(0),
        along(1),
        end(0),
        end(1)
    );
}
