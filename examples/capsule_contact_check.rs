//! How well the controllers' quasi-static floor model predicts the capsule's motion on
//! MuJoCo's floor (issue 33 part 2): from poses an env resets to, coils off, the capsule is set
//! at rest on the floor and simulated for one control step on the env's own physics; the
//! horizontal velocity and displacement it ends at are set beside the model's — gravity's pull
//! along the slope of the capsule's rest height, sliding friction against it, drag 2c across
//! the axis and c along it, integrated over the step with the pull taken where the capsule is —
//! for the bottom line's rest height (`--policy mpc`'s and lp-mpc's default) and the swept one
//! (the whole body, rounded ends included, on MuJoCo's triangulated heightfield). `VERBOSE=1`
//! prints each pose, and the tilt it settled at beside both models'.
//!
//! ```sh
//! cargo run --release --example capsule_contact_check -- [POSES=200] [FLOOR …]
//! ```

use ferrogym::control::capsule_mpc::{Plant, RestModel};
use ferrogym::envs::capsule_track::coils::Currents;
use ferrogym::envs::capsule_track::physics::{CapsulePhysics, CapsuleState};
use ferrogym::envs::capsule_track::stomach::WORKSPACE_Z_M;
use ferrogym::envs::capsule_track::{config_for, CapsuleTrackEnv, CAPSULE_MASS_KG, CAPSULE_RADIUS_M};
use ferrogym::envs::{Env, EnvContext};
use ferrogym::rng::seeded_rng;
use nalgebra::{Vector2, Vector3};

