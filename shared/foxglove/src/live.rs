//! Live in Foxglove: the Foxglove SDK's WebSocket server, on a loopback port of its own, behind a
//! gate on the address the lab connects to.
//!
//! The SDK serves the protocol (its subprotocol `foxglove.sdk.v1`: serverInfo, advertise,
//! subscribe, binary message data), keeps a queue per client (a client that falls behind loses its
//! own oldest messages, nobody else's) and is read-only as we start it: no client publishing, no
//! services, no parameters. What it does not do, the gate does:
//! - **an older client is taken too.** Lichtblick and Foxglove Studio before the SDK offer only
//!   `foxglove.websocket.v1`, the same messages under their first name; the gate offers the SDK
//!   `foxglove.sdk.v1` for them and answers with the name they asked for.
//! - **a client that sends garbage is dropped, and counted:** anything but a masked WebSocket frame
//!   of at most [`MAX_CLIENT_FRAME`] bytes that is a text frame holding a JSON object with an `op`,
//!   or a ping, pong or close. A binary frame is garbage too: clients may only subscribe.
//! - **a client that stops reading is dropped, and counted,** once a write to it has waited
//!   [`SLOW_WITHIN`]; until then the SDK's queue for it takes the backlog, so it slows nobody.
//! - at most [`MAX_CLIENTS`] at once, each handshake (both ways) within [`HANDSHAKE_WITHIN`].

use crate::scene::Scene;
use foxglove::{
    Context, PartialMetadata, RawChannel, Schema, WebSocketServer, WebSocketServerHandle,
};
use hrc_record::Derived;
use hrc_view::model::Frame;
use serde::Serialize;
use std::collections::HashMap;
use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;
use thiserror::Error;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpListener, TcpStream};

/// Clients at once; one more is refused.
pub const MAX_CLIENTS: u64 = 16;
/// A client's frames are subscriptions: anything larger is garbage.
pub const MAX_CLIENT_FRAME: u64 = 64 * 1024;
/// A write to a client that waits this long drops it.
pub const SLOW_WITHIN: Duration = Duration::from_secs(2);
/// The HTTP upgrade, both ways, within this.
pub const HANDSHAKE_WITHIN: Duration = Duration::from_secs(5);
/// Bytes on their way to one client that the kernel holds (Linux doubles the figure for its own
/// bookkeeping: about 512 KiB).
pub const SEND_BUFFER: u32 = 256 * 1024;
/// The same, from the SDK to the gate.
const SDK_RECV_BUFFER: u32 = 64 * 1024;
/// The most an HTTP head may be.
const MAX_HEAD: usize = 16 * 1024;
/// Messages the SDK queues per client before it drops that client's oldest.
const BACKLOG: usize = 1024;

const SDK_V1: &str = "foxglove.sdk.v1";
const WS_V1: &str = "foxglove.websocket.v1";

