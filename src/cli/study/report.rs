//! The study's report: study.json, study.md (a table per cell, the regret rankings) and the
//! figures its file asks for, from the cells' finished sessions.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use ferrogym::plot::{panels_png, NamedLine, Panel, SeriesStyle};

use super::spec::{matches, Cell, Study};
use super::statistics::{comparisons, comparisons_md, ranking_verdict, statistics_md};
use ferrogym::experiment::compare::cell_statistics;
use ferrogym::experiment::curves::{group_stats, CurveOptions, GroupStats};
use ferrogym::experiment::records::{self, StudyCell, StudyReport};
use ferrogym::experiment::report::mean;

/// A cell with its finished sessions, reduced.
pub struct CellResult<'a> {
    /// The cell.
    pub cell: &'a Cell,
    /// Its run folders, finished or not.
    pub runs: Vec<PathBuf>,
    /// How many of them have finished.
    pub finished: usize,
    /// The finished sessions' statistics (None before the first finishes).
    pub stats: Option<GroupStats>,
}

impl CellResult<'_> {
    /// "done", "k/n sessions" or "not started".
    fn state(&self) -> String {
        match self.finished {
            n if n == self.runs.len() => "done".into(),
            0 => "not started".into(),
            n => format!("{n}/{} sessions", self.runs.len()),
        }
    }
}

/// Reads every cell's finished sessions.
///
/// # Errors
/// A finished run's files cannot be read.
pub fn collect<'a>(study: &Study, cells: &'a [Cell], out: &Path) -> anyhow::Result<Vec<CellResult<'a>>> {
    let options = CurveOptions { steps: None, level: study.level, ..CurveOptions::default() };
    cells
        .iter()
        .map(|cell| {
            let runs = super::expected_runs(cell, out);
            let done: Vec<PathBuf> =
                runs.iter().filter(|r| ferrogym::agent::RunDir::new(r).is_finished()).cloned().collect();
            let stats = if done.is_empty() { None } else { Some(group_stats(&cell.name, &done, options)?) };
            Ok(CellResult { cell, finished: done.len(), runs, stats })
        })
        .collect()
}

/// `x ± y` with `digits` decimals, "–" when missing.
fn pm(m: Option<f64>, s: Option<f64>, digits: usize) -> String {
    match (m, s) {
        (Some(m), Some(s)) if m.is_finite() => format!("{m:.digits$} ± {s:.digits$}"),
        _ => "–".into(),
    }
}

fn steps(x: Option<f64>) -> String {
    x.map_or("never".into(), |v| format!("{:.0}", v))
}

