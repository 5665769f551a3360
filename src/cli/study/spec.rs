//! The study file (TOML): a grid of env settings × trainer settings, and the figures drawn from it.
//!
//! ```toml
//! env = "panda-reach"       # registered env id of every cell
//! seed = 0                  # session k of a cell is seeded SEED + k (default 0)
//! level = 30000             # reward level whose first crossing is reported (default 30000)
//! [base]                    # settings of every cell (the same keys as an axis value, no label)
//! sessions = 3
//! env = { dynamics = "paper" }
//!
//! [[axis]]                  # cells: the product of the axes' values, named LABEL-LABEL-…
//! name = "task"             # in axis order, e.g. "task1-ppo2-gc"
//! values = [
//!   { label = "task1", env = { task = "task1" } },
//!   { label = "task2", env = { task = "task2" } },
//! ]
//!
//! [[rule]]                  # settings for the cells whose labels match `when`, applied after
//! when = { task = "task2" } # base and the axes, in file order
//! total_steps = 400000
//! [[figure]]                # mean ± std reward panels: one panel per rows × cols value, one
//! name = "fig4"             # line per `series` value; `where` keeps a subset of the cells
//! rows = "task"
//! series = "gc"
//! [[ranking]]               # cells ranked by mean cumulative regret, bars of ± std / 2, one
//! name = "fig3"             # series per `series` value, one panel per `panels` value: the
//! series = "gc"             # remaining axes are the permutations ranked (paper 002's Fig. 3)
//! ```
//!
//! Settings (`[base]`, axis values, rules): `env` (env config fields, as `--set`), `hp` (trainer
//! config fields, as `--hp`), `preset`, `algo`, `total_steps`, `sessions`. A later source replaces
//! an earlier one's value key by key.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{bail, ensure, Context};
use serde::Deserialize;

/// A study file.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Study {
    /// What the study is for (printed in the report).
    #[serde(default)]
    pub description: String,
    /// Registered env id of every cell.
    pub env: String,
    /// Seed of session 0 of every cell; session k uses seed + k. Default 0.
    #[serde(default)]
    pub seed: u64,
    /// Episodic reward level whose first crossing the report gives. Default 30000.
    #[serde(default = "default_level")]
    pub level: f64,
    /// Settings of every cell.
    #[serde(default)]
    pub base: Settings,
    /// The grid's axes, in naming order.
    #[serde(default, rename = "axis")]
    pub axes: Vec<Axis>,
    /// Settings for matching cells, in order.
    #[serde(default, rename = "rule")]
    pub rules: Vec<Rule>,
    /// Reward-curve figures.
    #[serde(default, rename = "figure")]
    pub figures: Vec<Figure>,
    /// Regret rankings.
    #[serde(default, rename = "ranking")]
    pub rankings: Vec<Ranking>,
}

fn default_level() -> f64 {
    30_000.0
}

/// What a cell is trained with; every field optional so that sources can be layered.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Settings {
    /// Env config fields (`train --set`).
    #[serde(default)]
    pub env: BTreeMap<String, toml::Value>,
    /// Trainer config fields (`train --hp`).
    #[serde(default)]
    pub hp: BTreeMap<String, toml::Value>,
    /// A shipped trainer preset (`train --preset`).
    pub preset: Option<String>,
    /// The learner (`train --algo`).
    pub algo: Option<String>,
    /// Env steps per session (`train --total-steps`).
    pub total_steps: Option<u64>,
    /// Sessions of the cell (`train --sessions`); default 1.
    pub sessions: Option<usize>,
}

impl Settings {
    /// Lays `other` over `self`.
    fn apply(&mut self, other: &Settings) {
        self.env.extend(other.env.clone());
        self.hp.extend(other.hp.clone());
        self.preset = other.preset.clone().or(self.preset.take());
        self.algo = other.algo.clone().or(self.algo.take());
        self.total_steps = other.total_steps.or(self.total_steps);
        self.sessions = other.sessions.or(self.sessions);
    }
}

/// One axis of the grid.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Axis {
    /// The axis' name, as `when`, `rows`, `series` … name it.
    pub name: String,
    /// Its values, in order.
    pub values: Vec<AxisValue>,
}

/// One value of an axis: a label and its settings (a table with `label` and settings keys).
#[derive(Clone, Debug, Deserialize)]
#[serde(try_from = "toml::Table")]
pub struct AxisValue {
    /// The value's label: part of the cell names, so letters, digits, '.', '_' only.
    pub label: String,
    /// Its settings.
    pub settings: Settings,
}

impl TryFrom<toml::Table> for AxisValue {
    type Error = String;
    fn try_from(mut t: toml::Table) -> Result<Self, String> {
        let label = match t.remove("label") {
            Some(toml::Value::String(s)) => s,
            Some(v) => return Err(format!("an axis value's label must be a string, not {v}")),
            None => return Err("every axis value needs a label".into()),
        };
        let settings = toml::Value::Table(t).try_into().map_err(|e| format!("axis value {label:?}: {e}"))?;
        Ok(AxisValue { label, settings })
    }
}

