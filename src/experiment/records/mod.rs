//! The files an evaluation, a schedule, a set of sessions, a study or a behaviour analysis
//! writes, as serde structs: one shape for the writer, for Rust readers and for the Python
//! package's readers (clients/python/ferrogym/analysis/records.py mirrors these, and its tests
//! check a written file against them).
//!
//! | file | struct | written by |
//! |---|---|---|
//! | eval.json | [`EvalReport`] | `ferrogym eval`, a schedule's milestones |
//! | schedule.json | [`ScheduleReport`] | one pass through a schedule |
//! | sessions.json (of a schedule) | [`ScheduleSessions`] | `train --schedule` |
//! | sessions.json (of `--sessions`), curves.json | a list of [`GroupRecord`] | `train --sessions`, `curves` |
//! | study.json | [`StudyReport`] | `ferrogym study` |
//! | behaviour.json | [`BehaviourReport`] | `ferrogym behaviour` |
//!
//! Every file carries [`FORMAT_VERSION`] (`format_version`; the top-level lists of sessions.json
//! and curves.json carry it in each group). Files written before it existed read as version 0
//! and have the same fields. A run folder's own files (run.json, metrics.csv, …) are
//! [`crate::agent::run_dir`]'s.
//!
//! Numbers that may be NaN (an empty mean) are written as JSON null and read back as NaN.

use std::path::{Path, PathBuf};

use anyhow::Context;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::eval::{EpisodeRecord, Summary};

mod study;
pub use study::{CellStatistics, Comparison, OutcomeComparison, StudyCell, StudyReport};

/// The version of the files' shapes, written into each file as `format_version`.
pub const FORMAT_VERSION: u32 = 1;

fn format_version() -> u32 {
    FORMAT_VERSION
}

/// Reads a record file, naming the file in any error.
///
/// # Errors
/// The file cannot be read or does not have the record's shape.
pub fn read<T: DeserializeOwned>(path: &Path) -> anyhow::Result<T> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))
}

/// Writes a record file (pretty JSON and a final newline, replacing what was there).
///
/// # Errors
/// I/O errors.
pub fn write<T: Serialize>(path: &Path, record: &T) -> anyhow::Result<()> {
    let text = serde_json::to_string_pretty(record)? + "\n";
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
}

/// eval.json: what `ferrogym eval` measured, per scenario and through a sweep.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct EvalReport {
    /// [`FORMAT_VERSION`] when written (0: before versions).
    #[serde(default)]
    pub format_version: u32,
    /// Registered env id.
    pub env: String,
    /// The policy's name: zero, random, or the run folder's path.
    pub policy: String,
    /// The evaluation's seed (env i of a scenario's batch is seeded SEED + i).
    pub seed: u64,
    /// The MuJoCo library the evaluation ran on (absent in files older than its field).
    #[serde(default)]
    pub mujoco_library: Option<String>,
    /// One entry per scenario, in the order asked.
    pub scenarios: Vec<ScenarioRecord>,
    /// One entry per value of the `--sweep` key (null without a sweep).
    pub sweep: Option<Vec<SweepRecord>>,
}

/// One scenario of an [`EvalReport`].
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ScenarioRecord {
    /// Scenario name (`baseline`, or a patch the env offers).
    pub scenario: String,
    /// The env config it ran with.
    pub config: serde_json::Value,
    /// Returns and lengths over its episodes.
    pub summary: Summary,
    /// The env's own metrics (its registry entry's report; null for envs without).
    pub metrics: serde_json::Value,
    /// Every episode.
    pub episodes: Vec<EpisodeRecord>,
}

/// One value of an [`EvalReport`]'s sweep.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SweepRecord {
    /// The swept config key.
    pub key: String,
    /// This entry's value of it.
    pub value: serde_json::Value,
    /// Returns and lengths.
    pub summary: Summary,
    /// The env's own metrics.
    pub metrics: serde_json::Value,
}

/// schedule.json: one pass through a training schedule.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ScheduleReport {
    /// [`FORMAT_VERSION`] when written (0: before versions).
    #[serde(default)]
    pub format_version: u32,
    /// Registered env id.
    pub env: String,
    /// The schedule's description.
    pub description: String,
    /// Simulated hours of all stages.
    pub hours: f64,
    /// The schedule's level (a mean reward per step), if it has one.
    pub level: Option<f64>,
    /// Simulated hours at the end of the first milestone whose evaluation met the env's criterion.
    pub criterion_met_at_h: Option<f64>,
    /// The stages, in order.
    pub stages: Vec<StageRecord>,
}

