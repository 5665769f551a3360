//! The CSV files of a run folder, read and written with the `csv` crate: rows are serde
//! structs, the header is their field names.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::io::{io_at, write_atomic};
use crate::{Error, Result};

/// The CSV header of rows of type `T`: its serde field names.
pub(super) fn header<T: Serialize + Default>() -> Result<csv::StringRecord> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.serialize(T::default()).map_err(|e| Error::Internal(format!("CSV header: {e}")))?;
    let bytes = w.into_inner().map_err(|e| Error::Internal(format!("CSV header: {e}")))?;
    let mut r = csv::ReaderBuilder::new().has_headers(false).from_reader(bytes.as_slice());
    r.records().next().and_then(|h| h.ok()).ok_or_else(|| Error::Internal("CSV header: nothing written".into()))
}

/// Appends `rows` to the CSV file at `path`; a new (or empty) file gets the header first.
pub(super) fn append_rows<T: Serialize + Default>(path: &Path, rows: &[T]) -> Result<()> {
    let new = std::fs::metadata(path).map_or(true, |m| m.len() == 0);
    let file = std::fs::OpenOptions::new().create(true).append(true).open(path).map_err(io_at(path))?;
    let mut w = csv::WriterBuilder::new().has_headers(false).from_writer(file);
    let csv_err = |e: csv::Error| Error::Io { context: format!("writing {}", path.display()), source: e.into() };
    if new {
        w.write_record(&header::<T>()?).map_err(csv_err)?;
    }
    for row in rows {
        w.serialize(row).map_err(csv_err)?;
    }
    w.flush().map_err(io_at(path))
}

/// Reads every row of the CSV file at `path` (with a header) as `T`.
pub(super) fn read_rows<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<Vec<T>> {
    let bad = |e: csv::Error| Error::InvalidArgument(format!("reading {}: {e}", path.display()));
    csv::Reader::from_path(path).map_err(bad)?.deserialize().collect::<std::result::Result<Vec<T>, _>>().map_err(bad)
}

/// Keeps the CSV's header and the rows whose first column is ≤ `upto`, byte for byte (any
/// columns: older run folders stay readable).
pub(super) fn keep_rows_upto(path: &Path, upto: u64) -> Result<()> {
    if !path.exists() {
        return Ok(());
    }
    let bad = |e: csv::Error| Error::InvalidArgument(format!("reading {}: {e}", path.display()));
    let mut reader = csv::ReaderBuilder::new().has_headers(false).flexible(true).from_path(path).map_err(bad)?;
    let mut kept = csv::WriterBuilder::new().flexible(true).from_writer(Vec::new());
    for (i, record) in reader.records().enumerate() {
        let record = record.map_err(bad)?;
        if i == 0 || record.get(0).and_then(|v| v.parse::<u64>().ok()).is_some_and(|v| v <= upto) {
            kept.write_record(&record).map_err(bad)?;
        }
    }
    let bytes = kept.into_inner().map_err(|e| Error::Internal(format!("CSV buffer: {e}")))?;
    write_atomic(path, &bytes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agent::run_dir::{EpisodeRow, IterationMetrics, RunDir};

    fn metrics(iteration: u64) -> IterationMetrics {
        IterationMetrics {
            iteration,
            global_step: iteration * 128,
            time_s: 1.23456,
            steps_per_s: 1000.04,
            mean_return: f64::NAN,
            learning_rate: 3e-4,
            learner: crate::agent::run_dir::metrics::from_legacy(
                crate::agent::config::Algo::Ppo,
                [-0.0123456789, 0.0, 9.9312345, 0.0, 0.0, 0.0, 0.0],
            ),
            ..IterationMetrics::default()
        }
    }

    #[test]
    fn metrics_csv_has_the_common_then_the_learners_columns_and_the_fixed_number_formats() {
        let dir = tempfile::tempdir().unwrap();
        let run = RunDir::new(dir.path());
        run.append_metrics(&metrics(1)).unwrap();
        run.append_metrics(&metrics(2)).unwrap();
        let text = std::fs::read_to_string(dir.path().join("metrics.csv")).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(
            lines[0],
            "iteration,global_step,time_s,steps_per_s,episodes,mean_return,mean_length,learning_rate,sim_s,act_s,learn_s,\
             losses/policy_loss,losses/value_loss,losses/entropy,losses/approx_kl,losses/clipfrac,\
             losses/explained_variance,charts/action_std"
        );
        assert_eq!(
            lines[1],
            "1,128,1.235,1000.0,0,NaN,0.0,3e-4,0.000,0.000,0.000,-0.012346,0.000000,9.93123,0.000000,0.0000,0.0000,0.0000"
        );
        assert_eq!(lines.len(), 3, "one header");
        let back = run.read_metrics().unwrap();
        assert_eq!(back[1].iteration, 2);
        assert!(back[1].mean_return.is_nan());
        assert_eq!(back[1].time_s, 1.235);
    }

    #[test]
    fn episodes_csv_starts_with_its_header_and_older_files_read() {
        let dir = tempfile::tempdir().unwrap();
        let run = RunDir::new(dir.path());
        run.append_episodes(&[]).unwrap();
        assert_eq!(
            std::fs::read_to_string(dir.path().join("episodes.csv")).unwrap(),
            "global_step,env,episode_return,length\n"
        );
        run.append_episodes(&[EpisodeRow { global_step: 500, env: 3, episode_return: 12.345678, length: 500 }])
            .unwrap();
        assert_eq!(
            std::fs::read_to_string(dir.path().join("episodes.csv")).unwrap(),
            "global_step,env,episode_return,length\n500,3,12.3457,500\n"
        );
        // As the hand-written CSV of earlier versions had it.
        std::fs::write(
            dir.path().join("episodes.csv"),
            "global_step,env,episode_return,length\n40,0,-3.5000,20\n80,1,NaN,20\n",
        )
        .unwrap();
        let eps = run.read_episodes().unwrap();
        assert_eq!(eps[0], EpisodeRow { global_step: 40, env: 0, episode_return: -3.5, length: 20 });
        assert!(eps[1].episode_return.is_nan());
        std::fs::write(dir.path().join("episodes.csv"), "global_step,env,episode_return,length\n40,zero,1.0,2\n")
            .unwrap();
        let err = run.read_episodes().unwrap_err().to_string();
        assert!(err.contains("episodes.csv"), "{err}");
    }

    #[test]
    fn a_resume_drops_the_rows_after_its_checkpoint_byte_for_byte() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("metrics.csv");
        std::fs::write(&path, "iteration,x\n1,0.10\n2,0.20\n3,0.30\n").unwrap();
        keep_rows_upto(&path, 2).unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "iteration,x\n1,0.10\n2,0.20\n");
        keep_rows_upto(&dir.path().join("absent.csv"), 2).unwrap();
    }
}
