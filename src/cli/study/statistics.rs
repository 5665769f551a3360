//! The study report's statistics sections: each cell's outcomes with their confidence intervals,
//! and every pair of cells that differ on one axis compared (src/experiment/stats.rs's methods).

use std::fmt::Write as _;

use super::report::CellResult;
use super::spec::{matches, Ranking, Study};
use ferrogym::experiment::compare::{compare, OUTCOMES};
use ferrogym::experiment::records::{CellStatistics, Comparison, StudyCell};
use ferrogym::experiment::stats::{permutation_p, Interval, CONFIDENCE, RESAMPLES};

/// `estimate [low, high]` of an interval divided by `scale`, "–" when missing.
fn ci(i: Option<&Interval>, scale: f64, digits: usize) -> String {
    i.map_or("–".into(), |i| {
        format!("{:.digits$} [{:.digits$}, {:.digits$}]", i.estimate / scale, i.low / scale, i.high / scale)
    })
}

/// A p-value to three decimals (below 0.001 as "< 0.001"), "–" when missing.
fn p_value(p: Option<f64>) -> String {
    match p {
        Some(p) if p < 0.001 => "< 0.001".into(),
        Some(p) => format!("{p:.3}"),
        None => "–".into(),
    }
}

/// How an outcome is shown: its heading, the scale its numbers are divided by, decimals.
fn shown(outcome: &str) -> (&'static str, f64, usize) {
    match outcome {
        "cumulative_regret" => ("cumulative regret (×10⁶)", 1e6, 2),
        "steps_to_level" => ("steps to the level (×10³)", 1e3, 0),
        "final_binned_return" => ("final reward (×10³)", 1e3, 1),
        _ => ("wall s per session", 1.0, 0),
    }
}

/// The statistics section: each cell's outcomes with their intervals, and the method.
pub fn statistics_md(md: &mut String, study: &Study, cells: &[StudyCell]) -> std::fmt::Result {
    writeln!(
        md,
        "\n## Statistics\n\nPer cell, the mean over its finished sessions with a {:.0} % percentile bootstrap \
         interval ({RESAMPLES} resamples, fixed seed). A session that never reaches {:.0} counts its last step \
         (≥: a lower bound).\n",
        CONFIDENCE * 100.0,
        study.level
    )?;
    let heads: Vec<&str> = OUTCOMES.iter().map(|o| shown(o).0).collect();
    writeln!(md, "| cell | sessions | {} |", heads.join(" | "))?;
    writeln!(md, "|---|---|{}", "---|".repeat(heads.len()))?;
    for c in cells {
        let Some(st) = &c.statistics else { continue };
        let cols: Vec<String> = OUTCOMES
            .iter()
            .map(|o| {
                let (_, scale, digits) = shown(o);
                let text = ci(outcome_interval(st, o), scale, digits);
                if *o == "steps_to_level" && st.sessions_never_reaching > 0 {
                    format!("≥ {text} ({} never)", st.sessions_never_reaching)
                } else {
                    text
                }
            })
            .collect();
        writeln!(md, "| {} | {} | {} |", c.name, c.sessions_finished, cols.join(" | "))?;
    }
    Ok(())
}

fn outcome_interval<'s>(st: &'s CellStatistics, outcome: &str) -> Option<&'s Interval> {
    match outcome {
        "cumulative_regret" => st.cumulative_regret.as_ref(),
        "steps_to_level" => st.steps_to_level.as_ref(),
        "final_binned_return" => st.final_binned_return.as_ref(),
        _ => st.wall_s.as_ref(),
    }
}