/// The model's displacement (m) and velocity (m/s) after one step of `dt` from rest at `xy`
/// lying along `along`: integrated over 40 substeps, the pull taken where the capsule is.
fn predicted(
    plant: &Plant,
    swept: bool,
    xy: &Vector2<f64>,
    along: &Vector2<f64>,
    dt: f64,
) -> (Vector2<f64>, Vector2<f64>) {
    let (m, g) = (CAPSULE_MASS_KG, 9.81);
    let (c, mu) = (plant.stomach.params.linear_damping, plant.stomach.params.friction);
    let across = Vector2::new(-along[1], along[0]);
    let swept_plant = Plant { rest: RestModel::Swept, ..plant.clone() };
    let (mut q, mut va, mut vc): (Vector2<f64>, f64, f64) = (*xy, 0.0, 0.0);
    let n = 40;
    let h = dt / n as f64;
    for _ in 0..n {
        let slope = if swept { swept_plant.slope(&q, along) } else { plant.slope(&q, along) };
        let pull = -slope * m * g;
        let (pa, pc) = (pull.dot(along), pull.dot(&across));
        // Coulomb friction along the axis: against the sliding, or holding the pull at rest.
        let fric = if va.abs() > 1e-5 { mu * m * g * va.signum() } else { pa.clamp(-mu * m * g, mu * m * g) };
        let alpha_a = (-h * c / m).exp();
        let alpha_c = (-h * 2.0 * c / (1.5 * m)).exp();
        let va_new = {
            let ss = (pa - fric) / c;
            ss + (va - ss) * alpha_a
        };
        // Friction stops a slide; it does not reverse it within a substep.
        let va_new = if va != 0.0 && va_new * va < 0.0 { 0.0 } else { va_new };
        let vc_new = {
            let ss = pc / (2.0 * c);
            ss + (vc - ss) * alpha_c
        };
        q += (along * (va + va_new) + across * (vc + vc_new)) * (0.5 * h);
        (va, vc) = (va_new, vc_new);
    }
    (q - xy, along * va + across * vc)
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let poses: u64 = args.first().map_or(200, |s| s.parse().expect("POSES is a whole number"));
    let floors: Vec<String> =
        if args.len() > 1 { args[1..].to_vec() } else { (0..5).map(|k| format!("train-{k}")).collect() };
    println!("| floor | poses | measured speed, median | bottom line: error / measured (median) | swept: error / measured (median) | bottom line: R² | swept: R² | displacement, rms | its error, bottom line | swept |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for floor in &floors {
        let config = config_for(1, &serde_json::json!({ "stomach": floor, "motion": "translation" })).expect("config");
        let mut env = CapsuleTrackEnv::new(&EnvContext::new("models"), config.clone()).expect("env");
        let mut physics = CapsulePhysics::new(&config).expect("physics");
        let plant = Plant::new(&config, physics.stomach().clone());
        let dt = 1.0 / config.control_hz;
        let spec = env.spec().clone();
        let (mut obs, mut info) = (vec![0.0; spec.observation.size()], vec![0.0; spec.info.len()]);
        let mut rows: Vec<(Vector2<f64>, Vector2<f64>, Vector2<f64>)> = Vec::new();
        let mut moved: Vec<(Vector2<f64>, Vector2<f64>, Vector2<f64>)> = Vec::new();
        for k in 0..poses {
            let mut rng = seeded_rng(k);
            env.reset(&mut rng, &mut obs, &mut info).expect("reset");
            let (p, w) = env.pose();
            let along = w.xy().try_normalize(1e-9).unwrap_or(Vector2::x());
            let xy = p.xy();
            let z = plant.line_rest(&xy, &along).height.max(plant.swept_rest(&xy, &along).height);
            let state = CapsuleState {
                p: Vector3::new(xy[0], xy[1], WORKSPACE_Z_M + z + CAPSULE_RADIUS_M + 5e-5),
                w: Vector3::new(along[0], along[1], 0.0),
                v: Vector3::zeros(),
                omega: Vector3::zeros(),
                currents: Currents::zeros(),
            };
            physics.set_state(&state);
            if !physics.step(&Currents::zeros()) {
                continue;
            }
            let v = physics.velocity().0.xy();
            let (pc, ps) = (predicted(&plant, false, &xy, &along, dt), predicted(&plant, true, &xy, &along, dt));
            let row = (v, pc.1, ps.1);
            moved.push((physics.pose().0.xy() - xy, pc.0, ps.0));
            if std::env::var("VERBOSE").is_ok() {
                let across = Vector2::new(-along[1], along[0]);
                let (z1, w1) = physics.pose();
                let chord = plant.swept_rest(&z1.xy(), &w1.xy().normalize());
                let line = plant.line_rest(&z1.xy(), &w1.xy().normalize());
                println!(
                    "  tilt after the step: MuJoCo {:+.3}, swept chord {:+.3}, bottom line {:+.3}",
                    w1[2] / w1.xy().norm(),
                    chord.slope,
                    line.slope
                );
                println!(
                    "{floor} {k}: measured along {:+.1} across {:+.1} mm/s; swept {:+.1} {:+.1}; bottom line {:+.1} {:+.1}; z rest swept {:.2} bottom line {:.2} after step {:.2} mm",
                    row.0.dot(&along) * 1e3, row.0.dot(&across) * 1e3, row.2.dot(&along) * 1e3, row.2.dot(&across) * 1e3,
                    row.1.dot(&along) * 1e3, row.1.dot(&across) * 1e3,
                    plant.swept_rest(&xy, &along).height * 1e3, plant.line_rest(&xy, &along).height * 1e3,
                    (z1[2] - WORKSPACE_Z_M - CAPSULE_RADIUS_M) * 1e3 - plant.swept_rest(&z1.xy(), &along).height * 1e3
                );
            }
            rows.push(row);
        }
        let median = |mut x: Vec<f64>| {
            x.sort_by(f64::total_cmp);
            x[x.len() / 2]
        };
        let rms = |pick: usize| {
            let ss: f64 = moved.iter().map(|r| (if pick == 0 { r.1 } else { r.2 } - r.0).norm_squared()).sum();
            (ss / moved.len() as f64).sqrt() * 1e3
        };
        let moved_rms = (moved.iter().map(|r| r.0.norm_squared()).sum::<f64>() / moved.len() as f64).sqrt() * 1e3;
        let rel = |pick: usize| {
            median(
                rows.iter().map(|r| (if pick == 0 { r.1 } else { r.2 } - r.0).norm() / r.0.norm().max(1e-4)).collect(),
            )
        };
        let r2 = |pick: usize| {
            let ss: f64 = rows.iter().map(|r| (if pick == 0 { r.1 } else { r.2 } - r.0).norm_squared()).sum();
            let mean = rows.iter().map(|r| r.0).sum::<Vector2<f64>>() / rows.len() as f64;
            let st: f64 = rows.iter().map(|r| (r.0 - mean).norm_squared()).sum();
            1.0 - ss / st
        };
        println!(
            "| {floor} | {} | {:.2} mm/s | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} mm | {:.2} mm | {:.2} mm |",
            rows.len(),
            median(rows.iter().map(|r| r.0.norm() * 1e3).collect()),
            rel(0),
            rel(1),
            r2(0),
            r2(1),
            moved_rms,
            rms(0),
            rms(1)
        );
    }
}
