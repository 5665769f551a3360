//! Errors of the MuJoCo layer.

use std::path::PathBuf;

/// What can go wrong when loading or addressing a MuJoCo model.
#[derive(Clone, Debug, thiserror::Error)]
pub enum MjError {
    /// The MuJoCo library file is not what it claims to be, or cannot be found.
    #[error("MuJoCo library: {0}")]
    Library(String),
    /// The shared library and the headers the crate was compiled against disagree.
    #[error(
        "MuJoCo library version {library} does not match the headers ferrogym was built with \
         ({headers}); install Debian's libmujoco-dev 2.2.2 and rebuild"
    )]
    VersionMismatch {
        /// `mj_version()` of the loaded library (e.g. 222).
        library: i32,
        /// `mjVERSION_HEADER` of the headers.
        headers: i32,
    },
    /// The model file does not exist or is not a regular file.
    #[error("model file {} not found (or not a regular file)", path.display())]
    FileNotFound {
        /// The path as given.
        path: PathBuf,
    },
    /// MuJoCo's compiler rejected the model; `message` is MuJoCo's own text.
    #[error("MuJoCo could not load {source_name}: {message}")]
    Load {
        /// File path, or `<string>` for in-memory XML.
        source_name: String,
        /// The error MuJoCo reported.
        message: String,
    },
    /// A name lookup found nothing.
    #[error("the model has no {kind} named {name:?}")]
    UnknownName {
        /// Object kind, e.g. "body" or "site".
        kind: &'static str,
        /// The name that was looked up.
        name: String,
    },
    /// A caller-provided buffer has the wrong length.
    #[error("{what}: expected {expected} values, got {got}")]
    Length {
        /// What the buffer is for.
        what: &'static str,
        /// Expected number of values.
        expected: usize,
        /// Number of values given.
        got: usize,
    },
    /// An argument outside the accepted range.
    #[error("invalid argument: {0}")]
    Invalid(String),
    /// Headless rendering is unavailable (no EGL/OpenGL driver) or the GL driver failed.
    #[error("rendering: {0}")]
    Render(String),
    /// Compiling a model ran past a memory or time limit (in the compile child process).
    #[error("{0}")]
    ResourceLimit(String),
    /// The compile child process could not be run, or answered nonsense.
    #[error("model compiler process: {0}")]
    Compiler(String),
}