/// Writes study.json, study.md and the figures into `out`.
///
/// # Errors
/// A file cannot be written or a figure drawn.
pub fn write(study: &Study, file: &Path, results: &[CellResult<'_>], out: &Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(out)?;
    let mut md = String::new();
    writeln!(md, "# Study {} — {}\n", file.display(), study.env)?;
    if !study.description.is_empty() {
        writeln!(md, "{}\n", study.description.trim())?;
    }
    writeln!(
        md,
        "Per cell, over its finished sessions: the last binned episodic reward, the first step where the mean \
         curve reaches {level:.0} (and each session's own curve), the cumulative regret at the end, and the mean \
         wall time and env steps/s of a session.\n",
        level = study.level
    )?;
    writeln!(
        md,
        "| cell | state | final reward | mean reaches {:.0} at | per session | cumulative regret | wall s | steps/s |",
        study.level
    )?;
    writeln!(md, "|---|---|---|---|---|---|---|---|")?;
    let mut cells_json = Vec::new();
    for r in results {
        let row = match &r.stats {
            Some(g) => format!(
                "| {} | {} | {} | {} | {} | {} | {:.0} | {:.0} |",
                r.cell.name,
                r.state(),
                pm(g.reward.last().map(|p| p.1), g.reward.last().map(|p| p.2), 0),
                steps(g.mean_reaches_level()),
                g.session_reach.iter().map(|s| steps(*s)).collect::<Vec<_>>().join(", "),
                pm(g.regret.last().map(|p| p.1 / 1e6), g.regret.last().map(|p| p.2 / 1e6), 2) + " ×10⁶",
                mean(&g.wall_s).unwrap_or(f64::NAN),
                mean(&g.steps_per_s).unwrap_or(f64::NAN),
            ),
            None => format!("| {} | {} | | | | | | |", r.cell.name, r.state()),
        };
        writeln!(md, "{row}")?;
        cells_json.push(StudyCell {
            name: r.cell.name.clone(),
            labels: r.cell.labels.clone(),
            state: r.state().to_string(),
            sessions_planned: r.runs.len(),
            sessions_finished: r.finished,
            stats: r.stats.as_ref().map(GroupStats::record),
            statistics: r.stats.as_ref().map(cell_statistics),
        });
    }
    statistics_md(&mut md, study, &cells_json)?;
    let comparisons = comparisons(results);
    comparisons_md(&mut md, &comparisons)?;
    for f in &study.figures {
        let panels = figure_panels(study, results, f.rows.as_deref(), f.cols.as_deref(), &f.series, &f.filter)?;
        let cols = f.cols.as_ref().map_or(1, |c| study.axis(c).map_or(1, |a| a.values.len()));
        let title = f.title.clone().unwrap_or_else(|| {
            format!("{}: episodic reward over sessions: mean, its 95 % band (dark), ± std (light)", study.env)
        });
        if panels.iter().any(|p| p.series.iter().any(|s| !s.1.is_empty())) {
            panels_png(&out.join(format!("{}.png", f.name)), &title, cols, &panels)?;
            writeln!(md, "\n![{}]({}.png)", f.name, f.name)?;
        }
    }
    for rk in &study.rankings {
        let (panels, tables) = ranking_panels(study, results, rk)?;
        if !panels.is_empty() {
            let title = rk.title.clone().unwrap_or_else(|| {
                format!("{}: cumulative regret per cell, ascending (dot: mean, bar: ± std / 2)", study.env)
            });
            panels_png(&out.join(format!("{}.png", rk.name)), &title, panels.len().min(2), &panels)?;
            let verdict = ranking_verdict(study, results, rk)?;
            writeln!(
                md,
                "\n## Ranking {} (by mean cumulative regret, ×10⁶)\n\n{tables}\n{verdict}\n![{}]({}.png)",
                rk.name, rk.name, rk.name
            )?;
        }
    }
    std::fs::write(out.join("study.md"), md)?;
    let report = StudyReport {
        format_version: records::FORMAT_VERSION,
        study: file.display().to_string(),
        env: study.env.clone(),
        level: study.level,
        cells: cells_json,
        comparisons,
    };
    records::write(&out.join("study.json"), &report)?;
    Ok(())
}

/// The labels of axis `name` (one empty label when the figure does not split by it).
fn labels_of(study: &Study, name: Option<&str>) -> anyhow::Result<Vec<Option<String>>> {
    Ok(match name {
        Some(n) => study.axis(n)?.values.iter().map(|v| Some(v.label.clone())).collect(),
        None => vec![None],
    })
}

/// The cells of `results` that match `filter` and have `axis = label` for each given pair.
fn select<'r, 'a>(
    results: &'r [CellResult<'a>],
    filter: &BTreeMap<String, String>,
    picks: &[(Option<&str>, &Option<String>)],
) -> Vec<&'r CellResult<'a>> {
    results
        .iter()
        .filter(|r| matches(&r.cell.labels, filter))
        .filter(|r| {
            picks.iter().all(|(axis, label)| match (axis, label) {
                (Some(a), Some(l)) => r.cell.labels.get(*a) == Some(l),
                _ => true,
            })
        })
        .collect()
}

