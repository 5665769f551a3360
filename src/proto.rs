//! Generated gRPC types and service stubs of `proto/ferrogym/v1/ferrogym.proto`.
#![allow(missing_docs, clippy::all)]

/// Package `ferrogym.v1`.
pub mod v1 {
    tonic::include_proto!("ferrogym.v1");

    /// Encoded file descriptor set, for server reflection.
    pub const FILE_DESCRIPTOR_SET: &[u8] = tonic::include_file_descriptor_set!("ferrogym_descriptor");
}
