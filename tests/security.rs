//! Authentication and access control as a lab deploys them: `hrc router` with the shipped
//! configuration (`deploy/zenoh/router.json5`) and credentials made by `hrc credentials`,
//! the arm driver as its own process, and the command-line tools as clients.
//!
//! - no credentials, a wrong password, an unknown user, a missing password file: refused, exit 1;
//! - the observer's e-stop never reaches the driver (`hrc estop` says it was not confirmed); the
//!   operator's latches and its reset releases;
//! - `hrc health` works as the observer;
//! - with mutual TLS (`deploy/tls/make-test-ca.sh`, `--tls-dir`): our certificate and the password
//!   get in; another CA's certificate, none, plain TCP or a wrong password do not.
//!
//! The per-key rights (only the planner moves the arm, only perception puts hand samples, bad input
//! with access control on) are tested in each service's `tests/bus.rs`, across the same
//! configuration.

use hrc_harness::{Proc, built_beside};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

fn hrc() -> Command {
    Command::new(env!("CARGO_BIN_EXE_hrc"))
}

fn output(cmd: &mut Command) -> Output {
    cmd.output().expect("the command runs")
}

fn text(out: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

/// The arm driver binary beside `hrc`, built if it is not there.
fn driver_bin() -> PathBuf {
    let exe = Path::new(env!("CARGO_BIN_EXE_hrc"));
    built_beside(exe, &["hrc-arm-driver"], &["hrc-arm-driver"])
        .expect("the arm driver binary")
        .join("hrc-arm-driver")
}

/// `hrc credentials --dir DIR`.
fn make_credentials(dir: &Path) {
    let made = output(hrc().arg("credentials").arg("--dir").arg(dir));
    assert!(made.status.success(), "{}", text(&made));
}

fn free_port() -> u16 {
    hrc_harness::free_port().expect("a free loopback port")
}

/// `hrc router` with the shipped configuration on `listen`, the dictionary of `secrets`, and mutual
/// TLS from `tls` if given.
fn router(listen: &str, secrets: &Path, tls: Option<&Path>) -> Proc {
    let mut cmd = hrc();
    cmd.args([
        "router",
        "--config",
        &format!("{ROOT}/deploy/zenoh/router.json5"),
    ])
    .args(["--listen", listen, "--credentials"])
    .arg(secrets.join("credentials.txt"));
    if let Some(dir) = tls {
        cmd.arg("--tls-dir").arg(dir);
    }
    Proc::start(cmd.stdout(Stdio::null()).stderr(Stdio::null())).unwrap()
}

#[test]
fn wrong_or_missing_credentials_are_refused_and_only_authorised_clients_stop_the_arm() {
    let secrets = std::env::temp_dir().join(format!("hrc-security-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&secrets);
    make_credentials(&secrets);
    let password = |user: &str| secrets.join(format!("{user}.password"));
    std::fs::write(secrets.join("wrong.password"), "not-the-password\n").unwrap();
    let port = free_port();
    let ep = format!("tcp/127.0.0.1:{port}");
    let _router = router(&ep, &secrets, None);
    let cell = "sec";
    let as_user = |cmd: &mut Command, user: &str, file: &Path| {
        cmd.args(["--user", user, "--password-file"]).arg(file);
    };
    // `hrc health` on this router, as `user` if given, with `extra` arguments.
    let health_with = |user: Option<(&str, &Path)>, extra: &[&str]| {
        let mut cmd = hrc();
        cmd.args(["health", "--cell", cell, "--connect", &ep])
            .args(["--timeout-ms", "1500"])
            .args(extra);
        if let Some((u, f)) = user {
            as_user(&mut cmd, u, f);
        }
        output(&mut cmd)
    };
    let health = |user: Option<(&str, &Path)>| health_with(user, &[]);
    // The router is up once the observer gets in.
    let deadline = Instant::now() + Duration::from_secs(20);
    while !health(Some(("observer", &password("observer"))))
        .status
        .success()
    {
        assert!(
            Instant::now() < deadline,
            "the router never admitted the observer"
        );
        std::thread::sleep(Duration::from_millis(200));
    }

    // Refused: no credentials, a wrong password, a user the router does not know, another user's
    // password.
    let observer_pw = password("observer");
    let wrong_pw = secrets.join("wrong.password");
    let operator_pw = password("operator");
    for (what, user) in [
        ("no credentials", None),
        ("a wrong password", Some(("observer", wrong_pw.as_path()))),
        ("an unknown user", Some(("intruder", observer_pw.as_path()))),
        (
            "another user's password",
            Some(("planner", operator_pw.as_path())),
        ),
    ] {
        let started = Instant::now();
        let out = health(user);
        assert!(!out.status.success(), "{what} got in: {}", text(&out));
        assert!(
            text(&out).contains("does not answer or refused us"),
            "{what}: {}",
            text(&out)
        );
        eprintln!(
            "{what}: refused in {:.0} ms",
            started.elapsed().as_secs_f64() * 1e3
        );
    }
    // A missing password file is a clear configuration error, before any connection.
    let out = health(Some(("observer", &secrets.join("absent.password"))));
    assert!(!out.status.success());
    assert!(text(&out).contains("absent.password"), "{}", text(&out));

    // The arm driver, as itself.
    let driver_log =
        std::env::temp_dir().join(format!("hrc-security-{}-driver.log", std::process::id()));
    let _driver = Proc::start(
        Command::new(driver_bin())
            .args(["--mode", "client", "--connect", &ep, "--cell", cell])
            .args(["--cfg", "connect/timeout_ms:-1", "--no-ssm"])
            .arg("--latch-file")
            .arg(secrets.join("latch.json"))
            .args(["--user", "arm-driver", "--password-file"])
            .arg(password("arm-driver"))
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(&driver_log).unwrap()),
    )
    .unwrap();
    let deadline = Instant::now() + Duration::from_secs(30);
    loop {
        let observer = ("observer", password("observer"));
        let up = health_with(
            Some((observer.0, &observer.1)),
            &["--service", "arm-driver"],
        );
        if up.status.success() {
            break;
        }
        assert!(
            Instant::now() < deadline,
            "the arm driver never came up: {}",
            std::fs::read_to_string(&driver_log).unwrap_or_default()
        );
        std::thread::sleep(Duration::from_millis(200));
    }

    // `hrc estop`, `hrc estop --reset` or `hrc resume`, as `user`.
    let act = |user: &str, what: &[&str]| {
        let mut cmd = hrc();
        cmd.args(what)
            .args(["--cell", cell, "--connect", &ep, "--timeout-ms", "1500"]);
        as_user(&mut cmd, user, &password(user));
        output(&mut cmd)
    };
    let estop = |user: &str, reset: bool| {
        if reset {
            act(user, &["estop", "--reset"])
        } else {
            act(user, &["estop"])
        }
    };
    // An observer may read, not stop the arm: its e-stop is not delivered, so never confirmed.
    let out = estop("observer", false);
    assert!(!out.status.success(), "{}", text(&out));
    assert!(text(&out).contains("did not confirm"), "{}", text(&out));
    // The operator's is.
    let out = estop("operator", false);
    assert!(out.status.success(), "{}", text(&out));
    assert!(text(&out).contains("E-STOP ENGAGED"), "{}", text(&out));
    eprintln!("{}", text(&out).trim());
    // Nobody but the operator can reset it: not the observer, and not the roles that may engage
    // it (on main at 353c9a4 console, tracker and clock all reset it).
    for user in ["observer", "console", "tracker", "clock", "planner", "ros2"] {
        let out = estop(user, true);
        assert!(
            !out.status.success(),
            "{user} reset the e-stop: {}",
            text(&out)
        );
    }
    // A resume while latched is refused, even the operator's: reset first.
    let out = act("operator", &["resume"]);
    assert!(!out.status.success(), "{}", text(&out));
    let out = estop("operator", true);
    assert!(out.status.success(), "{}", text(&out));
    assert!(
        text(&out).contains("holds until `hrc resume`"),
        "{}",
        text(&out)
    );
    // Reset is not resume: only the operator's resume lets the arm follow commands again.
    for user in ["console", "tracker", "planner"] {
        let out = act(user, &["resume"]);
        assert!(
            !out.status.success(),
            "{user} resumed the arm: {}",
            text(&out)
        );
    }
    let out = act("operator", &["resume"]);
    assert!(out.status.success(), "{}", text(&out));
    assert!(text(&out).contains("resumed"), "{}", text(&out));
    eprintln!("{}", text(&out).trim());

    let _ = std::fs::remove_dir_all(&secrets);
}

/// The lab option: TLS with mutual certificates from `deploy/tls/make-test-ca.sh`, on top of the
/// same passwords and access control. Only a client with a certificate of our CA *and* its password
/// gets in; a certificate of another CA, no certificate, plain TCP, or a wrong password: refused.
#[test]
fn mutual_tls_admits_only_our_certificates_with_their_passwords() {
    let base = std::env::temp_dir().join(format!("hrc-tls-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&base);
    let (ours, foreign, secrets) = (
        base.join("ours"),
        base.join("foreign"),
        base.join("secrets"),
    );
    for dir in [&ours, &foreign] {
        let out = output(Command::new(Path::new(ROOT).join("deploy/tls/make-test-ca.sh")).arg(dir));
        assert!(out.status.success(), "{}", text(&out));
    }
    make_credentials(&secrets);
    let port = free_port();
    // The name in the router's certificate.
    let ep = format!("tls/localhost:{port}");
    let _router = router(&ep, &secrets, Some(&ours));
    let health = |endpoint: &str, tls: Option<&Path>, user: bool| {
        let mut cmd = hrc();
        cmd.args(["health", "--connect", endpoint, "--timeout-ms", "1500"]);
        if user {
            cmd.args(["--user", "observer", "--password-file"])
                .arg(secrets.join("observer.password"));
        }
        if let Some(dir) = tls {
            cmd.arg("--tls-dir").arg(dir);
        }
        output(&mut cmd)
    };
    let deadline = Instant::now() + Duration::from_secs(20);
    while !health(&ep, Some(&ours), true).status.success() {
        assert!(
            Instant::now() < deadline,
            "the TLS router never admitted the observer: {}",
            text(&health(&ep, Some(&ours), true))
        );
        std::thread::sleep(Duration::from_millis(200));
    }
    let tcp = format!("tcp/127.0.0.1:{port}");
    for (what, out) in [
        (
            "another CA's certificate",
            health(&ep, Some(&foreign), true),
        ),
        ("no certificate", health(&ep, None, true)),
        ("plain TCP", health(&tcp, None, true)),
        ("our certificate with a wrong password", {
            std::fs::write(base.join("wrong.password"), "wrong\n").unwrap();
            let mut cmd = hrc();
            cmd.args(["health", "--connect", &ep, "--timeout-ms", "1500"]);
            cmd.arg("--tls-dir").arg(&ours).args(["--user", "observer"]);
            cmd.arg("--password-file").arg(base.join("wrong.password"));
            output(&mut cmd)
        }),
    ] {
        assert!(!out.status.success(), "{what} got in: {}", text(&out));
    }
    let _ = std::fs::remove_dir_all(&base);
}

/// No password in any log at any level: the router and every service binary and CLI, each with
/// `RUST_LOG=trace`. zenoh prints its whole configuration at debug level (on main at 353c9a4
/// `RUST_LOG=debug hrc health` printed the password); the `[hidden]` it prints instead shows the
/// secret was there to leak.
#[test]
fn no_password_reaches_a_log_at_trace_level() {
    let secrets = std::env::temp_dir().join(format!("hrc-secret-logs-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&secrets);
    make_credentials(&secrets);
    let passwords: Vec<(String, String)> = std::fs::read_to_string(secrets.join("credentials.txt"))
        .unwrap()
        .lines()
        .filter_map(|l| l.split_once(':'))
        .map(|(u, p)| (u.to_owned(), p.to_owned()))
        .collect();
    assert!(passwords.len() >= 8, "{passwords:?}");
    let port = free_port();
    let ep = format!("tcp/127.0.0.1:{port}");
    let router_log = secrets.join("router.log");
    let mut router = Proc::start(
        hrc()
            .args([
                "router",
                "--config",
                &format!("{ROOT}/deploy/zenoh/router.json5"),
            ])
            .args(["--listen", &ep, "--credentials"])
            .arg(secrets.join("credentials.txt"))
            .env("RUST_LOG", "trace")
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(&router_log).unwrap()),
    )
    .unwrap();
    let as_user = |cmd: &mut Command, user: &str| {
        cmd.args(["--user", user, "--password-file"])
            .arg(secrets.join(format!("{user}.password")))
            .env("RUST_LOG", "trace");
    };
    // The router is up once the observer gets in.
    let deadline = Instant::now() + Duration::from_secs(20);
    loop {
        let mut cmd = hrc();
        cmd.args(["health", "--connect", &ep, "--timeout-ms", "500"]);
        as_user(&mut cmd, "observer");
        if output(&mut cmd).status.success() {
            break;
        }
        assert!(
            Instant::now() < deadline,
            "the router never admitted the observer"
        );
        std::thread::sleep(Duration::from_millis(200));
    }
    let bins = built_beside(
        Path::new(env!("CARGO_BIN_EXE_hrc")),
        &[
            "hrc-arm-driver",
            "hrc-intent",
            "hrc-planner",
            "hrc-perception",
        ],
        &[
            "hrc-arm-driver",
            "hrc-intent",
            "hrc-planner",
            "hrc-perception",
        ],
    )
    .unwrap();
    let mut runs: Vec<(String, Output)> = vec![];
    let connect = ["--connect", ep.as_str(), "--cell", "logs"];
    for (bin, user) in [
        ("hrc-arm-driver", "arm-driver"),
        ("hrc-intent", "intent"),
        ("hrc-planner", "planner"),
        ("hrc-perception", "perception"),
    ] {
        let mut cmd = Command::new(bins.join(bin));
        cmd.args(["--mode", "client"]).args(connect).arg("--health");
        as_user(&mut cmd, user);
        runs.push((bin.to_owned(), output(&mut cmd)));
    }
    for (what, args, user) in [
        (
            "hrc health",
            vec!["health", "--all", "--timeout-ms", "500"],
            "observer",
        ),
        (
            "hrc estop",
            vec!["estop", "--timeout-ms", "300"],
            "operator",
        ),
        (
            "hrc resume",
            vec!["resume", "--timeout-ms", "300"],
            "operator",
        ),
        (
            "hrc belief",
            vec!["belief", "--timeout-ms", "300"],
            "observer",
        ),
        (
            "hrc task done",
            vec!["task", "done", "box1", "--timeout-ms", "300"],
            "console",
        ),
    ] {
        let mut cmd = hrc();
        cmd.args(&args).args(connect);
        as_user(&mut cmd, user);
        runs.push((what.to_owned(), output(&mut cmd)));
    }
    router.interrupt(Duration::from_secs(5)).unwrap();
    let router_text = std::fs::read_to_string(&router_log).unwrap();
    let mut hidden = 0;
    for (what, log) in runs
        .iter()
        .map(|(w, o)| (w.as_str(), text(o)))
        .chain([("hrc router", router_text)])
    {
        assert!(log.len() > 1000, "{what} logged at trace level: {log}");
        for (user, password) in &passwords {
            assert!(
                !log.contains(password.as_str()),
                "{what}'s trace log holds {user}'s password"
            );
        }
        hidden += log.matches(hrc_node::log::HIDDEN).count();
    }
    assert!(
        hidden > 0,
        "zenoh printed no configuration to hide a password in"
    );
    eprintln!(
        "{} runs at trace level, no password; {hidden} places hidden",
        runs.len() + 1
    );
    let _ = std::fs::remove_dir_all(&secrets);
}
