//! A receding-horizon controller for capsule-track-v1 on the linear programme of
//! `tools/capsule_tracking_bound.py` (issue 33 part 2): does planning seconds ahead, with the
//! field's strength free above a small floor and the lift free, close the yardstick's gap on
//! MuJoCo, where the bound says the model allows far less error than the yardstick reaches?
//!
//! Each 0.2 s step it solves, with Clarabel, the programme over the next `horizon` steps from
//! the observed state: the currents of each step within 5 A and one slew step of the last
//! (the first from the actual currents), the field within `cone` of the desired axis (led by
//! the trail the capsule last showed) at `field_min` or more (softly: a shortfall costs
//! `field_cost`), the coils' lift at most 90 % of
//! the weight, sliding friction against the desired axial motion where there is one and
//! static friction in its cone where not, first-order motion along and across the axis under
//! the coils' force (the mean of each step's ramp), gravity's pull linear about the desired
//! path and a learned disturbance. It minimises the mean L1 distance from the desired path
//! over the horizon and commands the first step. Not a `--policy` yet: an experiment.
//! `VERBOSE=1` prints, each step of the first episode, the commanded field's strength and its
//! angle to the desired axis beside the capsule's axis.
//!
//! ```sh
//! [SEED=K] cargo run --release --example capsule_lp_mpc -- [FLOOR] [MOTION] [EPISODES] [horizon=15] [cone=0.01] [field_min=1.5e-4] [env.key=value …]
//! ```

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, ZeroConeT};
use ferrogym::control::capsule_mpc::Plant;
use ferrogym::envs::capsule_track::coils::{Currents, N_COILS};
use ferrogym::envs::capsule_track::physics::CapsuleState;
use ferrogym::envs::capsule_track::stomach::WORKSPACE_Z_M;
use ferrogym::envs::capsule_track::{config_for, CapsuleTrackEnv, CAPSULE_MASS_KG, CAPSULE_RADIUS_M};
use ferrogym::envs::{Env, EnvContext};
use ferrogym::rng::seeded_rng;
use nalgebra::{Vector2, Vector3};

/// A linear programme built row by row (with a small quadratic on chosen variables).
#[derive(Default)]
struct Program {
    q: Vec<f64>,
    p_diag: Vec<f64>,
    eq: Vec<(Vec<(usize, f64)>, f64)>,
    le: Vec<(Vec<(usize, f64)>, f64)>,
}

impl Program {
    fn var(&mut self, cost: f64) -> usize {
        self.q.push(cost);
        self.p_diag.push(0.0);
        self.q.len() - 1
    }
    fn vars(&mut self, n: usize, cost: f64) -> Vec<usize> {
        (0..n).map(|_| self.var(cost)).collect()
    }
    fn bound(&mut self, v: usize, lo: f64, hi: f64) {
        self.le.push((vec![(v, 1.0)], hi));
        self.le.push((vec![(v, -1.0)], -lo));
    }
    /// The minimiser, or None when the solver did not solve it.
    fn solve(&self) -> Option<Vec<f64>> {
        let n = self.q.len();
        let (mut ri, mut ci, mut vals, mut b) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for (r, (terms, rhs)) in self.eq.iter().chain(self.le.iter()).enumerate() {
            for &(c, v) in terms {
                ri.push(r);
                ci.push(c);
                vals.push(v);
            }
            b.push(*rhs);
        }
        let a = CscMatrix::new_from_triplets(b.len(), n, ri, ci, vals);
        let idx: Vec<usize> = (0..n).collect();
        let p = CscMatrix::new_from_triplets(n, n, idx.clone(), idx, self.p_diag.clone());
        let cones = [ZeroConeT(self.eq.len()), NonnegativeConeT(self.le.len())];
        let settings = DefaultSettingsBuilder::default().verbose(false).max_iter(100).build().ok()?;
        let mut solver = DefaultSolver::new(&p, &self.q, &a, &b, &cones, settings).ok()?;
        solver.solve();
        matches!(solver.solution.status, SolverStatus::Solved | SolverStatus::AlmostSolved)
            .then(|| solver.solution.x.clone())
    }
}