#[derive(Debug, Error)]
pub enum LiveError {
    #[error("cannot listen for Foxglove on {addr}")]
    Listen {
        addr: String,
        #[source]
        source: std::io::Error,
    },
    #[error("the Foxglove SDK's server did not start")]
    Sdk(#[source] foxglove::FoxgloveError),
}

/// What the gate and the publisher counted; all since the start.
#[derive(Debug, Default)]
pub struct Counters {
    pub connected: AtomicU64,
    pub accepted: AtomicU64,
    /// Refused: too many clients, a handshake that was not a Foxglove WebSocket's, or too slow.
    pub refused: AtomicU64,
    pub dropped_garbage: AtomicU64,
    pub dropped_slow: AtomicU64,
    pub bytes_out: AtomicU64,
    /// Messages given to the SDK (it sends each to the clients subscribed to its channel).
    pub messages: AtomicU64,
}

/// [`Counters`], read.
#[derive(Clone, Debug, Default, Serialize, PartialEq, Eq)]
pub struct LiveStats {
    pub connected: u64,
    pub accepted: u64,
    pub refused: u64,
    pub dropped_garbage: u64,
    pub dropped_slow: u64,
    pub bytes_out: u64,
    pub messages: u64,
}

impl Counters {
    pub fn read(&self) -> LiveStats {
        let r = |a: &AtomicU64| a.load(Ordering::Relaxed);
        LiveStats {
            connected: r(&self.connected),
            accepted: r(&self.accepted),
            refused: r(&self.refused),
            dropped_garbage: r(&self.dropped_garbage),
            dropped_slow: r(&self.dropped_slow),
            bytes_out: r(&self.bytes_out),
            messages: r(&self.messages),
        }
    }
}

/// The live server: draw frames into it, clients get them.
pub struct Live {
    // Channels and the server hold the context weakly: it lives as long as this.
    ctx: Arc<Context>,
    server: Option<WebSocketServerHandle>,
    channels: HashMap<String, Arc<RawChannel>>,
    scene: Scene,
    counters: Arc<Counters>,
    addr: SocketAddr,
    gate: tokio::task::JoinHandle<()>,
    out: Vec<Derived>,
}

impl Live {
    /// Listen on `listen` (port 0: any free port, see [`Live::addr`]) on the running tokio runtime.
    pub async fn start(listen: &str) -> Result<Self, LiveError> {
        let err = |source| LiveError::Listen {
            addr: listen.into(),
            source,
        };
        let listener = gate_listener(listen).await.map_err(err)?;
        let addr = listener.local_addr().map_err(err)?;
        let ctx = Context::new();
        let server = WebSocketServer::new()
            .name(concat!("hrc ", env!("CARGO_PKG_VERSION")))
            .context(&ctx)
            .bind("127.0.0.1", 0)
            .message_backlog_size(BACKLOG)
            .start()
            .await
            .map_err(LiveError::Sdk)?;
        let upstream = SocketAddr::from(([127, 0, 0, 1], server.port()));
        let counters = Arc::new(Counters::default());
        let gate = tokio::spawn(accept(listener, upstream, counters.clone()));
        Ok(Self {
            ctx,
            server: Some(server),
            channels: HashMap::new(),
            scene: Scene::new(),
            counters,
            addr,
            gate,
            out: Vec::new(),
        })
    }

    /// Where Foxglove connects: `ws://<addr>`.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    pub fn counters(&self) -> Arc<Counters> {
        self.counters.clone()
    }

    /// Whether any client is connected: with none, nothing need be drawn.
    pub fn watched(&self) -> bool {
        self.counters.connected.load(Ordering::Relaxed) > 0
    }

    /// `frame`, drawn at `log_time` (ns since the UNIX epoch), to every subscribed client.
    pub fn draw(&mut self, frame: &Frame, log_time: u64) {
        let mut out = std::mem::take(&mut self.out);
        self.scene.draw(frame, log_time, &mut out);
        for d in out.drain(..) {
            self.publish(&d);
        }
        self.out = out;
    }

    fn publish(&mut self, d: &Derived) {
        if !self.channels.contains_key(&d.topic) {
            let s = &d.schema;
            let built = self
                .ctx
                .channel_builder(d.topic.as_str())
                .message_encoding(s.message_encoding.as_str())
                .schema(Schema::new(
                    s.name.as_str(),
                    s.encoding.as_str(),
                    s.data.clone(),
                ))
                .build_raw();
            match built {
                Ok(ch) => {
                    self.channels.insert(d.topic.clone(), ch);
                }
                Err(e) => {
                    tracing::warn!(topic = %d.topic, "no Foxglove channel: {e}");
                    return;
                }
            }
        }
        if let Some(ch) = self.channels.get(&d.topic) {
            ch.log_with_meta(&d.data, PartialMetadata::with_log_time(d.log_time));
            self.counters.messages.fetch_add(1, Ordering::Relaxed);
        }
    }
}

