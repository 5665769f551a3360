//! metrics.csv: one [`IterationMetrics`] row per iteration — the columns every learner has
//! (progress, returns, learning rate, where the time went), then the learner's own scalars,
//! named as CleanRL logs them (`losses/policy_loss`, `losses/alpha`, `losses/qf1_values`, …;
//! [`learner_columns`] lists each learner's). The same names are the TensorBoard tags of the
//! learner's scalars; the common columns are tagged `train/<column>`.
//!
//! Run folders written before the learner columns existed (format 0) have the seven loss
//! columns every learner shared (`policy_loss` … `action_std`, their meanings changing per
//! learner): they are read into today's names ([`from_legacy`]), and a resumed run's metrics.csv
//! is rewritten in today's format first.

use std::path::Path;

use super::io::{io_at, write_atomic};
use crate::agent::config::Algo;
use crate::{Error, Result};

/// The columns every learner shares, in the CSV's order (`learner` scalars follow them).
pub const COMMON_COLUMNS: [&str; 11] = [
    "iteration",
    "global_step",
    "time_s",
    "steps_per_s",
    "episodes",
    "mean_return",
    "mean_length",
    "learning_rate",
    "sim_s",
    "act_s",
    "learn_s",
];

/// The seven loss columns of format-0 metrics.csv files, shared by every learner.
pub const LEGACY_COLUMNS: [&str; 7] =
    ["policy_loss", "value_loss", "entropy", "approx_kl", "clip_fraction", "explained_variance", "action_std"];

/// One of a learner's own scalars: its name, the value, and the decimals metrics.csv writes.
#[derive(Clone, Debug, PartialEq)]
pub struct Scalar {
    /// Name (CleanRL's, e.g. `losses/alpha`): the CSV column and the TensorBoard tag.
    pub name: String,
    /// Value (NaN when the iteration made no update, e.g. before `learning_starts`).
    pub value: f64,
    /// Decimals in metrics.csv.
    pub decimals: usize,
}

/// What one rollout + update reports: one row of metrics.csv. For the off-policy learners (SAC,
/// DDPG, TD3) an iteration is `n_steps` batch steps with their updates.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct IterationMetrics {
    /// Rollouts done, counting this one.
    pub iteration: u64,
    /// Env steps so far (all envs).
    pub global_step: u64,
    /// Wall time of the run so far (s), over all resumes.
    pub time_s: f64,
    /// Env steps per second of this iteration (rollout + update).
    pub steps_per_s: f64,
    /// Episodes finished so far.
    pub episodes: u64,
    /// Mean return of the last `return_window` finished episodes (NaN before the first).
    pub mean_return: f64,
    /// Mean length of those episodes.
    pub mean_length: f64,
    /// Learning rate used (SAC, DDPG/TD3: `policy_lr`; TRPO: the critic's Adam; ACKTR: K-FAC's).
    pub learning_rate: f64,
    /// Cumulative seconds in batch.step (physics).
    pub sim_s: f64,
    /// Cumulative seconds choosing actions and recording steps during rollouts.
    pub act_s: f64,
    /// Cumulative seconds in GAE and gradient updates.
    pub learn_s: f64,
    /// The learner's own scalars, in [`learner_columns`]'s order.
    pub learner: Vec<Scalar>,
}

