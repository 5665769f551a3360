//! What capsule-track-v1's floors ask of the coils' force, against what the slew limit lets
//! them give (issue 33 part 2: "if a motion type cannot meet it under 0.5 A/s, show the bound
//! that says so").
//!
//! A capsule that tracks a translation exactly, at the desired velocity v along a straight
//! path with its axis held, needs a horizontal coil force F(t) = D v + μ m g ŝ − F_g(p(t)): the
//! drag (c along the axis, sliding; 2c across it, rolling), sliding friction against the axial
//! motion, and gravity's pull along the floor, −m g ∇h at the capsule's rest height, which
//! changes as the path crosses the folds. D v and the friction are constant along a motion, so
//! the force must change at dF/dt = −∇F_g · v. The coils can change their force along a unit
//! direction d at most at (slew limit) × Σ_k |d · ∂F/∂i_k|, every current at its limit rate and
//! nothing spent on holding the field (the true rate, the field held, is lower). Where the
//! demand exceeds that ceiling, no controller that leaves the capsule's weight on the floor
//! keeps it on the path. A controller could also lift it: the pull and the friction scale with
//! m g − F_z, and the last column is the largest lift the coils give at saturation with every
//! current spent on it. A second table says at what share of the path points the coils could
//! carry 25, 50 or 75 % of the weight while they hold a 0.5 mT field along the axis and the
//! horizontal force the rest of the weight needs (static: box-constrained least squares over
//! the currents within 5 A, not the slew limit).
//!
//! For random straight paths drawn as v1 draws translations (speed N(0.75, 0.27) cm/s within
//! (0, 2.3], heading and axis uniform, 5–10 s, cut where they would leave the region) over each
//! floor's trajectory region, at 5 Hz,
//! it prints the demand's and the ceiling's medians, the share of 0.2 s steps and of 1 s
//! windows where the demand exceeds the ceiling (the windows average out the kinks of the
//! heightfield's 5 mm triangles), and the 95th percentile of demand / ceiling: the factor by
//! which the folds would have to be lower for the demand to stay under the ceiling 95 % of the
//! time (gravity's pull is linear in the relief's height).
//!
//! `rotation` does the same for v1's rotations: the capsule held in place while its axis turns
//! in the horizontal plane at N(0.40, 0.20) rad/s within (0, 0.52] for 5–10 s; the coils must
//! then cancel gravity's pull, which changes as the capsule's length lies across the folds in
//! another direction (the demand counts the whole change, though static friction could take up
//! an axial part of it of up to μ m g).
//!
//! ```sh
//! cargo run --release --example capsule_force_budget -- [translation|rotation] [PATHS] [SLEW_A_S] [FOLD_SCALE]
//! ```

use ferrogym::control::capsule_mpc::{MpcSettings, Plant};
use ferrogym::envs::capsule_track::coils::CoilArray;
use ferrogym::envs::capsule_track::config_for;
use ferrogym::envs::capsule_track::physics::CapsulePhysics;
use ferrogym::envs::capsule_track::stomach::WORKSPACE_Z_M;
use ferrogym::envs::capsule_track::{CAPSULE_MASS_KG, CAPSULE_RADIUS_M};
use ferrogym::rng::seeded_rng;
use nalgebra::{Vector2, Vector3};
use rand::Rng;
use rand_distr::{Distribution, Normal};

/// The coils' force (rows 0–2) and torque (rows 3–5) on the magnet per ampere of each coil.
type WrenchMap = nalgebra::SMatrix<f64, 6, { ferrogym::envs::capsule_track::coils::N_COILS }>;

/// The figures of one floor.
#[derive(Default)]
struct Budget {
    demand: Vec<f64>,
    ceiling: Vec<f64>,
    ratio: Vec<f64>,
    lift: Vec<f64>,
    over: usize,
    steps: usize,
    windows_over: usize,
    windows: usize,
    /// Per lift share of [`SHARES`]: the path points where it was tried, and held.
    lifts_held: [usize; 3],
    lifts_tried: usize,
}

/// The shares of the weight a lift is tried at.
const SHARES: [f64; 3] = [0.25, 0.5, 0.75];

