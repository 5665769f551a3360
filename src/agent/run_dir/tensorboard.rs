//! The run folder's TensorBoard event file, `events.out.tfevents.<unix seconds>.<host>.ferrogym`:
//! a TFRecord stream ([`super::tfrecord`]) of `tensorflow.Event` protobufs, first one with
//! `file_version = "brain.Event:2"`, then one per metrics.csv row holding every column but
//! `global_step` as a scalar at step `global_step`: the common columns as `train/<column>`, the
//! learner's own by their names (`losses/alpha`, …; see [`super::metrics`]).
//!
//! One file per run folder: created with the first row, continued by every later session of the
//! run. A resume first drops the events past the checkpoint it restarts from (as it drops the
//! CSV rows), and any record cut short by a crash, so no step appears twice and TensorBoard reads
//! the file to its end.
//!
//! The messages are TensorBoard's `tensorboard/compat/proto/event.proto` and `summary.proto`,
//! reduced to the fields written here, with their field numbers.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

use prost::Message;

use super::io::{io_at, write_atomic};
use super::metrics::IterationMetrics;
use super::tfrecord::{push_record, read_records};
use crate::Result;

/// What every event file name starts with (TensorBoard finds event files by "tfevents").
const PREFIX: &str = "events.out.tfevents.";
/// What the event files ferrogym writes end with.
const SUFFIX: &str = ".ferrogym";
/// The event format version TensorBoard expects in a file's first event.
const FILE_VERSION: &str = "brain.Event:2";

/// `tensorflow.Event`.
#[derive(Clone, PartialEq, Message)]
struct Event {
    /// Seconds since the Unix epoch.
    #[prost(double, tag = "1")]
    wall_time: f64,
    /// The x axis of TensorBoard's charts: env steps.
    #[prost(int64, tag = "2")]
    step: i64,
    /// The event's content (`oneof what`).
    #[prost(oneof = "What", tags = "3, 5")]
    what: Option<What>,
}

/// `Event.what`.
#[derive(Clone, PartialEq, prost::Oneof)]
enum What {
    /// The file's format, in its first event.
    #[prost(string, tag = "3")]
    FileVersion(String),
    /// Scalars.
    #[prost(message, tag = "5")]
    Summary(Summary),
}

/// `tensorflow.Summary`.
#[derive(Clone, PartialEq, Message)]
struct Summary {
    /// The values.
    #[prost(message, repeated, tag = "1")]
    value: Vec<Value>,
}

/// `tensorflow.Summary.Value`.
#[derive(Clone, PartialEq, Message)]
struct Value {
    /// The series' name.
    #[prost(string, tag = "1")]
    tag: String,
    /// `oneof value` (a oneof, so that 0.0 is written too).
    #[prost(oneof = "Kind", tags = "2")]
    kind: Option<Kind>,
}

/// `Summary.Value.value`.
#[derive(Clone, PartialEq, prost::Oneof)]
enum Kind {
    /// A scalar.
    #[prost(float, tag = "2")]
    SimpleValue(f32),
}

/// Seconds since the Unix epoch.
fn wall_time() -> f64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64())
}

/// The event files of the folder, by name.
fn event_files(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(io_at(dir))? {
        let name = entry.map_err(io_at(dir))?.file_name().to_string_lossy().to_string();
        if name.starts_with(PREFIX) && name.ends_with(SUFFIX) {
            files.push(dir.join(name));
        }
    }
    files.sort();
    Ok(files)
}

/// The name of a new event file: the time and this host (characters other than letters, digits,
/// `.`, `-` and `_` replaced by `_`, so the name stays one path component).
fn new_file_name(unix_s: u64) -> String {
    let host: String = crate::sysinfo::hostname()
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() || matches!(c, '.' | '-' | '_') { c } else { '_' })
        .collect();
    format!("{PREFIX}{unix_s}.{host}{SUFFIX}")
}

/// Appends one event holding `row`'s scalars to the folder's event file (created, with its
/// file-version event, when the folder has none).
pub(super) fn append_metrics(dir: &Path, row: &IterationMetrics) -> Result<()> {
    let now = wall_time();
    let mut bytes = Vec::new();
    let path = match event_files(dir)?.pop() {
        Some(path) => path,
        None => {
            let first = Event { wall_time: now, step: 0, what: Some(What::FileVersion(FILE_VERSION.into())) };
            push_record(&mut bytes, &first.encode_to_vec());
            dir.join(new_file_name(now as u64))
        }
    };
    let value = row
        .tagged_scalars()
        .into_iter()
        .map(|(tag, v)| Value { tag, kind: Some(Kind::SimpleValue(v as f32)) })
        .collect();
    let event = Event { wall_time: now, step: row.global_step as i64, what: Some(What::Summary(Summary { value })) };
    push_record(&mut bytes, &event.encode_to_vec());
    let mut file = std::fs::OpenOptions::new().create(true).append(true).open(&path).map_err(io_at(&path))?;
    file.write_all(&bytes).map_err(io_at(&path))
}

