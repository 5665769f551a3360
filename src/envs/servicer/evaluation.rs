//! How `ferrogym eval` judges the servicer (paper 001 sections 6–7): the longest stretch each
//! episode keeps the end-effector inside each tolerance pair, and the share of episodes that
//! hold one for at least [`SUCCESS_HOLD_S`]; the tightest equal tolerance still held in 95 % of
//! episodes ([`TOLERANCE_SWEEP`]); per scenario, the first episodes' error evolution (Figs 6, 8:
//! `errors_<scenario>.png`) and success over the grasp points on the face (Fig. 5:
//! `grasp_<scenario>.png`); plus the robustness scenarios of section 7 (with a target-radius
//! sweep and the noise levels by kind).

use crate::envs::evaluation::{EpisodeHistogram, Metrics, MetricsReport, Scenario, StepView, BASELINE};
use crate::envs::EnvSpec;
use crate::figure::{Figure, NamedLine, Panel, SeriesStyle};
use crate::Result;

/// Tolerance pairs (m, deg) reported, as in paper 001 sections 6–7 (the first is the env's
/// [`TOLERANCE`](super::TOLERANCE), which its reward and `in_tolerance` use).
pub const TOLERANCES: [(f64, f64); 4] = [(0.05, 5.0), (0.04, 4.0), (0.035, 3.5), (0.05, 10.0)];

/// Consecutive time inside a tolerance for success (s).
pub const SUCCESS_HOLD_S: f64 = 30.0;

