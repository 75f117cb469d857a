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

use crate::support::{ROOT, free_port};

use hrc_harness::{Proc, built_beside};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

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
            .args([
                "--cfg",
                "connect/timeout_ms:-1",
                "--no-ssm",
                "--first-start",
            ])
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
    // A certificate for every user of the access control (on main at 353c9a4 none for console or
    // ros2), each key readable by its owner only.
    for user in hrc_node::credentials::USERS {
        use std::os::unix::fs::PermissionsExt as _;
        assert!(
            ours.join(format!("{user}.pem")).is_file(),
            "no certificate for {user}"
        );
        let key = std::fs::metadata(ours.join(format!("{user}.key"))).unwrap();
        assert_eq!(key.permissions().mode() & 0o777, 0o600, "{user}.key");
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
            "hrc-ros2",
        ],
        &[
            "hrc-arm-driver",
            "hrc-intent",
            "hrc-planner",
            "hrc-perception",
            "hrc-ros2",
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
        ("hrc-ros2", "ros2"),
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

/// A zenoh client of `bus` as `user`, once the router admits it.
async fn client(bus: &hrc_harness::RunBus, user: &str) -> zenoh::Session {
    let mut me = hrc_node::CommonArgs::local(bus.cell.clone());
    me.mode = Some("client".into());
    me.connect = vec![bus.endpoint.clone()];
    me.cfg = vec![];
    let (user, file) = bus.credentials(user).expect("a secure bus");
    me.credentials.user = Some(user.clone());
    me.credentials.password_file = Some(file);
    let config = hrc_node::session::zenoh_config(&me).unwrap();
    let deadline = Instant::now() + hrc_harness::READY_WITHIN;
    loop {
        match zenoh::open(config.clone()).await {
            Ok(s) => return s,
            Err(e) => assert!(Instant::now() < deadline, "{user} never got in: {e}"),
        }
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
}

/// rmw_zenoh's keys of the ros2_control arm's two topics (deploy/ros2/ros2.toml's [arm]).
const COMMANDS: &str = "0/forward_position_controller/commands/std_msgs::msg::dds_::Float64MultiArray_/\
                        RIHS01_1025ddc6b9552d191f89ef1a8d2f60f3d373e28b283d8891ddcc974e8c55397f";
const JOINT_STATES: &str = "0/joint_states/sensor_msgs::msg::dds_::JointState_/\
                            RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e";

/// A publisher on `key` that something hears through the router.
async fn heard_publisher(session: &zenoh::Session, key: &str) -> zenoh::pubsub::Publisher<'static> {
    let p = session.declare_publisher(key.to_owned()).await.unwrap();
    let deadline = Instant::now() + hrc_harness::READY_WITHIN;
    while !p.matching_status().await.unwrap().matching() {
        assert!(Instant::now() < deadline, "nobody hears {key}");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    p
}

type Sub = zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>;

/// Everything `sub` got so far.
fn drained(sub: &Sub) -> Vec<String> {
    sub.drain()
        .map(|s| {
            format!(
                "{} {:?} {}",
                s.key_expr(),
                s.kind(),
                s.payload().try_to_string().unwrap_or_default()
            )
        })
        .collect()
}

/// The next sample of `sub`, within a bound.
async fn next(sub: &Sub, what: &str) -> String {
    let s = tokio::time::timeout(Duration::from_secs(10), sub.recv_async())
        .await
        .unwrap_or_else(|_| panic!("{what} never arrived"))
        .unwrap();
    format!(
        "{} {:?} {}",
        s.key_expr(),
        s.kind(),
        s.payload().try_to_string().unwrap_or_default()
    )
}

/// One path to the arm through the shipped router: the bridge's user `ros2` (any ROS 2 node that
/// logs in as it) may neither command the ros2_control arm nor feed the driver joint states, not
/// even through a put on a wildcard; only the arm driver commands it and only the ros2_control node
/// (`ros2-control`) puts its joint states, and each of those arrives (so a refusal is visible as
/// one). A second `ros2` client listening on `0/**` shows which puts the router let in at all.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn only_the_arm_driver_commands_the_ros2_arm_and_only_its_controller_reports_its_joints() {
    let bus = hrc_harness::RunBus::secure(
        Path::new(env!("CARGO_BIN_EXE_hrc")),
        "rosacl".parse().unwrap(),
    )
    .unwrap();
    let ros2 = client(&bus, "ros2").await;
    let witness = client(&bus, "ros2").await;
    let driver = client(&bus, "arm-driver").await;
    let control = client(&bus, "ros2-control").await;
    let seen = witness.declare_subscriber("0/**").await.unwrap();
    let commands = control
        .declare_subscriber("0/forward_position_controller/commands/**")
        .await
        .unwrap();
    let joint_states = driver
        .declare_subscriber("0/joint_states/**")
        .await
        .unwrap();
    let driver_commands = heard_publisher(&driver, COMMANDS).await;
    let control_states = heard_publisher(&control, JOINT_STATES).await;
    let marker = heard_publisher(&ros2, "0/hrc/marker").await;

    // `ros2`: the arm's keys, a delete, and wildcards that cover them, then a marker.
    for key in [COMMANDS, JOINT_STATES] {
        ros2.put(key, "ros2").await.unwrap();
        ros2.delete(key).await.unwrap();
    }
    for key in ["0/**", "0/*/commands/**", "0/joint_states/**"] {
        ros2.put(key, "ros2 wildcard").await.unwrap();
    }
    marker.put("marker").await.unwrap();
    let mut let_in = vec![];
    loop {
        let got = next(&seen, "the marker").await;
        if got.starts_with("0/hrc/marker") {
            break;
        }
        let_in.push(got);
    }
    // Its puts on the arm's keys never got past the router's door; two wildcards did (a deny covers
    // only the keys it includes), to be stopped on the way out to the arm's two ends.
    assert_eq!(
        let_in,
        [
            "0/** Put ros2 wildcard",
            "0/*/commands/** Put ros2 wildcard"
        ],
        "the router let in"
    );

    // Each end may put only its own topic: the controller no commands, the driver no joint states.
    // (Remote only: a session's own subscribers hear its puts without the router.)
    let remote = zenoh::sample::Locality::Remote;
    control
        .put(COMMANDS, "control")
        .allowed_destination(remote)
        .await
        .unwrap();
    driver
        .put(JOINT_STATES, "driver")
        .allowed_destination(remote)
        .await
        .unwrap();
    // The good outcome, sent after all the refused ones: it arrives, first and alone.
    driver_commands.put("arm-driver").await.unwrap();
    control_states.put("ros2-control").await.unwrap();
    assert_eq!(
        next(&commands, "the arm driver's command").await,
        format!("{COMMANDS} Put arm-driver")
    );
    assert_eq!(
        next(&joint_states, "the controller's joint state").await,
        format!("{JOINT_STATES} Put ros2-control")
    );
    // The witness hears both good ones (and nothing the two ends were refused).
    let mut witnessed = vec![
        next(&seen, "a good put").await,
        next(&seen, "a good put").await,
    ];
    witnessed.sort();
    assert_eq!(
        witnessed,
        [
            format!("{COMMANDS} Put arm-driver"),
            format!("{JOINT_STATES} Put ros2-control")
        ]
    );
    // A last round trip, then nothing else came to anyone.
    marker.put("marker").await.unwrap();
    assert!(
        next(&seen, "the last marker")
            .await
            .starts_with("0/hrc/marker")
    );
    driver_commands.put("again").await.unwrap();
    assert!(next(&commands, "the last command").await.ends_with("again"));
    assert_eq!(drained(&commands), Vec::<String>::new());
    assert_eq!(drained(&joint_states), Vec::<String>::new());
    // The witness hears the last command too (in its own time), and nothing else.
    assert!(
        next(&seen, "the last command, witnessed")
            .await
            .ends_with("again")
    );
    assert_eq!(
        drained(&seen),
        Vec::<String>::new(),
        "the last command only"
    );
    eprintln!(
        "ros2's 4 puts and deletes on the arm's keys and 3 wildcards, the ends' 2 crossed puts: none reached the arm's ends"
    );
}

/// `hrc credentials` writes every password file and the router's dictionary readable by their
/// owner only, in a folder only its owner may enter.
#[test]
fn the_credentials_are_private_to_their_owner() {
    use std::os::unix::fs::PermissionsExt as _;
    let dir = std::env::temp_dir().join(format!("hrc-cred-modes-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    make_credentials(&dir);
    let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode(&dir), 0o700);
    let mut files = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        assert_eq!(mode(&path), 0o600, "{}", path.display());
        files += 1;
    }
    // Every user's password, and the dictionary.
    assert_eq!(files, hrc_node::credentials::USERS.len() + 1);
    let _ = std::fs::remove_dir_all(&dir);
}
