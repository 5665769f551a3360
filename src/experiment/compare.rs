//! A study's statistics over its cells: each cell's outcomes with bootstrap intervals, and each
//! pair of cells that differ on one axis compared outcome by outcome (difference and ratio of
//! means with intervals, a permutation p-value, the spread ratio and its test, and the sessions
//! that would decide the difference). The methods are [`super::stats`]'s.

use super::curves::GroupStats;
use super::records::{CellStatistics, OutcomeComparison};
use super::stats::{
    difference_interval, mean_interval, permutation_p, ratio_interval, sd_ratio_interval, sessions_to_decide, spread_p,
    CONFIDENCE, RESAMPLES,
};

/// The outcomes compared, by name (as [`CellStatistics`] names them), per session.
pub const OUTCOMES: [&str; 4] = ["cumulative_regret", "steps_to_level", "final_binned_return", "wall_s"];

/// Outcome `name`'s value per session of `g` (empty for an outcome the group does not have).
pub fn outcome(g: &GroupStats, name: &str) -> Vec<f64> {
    match name {
        "cumulative_regret" => g.regret_finals.clone(),
        "steps_to_level" => g.steps_to_level(),
        "final_binned_return" => g.finals.clone(),
        "wall_s" => g.wall_s.clone(),
        _ => Vec::new(),
    }
}

/// A cell's outcomes with their intervals.
pub fn cell_statistics(g: &GroupStats) -> CellStatistics {
    CellStatistics {
        confidence: CONFIDENCE,
        resamples: RESAMPLES,
        cumulative_regret: mean_interval(&outcome(g, "cumulative_regret")),
        steps_to_level: mean_interval(&outcome(g, "steps_to_level")),
        sessions_never_reaching: g.session_reach.iter().filter(|r| r.is_none()).count(),
        final_binned_return: mean_interval(&outcome(g, "final_binned_return")),
        wall_s: mean_interval(&outcome(g, "wall_s")),
    }
}

/// Group a's outcomes against group b's.
pub fn compare(a: &GroupStats, b: &GroupStats) -> Vec<OutcomeComparison> {
    OUTCOMES
        .iter()
        .map(|&name| {
            let (x, y) = (outcome(a, name), outcome(b, name));
            OutcomeComparison {
                outcome: name.to_string(),
                difference: difference_interval(&x, &y),
                ratio: ratio_interval(&x, &y),
                p_value: permutation_p(&x, &y),
                sd_ratio: sd_ratio_interval(&x, &y),
                spread_p_value: spread_p(&x, &y),
                sessions_to_decide: sessions_to_decide(&x, &y),
            }
        })
        .collect()
}