impl Drop for Live {
    /// Serving ends with the value: the gate stops, and the SDK's server is told to.
    fn drop(&mut self) {
        self.gate.abort();
        if let Some(server) = self.server.take() {
            drop(server.stop());
        }
    }
}

/// The gate's listener. Its clients' sockets inherit a fixed send buffer of [`SEND_BUFFER`]
/// (Linux would otherwise grow it to megabytes), so a client that stops reading shows within
/// seconds.
async fn gate_listener(listen: &str) -> std::io::Result<TcpListener> {
    let addr = tokio::net::lookup_host(listen)
        .await?
        .next()
        .ok_or_else(|| std::io::Error::other("the name has no address"))?;
    let socket = if addr.is_ipv4() {
        tokio::net::TcpSocket::new_v4()?
    } else {
        tokio::net::TcpSocket::new_v6()?
    };
    socket.set_reuseaddr(true)?;
    socket.set_send_buffer_size(SEND_BUFFER)?;
    socket.bind(addr)?;
    socket.listen(64)
}

async fn accept(listener: TcpListener, upstream: SocketAddr, counters: Arc<Counters>) {
    loop {
        let (client, peer) = match listener.accept().await {
            Ok(c) => c,
            Err(e) => {
                // Out of file descriptors, say: wait, rather than spin.
                tracing::warn!("Foxglove gate: cannot accept: {e}");
                tokio::time::sleep(Duration::from_millis(100)).await;
                continue;
            }
        };
        if counters.connected.load(Ordering::Relaxed) >= MAX_CLIENTS {
            counters.refused.fetch_add(1, Ordering::Relaxed);
            tracing::warn!(%peer, "Foxglove gate: {MAX_CLIENTS} clients already; refused");
            continue;
        }
        counters.connected.fetch_add(1, Ordering::Relaxed);
        let counters = counters.clone();
        tokio::spawn(async move {
            let ended = serve(client, upstream, &counters).await;
            counters.connected.fetch_sub(1, Ordering::Relaxed);
            match ended {
                Ok(()) => tracing::debug!(%peer, "Foxglove client left"),
                Err(why) => {
                    let counter = match why {
                        Ended::Refused(_) => &counters.refused,
                        Ended::Garbage(_) => &counters.dropped_garbage,
                        Ended::Slow => &counters.dropped_slow,
                    };
                    counter.fetch_add(1, Ordering::Relaxed);
                    tracing::warn!(%peer, "Foxglove client dropped: {why}");
                }
            }
        });
    }
}

/// Why the gate ended a connection.
#[derive(Debug, Error, PartialEq)]
pub enum Ended {
    #[error("handshake refused: {0}")]
    Refused(String),
    #[error("sent garbage: {0}")]
    Garbage(String),
    #[error("stopped reading for {} s", SLOW_WITHIN.as_secs())]
    Slow,
}

async fn serve(
    mut client: TcpStream,
    upstream: SocketAddr,
    counters: &Counters,
) -> Result<(), Ended> {
    let handshake = async {
        let refused = |e: std::io::Error| Ended::Refused(e.to_string());
        let (head, early) = read_head(&mut client).await?;
        let (head, alias) = offer(&head).map_err(Ended::Refused)?;
        let mut server = sdk_socket(upstream).await.map_err(refused)?;
        server.write_all(&head).await.map_err(refused)?;
        let (answer, rest) = read_head(&mut server).await?;
        let upgraded = answer.starts_with(b"HTTP/1.1 101");
        let answer = if alias {
            answer_as(&answer, WS_V1)
        } else {
            answer
        };
        client.write_all(&answer).await.map_err(refused)?;
        client.write_all(&rest).await.map_err(refused)?;
        if !upgraded {
            return Err(Ended::Refused("not a Foxglove WebSocket client".into()));
        }
        Ok((server, early))
    };
    let (server, early) = tokio::time::timeout(HANDSHAKE_WITHIN, handshake)
        .await
        .map_err(|_| Ended::Refused("no handshake in time".into()))??;
    counters.accepted.fetch_add(1, Ordering::Relaxed);
    let (client_rx, client_tx) = client.into_split();
    let (server_rx, server_tx) = server.into_split();
    tokio::select! {
        r = upstream_pump(client_rx, server_tx, early) => r,
        r = downstream_pump(server_rx, client_tx, counters) => r,
    }
}

