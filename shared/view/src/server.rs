//! The web server: one embedded page, its script, and the frames as Server-Sent Events.
//!
//! | route | what |
//! |---|---|
//! | `GET /` | the page (HTML and SVG, embedded; nothing is fetched from anywhere else) |
//! | `GET /app.js` | its script |
//! | `GET /info` | what the page is told about this server once |
//! | `GET /events` | SSE: a `snapshot` (a frame and the belief history), then a `frame` per display period; at most [`Limits::streams`] at once, past that 503 with `Retry-After` |
//! | `GET /api/frame` | the snapshot now, as JSON (for scripts) |
//! | `GET /api/stats` | what the server sent, skipped and refused |
//! | `POST /api/estop` | `{"arm": "wam", "action": "engage" \| "reset" \| "resume", "confirm": true, "token": "…"}`, only with `--allow-estop`; a reset or resume needs the operator's token |
//! | `POST /api/playback` | `{"play": 2.0}`, `{"pause": true}` or `{"seek": 12.5}`, only over a recording |
//!
//! Frames go through a `watch` channel: a page that is slow gets the newest frame when it is ready
//! and skips the ones in between (counted), so no page ever makes the bus or the model wait.
//!
//! **Who may ask.** Every route, the page and the event stream as much as the POSTs, answers only a
//! request whose `Host` is an IP address or `localhost`, with this server's port or none; anything
//! else gets 403 and says why. A site that re-points its own name at this address (DNS rebinding)
//! would otherwise read the cell through its visitor's browser: its requests carry its own name.
//! The POST routes also take only `application/json`, which a page of another origin cannot send
//! without a CORS preflight that this server never grants, and an `Origin`, if any, of that host.
//! Every response forbids framing (`frame-ancestors 'none'` in its CSP, `X-Frame-Options: DENY`
//! for older browsers), so no other page can dress the e-stop up as its own button, and sniffing
//! (`X-Content-Type-Options: nosniff`). `hrc view` serves an e-stop only on a loopback address.
//!
//! **What one client can hold.** [`serve`] drives each connection itself, because `axum::serve`
//! bounds neither how many there are nor how long a request head may take: at most
//! [`Limits::connections`] at once (the next waits in the kernel's backlog), a request head (the
//! first, and each on a kept-alive connection) within [`Limits::header_timeout`] or the connection
//! is closed, and each request answered within [`Limits::request_timeout`] (a body sent a byte at a
//! time) or 408.

use axum::Router;
use axum::extract::{Json, Request, State};
use axum::http::{HeaderMap, HeaderValue, StatusCode, Uri, header};
use axum::middleware::Next;
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use hrc_msgs::ArmId;
use hrc_msgs::msg::EStopAction;
use hyper_util::rt::{TokioIo, TokioTimer};
use hyper_util::service::TowerToHyperService;
use serde::{Deserialize, Serialize};
use std::convert::Infallible;
use std::net::{Ipv4Addr, Ipv6Addr};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;
use tokio::net::TcpListener;
use tokio::sync::{OwnedSemaphorePermit, Semaphore, mpsc, oneshot, watch};

const PAGE: &str = include_str!("page.html");
const SCRIPT: &str = include_str!("app.js");
/// A page's content security policy: its own script and styles, its own server, nothing else, and
/// no page (of any origin) may frame it.
pub const CSP: &str = "default-src 'none'; script-src 'self'; style-src 'self' 'unsafe-inline'; \
                       connect-src 'self'; img-src 'self' data:; frame-ancestors 'none'; \
                       base-uri 'none'; form-action 'none'";
/// How long a page refused for too many streams is asked to wait, s.
const RETRY_AFTER_S: u64 = 5;

