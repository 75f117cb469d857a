//! The web server: one embedded page, its script, and the frames as Server-Sent Events.
//!
//! | route | what |
//! |---|---|
//! | `GET /` | the page (HTML and SVG, embedded; nothing is fetched from anywhere else) |
//! | `GET /app.js` | its script |
//! | `GET /events` | SSE: a `snapshot` (a frame and the belief history), then a `frame` per display period |
//! | `GET /api/frame` | the snapshot now, as JSON (for scripts) |
//! | `GET /api/stats` | what the server sent and skipped |
//! | `POST /api/estop` | `{"arm": "wam", "action": "engage" \| "reset", "confirm": true}`, only with `--allow-estop` |
//! | `POST /api/playback` | `{"play": 2.0}`, `{"pause": true}` or `{"seek": 12.5}`, only over a recording |
//!
//! Frames go through a `watch` channel: a page that is slow gets the newest frame when it is ready
//! and skips the ones in between (counted), so no page ever makes the bus or the model wait.
//! The POST routes take only `application/json`, which a page of another origin cannot send without
//! a CORS preflight that this server never grants, and only with a `Host` that is an IP address or
//! `localhost` and an `Origin`, if any, of that host: a site that re-points its own name at this
//! address (DNS rebinding) is refused. `hrc view` serves an e-stop only on a loopback address.

use axum::Router;
use axum::extract::{Json, State};
use axum::http::{HeaderMap, StatusCode, header};
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use futures_util::stream::Stream;
use hrc_msgs::ArmId;
use hrc_msgs::msg::EStopAction;
use serde::{Deserialize, Serialize};
use std::convert::Infallible;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;
use tokio::sync::{mpsc, oneshot, watch};

const PAGE: &str = include_str!("page.html");
const SCRIPT: &str = include_str!("app.js");
/// A page's content security policy: its own script and styles, its own server, nothing else.
const CSP: &str = "default-src 'none'; script-src 'self'; style-src 'self' 'unsafe-inline'; \
                   connect-src 'self'; img-src 'self' data:";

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
}

#[derive(Serialize)]
struct StatsView {
    pages: u64,
    frames_sent: u64,
    frames_skipped: u64,
    snapshots_sent: u64,
    estops: u64,
}

/// The server's state.
pub struct Server {
    pub info: PageInfo,
    pub source: Arc<dyn Source>,
    pub frames: watch::Receiver<FrameMsg>,
    /// `None`: no e-stop from this page.
    pub estop: Option<mpsc::Sender<EStopRequest>>,
    pub stats: Arc<Stats>,
}

/// Every route, over `server`.
pub fn router(server: Server) -> Router {
    Router::new()
        .route("/", get(page))
        .route("/app.js", get(script))
        .route("/info", get(info))
        .route("/events", get(events))
        .route("/api/frame", get(frame))
        .route("/api/stats", get(stats))
        .route("/api/estop", post(estop))
        .route("/api/playback", post(playback))
        .with_state(Arc::new(server))
}

type Shared = State<Arc<Server>>;

async fn page() -> Response {
    (
        [
            (header::CONTENT_TYPE, "text/html; charset=utf-8"),
            (header::CONTENT_SECURITY_POLICY, CSP),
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
    })
}

/// One page's stream: a snapshot, then the newest frame each time there is one.
async fn events(State(s): Shared) -> Sse<impl Stream<Item = Result<Event, Infallible>>> {
    s.stats.pages.fetch_add(1, Ordering::Relaxed);
    let mut rx = s.frames.clone();
    let last_seq = rx.borrow_and_update().seq;
    let state = (s, rx, None::<u64>, last_seq);
    let stream = futures_util::stream::unfold(state, |(s, mut rx, epoch, last_seq)| async move {
        let Some(epoch) = epoch else {
            let (epoch, snapshot) = s.source.snapshot();
            s.stats.snapshots_sent.fetch_add(1, Ordering::Relaxed);
            let event = Event::default().event("snapshot").data(snapshot);
            return Some((Ok(event), (s, rx, Some(epoch), last_seq)));
        };
        // The sender gone: the server is stopping.
        rx.changed().await.ok()?;
        let msg = rx.borrow_and_update().clone();
        if msg.epoch != epoch {
            let (epoch, snapshot) = s.source.snapshot();
            s.stats.snapshots_sent.fetch_add(1, Ordering::Relaxed);
            let event = Event::default().event("snapshot").data(snapshot);
            return Some((Ok(event), (s, rx, Some(epoch), msg.seq)));
        }
        let skipped = msg.seq.saturating_sub(last_seq).saturating_sub(1);
        s.stats.frames_skipped.fetch_add(skipped, Ordering::Relaxed);
        s.stats.frames_sent.fetch_add(1, Ordering::Relaxed);
        let event = Event::default().event("frame").data(&*msg.json);
        Some((Ok(event), (s, rx, Some(epoch), msg.seq)))
    });
    Sse::new(stream).keep_alive(KeepAlive::new().interval(Duration::from_secs(5)))
}

fn refuse(status: StatusCode, why: impl Into<String>) -> Response {
    (status, why.into()).into_response()
}

/// A request that changes something must name this server by address (not by a name someone else
/// may point here), and come from a page of this server if it says where it comes from.
fn same_site(headers: &HeaderMap) -> Result<(), Response> {
    let text = |name| headers.get(name).and_then(|v| v.to_str().ok());
    let host = text(header::HOST).unwrap_or_default();
    let hostname = match host.rsplit_once(':') {
        Some((name, port)) if port.bytes().all(|b| b.is_ascii_digit()) => name,
        _ => host,
    };
    let by_address = hostname == "localhost"
        || hostname.parse::<std::net::IpAddr>().is_ok()
        || hostname
            .strip_prefix('[')
            .and_then(|h| h.strip_suffix(']'))
            .is_some_and(|h| h.parse::<std::net::Ipv6Addr>().is_ok());
    if !by_address {
        return Err(refuse(
            StatusCode::FORBIDDEN,
            format!("open the view by its address (127.0.0.1 or localhost), not {host:?}"),
        ));
    }
    match text(header::ORIGIN) {
        Some(origin) if origin.split_once("://").map(|(_, h)| h) != Some(host) => Err(refuse(
            StatusCode::FORBIDDEN,
            format!("a request from {origin} for this view ({host}) is refused"),
        )),
        _ => Ok(()),
    }
}

async fn estop(State(s): Shared, headers: HeaderMap, body: Option<Json<EStopBody>>) -> Response {
    if let Err(refused) = same_site(&headers) {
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
            "expected application/json: {\"arm\": ..., \"action\": \"engage\" | \"reset\", \"confirm\": true}",
        );
    };
    if !body.confirm {
        return refuse(StatusCode::BAD_REQUEST, "not confirmed");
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

async fn playback(State(s): Shared, headers: HeaderMap, body: Option<Json<Control>>) -> Response {
    if let Err(refused) = same_site(&headers) {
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
