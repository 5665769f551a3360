//! How the controllers' model rests the capsule on a stomach's relief (`RestModel`), checked on
//! MuJoCo: dropped coils-off at poses an env resets to, the capsule settles at the height and
//! tilt the swept model (its whole body, rounded ends included, on the triangulated
//! heightfield) gives, and the swept model's pull predicts the slide of one control step
//! closer than the bottom line's.

use ferrogym::control::capsule_mpc::{Plant, RestModel};
use ferrogym::envs::capsule_track::coils::Currents;
use ferrogym::envs::capsule_track::physics::{CapsulePhysics, CapsuleState};
use ferrogym::envs::capsule_track::stomach::WORKSPACE_Z_M;
use ferrogym::envs::capsule_track::{config_for, CapsuleTrackEnv, CAPSULE_MASS_KG, CAPSULE_RADIUS_M};
use ferrogym::envs::{Env, EnvContext};
use ferrogym::rng::seeded_rng;
use nalgebra::{Vector2, Vector3};
use serde_json::json;

/// Per pose: the settled capsule's (tilt, height) gap to the swept chord at its final pose, and
/// the distance (m) its middle slid over one coils-off step beside the distance each model's
/// pull, integrated over the step, predicts ([swept, bottom line]).
fn settle(floor: &str, poses: u64) -> Vec<(f64, f64, f64, [f64; 2])> {
    let config = config_for(1, &json!({ "stomach": floor, "motion": "translation" })).unwrap();
    let mut env = CapsuleTrackEnv::new(&EnvContext::new("models"), config.clone()).unwrap();
    let mut physics = CapsulePhysics::new(&config).unwrap();
    let line = Plant::new(&config, physics.stomach().clone());
    let swept = Plant { rest: RestModel::Swept, ..line.clone() };
    let spec = env.spec().clone();
    let (mut obs, mut info) = (vec![0.0; spec.observation.size()], vec![0.0; spec.info.len()]);
    let dt = 1.0 / config.control_hz;
    (0..poses)
        .map(|k| {
            env.reset(&mut seeded_rng(k), &mut obs, &mut info).unwrap();
            let (p, w) = env.pose();
            let along = w.xy().normalize();
            let z = line.rest_height(&p.xy(), &along).max(swept.rest_height(&p.xy(), &along));
            physics.set_state(&CapsuleState {
                p: Vector3::new(p[0], p[1], WORKSPACE_Z_M + z + CAPSULE_RADIUS_M + 5e-5),
                w: Vector3::new(along[0], along[1], 0.0),
                v: Vector3::zeros(),
                omega: Vector3::zeros(),
                currents: Currents::zeros(),
            });
            assert!(physics.step(&Currents::zeros()));
            let (q, u) = physics.pose();
            let chord = swept.rest_chord(&q.xy(), &u.xy().normalize());
            let tilt_gap = u[2] / u.xy().norm() - chord.slope;
            let height_gap = q[2] - WORKSPACE_Z_M - CAPSULE_RADIUS_M - chord.height;
            let slid = (q.xy() - p.xy()).norm();
            let predicted = [&swept, &line].map(|pl| (slide(pl, &p.xy(), &along, dt) - (q.xy() - p.xy())).norm());
            (tilt_gap, height_gap, slid, predicted)
        })
        .collect()
}

/// The model's displacement (m) over `dt` from rest: first order along the axis (drag c, mass
/// m, sliding friction) and across it (drag 2c, inertia 1.5 m), the pull −m g ∇(rest height)
/// taken where the capsule is, 40 substeps.
fn slide(plant: &Plant, xy: &Vector2<f64>, along: &Vector2<f64>, dt: f64) -> Vector2<f64> {
    let (m, g) = (CAPSULE_MASS_KG, 9.81);
    let (c, mu) = (plant.stomach.params.linear_damping, plant.stomach.params.friction);
    let across = Vector2::new(-along[1], along[0]);
    let (mut q, mut va, mut vc) = (*xy, 0.0f64, 0.0f64);
    let h = dt / 40.0;
    for _ in 0..40 {
        let pull = -plant.slope(&q, along) * m * g;
        let (pa, pc) = (pull.dot(along), pull.dot(&across));
        let fric = if va.abs() > 1e-5 { mu * m * g * va.signum() } else { pa.clamp(-mu * m * g, mu * m * g) };
        let ss_a = (pa - fric) / c;
        let mut va_new = ss_a + (va - ss_a) * (-h * c / m).exp();
        if va != 0.0 && va_new * va < 0.0 {
            va_new = 0.0;
        }
        let ss_c = pc / (2.0 * c);
        let vc_new = ss_c + (vc - ss_c) * (-h * 2.0 * c / (1.5 * m)).exp();
        q += (along * (va + va_new) + across * (vc + vc_new)) * (0.5 * h);
        (va, vc) = (va_new, vc_new);
    }
    q - xy
}

