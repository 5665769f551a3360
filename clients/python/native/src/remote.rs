//! [`NativeChannel`]: the Rust gRPC client (tonic, the one `ferrogym bench --grpc` uses) as the
//! transport of the Python client's calls.
//!
//! Python builds each request message and decodes each reply with its protobuf classes, as
//! before; this module carries the encoded bytes over HTTP/2 with the GIL released. A raw codec
//! passes the bytes through untouched (no decode and re-encode in Rust), and a current-thread
//! tokio runtime drives the connection on the calling thread, so a call costs no thread
//! hand-off. grpcio's own channel stays the fallback (`ferrogym.client` picks).
//!
//! Errors come back as [`RpcError`] with the gRPC status code as an int and the server's
//! message; Ctrl-C during a call (it is checked every 20 ms) drops the call and raises
//! `KeyboardInterrupt`.

use std::error::Error as _;
use std::time::Duration;

use bytes::{Buf, BufMut};
use pyo3::exceptions::{PyException, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyBytes;
use tonic::codec::{Codec, DecodeBuf, Decoder, EncodeBuf, Encoder};
use tonic::codegen::http::uri::PathAndQuery;
use tonic::transport::{Certificate, Channel, ClientTlsConfig, Endpoint};
use tonic::{Code, Status};

pyo3::create_exception!(
    _native,
    RpcError,
    PyException,
    "A gRPC call that failed: args are (code: int, the status code; message: str)."
);

/// The service every method path is under.
const SERVICE: &str = "/ferrogym.v1.FerroGym/";
/// Largest message either way (the Python channel's cap too).
const MAX_MESSAGE_BYTES: usize = 256 << 20;
/// How often a waiting call looks for Ctrl-C.
const SIGNAL_POLL: Duration = Duration::from_millis(20);

/// Encoded messages in and out, as they are.
#[derive(Clone, Copy, Default)]
struct RawCodec;

impl Codec for RawCodec {
    type Encode = Vec<u8>;
    type Decode = Vec<u8>;
    type Encoder = RawCodec;
    type Decoder = RawCodec;

    fn encoder(&mut self) -> RawCodec {
        RawCodec
    }

    fn decoder(&mut self) -> RawCodec {
        RawCodec
    }
}

impl Encoder for RawCodec {
    type Item = Vec<u8>;
    type Error = Status;

    fn encode(&mut self, item: Vec<u8>, dst: &mut EncodeBuf<'_>) -> Result<(), Status> {
        dst.put_slice(&item);
        Ok(())
    }
}

impl Decoder for RawCodec {
    type Item = Vec<u8>;
    type Error = Status;

    fn decode(&mut self, src: &mut DecodeBuf<'_>) -> Result<Option<Vec<u8>>, Status> {
        let mut message = vec![0; src.remaining()];
        src.copy_to_slice(&mut message);
        Ok(Some(message))
    }
}

/// One HTTP/2 connection to a ferrogym server (made on the first call).
#[pyclass(module = "ferrogym._native", frozen)]
pub struct NativeChannel {
    runtime: tokio::runtime::Runtime,
    channel: Channel,
    authorization: Option<tonic::metadata::AsciiMetadataValue>,
    address: String,
}

#[pymethods]
impl NativeChannel {
    /// `NativeChannel(address, token=None, root_certificates=None)`: `address` is host:port;
    /// `token` is sent as `authorization: Bearer TOKEN`; PEM `root_certificates` switch to TLS.
    #[new]
    #[pyo3(signature = (address, token=None, root_certificates=None))]
    fn new(address: &str, token: Option<&str>, root_certificates: Option<Vec<u8>>) -> PyResult<NativeChannel> {
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .map_err(|e| PyValueError::new_err(format!("cannot start the client's runtime: {e}")))?;
        let scheme = if root_certificates.is_some() { "https" } else { "http" };
        let bad = |e: tonic::transport::Error| PyValueError::new_err(format!("bad address {address:?}: {e}"));
        let mut endpoint = Endpoint::from_shared(format!("{scheme}://{address}")).map_err(bad)?;
        if let Some(pem) = root_certificates {
            let tls = ClientTlsConfig::new().ca_certificate(Certificate::from_pem(pem));
            endpoint = endpoint.tls_config(tls).map_err(bad)?;
        }
        // The channel's connection task is spawned on this runtime; it runs while a call waits.
        let channel = {
            let _entered = runtime.enter();
            endpoint.connect_lazy()
        };
        let authorization = token
            .map(|t| format!("Bearer {t}").parse())
            .transpose()
            .map_err(|_| PyValueError::new_err("the token must be printable ASCII"))?;
        Ok(NativeChannel { runtime, channel, authorization, address: address.to_string() })
    }

    /// Sends the encoded request of `method` (e.g. "Step") and returns the encoded reply;
    /// `timeout` in seconds (None: none). Raises `RpcError(code, message)`.
    #[pyo3(signature = (method, request, timeout=None))]
    fn call<'py>(
        &self,
        py: Python<'py>,
        method: &str,
        request: &[u8],
        timeout: Option<f64>,
    ) -> PyResult<Bound<'py, PyBytes>> {
        let path = PathAndQuery::try_from(format!("{SERVICE}{method}"))
            .map_err(|e| PyValueError::new_err(format!("bad method name {method:?}: {e}")))?;
        let mut req = tonic::Request::new(request.to_vec());
        if let Some(t) = timeout {
            if !(t.is_finite() && t > 0.0) {
                return Err(PyValueError::new_err(format!("timeout must be a positive number of seconds, got {t}")));
            }
            req.set_timeout(Duration::from_secs_f64(t));
        }
        if let Some(v) = &self.authorization {
            req.metadata_mut().insert("authorization", v.clone());
        }
        let mut grpc = tonic::client::Grpc::new(self.channel.clone())
            .max_decoding_message_size(MAX_MESSAGE_BYTES)
            .max_encoding_message_size(MAX_MESSAGE_BYTES);
        let answer = py.allow_threads(|| {
            self.runtime.block_on(async {
                let call = async {
                    grpc.ready().await.map_err(|e| Status::unavailable(e.to_string()))?;
                    grpc.unary::<Vec<u8>, Vec<u8>, RawCodec>(req, path, RawCodec).await
                };
                tokio::pin!(call);
                loop {
                    let nap = tokio::time::sleep(SIGNAL_POLL);
                    tokio::select! {
                        biased;
                        answer = &mut call => return PyResult::Ok(answer),
                        // Ctrl-C: the handler's KeyboardInterrupt ends the call (dropping it).
                        _ = nap => Python::with_gil(|py| py.check_signals())?,
                    }
                }
            })
        })?;
        match answer {
            Ok(reply) => Ok(PyBytes::new(py, &reply.into_inner())),
            Err(status) => Err(rpc_error(&status, timeout)),
        }
    }

    /// The address it was made with.
    #[getter]
    fn address(&self) -> &str {
        &self.address
    }

    fn __repr__(&self) -> String {
        format!("NativeChannel({:?})", self.address)
    }
}

