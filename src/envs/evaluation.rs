//! What an env adds to `ferrogym eval`: named scenarios and its own episode metrics.
//!
//! The generic evaluation ([`crate::eval`]) runs episodes of any env and reports returns,
//! lengths and the info scalars at each episode's end. An env's registry entry may add
//! - [`Scenario`]s: named config patches (`ferrogym eval --scenario NAME`), e.g. the servicer's
//!   robustness cases of paper 001 section 7;
//! - [`Metrics`]: an observer of every step that reports what the env's paper judges by (the
//!   servicer's tolerance stretches and success rates, the capsule's per-motion tracking errors
//!   and reward heatmap), with its own lines, JSON and figures.
//!
//! So the evaluation code never names an env, and an env's evaluation lives in its own folder.

use super::EnvSpec;
use crate::figure::Figure;
use crate::Result;

/// A named config patch for evaluation.
#[derive(Clone, Copy, Debug)]
pub struct Scenario {
    /// The name `--scenario` takes.
    pub name: &'static str,
    /// A JSON object whose keys replace those of the env config.
    pub patch: &'static str,
}

/// The scenario every env has: the config as given.
pub const BASELINE: Scenario = Scenario { name: "baseline", patch: "{}" };

/// One row of a batch step as [`Metrics`] see it (next-step autoreset: a row whose `is_first`
/// is set carries an episode's first observation and no reward).
#[derive(Clone, Copy, Debug)]
pub struct StepView<'a> {
    /// The env's index in the batch.
    pub env: usize,
    /// The row starts an episode (its reward and info are the reset's, not a step's).
    pub is_first: bool,
    /// The step's reward.
    pub reward: f32,
    /// The step's info scalars, in the spec's order.
    pub info: &'a [f32],
    /// The episode ended at this step (terminated or truncated).
    pub ended: bool,
    /// The episode that ended is one of the evaluation's (the last batch step may end more
    /// episodes than were asked for; those are not counted).
    pub counted: bool,
}

/// A per-episode quantity that `ferrogym eval` histograms across scenarios (one figure).
#[derive(Clone, Debug)]
pub struct EpisodeHistogram {
    /// File name of the figure (e.g. "longest_stretch.png").
    pub file: &'static str,
    /// Title (the policy's name is appended).
    pub title: String,
    /// Label of the x axis.
    pub x_label: String,
    /// The smallest x range the figure shows.
    pub x_min_range: f64,
    /// One value per counted episode.
    pub values: Vec<f64>,
}

/// What an env's metrics report for one scenario.
#[derive(Clone, Debug, Default)]
pub struct MetricsReport {
    /// Lines printed under the scenario's summary.
    pub lines: Vec<String>,
    /// Written to eval.json as the scenario's "metrics".
    pub json: serde_json::Value,
    /// A per-episode quantity to histogram across scenarios.
    pub histogram: Option<EpisodeHistogram>,
    /// Figures of this scenario, by file name (their names carry the scenario); the evaluation
    /// draws them into its folder.
    pub figures: Vec<(String, Figure)>,
}

/// Env-specific statistics over one scenario's evaluation.
pub trait Metrics {
    /// Folds in one row of a batch step.
    fn observe(&mut self, step: &StepView<'_>);

    /// Reports what was observed, with the figures to draw (their names carry `scenario`;
    /// `policy` names the policy in their titles).
    ///
    /// # Errors
    /// None for the shipped envs (kept for metrics that can fail).
    fn report(&self, scenario: &str, policy: &str) -> Result<MetricsReport>;
}

/// Makes an env's metrics for a batch of `num_envs` envs with `spec`.
pub type MakeMetrics = fn(spec: &EnvSpec, num_envs: usize) -> Box<dyn Metrics>;
