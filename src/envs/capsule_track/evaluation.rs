//! How `ferrogym eval` judges capsule tracking (paper 000): the mean translational and
//! orientational errors over the last 100 motions (the training criterion: 3.0 mm and
//! 0.05 rad), each motion's error read two ways — the mean over every step of the motion (what
//! the criterion uses: the strictest reading of the paper's "executed motions") and the error
//! at its last step (where it ended against where it should have) — the mean reward over the workspace in 600 cells of 1 cm² (Fig. 5), and the speed
//! statistics of the executed motions (max and mean ± std of the capsule's linear and angular
//! speed over every step, as section III.C reports them: 2.75 cm/s max, 0.72 ± 0.28 cm/s and
//! 0.86 rad/s max, 0.42 ± 0.29 rad/s in guided training).

use std::path::Path;

use crate::envs::evaluation::{Metrics, MetricsReport, StepView};
use crate::envs::EnvSpec;
use crate::figure::Figure;
use crate::Result;

/// Heatmap columns (x, 1 cm each over −15…15 cm).
pub const HEAT_NX: usize = 30;
/// Heatmap rows (y, 1 cm each over −10…10 cm).
pub const HEAT_NY: usize = 20;
/// The colour scale of every reward heatmap: mean reward per step from −20 (blue) to 0 (red,
/// perfect tracking), one scale for all so that heatmaps of one policy over training, or of two
/// policies, compare (the paper's Fig. 5 shows the reward rising over training time). −20 is
/// about a capsule 10 cm off with its axis 1.5 rad off under eq. 2's default weights.
pub const HEAT_SCALE: (f64, f64) = (-20.0, 0.0);
/// Motions the criterion averages over.
pub const CRITERION_MOTIONS: usize = 100;
/// The paper's criterion: mean translational error (mm) over the last 100 motions.
pub const CRITERION_TRANSLATION_MM: f64 = 3.0;
/// The paper's criterion: mean orientational error (rad) over the last 100 motions.
pub const CRITERION_ORIENTATION_RAD: f64 = 0.05;

/// One finished motion's errors.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MotionErrors {
    /// Mean translational error over its steps (mm).
    pub mean_mm: f64,
    /// Mean orientational error over its steps (rad).
    pub mean_rad: f64,
    /// Translational error at its last step (mm).
    pub end_mm: f64,
    /// Orientational error at its last step (rad).
    pub end_rad: f64,
}

/// A motion in progress: its id, summed errors (mm, rad), steps, and the last step's errors.
#[derive(Clone, Copy, Debug)]
struct OpenMotion {
    id: f32,
    sum: (f64, f64),
    steps: u32,
    last: (f64, f64),
}

/// Per-motion tracking errors and the reward map over the workspace.
pub struct TrackingMetrics {
    idx: [usize; 5],
    /// Per env, the motion in progress.
    current: Vec<Option<OpenMotion>>,
    /// Finished motions in order.
    pub motions: Vec<MotionErrors>,
    /// Reward sum and step count per cell, row-major [`HEAT_NY`] rows (y) × [`HEAT_NX`] columns (x).
    pub cells: Vec<(f64, u64)>,
    /// The capsule's linear speed (cm/s) over every step.
    pub linear_speed: SpeedStats,
    /// The capsule's angular speed (rad/s) over every step.
    pub angular_speed: SpeedStats,
    speed_idx: Option<(usize, usize)>,
}

/// Max, mean and standard deviation of a speed over steps (Welford's running moments).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SpeedStats {
    /// Samples.
    pub n: u64,
    /// Largest sample.
    pub max: f64,
    mean: f64,
    m2: f64,
}

impl SpeedStats {
    /// Folds in one sample.
    pub fn add(&mut self, x: f64) {
        self.n += 1;
        self.max = if self.n == 1 { x } else { self.max.max(x) };
        let d = x - self.mean;
        self.mean += d / self.n as f64;
        self.m2 += d * (x - self.mean);
    }

    /// The mean (0 with no samples).
    pub fn mean(&self) -> f64 {
        self.mean
    }

    /// The population standard deviation (0 with fewer than two samples).
    pub fn std(&self) -> f64 {
        if self.n > 1 {
            (self.m2 / self.n as f64).sqrt()
        } else {
            0.0
        }
    }