/// What one client, careless or hostile, can hold of the view; every bound is per server.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// Connections at once. A page holds one for its event stream and a few, briefly, for the
    /// rest; past this the next connection waits in the kernel's backlog until one closes, so
    /// the server's memory and descriptors stay bounded whoever connects.
    pub connections: usize,
    /// Event streams at once (each costs a connection for as long as its page is open, and a
    /// frame's JSON per display period). Fewer than `connections`, so that pages past it can
    /// still be told, with a 503, to come back.
    pub streams: usize,
    /// How long a connection may take to send a request head: its first, or its next one when
    /// kept alive (so idle kept-alive connections are bounded too). A client that opens a
    /// connection and sends half a request line is closed after this.
    pub header_timeout: Duration,
    /// How long a request (its body included) may take to be answered; longer than the e-stop's
    /// own 10 s wait for the bus side. Event streams count only until their head is sent.
    pub request_timeout: Duration,
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            connections: 64,
            streams: 16,
            header_timeout: Duration::from_secs(10),
            request_timeout: Duration::from_secs(20),
        }
    }
}

/// One frame, as every page gets it.
#[derive(Clone, Debug, Default)]
pub struct FrameMsg {
    /// Counts frames, so a page's skips are known.
    pub seq: u64,
    /// A page whose snapshot is of an older epoch (before a seek) gets a new snapshot.
    pub epoch: u64,
    pub json: Arc<str>,
}

/// What the page is told about this server once.
#[derive(Clone, Debug, Serialize)]
pub struct PageInfo {
    pub cell: String,
    /// The bus endpoint or the recording's file.
    pub source: String,
    pub recording: bool,
    /// The e-stop button is shown.
    pub estop: bool,
    /// Frames a second.
    pub rate: f64,
    pub version: &'static str,
}

/// Where frames and snapshots come from: the live bus or a recording.
pub trait Source: Send + Sync + 'static {
    /// A snapshot, as JSON, and its epoch.
    fn snapshot(&self) -> (u64, String);
    /// Play, pause or seek a recording.
    fn control(&self, control: Control) -> Result<(), String>;
}

/// What a page asks of a recording.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Control {
    Play(f64),
    Pause(bool),
    Seek(f64),
}

