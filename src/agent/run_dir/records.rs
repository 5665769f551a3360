//! What a run folder's files hold, as serde structs: run.json, the rows of metrics.csv and
//! episodes.csv (number formats fixed by `serialize_with`, as earlier versions wrote them),
//! checkpoint.json, policy.json and summary.json.

use serde::{Deserialize, Serialize, Serializer};

use super::metrics::IterationMetrics;
use crate::agent::config::{Algo, TrainConfig};
#[cfg(feature = "torch")]
use crate::agent::net::NetSpec;
use crate::agent::normalize::{RewardScaler, RunningMeanStd};
use crate::agent::timings::Timings;

/// run.json: what a run trains on and how.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RunInfo {
    /// Registered env id.
    pub env: String,
    /// The env's config as given.
    pub env_config: serde_json::Value,
    /// Hyperparameters.
    pub train: TrainConfig,
    /// Seed: the batch's env i is seeded with seed + i; libtorch's generator with seed.
    pub seed: u64,
    /// Network shape (obs/action sizes from the env).
    #[cfg(feature = "torch")]
    pub net: NetSpec,
    /// Action bounds of the env.
    pub action_low: Vec<f32>,
    /// Action bounds of the env.
    pub action_high: Vec<f32>,
    /// The env's `reward_max_per_step × max_episode_steps`, when it has one (for regret).
    pub optimal_episode_return: Option<f64>,
    /// ferrogym version that wrote it.
    pub version: String,
    /// The MuJoCo 2.2.2 library that stepped the run (`official`, `debian` or `custom`, see
    /// src/mujoco/library.rs); a run resumed on another library names each in turn, joined by
    /// "+". Absent from run.json files written before the choice existed (those ran on Debian's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mujoco_library: Option<String>,
}

impl RunInfo {
    /// Records that the run (re)starts on `library`: sets it on a new run, appends it when a
    /// resume runs on another library than the last one named (a run.json without the field was
    /// written when only Debian's library existed). Returns true when the library changed.
    pub fn note_mujoco_library(&mut self, library: &str) -> bool {
        let history = self.mujoco_library.get_or_insert_with(|| "debian".to_string());
        if history.is_empty() {
            *history = library.to_string();
            return false;
        }
        if history.rsplit('+').next() == Some(library) {
            return false;
        }
        history.push('+');
        history.push_str(library);
        true
    }
}

/// Writes an f64 with `P` decimals (`{:.P}`): the fixed formats metrics.csv has always used.
fn fixed<const P: usize, S: Serializer>(v: &f64, s: S) -> std::result::Result<S::Ok, S::Error> {
    s.collect_str(&format_args!("{v:.prec$}", prec = P))
}

/// One finished training episode: one row of episodes.csv.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRow {
    /// Env steps of the run when it ended.
    pub global_step: u64,
    /// Env that ran it.
    pub env: u32,
    /// Sum of (unscaled) rewards.
    #[serde(serialize_with = "fixed::<4, _>")]
    pub episode_return: f64,
    /// Env steps.
    pub length: u32,
}

/// What a checkpoint holds besides the weights (checkpoint.json).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CheckpointState {
    /// Rollouts done.
    pub iteration: u64,
    /// Env steps done.
    pub global_step: u64,
    /// File (in the run folder) with the network weights.
    pub weights: String,
    /// Observation statistics.
    pub obs_rms: RunningMeanStd,
    /// Reward scaler.
    pub reward_scaler: RewardScaler,
    /// Episodes finished.
    pub episodes: u64,
    /// Recent episode returns and lengths (for the running mean).
    pub recent: Vec<(f64, u32)>,
    /// Cumulative timings (s), stored as [wall, sim, act, learn].
    pub timings: Timings,
    /// DDPG, TD3, SAC: env steps the learner took in the runs this one continues (`--init-from`,
    /// a schedule's earlier stages); its random warm-up of `learning_starts` steps counts them.
    /// 0 for a fresh run and for on-policy learners (absent in older checkpoints: 0).
    #[serde(default)]
    pub prior_steps: u64,
}

