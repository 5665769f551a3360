//! A training run's folder and every file in it:
//!
//! | file | written | holds |
//! |---|---|---|
//! | run.json | at the start (and by a resume that extends the run) | [`RunInfo`]: env, env config, trainer config, seed, network shape |
//! | metrics.csv | after each rollout | one [`IterationMetrics`] row per rollout: the common columns, then the learner's own (metrics.rs) |
//! | events.out.tfevents.*.ferrogym | after each rollout | the same rows for TensorBoard: the common columns as `train/<column>`, the learner's by their names (`losses/…`), at step `global_step` |
//! | episodes.csv | after each rollout | one [`EpisodeRow`] per finished episode |
//! | checkpoint.json + weights-NNNNNN.safetensors | every `checkpoint_every` rollouts | [`CheckpointState`] and the latest weights |
//! | summary.json | at the end | [`Summary`]: time split, steps/s, when a target return was reached |
//! | policy.json + policy.safetensors | at the end | [`PolicyFile`]: the final policy |
//!
//! (learning_curve.png is drawn by the command line from episodes.csv.) Every file but the CSVs
//! and the event file is replaced atomically; those are appended to, and a resume first drops
//! the rows and events written after the checkpoint it restarts from, then continues them. The
//! CSVs are read and written with the `csv` crate from the row structs, so their headers are the
//! structs' field names.
//!
//! records.rs holds the files' contents (serde structs), csv_rows.rs the CSV reading and
//! writing, tensorboard.rs the event file (tfrecord.rs its framing), io.rs atomic replacement and
//! JSON.

mod csv_rows;
mod io;
pub mod metrics;
mod records;
mod tensorboard;
mod tfrecord;

use std::path::{Path, PathBuf};

use crate::{Error, Result};
use csv_rows::{append_rows, keep_rows_upto, read_rows};
use io::{io_at, read_json, write_json};
pub use metrics::{IterationMetrics, Scalar};
pub use records::{CheckpointState, EpisodeRow, ReachedTarget, RunInfo, Summary, TimeSplit};
#[cfg(feature = "torch")]
pub use records::{PolicyFile, PolicyKind};

/// A run folder (its path; nothing is read or written until asked).
#[derive(Clone, Debug)]
pub struct RunDir {
    path: PathBuf,
}

impl RunDir {
    /// The run folder at `path`.
    pub fn new(path: impl Into<PathBuf>) -> RunDir {
        RunDir { path: path.into() }
    }

