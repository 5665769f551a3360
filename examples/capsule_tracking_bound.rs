//! The data of `tools/capsule_tracking_bound.py`: for motions drawn as capsule-track-v1 draws
//! them, each floor's statics along the desired path, written as JSON lines (one per motion).
//!
//! At each 0.2 s step k of a motion: the desired position and velocity, the desired axis, the
//! coils' field and force on the magnet per ampere of each coil with the magnet along that axis
//! at the capsule's rest height there, gravity's pull along the floor on the whole weight
//! (−m g ∇h of the rest height, the yardstick's model) and its derivative over the position,
//! and the floor's drag and friction. The tool bounds from below, by linear programmes over
//! these, the mean error any controller under the slew limit can track the motion to.
//!
//! `play MOTIONS SOLUTIONS` plays the programmes' optima open loop on MuJoCo ([`play`]).
//!
//! ```sh
//! cargo run --release --example capsule_tracking_bound -- MOTION [MOTIONS_PER_FLOOR] [FOLD_SCALE] > motions.jsonl
//! cargo run --release --example capsule_tracking_bound -- play motions.jsonl solutions.jsonl
//! ```

use ferrogym::control::capsule_mpc::Plant;
use ferrogym::envs::capsule_track::coils::{CoilArray, Currents, N_COILS};
use ferrogym::envs::capsule_track::physics::CapsulePhysics;
use ferrogym::envs::capsule_track::stomach::WORKSPACE_Z_M;
use ferrogym::envs::capsule_track::{config_for, motion_limits, Motion, CAPSULE_MASS_KG, CAPSULE_RADIUS_M};
use ferrogym::rng::seeded_rng;
use nalgebra::{Vector2, Vector3};
use rand::Rng;