/// The controller's settings (`name=value` on the command line).
#[derive(Clone, Debug)]
struct Settings {
    /// Steps planned ahead (default 15: 3 s).
    horizon: usize,
    /// How far the field may point off the (led) desired axis, in each of two directions (rad;
    /// default 0.01).
    cone: f64,
    /// Weakest field (T; default 0.15 mT).
    field_min: f64,
    /// Largest lift, as a share of the weight (default 0.9).
    max_lift: f64,
    /// Smoothing of the field's lead over the desired axis (default 0.6; 0: none).
    lead_gain: f64,
    /// Share of the last step's velocity gap taken into the learned force (default 0: none).
    observer_gain: f64,
    /// Largest learned force (N; default 2 mN).
    max_learned_n: f64,
    /// Quadratic cost of a current, per A² (default 1e-3 mm-equivalents: it only keeps the
    /// solution unique).
    current_cost: f64,
    /// Cost of a field shortfall (below field_min, or outside the cone) of field_min, in mm of
    /// mean distance (default 1000).
    field_cost: f64,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            horizon: 15,
            cone: 0.01,
            field_min: 1.5e-4,
            max_lift: 0.9,
            lead_gain: 0.6,
            observer_gain: 0.0,
            max_learned_n: 0.002,
            current_cost: 1e-3,
            field_cost: 1000.0,
        }
    }
}

/// `v` turned about `omega`'s direction by |omega| · t.
fn turned(v: &Vector3<f64>, omega: &Vector3<f64>, t: f64) -> Vector3<f64> {
    let angle = omega.norm() * t;
    if angle < 1e-12 {
        *v
    } else {
        nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(*omega), angle) * v
    }
}

/// Two unit vectors perpendicular to unit `w` and to each other.
fn perpendiculars(w: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let a = if w[2].abs() < 0.9 { Vector3::z() } else { Vector3::x() };
    let u = w.cross(&a).normalize();
    (u, w.cross(&u))
}

struct Controller {
    plant: Plant,
    s: Settings,
    learned: Vector2<f64>,
    lead: Vector3<f64>,
    /// The velocity the last plan predicted for the end of its first step.
    predicted: Option<Vector2<f64>>,
    /// The drags along and across the capsule's axis at the last step (N·s/m, with its axis).
    last_axes: Option<(Vector2<f64>, f64, f64)>,
    fails: usize,
}

impl Controller {
    fn new(plant: Plant, s: Settings) -> Controller {
        Controller {
            plant,
            s,
            learned: Vector2::zeros(),
            lead: Vector3::zeros(),
            predicted: None,
            last_axes: None,
            fails: 0,
        }
    }

