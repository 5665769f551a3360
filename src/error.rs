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
    #[error("unknown env {}; registered envs: {}", quoted(id), known.join(", "))]
    UnknownEnv {
        /// The id asked for.
        id: String,
        /// The registered ids.
        known: Vec<String>,
    },
    /// A config key is unknown, has the wrong type, or its value is out of range.
    #[error("invalid config for env {}: {message}", quoted(env))]
    InvalidConfig {
        /// The env id.
        env: String,
        /// What is wrong and what is accepted.
        message: String,
    },
    /// A model path (or a file a model names) is outside the models directory. The message names
    /// the path as given, never the models directory's own location.
    #[error("model path {} is outside the models directory: give a path relative to it, without '..'", quoted(path))]
    PathEscape {
        /// The path as given.
        path: String,
        /// The server's models directory (not shown in the message).
        models_dir: PathBuf,
    },
    /// A model names a file outside the models directory: an `<include>`, an asset (mesh, height
    /// field, skin, texture) or a compiler directory.
    #[error(
        "{model}: <{element} {attribute}={}> names a file outside the models directory; a model may only use \
         files inside it",
        quoted(value)
    )]
    ModelFileEscape {
        /// The file that names it, relative to the models directory.
        model: String,
        /// The element, e.g. "include" or "mesh".
        element: String,
        /// The attribute, e.g. "file" or "meshdir".
        attribute: String,
        /// The attribute's value as written.
        value: String,
    },
    /// An action has the wrong length or a non-finite value.
    #[error("invalid action: {0}")]
    InvalidAction(String),
    /// No session with that id (never created, closed, or reclaimed after its idle timeout).
    #[error("unknown session {}: it was never created, was closed, or was reclaimed after the idle timeout", quoted(.0))]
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
    /// The caller's interrupt check stopped a call while it waited (Ctrl-C in Python); the
    /// message names the envs that must be reset.
    #[error("interrupted: {0}")]
    Interrupted(String),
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

/// Most characters of a client-given string that error messages echo (ids, paths).
pub const MAX_ECHO_CHARS: usize = 200;

/// `s` quoted (Debug form) for an error message, cut after [`MAX_ECHO_CHARS`] characters with an
/// ellipsis and the original length, so a huge client string cannot blow up the message (a gRPC
/// status travels in HTTP/2 headers of a few KiB).
pub fn quoted(s: &str) -> String {
    match s.char_indices().nth(MAX_ECHO_CHARS) {
        None => format!("{s:?}"),
        Some((cut, _)) => format!("{:?}… ({} characters)", &s[..cut], s.chars().count()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn long_client_strings_are_cut_with_their_length() {
        assert_eq!(quoted("mjcf"), "\"mjcf\"");
        let long = "é".repeat(15_000);
        let q = quoted(&long);
        assert!(q.ends_with("… (15000 characters)"), "{q}");
        assert_eq!(q.chars().filter(|&c| c == 'é').count(), MAX_ECHO_CHARS);
        let e = Error::UnknownEnv { id: long, known: vec!["mjcf".into()] }.to_string();
        assert!(e.len() < 1000 && e.ends_with("registered envs: mjcf"), "{e}");
    }
}
