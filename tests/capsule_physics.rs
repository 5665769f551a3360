//! capsule-track's physics copy (`CapsulePhysics`, what the shooting planner of issue 33 plans
//! on): set to the state an observation row shows and stepped with the same command, it lands
//! where the env does, on the glass box and on a stomach, over many steps of random currents.

use ferrogym::envs::capsule_track::coils::{Currents, N_COILS};
use ferrogym::envs::capsule_track::physics::{CapsulePhysics, CapsuleState};
use ferrogym::envs::capsule_track::{config_for, CapsuleTrackEnv};
use ferrogym::envs::{Env, EnvContext};
use ferrogym::rng::seeded_rng;
use rand::Rng;
use serde_json::json;

/// The largest gap (m, rad) between the env's pose after each step and the copy's, started
/// from the observation before it, over `steps` steps of random commands.
fn largest_gap(floor: &str, steps: usize) -> (f64, f64) {
    let config = config_for(1, &json!({ "stomach": floor, "motion": "combined" })).unwrap();
    let mut env = CapsuleTrackEnv::new(&EnvContext::new("models"), config.clone()).unwrap();
    let mut copy = CapsulePhysics::new(&config).unwrap();
    let spec = env.spec().clone();
    let mut rng = seeded_rng(11);
    let (mut obs, mut info) = (vec![0.0; spec.observation.size()], vec![0.0; spec.info.len()]);
    env.reset(&mut rng, &mut obs, &mut info).unwrap();
    let mut pick = seeded_rng(5);
    let (mut gap_p, mut gap_w) = (0.0f64, 0.0f64);
    let mut command = Currents::zeros();
    for _ in 0..steps {
        // Commands that wander within ±2 A: strong enough to slide and turn the capsule.
        command = Currents::from_fn(|q, _| (command[q] + pick.gen_range(-0.3..0.3)).clamp(-2.0, 2.0));
        copy.set_state(&CapsuleState::from_observation(&obs, config.max_current_a));
        assert!(copy.step(&command), "the copy stays stable");
        let action: Vec<f32> = (0..N_COILS).map(|q| (command[q] / config.max_current_a) as f32).collect();
        let out = env.step(&action, &mut rng, &mut obs, &mut info).unwrap();
        assert!(out.end.is_none() || out.truncated, "{:?}", out.end);
        let ((p, w), (q, u)) = (env.pose(), copy.pose());
        gap_p = gap_p.max((p - q).norm());
        gap_w = gap_w.max((w - u).norm());
        assert!((env.currents() - copy.currents()).norm() < 1e-5, "the same slew-limited currents");
    }
    (gap_p, gap_w)
}

#[test]
fn the_copy_lands_where_the_env_does_in_the_glass_box_and_on_a_stomach() {
    for floor in ["glass-box", "train-1"] {
        let (p, w) = largest_gap(floor, 150);
        eprintln!("{floor}: largest gap over 150 steps {:.4} mm, {:.5} rad", p * 1e3, w);
        // The copy starts each step from the observation (f32, no roll, no solver warm start);
        // a copy with a wrong drag, moment, slew or angular-velocity frame is off by
        // millimetres and tenths of a radian within a few steps.
        assert!(p < 1e-4 && w < 2e-3, "{floor}: {:.4} mm, {w:.5} rad", p * 1e3);
    }
}
