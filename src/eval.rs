//! Monte Carlo evaluation of a policy on a batch: episode returns, and, for envs that report
//! end-effector errors (`position_error_m`, `attitude_error_deg`), the longest stretch inside
//! each tolerance pair — the success criterion of paper 001 (≥ 30 s inside {5 cm, 5 deg}).

use rand::Rng;
use serde::Serialize;

use crate::batch::Batch;
use crate::envs::{seeded_rng, servicer::longest_stretch_s, EnvSpec};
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
    rng: crate::envs::EnvRng,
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
