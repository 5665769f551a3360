//! study.json's shapes: a study's cells and their statistics.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::GroupRecord;
use crate::experiment::stats::Interval;

/// study.json: every cell of a study and its statistics.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct StudyReport {
    /// [`super::FORMAT_VERSION`] when written (0: before versions).
    #[serde(default)]
    pub format_version: u32,
    /// The study file.
    pub study: String,
    /// Registered env id.
    pub env: String,
    /// The return level of the crossings.
    pub level: f64,
    /// The cells, in the study's order.
    pub cells: Vec<StudyCell>,
    /// Every pair of cells with finished sessions that differ on exactly one axis (absent in
    /// files written before statistics).
    #[serde(default)]
    pub comparisons: Vec<Comparison>,
}

/// One cell of a [`StudyReport`].
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct StudyCell {
    /// Cell name (its folder under the study's output).
    pub name: String,
    /// Its label on each axis.
    pub labels: BTreeMap<String, String>,
    /// planned, running, partial or done.
    pub state: String,
    /// Sessions it plans.
    pub sessions_planned: usize,
    /// Sessions finished.
    pub sessions_finished: usize,
    /// Statistics over its sessions with episodes (null before any).
    pub stats: Option<GroupRecord>,
    /// Its outcomes' confidence intervals (null before any session; absent in files written
    /// before statistics).
    #[serde(default)]
    pub statistics: Option<CellStatistics>,
}

/// A cell's outcomes with their bootstrap intervals ([`crate::experiment::stats`]).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CellStatistics {
    /// Confidence level of the intervals.
    pub confidence: f64,
    /// Bootstrap resamples per interval.
    pub resamples: usize,
    /// Mean cumulative regret at the end of the sessions (null when the env has no optimum).
    pub cumulative_regret: Option<Interval>,
    /// Mean env steps to the level; a session that never reaches it counts its span, so with
    /// `sessions_never_reaching` > 0 this is a lower bound.
    pub steps_to_level: Option<Interval>,
    /// Sessions whose own curve never reaches the level.
    pub sessions_never_reaching: usize,
    /// Mean last binned episodic reward.
    pub final_binned_return: Option<Interval>,
    /// Mean wall time of a session (s).
    pub wall_s: Option<Interval>,
}

/// Two cells that differ on one axis, compared outcome by outcome.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Comparison {
    /// The axis on which they differ.
    pub axis: String,
    /// The first cell (the earlier label on the axis) and its label.
    pub a: String,
    /// Its label on `axis`.
    pub a_label: String,
    /// The second cell.
    pub b: String,
    /// Its label on `axis`.
    pub b_label: String,
    /// One entry per outcome.
    pub outcomes: Vec<OutcomeComparison>,
}

/// One outcome (cumulative_regret, steps_to_level, final_binned_return, wall_s) of a
/// [`Comparison`]: a's sessions against b's.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct OutcomeComparison {
    /// The outcome's name, as in [`CellStatistics`].
    pub outcome: String,
    /// mean(a) − mean(b) with its bootstrap interval.
    pub difference: Option<Interval>,
    /// mean(a) / mean(b) with its bootstrap interval (null when b's values change sign).
    pub ratio: Option<Interval>,
    /// Two-sided permutation p-value of the difference of means.
    pub p_value: Option<f64>,
    /// sd(a) / sd(b) with its bootstrap interval.
    pub sd_ratio: Option<Interval>,
    /// Brown–Forsythe permutation p-value of equal spreads.
    pub spread_p_value: Option<f64>,
    /// Sessions per cell that would detect the observed difference (α = 0.05, power 0.8).
    pub sessions_to_decide: Option<f64>,
}