/// Each learner's own columns: (name, the format-0 column it was written in, decimals). Means
/// over the iteration's gradient steps.
///
/// - PPO, A2C: the clipped surrogate (A2C: plain) policy loss, the value loss, the entropy,
///   approximate KL between the rollout policy and the updated one, PPO's fraction of clipped
///   ratios, explained variance of the value targets by the rollout's values, and the mean σ.
/// - ACKTR: A2C's losses before the step, mean((r − 1) − log r) after it, the trust-region
///   scale s ∈ (0, 1] of the natural-gradient step (NaN for the cold-start steps).
/// - TRPO: −L(θ) (the negated surrogate of the policy kept), the critic's mean squared error,
///   the entropy after the update, the exact mean KL(π_old ‖ π_θ) of the accepted step (0 when
///   rejected), the line search's failed trials / `line_search_max_iter`.
/// - SAC: actor loss, twin critics' loss, −mean log π of the squashed actions, the temperature
///   loss, α, and the mean Q1(s, a) of the minibatches.
/// - DDPG, TD3: actor loss −mean Q1(s, μ(s)) over the delayed actor steps, the critics' mean
///   squared TD error (TD3: the mean of the two), and the mean Q1(s, a).
pub fn learner_columns(algo: Algo) -> &'static [(&'static str, &'static str, usize)] {
    const PPO: &[(&str, &str, usize)] = &[
        ("losses/policy_loss", "policy_loss", 6),
        ("losses/value_loss", "value_loss", 6),
        ("losses/entropy", "entropy", 5),
        ("losses/approx_kl", "approx_kl", 6),
        ("losses/clipfrac", "clip_fraction", 4),
        ("losses/explained_variance", "explained_variance", 4),
        ("charts/action_std", "action_std", 4),
    ];
    const A2C: &[(&str, &str, usize)] = &[
        ("losses/policy_loss", "policy_loss", 6),
        ("losses/value_loss", "value_loss", 6),
        ("losses/entropy", "entropy", 5),
        ("losses/approx_kl", "approx_kl", 6),
        ("losses/explained_variance", "explained_variance", 4),
        ("charts/action_std", "action_std", 4),
    ];
    const ACKTR: &[(&str, &str, usize)] = &[
        ("losses/policy_loss", "policy_loss", 6),
        ("losses/value_loss", "value_loss", 6),
        ("losses/entropy", "entropy", 5),
        ("losses/approx_kl", "approx_kl", 6),
        ("losses/trust_region_scale", "clip_fraction", 4),
        ("losses/explained_variance", "explained_variance", 4),
        ("charts/action_std", "action_std", 4),
    ];
    const TRPO: &[(&str, &str, usize)] = &[
        ("losses/policy_loss", "policy_loss", 6),
        ("losses/value_loss", "value_loss", 6),
        ("losses/entropy", "entropy", 5),
        ("losses/kl", "approx_kl", 6),
        ("losses/line_search_failed_fraction", "clip_fraction", 4),
        ("losses/explained_variance", "explained_variance", 4),
        ("charts/action_std", "action_std", 4),
    ];
    const SAC: &[(&str, &str, usize)] = &[
        ("losses/actor_loss", "policy_loss", 6),
        ("losses/qf_loss", "value_loss", 6),
        ("losses/entropy", "entropy", 5),
        ("losses/alpha_loss", "approx_kl", 6),
        ("losses/alpha", "clip_fraction", 4),
        ("losses/qf1_values", "explained_variance", 4),
    ];
    const TD3: &[(&str, &str, usize)] = &[
        ("losses/actor_loss", "policy_loss", 6),
        ("losses/qf_loss", "value_loss", 6),
        ("losses/qf1_values", "explained_variance", 4),
    ];
    match algo {
        Algo::Ppo => PPO,
        Algo::A2c => A2C,
        Algo::Acktr => ACKTR,
        Algo::Trpo => TRPO,
        Algo::Sac => SAC,
        Algo::Ddpg | Algo::Td3 => TD3,
    }
}

/// `algo`'s scalars from the seven shared loss values, in [`LEGACY_COLUMNS`]' order (what the
/// learners compute, and what format-0 files hold).
pub fn from_legacy(algo: Algo, values: [f64; 7]) -> Vec<Scalar> {
    learner_columns(algo)
        .iter()
        .map(|&(name, old, decimals)| {
            let k = LEGACY_COLUMNS.iter().position(|c| *c == old).expect("a legacy column");
            Scalar { name: name.to_string(), value: values[k], decimals }
        })
        .collect()
}

impl IterationMetrics {
    /// The learner's scalar `name`, if it reports one.
    pub fn scalar(&self, name: &str) -> Option<f64> {
        self.learner.iter().find(|s| s.name == name).map(|s| s.value)
    }

    /// Every column but `global_step` (the x axis) as (TensorBoard tag, value): the common
    /// columns as `train/<column>`, the learner's scalars by their own names.
    pub fn tagged_scalars(&self) -> Vec<(String, f64)> {
        let common = self.common_values();
        let mut out: Vec<(String, f64)> = COMMON_COLUMNS
            .iter()
            .zip(common)
            .filter(|(c, _)| **c != "global_step")
            .map(|(c, v)| (format!("train/{c}"), v))
            .collect();
        out.extend(self.learner.iter().map(|s| (s.name.clone(), s.value)));
        out
    }

    fn common_values(&self) -> [f64; 11] {
        [
            self.iteration as f64,
            self.global_step as f64,
            self.time_s,
            self.steps_per_s,
            self.episodes as f64,
            self.mean_return,
            self.mean_length,
            self.learning_rate,
            self.sim_s,
            self.act_s,
            self.learn_s,
        ]
    }

    /// The CSV header of this row: the common columns, then the learner's.
    pub fn header(&self) -> Vec<String> {
        COMMON_COLUMNS.iter().map(|c| c.to_string()).chain(self.learner.iter().map(|s| s.name.clone())).collect()
    }

