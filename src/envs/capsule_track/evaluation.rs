//! How `ferrogym eval` judges capsule tracking (paper 000): the mean translational and
//! orientational errors over the last 100 motions (the training criterion: 3.0 mm and
//! 0.05 rad), and the mean reward over the workspace in 600 cells of 1 cm² (Fig. 5).

use std::path::Path;

use crate::envs::evaluation::{Metrics, MetricsReport, StepView};
use crate::envs::EnvSpec;
use crate::Result;

/// Heatmap columns (x, 1 cm each over −15…15 cm).
pub const HEAT_NX: usize = 30;
/// Heatmap rows (y, 1 cm each over −10…10 cm).
pub const HEAT_NY: usize = 20;
/// Motions the criterion averages over.
pub const CRITERION_MOTIONS: usize = 100;
/// The paper's criterion: mean translational error (mm) over the last 100 motions.
pub const CRITERION_TRANSLATION_MM: f64 = 3.0;
/// The paper's criterion: mean orientational error (rad) over the last 100 motions.
pub const CRITERION_ORIENTATION_RAD: f64 = 0.05;

/// Per-motion tracking errors and the reward map over the workspace.
pub struct TrackingMetrics {
    idx: [usize; 5],
    /// Per env, the motion in progress: (motion id, summed errors mm and rad, steps).
    current: Vec<Option<(f32, f64, f64, u32)>>,
    /// Finished motions in order: (mean translational error mm, mean orientational error rad).
    pub motions: Vec<(f64, f64)>,
    /// Reward sum and step count per cell, row-major [`HEAT_NY`] rows (y) × [`HEAT_NX`] columns (x).
    pub cells: Vec<(f64, u64)>,
}

impl TrackingMetrics {
    /// For capsule-track's spec (its info names the motion, the errors and the position).
    ///
    /// # Panics
    /// When the spec lacks one of those info scalars (not capsule-track's).
    pub fn new(spec: &EnvSpec, num_envs: usize) -> TrackingMetrics {
        let names = ["motion_id", "translational_error_mm", "orientational_error_rad", "x_cm", "y_cm"];
        let idx = names.map(|n| spec.info_index(n).unwrap_or_else(|| panic!("capsule-track reports {n}")));
        TrackingMetrics {
            idx,
            current: vec![None; num_envs],
            motions: Vec::new(),
            cells: vec![(0.0, 0); HEAT_NX * HEAT_NY],
        }
    }

    /// Mean (translational mm, orientational rad) error over the last `n` motions, and how many
    /// motions that was.
    pub fn last_motions(&self, n: usize) -> (f64, f64, usize) {
        let tail = &self.motions[self.motions.len().saturating_sub(n)..];
        let c = tail.len().max(1) as f64;
        (tail.iter().map(|m| m.0).sum::<f64>() / c, tail.iter().map(|m| m.1).sum::<f64>() / c, tail.len())
    }

    /// Mean reward per visited cell, normalised to [0, 1] over the visited cells (NaN where the
    /// capsule never was), as the paper's Fig. 5 colours it.
    pub fn normalized_heatmap(&self) -> Vec<f64> {
        let means: Vec<f64> = self.cells.iter().map(|&(s, n)| if n > 0 { s / n as f64 } else { f64::NAN }).collect();
        let lo = means.iter().copied().filter(|v| v.is_finite()).fold(f64::INFINITY, f64::min);
        let hi = means.iter().copied().filter(|v| v.is_finite()).fold(f64::NEG_INFINITY, f64::max);
        means
            .iter()
            .map(|v| {
                if v.is_finite() {
                    if hi > lo {
                        (v - lo) / (hi - lo)
                    } else {
                        1.0
                    }
                } else {
                    f64::NAN
                }
            })
            .collect()
    }

    fn close_motion(&mut self, env: usize) {
        if let Some((_, st, so, n)) = self.current[env].take() {
            self.motions.push((st / f64::from(n), so / f64::from(n)));
        }
    }
}

/// For the registry entry.
pub fn make_metrics(spec: &EnvSpec, num_envs: usize) -> Box<dyn Metrics> {
    Box::new(TrackingMetrics::new(spec, num_envs))
}

impl Metrics for TrackingMetrics {
    fn observe(&mut self, step: &StepView<'_>) {
        let env = step.env;
        if step.is_first {
            self.current[env] = None;
            return;
        }
        let info = step.info;
        let (motion, et, eo) = (info[self.idx[0]], f64::from(info[self.idx[1]]), f64::from(info[self.idx[2]]));
        let (x, y) = (info[self.idx[3]], info[self.idx[4]]);
        let cx = ((x + 15.0).floor() as i64).clamp(0, HEAT_NX as i64 - 1) as usize;
        let cy = ((y + 10.0).floor() as i64).clamp(0, HEAT_NY as i64 - 1) as usize;
        let cell = &mut self.cells[cy * HEAT_NX + cx];
        cell.0 += f64::from(step.reward);
        cell.1 += 1;
        match &mut self.current[env] {
            Some(cur) if cur.0 == motion => {
                cur.1 += et;
                cur.2 += eo;
                cur.3 += 1;
            }
            _ => {
                self.close_motion(env);
                self.current[env] = Some((motion, et, eo, 1));
            }
        }
        if step.ended {
            self.close_motion(env);
        }
    }

    fn report(&self, scenario: &str, out: &Path, policy: &str) -> Result<MetricsReport> {
        let (et, eo, n) = self.last_motions(CRITERION_MOTIONS);
        let met = et <= CRITERION_TRANSLATION_MM && eo <= CRITERION_ORIENTATION_RAD;
        let png = out.join(format!("reward_heatmap_{scenario}.png"));
        crate::plot::heatmap_png(
            &png,
            &format!("{scenario}: normalised reward over the workspace, 600 cells ({policy} policy)"),
            ("x (cm)", "y (cm)"),
            (HEAT_NX, HEAT_NY),
            ((-15.0, 15.0), (-10.0, 10.0)),
            &self.normalized_heatmap(),
        )?;
        Ok(MetricsReport {
            lines: vec![
                format!(
                    "last {n} motions: translational error {et:.2} mm, orientational error {eo:.3} rad (paper's criterion: {CRITERION_TRANSLATION_MM:.1} mm and {CRITERION_ORIENTATION_RAD} rad: {})",
                    if met { "met" } else { "not met" }
                ),
                format!("wrote {}", png.display()),
            ],
            json: serde_json::json!({
                "motions": self.motions.len(), "last_motions": n, "translational_error_mm": et,
                "orientational_error_rad": eo, "criterion_met": met,
                "heatmap": png.file_name().map(|f| f.to_string_lossy().to_string()),
            }),
            histogram: None,
        })
    }
}