    fn json(&self) -> serde_json::Value {
        serde_json::json!({"steps": self.n, "max": self.max, "mean": self.mean(), "std": self.std()})
    }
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
            linear_speed: SpeedStats::default(),
            angular_speed: SpeedStats::default(),
            speed_idx: spec.info_index("speed_cm_s").zip(spec.info_index("angular_speed_rad_s")),
        }
    }

    /// The means over the last `n` motions of each of their errors, and how many motions that
    /// was.
    pub fn last_motions(&self, n: usize) -> (MotionErrors, usize) {
        let tail = &self.motions[self.motions.len().saturating_sub(n)..];
        let c = tail.len().max(1) as f64;
        let mean = |f: fn(&MotionErrors) -> f64| tail.iter().map(f).sum::<f64>() / c;
        let errors = MotionErrors {
            mean_mm: mean(|m| m.mean_mm),
            mean_rad: mean(|m| m.mean_rad),
            end_mm: mean(|m| m.end_mm),
            end_rad: mean(|m| m.end_rad),
        };
        (errors, tail.len())
    }

    /// Mean reward per visited cell on the shared [`HEAT_SCALE`], mapped to [0, 1] (clamped;
    /// NaN where the capsule never was).
    pub fn scaled_heatmap(&self) -> Vec<f64> {
        let (lo, hi) = HEAT_SCALE;
        self.cells
            .iter()
            .map(|&(s, n)| if n > 0 { ((s / n as f64 - lo) / (hi - lo)).clamp(0.0, 1.0) } else { f64::NAN })
            .collect()
    }

    fn close_motion(&mut self, env: usize) {
        if let Some(m) = self.current[env].take() {
            let n = f64::from(m.steps);
            self.motions.push(MotionErrors {
                mean_mm: m.sum.0 / n,
                mean_rad: m.sum.1 / n,
                end_mm: m.last.0,
                end_rad: m.last.1,
            });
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
        if let Some((lin, ang)) = self.speed_idx {
            self.linear_speed.add(f64::from(info[lin]));
            self.angular_speed.add(f64::from(info[ang]));
        }
        match &mut self.current[env] {
            Some(cur) if cur.id == motion => {
                cur.sum.0 += et;
                cur.sum.1 += eo;
                cur.steps += 1;
                cur.last = (et, eo);
            }
            _ => {
                self.close_motion(env);
                self.current[env] = Some(OpenMotion { id: motion, sum: (et, eo), steps: 1, last: (et, eo) });
            }
        }
        if step.ended {
            self.close_motion(env);
        }
    }

    fn report(&self, scenario: &str, policy: &str) -> Result<MetricsReport> {
        let (e, n) = self.last_motions(CRITERION_MOTIONS);
        let (et, eo) = (e.mean_mm, e.mean_rad);
        let met = et <= CRITERION_TRANSLATION_MM && eo <= CRITERION_ORIENTATION_RAD;
        // A run folder's own name says which policy; its whole path would not fit the title.
        let who = Path::new(policy).file_name().map_or(policy.into(), |n| n.to_string_lossy());
        let file = format!("reward_heatmap_{scenario}.png");
        let heatmap = Figure::Heatmap {
            title: format!("{scenario}: reward per step over 600 cells ({who} policy)"),
            labels: ("x (cm)".into(), "y (cm)".into()),
            cells: (HEAT_NX, HEAT_NY),
            ranges: ((-15.0, 15.0), (-10.0, 10.0)),
            values: self.scaled_heatmap(),
            bar: HEAT_SCALE,
        };
        Ok(MetricsReport {
            lines: vec![
                format!(
                    "last {n} motions: translational error {et:.2} mm, orientational error {eo:.3} rad (paper's criterion: {CRITERION_TRANSLATION_MM:.1} mm and {CRITERION_ORIENTATION_RAD} rad: {})",
                    if met { "met" } else { "not met" }
                ),
                format!(
                    "  at the motions' ends: translational error {:.2} mm, orientational error {:.3} rad (the criterion uses the means along the motions above)",
                    e.end_mm, e.end_rad
                ),
                format!(
                    "executed motions: linear speed max {:.2} cm/s, {:.2} ± {:.2} cm/s; angular speed max {:.2} rad/s, {:.2} ± {:.2} rad/s",
                    self.linear_speed.max,
                    self.linear_speed.mean(),
                    self.linear_speed.std(),
                    self.angular_speed.max,
                    self.angular_speed.mean(),
                    self.angular_speed.std()
                ),
            ],
            json: serde_json::json!({
                "motions": self.motions.len(), "last_motions": n, "translational_error_mm": et,
                "orientational_error_rad": eo, "criterion_met": met,
                "end_translational_error_mm": e.end_mm, "end_orientational_error_rad": e.end_rad,
                "heatmap": file,
                "heatmap_scale_reward_per_step": HEAT_SCALE,
                "linear_speed_cm_s": self.linear_speed.json(),
                "angular_speed_rad_s": self.angular_speed.json(),
            }),
            histogram: None,
            figures: vec![(file, heatmap)],
        })
    }
}

#[cfg(test)]
mod tests {
    use super::SpeedStats;

    #[test]
    fn speed_stats_match_the_closed_form_moments() {
        let xs = [0.5, 1.5, 2.0, 0.0, 3.0];
        let mut s = SpeedStats::default();
        xs.iter().for_each(|&x| s.add(x));
        let mean = xs.iter().sum::<f64>() / 5.0;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / 5.0;
        assert_eq!((s.n, s.max), (5, 3.0));
        assert!((s.mean() - mean).abs() < 1e-12 && (s.std() - var.sqrt()).abs() < 1e-12);
        assert_eq!(SpeedStats::default().std(), 0.0);
    }
}