/// `play MOTIONS SOLUTIONS`: each solved motion's currents from the linear programme
/// (`tools/capsule_tracking_bound.py --solutions`), played open loop on a copy of the env's
/// MuJoCo physics from the motion's start: the capsule 0.1 mm over its rest height on the desired
/// axis, at the programme's first velocity. Prints, per floor, the medians of the programme's
/// planned mean distance from the path beside MuJoCo's, over the motion and over its first 1 s
/// and 2 s: how far the model is to be trusted open loop.
fn play(motions_file: &str, solutions_file: &str) {
    use ferrogym::envs::capsule_track::physics::CapsuleState;
    let read = |f: &str| -> Vec<serde_json::Value> {
        std::fs::read_to_string(f)
            .unwrap_or_else(|e| panic!("{f}: {e}"))
            .lines()
            .map(|l| serde_json::from_str(l).expect("a JSON line"))
            .collect()
    };
    let (motions, solutions) = (read(motions_file), read(solutions_file));
    let num = |v: &serde_json::Value| v.as_f64().expect("a number");
    let v2 = |v: &serde_json::Value| Vector2::new(num(&v[0]), num(&v[1]));
    // Per floor, per motion: (planned, played) mean distance over the motion, its first 1 s and 2 s (mm).
    let mut rows: std::collections::BTreeMap<String, Vec<[f64; 6]>> = Default::default();
    let mut copies: std::collections::HashMap<String, (CapsulePhysics, Plant)> = Default::default();
    for sol in solutions.iter().filter(|s| s["bound_m"].as_f64().is_some_and(f64::is_finite)) {
        let m = &motions[sol["line"].as_u64().expect("line") as usize];
        let floor = m["floor"].as_str().expect("floor");
        let value = serde_json::json!({ "stomach": floor, "motion": m["motion"], "fold_scale": m["fold_scale"] });
        // One physics copy per floor (and fold scale), reused across its motions.
        let (physics, plant) = copies.entry(value.to_string()).or_insert_with(|| {
            let config = config_for(1, &value).unwrap_or_else(|e| panic!("{e}"));
            let physics = CapsulePhysics::new(&config).expect("physics");
            let plant = Plant::new(&config, physics.stomach().clone());
            (physics, plant)
        });
        let steps = m["steps"].as_array().expect("steps");
        let (p0, w) = (v2(&steps[0]["p"]), &steps[0]["w"]);
        let w0 = Vector3::new(num(&w[0]), num(&w[1]), num(&w[2]));
        let along = if w0.xy().norm() > 1e-6 { w0.xy().normalize() } else { Vector2::x() };
        let currents: Vec<Currents> = sol["currents"]
            .as_array()
            .expect("currents")
            .iter()
            .map(|c| Currents::from_fn(|q, _| num(&c[q])))
            .collect();
        let v0 = v2(&sol["v0"]);
        let z = WORKSPACE_Z_M + plant.rest_height(&p0, &along) + CAPSULE_RADIUS_M + 1e-4;
        physics.set_state(&CapsuleState {
            p: Vector3::new(p0[0], p0[1], z),
            w: w0,
            v: Vector3::new(v0[0], v0[1], 0.0),
            omega: Vector3::zeros(),
            currents: currents[0],
        });
        let planned: Vec<f64> = sol["e"].as_array().expect("e").iter().map(|e| v2(e).norm()).collect();
        let mut played = vec![0.0];
        for (k, i) in currents.iter().enumerate() {
            if !physics.step(i) {
                break;
            }
            played.push((physics.pose().0.xy() - v2(&steps[k + 1]["p"])).norm());
        }
        let n = played.len();
        let mean = |v: &[f64], upto: usize| {
            let upto = upto.min(n).min(v.len());
            v[..upto].iter().sum::<f64>() / upto.max(1) as f64 * 1e3
        };
        let row = [
            mean(&planned, n),
            mean(&played, n),
            mean(&planned, 6),
            mean(&played, 6),
            mean(&planned, 11),
            mean(&played, 11),
        ];
        rows.entry(floor.to_string()).or_default().push(row);
    }
    println!("| floor | motions | planned: over the motion | MuJoCo, open loop | planned: first 1 s | MuJoCo | planned: first 2 s | MuJoCo |");
    println!("|---|---|---|---|---|---|---|---|");
    for (floor, r) in rows {
        let med = |j: usize| {
            let mut v: Vec<f64> = r.iter().map(|x| x[j]).collect();
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        };
        let (a, b, c, d, e, f) = (med(0), med(1), med(2), med(3), med(4), med(5));
        println!("| {floor} | {} | {a:.2} mm | {b:.2} mm | {c:.2} | {d:.2} | {e:.2} | {f:.2} |", r.len());
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.first().is_some_and(|a| a == "play") {
        let usage = "play MOTIONS SOLUTIONS";
        play(args.get(1).expect(usage), args.get(2).expect(usage));
        return;
    }
    let motion = args.first().map_or("translation", String::as_str).to_string();
    let per_floor: usize = args.get(1).map_or(100, |s| s.parse().expect("MOTIONS_PER_FLOOR is a whole number"));
    let fold_scale: f64 = args.get(2).map_or(1.0, |s| s.parse().expect("FOLD_SCALE is a number"));
    let mg = CAPSULE_MASS_KG * 9.81;
    for floor in ["glass-box", "train-0", "train-1", "train-2", "train-3", "train-4"] {
        let config =
            config_for(1, &serde_json::json!({ "stomach": floor, "motion": motion, "fold_scale": fold_scale }))
                .unwrap_or_else(|e| panic!("{e}"));
        let stomach = CapsulePhysics::new(&config).expect("floor").stomach().clone();
        let plant = Plant::new(&config, stomach.clone());
        let coils = CoilArray::paper();
        let dt = 1.0 / config.control_hz;
        let limits = motion_limits(&config, stomach.region);
        let (centre, half) = stomach.region;
        let mut rng = seeded_rng(33);
        for _ in 0..per_floor {
            // A start anywhere in the region, the capsule lying with a random heading.
            let start = Vector2::new(
                centre[0] + rng.gen_range(-half[0]..half[0]),
                centre[1] + rng.gen_range(-half[1]..half[1]),
            );
            let yaw: f64 = rng.gen_range(-std::f64::consts::PI..std::f64::consts::PI);
            let m = Motion::draw(&mut rng, &limits, start, Vector3::new(yaw.cos(), yaw.sin(), 0.0));
            let steps = (m.duration / dt).floor() as usize;
            if steps < 2 {
                continue;
            }
            let pull_at = |p: &Vector2<f64>, along: &Vector2<f64>| -plant.slope(p, along) * mg;
            let rows: Vec<serde_json::Value> = (0..=steps)
                .map(|k| {
                    let t = dt * k as f64;
                    let (p, w) = (m.position(t), m.axis(t));
                    let along = if w.xy().norm() > 1e-6 { w.xy().normalize() } else { Vector2::x() };
                    let p3 = Vector3::new(p[0], p[1], WORKSPACE_Z_M + plant.rest_height(&p, &along) + CAPSULE_RADIUS_M);
                    let map = coils.wrench_map(&p3, &(w * config.magnet_moment_am2));
                    let per_coil: Vec<Vector3<f64>> = (0..N_COILS)
                        .map(|q| coils.field(&p3, &Currents::from_fn(|i, _| f64::from(u8::from(i == q)))))
                        .collect();
                    let field: Vec<Vec<f64>> = (0..3).map(|r| per_coil.iter().map(|b| b[r]).collect()).collect();
                    let force: Vec<Vec<f64>> = (0..3).map(|r| (0..N_COILS).map(|q| map[(r, q)]).collect()).collect();
                    let pull = pull_at(&p, &along);
                    // d pull / d p by central differences over 1 mm.
                    let e = 0.001;
                    let dx = (pull_at(&(p + Vector2::new(e, 0.0)), &along)
                        - pull_at(&(p - Vector2::new(e, 0.0)), &along))
                        / (2.0 * e);
                    let dy = (pull_at(&(p + Vector2::new(0.0, e)), &along)
                        - pull_at(&(p - Vector2::new(0.0, e)), &along))
                        / (2.0 * e);
                    serde_json::json!({
                        "p": [p[0], p[1]], "w": [w[0], w[1], w[2]],
                        "field": field, "force": force,
                        "pull": [pull[0], pull[1]],
                        "dpull_dp": [[dx[0], dy[0]], [dx[1], dy[1]]],
                    })
                })
                .collect();
            let line = serde_json::json!({
                "floor": floor, "motion": motion, "fold_scale": fold_scale,
                "dt": dt, "mg": mg, "mass": CAPSULE_MASS_KG,
                "drag": stomach.params.linear_damping, "mu": stomach.params.friction,
                "slew_step_a": config.slew_rate_a_s * dt, "max_a": config.max_current_a,
                "v": [m.v[0], m.v[1]], "omega": [m.omega[0], m.omega[1], m.omega[2]],
                "steps": rows,
            });
            println!("{line}");
        }
    }
}