    /// The CSV record (the fixed formats metrics.csv has always used).
    fn record(&self) -> Vec<String> {
        let mut r = vec![
            self.iteration.to_string(),
            self.global_step.to_string(),
            format!("{:.3}", self.time_s),
            format!("{:.1}", self.steps_per_s),
            self.episodes.to_string(),
            format!("{:.3}", self.mean_return),
            format!("{:.1}", self.mean_length),
            format!("{:e}", self.learning_rate),
            format!("{:.3}", self.sim_s),
            format!("{:.3}", self.act_s),
            format!("{:.3}", self.learn_s),
        ];
        r.extend(self.learner.iter().map(|s| format!("{:.prec$}", s.value, prec = s.decimals)));
        r
    }
}

fn bad(path: &Path, what: impl std::fmt::Display) -> Error {
    Error::InvalidArgument(format!("reading {}: {what}", path.display()))
}

/// The rows of a metrics.csv, today's format or format 0 (`algo`, the run's learner, names the
/// legacy columns; None: no run.json to say, and a format-0 file is an error).
///
/// # Errors
/// The file cannot be read, or a row does not parse.
pub fn read(path: &Path, algo: Option<Algo>) -> Result<Vec<IterationMetrics>> {
    let mut reader = csv::Reader::from_path(path).map_err(|e| bad(path, e))?;
    let header: Vec<String> = reader.headers().map_err(|e| bad(path, e))?.iter().map(str::to_string).collect();
    let col = |name: &str| header.iter().position(|h| h == name);
    let legacy = LEGACY_COLUMNS.iter().all(|c| col(c).is_some());
    let legacy_algo = match (legacy, algo) {
        (true, None) => {
            return Err(bad(path, "a format-0 metrics.csv is read by its run's learner: run.json is missing"))
        }
        (_, a) => a.unwrap_or(Algo::Ppo),
    };
    let common: Vec<usize> = COMMON_COLUMNS
        .iter()
        .map(|c| col(c).ok_or_else(|| bad(path, format!("no column {c:?}"))))
        .collect::<Result<_>>()?;
    let mut rows = Vec::new();
    for record in reader.records() {
        let record = record.map_err(|e| bad(path, e))?;
        let num = |k: usize| -> Result<f64> {
            let text = record.get(k).unwrap_or("");
            text.parse::<f64>().map_err(|_| bad(path, format!("column {:?}: {text:?} is not a number", header[k])))
        };
        let int = |k: usize| -> Result<u64> {
            let text = record.get(k).unwrap_or("");
            text.parse::<u64>().map_err(|_| bad(path, format!("column {:?}: {text:?} is not a count", header[k])))
        };
        let learner = if legacy {
            let mut values = [0.0; 7];
            for (v, c) in values.iter_mut().zip(LEGACY_COLUMNS) {
                *v = num(col(c).expect("checked"))?;
            }
            from_legacy(legacy_algo, values)
        } else {
            (0..header.len())
                .filter(|k| !common.contains(k))
                .map(|k| Ok(Scalar { name: header[k].clone(), value: num(k)?, decimals: 6 }))
                .collect::<Result<_>>()?
        };
        rows.push(IterationMetrics {
            iteration: int(common[0])?,
            global_step: int(common[1])?,
            time_s: num(common[2])?,
            steps_per_s: num(common[3])?,
            episodes: int(common[4])?,
            mean_return: num(common[5])?,
            mean_length: num(common[6])?,
            learning_rate: num(common[7])?,
            sim_s: num(common[8])?,
            act_s: num(common[9])?,
            learn_s: num(common[10])?,
            learner,
        });
    }
    Ok(rows)
}

/// True when the metrics.csv at `path` has the format-0 loss columns.
fn is_legacy(path: &Path) -> Result<bool> {
    let mut reader = csv::Reader::from_path(path).map_err(|e| bad(path, e))?;
    let header = reader.headers().map_err(|e| bad(path, e))?;
    Ok(LEGACY_COLUMNS.iter().all(|c| header.iter().any(|h| h == *c)))
}

fn write_records(rows: &[IterationMetrics], with_header: bool) -> Result<Vec<u8>> {
    let mut w = csv::WriterBuilder::new().flexible(true).from_writer(Vec::new());
    let csv_err = |e: csv::Error| Error::Internal(format!("CSV buffer: {e}"));
    if let (true, Some(first)) = (with_header, rows.first()) {
        w.write_record(first.header()).map_err(csv_err)?;
    }
    for row in rows {
        w.write_record(row.record()).map_err(csv_err)?;
    }
    w.into_inner().map_err(|e| Error::Internal(format!("CSV buffer: {e}")))
}

