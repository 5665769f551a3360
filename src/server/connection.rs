//! Which client connection a request came on, and when that connection closed.
//!
//! Every accepted TCP stream is wrapped in a [`TrackedStream`] that carries a [`Connection`];
//! the requests on it see that connection ([`of`]), and dropping the stream (the client went
//! away, or the transport closed it) records when. A session remembers the connection it was
//! last used on, and the reaper frees a session whose connection closed longer than the orphan
//! grace ago (`serve --orphan-grace-s`) and that no request has used since — a script that
//! exits without closing its sessions gives their slots back in seconds, not after the idle
//! timeout. A client that reconnects within the grace and uses its session keeps it.

use std::pin::Pin;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::task::{Context, Poll};
use std::time::Instant;

use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::net::TcpStream;
use tokio_stream::{Stream, StreamExt};
use tonic::transport::server::Connected;

/// One client connection.
#[derive(Debug)]
pub struct Connection {
    /// A number unique in this server's run, for logs.
    pub id: u64,
    closed: Mutex<Option<Instant>>,
}

impl Connection {
    /// When the connection closed (None while it is open).
    pub fn closed_at(&self) -> Option<Instant> {
        *self.closed.lock().unwrap_or_else(|e| e.into_inner())
    }
}

/// What a request's extensions hold of its connection.
#[derive(Clone, Debug)]
pub struct ConnectionInfo(pub Arc<Connection>);

/// An accepted TCP stream that records its connection's end when dropped.
pub struct TrackedStream {
    inner: TcpStream,
    connection: Arc<Connection>,
}

static NEXT_ID: AtomicU64 = AtomicU64::new(1);

impl TrackedStream {
    fn new(inner: TcpStream) -> TrackedStream {
        let id = NEXT_ID.fetch_add(1, Ordering::Relaxed);
        TrackedStream { inner, connection: Arc::new(Connection { id, closed: Mutex::new(None) }) }
    }
}

impl Drop for TrackedStream {
    fn drop(&mut self) {
        *self.connection.closed.lock().unwrap_or_else(|e| e.into_inner()) = Some(Instant::now());
    }
}

impl Connected for TrackedStream {
    type ConnectInfo = ConnectionInfo;

    fn connect_info(&self) -> ConnectionInfo {
        ConnectionInfo(Arc::clone(&self.connection))
    }
}

impl AsyncRead for TrackedStream {
    fn poll_read(mut self: Pin<&mut Self>, cx: &mut Context<'_>, buf: &mut ReadBuf<'_>) -> Poll<std::io::Result<()>> {
        Pin::new(&mut self.inner).poll_read(cx, buf)
    }
}

impl AsyncWrite for TrackedStream {
    fn poll_write(mut self: Pin<&mut Self>, cx: &mut Context<'_>, buf: &[u8]) -> Poll<std::io::Result<usize>> {
        Pin::new(&mut self.inner).poll_write(cx, buf)
    }

    fn poll_flush(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<std::io::Result<()>> {
        Pin::new(&mut self.inner).poll_flush(cx)
    }

    fn poll_shutdown(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<std::io::Result<()>> {
        Pin::new(&mut self.inner).poll_shutdown(cx)
    }

    fn poll_write_vectored(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        bufs: &[std::io::IoSlice<'_>],
    ) -> Poll<std::io::Result<usize>> {
        Pin::new(&mut self.inner).poll_write_vectored(cx, bufs)
    }

    fn is_write_vectored(&self) -> bool {
        self.inner.is_write_vectored()
    }
}

/// The accepted streams of `incoming`, each tracked.
pub fn tracked(
    incoming: impl Stream<Item = std::io::Result<TcpStream>>,
) -> impl Stream<Item = std::io::Result<TrackedStream>> {
    incoming.map(|r| r.map(TrackedStream::new))
}

/// The connection `request` came on (None for a request made in this process).
pub fn of<T>(request: &tonic::Request<T>) -> Option<Arc<Connection>> {
    let ext = request.extensions();
    ext.get::<ConnectionInfo>()
        .or_else(|| ext.get::<tonic::transport::server::TlsConnectInfo<ConnectionInfo>>().map(|t| t.get_ref()))
        .map(|c| Arc::clone(&c.0))
}
