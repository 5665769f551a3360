//! The in-process trainer: PPO and A2C on libtorch (the `tch` crate), fed by the batch engine.
//!
//! - [`config`]: hyperparameters (TOML), documented defaults per algorithm.
//! - [`gae`], [`normalize`]: advantage estimation and running normalisation (plain Rust).
//! - `net`, `loss`, `trainer`, `policy` (feature `torch`): the Gaussian actor-critic, the two
//!   losses, the training loop with atomic checkpoints, and trained-policy loading.
//! - [`report`]: learning curves over sessions (mean ± std), cumulative regret, figures.
//!
//! A run folder holds run.json (env, env config, trainer config, seed, network shape),
//! metrics.csv (one row per rollout), episodes.csv (one row per finished episode),
//! checkpoint.json + weights-NNNNNN.safetensors (the latest checkpoint), learning_curve.png and,
//! once finished, policy.json + policy.safetensors.

pub mod config;
pub mod gae;
pub mod normalize;
pub mod report;
#[cfg(feature = "torch")]
pub mod loss;
#[cfg(feature = "torch")]
pub mod net;
#[cfg(feature = "torch")]
pub mod policy;
#[cfg(feature = "torch")]
pub mod trainer;

use std::io::Write;
use std::path::Path;

use serde::{Deserialize, Serialize};

pub use config::{Activation, Algo, TrainConfig};

/// run.json: what a run trains on and how.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RunInfo {
    /// Registered env id.
    pub env: String,
    /// The env's config as given.
    pub env_config: serde_json::Value,
    /// Hyperparameters.
    pub train: TrainConfig,
    /// Seed: the batch's env i is seeded with seed + i; libtorch's generator with seed.
    pub seed: u64,
    /// Network shape (obs/action sizes from the env).
    #[cfg(feature = "torch")]
    pub net: net::NetSpec,
    /// Action bounds of the env.
    pub action_low: Vec<f32>,
    /// Action bounds of the env.
    pub action_high: Vec<f32>,
    /// The env's `reward_max_per_step × max_episode_steps`, when it has one (for regret).
    pub optimal_episode_return: Option<f64>,
    /// ferrogym version that wrote it.
    pub version: String,
}

/// Maps an I/O error on `path` to the crate's error.
pub(crate) fn io_at(path: &Path) -> impl FnOnce(std::io::Error) -> crate::Error + '_ {
    move |source| crate::Error::Io { context: format!("writing {}", path.display()), source }
}

/// Writes `bytes` to `path` atomically: a temporary file in the same folder, fsync, rename.
///
/// # Errors
/// I/O errors.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> crate::Result<()> {
    let dir = path.parent().unwrap_or(Path::new("."));
    let tmp = dir.join(format!(".{}.tmp", path.file_name().and_then(|n| n.to_str()).unwrap_or("file")));
    {
        let mut f = std::fs::File::create(&tmp).map_err(io_at(&tmp))?;
        f.write_all(bytes).map_err(io_at(&tmp))?;
        f.sync_all().map_err(io_at(&tmp))?;
    }
    std::fs::rename(&tmp, path).map_err(io_at(path))?;
    Ok(())
}
