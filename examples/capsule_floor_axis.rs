//! How far the floor alone keeps the capsule's axis from the desired one on capsule-track-v1
//! (issue 33 part 2): a capsule lying on the floor rests on a chord of the relief, so its tilt
//! is the floor's along its heading, while v1's desired axis keeps the tilt the motion started
//! with (translations keep the whole axis, rotations turn it about the vertical). For motions
//! drawn as v1 draws them, from a capsule at rest (its start axis the floor's chord there), this
//! prints the mean over each motion of the angle between the desired axis and the axis of a
//! capsule resting exactly at the desired position, at the heading within ±0.3 rad of the
//! desired one that brings its axis closest: a lower bound on the orientational error of a
//! controller that leaves both ends on the floor, however well it tracks the position.
//!
//! Holding another tilt means lifting one end, pivoting on the other contact: against gravity's
//! torque m g d (d the pivot's distance from the middle) less what the coils' lift F_z takes off,
//! (m g − F_z) d. Beside the error it prints the torque that needs and the field a magnet of the
//! env's moment must have to give it (at best perpendicular to the axis).
//!
//! ```sh
//! cargo run --release --example capsule_floor_axis -- [MOTIONS_PER_CELL=200] [swept=1]
//! ```

use ferrogym::control::capsule_mpc::{Plant, RestModel};
use ferrogym::envs::capsule_track::physics::CapsulePhysics;
use ferrogym::envs::capsule_track::{config_for, motion_limits, Motion, CAPSULE_MASS_KG};
use ferrogym::rng::seeded_rng;
use nalgebra::{Vector2, Vector3};
use rand::Rng;

/// The unit axis of a capsule resting at `p` with heading `along`, on `plant`'s chord.
fn rest_axis(plant: &Plant, p: &Vector2<f64>, along: &Vector2<f64>) -> (Vector3<f64>, f64, f64) {
    let chord = plant.rest_chord(p, along);
    (Vector3::new(along[0], along[1], chord.slope).normalize(), chord.rear_m, chord.front_m)
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let per_cell: usize = args.first().map_or(200, |s| s.parse().expect("MOTIONS_PER_CELL is a whole number"));
    let swept = args.get(1).is_none_or(|s| s != "swept=0");
    let mg = CAPSULE_MASS_KG * 9.81;
    println!(
        "Rest model: {}. Mean over each motion of the angle between the desired axis and a resting capsule's; {per_cell} motions per cell.",
        if swept { "swept (the whole body on MuJoCo's triangulated relief)" } else { "bottom line" }
    );
    println!();
    println!("| floor | motion | floor-imposed axis error: mean | median | motions over 0.05 rad | steps over 0.05 rad | unlifted torque to hold, median | field for it at 90°, median |");
    println!("|---|---|---|---|---|---|---|---|");
    for floor in ["glass-box", "train-0", "train-1", "train-2", "train-3", "train-4"] {
        for motion in ["rotation", "translation", "combined"] {
            let config = config_for(1, &serde_json::json!({ "stomach": floor, "motion": motion }))
                .unwrap_or_else(|e| panic!("{e}"));
            let stomach = CapsulePhysics::new(&config).expect("floor").stomach().clone();
            let mut plant = Plant::new(&config, stomach.clone());
            plant.rest = if swept { RestModel::Swept } else { RestModel::BottomLine };
            let dt = 1.0 / config.control_hz;
            let limits = motion_limits(&config, stomach.region);
            let (centre, half) = stomach.region;
            let mut rng = seeded_rng(33);
            let (mut means, mut torques) = (Vec::new(), Vec::new());
            let (mut steps, mut over) = (0usize, 0usize);
            while means.len() < per_cell {
                let start = Vector2::new(
                    centre[0] + rng.gen_range(-half[0]..half[0]),
                    centre[1] + rng.gen_range(-half[1]..half[1]),
                );
                let yaw: f64 = rng.gen_range(-std::f64::consts::PI..std::f64::consts::PI);
                let (w0, _, _) = rest_axis(&plant, &start, &Vector2::new(yaw.cos(), yaw.sin()));
                let (p0, w0) = Motion::anchor(&limits, start, w0);
                let m = Motion::draw(&mut rng, &limits, p0, w0);
                let n = (m.duration / dt).floor() as usize;
                let mut sum = 0.0;
                for k in 0..=n {
                    let t = dt * k as f64;
                    let (p, wd) = (m.position(t), m.axis(t));
                    let along = wd.xy().try_normalize(1e-9).unwrap_or(Vector2::x());
                    let (wr, rear, front) = rest_axis(&plant, &p, &along);
                    // The heading may give way too: the least angle over headings within
                    // ±0.3 rad of the desired one.
                    let e = (-30..=30)
                        .map(|j| {
                            let a = f64::from(j) * 0.01;
                            let h = Vector2::new(
                                along[0] * a.cos() - along[1] * a.sin(),
                                along[0] * a.sin() + along[1] * a.cos(),
                            );
                            rest_axis(&plant, &p, &h).0.dot(&wd).clamp(-1.0, 1.0).acos()
                        })
                        .fold(f64::INFINITY, f64::min);
                    sum += e;
                    steps += 1;
                    if e > 0.05 {
                        over += 1;
                        // Raising the nose pivots on the rear contact; lowering it, on the front.
                        let d = if wd[2] > wr[2] { rear } else { front };
                        torques.push(mg * d);
                    }
                }
                means.push(sum / (n + 1) as f64);
            }
            let median = |x: &[f64]| {
                if x.is_empty() {
                    return 0.0;
                }
                let mut x = x.to_vec();
                x.sort_by(f64::total_cmp);
                x[x.len() / 2]
            };
            let tau = median(&torques);
            println!(
                "| {floor} | {motion} | {:.3} rad | {:.3} rad | {:.0} % | {:.0} % | {} | {} |",
                means.iter().sum::<f64>() / means.len() as f64,
                median(&means),
                100.0 * means.iter().filter(|&&e| e > 0.05).count() as f64 / means.len() as f64,
                100.0 * over as f64 / steps.max(1) as f64,
                if torques.is_empty() { "—".to_string() } else { format!("{:.1e} N·m", tau) },
                if torques.is_empty() {
                    "—".to_string()
                } else {
                    format!("{:.2} mT", tau / config.magnet_moment_am2 * 1e3)
                },
            );
        }
    }
}