/// The gate's connection to the SDK's server. A small receive buffer: what a slow client has not
/// taken waits in the SDK's queue for it (which drops that client's oldest), not in megabytes of
/// loopback buffers, where it would only grow late.
async fn sdk_socket(upstream: SocketAddr) -> std::io::Result<TcpStream> {
    let socket = tokio::net::TcpSocket::new_v4()?;
    socket.set_recv_buffer_size(SDK_RECV_BUFFER)?;
    let stream = socket.connect(upstream).await?;
    stream.set_nodelay(true)?;
    Ok(stream)
}

/// An HTTP head (through the blank line), and any bytes read past it.
async fn read_head(s: &mut TcpStream) -> Result<(Vec<u8>, Vec<u8>), Ended> {
    let mut buf = Vec::with_capacity(1024);
    let mut chunk = [0u8; 1024];
    loop {
        if let Some(end) = find(&buf, b"\r\n\r\n") {
            let rest = buf.split_off(end + 4);
            return Ok((buf, rest));
        }
        if buf.len() > MAX_HEAD {
            return Err(Ended::Refused(format!(
                "an HTTP head over {MAX_HEAD} bytes"
            )));
        }
        let n = s
            .read(&mut chunk)
            .await
            .map_err(|e| Ended::Refused(e.to_string()))?;
        if n == 0 {
            return Err(Ended::Refused("closed during the handshake".into()));
        }
        buf.extend_from_slice(&chunk[..n]);
    }
}

fn find(hay: &[u8], needle: &[u8]) -> Option<usize> {
    hay.windows(needle.len()).position(|w| w == needle)
}

/// Whether `line` is the header `name` (any case).
fn is_header(line: &str, name: &str) -> bool {
    line.split_once(':')
        .is_some_and(|(n, _)| n.trim().eq_ignore_ascii_case(name))
}

/// The request as the SDK takes it: a client that offers only `foxglove.websocket.v1` (on one line
/// or several) is offered as `foxglove.sdk.v1` (and `true`: answer it under its own name).
/// Extensions are not offered: the gate reads every client frame, and takes none compressed.
pub fn offer(head: &[u8]) -> Result<(Vec<u8>, bool), String> {
    let text =
        std::str::from_utf8(head).map_err(|_| "an HTTP head that is not UTF-8".to_owned())?;
    let offered: Vec<&str> = text
        .split("\r\n")
        .filter(|l| is_header(l, "sec-websocket-protocol"))
        .filter_map(|l| l.split_once(':'))
        .flat_map(|(_, v)| v.split(',').map(str::trim))
        .collect();
    let alias = !offered.iter().any(|p| p.starts_with(SDK_V1)) && offered.contains(&WS_V1);
    let mut out = String::with_capacity(text.len());
    let mut said = false;
    for line in text.split_inclusive("\r\n") {
        if is_header(line, "sec-websocket-extensions") {
            continue;
        }
        if alias && is_header(line, "sec-websocket-protocol") {
            if !said {
                out.push_str(&format!("Sec-WebSocket-Protocol: {SDK_V1}\r\n"));
                said = true;
            }
            continue;
        }
        out.push_str(line);
    }
    Ok((out.into_bytes(), alias))
}

/// The SDK's answer with the subprotocol named `name`.
fn answer_as(head: &[u8], name: &str) -> Vec<u8> {
    let text = String::from_utf8_lossy(head);
    let mut out = String::with_capacity(text.len());
    for line in text.split_inclusive("\r\n") {
        if is_header(line, "sec-websocket-protocol") {
            out.push_str(&format!("Sec-WebSocket-Protocol: {name}\r\n"));
        } else {
            out.push_str(line);
        }
    }
    out.into_bytes()
}

