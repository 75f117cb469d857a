//! `hrc view` in a real browser: Debian's chromium and chromium-driver, driven by PyPI selenium
//! (`tests/python/view_browser.py`), over a live trial (`hrc run --listen`), the secure stack's
//! arm driver (the e-stop button, as the operator and as the observer), a recording, and a router
//! that dies and comes back, and a page refused because the view serves as many as it may.
//!
//! Without chromium these tests say so and pass, unless `HRC_REQUIRE_BROWSER=1` (CI installs it and
//! sets that). Screenshots go to `screenshots/` in the build directory (`CARGO_TARGET_DIR`).

use hrc_harness::{Proc, RunBus, built_beside};
use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

use crate::support::HRC;
const PYTHON_PACKAGES: [&str; 2] = ["selenium==4.51.0", "eclipse-zenoh==1.10.2"];
const CHROMIUM: &str = "/usr/bin/chromium";
const CHROMEDRIVER: &str = "/usr/bin/chromedriver";

/// The venv's interpreter, or `None` (the test then passes, saying why) without a browser.
fn python() -> Option<PathBuf> {
    let missing: Vec<&str> = [CHROMIUM, CHROMEDRIVER]
        .into_iter()
        .filter(|p| !Path::new(p).exists())
        .collect();
    if !missing.is_empty() {
        let why = format!(
            "no {} (apt-get install chromium chromium-driver)",
            missing.join(", ")
        );
        assert!(
            std::env::var_os("HRC_REQUIRE_BROWSER").is_none_or(|v| v != "1"),
            "HRC_REQUIRE_BROWSER=1 but {why}"
        );
        eprintln!("skipped: {why}");
        return None;
    }
    let venv = Path::new(env!("CARGO_TARGET_TMPDIR")).join("pyvenv-view");
    Some(hrc_harness::python_venv(&venv, &PYTHON_PACKAGES).unwrap())
}

fn shots() -> PathBuf {
    // CARGO_TARGET_TMPDIR is <target>/tmp: the screenshots go beside it, kept between runs.
    Path::new(env!("CARGO_TARGET_TMPDIR"))
        .parent()
        .unwrap()
        .join("screenshots")
}

fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// `hrc view ARGS` on a free port, once it serves: the process and its URL.
fn view(args: &[&str]) -> (Proc, String) {
    let addr = format!("127.0.0.1:{}", free_port());
    let mut cmd = Command::new(HRC);
    cmd.arg("view")
        .args(args)
        .args(["--listen", &addr])
        .env("RUST_LOG", "warn")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    let mut p = Proc::start(&mut cmd).unwrap();
    p.wait_for_stderr("hrc view: http://").unwrap();
    (p, format!("http://{addr}/"))
}

/// `view_browser.py ARGS`, which must succeed: the JSON it printed.
fn browser(py: &Path, args: &[&str]) -> serde_json::Value {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/view_browser.py");
    let out: Output = Command::new(py)
        .arg(script)
        .args(args)
        .arg("--shots")
        .arg(shots())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "view_browser.py {args:?}: {stderr}");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    eprintln!("view_browser.py {}: {v}", args[0]);
    v
}

/// `hrc run --listen`, the stack on the simulated cell, for outside clients, once it listens.
pub(crate) fn live_trial(endpoint: &str, speed: &str, scene: &Path) -> Proc {
    let mut cmd = Command::new(HRC);
    cmd.args(["run", "--algorithm", "hindsight", "--speed", speed])
        .arg("--scene")
        .arg(scene)
        .args(["--listen", endpoint])
        .env("RUST_LOG", "warn")
        .stdout(Stdio::null())
        .stderr(Stdio::null());
    // The view waits for the bus, and the page for its first frames.
    Proc::start(&mut cmd).unwrap()
}

#[test]
fn the_page_draws_a_live_trial_of_two_people_refuses_bad_samples_and_shows_the_estop_within_a_second()
 {
    let Some(py) = python() else { return };
    let _one = crate::support::alone();
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/two-people.toml");
    let _run = live_trial(&ep, "4", &scene);
    let (_view, url) = view(&["--connect", &ep]);
    let v = browser(
        &py,
        &[
            "live",
            &url,
            "--goals",
            "6",
            "--people",
            "2",
            "--hrc",
            HRC,
            "--connect",
            &ep,
            "--watch",
            "5",
        ],
    );
    assert_eq!(v["boxes_top"], 6);
    assert!(v["estop_engage_shown_s"].as_f64().unwrap() <= 1.0, "{v}");
    assert_eq!(v["refused"], 5, "{v}");
}