/// Settings for the cells whose labels match (a table with `when` and settings keys).
#[derive(Clone, Debug, Deserialize)]
#[serde(try_from = "toml::Table")]
pub struct Rule {
    /// Axis name → label; a cell matches when it has every one.
    pub when: BTreeMap<String, String>,
    /// The settings.
    pub settings: Settings,
}

impl TryFrom<toml::Table> for Rule {
    type Error = String;
    fn try_from(mut t: toml::Table) -> Result<Self, String> {
        let when = t.remove("when").ok_or("every rule needs a `when` table (axis = label)")?;
        let when = when.try_into().map_err(|e| format!("a rule's `when` must map axes to labels: {e}"))?;
        let settings = toml::Value::Table(t).try_into().map_err(|e| format!("rule: {e}"))?;
        Ok(Rule { when, settings })
    }
}

/// A figure of mean ± std reward curves.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Figure {
    /// File name (NAME.png).
    pub name: String,
    /// Title; default: the study's env and the figure's name.
    pub title: Option<String>,
    /// One row of panels per value of this axis.
    pub rows: Option<String>,
    /// One column of panels per value of this axis.
    pub cols: Option<String>,
    /// One line per value of this axis.
    pub series: String,
    /// Only the cells with these labels (axis → label).
    #[serde(default, rename = "where")]
    pub filter: BTreeMap<String, String>,
}

/// A Fig. 3-style ranking of cells by mean cumulative regret.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Ranking {
    /// File name (NAME.png).
    pub name: String,
    /// Title; default: the study's env and the ranking's name.
    pub title: Option<String>,
    /// One ranked series per value of this axis.
    pub series: String,
    /// One panel per value of this axis.
    pub panels: Option<String>,
    /// Only the cells with these labels (axis → label).
    #[serde(default, rename = "where")]
    pub filter: BTreeMap<String, String>,
}

/// One cell of the grid, with everything `ferrogym train` needs.
#[derive(Clone, Debug, PartialEq)]
pub struct Cell {
    /// LABEL-LABEL-… in axis order (its folder's name).
    pub name: String,
    /// Axis name → this cell's label.
    pub labels: BTreeMap<String, String>,
    /// Env config fields.
    pub env: BTreeMap<String, toml::Value>,
    /// Trainer config fields.
    pub hp: BTreeMap<String, toml::Value>,
    /// Trainer preset.
    pub preset: Option<String>,
    /// Learner.
    pub algo: Option<String>,
    /// Env steps per session (None: the trainer config's).
    pub total_steps: Option<u64>,
    /// Sessions.
    pub sessions: usize,
}

impl Study {
    /// Reads and checks a study file.
    ///
    /// # Errors
    /// Unreadable or malformed TOML, and every check of [`Study::check`].
    pub fn load(path: &Path) -> anyhow::Result<Study> {
        let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        let study: Study = toml::from_str(&text).with_context(|| format!("parsing the study {}", path.display()))?;
        study.check().with_context(|| format!("in the study {}", path.display()))?;
        Ok(study)
    }

    /// The axis named `name`.
    pub fn axis(&self, name: &str) -> anyhow::Result<&Axis> {
        let names: Vec<&str> = self.axes.iter().map(|a| a.name.as_str()).collect();
        self.axes.iter().find(|a| a.name == name).with_context(|| format!("no axis {name:?} (axes: {names:?})"))
    }

    /// Checks names, labels, rules, figures and rankings against the axes.
    ///
    /// # Errors
    /// Duplicate or empty axes, labels unusable in a folder name, a `when`/`where` naming an
    /// unknown axis or label, figure or ranking axes that are unknown or repeated, or an axis
    /// left with several values that a figure neither plots nor fixes.
    pub fn check(&self) -> anyhow::Result<()> {
        ensure!(self.level.is_finite(), "level must be a finite number");
        for (i, a) in self.axes.iter().enumerate() {
            ensure!(!a.values.is_empty(), "axis {:?} has no values", a.name);
            ensure!(self.axes[..i].iter().all(|b| b.name != a.name), "axis {:?} is declared twice", a.name);
            for (j, v) in a.values.iter().enumerate() {
                let ok =
                    !v.label.is_empty() && v.label.chars().all(|c| c.is_ascii_alphanumeric() || c == '.' || c == '_');
                ensure!(ok, "axis {:?}: label {:?} may hold only letters, digits, '.' and '_'", a.name, v.label);
                ensure!(
                    a.values[..j].iter().all(|w| w.label != v.label),
                    "axis {:?}: label {:?} is given twice",
                    a.name,
                    v.label
                );
            }
        }
        for (k, r) in self.rules.iter().enumerate() {
            self.check_labels(&r.when).with_context(|| format!("rule {} (when)", k + 1))?;
        }
        for f in &self.figures {
            let used: Vec<&str> =
                [f.rows.as_deref(), f.cols.as_deref(), Some(f.series.as_str())].into_iter().flatten().collect();
            self.check_view(&f.name, &used, &f.filter)?;
        }
        for r in &self.rankings {
            let used: Vec<&str> = [Some(r.series.as_str()), r.panels.as_deref()].into_iter().flatten().collect();
            self.check_labels(&r.filter).with_context(|| format!("ranking {:?} (where)", r.name))?;
            check_distinct(&r.name, &used)?;
            for a in &used {
                self.axis(a).with_context(|| format!("ranking {:?}", r.name))?;
            }
        }
        Ok(())
    }

