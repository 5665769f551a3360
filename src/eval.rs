//! Monte Carlo evaluation of a policy on a batch: episode returns, lengths and the info scalars
//! at each episode's end for any env, plus the env's own [`Metrics`] where its registry entry
//! declares them (see [`crate::envs::evaluation`]).

use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::batch::Batch;
use crate::envs::evaluation::{Metrics, StepView};
use crate::envs::EnvSpec;
use crate::rng::{seeded_rng, EnvRng};
use crate::Result;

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
    rng: EnvRng,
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
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct EpisodeRecord {
    /// Env that ran it.
    pub env: u32,
    /// Sum of rewards.
    pub episode_return: f64,
    /// Env steps.
    pub length: u32,
    /// Why it ended.
    pub end_reason: String,
    /// The info scalars of the episode's last step, in the spec's order (task metrics such as
    /// the final distance to the goal).
    pub final_info: Vec<f32>,
}

/// When [`run_episodes`] calls its observer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Moment {
    /// After the first reset of every env.
    Reset,
    /// After a step of the batch (its output holds the step's rows).
    Step,
}

/// Runs `episodes` episodes with `policy` on a batch in next-step autoreset mode and returns them
/// in the order they finished. Every row of every step goes to `metrics` (when given); `observe`
/// sees the batch after the first reset and after every step (e.g. to record its rows or
/// render it); `progress` hears the number of episodes done.
///
/// # Errors
/// Batch errors.
pub fn run_episodes(
    batch: &mut Batch,
    episodes: usize,
    seed: u64,
    policy: &mut dyn Actor,
    mut metrics: Option<&mut dyn Metrics>,
    observe: &mut dyn FnMut(Moment, &Batch),
    mut progress: impl FnMut(usize),
) -> Result<Vec<EpisodeRecord>> {
    let (n, a, k) = (batch.num_envs(), batch.spec().action.size(), batch.spec().info.len());
    let mut done = Vec::with_capacity(episodes);
    let mut actions = vec![0.0f32; n * a];
    let mut obs = batch.reset(None, Some(seed))?.obs.clone();
    observe(Moment::Reset, batch);
    while done.len() < episodes {
        policy.act(&obs, &mut actions);
        batch.step(&actions)?;
        observe(Moment::Step, batch);
        let out = batch.output();
        let o = obs.len();
        obs.copy_from_slice(&out.obs[..o]);
        for i in 0..out.rows {
            let ended = !out.is_first[i] && (out.terminated[i] || out.truncated[i]);
            let counted = ended && done.len() < episodes;
            let info = &out.info[i * k..(i + 1) * k];
            if let Some(m) = metrics.as_deref_mut() {
                let env = out.env_ids[i] as usize;
                m.observe(&StepView { env, is_first: out.is_first[i], reward: out.reward[i], info, ended, counted });
            }
            if counted {
                done.push(EpisodeRecord {
                    env: out.env_ids[i],
                    episode_return: out.episode_return[i],
                    length: out.episode_length[i],
                    end_reason: out.end_reason[i].map(|e| e.describe()).unwrap_or_default(),
                    final_info: info.to_vec(),
                });
                progress(done.len());
            }
        }
    }
    Ok(done)
}

/// Summary of a set of episodes.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Summary {
    /// Episodes.
    pub episodes: usize,
    /// Mean return.
    pub mean_return: f64,
    /// Standard deviation of the return.
    pub std_return: f64,
    /// Mean length (env steps).
    pub mean_length: f64,
    /// Mean over episodes of each info scalar at the episode's last step.
    #[serde(with = "crate::json_f64::vec")]
    pub final_info_mean: Vec<f64>,
}

/// Summarises episodes.
pub fn summarize(records: &[EpisodeRecord]) -> Summary {
    let n = records.len().max(1) as f64;
    let mean = records.iter().map(|r| r.episode_return).sum::<f64>() / n;
    let var = records.iter().map(|r| (r.episode_return - mean).powi(2)).sum::<f64>() / n;
    Summary {
        episodes: records.len(),
        mean_return: mean,
        std_return: var.sqrt(),
        mean_length: records.iter().map(|r| f64::from(r.length)).sum::<f64>() / n,
        final_info_mean: (0..records.first().map_or(0, |r| r.final_info.len()))
            .map(|j| records.iter().map(|r| f64::from(r.final_info[j])).sum::<f64>() / n)
            .collect(),
    }
}