#[test]
fn the_estop_button_asks_twice_and_only_the_operator_stops_the_arm() {
    let Some(py) = python() else { return };
    let _one = crate::support::alone();
    // Without credentials there is no e-stop.
    let out = Command::new(HRC)
        .args(["view", "--connect", "tcp/127.0.0.1:1", "--allow-estop"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("--user operator"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let hrc = Path::new(HRC);
    let bins = built_beside(hrc, &["hrc-arm-driver"], &["hrc-arm-driver"]).unwrap();
    let bus = RunBus::secure(hrc, "cell1".parse().unwrap()).unwrap();
    let _arm = bus
        .spawn(&bins.join("hrc-arm-driver"), "arm-driver", &[])
        .unwrap();
    // The operator's token for the page's reset and resume.
    let token = "a-test-token-0123456789";
    let token_file = std::env::temp_dir().join(format!("hrc-view-token-{}", std::process::id()));
    std::fs::write(&token_file, token).unwrap();
    let token_path = token_file.display().to_string();
    let as_user = |user: &str| {
        let (user, file) = bus.credentials(user).unwrap();
        let file = file.display().to_string();
        view(&[
            "--connect",
            &bus.endpoint,
            "--allow-estop",
            "--operator-token-file",
            &token_path,
            "--user",
            &user,
            "--password-file",
            &file,
        ])
    };
    let (_operator, url) = as_user("operator");
    let (_observer, denied) = as_user("observer");
    let v = browser(
        &py,
        &["button", &url, "--denied", &denied, "--token", token],
    );
    let _ = std::fs::remove_file(&token_file);
    // A reset without the operator's token is refused (on main any local process could reset and
    // resume through the view, with its operator credentials).
    assert_eq!(v["reset_without_token"], 403, "{v}");
    assert_eq!(v["denied"]["status"], 502, "{v}");
    assert_eq!(v["rebound"], 403, "{v}");
    // A reset holds the arm until the operator's resume (docs/safety.md); then it holds on no
    // command, as there is no planner here.
    assert_eq!(v["mode_after_reset"], "awaiting_resume", "{v}");
    assert_eq!(v["mode_after_resume"], "holding", "{v}");
}

#[test]
fn a_recording_scrubs_and_plays() {
    let Some(py) = python() else { return };
    let _one = crate::support::alone();
    let dir = std::env::temp_dir().join(format!("hrc-view-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let out = Command::new(HRC)
        .args([
            "run",
            "--algorithm",
            "hindsight",
            "--speed",
            "20",
            "--record",
        ])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(out.status.success());
    let file = dir.join("cell1-p1-hindsight.mcap");
    let (_view, url) = view(&["--recording", file.to_str().unwrap()]);
    let v = browser(&py, &["scrub", &url]);
    assert!(v["duration_s"].as_f64().unwrap() > 1.0, "{v}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_page_says_when_the_router_is_gone_and_recovers_when_it_returns() {
    let Some(py) = python() else { return };
    let _one = crate::support::alone();
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let router = Proc::spawn(Path::new(HRC), &["router", "--listen", &ep]).unwrap();
    // A publisher that, like every service, reconnects by itself.
    let _clock = Proc::spawn(Path::new(HRC), &["clock", "--connect", &ep, "--speed", "1"]).unwrap();
    let (_view, url) = view(&["--connect", &ep]);
    let pid = router.pid().to_string();
    let v = browser(
        &py,
        &[
            "reconnect",
            &url,
            "--hrc",
            HRC,
            "--router",
            &ep,
            "--router-pid",
            &pid,
        ],
    );
    assert!(v["lost_shown_s"].as_f64().unwrap() < 5.0, "{v}");
    drop(router);
}

#[test]
fn a_page_past_the_views_stream_cap_says_the_view_is_full_and_connects_when_a_place_frees() {
    let Some(py) = python() else { return };
    let _one = crate::support::alone();
    // No router: the page still gets frames (the bus shown as lost), which is all this needs.
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let (_view, url) = view(&["--connect", &ep]);
    let streams = hrc_view::server::Limits::default().streams.to_string();
    let v = browser(&py, &["full", &url, "--streams", &streams]);
    assert_eq!(v["full_shown"], "view full, retrying", "{v}");
    assert!(v["connected_after_s"].as_f64().unwrap() < 10.0, "{v}");
    assert_eq!(v["page_errors"], 0, "{v}");
}
