//! The one mapping from [`crate::Error`] to gRPC status codes, and the one cap on status messages.

use tonic::{Code, Status};

use crate::mujoco::MjError;
use crate::Error;

/// Longest status message in bytes. A status travels in the `grpc-message` HTTP/2 header,
/// percent-encoded (up to 3 bytes per byte), and clients cap the headers they accept (grpc-core:
/// 8 KiB by default): a longer message would arrive as RESOURCE_EXHAUSTED ("metadata size
/// exceeds limit") instead of its real code. 1024 bytes stay under 3 KiB encoded.
pub const MAX_STATUS_MESSAGE_BYTES: usize = 1024;

/// The gRPC code for an error.
pub fn code_of(e: &Error) -> Code {
    match e {
        Error::UnknownEnv { .. } | Error::UnknownSession(_) => Code::NotFound,
        Error::Mujoco(MjError::FileNotFound { .. }) => Code::NotFound,
        Error::Mujoco(MjError::ResourceLimit(_)) => Code::ResourceExhausted,
        Error::Mujoco(MjError::Compiler(_)) => Code::Internal,
        // No EGL/GL driver on the server: the client cannot fix it by asking differently.
        Error::Mujoco(MjError::Render(_)) => Code::FailedPrecondition,
        Error::InvalidConfig { .. }
        | Error::InvalidAction(_)
        | Error::InvalidArgument(_)
        | Error::PathEscape { .. }
        | Error::ModelFileEscape { .. }
        | Error::Mujoco(_) => Code::InvalidArgument,
        Error::FailedPrecondition(_) | Error::AssetMissing(_) => Code::FailedPrecondition,
        Error::LimitExceeded(_) => Code::ResourceExhausted,
        Error::Interrupted(_) => Code::Cancelled,
        Error::Internal(_) | Error::Io { .. } => Code::Internal,
    }
}

/// `message` cut to at most [`MAX_STATUS_MESSAGE_BYTES`]: its head and its tail (where e.g. the
/// accepted values are listed) with the middle replaced by "… [N characters omitted] …".
/// Client strings are already cut where errors quote them ([`crate::error::quoted`]); this keeps
/// everything else (a serde message naming a huge unknown key, a list of thousands of env ids)
/// from pushing the status code out of reach.
pub fn clip_message(message: &str) -> String {
    if message.len() <= MAX_STATUS_MESSAGE_BYTES {
        return message.to_string();
    }
    let floor = |mut i: usize| {
        while !message.is_char_boundary(i) {
            i -= 1;
        }
        i
    };
    let ceil = |mut i: usize| {
        while !message.is_char_boundary(i) {
            i += 1;
        }
        i
    };
    // Room for the marker (under 64 bytes) between head and tail.
    let head = floor(MAX_STATUS_MESSAGE_BYTES * 3 / 4 - 64);
    let tail = ceil(message.len() - MAX_STATUS_MESSAGE_BYTES / 5);
    let omitted = message[head..tail].chars().count();
    format!("{}… [{omitted} of {} characters omitted] …{}", &message[..head], message.chars().count(), &message[tail..])
}

impl From<Error> for Status {
    fn from(e: Error) -> Status {
        Status::new(code_of(&e), clip_message(&e.to_string()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn long_messages_keep_head_and_tail_within_the_cap() {
        assert_eq!(clip_message("short"), "short");
        for filler in ["x", "é", "日本"] {
            let m = format!("START{}END", filler.repeat(10_000));
            let c = clip_message(&m);
            assert!(c.len() <= MAX_STATUS_MESSAGE_BYTES, "{}", c.len());
            assert!(c.starts_with("START") && c.ends_with("END"), "{c}");
            assert!(c.contains(&format!("of {} characters omitted", m.chars().count())), "{c}");
        }
    }
}