    /// A figure's axes exist, are distinct, and every other axis has one value left.
    fn check_view(&self, name: &str, used: &[&str], filter: &BTreeMap<String, String>) -> anyhow::Result<()> {
        self.check_labels(filter).with_context(|| format!("figure {name:?} (where)"))?;
        check_distinct(name, used)?;
        for a in used {
            self.axis(a).with_context(|| format!("figure {name:?}"))?;
        }
        for a in &self.axes {
            if !used.contains(&a.name.as_str()) && a.values.len() > 1 && !filter.contains_key(&a.name) {
                bail!(
                    "figure {name:?}: axis {:?} has {} values but is neither rows, cols nor series; fix one with `where`",
                    a.name,
                    a.values.len()
                );
            }
        }
        Ok(())
    }

    /// Every axis → label pair names an axis and one of its labels.
    fn check_labels(&self, labels: &BTreeMap<String, String>) -> anyhow::Result<()> {
        for (axis, label) in labels {
            let a = self.axis(axis)?;
            ensure!(
                a.values.iter().any(|v| &v.label == label),
                "axis {axis:?} has no label {label:?} (labels: {:?})",
                a.values.iter().map(|v| v.label.as_str()).collect::<Vec<_>>()
            );
        }
        Ok(())
    }

    /// The cells: the product of the axes in order (the last axis varies fastest), each with
    /// base, then its axis values, then the matching rules laid over each other.
    pub fn cells(&self) -> Vec<Cell> {
        let mut picks: Vec<Vec<&AxisValue>> = vec![Vec::new()];
        for a in &self.axes {
            picks =
                picks.into_iter().flat_map(|p| a.values.iter().map(move |v| [p.clone(), vec![v]].concat())).collect();
        }
        picks
            .into_iter()
            .map(|values| {
                let labels: BTreeMap<String, String> =
                    self.axes.iter().zip(&values).map(|(a, v)| (a.name.clone(), v.label.clone())).collect();
                let mut s = self.base.clone();
                for v in &values {
                    s.apply(&v.settings);
                }
                for r in self.rules.iter().filter(|r| matches(&labels, &r.when)) {
                    s.apply(&r.settings);
                }
                let name = if values.is_empty() {
                    "cell".to_string()
                } else {
                    values.iter().map(|v| v.label.as_str()).collect::<Vec<_>>().join("-")
                };
                Cell {
                    name,
                    labels,
                    env: s.env,
                    hp: s.hp,
                    preset: s.preset,
                    algo: s.algo,
                    total_steps: s.total_steps,
                    sessions: s.sessions.unwrap_or(1),
                }
            })
            .collect()
    }
}

/// True when `labels` has every pair of `when`.
pub fn matches(labels: &BTreeMap<String, String>, when: &BTreeMap<String, String>) -> bool {
    when.iter().all(|(k, v)| labels.get(k) == Some(v))
}

fn check_distinct(name: &str, used: &[&str]) -> anyhow::Result<()> {
    for (i, a) in used.iter().enumerate() {
        ensure!(!used[..i].contains(a), "{name:?} uses axis {a:?} twice");
    }
    Ok(())
}

impl Cell {
    /// The `ferrogym train` arguments of this cell (without `--resume` and the progress flags),
    /// its sessions seeded `seed` …, its mean curve's crossing of `level` reported.
    pub fn train_args(&self, env: &str, seed: u64, level: f64, out: &Path) -> Vec<String> {
        let mut args = vec!["train".to_string(), env.to_string()];
        if let Some(p) = &self.preset {
            args.extend(["--preset".into(), p.clone()]);
        }
        if let Some(a) = &self.algo {
            args.extend(["--algo".into(), a.clone()]);
        }
        for (k, v) in &self.env {
            // --set reads JSON; a TOML value (string, number, bool, array, table) converts.
            let json = serde_json::to_string(v).expect("TOML values serialise to JSON");
            args.extend(["--set".into(), format!("{k}={json}")]);
        }
        for (k, v) in &self.hp {
            args.extend(["--hp".into(), format!("{k}={v}")]);
        }
        if let Some(n) = self.total_steps {
            args.extend(["--total-steps".into(), n.to_string()]);
        }
        args.extend([
            "--sessions".into(),
            self.sessions.to_string(),
            "--seed".into(),
            seed.to_string(),
            "--target-return".into(),
            level.to_string(),
            "--out".into(),
            out.join(&self.name).display().to_string(),
        ]);
        args
    }
}

#[cfg(test)]
mod tests;