/// One stage of a [`ScheduleReport`].
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct StageRecord {
    /// Stage name.
    pub name: String,
    /// Its legend group.
    pub phase: String,
    /// Its run folder.
    pub dir: PathBuf,
    /// Simulated hours it trained.
    pub hours: f64,
    /// Simulated hours from the schedule's start to its end.
    pub end_hours: f64,
    /// Env steps it trained.
    pub steps: u64,
    /// Training episodes that ended in it.
    pub episodes: usize,
    /// Whether it was evaluated (a milestone or the last stage).
    pub milestone: bool,
    /// Simulated hours from its start until its training episodes reached the schedule's level.
    pub level_reached_after_h: Option<f64>,
    /// Its milestone evaluation's baseline scenario (null when not evaluated).
    pub eval: Option<StageEval>,
}

/// A milestone's evaluation in a [`StageRecord`]: the baseline scenario's summary and metrics.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct StageEval {
    /// Returns and lengths.
    pub summary: Summary,
    /// The env's own metrics (capsule-track: tracking errors and `criterion_met`).
    pub metrics: serde_json::Value,
}

/// sessions.json of a schedule: each pass, and the reward per step over the passes.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ScheduleSessions {
    /// [`FORMAT_VERSION`] when written (0: before versions).
    #[serde(default)]
    pub format_version: u32,
    /// Registered env id.
    pub env: String,
    /// The schedule's description.
    pub description: String,
    /// Each pass.
    pub sessions: Vec<ScheduleSession>,
    /// Reward per step binned over simulated hours: mean ± std over the passes.
    pub curve: Vec<CurvePoint>,
}

/// One pass of [`ScheduleSessions`].
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ScheduleSession {
    /// Its folder.
    pub dir: PathBuf,
    /// Simulated hours it trained.
    pub hours: f64,
    /// See [`ScheduleReport::criterion_met_at_h`].
    pub criterion_met_at_h: Option<f64>,
}

/// A point of a mean ± std curve.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct CurvePoint {
    /// Its x (simulated hours).
    pub hours: f64,
    /// Mean over sessions.
    #[serde(with = "crate::json_f64::scalar")]
    pub mean: f64,
    /// Population standard deviation over sessions.
    #[serde(with = "crate::json_f64::scalar")]
    pub std: f64,
}

/// One group of training sessions (an entry of sessions.json of `train --sessions`, of
/// curves.json, and a study cell's statistics), as paper 002 compares them.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct GroupRecord {
    /// [`FORMAT_VERSION`] when written (0: before versions).
    #[serde(default)]
    pub format_version: u32,
    /// The group's label.
    pub label: String,
    /// Sessions in it.
    pub sessions: usize,
    /// Mean over sessions of the last binned episodic return.
    pub final_binned_return_mean: Option<f64>,
    /// Its standard deviation.
    pub final_binned_return_std: Option<f64>,
    /// Each session's last binned return.
    #[serde(with = "crate::json_f64::vec")]
    pub final_binned_return_per_session: Vec<f64>,
    /// Mean over sessions of the cumulative regret at the end (null when the env has no optimum).
    pub cumulative_regret_mean: Option<f64>,
    /// Its standard deviation.
    pub cumulative_regret_std: Option<f64>,
    /// Each session's cumulative regret (absent in files older than the field).
    #[serde(default, with = "crate::json_f64::vec")]
    pub cumulative_regret_per_session: Vec<f64>,
    /// The return level of the crossings.
    pub level: f64,
    /// First x where the mean curve reaches the level.
    pub first_step_mean_reaches_level: Option<f64>,
    /// Each session's first x where its own curve reaches the level (absent in files older than
    /// the field).
    #[serde(default)]
    pub first_step_reaching_level_per_session: Vec<Option<f64>>,
    /// Mean wall time of the sessions (s).
    pub wall_s_mean: Option<f64>,
    /// Mean env steps/s of the sessions.
    pub steps_per_s_mean: Option<f64>,
}