/// An e-stop the page asked for, to be put on the bus; the answer says whether it went out.
#[derive(Debug)]
pub struct EStopRequest {
    pub arm: ArmId,
    pub action: EStopAction,
    pub reply: oneshot::Sender<Result<(), String>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct EStopBody {
    arm: ArmId,
    action: EStopAction,
    /// The page asked the person to confirm.
    confirm: bool,
    /// The operator's token: a reset and a resume need it; an engage never does.
    #[serde(default)]
    token: Option<String>,
}

/// What the server has sent.
#[derive(Debug, Default)]
pub struct Stats {
    pub pages: AtomicU64,
    pub frames_sent: AtomicU64,
    /// Frames a page did not take before a newer one came (it was slow, or its network was).
    pub frames_skipped: AtomicU64,
    pub snapshots_sent: AtomicU64,
    pub estops: AtomicU64,
    /// Requests refused for their `Host` (a name that is not an address, or another port).
    pub refused_host: AtomicU64,
    /// Event streams refused because [`Limits::streams`] were open.
    pub refused_streams: AtomicU64,
    /// Connections closed because their request head did not come in time.
    pub header_timeouts: AtomicU64,
    /// Requests not answered within [`Limits::request_timeout`].
    pub request_timeouts: AtomicU64,
}

#[derive(Serialize)]
struct StatsView {
    pages: u64,
    frames_sent: u64,
    frames_skipped: u64,
    snapshots_sent: u64,
    estops: u64,
    refused_host: u64,
    refused_streams: u64,
    header_timeouts: u64,
    request_timeouts: u64,
    /// Event streams open now.
    streams: usize,
    #[serde(skip_serializing_if = "Option::is_none")]
    foxglove: Option<serde_json::Value>,
}

/// The server's state.
pub struct Server {
    pub info: PageInfo,
    pub source: Arc<dyn Source>,
    pub frames: watch::Receiver<FrameMsg>,
    /// `None`: no e-stop from this page.
    pub estop: Option<mpsc::Sender<EStopRequest>>,
    /// The operator's token a reset or a resume from this page must carry (given at the view's
    /// start): any local process may reach the page, and the view's credentials are the operator's.
    pub operator_token: Option<String>,
    pub stats: Arc<Stats>,
    pub limits: Limits,
    /// More counts for `/api/stats`, under `foxglove` (the live Foxglove server's, when it runs).
    pub foxglove: Option<StatsHook>,
}

/// Counts of another server beside this one, read at each `/api/stats`.
pub type StatsHook = Arc<dyn Fn() -> serde_json::Value + Send + Sync>;

/// The server as its routes see it: what it was given, and the event streams' places.
struct App {
    server: Server,
    streams: Arc<Semaphore>,
}

impl std::ops::Deref for App {
    type Target = Server;
    fn deref(&self) -> &Server {
        &self.server
    }
}

type Shared = State<Arc<App>>;

/// Serve `server` on `listener` until the future is dropped (or the listener fails for good),
/// within [`Server::limits`].
pub async fn serve(listener: TcpListener, server: Server) -> std::io::Result<()> {
    let limits = server.limits;
    let port = listener.local_addr()?.port();
    let stats = server.stats.clone();
    serve_router(listener, router(server, port), limits, stats).await
}

/// Serve any `app` as [`serve`] serves the view: each connection driven here within `limits`
/// (another page of the lab's, such as the session console, gets the same bounds). Wrap `app` in
/// [`guarded`] first.
pub async fn serve_router(
    listener: TcpListener,
    app: Router,
    limits: Limits,
    stats: Arc<Stats>,
) -> std::io::Result<()> {
    let places = Arc::new(Semaphore::new(limits.connections.max(1)));
    let mut http = hyper::server::conn::http1::Builder::new();
    http.timer(TokioTimer::new())
        .header_read_timeout(limits.header_timeout);
    loop {
        // Taken before the accept: past the bound, connections wait in the backlog.
        let place = places
            .clone()
            .acquire_owned()
            .await
            .expect("the connections' semaphore is never closed");
        let stream = match listener.accept().await {
            Ok((stream, _)) => stream,
            Err(e) if gone_before_accepted(&e) => continue,
            // Out of descriptors or memory: the listener is fine, the process is full; wait
            // rather than spin.
            Err(_) => {
                tokio::time::sleep(Duration::from_secs(1)).await;
                continue;
            }
        };
        // Frames are small and should leave as they are made.
        let _ = stream.set_nodelay(true);
        let conn =
            http.serve_connection(TokioIo::new(stream), TowerToHyperService::new(app.clone()));
        let stats = stats.clone();
        tokio::spawn(connection(conn, place, stats));
    }
}

/// One connection to its end, its place then given back.
async fn connection<F>(conn: F, place: OwnedSemaphorePermit, stats: Arc<Stats>)
where
    F: std::future::Future<Output = Result<(), hyper::Error>>,
{
    if let Err(e) = conn.await
        && e.is_timeout()
    {
        stats.header_timeouts.fetch_add(1, Ordering::Relaxed);
    }
    drop(place);
}

/// An accept error of one connection (it went before it was taken), not of the listener.
fn gone_before_accepted(e: &std::io::Error) -> bool {
    use std::io::ErrorKind::{ConnectionAborted, ConnectionRefused, ConnectionReset};
    matches!(
        e.kind(),
        ConnectionAborted | ConnectionRefused | ConnectionReset
    )
}

/// Every route, over `server` listening on `port`, each behind [`guard`].
fn router(server: Server, port: u16) -> Router {
    let streams = Arc::new(Semaphore::new(server.limits.streams));
    let app = Arc::new(App { server, streams });
    let routes = Router::new()
        .route("/", get(page))
        .route("/app.js", get(script))
        .route("/info", get(info))
        .route("/events", get(events))
        .route("/api/frame", get(frame))
        .route("/api/stats", get(stats))
        .route("/api/estop", post(estop))
        .route("/api/playback", post(playback));
    let (limits, stats) = (app.limits, app.stats.clone());
    guarded(routes.with_state(app), port, limits, stats)
}

/// What [`guard`] checks against.
struct Guard {
    port: u16,
    limits: Limits,
    stats: Arc<Stats>,
}

/// `app` behind [`guard`]: only requests that name this server (on `port`) by address, each
/// answered within `limits.request_timeout`, none framed or sniffed.
pub fn guarded(app: Router, port: u16, limits: Limits, stats: Arc<Stats>) -> Router {
    let state = Arc::new(Guard {
        port,
        limits,
        stats,
    });
    app.layer(axum::middleware::from_fn_with_state(state, guard))
}

/// Before every route (and the 404 of none): the `Host` must name this server by address; the
/// answer must come within the bound; and whatever the answer, it may not be framed or sniffed.
async fn guard(State(app): State<Arc<Guard>>, request: Request, next: Next) -> Response {
    let mut response = match by_address(request.headers(), request.uri(), app.port) {
        Err(why) => {
            app.stats.refused_host.fetch_add(1, Ordering::Relaxed);
            refuse(StatusCode::FORBIDDEN, why)
        }
        Ok(()) => match tokio::time::timeout(app.limits.request_timeout, next.run(request)).await {
            Ok(response) => response,
            Err(_) => {
                app.stats.request_timeouts.fetch_add(1, Ordering::Relaxed);
                refuse(
                    StatusCode::REQUEST_TIMEOUT,
                    format!(
                        "not answered within {} s (a request and its body must come at once)",
                        app.limits.request_timeout.as_secs()
                    ),
                )
            }
        },
    };
    let headers = response.headers_mut();
    headers.insert(
        header::CONTENT_SECURITY_POLICY,
        HeaderValue::from_static(CSP),
    );
    headers.insert(header::X_FRAME_OPTIONS, HeaderValue::from_static("DENY"));
    headers.insert(
        header::X_CONTENT_TYPE_OPTIONS,
        HeaderValue::from_static("nosniff"),
    );
    response
}

/// A request must name this server by address, not by a name someone else may point here: its
/// `Host` (and its URI's authority, if absolute) an IP address or `localhost`, with `port` or none.
fn by_address(headers: &HeaderMap, uri: &Uri, port: u16) -> Result<(), String> {
    let Some(host) = headers.get(header::HOST) else {
        return Err("a request without a Host is refused: name this view by its address".into());
    };
    let host = host.to_str().unwrap_or("(not text)");
    let hint = || {
        format!(
            "open the view by its address and port (http://127.0.0.1:{port}/ or \
             http://localhost:{port}/), not {host:?}: a name that is not an address may be \
             someone else's (DNS rebinding)"
        )
    };
    if !names_this_server(host, port) {
        return Err(hint());
    }
    match uri.authority() {
        Some(a) if !names_this_server(a.as_str(), port) => Err(hint()),
        _ => Ok(()),
    }
}

/// `host[:port]` is an IP address or `localhost`, with `port` or none.
fn names_this_server(host: &str, port: u16) -> bool {
    let (name, given) = if let Some(rest) = host.strip_prefix('[') {
        // [v6] or [v6]:port
        let Some((v6, after)) = rest.split_once(']') else {
            return false;
        };
        if v6.parse::<Ipv6Addr>().is_err() {
            return false;
        }
        match after {
            "" => return true,
            _ => match after.strip_prefix(':') {
                Some(p) => (None, Some(p)),
                None => return false,
            },
        }
    } else {
        match host.split_once(':') {
            Some((name, p)) => (Some(name), Some(p)),
            None => (Some(host), None),
        }
    };
    let name_ok =
        name.is_none_or(|n| n.eq_ignore_ascii_case("localhost") || n.parse::<Ipv4Addr>().is_ok());
    let port_ok = given.is_none_or(|p| p.parse::<u16>() == Ok(port));
    name_ok && port_ok
}

async fn page() -> Response {
    (
        [
            (header::CONTENT_TYPE, "text/html; charset=utf-8"),
            (header::CACHE_CONTROL, "no-store"),
        ],
        PAGE,
    )
        .into_response()
}

async fn script() -> Response {
    (
        [
            (header::CONTENT_TYPE, "text/javascript; charset=utf-8"),
            (header::CACHE_CONTROL, "no-store"),
        ],
        SCRIPT,
    )
        .into_response()
}

async fn info(State(s): Shared) -> Json<PageInfo> {
    Json(s.info.clone())
}

fn json(body: String) -> Response {
    ([(header::CONTENT_TYPE, "application/json")], body).into_response()
}

async fn frame(State(s): Shared) -> Response {
    json(s.source.snapshot().1)
}

async fn stats(State(s): Shared) -> Json<StatsView> {
    let get = |a: &AtomicU64| a.load(Ordering::Relaxed);
    Json(StatsView {
        pages: get(&s.stats.pages),
        frames_sent: get(&s.stats.frames_sent),
        frames_skipped: get(&s.stats.frames_skipped),
        snapshots_sent: get(&s.stats.snapshots_sent),
        estops: get(&s.stats.estops),
        refused_host: get(&s.stats.refused_host),
        refused_streams: get(&s.stats.refused_streams),
        header_timeouts: get(&s.stats.header_timeouts),
        request_timeouts: get(&s.stats.request_timeouts),
        streams: s.limits.streams - s.streams.available_permits(),
        foxglove: s.foxglove.as_ref().map(|f| f()),
    })
}

/// One page's stream: a snapshot, then the newest frame each time there is one; or 503 when
/// [`Limits::streams`] pages are watching already.
async fn events(State(s): Shared) -> Response {
    let Ok(place) = s.streams.clone().try_acquire_owned() else {
        s.stats.refused_streams.fetch_add(1, Ordering::Relaxed);
        return (
            StatusCode::SERVICE_UNAVAILABLE,
            [(header::RETRY_AFTER, RETRY_AFTER_S.to_string())],
            format!(
                "{} pages are watching this view already, the most it serves at once; \
                 try again in {RETRY_AFTER_S} s",
                s.limits.streams
            ),
        )
            .into_response();
    };
    s.stats.pages.fetch_add(1, Ordering::Relaxed);
    let mut rx = s.frames.clone();
    let last_seq = rx.borrow_and_update().seq;
    // The place goes with the stream's state, so it is given back when the page goes.
    let state = (s, rx, None::<u64>, last_seq, place);
    let stream =
        futures_util::stream::unfold(state, |(s, mut rx, epoch, last_seq, place)| async move {
            let Some(epoch) = epoch else {
                let (epoch, snapshot) = s.source.snapshot();
                s.stats.snapshots_sent.fetch_add(1, Ordering::Relaxed);
                let event = Event::default().event("snapshot").data(snapshot);
                return Some((
                    Ok::<_, Infallible>(event),
                    (s, rx, Some(epoch), last_seq, place),
                ));
            };
            // The sender gone: the server is stopping.
            rx.changed().await.ok()?;
            let msg = rx.borrow_and_update().clone();
            if msg.epoch != epoch {
                let (epoch, snapshot) = s.source.snapshot();
                s.stats.snapshots_sent.fetch_add(1, Ordering::Relaxed);
                let event = Event::default().event("snapshot").data(snapshot);
                return Some((Ok(event), (s, rx, Some(epoch), msg.seq, place)));
            }
            let skipped = msg.seq.saturating_sub(last_seq).saturating_sub(1);
            s.stats.frames_skipped.fetch_add(skipped, Ordering::Relaxed);
            s.stats.frames_sent.fetch_add(1, Ordering::Relaxed);
            let event = Event::default().event("frame").data(&*msg.json);
            Some((Ok(event), (s, rx, Some(epoch), msg.seq, place)))
        });
    Sse::new(stream)
        .keep_alive(KeepAlive::new().interval(Duration::from_secs(5)))
        .into_response()
}

pub fn refuse(status: StatusCode, why: impl Into<String>) -> Response {
    (status, why.into()).into_response()
}

/// A request that changes something must come from a page of this server if it says where it
/// comes from (its `Host` was checked already, by [`guard`]).
pub fn same_origin(headers: &HeaderMap) -> Result<(), Response> {
    let text = |name| headers.get(name).and_then(|v| v.to_str().ok());
    let host = text(header::HOST).unwrap_or_default();
    match text(header::ORIGIN) {
        Some(origin) if origin.split_once("://").map(|(_, h)| h) != Some(host) => Err(refuse(
            StatusCode::FORBIDDEN,
            format!("a request from {origin} for this view ({host}) is refused"),
        )),
        _ => Ok(()),
    }
}

async fn estop(State(s): Shared, headers: HeaderMap, body: Option<Json<EStopBody>>) -> Response {
    if let Err(refused) = same_origin(&headers) {
        return refused;
    }
    let Some(tx) = &s.estop else {
        return refuse(
            StatusCode::FORBIDDEN,
            "this view has no e-stop: start it with operator credentials and --allow-estop",
        );
    };
    let Some(Json(body)) = body else {
        return refuse(
            StatusCode::BAD_REQUEST,
            "expected application/json: {\"arm\": ..., \"action\": \"engage\" | \"reset\" | \"resume\", \"confirm\": true}",
        );
    };
    if !body.confirm {
        return refuse(StatusCode::BAD_REQUEST, "not confirmed");
    }
    if body.action != EStopAction::Engage
        && !token_matches(s.operator_token.as_deref(), body.token.as_deref())
    {
        return refuse(
            StatusCode::FORBIDDEN,
            "a reset, a resume or a clear needs the operator's token (given at the view's start)",
        );
    }
    let (reply, answer) = oneshot::channel();
    let request = EStopRequest {
        arm: body.arm,
        action: body.action,
        reply,
    };
    if tx.send(request).await.is_err() {
        return refuse(StatusCode::SERVICE_UNAVAILABLE, "the bus side has stopped");
    }
    // The bus side answers within its own bound (the arm's confirmation); this one only guards
    // against a bus side that is stuck.
    let Ok(answer) = tokio::time::timeout(Duration::from_secs(10), answer).await else {
        return refuse(StatusCode::GATEWAY_TIMEOUT, "no answer from the bus side");
    };
    match answer {
        Ok(Ok(())) => {
            s.stats.estops.fetch_add(1, Ordering::Relaxed);
            refuse(StatusCode::OK, "sent")
        }
        Ok(Err(e)) => refuse(StatusCode::BAD_GATEWAY, e),
        Err(_) => refuse(StatusCode::SERVICE_UNAVAILABLE, "the bus side has stopped"),
    }
}

/// Whether `given` is the operator's token, compared in time that does not depend on where they
/// differ. No token set: nothing but an engage is taken.
fn token_matches(token: Option<&str>, given: Option<&str>) -> bool {
    let (Some(token), Some(given)) = (token, given) else {
        return false;
    };
    let (a, b) = (token.as_bytes(), given.as_bytes());
    a.len() == b.len() && a.iter().zip(b).fold(0u8, |d, (x, y)| d | (x ^ y)) == 0
}

async fn playback(State(s): Shared, headers: HeaderMap, body: Option<Json<Control>>) -> Response {
    if let Err(refused) = same_origin(&headers) {
        return refused;
    }
    if !s.info.recording {
        return refuse(
            StatusCode::CONFLICT,
            "a live view cannot be played or seeked",
        );
    }
    let Some(Json(control)) = body else {
        return refuse(
            StatusCode::BAD_REQUEST,
            "expected application/json: {\"play\": SPEED}, {\"pause\": true} or {\"seek\": SECONDS}",
        );
    };
    match s.source.control(control) {
        Ok(()) => refuse(StatusCode::OK, "ok"),
        Err(e) => refuse(StatusCode::BAD_REQUEST, e),
    }
}
