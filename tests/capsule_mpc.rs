//! capsule-track's model-predictive yardstick (`--policy mpc`, issue 33 part 2): it steers the
//! capsule along glass-box translations far closer than the coils off do, through the same
//! `make_actor` that eval, rollout and track use, and closer with its plan checked on the env's
//! own physics than without; `--policy lp-mpc`, the receding-horizon linear programme, holds
//! the axis through glass-box rotations; other envs refuse both by name.

use ferrogym::batch::{AutoresetMode, Batch, BatchOptions};
use ferrogym::control::capsule_mpc::{MpcPolicy, MpcSettings};
use ferrogym::envs::capsule_track::config_for;
use ferrogym::envs::EnvContext;
use ferrogym::eval::Actor;
use ferrogym::experiment::policy::{make_actor, PolicyChoice};
use serde_json::json;

/// The episode's config: glass-box translations, 30 s.
fn config() -> serde_json::Value {
    config_of("translation")
}

/// Glass-box motions of one type, 30 s.
fn config_of(motion: &str) -> serde_json::Value {
    json!({ "stomach": "glass-box", "motion": motion, "episode_s": 30.0 })
}

/// Mean translational error (mm) over the second half of one 30 s glass-box translation episode.
fn mean_error_mm(choice: &PolicyChoice) -> f64 {
    mean_errors(choice, "translation").0
}

/// Mean translational (mm) and orientational (rad) errors over the second half of one 30 s
/// glass-box episode of `motion`s.
fn mean_errors(choice: &PolicyChoice, motion: &str) -> (f64, f64) {
    let config = config_of(motion);
    let spec =
        Batch::new(&EnvContext::new("models"), "capsule-track-v1", &config, 1, options()).unwrap().spec().clone();
    errors_of(make_actor(choice, &spec, &config, 7).unwrap(), &config)
}

fn options() -> BatchOptions {
    BatchOptions { threads: 1, autoreset: AutoresetMode::NextStep }
}

/// The translational one for `actor` on glass-box translations.
fn mean_error_mm_of(actor: Box<dyn Actor>) -> f64 {
    errors_of(actor, &config()).0
}

/// Both for `actor` on envs of `config`.
fn errors_of(mut actor: Box<dyn Actor>, config: &serde_json::Value) -> (f64, f64) {
    let mut batch = Batch::new(&EnvContext::new("models"), "capsule-track-v1", config, 1, options()).unwrap();
    let spec = batch.spec().clone();
    let et = spec.info_index("translational_error_mm").unwrap();
    let eo = spec.info_index("orientational_error_rad").unwrap();
    let mut obs = batch.reset(None, Some(3)).unwrap().obs.clone();
    let mut actions = vec![0.0f32; spec.action.size()];
    let (mut sum, mut sum_rad, mut n) = (0.0, 0.0, 0);
    for t in 0..spec.max_episode_steps {
        actor.act(&obs, &mut actions);
        assert!(actions.iter().all(|a| a.is_finite() && a.abs() <= 1.0), "{actions:?}");
        let out = batch.step(&actions).unwrap();
        if t >= spec.max_episode_steps / 2 {
            sum += f64::from(out.info[et]);
            sum_rad += f64::from(out.info[eo]);
            n += 1;
        }
        obs = out.obs.clone();
    }
    (sum / f64::from(n), sum_rad / f64::from(n))
}

#[test]
fn the_yardstick_tracks_glass_box_translations_far_closer_than_the_coils_off() {
    let (mpc, off) = (mean_error_mm(&PolicyChoice::Mpc), mean_error_mm(&PolicyChoice::Zero));
    eprintln!("glass-box translations, second half of 30 s: mpc {mpc:.2} mm, coils off {off:.2} mm");
    // Measured for this episode: 2.4 mm against 18.5 mm (the yardstick table's glass-box
    // translations: 2.5 against 14.1). A controller with a broken coil model, force sign or
    // slew bound does not get within half of the coils off.
    assert!(mpc < 0.5 * off, "mpc {mpc:.2} mm, coils off {off:.2} mm");
}

#[test]
fn checking_the_plan_on_the_envs_own_physics_tracks_closer_than_the_linear_plan_alone() {
    let v1 = config_for(1, &config()).unwrap();
    let linear = MpcSettings { corrections: 0, ..MpcSettings::default() };
    let alone = mean_error_mm_of(Box::new(MpcPolicy::new(&v1, linear).unwrap()));
    let checked = mean_error_mm_of(Box::new(MpcPolicy::new(&v1, MpcSettings::default()).unwrap()));
    eprintln!("glass-box translations, second half of 30 s: linear plan alone {alone:.2} mm, checked {checked:.2} mm");
    // Measured: 4.1 against 2.4 mm. A physics copy that lands elsewhere than the env (a wrong
    // drag, moment or velocity frame) feeds the plan a wrong disturbance and loses that gain.
    assert!(checked < 0.8 * alone, "checked {checked:.2} mm, alone {alone:.2} mm");
}

#[test]
fn the_receding_horizon_programme_turns_the_capsule_in_place_through_glass_box_rotations() {
    let (lp, off) = (mean_errors(&PolicyChoice::LpMpc, "rotation"), mean_errors(&PolicyChoice::Zero, "rotation"));
    eprintln!(
        "glass-box rotations, second half of 30 s: lp-mpc {:.2} mm / {:.3} rad, coils off {:.2} mm / {:.3} rad",
        lp.0, lp.1, off.0, off.1
    );
    // The coils off leave the capsule in place and its axis behind (≈ 1.2 rad in the yardstick
    // table); lp-mpc's table entry is ≈ 3 mm / 0.04 rad. A wrong field map or sign turns the
    // capsule the wrong way; a wrong force map or drag lets it wander off.
    assert!(lp.1 < 0.1 * off.1, "lp-mpc axis {:.3} rad, coils off {:.3} rad", lp.1, off.1);
    assert!(lp.0 < 8.0, "lp-mpc wandered {:.2} mm from a capsule that is only to turn", lp.0);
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
    let err = make_actor(&PolicyChoice::LpMpc, batch.spec(), &json!({}), 0).err().expect("nor lp-mpc");
    assert!(err.to_string().contains("`--policy lp-mpc` is offered by capsule-track, capsule-track-v1"), "{err}");
}