/// Every pair of cells with finished sessions whose labels differ on exactly one axis, the cell
/// with the earlier label first.
pub fn comparisons(results: &[CellResult<'_>]) -> Vec<Comparison> {
    let mut out = Vec::new();
    for (i, a) in results.iter().enumerate() {
        for b in &results[i + 1..] {
            let (Some(ga), Some(gb)) = (&a.stats, &b.stats) else { continue };
            let differ: Vec<&String> =
                a.cell.labels.iter().filter(|(k, v)| b.cell.labels.get(*k) != Some(*v)).map(|(k, _)| k).collect();
            let [axis] = differ[..] else { continue };
            out.push(Comparison {
                axis: axis.clone(),
                a: a.cell.name.clone(),
                a_label: a.cell.labels[axis].clone(),
                b: b.cell.name.clone(),
                b_label: b.cell.labels[axis].clone(),
                outcomes: compare(ga, gb),
            });
        }
    }
    out
}

/// The comparisons section: per pair and outcome, a − b and a / b with intervals, the
/// permutation p-value, the spread ratio and its test, and the sessions that would decide.
pub fn comparisons_md(md: &mut String, comparisons: &[Comparison]) -> std::fmt::Result {
    if comparisons.is_empty() {
        return Ok(());
    }
    writeln!(
        md,
        "\n## Comparisons\n\nEvery pair of cells that differ on one axis, a against b: the difference and ratio of \
         means with {:.0} % bootstrap intervals (each cell resampled on its own), the two-sided permutation p-value \
         of the difference of means (exact when there are at most {RESAMPLES} relabellings, else {RESAMPLES} random \
         ones), the ratio of standard deviations with its interval and the Brown–Forsythe permutation p-value of \
         equal spreads, and the sessions per cell at which a test at α = 0.05 would detect the observed difference \
         with power 0.8 (normal approximation). See src/experiment/stats.rs.\n",
        CONFIDENCE * 100.0
    )?;
    writeln!(md, "| a | b | outcome | a − b | a / b | p | sd a / sd b | spread p | sessions to decide |")?;
    writeln!(md, "|---|---|---|---|---|---|---|---|---|")?;
    for c in comparisons {
        for o in &c.outcomes {
            let (head, scale, digits) = shown(&o.outcome);
            writeln!(
                md,
                "| {} | {} | {head} | {} | {} | {} | {} | {} | {} |",
                c.a,
                c.b,
                ci(o.difference.as_ref(), scale, digits),
                ci(o.ratio.as_ref(), 1.0, 2),
                p_value(o.p_value),
                ci(o.sd_ratio.as_ref(), 1.0, 2),
                p_value(o.spread_p_value),
                o.sessions_to_decide.map_or("–".into(), |n| format!("{n:.0}")),
            )?;
        }
    }
    Ok(())
}

/// For a ranking of two series (paper 002's Fig. 3: GC against no GC): rank for rank (the i-th
/// lowest mean regret of one series against the other's i-th) and setting by setting (the cells
/// equal but for the series axis), how often the second series' regret is the lower, and how
/// often significantly so (two-sided permutation test of the sessions' regrets, p < 0.05).
/// Empty unless the series axis has exactly two values.
pub fn ranking_verdict(study: &Study, results: &[CellResult<'_>], rk: &Ranking) -> anyhow::Result<String> {
    let axis = study.axis(&rk.series)?;
    let [a, b] = &axis.values[..] else { return Ok(String::new()) };
    let (a, b) = (&a.label, &b.label);
    let cells: Vec<(&CellResult<'_>, Vec<f64>)> = results
        .iter()
        .filter(|r| matches(&r.cell.labels, &rk.filter))
        .filter_map(|r| r.stats.as_ref().map(|g| (r, g.regret_finals.clone())))
        .filter(|(_, v)| !v.is_empty())
        .collect();
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let ranked = |label: &String| {
        let mut m: Vec<f64> =
            cells.iter().filter(|(r, _)| r.cell.labels.get(&rk.series) == Some(label)).map(|(_, v)| mean(v)).collect();
        m.sort_by(f64::total_cmp);
        m
    };
    let (ra, rb) = (ranked(a), ranked(b));
    let n = ra.len().min(rb.len());
    if n == 0 {
        return Ok(String::new());
    }
    let by_rank = (0..n).filter(|&i| rb[i] < ra[i]).count();
    let (mut settings, mut lower, mut sig_lower, mut sig_higher) = (0, 0, 0, 0);
    for (ca, va) in cells.iter().filter(|(r, _)| r.cell.labels.get(&rk.series) == Some(a)) {
        let twin = cells.iter().find(|(r, _)| {
            r.cell.labels.iter().all(|(k, v)| if *k == rk.series { v == b } else { ca.cell.labels.get(k) == Some(v) })
        });
        let Some((_, vb)) = twin else { continue };
        settings += 1;
        let (mb, ma) = (mean(vb), mean(va));
        let significant = permutation_p(vb, va).is_some_and(|p| p < 0.05);
        lower += usize::from(mb < ma);
        sig_lower += usize::from(mb < ma && significant);
        sig_higher += usize::from(mb > ma && significant);
    }
    Ok(format!(
        "{b} against {a}: lower mean regret at {by_rank} of {n} ranks (rank for rank); setting by setting, lower in \
         {lower} of {settings}, significantly (two-sided permutation test, p < 0.05) in {sig_lower}, and \
         significantly higher in {sig_higher}.\n"
    ))
}
