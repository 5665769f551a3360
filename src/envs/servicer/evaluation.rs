//! How `ferrogym eval` judges the servicer (paper 001 sections 6–7): the longest stretch each
//! episode keeps the end-effector inside each tolerance pair, and the share of episodes that
//! hold one for at least [`SUCCESS_HOLD_S`]; plus the robustness scenarios of section 7.

use std::path::Path;

use crate::envs::evaluation::{EpisodeHistogram, Metrics, MetricsReport, Scenario, StepView, BASELINE};
use crate::envs::EnvSpec;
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

/// Tolerance stretches per episode (see the module docs).
pub struct ToleranceMetrics {
    position: usize,
    attitude: usize,
    dt: f64,
    traces: Vec<(Vec<f32>, Vec<f32>)>,
    /// Per counted episode, in the order they ended: the longest stretch (s) inside each of
    /// [`TOLERANCES`].
    pub stretches: Vec<[f64; TOLERANCES.len()]>,
}

impl ToleranceMetrics {
    /// For the servicer's spec (its info names the two errors).
    ///
    /// # Panics
    /// When the spec lacks `position_error_m` or `attitude_error_deg` (not the servicer's).
    pub fn new(spec: &EnvSpec, num_envs: usize) -> ToleranceMetrics {
        let index = |n: &str| spec.info_index(n).unwrap_or_else(|| panic!("servicer-sync reports {n}"));
        let steps = spec.max_episode_steps as usize;
        ToleranceMetrics {
            position: index("position_error_m"),
            attitude: index("attitude_error_deg"),
            dt: spec.control_period_s,
            traces: (0..num_envs).map(|_| (Vec::with_capacity(steps), Vec::with_capacity(steps))).collect(),
            stretches: Vec::new(),
        }
    }

    /// Share of episodes that held each tolerance for at least [`SUCCESS_HOLD_S`].
    pub fn success_rates(&self) -> [f64; TOLERANCES.len()] {
        let n = self.stretches.len().max(1) as f64;
        std::array::from_fn(|t| self.stretches.iter().filter(|s| s[t] + 1e-9 >= SUCCESS_HOLD_S).count() as f64 / n)
    }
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
        }
    }

    fn report(&self, _scenario: &str, _out: &Path, _policy: &str) -> Result<MetricsReport> {
        let rates = self.success_rates();
        let line = TOLERANCES
            .iter()
            .zip(&rates)
            .map(|((m, d), r)| format!("{{{:.1} cm, {} deg}} {:>5.1}%", m * 100.0, d, r * 100.0))
            .collect::<Vec<_>>()
            .join("  ");
        Ok(MetricsReport {
            lines: vec![format!("held ≥ {SUCCESS_HOLD_S} s within: {line}")],
            json: serde_json::json!({
                "success_hold_s": SUCCESS_HOLD_S,
                "tolerances_m_deg": TOLERANCES,
                "success_rate": rates,
                "longest_stretch_s": self.stretches,
            }),
            histogram: Some(EpisodeHistogram {
                file: "longest_stretch.png",
                title: "servicer-sync: longest stretch within {5 cm, 5 deg} per episode".into(),
                x_label: "longest consecutive time within tolerance (s)".into(),
                x_min_range: SUCCESS_HOLD_S * 2.0,
                values: self.stretches.iter().map(|s| s[0]).collect(),
            }),
        })
    }
}
