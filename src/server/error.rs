//! The one mapping from [`crate::Error`] to gRPC status codes.

use tonic::{Code, Status};

use crate::mujoco::MjError;
use crate::Error;

/// The gRPC code for an error.
pub fn code_of(e: &Error) -> Code {
    match e {
        Error::UnknownEnv { .. } | Error::UnknownSession(_) => Code::NotFound,
        Error::Mujoco(MjError::FileNotFound { .. }) => Code::NotFound,
        Error::InvalidConfig { .. }
        | Error::InvalidAction(_)
        | Error::InvalidArgument(_)
        | Error::PathEscape { .. }
        | Error::Mujoco(_) => Code::InvalidArgument,
        Error::FailedPrecondition(_) | Error::AssetMissing(_) => Code::FailedPrecondition,
        Error::LimitExceeded(_) => Code::ResourceExhausted,
        Error::Internal(_) | Error::Io { .. } => Code::Internal,
    }
}

impl From<Error> for Status {
    fn from(e: Error) -> Status {
        Status::new(code_of(&e), e.to_string())
    }
}