/// A status as `RpcError(code, message)`. tonic reports its own deadline as CANCELLED
/// "Timeout expired": that is DEADLINE_EXCEEDED, as gRPC's other clients say.
fn rpc_error(status: &Status, timeout: Option<f64>) -> PyErr {
    let mut code = status.code();
    let mut message = status.message().to_string();
    if let (Some(t), Code::Cancelled) = (timeout, code) {
        if message == tonic::TimeoutExpired(()).to_string() {
            code = Code::DeadlineExceeded;
            message = format!("Deadline Exceeded: no reply within {t} s");
        }
    }
    // A connection that broke under the call (the server went away): tonic says UNKNOWN
    // "transport error"; gRPC's status rules (and grpcio) say UNAVAILABLE, which callers retry.
    if code == Code::Unknown {
        if let Some(source) = status.source() {
            if source.is::<tonic::transport::Error>() {
                code = Code::Unavailable;
                message = error_chain(source);
            }
        }
    }
    if message.is_empty() && code == Code::Unavailable {
        message = "failed to connect".into();
    }
    RpcError::new_err((code as i32, message))
}

/// An error and its causes, "a: b: c".
fn error_chain(e: &(dyn std::error::Error + 'static)) -> String {
    let mut words = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        words.push_str(": ");
        words.push_str(&c.to_string());
        cause = c.source();
    }
    words
}