    fn next_currents(&mut self, obs: &[f32]) -> Currents {
        let pl = &self.plant;
        let s = &self.s;
        let state = CapsuleState::from_observation(obs, pl.max_current_a);
        let v3 = |k: usize| Vector3::new(f64::from(obs[k]), f64::from(obs[k + 1]), f64::from(obs[k + 2]));
        let pd = v3(12) * 0.01 + Vector3::new(0.0, 0.0, WORKSPACE_Z_M);
        let vd = v3(15).xy() * 0.01;
        let wd = v3(18).normalize();
        let omega = wd.cross(&v3(21));
        let (dt, mass, mg) = (pl.dt_s, CAPSULE_MASS_KG, CAPSULE_MASS_KG * 9.81);
        let (c, mu) = (pl.stomach.params.linear_damping, pl.stomach.params.friction);
        let i0 = state.currents;
        // Learn the disturbance from the last step's prediction.
        if let (Some(pred), Some((along, da, dc))) = (self.predicted.take(), self.last_axes) {
            let across = Vector2::new(-along[1], along[0]);
            let gap = state.v.xy() - pred;
            let ta = mass / da;
            let tc = 1.5 * mass / dc;
            let fa = da * gap.dot(&along) / (1.0 - (-dt / ta).exp());
            let fc = dc * gap.dot(&across) / (1.0 - (-dt / tc).exp());
            self.learned += (along * fa + across * fc) * s.observer_gain;
            if self.learned.norm() > s.max_learned_n {
                self.learned *= s.max_learned_n / self.learned.norm();
            }
        }
        // The field's lead over the desired axis: the capsule's axis trails the field.
        let b_seen = pl.coils.field(&state.p, &i0);
        if b_seen.norm() > 0.5 * s.field_min {
            self.lead += (b_seen.normalize() - state.w - self.lead) * s.lead_gain;
        }
        let h = s.horizon;
        let mut lp = Program::default();
        let cur: Vec<Vec<usize>> = (0..h).map(|_| lp.vars(N_COILS, 0.0)).collect();
        let beta: Vec<usize> = (0..h).map(|_| lp.var(0.0)).collect();
        let gamma: Vec<Vec<usize>> = (0..h).map(|_| lp.vars(2, 0.0)).collect();
        let fric: Vec<usize> = (0..h).map(|_| lp.var(0.0)).collect();
        let e: Vec<Vec<usize>> = (0..=h).map(|_| lp.vars(2, 0.0)).collect();
        let u: Vec<Vec<usize>> = (0..=h).map(|_| lp.vars(2, 0.0)).collect();
        // Objective in mm: the mean over the horizon of |e_x| + |e_y|.
        let a: Vec<Vec<usize>> = (0..h).map(|_| lp.vars(2, 1e3 / h as f64)).collect();
        for row in &cur {
            for &v in row {
                lp.p_diag[v] = s.current_cost;
            }
        }
        let e0 = state.p.xy() - pd.xy();
        let u0 = state.v.xy() - vd;
        for d in 0..2 {
            lp.eq.push((vec![(e[0][d], 1.0)], e0[d]));
            lp.eq.push((vec![(u[0][d], 1.0)], u0[d]));
        }
        let mut first_axes = None;
        for k in 0..h {
            // The field at the step's end, the force over the step (maps at its middle).
            let t_end = dt * (k + 1) as f64;
            let t_mid = dt * (k as f64 + 0.5);
            let w_end = (turned(&wd, &omega, t_end) + self.lead).normalize();
            let w_mid = turned(&wd, &omega, t_mid);
            // The pull is linear about the desired path; the coils' maps are taken where the
            // capsule is to be (from where it is, at the desired velocity): with currents of
            // amperes, their field changes over millimetres.
            let at = |t: f64, w: &Vector3<f64>| {
                let p = pd.xy() + vd * t;
                let along = if w.xy().norm() > 1e-6 { w.xy().normalize() } else { Vector2::x() };
                let q = state.p.xy() + vd * t;
                (p, along, Vector3::new(q[0], q[1], WORKSPACE_Z_M + pl.rest_height(&q, &along) + CAPSULE_RADIUS_M))
            };
            let (_, _, p_end) = at(t_end, &w_end);
            let (p_mid, along, p3_mid) = at(t_mid, &w_mid);
            let across = Vector2::new(-along[1], along[0]);
            let unit = |q: usize| Currents::from_fn(|i, _| f64::from(u8::from(i == q)));
            let field: Vec<Vector3<f64>> = (0..N_COILS).map(|q| pl.coils.field(&p_end, &unit(q))).collect();
            let map = pl.coils.wrench_map(&p3_mid, &(w_mid * pl.moment_am2));
            let pull_at = |p: &Vector2<f64>| -pl.slope(p, &along) * mg;
            let pull = pull_at(&p_mid);
            let de = 0.001;
            let gx =
                (pull_at(&(p_mid + Vector2::new(de, 0.0))) - pull_at(&(p_mid - Vector2::new(de, 0.0)))) / (2.0 * de);
            let gy =
                (pull_at(&(p_mid + Vector2::new(0.0, de))) - pull_at(&(p_mid - Vector2::new(0.0, de)))) / (2.0 * de);
            // Field: B(I_k) = β w + γ₁ p₁ + γ₂ p₂, |γ| ≤ cone β, β ≥ field_min.
            let (p1, p2) = perpendiculars(&w_end);
            for r in 0..3 {
                let mut terms: Vec<(usize, f64)> =
                    (0..N_COILS).map(|q| (cur[k][q], field[q][r] / s.field_min)).collect();
                terms.push((beta[k], -w_end[r] / s.field_min));
                terms.push((gamma[k][0], -p1[r] / s.field_min));
                terms.push((gamma[k][1], -p2[r] / s.field_min));
                lp.eq.push((terms, 0.0));
            }
            // Softly: a shortfall σ ≥ 0 (T) costs `field_cost` mm per field_min.
            let sigma = lp.var(s.field_cost / s.field_min);
            lp.le.push((vec![(sigma, -1.0)], 0.0));
            lp.le.push((vec![(beta[k], -1.0), (sigma, -1.0)], -s.field_min));
            for &g in &gamma[k] {
                lp.le.push((vec![(g, 1.0), (beta[k], -s.cone), (sigma, -1.0)], 0.0));
                lp.le.push((vec![(g, -1.0), (beta[k], -s.cone), (sigma, -1.0)], 0.0));
            }
            // Currents: saturation and slew (the first from the actual currents).
            for q in 0..N_COILS {
                lp.bound(cur[k][q], -pl.max_current_a, pl.max_current_a);
                if k == 0 {
                    lp.bound(cur[0][q], i0[q] - pl.slew_step_a, i0[q] + pl.slew_step_a);
                } else {
                    lp.le.push((vec![(cur[k][q], 1.0), (cur[k - 1][q], -1.0)], pl.slew_step_a));
                    lp.le.push((vec![(cur[k][q], -1.0), (cur[k - 1][q], 1.0)], pl.slew_step_a));
                }
            }
            // The mean current over the step's ramp: (I_{k-1} + I_k) / 2, I_{-1} the actual.
            let mean_terms = |g: &dyn Fn(usize) -> f64| -> (Vec<(usize, f64)>, f64) {
                let mut terms: Vec<(usize, f64)> = (0..N_COILS).map(|q| (cur[k][q], 0.5 * g(q))).collect();
                let mut c0 = 0.0;
                for q in 0..N_COILS {
                    if k == 0 {
                        c0 += 0.5 * g(q) * i0[q];
                    } else {
                        terms.push((cur[k - 1][q], 0.5 * g(q)));
                    }
                }
                (terms, c0)
            };
            // Lift at most max_lift of the weight; friction.
            let (lift, lift0) = mean_terms(&|q| map[(2, q)]);
            lp.le.push((lift.clone(), s.max_lift * mg - lift0));
            let v_along = vd.dot(&along);
            if v_along.abs() > 5e-4 {
                let sign = v_along.signum();
                let mut terms: Vec<(usize, f64)> = lift.iter().map(|&(v, x)| (v, -sign * mu * x)).collect();
                terms.push((fric[k], 1.0));
                lp.eq.push((terms, -sign * mu * mg + sign * mu * lift0));
            } else {
                for sign in [1.0, -1.0] {
                    let mut terms: Vec<(usize, f64)> = lift.iter().map(|&(v, x)| (v, mu * x)).collect();
                    terms.push((fric[k], sign));
                    lp.le.push((terms, mu * mg - mu * lift0));
                }
            }
            // Motion along and across the axis.
            for (dir, drag, inertia, has_fric) in [(along, c, mass, true), (across, 2.0 * c, 1.5 * mass, false)] {
                let tau = inertia / drag;
                let alpha = (-dt / tau).exp();
                // The steady speed along dir: (F·dir I + pull·dir (1 − F_z/mg) + dpull e + f + learned) / drag.
                let (mut terms, mut c0) = mean_terms(&|q| {
                    (map[(0, q)] * dir[0] + map[(1, q)] * dir[1] - pull.dot(&dir) * map[(2, q)] / mg) / drag
                });
                for i in 0..2 {
                    terms.push((e[k][i], (gx[i] * dir[0] + gy[i] * dir[1]) / drag));
                }
                if has_fric {
                    terms.push((fric[k], 1.0 / drag));
                }
                c0 += (pull.dot(&dir) + self.learned.dot(&dir)) / drag;
                let vdd = vd.dot(&dir);
                let mut row: Vec<(usize, f64)> = (0..2).map(|i| (u[k + 1][i], dir[i])).collect();
                row.extend((0..2).map(|i| (u[k][i], -alpha * dir[i])));
                row.extend(terms.iter().map(|&(v, x)| (v, -(1.0 - alpha) * x)));
                lp.eq.push((row, -vdd + alpha * vdd + (1.0 - alpha) * c0));
                let g = tau * (1.0 - alpha);
                let mut row: Vec<(usize, f64)> = (0..2).map(|i| (e[k + 1][i], dir[i])).collect();
                row.extend((0..2).map(|i| (e[k][i], -dir[i])));
                row.extend((0..2).map(|i| (u[k][i], -g * dir[i])));
                row.extend(terms.iter().map(|&(v, x)| (v, -(dt - g) * x)));
                lp.eq.push((row, -vdd * dt + (dt - g) * c0 + g * vdd));
            }
            if k == 0 {
                first_axes = Some((along, c, 2.0 * c));
            }
        }
        for k in 1..=h {
            for i in 0..2 {
                lp.le.push((vec![(e[k][i], 1.0), (a[k - 1][i], -1.0)], 0.0));
                lp.le.push((vec![(e[k][i], -1.0), (a[k - 1][i], -1.0)], 0.0));
            }
        }
        match lp.solve() {
            Some(x) => {
                self.predicted = Some(vd + Vector2::new(x[u[1][0]], x[u[1][1]]));
                self.last_axes = first_axes;
                Currents::from_fn(|q, _| x[cur[0][q]])
            }
            None => {
                self.fails += 1;
                i0
            }
        }
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let floor = args.first().map_or("glass-box", String::as_str);
    let motion = args.get(1).map_or("rotation", String::as_str);
    let episodes: u64 = args.get(2).map_or(2, |s| s.parse().expect("EPISODES is a whole number"));
    let mut settings = Settings::default();
    let mut value = serde_json::json!({ "stomach": floor, "motion": motion });
    for kv in args.iter().skip(3) {
        let (k, v) = kv.split_once('=').expect("setting=value");
        if let Some(k) = k.strip_prefix("env.") {
            let v = serde_json::from_str(v).unwrap_or_else(|_| serde_json::Value::String(v.into()));
            value.as_object_mut().expect("a table").insert(k.into(), v);
            continue;
        }
        let x: f64 = v.parse().expect("a number");
        match k {
            "horizon" => settings.horizon = x as usize,
            "cone" => settings.cone = x,
            "field_min" => settings.field_min = x,
            "max_lift" => settings.max_lift = x,
            "lead_gain" => settings.lead_gain = x,
            "observer_gain" => settings.observer_gain = x,
            "max_learned_n" => settings.max_learned_n = x,
            "current_cost" => settings.current_cost = x,
            "field_cost" => settings.field_cost = x,
            _ => panic!("unknown setting {k}"),
        }
    }
    let config = config_for(1, &value).unwrap_or_else(|e| panic!("{e}"));
    let mut env = CapsuleTrackEnv::new(&EnvContext::new("models"), config.clone()).expect("env");
    let spec = env.spec().clone();
    let plant = Plant::new(&config, env.stomach().clone());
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
        let mut ctl = Controller::new(plant.clone(), settings.clone());
        let mut current: Option<(u32, Vec<(f64, f64)>)> = None;
        for _ in 0..spec.max_episode_steps {
            let next = ctl.next_currents(&obs);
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
