//! A model-based reference controller for capsule-track, for issue 14: how close can the coil
//! array bring the capsule to the desired poses under the paper's limits (5 A, 0.5 A/s, 5 Hz)
//! when the controller knows the coil model and the true pose exactly? Not a learner and not
//! the paper's method: a yardstick for what a learned policy could reach in this simulation.
//!
//! At every control step it asks for the field B = b0·w′ at the capsule (the magnet turns into
//! the field) and a horizontal force kp·(p′ − p) − kd·v, and solves the 6 × 9 linear system of
//! the coil model at the capsule's pose for the currents by damped least squares (rows scaled
//! by b0 and by 10 mN), clipped to ±5 A; the env then slews the actual currents towards them.
//!
//! ```sh
//! cargo run --release --example capsule_model_controller -- [STOMACH] [MOTION] [EPISODES] [B0_T] [KP] [KD] [LEAD_S]
//! SLEW_A_S=100 cargo run --release --example capsule_model_controller -- glass-box rotation 8 0.005 1 0.5 0
//! TISSUE=dry cargo run --release --example capsule_model_controller -- train-1 translation 8
//! ```
//! `SLEW_A_S` sets the slew limit (default the paper's 0.5 A/s), `TISSUE` the stomachs'
//! `tissue_friction` (default "wet").
//! Prints the largest horizontal force the coils can make at the workspace centre beside the
//! floor's friction, then the mean translational and orientational error over each episode's
//! steps after its first 10 s, with the controller and with the coils off. Measured figures:
//! results/paper000-capsule/README.md ("A model-based yardstick").

use ferrogym::envs::capsule_track::coils::{Currents, N_COILS};
use ferrogym::envs::capsule_track::{CapsuleTrackConfig, CapsuleTrackEnv};
use ferrogym::envs::{parse_config, Env, EnvContext};
use ferrogym::rng::seeded_rng;
use nalgebra::{SMatrix, SVector, Vector3};

/// Gains: the look-ahead along the desired axis rate (s), the field asked for (T), the position
/// gain (N/m) and the velocity gain (N·s/m).
#[derive(Clone, Copy)]
struct Gains {
    lead_s: f64,
    b0_t: f64,
    kp_n_m: f64,
    kd_n_s_m: f64,
}

/// Damping of the least-squares solve, in the scaled units.
const DAMPING: f64 = 1e-3;

/// The force that weighs as much as the whole asked-for field in the solve (N).
const FORCE_SCALE_N: f64 = 0.05;

/// The currents (A) the controller asks for now, and the field they make (T).
fn control(env: &CapsuleTrackEnv, g: Gains, rate: Vector3<f64>, moment_am2: f64, max_a: f64) -> Currents {
    let (p, w) = env.pose();
    let (v, _) = env.velocity();
    let (pd, wd) = env.desired();
    // Aim at where the desired axis will be `lead_s` from now: the slew-limited currents lag.
    let wd = (wd + rate * g.lead_s).normalize();
    let coils = env.coils();
    let map = coils.wrench_map(&p, &(w * moment_am2));
    let mut a = SMatrix::<f64, 6, N_COILS>::zeros();
    for k in 0..N_COILS {
        let unit = Currents::from_fn(|i, _| if i == k { 1.0 } else { 0.0 });
        a.fixed_view_mut::<3, 1>(0, k).copy_from(&(coils.field(&p, &unit) / g.b0_t));
        // Horizontal force rows only: the floor takes whatever vertical force the field makes.
        let f = map.fixed_view::<3, 1>(0, k) / FORCE_SCALE_N;
        a[(3, k)] = f[0];
        a[(4, k)] = f[1];
    }
    let e = pd - p;
    let force = Vector3::new(g.kp_n_m * e[0] - g.kd_n_s_m * v[0], g.kp_n_m * e[1] - g.kd_n_s_m * v[1], 0.0);
    let mut y = SVector::<f64, 6>::zeros();
    y.fixed_rows_mut::<3>(0).copy_from(&wd);
    y.fixed_rows_mut::<3>(3).copy_from(&(force / FORCE_SCALE_N));
    let gram = a * a.transpose() + SMatrix::<f64, 6, 6>::identity() * DAMPING;
    let currents = a.transpose() * gram.try_inverse().expect("damped Gram matrix is invertible") * y;
    currents.map(|i| i.clamp(-max_a, max_a))
}