/// Whether currents within ±`max_a` hold, all at once, a field `b` (T), a horizontal force `f_h`
/// (N) and a lift `f_z` (N) on a magnet at `p` whose wrench per ampere is `map`: box-constrained least squares
/// over the nine currents, held when the field is within 5 % of |b| and the force within 0.1 mN.
fn holds(
    coils: &CoilArray,
    p: &Vector3<f64>,
    map: &WrenchMap,
    b: &Vector3<f64>,
    f_h: &Vector2<f64>,
    f_z: f64,
    max_a: f64,
) -> bool {
    use ferrogym::control::qp::box_qp;
    use ferrogym::envs::capsule_track::coils::{Currents, N_COILS};
    use nalgebra::{DMatrix, DVector};
    let (b_tol, f_tol) = (0.05 * b.norm(), 1e-4);
    let mut a = DMatrix::zeros(6, N_COILS);
    for q in 0..N_COILS {
        let unit = Currents::from_fn(|i, _| if i == q { 1.0 } else { 0.0 });
        let field = coils.field(p, &unit);
        for r in 0..3 {
            a[(r, q)] = field[r] / b_tol;
            a[(3 + r, q)] = map[(r, q)] / f_tol;
        }
    }
    let y =
        DVector::from_vec(vec![b[0] / b_tol, b[1] / b_tol, b[2] / b_tol, f_h[0] / f_tol, f_h[1] / f_tol, f_z / f_tol]);
    let h = a.transpose() * &a + DMatrix::identity(N_COILS, N_COILS) * 1e-9;
    let g = -(a.transpose() * &y);
    let bound = DVector::from_element(N_COILS, max_a);
    let x = box_qp(&h, &g, &(-&bound), &bound, DVector::zeros(N_COILS), 500);
    let r = &a * x - y;
    r.rows(0, 3).norm() <= 1.0 && r.rows(3, 3).norm() <= 1.0
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let rotation = match args.first().map_or("translation", String::as_str) {
        "translation" => false,
        "rotation" => true,
        other => panic!("unknown motion {other}: translation or rotation"),
    };
    let paths: usize = args.get(1).map_or(300, |s| s.parse().expect("PATHS is a whole number"));
    let slew: f64 = args.get(2).map_or(0.5, |s| s.parse().expect("SLEW_A_S is a number"));
    let fold_scale: f64 = args.get(3).map_or(1.0, |s| s.parse().expect("FOLD_SCALE is a number"));
    let dt = 0.2;
    let mg = CAPSULE_MASS_KG * 9.81;
    println!(
        "| floor | slope median | force demand dF/dt, median (mN/s) | ceiling at {slew} A/s, median (mN/s) | 0.2 s steps over it | 1 s windows over it | demand / ceiling, 95th percentile | largest lift at saturation, median (mN; m g = 39.2) |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    let mut lift_rows = Vec::new();
    for floor in ["glass-box", "train-0", "train-1", "train-2", "train-3", "train-4"] {
        let config =
            config_for(1, &serde_json::json!({ "stomach": floor, "motion": "translation", "fold_scale": fold_scale }))
                .unwrap_or_else(|e| panic!("{e}"));
        let stomach = CapsulePhysics::new(&config).expect("floor").stomach().clone();
        let plant = Plant::new(&config, stomach.clone());
        let coils = CoilArray::paper();
        let (c, mu) = (stomach.params.linear_damping, stomach.params.friction);
        let (centre, half) = stomach.region;
        let mut rng = seeded_rng(33);
        let (speed, turn) =
            (Normal::new(0.0075, 0.0027).expect("a normal"), Normal::new(0.40, 0.20).expect("a normal"));
        let truncated = |d: &Normal<f64>, top: f64, rng: &mut ferrogym::rng::EnvRng| loop {
            let s: f64 = d.sample(rng);
            if s > 0.0 && s <= top {
                break s;
            }
        };
        let mut b = Budget::default();
        for _ in 0..paths {
            let start = Vector2::new(
                centre[0] + rng.gen_range(-half[0]..half[0]),
                centre[1] + rng.gen_range(-half[1]..half[1]),
            );
            let yaw: f64 = rng.gen_range(-std::f64::consts::PI..std::f64::consts::PI);
            let heading: f64 = rng.gen_range(-std::f64::consts::PI..std::f64::consts::PI);
            let s = if rotation { 0.0 } else { truncated(&speed, 0.023, &mut rng) };
            let omega = if rotation {
                truncated(&turn, 0.52, &mut rng) * if rng.gen_bool(0.5) { 1.0 } else { -1.0 }
            } else {
                0.0
            };
            let steps = (rng.gen_range(5.0..10.0) / dt) as usize;
            let v = Vector2::new(heading.cos(), heading.sin()) * s;
            let at = |k: usize| start + v * (dt * k as f64);
            // The env's motions stay inside the region: a path ends where it would leave it.
            let inside = |p: Vector2<f64>| (p[0] - centre[0]).abs() <= half[0] && (p[1] - centre[1]).abs() <= half[1];
            let steps = (0..=steps).take_while(|&k| inside(at(k))).count().saturating_sub(1);
            // The capsule's axis at step k, and the force exact tracking needs there: drag and
            // friction (constant along a translation; none for a rotation held in place) against
            // gravity's pull along the floor.
            let along = |k: usize| {
                let a = yaw + omega * dt * k as f64;
                Vector2::new(a.cos(), a.sin())
            };
            // The drag, and what scales with the weight on the floor: sliding friction and the
            // pull along the floor.
            let drive_at = |k: usize| {
                let a = along(k);
                let across = Vector2::new(-a[1], a[0]);
                if rotation {
                    Vector2::zeros()
                } else {
                    a * (c * v.dot(&a)) + across * (2.0 * c * v.dot(&across))
                }
            };
            let weighted = |k: usize| {
                let a = along(k);
                let sliding = if rotation { Vector2::zeros() } else { a * (mu * v.dot(&a).signum()) };
                (sliding + plant.slope(&at(k), &a)) * mg
            };
            let required = |k: usize| drive_at(k) + weighted(k);
            // Where the capsule's magnet is at step k (resting on the floor, axis horizontal), its
            // moment, and the coils' wrench on it per ampere.
            let magnet_at = |k: usize| {
                let (a, p) = (along(k), at(k));
                let p3 = Vector3::new(p[0], p[1], WORKSPACE_Z_M + plant.rest_height(&p, &a) + CAPSULE_RADIUS_M);
                let m = Vector3::new(a[0], a[1], 0.0) * config.magnet_moment_am2;
                (p3, m, coils.wrench_map(&p3, &m))
            };
            // The ceiling along unit d with wrench map `map`.
            let ceiling = |map: &WrenchMap, d: &Vector2<f64>| {
                slew * (0..map.ncols()).map(|q| (d[0] * map[(0, q)] + d[1] * map[(1, q)]).abs()).sum::<f64>()
            };
            let fallback = along(0);
            for k in 0..steps {
                let (p3, m, map) = magnet_at(k);
                let change = required(k + 1) - required(k);
                let rate = change.norm() / dt;
                let top = ceiling(&map, &change.try_normalize(1e-15).unwrap_or(fallback));
                b.demand.push(rate * 1e3);
                // The largest lift the coils can give there at saturation, every current spent
                // on it.
                let lift = config.max_current_a * (0..map.ncols()).map(|q| map[(2, q)].abs()).sum::<f64>();
                b.lift.push(lift * 1e3);
                // Every 5th point: could the coils carry a share of the weight while they hold
                // a 0.5 mT field along the axis and the horizontal force the path needs with the
                // rest of the weight on the floor?
                if k % 5 == 0 {
                    let field = m.normalize() * MpcSettings::default().field_t;
                    let on_floor = weighted(k);
                    b.lifts_tried += 1;
                    for (j, share) in SHARES.iter().enumerate() {
                        let f_h = drive_at(k) + on_floor * (1.0 - share);
                        b.lifts_held[j] +=
                            usize::from(holds(&coils, &p3, &map, &field, &f_h, share * mg, config.max_current_a));
                    }
                }
                b.ceiling.push(top * 1e3);
                b.ratio.push(rate / top);
                b.steps += 1;
                b.over += usize::from(rate > top);
            }
            let per_window = (1.0 / dt) as usize;
            for k in (0..steps.saturating_sub(per_window)).step_by(per_window) {
                let change = required(k + per_window) - required(k);
                b.windows += 1;
                let map = magnet_at(k).2;
                b.windows_over +=
                    usize::from(change.norm() > ceiling(&map, &change.try_normalize(1e-15).unwrap_or(fallback)));
            }
        }
        lift_rows.push(format!(
            "| {floor} | {} | {} |",
            b.lifts_tried,
            b.lifts_held
                .iter()
                .map(|&n| format!("{:.0} %", 100.0 * n as f64 / b.lifts_tried.max(1) as f64))
                .collect::<Vec<_>>()
                .join(" | ")
        ));
        let slopes = stomach.slopes();
        b.ratio.sort_by(f64::total_cmp);
        println!(
            "| {floor} | {:.3} | {:.2} | {:.2} | {:.1} % | {:.1} % | {:.2} | {:.1} |",
            slopes.median,
            median(&mut b.demand),
            median(&mut b.ceiling),
            100.0 * b.over as f64 / b.steps as f64,
            100.0 * b.windows_over as f64 / b.windows.max(1) as f64,
            b.ratio[(b.ratio.len() as f64 * 0.95) as usize],
            median(&mut b.lift)
        );
    }
    println!();
    println!(
        "Carrying a share of the weight while holding a 0.5 mT field along the axis and the horizontal force the path needs (currents within the 5 A saturation, every 5th path point):"
    );
    println!();
    println!("| floor | points | 25 % of the weight | 50 % | 75 % |");
    println!("|---|---|---|---|---|");
    for row in lift_rows {
        println!("{row}");
    }
}