/// Rewrites a format-0 metrics.csv in today's format (a resumed old run continues in it).
///
/// # Errors
/// I/O errors, rows that do not parse.
pub fn upgrade(path: &Path, algo: Algo) -> Result<()> {
    if !path.is_file() || !is_legacy(path)? {
        return Ok(());
    }
    let mut rows = read(path, Some(algo))?;
    for r in &mut rows {
        // Decimals as the legacy columns had them.
        for (s, &(_, _, decimals)) in r.learner.iter_mut().zip(learner_columns(algo)) {
            s.decimals = decimals;
        }
    }
    write_atomic(path, &write_records(&rows, true)?)
}

/// Appends `row` to the metrics.csv at `path` (a new or empty file gets the header first); the
/// file's header must be the row's.
///
/// # Errors
/// I/O errors; a file whose columns are another learner's.
pub fn append(path: &Path, row: &IterationMetrics) -> Result<()> {
    let new = std::fs::metadata(path).map_or(true, |m| m.len() == 0);
    if !new {
        let mut reader = csv::Reader::from_path(path).map_err(|e| bad(path, e))?;
        let header: Vec<String> = reader.headers().map_err(|e| bad(path, e))?.iter().map(str::to_string).collect();
        if header != row.header() {
            return Err(Error::FailedPrecondition(format!(
                "{} has the columns {header:?}, this run writes {:?}",
                path.display(),
                row.header()
            )));
        }
    }
    let bytes = write_records(std::slice::from_ref(row), new)?;
    use std::io::Write;
    let mut file = std::fs::OpenOptions::new().create(true).append(true).open(path).map_err(io_at(path))?;
    file.write_all(&bytes).map_err(io_at(path))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(algo: Algo, iteration: u64) -> IterationMetrics {
        IterationMetrics {
            iteration,
            global_step: iteration * 32,
            time_s: 0.5,
            mean_return: f64::NAN,
            learning_rate: 3e-4,
            learner: from_legacy(algo, [1.0, 2.0, 3.0, 4.0, 0.25, 0.5, f64::NAN]),
            ..Default::default()
        }
    }

    #[test]
    fn rows_round_trip_with_the_learners_own_columns() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("metrics.csv");
        for k in 1..=2 {
            append(&path, &row(Algo::Sac, k)).unwrap();
        }
        let text = std::fs::read_to_string(&path).unwrap();
        let header = text.lines().next().unwrap();
        assert!(
            header.ends_with(
                "losses/actor_loss,losses/qf_loss,losses/entropy,losses/alpha_loss,losses/alpha,losses/qf1_values"
            ),
            "{header}"
        );
        assert!(text.lines().nth(1).unwrap().starts_with("1,32,0.500,0.0,0,NaN,0.0,3e-4,"), "{text}");
        let back = read(&path, Some(Algo::Sac)).unwrap();
        assert_eq!(back.len(), 2);
        assert_eq!(back[1].scalar("losses/alpha"), Some(0.25));
        assert_eq!(back[1].scalar("losses/qf1_values"), Some(0.5));
        assert!(back[0].mean_return.is_nan());
        // Another learner's row is refused, not appended under the wrong header.
        let e = append(&path, &row(Algo::Td3, 3)).unwrap_err().to_string();
        assert!(e.contains("columns"), "{e}");
    }

    #[test]
    fn a_format_0_file_reads_by_the_runs_learner_and_upgrades_in_place() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("metrics.csv");
        std::fs::write(
            &path,
            "iteration,global_step,time_s,steps_per_s,episodes,mean_return,mean_length,learning_rate,policy_loss,\
             value_loss,entropy,approx_kl,clip_fraction,explained_variance,action_std,sim_s,act_s,learn_s\n\
             1,128,0.042,3080.3,0,NaN,NaN,3e-4,0.5,1.5,NaN,0.01,0.2,3.5,NaN,0.042,0.000,0.000\n",
        )
        .unwrap();
        let rows = read(&path, Some(Algo::Sac)).unwrap();
        assert!(read(&path, None).is_err(), "format 0 needs the learner");
        assert_eq!(rows[0].scalar("losses/alpha"), Some(0.2), "SAC's α was in clip_fraction");
        assert_eq!(rows[0].scalar("losses/qf1_values"), Some(3.5));
        assert_eq!(rows[0].scalar("losses/clipfrac"), None);
        upgrade(&path, Algo::Sac).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(text.starts_with("iteration,global_step,time_s") && text.contains("losses/alpha"), "{text}");
        assert!(text.contains(",0.2000,"), "{text}");
        append(&path, &row(Algo::Sac, 2)).unwrap();
        assert_eq!(read(&path, None).unwrap().len(), 2, "today's format reads without run.json");
    }
}
