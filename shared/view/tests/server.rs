//! The view's web server on 127.0.0.1:0, with raw TCP clients: who may ask (`Host`), what the
//! answers forbid (framing, sniffing), and what one client can hold (connections, event streams,
//! a request head or body sent slowly or not at all). Every wait is bounded.

use hrc_view::server::{CSP, Control, FrameMsg, Limits, PageInfo, Server, Source, Stats, serve};
use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};
use tokio::io::{AsyncReadExt as _, AsyncWriteExt as _};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::watch;
use tokio::time::timeout;

/// The longest any one read in these tests waits.
const READ_WITHIN: Duration = Duration::from_secs(10);

/// A source that always shows the same snapshot and plays nothing.
struct Still;

impl Source for Still {
    fn snapshot(&self) -> (u64, String) {
        (0, r#"{"still": true}"#.to_owned())
    }
    fn control(&self, _: Control) -> Result<(), String> {
        Err("a still source does not play".into())
    }
}

/// A server on a free loopback port, stopped when dropped.
struct Running {
    addr: SocketAddr,
    frames: watch::Sender<FrameMsg>,
    stats: Arc<Stats>,
    task: tokio::task::JoinHandle<std::io::Result<()>>,
}

impl Drop for Running {
    fn drop(&mut self) {
        self.task.abort();
    }
}

impl Running {
    /// The `Host` a browser sends for this server's own address.
    fn host(&self) -> String {
        self.addr.to_string()
    }

