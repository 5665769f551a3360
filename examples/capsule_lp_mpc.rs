//! Tunes and probes `--policy lp-mpc` (`ferrogym::control::capsule_lp_mpc`), the
//! receding-horizon controller on the tracking bound's linear programme, on capsule-track-v1:
//! `EPISODES` episodes seeded `SEED`, `SEED` + 1, … (default 0), any of its settings by name,
//! and the last 100 motions' errors along them and at their ends. `VERBOSE=1` prints, each step
//! of the first episode, the commanded field's strength and its angle to the desired axis
//! beside the capsule's axis.
//!
//! ```sh
//! [SEED=K] cargo run --release --example capsule_lp_mpc -- [FLOOR] [MOTION] [EPISODES] [horizon=15] [cone=0.01] [field_min=1.5e-4] [checks=0] [env.key=value …]
//! ```

use ferrogym::control::capsule_lp_mpc::{CapsuleLpMpc, LpMpcSettings};
use ferrogym::control::capsule_mpc::Plant;
use ferrogym::envs::capsule_track::physics::CapsulePhysics;
use ferrogym::envs::capsule_track::{config_for, CapsuleTrackEnv};
use ferrogym::envs::{Env, EnvContext};
use ferrogym::rng::seeded_rng;
use nalgebra::Vector3;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let floor = args.first().map_or("glass-box", String::as_str);
    let motion = args.get(1).map_or("rotation", String::as_str);
    let episodes: u64 = args.get(2).map_or(2, |s| s.parse().expect("EPISODES is a whole number"));
    let mut settings = LpMpcSettings::default();
    let mut value = serde_json::json!({ "stomach": floor, "motion": motion });
    for kv in args.iter().skip(3) {
        let (k, v) = kv.split_once('=').expect("setting=value");
        if let Some(k) = k.strip_prefix("env.") {
            let v = serde_json::from_str(v).unwrap_or_else(|_| serde_json::Value::String(v.into()));
            value.as_object_mut().expect("a table").insert(k.into(), v);
            continue;
        }
        let x: f64 = v.parse().expect("a number");
        settings.set(k, x).unwrap_or_else(|e| panic!("{e}"));
    }
    let config = config_for(1, &value).unwrap_or_else(|e| panic!("{e}"));
    let mut env = CapsuleTrackEnv::new(&EnvContext::new("models"), config.clone()).expect("env");
    let spec = env.spec().clone();
    let plant = Plant::new(&config, env.stomach().clone());
    let mut physics = CapsulePhysics::new(&config).expect("physics copy");
    let index = |n: &str| spec.info_index(n).expect("capsule-track info");
    let (et, eo, mi) = (index("translational_error_mm"), index("orientational_error_rad"), index("motion_id"));
    let (mut obs, mut info) = (vec![0.0; spec.observation.size()], vec![0.0; spec.info.len()]);
    let mut motions: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut fails = 0;
    // `SEED=K`: episodes seeded K, K + 1, … (default 0).
    let first_seed: u64 = std::env::var("SEED").map_or(0, |s| s.parse().expect("SEED is a whole number"));
    let started = std::time::Instant::now();
    for ep in 0..episodes {
        let mut rng = seeded_rng(first_seed + ep);
        env.reset(&mut rng, &mut obs, &mut info).expect("reset");
        let mut ctl = CapsuleLpMpc::new(plant.clone(), settings.clone());
        let mut current: Option<(u32, Vec<(f64, f64)>)> = None;
        for _ in 0..spec.max_episode_steps {
            let next = ctl.checked_currents(&obs, &mut physics);
            if std::env::var("VERBOSE").is_ok() && ep == 0 {
                // The commanded field against the desired axis, and the capsule's axis.
                let (p, w) = env.pose();
                let b = env.coils().field(&p, &next);
                let (_, wd) = env.desired();
                let ang =
                    |a: &Vector3<f64>, b: &Vector3<f64>| a.normalize().dot(&b.normalize()).clamp(-1.0, 1.0).acos();
                println!(
                    "|B| {:.3} mT, B to desired axis {:.3} rad, capsule axis to desired {:.3} rad, to B {:.3} rad",
                    b.norm() * 1e3,
                    ang(&b, &wd),
                    ang(&w, &wd),
                    ang(&w, &b)
                );
            }
            let action: Vec<f32> = next.iter().map(|i| (i / config.max_current_a) as f32).collect();
            let out = env.step(&action, &mut rng, &mut obs, &mut info).expect("step");
            let (id, e) = (info[mi] as u32, (f64::from(info[et]), f64::from(info[eo])));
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
        fails += ctl.fails;
    }
    let tail = &motions[motions.len().saturating_sub(100)..];
    type Motion = Vec<(f64, f64)>;
    let mean = |f: &dyn Fn(&Motion) -> f64| tail.iter().map(f).sum::<f64>() / tail.len().max(1) as f64;
    let along = |k: usize| {
        move |m: &Vec<(f64, f64)>| m.iter().map(|s| if k == 0 { s.0 } else { s.1 }).sum::<f64>() / m.len() as f64
    };
    let end = |k: usize| move |m: &Motion| m.last().map_or(0.0, |s| if k == 0 { s.0 } else { s.1 });
    println!(
        "{floor} {motion}: last {} motions: {:.2} mm / {:.4} rad along them, {:.2} mm / {:.4} rad at their ends ({fails} unsolved steps, {:.0} s)",
        tail.len(),
        mean(&along(0)),
        mean(&along(1)),
        mean(&end(0)),
        mean(&end(1)),
        started.elapsed().as_secs_f64()
    );
}