fn quantile(mut x: Vec<f64>, q: f64) -> f64 {
    x.sort_by(f64::total_cmp);
    x[((x.len() - 1) as f64 * q).round() as usize]
}

#[test]
fn the_settled_capsule_lies_on_the_swept_chord_and_slides_as_its_pull_predicts() {
    let rows = settle("train-1", 40);
    let tilt = quantile(rows.iter().map(|r| r.0.abs()).collect(), 0.9);
    let height = quantile(rows.iter().map(|r| r.1.abs()).collect(), 0.9);
    let rms = |k: usize| (rows.iter().map(|r| r.3[k].powi(2)).sum::<f64>() / rows.len() as f64).sqrt();
    let moved = (rows.iter().map(|r| r.2.powi(2)).sum::<f64>() / rows.len() as f64).sqrt();
    let (swept, line) = (rms(0), rms(1));
    eprintln!(
        "train-1, 40 poses: 90th percentile gaps to the swept chord {tilt:.4} (tilt) and {:.3} mm; slide {:.2} mm rms, \
         prediction errors swept {:.2} mm, bottom line {:.2} mm",
        height * 1e3,
        moved * 1e3,
        swept * 1e3,
        line * 1e3
    );
    // Measured: tilt within 0.01, height within 0.1 mm; slide errors 1.8 against 3.1 mm of a
    // 4.9 mm slide (examples/capsule_contact_check.rs over 200 poses). Ends taken at the full
    // radius fail it (tilt gap 0.039, height 0.33 mm, slide error 2.87 mm: checked).
    assert!(tilt < 0.02, "tilt gap {tilt:.4}");
    assert!(height < 2e-4, "height gap {:.3} mm", height * 1e3);
    assert!(swept < 0.8 * line && swept < 0.5 * moved, "swept {swept:.4}, line {line:.4}, moved {moved:.4}");
}

/// The median gap, over a 30 s coils-off episode of train-1 translations (every 5th step),
/// between the desired axis's tilt and the tilt a capsule settles at on MuJoCo when set down on
/// the desired axis at the desired position, under `desired_tilt`.
fn desired_tilt_gap(desired_tilt: &str) -> f64 {
    let value =
        json!({ "stomach": "train-1", "motion": "translation", "episode_s": 30.0, "desired_tilt": desired_tilt });
    // The copy settles the capsule over one 0.05 s step, too short for it to slide far.
    let settle = config_for(1, &json!({ "stomach": "train-1", "control_hz": 20.0 })).unwrap();
    let config = config_for(1, &value).unwrap();
    let mut env = CapsuleTrackEnv::new(&EnvContext::new("models"), config.clone()).unwrap();
    let mut physics = CapsulePhysics::new(&settle).unwrap();
    let spec = env.spec().clone();
    let (mut obs, mut info) = (vec![0.0; spec.observation.size()], vec![0.0; spec.info.len()]);
    let mut rng = seeded_rng(4);
    env.reset(&mut rng, &mut obs, &mut info).unwrap();
    let zeros = vec![0.0f32; spec.action.size()];
    let mut gaps = Vec::new();
    for k in 0..spec.max_episode_steps {
        if k % 5 == 0 {
            let (p, w) = env.desired();
            let z = physics.stomach().swept_rest(&p.xy(), &w.xy().normalize()).height;
            physics.set_state(&CapsuleState {
                p: Vector3::new(p[0], p[1], WORKSPACE_Z_M + z + CAPSULE_RADIUS_M + 5e-5),
                w,
                v: Vector3::zeros(),
                omega: Vector3::zeros(),
                currents: Currents::zeros(),
            });
            assert!(physics.step(&Currents::zeros()));
            let (_, u) = physics.pose();
            gaps.push((u[2] / u.xy().norm() - w[2] / w.xy().norm()).abs());
        }
        let out = env.step(&zeros, &mut rng, &mut obs, &mut info).unwrap();
        if out.terminated || out.truncated {
            break;
        }
    }
    quantile(gaps, 0.5)
}

#[test]
fn under_desired_tilt_floor_the_desired_axis_lies_as_a_capsule_set_down_there_does() {
    let (floor, start) = (desired_tilt_gap("floor"), desired_tilt_gap("start"));
    eprintln!("train-1 translations, median tilt gap to a capsule set down at the desired pose: floor {floor:.4}, start {start:.4}");
    // Measured: 0.003 under "floor", 0.020 under "start" (the tilt the motion began with, which
    // the floor's drifts from along the path).
    assert!(floor < 0.008, "floor {floor:.4}");
    assert!(start > 3.0 * floor, "start {start:.4}, floor {floor:.4}");
}