    /// A new frame, so every stream writes (and finds out whether its page is still there).
    fn tick(&self) {
        self.frames.send_modify(|f| {
            f.seq += 1;
            f.json = format!(r#"{{"seq": {}}}"#, f.seq).into();
        });
    }
}

async fn start(limits: Limits) -> Running {
    let listener = TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    let (frames, rx) = watch::channel(FrameMsg::default());
    let stats = Arc::new(Stats::default());
    let server = Server {
        info: PageInfo {
            cell: "cell1".into(),
            source: "a test".into(),
            recording: false,
            estop: false,
            rate: 10.0,
            version: "test",
        },
        source: Arc::new(Still),
        frames: rx,
        estop: None,
        operator_token: None,
        stats: stats.clone(),
        limits,
        foxglove: None,
    };
    let task = tokio::spawn(serve(listener, server));
    Running {
        addr,
        frames,
        stats,
        task,
    }
}

/// A reply's status, head (lower-cased names) and whatever of the body came with it.
#[derive(Debug)]
struct Reply {
    status: u16,
    head: String,
    body: String,
}

impl Reply {
    fn header(&self, name: &str) -> Option<&str> {
        self.head.lines().find_map(|l| {
            let (n, v) = l.split_once(':')?;
            n.eq_ignore_ascii_case(name).then(|| v.trim())
        })
    }
}

fn parse(raw: &[u8]) -> Reply {
    let text = String::from_utf8_lossy(raw).into_owned();
    let (head, body) = text
        .split_once("\r\n\r\n")
        .unwrap_or_else(|| panic!("no HTTP reply head in {text:?}"));
    let status = head
        .split(' ')
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("no status in {head:?}"));
    Reply {
        status,
        head: head.to_owned(),
        body: body.to_owned(),
    }
}

/// A request's text: `method path` with `host`, JSON `body` if any, and `Connection: close`.
fn request(method: &str, path: &str, host: &str, body: Option<&str>) -> String {
    let mut r = format!("{method} {path} HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\n");
    if let Some(b) = body {
        r += &format!(
            "Content-Type: application/json\r\nContent-Length: {}\r\n",
            b.len()
        );
    }
    r += "\r\n";
    r += body.unwrap_or_default();
    r
}

/// Send `raw` and read the reply's head (and what came with it); the connection is kept, for a
/// stream to go on.
async fn head(addr: SocketAddr, raw: &str) -> (Reply, TcpStream) {
    let mut s = TcpStream::connect(addr).await.unwrap();
    s.write_all(raw.as_bytes()).await.unwrap();
    let mut got = Vec::new();
    let mut buf = [0u8; 4096];
    while !got.windows(4).any(|w| w == b"\r\n\r\n") {
        let n = timeout(READ_WITHIN, s.read(&mut buf))
            .await
            .expect("a reply head within the bound")
            .unwrap();
        assert!(
            n > 0,
            "closed before a reply head: {:?}",
            String::from_utf8_lossy(&got)
        );
        got.extend_from_slice(&buf[..n]);
    }
    (parse(&got), s)
}

/// Send `raw` and read the whole reply, until the server closes.
async fn whole(addr: SocketAddr, raw: &str) -> Reply {
    let mut s = TcpStream::connect(addr).await.unwrap();
    s.write_all(raw.as_bytes()).await.unwrap();
    let mut got = Vec::new();
    timeout(READ_WITHIN, s.read_to_end(&mut got))
        .await
        .expect("the whole reply within the bound")
        .unwrap();
    parse(&got)
}

/// Read until the server closes `s`: how long that took from `since`, and what came first.
async fn closed(mut s: TcpStream, since: Instant, within: Duration) -> (Duration, Vec<u8>) {
    let mut got = Vec::new();
    let mut buf = [0u8; 4096];
    loop {
        match timeout(within.saturating_sub(since.elapsed()), s.read(&mut buf)).await {
            Err(_) => panic!("still open after {within:?}"),
            Ok(Ok(0)) | Ok(Err(_)) => return (since.elapsed(), got),
            Ok(Ok(n)) => got.extend_from_slice(&buf[..n]),
        }
    }
}

/// Every route, as a request with `host`, and what the route answers its own address.
fn routes(host: &str) -> Vec<(String, String, u16)> {
    let get = |path: &str, status| (path.to_owned(), request("GET", path, host, None), status);
    vec![
        get("/", 200),
        get("/app.js", 200),
        get("/info", 200),
        get("/events", 200),
        get("/api/frame", 200),
        get("/api/stats", 200),
        get("/nowhere", 404),
        (
            "POST /api/estop".into(),
            request(
                "POST",
                "/api/estop",
                host,
                Some(r#"{"arm": "wam", "action": "engage", "confirm": true}"#),
            ),
            403,
        ),
        (
            "POST /api/playback".into(),
            request("POST", "/api/playback", host, Some(r#"{"pause": true}"#)),
            409,
        ),
    ]
}

#[tokio::test]
async fn every_route_refuses_a_name_that_is_not_an_address_and_serves_its_own_address() {
    let view = start(Limits::default()).await;
    let port = view.addr.port();
    let foreign = [
        format!("rebind.example:{port}"),
        "rebind.example".to_owned(),
        format!("127.0.0.1.rebind.example:{port}"),
        // An address, but another port: not this server.
        format!("127.0.0.1:{}", port.wrapping_add(1)),
    ];
    let mut refused = 0;
    for host in &foreign {
        for (route, raw, _) in routes(host) {
            let (reply, _) = head(view.addr, &raw).await;
            assert_eq!(reply.status, 403, "{route} with Host {host}: {reply:?}");
            let reply = whole(view.addr, &raw).await;
            assert!(
                reply.body.contains("DNS rebinding") && reply.body.contains(&port.to_string()),
                "{route} with Host {host} says why and where to go: {:?}",
                reply.body
            );
            refused += 2;
        }
    }
    assert_eq!(view.stats.refused_host.load(Ordering::Relaxed), refused);
    // A request with no Host at all (HTTP/1.0) is refused too.
    let reply = whole(view.addr, "GET /api/frame HTTP/1.0\r\n\r\n").await;
    assert_eq!(reply.status, 403, "{reply:?}");
    // The same routes by address are served: the frame, the stream, and each POST's own answer.
    for host in [
        view.host(),
        format!("localhost:{port}"),
        "localhost".to_owned(),
        format!("[::1]:{port}"),
    ] {
        for (route, raw, status) in routes(&host) {
            let (reply, _) = head(view.addr, &raw).await;
            assert_eq!(reply.status, status, "{route} with Host {host}: {reply:?}");
            assert!(!reply.body.contains("rebinding"), "{route}: {reply:?}");
        }
    }
    let frame = whole(view.addr, &request("GET", "/api/frame", &view.host(), None)).await;
    assert_eq!(frame.body, r#"{"still": true}"#);
    let (events, _) = head(view.addr, &request("GET", "/events", &view.host(), None)).await;
    assert_eq!(events.header("content-type"), Some("text/event-stream"));
}

#[tokio::test]
async fn a_post_from_another_origin_is_refused_even_with_the_right_host() {
    let view = start(Limits::default()).await;
    let body = r#"{"pause": true}"#;
    let raw = |origin: &str| {
        format!(
            "POST /api/playback HTTP/1.1\r\nHost: {}\r\nOrigin: {origin}\r\nConnection: close\r\n\
             Content-Type: application/json\r\nContent-Length: {}\r\n\r\n{body}",
            view.host(),
            body.len()
        )
    };
    let other = whole(view.addr, &raw("http://rebind.example")).await;
    assert_eq!(other.status, 403, "{other:?}");
    assert!(other.body.contains("rebind.example"), "{other:?}");
    // Its own origin gets the route's own answer (a live view does not play).
    let own = whole(view.addr, &raw(&format!("http://{}", view.host()))).await;
    assert_eq!(own.status, 409, "{own:?}");
}

#[tokio::test]
async fn every_answer_forbids_framing_and_sniffing() {
    let view = start(Limits::default()).await;
    assert!(CSP.contains("frame-ancestors 'none'"), "{CSP}");
    let port = view.addr.port();
    for (host, path, status) in [
        (view.host(), "/", 200),
        (view.host(), "/app.js", 200),
        (view.host(), "/api/frame", 200),
        (view.host(), "/events", 200),
        (view.host(), "/nowhere", 404),
        (format!("rebind.example:{port}"), "/", 403),
    ] {
        let (reply, _) = head(view.addr, &request("GET", path, &host, None)).await;
        assert_eq!(reply.status, status, "{path}: {reply:?}");
        let csp = reply.header("content-security-policy").unwrap_or_default();
        assert!(csp.contains("frame-ancestors 'none'"), "{path}: {reply:?}");
        assert_eq!(reply.header("x-frame-options"), Some("DENY"), "{path}");
        assert_eq!(
            reply.header("x-content-type-options"),
            Some("nosniff"),
            "{path}"
        );
        // The check can fail: a header that is not sent is not found.
        assert_eq!(reply.header("x-not-sent"), None);
    }
}

#[test]
fn the_default_bounds_close_a_silent_connection_well_within_30_s() {
    let l = Limits::default();
    assert!(
        l.header_timeout >= Duration::from_secs(1) && l.header_timeout < Duration::from_secs(30),
        "{l:?}"
    );
    assert!(l.header_timeout.as_secs_f64() <= 10.0, "{l:?}");
    assert!(l.streams < l.connections, "{l:?}");
    assert!(
        l.request_timeout > Duration::from_secs(10),
        "longer than the e-stop's own wait"
    );
}

#[tokio::test]
async fn a_half_sent_request_is_closed_within_its_bound_and_a_whole_one_is_served() {
    let bound = Duration::from_secs(1);
    let view = start(Limits {
        header_timeout: bound,
        ..Limits::default()
    })
    .await;
    let half = format!("GET /api/frame HTTP/1.1\r\nHost: {}\r\n", view.host());
    let mut s = TcpStream::connect(view.addr).await.unwrap();
    s.write_all(half.as_bytes()).await.unwrap();
    let (took, _) = closed(s, Instant::now(), Duration::from_secs(30)).await;
    // Measured: about 1.0 s, the bound, here; 30 s is the most the brief allows.
    eprintln!("a half-sent request was closed after {took:?} (bound {bound:?})");
    assert!(
        took >= bound.mul_f64(0.8),
        "closed before its bound: {took:?}"
    );
    assert!(took < bound * 5, "{took:?}");
    assert!(view.stats.header_timeouts.load(Ordering::Relaxed) >= 1);
    // A request line that never ends is closed the same way.
    let mut s = TcpStream::connect(view.addr).await.unwrap();
    s.write_all(b"GET /api/fr").await.unwrap();
    let (took, _) = closed(s, Instant::now(), Duration::from_secs(30)).await;
    assert!(took < bound * 5, "{took:?}");
    // The same request, whole, is answered at once.
    let start = Instant::now();
    let reply = whole(view.addr, &request("GET", "/api/frame", &view.host(), None)).await;
    assert_eq!(reply.status, 200);
    assert!(start.elapsed() < bound, "{:?}", start.elapsed());
}

#[tokio::test]
async fn a_kept_alive_connection_left_idle_is_closed_within_the_bound() {
    let bound = Duration::from_secs(1);
    let view = start(Limits {
        header_timeout: bound,
        ..Limits::default()
    })
    .await;
    // Keep-alive (no `Connection: close`): the reply comes, then the connection waits for another.
    let raw = format!("GET /api/frame HTTP/1.1\r\nHost: {}\r\n\r\n", view.host());
    let mut s = TcpStream::connect(view.addr).await.unwrap();
    let since = Instant::now();
    s.write_all(raw.as_bytes()).await.unwrap();
    let (took, got) = closed(s, since, Duration::from_secs(30)).await;
    let reply = parse(&got);
    assert_eq!(reply.status, 200, "{reply:?}");
    assert_eq!(reply.body, r#"{"still": true}"#);
    // Measured: about 1.0 s after the reply.
    eprintln!("an idle kept-alive connection was closed after {took:?} (bound {bound:?})");
    assert!(took >= bound.mul_f64(0.8) && took < bound * 5, "{took:?}");
}

#[tokio::test]
async fn a_body_sent_too_slowly_gets_408_and_one_sent_at_once_is_answered() {
    let view = start(Limits {
        request_timeout: Duration::from_secs(1),
        ..Limits::default()
    })
    .await;
    let body = r#"{"pause": true}"#;
    let head_only = format!(
        "POST /api/playback HTTP/1.1\r\nHost: {}\r\nContent-Type: application/json\r\n\
         Content-Length: {}\r\nConnection: close\r\n\r\n",
        view.host(),
        body.len()
    );
    let mut s = TcpStream::connect(view.addr).await.unwrap();
    s.write_all(head_only.as_bytes()).await.unwrap();
    s.write_all(&body.as_bytes()[..3]).await.unwrap();
    let (took, got) = closed(s, Instant::now(), Duration::from_secs(30)).await;
    let reply = parse(&got);
    assert_eq!(reply.status, 408, "{reply:?}");
    assert!(took < Duration::from_secs(5), "{took:?}");
    assert_eq!(view.stats.request_timeouts.load(Ordering::Relaxed), 1);
    let reply = whole(view.addr, &format!("{head_only}{body}")).await;
    assert_eq!(reply.status, 409, "{reply:?}");
}

#[tokio::test]
async fn past_the_stream_cap_a_page_gets_503_with_retry_after_until_one_leaves() {
    let limits = Limits::default();
    let view = start(limits).await;
    let raw = request("GET", "/events", &view.host(), None);
    let mut open = Vec::new();
    for i in 0..limits.streams {
        let (reply, s) = head(view.addr, &raw).await;
        assert_eq!(reply.status, 200, "stream {i}: {reply:?}");
        open.push(s);
    }
    let (refused, _) = head(view.addr, &raw).await;
    assert_eq!(
        refused.status,
        503,
        "stream {}: {refused:?}",
        limits.streams + 1
    );
    assert_eq!(refused.header("retry-after"), Some("5"));
    assert_eq!(view.stats.refused_streams.load(Ordering::Relaxed), 1);
    // Other routes are still answered.
    let frame = whole(view.addr, &request("GET", "/api/frame", &view.host(), None)).await;
    assert_eq!(frame.status, 200);
    // One page leaves; its place comes back once the server finds out (its next frame).
    drop(open.pop());
    let mut tries = 0;
    let reply = loop {
        view.tick();
        tokio::time::sleep(Duration::from_millis(50)).await;
        let (reply, s) = head(view.addr, &raw).await;
        if reply.status == 200 || tries == 100 {
            open.push(s);
            break reply;
        }
        tries += 1;
    };
    assert_eq!(reply.status, 200, "after {tries} tries: {reply:?}");
}

#[tokio::test]
async fn past_the_connection_cap_a_connection_waits_for_a_place_and_half_sent_ones_free_theirs() {
    let bound = Duration::from_secs(1);
    let view = start(Limits {
        connections: 4,
        header_timeout: bound,
        ..Limits::default()
    })
    .await;
    let ask = request("GET", "/api/frame", &view.host(), None);
    // With places free, an answer is at once.
    let since = Instant::now();
    assert_eq!(whole(view.addr, &ask).await.status, 200);
    let at_once = since.elapsed();
    assert!(at_once < bound / 2, "{at_once:?}");
    // Twelve clients that send half a request: three times the cap.
    let half = format!("GET /api/frame HTTP/1.1\r\nHost: {}\r\n", view.host());
    let since = Instant::now();
    let mut stalled = Vec::new();
    for _ in 0..12 {
        let mut s = TcpStream::connect(view.addr).await.unwrap();
        s.write_all(half.as_bytes()).await.unwrap();
        stalled.push(s);
    }
    // A whole request behind them waits until they have been closed, a cap's worth per bound.
    let answered = whole(view.addr, &ask).await;
    let waited = since.elapsed();
    assert_eq!(answered.status, 200);
    eprintln!("behind 12 half-sent connections (cap 4, bound {bound:?}) an answer took {waited:?}");
    assert!(waited >= bound * 2, "{waited:?}");
    for s in stalled {
        let (took, _) = closed(s, since, Duration::from_secs(30)).await;
        assert!(took < bound * 10, "{took:?}");
    }
    assert!(view.stats.header_timeouts.load(Ordering::Relaxed) >= 12);
}
