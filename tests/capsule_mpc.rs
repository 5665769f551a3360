//! capsule-track's model-predictive yardstick (`--policy mpc`, issue 33 part 2): it steers the
//! capsule along glass-box translations far closer than the coils off do, through the same
//! `make_actor` that eval, rollout and track use; other envs refuse it by name.

use ferrogym::batch::{AutoresetMode, Batch, BatchOptions};
use ferrogym::envs::EnvContext;
use ferrogym::experiment::policy::{make_actor, PolicyChoice};
use serde_json::json;

/// Mean translational error (mm) over the second half of one 30 s glass-box translation episode.
fn mean_error_mm(choice: &PolicyChoice) -> f64 {
    let config = json!({ "stomach": "glass-box", "motion": "translation", "episode_s": 30.0 });
    let options = BatchOptions { threads: 1, autoreset: AutoresetMode::NextStep };
    let mut batch = Batch::new(&EnvContext::new("models"), "capsule-track-v1", &config, 1, options).unwrap();
    let spec = batch.spec().clone();
    let et = spec.info_index("translational_error_mm").unwrap();
    let mut actor = make_actor(choice, &spec, &config, 7).unwrap();
    let mut obs = batch.reset(None, Some(3)).unwrap().obs.clone();
    let mut actions = vec![0.0f32; spec.action.size()];
    let (mut sum, mut n) = (0.0, 0);
    for t in 0..spec.max_episode_steps {
        actor.act(&obs, &mut actions);
        assert!(actions.iter().all(|a| a.is_finite() && a.abs() <= 1.0), "{actions:?}");
        let out = batch.step(&actions).unwrap();
        if t >= spec.max_episode_steps / 2 {
            sum += f64::from(out.info[et]);
            n += 1;
        }
        obs = out.obs.clone();
    }
    sum / f64::from(n)
}

#[test]
fn the_yardstick_tracks_glass_box_translations_far_closer_than_the_coils_off() {
    let (mpc, off) = (mean_error_mm(&PolicyChoice::Mpc), mean_error_mm(&PolicyChoice::Zero));
    eprintln!("glass-box translations, second half of 30 s: mpc {mpc:.2} mm, coils off {off:.2} mm");
    // Measured for this episode: 4.1 mm against 18.5 mm (the yardstick table's glass-box
    // translations: 3.3 against 14.1). A controller with a broken coil model, force sign or
    // slew bound does not get within half of the coils off.
    assert!(mpc < 0.5 * off, "mpc {mpc:.2} mm, coils off {off:.2} mm");
}

#[test]
fn envs_without_a_model_based_controller_refuse_mpc_by_name() {
    let options = BatchOptions { threads: 1, autoreset: AutoresetMode::NextStep };
    let batch = Batch::new(&EnvContext::new("models"), "servicer-sync", &json!({}), 1, options).unwrap();
    let err = make_actor(&PolicyChoice::Mpc, batch.spec(), &json!({}), 0).err().expect("servicer has no mpc");
    let text = err.to_string();
    assert!(
        text.contains("servicer-sync has no model-based controller") && text.contains("capsule-track-v1"),
        "{text}"
    );
}
