//! The crate's error type. Every layer above `mujoco` returns [`Error`]; the gRPC edge maps it to
//! a status code in one place.

use std::path::PathBuf;

use crate::mujoco::MjError;

/// Result with the crate's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Everything a caller of ferrogym can get wrong, or that can fail underneath.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// No env of that id is registered.
    #[error("unknown env {id:?}; registered envs: {}", known.join(", "))]
    UnknownEnv {
        /// The id asked for.
        id: String,
        /// The registered ids.
        known: Vec<String>,
    },
    /// A config key is unknown, has the wrong type, or its value is out of range.
    #[error("invalid config for env {env:?}: {message}")]
    InvalidConfig {
        /// The env id.
        env: String,
        /// What is wrong and what is accepted.
        message: String,
    },
    /// A model path names something outside the models directory.
    #[error("model path {path:?} is outside the models directory {}: give a path relative to it, without '..'", models_dir.display())]
    PathEscape {
        /// The path as given.
        path: String,
        /// The server's models directory.
        models_dir: PathBuf,
    },
    /// An action has the wrong length or a non-finite value.
    #[error("invalid action: {0}")]
    InvalidAction(String),
    /// No session with that id (never created, closed, or reclaimed after its idle timeout).
    #[error("unknown session {0:?}: it was never created, was closed, or was reclaimed after the idle timeout")]
    UnknownSession(String),
    /// A server cap (sessions, envs, message size) would be exceeded.
    #[error("limit exceeded: {0}")]
    LimitExceeded(String),
    /// A request that does not fit the batch (wrong shapes, env ids out of range, …).
    #[error("invalid argument: {0}")]
    InvalidArgument(String),
    /// A call in the wrong state: step before reset, stepping a finished episode with autoreset
    /// disabled, a second step for an env whose step is still in flight.
    #[error("failed precondition: {0}")]
    FailedPrecondition(String),
    /// Something broke inside ferrogym (e.g. an env panicked); the rest keeps working.
    #[error("internal error: {0}")]
    Internal(String),
    /// A required external asset (e.g. robosuite's Panda MJCF) is missing.
    #[error("asset not found: {0}")]
    AssetMissing(String),
    /// MuJoCo rejected a model, or a model-level lookup failed.
    #[error(transparent)]
    Mujoco(#[from] MjError),
    /// Reading or writing a file failed.
    #[error("{context}: {source}")]
    Io {
        /// What was being done.
        context: String,
        /// The underlying error.
        source: std::io::Error,
    },
}
