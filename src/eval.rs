//! Monte Carlo evaluation of a policy on a batch: episode returns, and, for envs that report
//! end-effector errors (`position_error_m`, `attitude_error_deg`), the longest stretch inside
//! each tolerance pair — the success criterion of paper 001 (≥ 30 s inside {5 cm, 5 deg}).

use rand::Rng;
use serde::Serialize;

use crate::batch::Batch;
use crate::envs::{servicer::longest_stretch_s, EnvSpec};
use crate::rng::seeded_rng;
use crate::Result;

/// Tolerance pairs (m, deg) reported, as in paper 001 sections 6–7.
pub const TOLERANCES: [(f64, f64); 4] = [(0.05, 5.0), (0.04, 4.0), (0.035, 3.5), (0.05, 10.0)];

/// Something that chooses actions for rows of observations.
pub trait Actor {
    /// Writes one action row per observation row (`obs` rows × O → `actions` rows × A).
    fn act(&mut self, obs: &[f32], actions: &mut [f32]);
}

/// All-zero actions.
pub struct ZeroActor;

impl Actor for ZeroActor {
    fn act(&mut self, _obs: &[f32], actions: &mut [f32]) {
        actions.fill(0.0);
    }
}

/// Uniform actions within the bounds, from a seeded stream.
pub struct RandomActor {
    rng: crate::rng::EnvRng,
    low: Vec<f32>,
    high: Vec<f32>,
}

impl RandomActor {
    /// Uniform within `spec`'s action bounds, seeded.
    pub fn new(spec: &EnvSpec, seed: u64) -> RandomActor {
        RandomActor { rng: seeded_rng(seed), low: spec.action.low.clone(), high: spec.action.high.clone() }
    }
}

impl Actor for RandomActor {
    fn act(&mut self, _obs: &[f32], actions: &mut [f32]) {
        let a = self.low.len();
        for (j, v) in actions.iter_mut().enumerate() {
            *v = self.rng.gen_range(self.low[j % a]..=self.high[j % a]);
        }
    }
}

/// One finished episode.
#[derive(Clone, Debug, Serialize)]
pub struct EpisodeRecord {
    /// Env that ran it.
    pub env: u32,
    /// Sum of rewards.
    pub episode_return: f64,
    /// Env steps.
    pub length: u32,
    /// Why it ended.
    pub end_reason: String,
    /// Longest time (s) inside each of [`TOLERANCES`]; empty when the env reports no errors.
    pub longest_stretch_s: Vec<f64>,
    /// The info scalars of the episode's last step, in the spec's order (task metrics such as
    /// the final distance to the goal).
    pub final_info: Vec<f32>,
}

/// Runs `episodes` episodes with `policy` on a batch in next-step autoreset mode and returns them
/// in the order they finished.
///
/// # Errors
/// Batch errors.
pub fn run_episodes(
    batch: &mut Batch,
    episodes: usize,
    seed: u64,
    policy: &mut dyn Actor,
    observe: &mut dyn FnMut(&crate::batch::BatchOutput),
    mut progress: impl FnMut(usize),
) -> Result<Vec<EpisodeRecord>> {
    let spec: EnvSpec = batch.spec().clone();
    let (n, a, k) = (batch.num_envs(), spec.action.size(), spec.info.len());
    let errs = spec.info_index("position_error_m").zip(spec.info_index("attitude_error_deg"));
    let mut traces: Vec<(Vec<f32>, Vec<f32>)> = vec![(Vec::new(), Vec::new()); n];
    let mut done = Vec::with_capacity(episodes);
    let mut actions = vec![0.0f32; n * a];
    let mut obs = batch.reset(None, Some(seed))?.obs.clone();
    while done.len() < episodes {
        policy.act(&obs, &mut actions);
        let out = batch.step(&actions)?;
        observe(out);
        let o = obs.len();
        obs.copy_from_slice(&out.obs[..o]);
        for i in 0..n {
            if out.is_first[i] {
                traces[i].0.clear();
                traces[i].1.clear();
                continue;
            }
            if let Some((p, q)) = errs {
                traces[i].0.push(out.info[i * k + p]);
                traces[i].1.push(out.info[i * k + q]);
            }
            if (out.terminated[i] || out.truncated[i]) && done.len() < episodes {
                let longest = if errs.is_some() {
                    TOLERANCES
                        .iter()
                        .map(|&(m, d)| longest_stretch_s(&traces[i].0, &traces[i].1, spec.control_period_s, m, d))
                        .collect()
                } else {
                    Vec::new()
                };
                done.push(EpisodeRecord {
                    env: i as u32,
                    episode_return: out.episode_return[i],
                    length: out.episode_length[i],
                    end_reason: out.end_reason[i].map(|e| e.describe()).unwrap_or_default(),
                    longest_stretch_s: longest,
                    final_info: out.info[i * k..(i + 1) * k].to_vec(),
                });
                progress(done.len());
            }
        }
    }
    Ok(done)
}

/// Summary of a set of episodes.
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    /// Episodes.
    pub episodes: usize,
    /// Mean return.
    pub mean_return: f64,
    /// Standard deviation of the return.
    pub std_return: f64,
    /// Mean length (env steps).
    pub mean_length: f64,
    /// Per tolerance pair of [`TOLERANCES`]: fraction of episodes with a stretch ≥ `hold_s`.
    pub success_rate: Vec<f64>,
    /// Mean over episodes of each info scalar at the episode's last step.
    pub final_info_mean: Vec<f64>,
}