/// One whole frame at the start of `buf`: how long it is, or `None` for more bytes.
pub fn client_frame(buf: &[u8]) -> Result<Option<usize>, String> {
    if buf.len() < 2 {
        return Ok(None);
    }
    let (b0, b1) = (buf[0], buf[1]);
    let (fin, rsv, opcode) = (b0 & 0x80 != 0, b0 & 0x70, b0 & 0x0f);
    if rsv != 0 {
        return Err("reserved bits set (no extension was agreed)".into());
    }
    if b1 & 0x80 == 0 {
        return Err("an unmasked frame from a client".into());
    }
    let (len, at) = match b1 & 0x7f {
        126 if buf.len() >= 4 => (u64::from(u16::from_be_bytes([buf[2], buf[3]])), 4),
        127 if buf.len() >= 10 => (
            u64::from_be_bytes(buf[2..10].try_into().expect("8 bytes")),
            10,
        ),
        126 | 127 => return Ok(None),
        n => (u64::from(n), 2),
    };
    if len > MAX_CLIENT_FRAME {
        return Err(format!("a {len}-byte frame (subscriptions are small)"));
    }
    let total = at + 4 + len as usize;
    if buf.len() < total {
        return Ok(None);
    }
    let mask = [buf[at], buf[at + 1], buf[at + 2], buf[at + 3]];
    let payload: Vec<u8> = buf[at + 4..total]
        .iter()
        .enumerate()
        .map(|(i, b)| b ^ mask[i % 4])
        .collect();
    if opcode >= 0x8 && (len > 125 || !fin) {
        return Err("a control frame over 125 bytes, or fragmented".into());
    }
    match (opcode, fin) {
        (0x1, true) => {
            let v: serde_json::Value = serde_json::from_slice(&payload)
                .map_err(|e| format!("a text frame that is not JSON: {e}"))?;
            if !v.get("op").is_some_and(serde_json::Value::is_string) {
                return Err("a JSON message with no op".into());
            }
        }
        (0x8..=0xA, true) => {}
        (0x2, _) => return Err("a binary frame (this server takes no client data)".into()),
        (0x0 | 0x1, false) | (0x0, true) => return Err("a fragmented message".into()),
        (op, _) => return Err(format!("opcode {op:#x}")),
    }
    Ok(Some(total))
}

/// The client's frames to the SDK, each checked whole before it goes on.
async fn upstream_pump(
    mut rx: tokio::net::tcp::OwnedReadHalf,
    mut tx: tokio::net::tcp::OwnedWriteHalf,
    early: Vec<u8>,
) -> Result<(), Ended> {
    let mut buf = early;
    let mut chunk = [0u8; 4096];
    loop {
        while let Some(n) = client_frame(&buf).map_err(Ended::Garbage)? {
            if tx.write_all(&buf[..n]).await.is_err() {
                return Ok(());
            }
            buf.drain(..n);
        }
        match rx.read(&mut chunk).await {
            Ok(0) | Err(_) => return Ok(()),
            Ok(n) => buf.extend_from_slice(&chunk[..n]),
        }
    }
}