    /// Its path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn file(&self, name: &str) -> PathBuf {
        self.path.join(name)
    }

    /// True when the folder holds a run (a run.json).
    pub fn holds_run(&self) -> bool {
        self.file("run.json").is_file()
    }

    /// True when the run has finished (its policy.json is written).
    pub fn is_finished(&self) -> bool {
        self.file("policy.json").is_file()
    }

    /// True when the run has a checkpoint to resume from.
    pub fn has_checkpoint(&self) -> bool {
        self.file("checkpoint.json").is_file()
    }

    /// Creates the folder (and its parents) and writes run.json.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] when the folder already holds a run; I/O errors.
    pub fn create(path: impl Into<PathBuf>, info: &RunInfo) -> Result<RunDir> {
        let run = RunDir::new(path);
        if run.holds_run() {
            return Err(Error::InvalidArgument(format!("{} already holds a run", run.path.display())));
        }
        std::fs::create_dir_all(&run.path).map_err(io_at(&run.path))?;
        run.write_info(info)?;
        Ok(run)
    }

    /// Reads run.json.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] when the folder has no readable run.json.
    pub fn read_info(&self) -> Result<RunInfo> {
        read_json(&self.file("run.json")).map_err(|e| {
            Error::InvalidArgument(format!(
                "{} is not a training run folder (no readable run.json): {e}",
                self.path.display()
            ))
        })
    }

    /// Replaces run.json (e.g. a resume that extends the run's total steps).
    ///
    /// # Errors
    /// I/O errors.
    pub fn write_info(&self, info: &RunInfo) -> Result<()> {
        write_json(&self.file("run.json"), info)
    }

    /// Reads checkpoint.json.
    ///
    /// # Errors
    /// Missing or malformed file.
    pub fn read_checkpoint(&self) -> Result<CheckpointState> {
        read_json(&self.file("checkpoint.json"))
    }

    /// Reads the checkpoint a resume starts from and drops the metrics.csv and episodes.csv
    /// rows and the TensorBoard events written after it (so the resumed run does not repeat
    /// them).
    ///
    /// # Errors
    /// Missing or malformed checkpoint or CSV files; I/O errors.
    pub fn resume_point(&self) -> Result<CheckpointState> {
        let state = self.read_checkpoint()?;
        // A run of an older version continues in today's columns.
        metrics::upgrade(&self.file("metrics.csv"), self.read_info()?.train.algo())?;
        keep_rows_upto(&self.file("metrics.csv"), state.iteration)?;
        keep_rows_upto(&self.file("episodes.csv"), state.global_step)?;
        tensorboard::keep_events_upto(&self.path, state.global_step)?;
        Ok(state)
    }

    /// Appends one row to metrics.csv (created with its header when new) and its scalars to the
    /// TensorBoard event file (created when the folder has none).
    ///
    /// # Errors
    /// I/O errors.
    pub fn append_metrics(&self, row: &IterationMetrics) -> Result<()> {
        metrics::append(&self.file("metrics.csv"), row)?;
        tensorboard::append_metrics(&self.path, row)
    }

    /// Appends rows to episodes.csv (created with its header when new, even without rows).
    ///
    /// # Errors
    /// I/O errors.
    pub fn append_episodes(&self, rows: &[EpisodeRow]) -> Result<()> {
        append_rows(&self.file("episodes.csv"), rows)
    }

    /// Reads metrics.csv.
    ///
    /// # Errors
    /// Missing or malformed file.
    pub fn read_metrics(&self) -> Result<Vec<IterationMetrics>> {
        let algo = self.read_info().ok().map(|i| i.train.algo());
        metrics::read(&self.file("metrics.csv"), algo)
    }

    /// Reads episodes.csv.
    ///
    /// # Errors
    /// Missing or malformed file.
    pub fn read_episodes(&self) -> Result<Vec<EpisodeRow>> {
        read_rows(&self.file("episodes.csv"))
    }

    /// Reads summary.json (written when the run finished).
    ///
    /// # Errors
    /// Missing or malformed file.
    pub fn read_summary(&self) -> Result<Summary> {
        read_json(&self.file("summary.json"))
    }

    /// Writes summary.json (keys in alphabetical order, as earlier versions wrote them).
    ///
    /// # Errors
    /// I/O errors.
    pub fn write_summary(&self, summary: &Summary) -> Result<()> {
        let value = serde_json::to_value(summary).expect("a summary serialises");
        write_json(&self.file("summary.json"), &value)
    }
}

/// Weights and policy files (libtorch).
#[cfg(feature = "torch")]
impl RunDir {
    /// The weights file a checkpoint after `iteration` rollouts writes.
    pub fn checkpoint_weights(iteration: u64) -> String {
        format!("weights-{iteration:06}.safetensors")
    }

    /// Writes the weights and checkpoint.json atomically: the weights go to a new file
    /// (`state.weights`, see [`RunDir::checkpoint_weights`]) first, then checkpoint.json is
    /// replaced (rename) to point at them, then older weight files are removed. A crash at any
    /// point leaves a checkpoint.json whose weights exist.
    ///
    /// # Errors
    /// I/O and libtorch errors.
    pub fn save_checkpoint(&self, vs: &tch::nn::VarStore, state: &CheckpointState) -> Result<()> {
        let name = &state.weights;
        let tmp = self.file(&format!(".{name}.tmp.safetensors"));
        vs.save(&tmp).map_err(crate::agent::net::torch_err)?;
        std::fs::File::open(&tmp).and_then(|f| f.sync_all()).map_err(io_at(&tmp))?;
        std::fs::rename(&tmp, self.file(name)).map_err(io_at(&tmp))?;
        write_json(&self.file("checkpoint.json"), state)?;
        for entry in std::fs::read_dir(&self.path).map_err(io_at(&self.path))? {
            let p = entry.map_err(io_at(&self.path))?.file_name().to_string_lossy().to_string();
            if p.starts_with("weights-") && p.ends_with(".safetensors") && &p != name {
                let _ = std::fs::remove_file(self.file(&p));
            }
        }
        Ok(())
    }

    /// Writes `vs` to the file `name` of this folder atomically (a synced temporary file renamed
    /// over it): the off-policy trainer's networks beside a checkpoint's weights file.
    ///
    /// # Errors
    /// I/O and libtorch errors.
    pub fn save_weights(&self, vs: &tch::nn::VarStore, name: &str) -> Result<()> {
        let tmp = self.file(&format!(".{name}.tmp.safetensors"));
        vs.save(&tmp).map_err(crate::agent::net::torch_err)?;
        std::fs::File::open(&tmp).and_then(|f| f.sync_all()).map_err(io_at(&tmp))?;
        std::fs::rename(&tmp, self.file(name)).map_err(io_at(&tmp))
    }

