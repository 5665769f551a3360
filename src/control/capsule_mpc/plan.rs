//! The plan of [`CapsuleMpc`]: the model's rows, linear in the current changes, and their
//! least-squares solution inside the slew limit's box.

use nalgebra::{DMatrix, DVector, SMatrix, Vector2, Vector3};

use super::{AxisModel, CapsuleMpc, Obs, Prediction, G};
use crate::control::qp::box_qp;
use crate::envs::capsule_track::coils::{Currents, N_COILS};
use crate::envs::capsule_track::CAPSULE_MASS_KG;

/// An affine function of the plan: `row · x + c`.
#[derive(Clone, Debug)]
struct Affine {
    row: DVector<f64>,
    c: f64,
}

impl Affine {
    fn constant(n: usize, c: f64) -> Affine {
        Affine { row: DVector::zeros(n), c }
    }
    fn scaled(&self, s: f64) -> Affine {
        Affine { row: &self.row * s, c: self.c * s }
    }
    fn plus(&self, o: &Affine) -> Affine {
        Affine { row: &self.row + &o.row, c: self.c + o.c }
    }
}

impl CapsuleMpc {
    /// The currents (A) to command now: the first step of the plan for the next `horizon`.
    pub(super) fn plan(&mut self, o: &Obs) -> Currents {
        let s = &self.settings;
        let pl = &self.plant;
        let h = s.horizon.max(1);
        let n = N_COILS * h;
        let dt = pl.dt_s;
        let mass = CAPSULE_MASS_KG;
        let params = &pl.stomach.params;
        let (c, mu) = (params.linear_damping, params.friction);
        // The desired trajectory over the horizon.
        let omega = o.wd.cross(&o.wd_rate);
        let wd_at = |k: usize| {
            let angle = omega.norm() * dt * k as f64;
            if angle < 1e-12 {
                o.wd
            } else {
                let axis = nalgebra::Unit::new_normalize(omega);
                nalgebra::Rotation3::from_axis_angle(&axis, angle) * o.wd
            }
        };
        // The capsule's axes.
        let along = {
            let a = o.w.xy();
            if a.norm() > 1e-3 {
                a.normalize()
            } else {
                Vector2::x()
            }
        };
        let across = Vector2::new(-along[1], along[0]);
        let err = o.pd.xy() - o.p.xy();
        let v_cmd_xy = o.vd.xy() + err / s.catch_up_s;
        let v_cmd_along = v_cmd_xy.dot(&along);
        let sliding = v_cmd_along.abs() > s.stick_speed_m_s;
        // Drag (N·s/m) and time constant (s) of motion along the axis (sliding: drag c, mass m)
        // or across it (rolling: drag 2c, the translation's and the roll's; inertia 1.5 m).
        let response = |is_along: bool| if is_along { (c, mass / c) } else { (2.0 * c, 1.5 * mass / (2.0 * c)) };
        let axes = [
            AxisModel {
                dir: along,
                drag: response(true).0,
                tau: response(true).1,
                friction: sliding.then(|| v_cmd_along.signum()),
                stuck: !sliding,
            },
            AxisModel { dir: across, drag: response(false).0, tau: response(false).1, friction: None, stuck: false },
        ];
        // Gravity's pull along the floor (N) where the capsule is to be by step k (the folds
        // change the slope over millimetres).
        let push_at = |k: usize| {
            let at = o.p.xy() + o.vd.xy() * (dt * k as f64);
            -pl.slope(&at, &along) * (mass * G)
        };
        // Maps at the capsule's position: field per ampere, force per ampere for each step's axis.
        let bmap = {
            let mut m = SMatrix::<f64, 3, N_COILS>::zeros();
            for k in 0..N_COILS {
                let unit = Currents::from_fn(|i, _| if i == k { 1.0 } else { 0.0 });
                m.set_column(k, &pl.coils.field(&o.p, &unit));
            }
            m
        };
        // The magnet turns with the field: its axis now, turned as the desired axis turns.
        let w_at = |k: usize| {
            let angle = omega.norm() * dt * k as f64;
            if angle < 1e-12 {
                o.w
            } else {
                nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(omega), angle) * o.w
            }
        };
        let fmaps: Vec<SMatrix<f64, 3, N_COILS>> = (1..=h)
            .map(|k| {
                // Where the capsule is to be by then (the maps change over millimetres).
                let at = o.p + Vector3::new(o.vd[0], o.vd[1], 0.0) * (dt * k as f64);
                pl.coils.wrench_map(&at, &(w_at(k) * pl.moment_am2)).fixed_rows::<3>(0).into_owned()
            })
            .collect();
        // Affine functions of the plan x = (u_1 … u_h): g · I_k (end of step k) and g · Ī_k (mean).
        let i0 = o.currents;
        let of_end = |k: usize, g: &[f64; N_COILS]| {
            let mut row = DVector::zeros(n);
            for j in 0..k {
                for q in 0..N_COILS {
                    row[N_COILS * j + q] = g[q];
                }
            }
            Affine { row, c: (0..N_COILS).map(|q| g[q] * i0[q]).sum() }
        };
        let of_mean = |k: usize, g: &[f64; N_COILS]| {
            let mut a = of_end(k, g);
            for q in 0..N_COILS {
                a.row[N_COILS * (k - 1) + q] *= 0.5;
            }
            a
        };
        // The cost's rows: (residual, weight).
        let mut rows: Vec<(Affine, f64)> = Vec::new();
        // Translation: each step, first-order motion along the capsule's axes of that step (they
        // turn with the desired axis) under the net force (coils, friction, slope, learned
        // push); the predicted position and speed against the desired ones.
        let weight_p = 1.0 / s.pos_tol_m;
        let zero = Affine::constant(n, 0.0);
        let mut v = [Affine::constant(n, o.v[0]), Affine::constant(n, o.v[1])];
        let mut p = [zero.clone(), zero.clone()]; // displacement from now, world x and y
        for k in 1..=h {
            let f = &fmaps[k - 1];
            let wk = w_at(k).xy();
            let along_k = if wk.norm() > 1e-3 { wk.normalize() } else { along };
            let across_k = Vector2::new(-along_k[1], along_k[0]);
            let mut v_next = [zero.clone(), zero.clone()];
            for (e, is_along) in [(along_k, true), (across_k, false)] {
                let g: [f64; N_COILS] = std::array::from_fn(|q| f[(0, q)] * e[0] + f[(1, q)] * e[1]);
                let mut force = of_mean(k, &g);
                force.c += (push_at(k) + self.learned).dot(&e);
                let (drag, tau) = response(is_along);
                if is_along && !sliding {
                    // Keep the axial push inside the friction cone: weigh it per μ m g.
                    rows.push((force.scaled(1.0 / (mu * mass * G).max(1e-6)), s.stick_weight));
                    continue;
                }
                if is_along {
                    let sign = v_cmd_xy.dot(&e).signum();
                    // −sign·μ·(m g − F_z): the lift takes weight off the floor.
                    let gz: [f64; N_COILS] = std::array::from_fn(|q| f[(2, q)] * sign * mu);
                    force = force.plus(&of_mean(k, &gz));
                    force.c -= sign * mu * mass * G;
                }
                let alpha = (-dt / tau).exp();
                let v_prev = v[0].scaled(e[0]).plus(&v[1].scaled(e[1]));
                let v_ss = force.scaled(1.0 / drag);
                // Exact first-order response to a force constant over the step.
                let dp = v_ss.scaled(dt).plus(&v_prev.plus(&v_ss.scaled(-1.0)).scaled(tau * (1.0 - alpha)));
                let ve = v_prev.scaled(alpha).plus(&v_ss.scaled(1.0 - alpha));
                for d in 0..2 {
                    p[d] = p[d].plus(&dp.scaled(e[d]));
                    v_next[d] = v_next[d].plus(&ve.scaled(e[d]));
                }
            }
            v = v_next;
            let target = o.pd.xy() + o.vd.xy() * (dt * k as f64) - o.p.xy();
            for d in 0..2 {
                let mut r = p[d].clone();
                r.c -= target[d];
                rows.push((r, weight_p));
                // Arrive moving at the desired speed, not through it.
                let mut rv = v[d].clone();
                rv.c -= o.vd[d];
                rows.push((rv, weight_p * s.speed_weight_s));
            }
        }
        // Field direction and magnitude at each step's end. The capsule's axis trails the field
        // by what friction, drag and gravity take from the torque; the field leads the desired
        // axis by the trail last seen (smoothed).
        let b_seen = bmap * i0;
        if b_seen.norm() > 0.2 * s.field_t {
            let trail = b_seen.normalize() - o.w;
            self.lead += (trail - self.lead) * s.lead_gain;
        }
        let lead = self.lead;
        let weight_b = 1.0 / s.ang_tol_rad;
        // Where the floor tilts the capsule away from the desired tilt, the plan may ask for
        // the floor's tilt instead (`floor_tilt`): a capsule lying on the floor rolls; one
        // lifted onto an end by the field sticks.
        let on_floor = |k: usize, w: Vector3<f64>| {
            let heading = w.xy();
            if s.floor_tilt == 0.0 || heading.norm() < 1e-6 {
                return w;
            }
            let heading = heading.normalize();
            let at = o.p.xy() + o.vd.xy() * (dt * k as f64);
            let rise = pl.slope(&at, &heading).dot(&heading); // dz per metre along the heading
            let floor = Vector3::new(heading[0], heading[1], rise).normalize();
            (w * (1.0 - s.floor_tilt) + floor * s.floor_tilt).normalize()
        };
        for k in 1..=h {
            let wd = (on_floor(k, wd_at(k)) + lead).normalize();
            // The part of the field across the desired axis (its direction's error)…
            let across_wd = nalgebra::Matrix3::identity() - wd * wd.transpose();
            let bp = across_wd * bmap;
            for comp in 0..3 {
                let g: [f64; N_COILS] = std::array::from_fn(|q| bp[(comp, q)] / s.field_t);
                rows.push((of_end(k, &g), weight_b));
            }
            // …and its size along it.
            let g: [f64; N_COILS] =
                std::array::from_fn(|q| (0..3).map(|comp| bmap[(comp, q)] * wd[comp]).sum::<f64>() / s.field_t);
            let mut r = of_end(k, &g);
            r.c -= 1.0;
            rows.push((r, s.field_mag_weight * weight_b));
        }
        // Effort: current changes and magnitudes.
        for k in 1..=h {
            for q in 0..N_COILS {
                let mut row = DVector::zeros(n);
                row[N_COILS * (k - 1) + q] = 1.0 / pl.slew_step_a;
                rows.push((Affine { row, c: 0.0 }, s.slew_weight));
                let g: [f64; N_COILS] = std::array::from_fn(|j| if j == q { 1.0 / pl.max_current_a } else { 0.0 });
                rows.push((of_end(k, &g), s.current_weight));
            }
        }
        // Normal equations of ½ Σ w² (row·x + c)².
        let mut hess = DMatrix::<f64>::zeros(n, n);
        let mut grad0 = DVector::<f64>::zeros(n);
        for (r, w) in &rows {
            let w2 = w * w;
            hess += &r.row * r.row.transpose() * w2;
            grad0 += &r.row * (r.c * w2);
        }
        let lo = DVector::from_fn(n, |i, _| {
            let q = i % N_COILS;
            if i < N_COILS {
                (-pl.slew_step_a).max(-pl.max_current_a - i0[q])
            } else {
                -pl.slew_step_a
            }
        });
        let hi = DVector::from_fn(n, |i, _| {
            let q = i % N_COILS;
            if i < N_COILS {
                pl.slew_step_a.min(pl.max_current_a - i0[q])
            } else {
                pl.slew_step_a
            }
        });
        let x0 = match self.warm.take() {
            Some(prev) if prev.len() == n => {
                let mut x = DVector::zeros(n);
                for i in 0..n - N_COILS {
                    x[i] = prev[i + N_COILS];
                }
                x
            }
            _ => DVector::zeros(n),
        };
        let x = box_qp(&hess, &grad0, &lo, &hi, x0, s.iterations);
        // Remember the first step's predicted velocities.
        let velocity: [f64; 2] = std::array::from_fn(|a| {
            let ax = &axes[a];
            if ax.stuck {
                return 0.0;
            }
            let f = &fmaps[0];
            let mut force = (push_at(1) + self.learned).dot(&ax.dir);
            let mean = i0 + x.rows(0, N_COILS).into_owned() * 0.5;
            for q in 0..N_COILS {
                force += (f[(0, q)] * ax.dir[0] + f[(1, q)] * ax.dir[1]) * mean[q];
                if let Some(sign) = ax.friction {
                    force += f[(2, q)] * sign * mu * mean[q];
                }
            }
            if let Some(sign) = ax.friction {
                force -= sign * mu * mass * G;
            }
            let alpha = (-dt / ax.tau).exp();
            alpha * o.v.xy().dot(&ax.dir) + (1.0 - alpha) * force / ax.drag
        });
        self.last = Some(Prediction { axes, velocity });
        let u1 = x.rows(0, N_COILS).into_owned();
        self.warm = Some(x);
        let next = i0 + u1;
        Currents::from_fn(|q, _| next[q])
    }
}