/// The robustness scenarios of section 7 (`--scenario NAME`, or `all`).
pub const SCENARIOS: &[Scenario] = &[
    BASELINE,
    Scenario { name: "sync-error", patch: r#"{"sync_error_deg_s": 0.5}"# },
    Scenario { name: "large-target", patch: r#"{"target_radius_m": 0.645}"# },
    // The radius sweep: the thesis found no change up to r = 64.5 cm (trained at 50 cm).
    Scenario { name: "radius-0.55", patch: r#"{"target_radius_m": 0.55}"# },
    Scenario { name: "radius-0.6", patch: r#"{"target_radius_m": 0.6}"# },
    Scenario { name: "radius-0.7", patch: r#"{"target_radius_m": 0.7}"# },
    Scenario { name: "radius-0.8", patch: r#"{"target_radius_m": 0.8}"# },
    Scenario { name: "radius-0.9", patch: r#"{"target_radius_m": 0.9}"# },
    Scenario { name: "radius-1.0", patch: r#"{"target_radius_m": 1.0}"# },
    Scenario { name: "nav-noise", patch: r#"{"nav_noise": 0.01}"# },
    // The thesis' split of navigation uncertainty, three levels each (σ of the offset and of the
    // per-step noise).
    Scenario { name: "joint-noise-low", patch: r#"{"joint_noise": 0.005}"# },
    Scenario { name: "joint-noise-mid", patch: r#"{"joint_noise": 0.01}"# },
    Scenario { name: "joint-noise-high", patch: r#"{"joint_noise": 0.03}"# },
    Scenario { name: "ee-noise-low", patch: r#"{"ee_noise": 0.005}"# },
    Scenario { name: "ee-noise-mid", patch: r#"{"ee_noise": 0.01}"# },
    Scenario { name: "ee-noise-high", patch: r#"{"ee_noise": 0.03}"# },
    Scenario { name: "locked-joint-1", patch: r#"{"locked_joint": 1}"# },
    Scenario { name: "locked-joint-2", patch: r#"{"locked_joint": 2}"# },
    Scenario { name: "locked-joint-3", patch: r#"{"locked_joint": 3}"# },
    Scenario { name: "locked-joint-4", patch: r#"{"locked_joint": 4}"# },
    Scenario { name: "locked-joint-5", patch: r#"{"locked_joint": 5}"# },
    Scenario { name: "locked-joint-6", patch: r#"{"locked_joint": 6}"# },
    Scenario { name: "locked-joint-7", patch: r#"{"locked_joint": 7}"# },
    Scenario { name: "multi-axis", patch: r#"{"multi_axis": true}"# },
];

/// The longest stretch (s) during which both errors stay within the tolerances, given per-step
/// errors sampled every `dt` seconds. A step counts when position ≤ `tol_m` and attitude ≤ `tol_deg`.
pub fn longest_stretch_s(position_m: &[f32], attitude_deg: &[f32], dt: f64, tol_m: f64, tol_deg: f64) -> f64 {
    let (mut best, mut run) = (0usize, 0usize);
    // Compare in f32, the precision the errors are reported in (0.05 m stays 0.05 m).
    let (tol_m, tol_deg) = (tol_m as f32, tol_deg as f32);
    for (p, a) in position_m.iter().zip(attitude_deg) {
        if *p <= tol_m && *a <= tol_deg {
            run += 1;
            best = best.max(run);
        } else {
            run = 0;
        }
    }
    best as f64 * dt
}

/// Equal tolerances (t cm, t deg) over which `ferrogym eval` sweeps to find the tightest one the
/// policy still holds for [`SUCCESS_HOLD_S`] (the thesis' "{5 cm, 5 deg} limit", section 8).
pub const TOLERANCE_SWEEP: [f64; 10] = [0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 4.5, 5.0];

/// The success rate the tightest tolerance of [`TOLERANCE_SWEEP`] must reach.
pub const SWEEP_SUCCESS: f64 = 0.95;

/// Episodes whose error evolution is plotted per scenario (paper 001's Figs 6 and 8).
pub const PLOTTED_EPISODES: usize = 5;

/// Tolerance stretches per episode (see the module docs).
pub struct ToleranceMetrics {
    position: usize,
    attitude: usize,
    grasp: Option<(usize, usize)>,
    dt: f64,
    traces: Vec<(Vec<f32>, Vec<f32>)>,
    /// Per counted episode, in the order they ended: the longest stretch (s) inside each of
    /// [`TOLERANCES`].
    pub stretches: Vec<[f64; TOLERANCES.len()]>,
    /// Per counted episode: the longest stretch (s) inside each of [`TOLERANCE_SWEEP`].
    pub sweep: Vec<[f64; TOLERANCE_SWEEP.len()]>,
    /// Per counted episode: the grasp point on the face (m, target frame).
    pub grasps: Vec<(f64, f64)>,
    /// The first [`PLOTTED_EPISODES`] counted episodes' error traces (position m, attitude deg).
    pub examples: Vec<(Vec<f32>, Vec<f32>)>,
}

impl ToleranceMetrics {
    /// For the servicer's spec (its info names the two errors).
    ///
    /// # Panics
    /// When the spec lacks `position_error_m` or `attitude_error_deg` (not the servicer's).
    pub fn new(spec: &EnvSpec, num_envs: usize) -> ToleranceMetrics {
        let index = |n: &str| spec.info_index(n).unwrap_or_else(|| panic!("servicer-sync reports {n}"));
        let steps = spec.max_episode_steps as usize;
        let grasp = spec.info_index("grasp_x_m").zip(spec.info_index("grasp_y_m"));
        ToleranceMetrics {
            position: index("position_error_m"),
            attitude: index("attitude_error_deg"),
            grasp,
            dt: spec.control_period_s,
            traces: (0..num_envs).map(|_| (Vec::with_capacity(steps), Vec::with_capacity(steps))).collect(),
            stretches: Vec::new(),
            sweep: Vec::new(),
            grasps: Vec::new(),
            examples: Vec::new(),
        }
    }

    /// Share of episodes that held each tolerance for at least [`SUCCESS_HOLD_S`].
    pub fn success_rates(&self) -> [f64; TOLERANCES.len()] {
        let n = self.stretches.len().max(1) as f64;
        std::array::from_fn(|t| self.stretches.iter().filter(|s| held(s[t])).count() as f64 / n)
    }

    /// Share of episodes that held each tolerance of [`TOLERANCE_SWEEP`].
    pub fn sweep_rates(&self) -> [f64; TOLERANCE_SWEEP.len()] {
        let n = self.sweep.len().max(1) as f64;
        std::array::from_fn(|t| self.sweep.iter().filter(|s| held(s[t])).count() as f64 / n)
    }

    /// The tightest tolerance of [`TOLERANCE_SWEEP`] (cm = deg) held in at least
    /// [`SWEEP_SUCCESS`] of the episodes, if any.
    pub fn tightest(&self) -> Option<f64> {
        let rates = self.sweep_rates();
        (!self.sweep.is_empty())
            .then(|| TOLERANCE_SWEEP.iter().zip(rates).find(|(_, r)| *r >= SWEEP_SUCCESS).map(|(t, _)| *t))
            .flatten()
    }

    /// The error evolution of the first episodes (Figs 6/8) and, when the spec reports grasp
    /// points, success over the face (Fig. 5), by file name.
    fn figures(&self, scenario: &str, policy: &str) -> Vec<(String, Figure)> {
        let mut files = Vec::new();
        // A policy folder's last component is name enough for a title.
        let policy = policy.trim_end_matches('/').rsplit('/').next().unwrap_or(policy);
        if !self.examples.is_empty() {
            let series = |which: usize, scale: f64| -> Vec<NamedLine> {
                self.examples
                    .iter()
                    .enumerate()
                    .map(|(k, (p, a))| {
                        let v = if which == 0 { p } else { a };
                        let points =
                            v.iter().enumerate().map(|(i, e)| ((i + 1) as f64 * self.dt, f64::from(*e) * scale, 0.0));
                        (format!("episode {}", k + 1), points.collect())
                    })
                    .collect()
            };
            // The full range, then the same traces shown up to 3× the tolerance (the thesis' figures
            // zoom onto the tolerance band).
            let clip = |series: Vec<NamedLine>, top: f64| -> Vec<NamedLine> {
                series
                    .into_iter()
                    .map(|(n, v)| (n, v.into_iter().map(|(x, y, b)| (x, y.min(top), b)).collect()))
                    .collect()
            };
            let panel = |title: String, y: &str, series, tol: f64, unit: &str| Panel {
                title,
                x_label: "time (s)".into(),
                y_label: y.into(),
                series,
                bands: Vec::new(),
                hline: Some((tol, format!("{tol} {unit} tolerance"))),
                style: SeriesStyle::Lines,
            };
            let (tol_cm, tol_deg) = (TOLERANCES[0].0 * 100.0, TOLERANCES[0].1);
            let name = format!("errors_{scenario}.png");
            let figure = Figure::Panels {
                title: format!(
                    "{scenario}: end-effector errors of the first {} episodes ({policy}; cf. paper 001 Figs 6, 8)",
                    self.examples.len()
                ),
                cols: 2,
                panels: vec![
                    panel("position error".into(), "‖r̃‖ (cm)", series(0, 100.0), tol_cm, "cm"),
                    panel("attitude error".into(), "θ̃ (deg)", series(1, 1.0), tol_deg, "deg"),
                    panel(
                        format!("position error, shown up to {} cm", 3.0 * tol_cm),
                        "‖r̃‖ (cm)",
                        clip(series(0, 100.0), 3.0 * tol_cm),
                        tol_cm,
                        "cm",
                    ),
                    panel(
                        format!("attitude error, shown up to {} deg", 3.0 * tol_deg),
                        "θ̃ (deg)",
                        clip(series(1, 1.0), 3.0 * tol_deg),
                        tol_deg,
                        "deg",
                    ),
                ],
            };
            files.push((name, figure));
        }
        if self.grasp.is_some() && !self.grasps.is_empty() {
            let (mut ok, mut failed) = (Vec::new(), Vec::new());
            for (g, s) in self.grasps.iter().zip(&self.stretches) {
                if held(s[0]) {
                    ok.push(*g)
                } else {
                    failed.push(*g)
                }
            }
            let reach = self.grasps.iter().map(|(x, y)| x.hypot(*y)).fold(0.0f64, f64::max);
            let name = format!("grasp_{scenario}.png");
            let figure = Figure::Scatter {
                title: format!("{scenario}: {{5 cm, 5°}} held ≥ 30 s, by grasp point"),
                labels: ("x on the face (m)".into(), "y on the face (m)".into()),
                groups: vec![("held".to_string(), ok), ("not held".to_string(), failed)],
                half_range: (reach * 1.1).max(0.1),
                outline: None,
            };
            files.push((name, figure));
        }
        files
    }
}

/// Held the tolerance long enough for success (the stretches are multiples of the agent step).
fn held(stretch_s: f64) -> bool {
    stretch_s + 1e-9 >= SUCCESS_HOLD_S
}

/// For the registry entry.
pub fn make_metrics(spec: &EnvSpec, num_envs: usize) -> Box<dyn Metrics> {
    Box::new(ToleranceMetrics::new(spec, num_envs))
}

impl Metrics for ToleranceMetrics {
    fn observe(&mut self, step: &StepView<'_>) {
        let (position, attitude) = &mut self.traces[step.env];
        if step.is_first {
            position.clear();
            attitude.clear();
            return;
        }
        position.push(step.info[self.position]);
        attitude.push(step.info[self.attitude]);
        if step.ended && step.counted {
            let dt = self.dt;
            self.stretches.push(TOLERANCES.map(|(m, d)| longest_stretch_s(position, attitude, dt, m, d)));
            self.sweep.push(TOLERANCE_SWEEP.map(|t| longest_stretch_s(position, attitude, dt, t / 100.0, t)));
            if let Some((x, y)) = self.grasp {
                self.grasps.push((f64::from(step.info[x]), f64::from(step.info[y])));
            }
            if self.examples.len() < PLOTTED_EPISODES {
                self.examples.push((position.clone(), attitude.clone()));
            }
        }
    }

    fn report(&self, scenario: &str, policy: &str) -> Result<MetricsReport> {
        let rates = self.success_rates();
        let sweep = self.sweep_rates();
        let tightest = self.tightest();
        let figures = self.figures(scenario, policy);
        let files: Vec<&str> = figures.iter().map(|(name, _)| name.as_str()).collect();
        let line = TOLERANCES
            .iter()
            .zip(&rates)
            .map(|((m, d), r)| format!("{{{:.1} cm, {} deg}} {:>5.1}%", m * 100.0, d, r * 100.0))
            .collect::<Vec<_>>()
            .join("  ");
        Ok(MetricsReport {
            lines: vec![
                format!("held ≥ {SUCCESS_HOLD_S} s within: {line}"),
                match tightest {
                    Some(t) => {
                        format!("tightest {{t cm, t deg}} held in ≥ {:.0}% of episodes: t = {t}", SWEEP_SUCCESS * 100.0)
                    }
                    None => format!(
                        "no {{t cm, t deg}} with t ≤ {} held in ≥ {:.0}% of episodes",
                        TOLERANCE_SWEEP[TOLERANCE_SWEEP.len() - 1],
                        SWEEP_SUCCESS * 100.0
                    ),
                },
            ],
            json: serde_json::json!({
                "success_hold_s": SUCCESS_HOLD_S,
                "tolerances_m_deg": TOLERANCES,
                "success_rate": rates,
                "longest_stretch_s": self.stretches,
                "tolerance_sweep_cm_deg": TOLERANCE_SWEEP,
                "tolerance_sweep_success_rate": sweep,
                "tightest_tolerance_cm_deg": tightest,
                "grasp_points_m": self.grasps,
                "figures": files,
            }),
            histogram: Some(EpisodeHistogram {
                file: "longest_stretch.png",
                title: "servicer-sync: longest stretch within {5 cm, 5 deg} per episode".into(),
                x_label: "longest consecutive time within tolerance (s)".into(),
                x_min_range: SUCCESS_HOLD_S * 2.0,
                values: self.stretches.iter().map(|s| s[0]).collect(),
            }),
            figures,
        })
    }
}