    /// Writes the final policy: policy.safetensors (the weights) and policy.json (`meta`, whose
    /// `weights` is set to that file), each atomically.
    ///
    /// # Errors
    /// I/O and libtorch errors.
    pub fn save_policy(&self, vs: &tch::nn::VarStore, meta: &PolicyFile) -> Result<()> {
        let tmp = self.file(".policy.tmp.safetensors");
        vs.save(&tmp).map_err(crate::agent::net::torch_err)?;
        std::fs::rename(&tmp, self.file("policy.safetensors")).map_err(io_at(&tmp))?;
        let meta = PolicyFile { weights: "policy.safetensors".into(), ..meta.clone() };
        write_json(&self.file("policy.json"), &meta)
    }

    /// Reads policy.json (the final policy).
    ///
    /// # Errors
    /// Missing or malformed file.
    pub fn read_policy(&self) -> Result<PolicyFile> {
        read_json(&self.file("policy.json"))
    }

    /// The run's final policy, or its latest checkpoint's when it has not finished.
    ///
    /// # Errors
    /// Neither policy.json nor a readable checkpoint.json.
    pub fn latest_policy(&self, info: &RunInfo) -> Result<PolicyFile> {
        if self.is_finished() {
            return self.read_policy();
        }
        let state = self.read_checkpoint()?;
        Ok(PolicyFile {
            kind: PolicyKind::for_algo(info.train.algo()),
            net: info.net.clone(),
            obs_rms: info.train.norm_obs.then_some(state.obs_rms),
            obs_clip: info.train.obs_clip,
            weights: state.weights,
            global_step: state.global_step,
        })
    }

    /// Loads the weights file `name` of this folder into `vs`.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] naming the file when it is missing or does not fit `vs`.
    pub fn load_weights(&self, vs: &mut tch::nn::VarStore, name: &str) -> Result<()> {
        let path = self.file(name);
        vs.load(&path).map_err(|e| Error::InvalidArgument(format!("loading {}: {e}", path.display())))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[cfg(feature = "torch")]
    #[test]
    fn policy_files_without_a_kind_read_as_the_gaussian() {
        let net = crate::agent::net::NetSpec::new(&crate::agent::config::TrainConfig::default(), 2, 1);
        let doc = serde_json::json!({
            "net": net, "obs_rms": null, "obs_clip": 10.0, "weights": "w.safetensors", "global_step": 5
        });
        let file: PolicyFile = serde_json::from_value(doc).unwrap();
        assert_eq!(file.kind, PolicyKind::Gaussian);
        let sac = crate::agent::config::Algo::Sac;
        assert_eq!(PolicyKind::for_algo(sac), PolicyKind::SquashedGaussian);
        let written = serde_json::to_value(PolicyFile { kind: PolicyKind::for_algo(sac), ..file }).unwrap();
        assert_eq!(written["kind"], "squashed_gaussian");
    }

    #[test]
    fn summaries_keep_their_keys_in_alphabetical_order() {
        let dir = tempfile::tempdir().unwrap();
        let run = RunDir::new(dir.path());
        let info = RunInfo {
            env: "panda-reach".into(),
            env_config: serde_json::json!({}),
            train: crate::agent::config::TrainConfig::default(),
            seed: 1,
            #[cfg(feature = "torch")]
            net: crate::agent::net::NetSpec::new(&crate::agent::config::TrainConfig::default(), 1, 1),
            action_low: vec![],
            action_high: vec![],
            optimal_episode_return: None,
            version: "0".into(),
            mujoco_library: None,
        };
        let last = IterationMetrics {
            global_step: 100,
            time_s: 2.0,
            sim_s: 1.0,
            act_s: 0.5,
            learn_s: 0.25,
            ..Default::default()
        };
        run.write_summary(&Summary::new(&info, &last, Some(5.0), Some(ReachedTarget { global_step: 50, wall_s: 1.0 })))
            .unwrap();
        let text = std::fs::read_to_string(dir.path().join("summary.json")).unwrap();
        let doc: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(doc["time_split_s"]["other"], 0.25);
        assert_eq!(doc["steps_per_s"], 50.0);
        assert_eq!(doc["reached_target_at"]["global_step"], 50);
        assert!(doc["final_mean_return"].is_number());
        assert!(text.find("\"algo\"").unwrap() < text.find("\"env\"").unwrap());
    }
}