/// Mean (translational mm, orientational rad) over the steps after the first 10 s of `episodes`
/// episodes, with the controller (gains given) or with the coils off.
fn run(config: &CapsuleTrackConfig, episodes: u64, gains: Option<Gains>, verbose: bool) -> (f64, f64) {
    let mut env = CapsuleTrackEnv::new(&EnvContext::new("models"), config.clone()).expect("env");
    let spec = env.spec().clone();
    let index = |n: &str| spec.info_index(n).expect("capsule-track info");
    let (et, eo) = (index("translational_error_mm"), index("orientational_error_rad"));
    let skip = (10.0 / spec.control_period_s).round() as u32;
    let dr = spec.observation.fields.iter().find(|f| f.name == "desired_axis_rate").expect("obs field").offset;
    let (mut sum_t, mut sum_o, mut n) = (0.0, 0.0, 0u64);
    let mut obs = vec![0.0; spec.observation.size()];
    let mut info = vec![0.0; spec.info.len()];
    for ep in 0..episodes {
        let mut rng = seeded_rng(ep);
        env.reset(&mut rng, &mut obs, &mut info).expect("reset");
        for t in 0..spec.max_episode_steps {
            let rate = Vector3::new(f64::from(obs[dr]), f64::from(obs[dr + 1]), f64::from(obs[dr + 2]));
            let command = gains.map(|g| control(&env, g, rate, config.magnet_moment_am2, config.max_current_a));
            let action: Vec<f32> = match command {
                Some(c) => c.iter().map(|i| (i / config.max_current_a) as f32).collect(),
                None => vec![0.0; N_COILS],
            };
            let out = env.step(&action, &mut rng, &mut obs, &mut info).expect("step");
            if verbose && ep == 0 && t % 10 == 0 {
                let (p, w) = env.pose();
                let (_, wd) = env.desired();
                let b = env.coils().field(&p, &env.currents());
                println!(
                    "t {:5.1} s  err {:6.1} mm {:5.2} rad  |B| {:5.1} mT  B̂·w′ {:5.2}  w·w′ {:5.2}  max|I| {:4.2} A",
                    f64::from(t) * spec.control_period_s,
                    info[et],
                    info[eo],
                    b.norm() * 1e3,
                    b.normalize().dot(&wd),
                    w.dot(&wd),
                    env.currents().amax()
                );
            }
            if t >= skip {
                sum_t += f64::from(info[et]);
                sum_o += f64::from(info[eo]);
                n += 1;
            }
            if out.terminated || out.truncated {
                break;
            }
        }
    }
    let n = n.max(1) as f64;
    (sum_t / n, sum_o / n)
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let stomach = args.first().map_or("glass-box", String::as_str);
    let motion = args.get(1).map_or("combined", String::as_str);
    let episodes: u64 = args.get(2).map_or(8, |s| s.parse().expect("EPISODES is a whole number"));
    let num = |k: usize, default: f64| args.get(k).map_or(default, |s| s.parse().expect("a number"));
    let gains = Gains { b0_t: num(3, 0.0015), kp_n_m: num(4, 0.5), kd_n_s_m: num(5, 0.3), lead_s: num(6, 1.5) };
    let slew: f64 = std::env::var("SLEW_A_S").ok().map_or(0.5, |s| s.parse().expect("SLEW_A_S is a number"));
    let tissue = std::env::var("TISSUE").unwrap_or_else(|_| "wet".into());
    let value = serde_json::json!({
        "stomach": stomach, "motion": motion, "rotation_axes": "heading", "slew_rate_a_s": slew,
        "tissue_friction": tissue,
    });
    let config: CapsuleTrackConfig = parse_config("capsule-track", &value).unwrap_or_else(|e| panic!("{e}"));
    let verbose = std::env::var("VERBOSE").is_ok();
    // What the coils can push with: the largest horizontal gradient force on the magnet at the
    // workspace centre (axis along x, |I| ≤ max) beside the sliding friction of its weight.
    let env = CapsuleTrackEnv::new(&EnvContext::new("models"), config.clone()).expect("env");
    let centre = Vector3::new(0.0, 0.0, ferrogym::envs::capsule_track::stomach::WORKSPACE_Z_M + 0.0055);
    let map = env.coils().wrench_map(&centre, &(Vector3::x() * config.magnet_moment_am2));
    let push = |row: usize| (0..N_COILS).map(|k| map[(row, k)].abs()).sum::<f64>() * config.max_current_a;
    let weight = ferrogym::envs::capsule_track::CAPSULE_MASS_KG * 9.81;
    println!(
        "largest horizontal force at the centre: {:.1} mN along x, {:.1} mN along y; weight {:.1} mN, sliding \
         friction {:.1} mN (μ = {})",
        push(0) * 1e3,
        push(1) * 1e3,
        weight * 1e3,
        weight * env.stomach().params.friction * 1e3,
        env.stomach().params.friction
    );
    let (ct, co) = run(&config, episodes, Some(gains), verbose);
    let (zt, zo) = run(&config, episodes, None, false);
    println!("capsule-track {stomach} {motion} (heading), slew {slew} A/s, {episodes} episodes, errors after 10 s:");
    println!(
        "  model-based controller (b0 {} T, kp {} N/m, kd {} N·s/m, lead {} s): {ct:.1} mm, {co:.3} rad",
        gains.b0_t, gains.kp_n_m, gains.kd_n_s_m, gains.lead_s
    );
    println!("  coils off: {zt:.1} mm, {zo:.3} rad");
}