/// One reward panel per (row, col) label pair with a finished cell, one line per series label.
fn figure_panels(
    study: &Study,
    results: &[CellResult<'_>],
    rows: Option<&str>,
    cols: Option<&str>,
    series: &str,
    filter: &BTreeMap<String, String>,
) -> anyhow::Result<Vec<Panel>> {
    let mut panels = Vec::new();
    for row in labels_of(study, rows)? {
        for col in labels_of(study, cols)? {
            let (mut lines, mut bands): (Vec<NamedLine>, Vec<_>) = (Vec::new(), Vec::new());
            let mut optimal = None;
            // One slot per series label, empty when its cell has no finished session, so that a
            // label keeps its colour across panels.
            for s in labels_of(study, Some(series))? {
                let label = s.clone().unwrap_or_default();
                let cells = select(results, filter, &[(rows, &row), (cols, &col), (Some(series), &s)]);
                match cells.iter().find_map(|r| r.stats.as_ref()) {
                    Some(g) => {
                        optimal = optimal.or(g.optimal);
                        lines.push((format!("{label} ({} sessions)", g.sessions), g.reward.clone()));
                        bands.push(g.reward_band.clone());
                    }
                    None => {
                        lines.push((label, Vec::new()));
                        bands.push(Vec::new());
                    }
                }
            }
            let title = [row.clone(), col.clone()].into_iter().flatten().collect::<Vec<_>>().join(" · ");
            panels.push(Panel {
                title: if title.is_empty() { study.env.clone() } else { title },
                x_label: "env steps".into(),
                y_label: "episodic reward".into(),
                series: lines,
                bands,
                hline: optimal.map(|o| (o, "maximum".to_string())),
                style: SeriesStyle::Lines,
            });
        }
    }
    Ok(panels)
}

/// The ranking's panels and its markdown tables.
fn ranking_panels(
    study: &Study,
    results: &[CellResult<'_>],
    rk: &super::spec::Ranking,
) -> anyhow::Result<(Vec<Panel>, String)> {
    let mut panels = Vec::new();
    let mut tables = String::new();
    for p in labels_of(study, rk.panels.as_deref())? {
        let mut lines: Vec<NamedLine> = Vec::new();
        for s in labels_of(study, Some(&rk.series))? {
            let mut ranked: Vec<(String, f64, f64)> =
                select(results, &rk.filter, &[(rk.panels.as_deref(), &p), (Some(rk.series.as_str()), &s)])
                    .into_iter()
                    .filter_map(|r| {
                        let g = r.stats.as_ref()?;
                        g.regret.last().map(|x| (r.cell.name.clone(), x.1, x.2))
                    })
                    .collect();
            ranked.sort_by(|a, b| a.1.total_cmp(&b.1));
            let label = s.clone().unwrap_or_default();
            if ranked.is_empty() {
                lines.push((label, Vec::new()));
                continue;
            }
            let head = p.as_ref().map_or(label.clone(), |p| format!("{p} {label}"));
            writeln!(
                tables,
                "{head}: {}\n",
                ranked
                    .iter()
                    .enumerate()
                    .map(|(i, (name, m, sd))| format!("{}. {name} {:.2} ± {:.2}", i + 1, m / 1e6, sd / 1e6))
                    .collect::<Vec<_>>()
                    .join("; ")
            )?;
            let pts = ranked.iter().enumerate().map(|(i, (_, m, sd))| ((i + 1) as f64, *m, sd / 2.0)).collect();
            lines.push((label, pts));
        }
        if lines.iter().any(|l| !l.1.is_empty()) {
            panels.push(Panel {
                title: p.unwrap_or_else(|| study.env.clone()),
                x_label: "rank".into(),
                y_label: "cumulative regret".into(),
                series: lines,
                bands: Vec::new(),
                hline: None,
                style: SeriesStyle::ErrorBars,
            });
        }
    }
    Ok((panels, tables))
}