/// Keeps, in each event file of the folder, the intact events at steps ≤ `upto` (the file-version
/// event is at step 0); a file is rewritten (atomically) only when that drops something.
pub(super) fn keep_events_upto(dir: &Path, upto: u64) -> Result<()> {
    if !dir.is_dir() {
        return Ok(());
    }
    for path in event_files(dir)? {
        let bytes = std::fs::read(&path).map_err(io_at(&path))?;
        let mut kept = Vec::with_capacity(bytes.len());
        for record in read_records(&bytes) {
            if Event::decode(record).is_ok_and(|e| e.step <= upto as i64) {
                push_record(&mut kept, record);
            }
        }
        if kept != bytes {
            write_atomic(&path, &kept)?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::super::metrics::{from_legacy, COMMON_COLUMNS};
    use super::*;
    use crate::agent::config::Algo;

    /// The folder's events as (step, [(tag, value)]), the file-version event as (0, [("", 2.0)]).
    fn events(dir: &Path) -> Vec<(i64, Vec<(String, f32)>)> {
        let files = event_files(dir).unwrap();
        assert_eq!(files.len(), 1, "{files:?}");
        let bytes = std::fs::read(&files[0]).unwrap();
        read_records(&bytes)
            .into_iter()
            .map(|r| {
                let e = Event::decode(r).unwrap();
                let values = match e.what {
                    Some(What::FileVersion(v)) => {
                        assert_eq!(v, "brain.Event:2");
                        vec![(String::new(), 2.0)]
                    }
                    Some(What::Summary(s)) => s
                        .value
                        .into_iter()
                        .map(|v| match v.kind {
                            Some(Kind::SimpleValue(x)) => (v.tag, x),
                            None => panic!("{} has no value", v.tag),
                        })
                        .collect(),
                    None => panic!("an empty event"),
                };
                (e.step, values)
            })
            .collect()
    }

    fn row(iteration: u64) -> IterationMetrics {
        IterationMetrics {
            iteration,
            global_step: iteration * 32,
            mean_return: -1.5,
            learner: from_legacy(Algo::Sac, [0.0; 7]),
            ..Default::default()
        }
    }

    #[test]
    fn the_scalars_are_the_csv_columns_but_global_step() {
        let r = row(1);
        let tags: Vec<String> = r.tagged_scalars().into_iter().map(|s| s.0).collect();
        let want: Vec<String> = r
            .header()
            .into_iter()
            .filter(|c| c != "global_step")
            .map(|c| if COMMON_COLUMNS.contains(&c.as_str()) { format!("train/{c}") } else { c })
            .collect();
        assert_eq!(tags, want);
        assert!(tags.contains(&"losses/alpha".to_string()) && tags.contains(&"train/time_s".to_string()));
    }

    #[test]
    fn rows_become_events_by_global_step_after_the_file_version() {
        let dir = tempfile::tempdir().unwrap();
        append_metrics(dir.path(), &row(1)).unwrap();
        append_metrics(dir.path(), &IterationMetrics { time_s: 0.25, ..row(2) }).unwrap();
        let name = event_files(dir.path()).unwrap()[0].file_name().unwrap().to_string_lossy().to_string();
        let parts: Vec<&str> = name.split('.').collect();
        assert_eq!(&parts[..3], &["events", "out", "tfevents"]);
        assert!(parts[3].parse::<u64>().unwrap() > 1_700_000_000, "unix seconds: {name}");
        assert!(name.ends_with(".ferrogym") && !name.contains('/'), "{name}");
        let ev = events(dir.path());
        assert_eq!(ev.iter().map(|e| e.0).collect::<Vec<_>>(), vec![0, 32, 64]);
        let second: std::collections::HashMap<_, _> = ev[2].1.iter().cloned().collect();
        assert_eq!(second.len(), 10 + 6);
        assert_eq!(second["train/iteration"], 2.0);
        assert_eq!(second["train/time_s"], 0.25);
        assert_eq!(second["train/mean_return"], -1.5);
        assert_eq!(second["losses/alpha"], 0.0, "zeros are written (a oneof)");
        assert!(!second.contains_key("train/global_step"));
    }

    #[test]
    fn a_resume_drops_the_events_past_its_checkpoint_and_a_cut_record() {
        let dir = tempfile::tempdir().unwrap();
        for i in 1..=3 {
            append_metrics(dir.path(), &row(i)).unwrap();
        }
        let path = event_files(dir.path()).unwrap().remove(0);
        let before = std::fs::read(&path).unwrap();
        keep_events_upto(dir.path(), 96).unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), before, "nothing to drop: untouched");
        // A crash in the middle of writing a fourth row.
        append_metrics(dir.path(), &row(4)).unwrap();
        let whole = std::fs::read(&path).unwrap();
        std::fs::write(&path, &whole[..whole.len() - 5]).unwrap();
        keep_events_upto(dir.path(), 96).unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), before, "the cut record is dropped");
        keep_events_upto(dir.path(), 64).unwrap();
        assert_eq!(events(dir.path()).iter().map(|e| e.0).collect::<Vec<_>>(), vec![0, 32, 64]);
        // The resumed session continues the same file.
        append_metrics(dir.path(), &row(3)).unwrap();
        assert_eq!(events(dir.path()).iter().map(|e| e.0).collect::<Vec<_>>(), vec![0, 32, 64, 96]);
        keep_events_upto(&dir.path().join("absent"), 0).unwrap();
    }
}
