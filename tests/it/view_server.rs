//! `hrc view` as a process, beside hostile or careless neighbours: it stops promptly on SIGTERM
//! and SIGINT while its bus session cannot reach a router, it refuses a request that names it by
//! someone else's name, and it closes a half-sent request within its default bound (< 30 s).
//! No browser: raw TCP clients on loopback, every wait bounded.

use crate::support::{HRC, free_port};

use hrc_harness::Proc;
use std::io::{Read as _, Write as _};
use std::net::TcpStream;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// `hrc view` live, a client of a router at a port nobody listens on, once it serves: the
/// process and the address it serves at.
fn view_of_no_router() -> (Proc, String) {
    let router = format!("tcp/127.0.0.1:{}", free_port());
    let addr = format!("127.0.0.1:{}", free_port());
    let mut cmd = Command::new(HRC);
    cmd.args(["view", "--connect", &router, "--listen", &addr])
        .env("RUST_LOG", "warn")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    let mut p = Proc::start(&mut cmd).unwrap();
    p.wait_for_stderr("hrc view: http://").unwrap();
    (p, addr)
}

/// Send `signal` to `p` after it has been waiting for its router a while; how long it took to
/// exit, and how.
fn stop_with(signal: &str) -> (Duration, std::process::ExitStatus) {
    let (mut p, _) = view_of_no_router();
    // The session is opening now, on its own thread, and will not get anywhere.
    std::thread::sleep(Duration::from_secs(1));
    assert!(p.running(), "hrc view should wait for its router, not exit");
    let sent = Instant::now();
    let status = Command::new("kill")
        .args([signal, &p.pid().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    // 10 s only so that a regression fails here rather than hangs; it takes well under 1 s.
    let exited = p.wait(Duration::from_secs(10)).unwrap();
    (sent.elapsed(), exited)
}

#[test]
fn a_view_whose_router_is_unreachable_stops_within_a_few_seconds_of_sigterm_or_sigint() {
    for signal in ["-TERM", "-INT"] {
        let (took, status) = stop_with(signal);
        eprintln!("hrc view exited {took:?} after kill {signal} ({status})");
        assert!(took < Duration::from_secs(3), "kill {signal}: {took:?}");
        assert!(status.success(), "kill {signal}: {status}");
    }
}

/// `GET path` with `host`, HTTP/1.0 (the reply ends the connection): its status and body.
fn get(addr: &str, path: &str, host: &str) -> (u16, String) {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    write!(s, "GET {path} HTTP/1.0\r\nHost: {host}\r\n\r\n").unwrap();
    let mut reply = String::new();
    s.read_to_string(&mut reply).unwrap();
    let status = reply
        .split(' ')
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("no HTTP reply: {reply:?}"));
    let body = reply.split_once("\r\n\r\n").map(|(_, b)| b).unwrap_or("");
    (status, body.to_owned())
}

#[test]
fn the_view_refuses_a_rebound_name_and_closes_a_half_sent_request_within_its_default_bound() {
    let (_view, addr) = view_of_no_router();
    let port = addr.rsplit_once(':').unwrap().1;
    let rebound = format!("rebind.example:{port}");
    for path in ["/", "/events", "/api/frame", "/api/stats"] {
        let (status, body) = get(&addr, path, &rebound);
        assert_eq!(status, 403, "{path}: {body}");
        assert!(body.contains("DNS rebinding"), "{path}: {body}");
    }
    // By its address, the same process answers: the frame says the bus is not reached yet.
    let (status, body) = get(&addr, "/api/frame", &addr);
    assert_eq!(status, 200, "{body}");
    assert!(body.starts_with('{'), "{body}");

    // Half a request head, then nothing.
    let mut s = TcpStream::connect(&addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
    write!(s, "GET /api/frame HTTP/1.1\r\nHost: {addr}\r\n").unwrap();
    let since = Instant::now();
    let mut rest = Vec::new();
    let outcome = s.read_to_end(&mut rest);
    let took = since.elapsed();
    // Closed by the view (an end of file, or a reset), not given up on here after 30 s.
    let gave_up = matches!(&outcome, Err(e) if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut));
    // Measured: about 10 s, the default bound (`Limits::default().header_timeout`).
    eprintln!("hrc view closed a half-sent request after {took:?} ({outcome:?})");
    assert!(!gave_up, "still open after {took:?}");
    assert!(
        took >= Duration::from_secs(5),
        "closed for another reason: {took:?}"
    );
    assert!(took < Duration::from_secs(30), "{took:?}");
}