/// Which network a policy file's weights belong to.
#[cfg_attr(not(feature = "torch"), allow(dead_code))]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PolicyKind {
    /// PPO's and A2C's Gaussian actor-critic ([`NetSpec`]); acts with the clipped mean. The
    /// default, so policy files written before `kind` existed read as this.
    #[default]
    Gaussian,
    /// SAC's tanh-squashed Gaussian actor (ReLU hidden layers `net.actor_hidden`, the run's
    /// action bounds); acts with the squashed mean.
    SquashedGaussian,
    /// DDPG's and TD3's deterministic actor (ReLU hidden layers `net.actor_hidden`, tanh
    /// output scaled to the run's action bounds).
    Deterministic,
}

#[cfg_attr(not(feature = "torch"), allow(dead_code))]
impl PolicyKind {
    /// The kind of policy `algo` trains.
    pub fn for_algo(algo: Algo) -> PolicyKind {
        match algo {
            Algo::Ppo | Algo::A2c | Algo::Acktr | Algo::Trpo => PolicyKind::Gaussian,
            Algo::Ddpg | Algo::Td3 => PolicyKind::Deterministic,
            Algo::Sac => PolicyKind::SquashedGaussian,
        }
    }
}

/// policy.json: what a policy needs besides its weights.
#[cfg(feature = "torch")]
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct PolicyFile {
    /// Which network the weights are (absent in older files: Gaussian).
    #[serde(default)]
    pub kind: PolicyKind,
    /// Network shape (sizes and hidden layers; for SAC only `obs_dim`, `act_dim` and
    /// `actor_hidden` are used).
    pub net: NetSpec,
    /// Observation statistics (None when trained without normalisation).
    pub obs_rms: Option<RunningMeanStd>,
    /// Clip of normalised observations.
    pub obs_clip: f64,
    /// Weights file in the run folder.
    pub weights: String,
    /// Env steps it was trained for.
    pub global_step: u64,
}

/// summary.json: how a finished run went.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Summary {
    /// Env id.
    pub env: String,
    /// Learning rule.
    pub algo: Algo,
    /// The run's seed.
    pub seed: u64,
    /// Env steps trained.
    pub global_step: u64,
    /// Episodes finished.
    pub episodes: u64,
    /// Mean return of the last `return_window` episodes (null before the first; read back as NaN).
    #[serde(with = "crate::json_f64::scalar")]
    pub final_mean_return: f64,
    /// Episodes in that mean.
    pub return_window: usize,
    /// Wall time over all sessions of the run (s).
    pub wall_s: f64,
    /// Env steps per second of wall time.
    pub steps_per_s: f64,
    /// Where the wall time went (s).
    pub time_split_s: TimeSplit,
    /// The return level asked for (`--target-return`), if any.
    pub target_return: Option<f64>,
    /// When the mean return first reached it (null: not asked for, or never).
    pub reached_target_at: Option<ReachedTarget>,
}

/// A run's wall time split (s), as [`Timings`] has it.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct TimeSplit {
    /// In the simulation.
    pub simulation: f64,
    /// Choosing actions and recording steps.
    pub acting: f64,
    /// Bootstrapping, GAE and gradient steps.
    pub learning: f64,
    /// The rest.
    pub other: f64,
}

/// When a run's mean return first reached its target.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ReachedTarget {
    /// Env steps.
    pub global_step: u64,
    /// Wall time (s).
    pub wall_s: f64,
}

impl Summary {
    /// The summary of a run whose last rollout reported `last`.
    pub fn new(
        info: &RunInfo,
        last: &IterationMetrics,
        target_return: Option<f64>,
        reached: Option<ReachedTarget>,
    ) -> Summary {
        Summary {
            env: info.env.clone(),
            algo: info.train.algo(),
            seed: info.seed,
            global_step: last.global_step,
            episodes: last.episodes,
            final_mean_return: last.mean_return,
            return_window: info.train.return_window,
            wall_s: last.time_s,
            steps_per_s: last.global_step as f64 / last.time_s.max(1e-9),
            time_split_s: TimeSplit {
                simulation: last.sim_s,
                acting: last.act_s,
                learning: last.learn_s,
                other: last.time_s - last.sim_s - last.act_s - last.learn_s,
            },
            target_return,
            reached_target_at: reached,
        }
    }
}