/// Summarises episodes; success needs `hold_s` seconds inside a tolerance.
pub fn summarize(records: &[EpisodeRecord], hold_s: f64) -> Summary {
    let n = records.len().max(1) as f64;
    let mean = records.iter().map(|r| r.episode_return).sum::<f64>() / n;
    let var = records.iter().map(|r| (r.episode_return - mean).powi(2)).sum::<f64>() / n;
    let tol = records.first().map_or(0, |r| r.longest_stretch_s.len());
    Summary {
        episodes: records.len(),
        mean_return: mean,
        std_return: var.sqrt(),
        mean_length: records.iter().map(|r| f64::from(r.length)).sum::<f64>() / n,
        success_rate: (0..tol)
            .map(|t| records.iter().filter(|r| r.longest_stretch_s[t] + 1e-9 >= hold_s).count() as f64 / n)
            .collect(),
        final_info_mean: (0..records.first().map_or(0, |r| r.final_info.len()))
            .map(|j| records.iter().map(|r| f64::from(r.final_info[j])).sum::<f64>() / n)
            .collect(),
    }
}

/// Per-motion tracking errors and a reward map over the workspace, for envs that report
/// `motion_id`, `translational_error_mm`, `orientational_error_rad`, `x_cm` and `y_cm`
/// (capsule-track): paper 000's training criterion (mean errors over the last 100 motions) and
/// its Fig. 5 heatmap (the 30 × 20 cm workspace in 600 cells of 1 cm²).
pub struct TrackingStats {
    idx: [usize; 5],
    current: Vec<Option<(f32, f64, f64, u32)>>,
    /// Finished motions in order: (mean translational error mm, mean orientational error rad).
    pub motions: Vec<(f64, f64)>,
    /// Reward sum and step count per cell, row-major 20 rows (y) × 30 columns (x).
    pub cells: Vec<(f64, u64)>,
}

/// Heatmap columns (x, 1 cm each over −15…15 cm).
pub const HEAT_NX: usize = 30;
/// Heatmap rows (y, 1 cm each over −10…10 cm).
pub const HEAT_NY: usize = 20;

impl TrackingStats {
    /// For an env with the needed info scalars; None otherwise.
    pub fn for_spec(spec: &EnvSpec, num_envs: usize) -> Option<TrackingStats> {
        let names = ["motion_id", "translational_error_mm", "orientational_error_rad", "x_cm", "y_cm"];
        let mut idx = [0; 5];
        for (k, n) in names.iter().enumerate() {
            idx[k] = spec.info_index(n)?;
        }
        Some(TrackingStats { idx, current: vec![None; num_envs], motions: Vec::new(), cells: vec![(0.0, 0); HEAT_NX * HEAT_NY] })
    }

    /// Folds in one batch step (next-step autoreset rows).
    pub fn observe(&mut self, out: &crate::batch::BatchOutput, k: usize) {
        for i in 0..out.rows {
            let env = out.env_ids[i] as usize;
            if out.is_first[i] {
                self.current[env] = None;
                continue;
            }
            let info = &out.info[i * k..(i + 1) * k];
            let (m, et, eo, x, y) = (info[self.idx[0]], f64::from(info[self.idx[1]]), f64::from(info[self.idx[2]]), info[self.idx[3]], info[self.idx[4]]);
            let cx = ((x + 15.0).floor() as i64).clamp(0, HEAT_NX as i64 - 1) as usize;
            let cy = ((y + 10.0).floor() as i64).clamp(0, HEAT_NY as i64 - 1) as usize;
            let cell = &mut self.cells[cy * HEAT_NX + cx];
            cell.0 += f64::from(out.reward[i]);
            cell.1 += 1;
            match &mut self.current[env] {
                Some(cur) if cur.0 == m => {
                    cur.1 += et;
                    cur.2 += eo;
                    cur.3 += 1;
                }
                slot => {
                    if let Some((_, st, so, n)) = slot.take() {
                        self.motions.push((st / f64::from(n), so / f64::from(n)));
                    }
                    *slot = Some((m, et, eo, 1));
                }
            }
            if out.terminated[i] || out.truncated[i] {
                if let Some((_, st, so, n)) = self.current[env].take() {
                    self.motions.push((st / f64::from(n), so / f64::from(n)));
                }
            }
        }
    }

    /// Mean (translational mm, orientational rad) error over the last `n` motions.
    pub fn last_motions(&self, n: usize) -> (f64, f64, usize) {
        let tail = &self.motions[self.motions.len().saturating_sub(n)..];
        let c = tail.len().max(1) as f64;
        (tail.iter().map(|m| m.0).sum::<f64>() / c, tail.iter().map(|m| m.1).sum::<f64>() / c, tail.len())
    }

    /// Mean reward per visited cell, normalised to [0, 1] over the visited cells (NaN where
    /// the capsule never was), as the paper's Fig. 5 colours it.
    pub fn normalized_heatmap(&self) -> Vec<f64> {
        let means: Vec<f64> = self.cells.iter().map(|&(s, n)| if n > 0 { s / n as f64 } else { f64::NAN }).collect();
        let lo = means.iter().copied().filter(|v| v.is_finite()).fold(f64::INFINITY, f64::min);
        let hi = means.iter().copied().filter(|v| v.is_finite()).fold(f64::NEG_INFINITY, f64::max);
        means.iter().map(|v| if v.is_finite() { if hi > lo { (v - lo) / (hi - lo) } else { 1.0 } } else { f64::NAN }).collect()
    }
}