/// The SDK's frames to the client; a write that waits [`SLOW_WITHIN`] ends it.
async fn downstream_pump(
    mut rx: tokio::net::tcp::OwnedReadHalf,
    mut tx: tokio::net::tcp::OwnedWriteHalf,
    counters: &Counters,
) -> Result<(), Ended> {
    let mut chunk = vec![0u8; 64 * 1024];
    loop {
        let n = match rx.read(&mut chunk).await {
            Ok(0) | Err(_) => return Ok(()),
            Ok(n) => n,
        };
        match tokio::time::timeout(SLOW_WITHIN, tx.write_all(&chunk[..n])).await {
            Err(_) => return Err(Ended::Slow),
            Ok(Err(_)) => return Ok(()),
            Ok(Ok(())) => {
                counters.bytes_out.fetch_add(n as u64, Ordering::Relaxed);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn masked(opcode: u8, payload: &[u8]) -> Vec<u8> {
        let mask = [1u8, 2, 3, 4];
        let mut f = vec![0x80 | opcode];
        if payload.len() < 126 {
            f.push(0x80 | payload.len() as u8);
        } else {
            f.push(0x80 | 126);
            f.extend_from_slice(&(payload.len() as u16).to_be_bytes());
        }
        f.extend_from_slice(&mask);
        f.extend(payload.iter().enumerate().map(|(i, b)| b ^ mask[i % 4]));
        f
    }

    #[test]
    fn a_subscription_passes_and_garbage_does_not() {
        let sub = masked(0x1, br#"{"op":"subscribe","subscriptions":[]}"#);
        assert_eq!(client_frame(&sub), Ok(Some(sub.len())));
        assert_eq!(client_frame(&sub[..sub.len() - 1]), Ok(None));
        assert_eq!(client_frame(&masked(0x9, b"")), Ok(Some(6)));
        for bad in [
            masked(0x1, b"not json"),
            masked(0x1, br#"{"subscriptions":[]}"#),
            masked(0x2, b"\x01\x00\x00\x00\x00"),
            masked(0x3, b""),
            // Unmasked.
            vec![0x81, 0x02, b'{', b'}'],
        ] {
            assert!(client_frame(&bad).is_err(), "{bad:?}");
        }
        let big = vec![0x81, 0x80 | 127, 0, 0, 0, 0, 0, 1, 0, 1];
        assert!(client_frame(&big).unwrap_err().contains("65537"));
        let at_limit = vec![0x81, 0x80 | 127, 0, 0, 0, 0, 0, 1, 0, 0];
        assert_eq!(
            client_frame(&at_limit),
            Ok(None),
            "64 KiB is allowed: more to come"
        );
        // A control frame holds at most 125 bytes.
        assert!(client_frame(&masked(0x9, &[0; 126])).is_err());
    }

    #[test]
    fn an_older_client_is_offered_to_the_sdk_and_answered_under_its_own_name() {
        let head =
            b"GET / HTTP/1.1\r\nHost: x\r\nsec-websocket-protocol: foxglove.websocket.v1\r\n\r\n";
        let (out, alias) = offer(head).unwrap();
        assert!(alias);
        let out = String::from_utf8(out).unwrap();
        assert!(
            out.contains("Sec-WebSocket-Protocol: foxglove.sdk.v1\r\n"),
            "{out}"
        );
        assert!(out.ends_with("\r\n\r\n"));
        let both = b"GET / HTTP/1.1\r\nSec-WebSocket-Protocol: foxglove.sdk.v1, foxglove.websocket.v1\r\n\r\n";
        assert_eq!(offer(both).unwrap(), (both.to_vec(), false));
        // Offered over two lines, with an extension: one protocol line, and no extension.
        let split = b"GET / HTTP/1.1\r\nSec-WebSocket-Protocol: x\r\nSec-WebSocket-Extensions: permessage-deflate\r\nSec-WebSocket-Protocol: foxglove.websocket.v1\r\n\r\n";
        let (out, alias) = offer(split).unwrap();
        assert!(alias);
        assert_eq!(
            String::from_utf8(out).unwrap(),
            "GET / HTTP/1.1\r\nSec-WebSocket-Protocol: foxglove.sdk.v1\r\n\r\n"
        );
        let answer =
            b"HTTP/1.1 101 Switching Protocols\r\nsec-websocket-protocol: foxglove.sdk.v1\r\n\r\n";
        let a = String::from_utf8(answer_as(answer, WS_V1)).unwrap();
        assert!(
            a.contains("Sec-WebSocket-Protocol: foxglove.websocket.v1\r\n"),
            "{a}"
        );
    }
}