/// behaviour.json: joint angles and forces of a trained policy (paper 002 §5.3).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct BehaviourReport {
    /// [`FORMAT_VERSION`] when written (0: before versions).
    #[serde(default)]
    pub format_version: u32,
    /// Registered env id.
    pub env: String,
    /// The env config of the run.
    pub env_config: serde_json::Value,
    /// The run (or `--sessions` folder) analysed.
    pub run: PathBuf,
    /// The session analysed and why.
    pub selected: SelectedSession,
    /// Every session considered.
    pub sessions: Vec<BehaviourSession>,
    /// The selection rule: first-reaching or best.
    pub select: String,
    /// The training-return threshold of the rule.
    pub threshold: f64,
    /// Whether any session reached the threshold.
    pub threshold_reached: bool,
    /// The evaluation episodes recorded.
    pub episodes: BehaviourEpisodes,
    /// When a force or a joint counts as at its limit.
    pub at_limit_rule: String,
    /// How many joints are at their torque limit in most steps (see `at_limit_rule`).
    pub joints_at_torque_limit: usize,
    /// How many joints are at their action bound in most steps (null where actions are not one
    /// per actuator).
    pub joints_at_action_bound: Option<usize>,
    /// One entry per actuated joint.
    pub joints: Vec<JointRecord>,
}

/// The session a [`BehaviourReport`] analysed.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SelectedSession {
    /// Its run folder.
    pub path: PathBuf,
    /// Its seed.
    pub seed: u64,
    /// The best return among its training episodes (null before any ended).
    pub max_training_return: Option<f64>,
    /// Why it was chosen.
    pub reason: String,
}

/// A session a [`BehaviourReport`] considered.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct BehaviourSession {
    /// Its run folder.
    pub path: PathBuf,
    /// Its seed.
    pub seed: u64,
    /// The best return among its training episodes (null before any ended).
    pub max_training_return: Option<f64>,
    /// Mean return of its trained policy over the evaluation episodes, when evaluated.
    pub trained_return_mean: Option<f64>,
}

/// The evaluation episodes of a [`BehaviourReport`].
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct BehaviourEpisodes {
    /// Episodes.
    pub count: usize,
    /// Their seed.
    pub seed: u64,
    /// Each episode's return.
    #[serde(with = "crate::json_f64::vec")]
    pub returns: Vec<f64>,
    /// Their mean.
    #[serde(with = "crate::json_f64::scalar")]
    pub mean: f64,
    /// Their standard deviation.
    #[serde(with = "crate::json_f64::scalar")]
    pub std: f64,
    /// Steps recorded.
    pub steps: usize,
}

/// One joint of a [`BehaviourReport`].
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct JointRecord {
    /// Joint name.
    pub name: String,
    /// Index of its actuator.
    pub actuator: usize,
    /// Its range (rad or m; null when unlimited).
    pub range: Option<[f64; 2]>,
    /// Angle statistics over the recorded steps.
    pub angle: AngleStats,
    /// Its actuator's force limits (null when unlimited).
    pub torque_limit: Option<[f64; 2]>,
    /// Smallest and largest applied force.
    pub force: ForceRange,
    /// Fraction of steps at the torque limit (null without one).
    pub fraction_at_torque_limit: Option<f64>,
    /// Mean |force| / limit (null without one).
    pub mean_abs_force_over_limit: Option<f64>,
    /// The policy's action for this joint (null for envs whose actions are not forces).
    pub action: Option<ActionStats>,
}

/// A joint's angle statistics.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct AngleStats {
    /// Mean.
    #[serde(with = "crate::json_f64::scalar")]
    pub mean: f64,
    /// Standard deviation.
    #[serde(with = "crate::json_f64::scalar")]
    pub std: f64,
    /// Smallest.
    #[serde(with = "crate::json_f64::scalar")]
    pub min: f64,
    /// Largest.
    #[serde(with = "crate::json_f64::scalar")]
    pub max: f64,
}

/// Smallest and largest of a joint's force.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct ForceRange {
    /// Smallest.
    #[serde(with = "crate::json_f64::scalar")]
    pub min: f64,
    /// Largest.
    #[serde(with = "crate::json_f64::scalar")]
    pub max: f64,
}

/// A joint's action statistics.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct ActionStats {
    /// Index in the action vector.
    pub index: usize,
    /// Mean action.
    #[serde(with = "crate::json_f64::scalar")]
    pub mean: f64,
    /// The action's bounds.
    pub bounds: [f64; 2],
    /// Fraction of steps at a bound.
    pub fraction_at_bound: f64,
}

impl EvalReport {
    /// A report of the current format.
    pub fn new(env: &str, policy: &str, seed: u64) -> EvalReport {
        EvalReport {
            format_version: format_version(),
            env: env.to_string(),
            policy: policy.to_string(),
            seed,
            mujoco_library: Some(crate::mujoco::library::loaded_name()),
            scenarios: Vec::new(),
            sweep: None,
        }
    }
}

/// The current format version (for struct literals outside this module).
pub fn current() -> u32 {
    format_version()
}
