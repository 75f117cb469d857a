//! The stack as a lab runs it: `hrc router`, the four service binaries and `hrc clock`, each its own
//! OS process, clients of the router on loopback TCP, on a 5× simulation clock. This test watches
//! from its own zenoh session. It checks a full hindsight trial (every box stamped and tied, no hand
//! sample within 8 cm of the tool, a belief queried mid-trial is a distribution over the open boxes)
//! and the faults: intent killed mid-trial holds the arm, and after intent restarts the trial
//! completes; the planner killed lets the arm driver's watchdog stop the arm.

use hrc_core::Vec3;
use hrc_harness::{Proc, SERVICES};
use hrc_msgs::Keys;
use hrc_msgs::msg::{ArmMode, BeliefMsg, Fault, HandSample, RobotState, TaskEvent, TaskEventMsg};
use hrc_node::CommonArgs;
use hrc_node::session::zenoh_config;
use hrc_node::wire::decode;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// The service binaries live beside `hrc` in the target directory; built if they are not there.
fn service_bin(name: &str) -> PathBuf {
    all_services_built().join(name)
}

/// Every service binary beside `hrc` (for the commands that start them themselves): their folder.
fn all_services_built() -> PathBuf {
    crate::support::bins(&SERVICES)
}

/// `hrc ARGS`, which must succeed; the JSON object it prints.
fn hrc_json(args: &[&str]) -> serde_json::Value {
    let out = Command::new(env!("CARGO_BIN_EXE_hrc"))
        .args(args)
        .env("RUST_LOG", "error")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "hrc {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

fn spawn(program: PathBuf, args: &[&str], log: &str) -> Proc {
    let log = std::fs::File::create(
        std::env::temp_dir().join(format!("hrc-stack-{}-{log}.log", std::process::id())),
    )
    .unwrap();
    Proc::start(
        Command::new(program)
            .args(args)
            .stdout(Stdio::null())
            .stderr(log),
    )
    .unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
// The guard only keeps the other test out; nothing else takes it, so holding it across awaits is fine.
#[allow(clippy::await_holding_lock)]
async fn separate_processes_through_a_router_with_faults() {
    let _alone = crate::support::alone();
    let port = 30_000 + std::process::id() % 10_000;
    let ep = format!("tcp/127.0.0.1:{port}");
    let cell = "stack";
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/gift-wrapping.toml");
    let bus = [
        "--mode",
        "client",
        "--connect",
        ep.as_str(),
        "--cell",
        cell,
        "--cfg",
        "connect/timeout_ms:-1",
    ];
    let with = |extra: &[&str]| -> Vec<String> {
        bus.iter().chain(extra).map(|s| s.to_string()).collect()
    };
    let svc = |name: &str, extra: &[&str], log: &str| {
        let args = with(extra);
        spawn(
            service_bin(name),
            &args.iter().map(String::as_str).collect::<Vec<_>>(),
            log,
        )
    };

    let _router = spawn(
        PathBuf::from(env!("CARGO_BIN_EXE_hrc")),
        &["router", "--listen", &ep],
        "router",
    );
    let latch = fresh_latch_file("stack");
    let _driver = svc(
        "hrc-arm-driver",
        &[
            "--sim-clock",
            "--start-resumed",
            "--first-start",
            "--latch-file",
            &latch,
        ],
        "driver",
    );
    let mut intent = Some(svc("hrc-intent", &["--scene", scene], "intent"));
    let mut planner = Some(svc(
        "hrc-planner",
        &["--scene", scene, "--algorithm", "hindsight", "--sim-clock"],
        "planner",
    ));
    let _perception = svc(
        "hrc-perception",
        &["--scene", scene, "--sim-clock"],
        "perception",
    );

    // Watch from our own session.
    let mut me = CommonArgs::local(cell.parse().unwrap());
    me.mode = Some("client".into());
    me.connect = vec![ep.clone()];
    me.cfg = vec!["connect/timeout_ms:-1".into()];
    let session = zenoh::open(zenoh_config(&me).unwrap()).await.unwrap();
    let keys = Keys::new(&cell.parse().unwrap());
    let alive_services = || async {
        hrc_node::session::alive_services(&session, &keys, Duration::from_millis(500))
            .await
            .unwrap()
    };
    let deadline = Instant::now() + Duration::from_secs(60);
    while alive_services().await.len() < 4 {
        assert!(
            Instant::now() < deadline,
            "services did not come up: {:?}",
            alive_services().await
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    let events = session
        .declare_subscriber(keys.task_events())
        .await
        .unwrap();
    let states = session
        .declare_subscriber(keys.robot_state(&"wam".parse().unwrap()))
        .with(zenoh::handlers::RingChannel::new(1))
        .await
        .unwrap();
    let hands = session
        .declare_subscriber(keys.hands())
        .with(zenoh::handlers::RingChannel::new(4))
        .await
        .unwrap();
    let _clock = spawn(
        PathBuf::from(env!("CARGO_BIN_EXE_hrc")),
        &["clock", "--speed", "5", "--cell", cell, "--connect", &ep],
        "clock",
    );

    let (mut tied, mut stamped, mut robot_done) = (0usize, 0usize, false);
    let mut tool: Option<Vec3> = None;
    let mut hand: Option<Vec3> = None;
    let mut min_distance = f64::INFINITY;
    let mut belief_checked = false;
    let mut hold_after_intent_killed: Option<Duration> = None;
    let mut killed_at: Option<Instant> = None;
    let started = Instant::now();
    while !(robot_done && tied == 4) {
        assert!(
            started.elapsed() < Duration::from_secs(120),
            "trial not done after 120 s: {stamped} stamped, {tied} tied"
        );
        tokio::select! {
            s = events.recv_async() => {
                let env = decode::<TaskEventMsg>(&s.unwrap()).unwrap();
                match env.body.event {
                    TaskEvent::Stamped { .. } => stamped += 1,
                    TaskEvent::Tied { .. } => tied += 1,
                    TaskEvent::RobotDone => robot_done = true,
                    _ => {}
                }
            }
            s = states.recv_async() => {
                let st: RobotState = decode::<RobotState>(&s.unwrap()).unwrap().body;
                tool = Some(Vec3::from(st.tool));
                if let (Some(at), None) = (killed_at, hold_after_intent_killed)
                    && st.mode == ArmMode::Holding
                    && Vec3::from(st.tool_velocity).norm() < 1e-9
                {
                    hold_after_intent_killed = Some(at.elapsed());
                    // Bring intent back: the trial must still complete.
                    intent = Some(svc("hrc-intent", &["--scene", scene], "intent2"));
                }
            }
            s = hands.recv_async() => {
                hand = Some(Vec3::from(decode::<HandSample>(&s.unwrap()).unwrap().body.position));
            }
        }
        if let (Some(t), Some(h)) = (tool, hand) {
            min_distance = min_distance.min((t - h).norm());
        }
        // Mid-trial, after the first stamp: a belief from the test process.
        if stamped >= 1 && !belief_checked {
            let replies = session
                .get(keys.belief(&"h1".parse().unwrap()))
                .timeout(Duration::from_secs(2))
                .await
                .unwrap();
            let reply = replies.recv_async().await.expect("intent answers");
            let b = hrc_msgs::decode::<BeliefMsg>(&reply.result().unwrap().payload().to_bytes())
                .unwrap()
                .body;
            let total: f64 = b.goals.iter().map(|g| g.p).sum();
            assert!(
                (total - 1.0).abs() < 1e-9 && b.goals.len() == 4 - tied,
                "{b:?} with {tied} tied"
            );
            belief_checked = true;
        }
        // After the second stamp: kill intent.
        if stamped >= 2 && killed_at.is_none() {
            drop(intent.take());
            killed_at = Some(Instant::now());
        }
    }
    assert!(belief_checked);
    let hold = hold_after_intent_killed.expect("the arm was held after intent was killed");
    assert!(hold < Duration::from_secs(5), "held only after {hold:?}");
    assert!(
        min_distance > 0.08,
        "a hand sample came within {min_distance:.3} m of the tool"
    );
    assert_eq!((stamped, tied), (4, 4));

    // Kill the planner: no more commands, the driver's watchdog stops and holds the arm.
    drop(planner.take());
    let gone = Instant::now();
    loop {
        let st = decode::<RobotState>(&states.recv_async().await.unwrap())
            .unwrap()
            .body;
        if st.mode == ArmMode::Holding && st.fault.as_ref().is_some_and(Fault::is_watchdog) {
            break;
        }
        assert!(
            gone.elapsed() < Duration::from_secs(5),
            "arm not stopped 5 s after the planner died: {st:?}"
        );
    }
    eprintln!(
        "trial done in {:.1} s wall; held {:.0} ms after intent was killed; watchdog stop {:.0} ms after the planner was killed; closest hand sample {:.3} m",
        started.elapsed().as_secs_f64(),
        hold.as_secs_f64() * 1e3,
        gone.elapsed().as_secs_f64() * 1e3,
        min_distance
    );
}

/// `hrc bench latency` with the services beside `hrc`: every sample in the window becomes a command
/// that names it, through both chains, and the JSON has the documented keys.
#[test]
fn bench_latency_measures_both_chains_and_loses_little() {
    let _alone = crate::support::alone();
    all_services_built();
    let v = hrc_json(&[
        "bench",
        "latency",
        "--rate",
        "100",
        "--seconds",
        "2",
        "--secure",
        "--json",
    ]);
    for key in [
        "rate_hz",
        "samples",
        "p50_us",
        "p99_us",
        "max_us",
        "raw_p50_us",
        "raw_p99_us",
        "ratio_p50",
        "ratio_p99",
        "lost",
        "secure_p50_us",
        "secure_p99_us",
        "secure_ratio_p50",
        "to_belief_p50_us",
        "belief_to_command_p50_us",
        "raw_to_belief_p50_us",
        "raw_belief_to_command_p50_us",
    ] {
        assert!(v[key].is_number(), "{key} missing in {v}");
    }
    // Each hop is seen at both its ends (a probe that missed the middle key gives null), and the
    // two together make about the whole chain.
    for (first, second, whole) in [
        ("to_belief_p50_us", "belief_to_command_p50_us", "p50_us"),
        (
            "raw_to_belief_p50_us",
            "raw_belief_to_command_p50_us",
            "raw_p50_us",
        ),
    ] {
        let (a, b, w) = (
            v[first].as_f64().unwrap(),
            v[second].as_f64().unwrap(),
            v[whole].as_f64().unwrap(),
        );
        assert!(
            a > 0.0 && b > 0.0 && (0.5 * w..=2.0 * w).contains(&(a + b)),
            "{v}"
        );
    }
    // 2 s at 100 Hz: about 200 samples each. Every stream is latest-value (dropped rather than
    // queued), so a machine busy with other tests may lose a few; an idle one loses none.
    let n = |k: &str| v[k].as_u64().unwrap();
    assert!(n("samples") >= 150 && n("raw_samples") >= 150, "{v}");
    assert!(n("secure_samples") >= 150, "{v}");
    assert!(n("secure_lost") * 20 <= n("secure_samples"), "{v}");
    assert!(n("lost") * 20 <= n("samples"), "{v}");
    assert!(n("raw_lost") * 20 <= n("raw_samples"), "{v}");
    let (p50, p99, max) = (
        v["p50_us"].as_f64().unwrap(),
        v["p99_us"].as_f64().unwrap(),
        v["max_us"].as_f64().unwrap(),
    );
    assert!(0.0 < p50 && p50 <= p99 && p99 <= max, "{v}");
}

/// `hrc soak`, small and short: several people through the services and an access-controlled
/// router, every sample answered by a belief, every tick by a command, and the JSON keys documented.
#[test]
fn soak_runs_several_people_through_the_secure_stack_and_reports() {
    let _alone = crate::support::alone();
    all_services_built();
    let v = hrc_json(&[
        "soak",
        "--humans",
        "3",
        "--goals",
        "16",
        "--seconds",
        "2",
        "--history",
        "1",
        "--json",
    ]);
    let n = |k: &str| {
        v[k].as_u64()
            .unwrap_or_else(|| panic!("{k} missing in {v}"))
    };
    // 3 people × 2 s × 100 Hz.
    assert!((500..=700).contains(&n("hand_samples")), "{v}");
    assert!(n("lost_samples") * 20 <= n("hand_samples"), "{v}");
    assert!(n("ticks") >= 150, "{v}");
    assert!(n("ticks_without_command") * 20 <= n("ticks"), "{v}");
    for key in [
        "belief_p50_us",
        "belief_p99_us",
        "command_p50_us",
        "commands_per_s",
    ] {
        assert!(v[key].as_f64().is_some_and(|x| x > 0.0), "{key} in {v}");
    }
    for process in ["router", "perception", "intent", "planner", "arm-driver"] {
        let rss = &v["rss"][process];
        assert!(
            rss["start_mib"].as_f64().is_some_and(|m| m > 1.0)
                && rss["end_mib"].as_f64().is_some_and(|m| m > 1.0),
            "{process}: {v}"
        );
    }
}

/// A cell with no simulated ties on the bus (`--silent-ties`: the people tie their boxes and say
/// nothing, as in a real cell) and intent's completion detector on (`scenes/live-ties.toml`): the
/// trial still completes, every tie known from the hand track alone.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[allow(clippy::await_holding_lock)]
async fn the_completion_detector_ends_a_trial_in_place_of_the_simulated_ties() {
    let _alone = crate::support::alone();
    let bus = hrc_harness::RunBus::open(
        Path::new(env!("CARGO_BIN_EXE_hrc")),
        "ties".parse().unwrap(),
    )
    .unwrap();
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/live-ties.toml");
    let svc = |name: &str, extra: &[&str]| {
        let mut a = bus.service_args(name.trim_start_matches("hrc-"));
        a.extend(extra.iter().map(|s| s.to_string()));
        let a: Vec<&str> = a.iter().map(String::as_str).collect();
        spawn(service_bin(name), &a, &format!("ties-{name}"))
    };
    let latch = fresh_latch_file("ties");
    let _driver = svc(
        "hrc-arm-driver",
        &[
            "--sim-clock",
            "--scene",
            scene,
            "--start-resumed",
            "--first-start",
            "--latch-file",
            &latch,
        ],
    );
    let _intent = svc("hrc-intent", &["--scene", scene]);
    let _planner = svc(
        "hrc-planner",
        &["--scene", scene, "--algorithm", "hindsight", "--sim-clock"],
    );
    let _perception = svc(
        "hrc-perception",
        &["--scene", scene, "--sim-clock", "--silent-ties"],
    );
    let mut me = CommonArgs::local(bus.cell.clone());
    me.mode = Some("client".into());
    me.connect = vec![bus.endpoint.clone()];
    me.cfg = vec!["connect/timeout_ms:-1".into()];
    let session = zenoh::open(zenoh_config(&me).unwrap()).await.unwrap();
    let keys = Keys::new(&bus.cell);
    let deadline = Instant::now() + Duration::from_secs(60);
    while hrc_node::session::alive_services(&session, &keys, Duration::from_millis(500))
        .await
        .unwrap()
        .len()
        < 4
    {
        assert!(Instant::now() < deadline, "services did not come up");
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    let events = session
        .declare_subscriber(keys.task_events())
        .await
        .unwrap();
    let _clock = spawn(
        PathBuf::from(env!("CARGO_BIN_EXE_hrc")),
        &[
            "clock",
            "--speed",
            "5",
            "--cell",
            bus.cell.as_str(),
            "--connect",
            &bus.endpoint,
        ],
        "ties-clock",
    );
    let started = Instant::now();
    let (mut tied, mut stamped) = (vec![], 0);
    loop {
        assert!(
            started.elapsed() < Duration::from_secs(150),
            "trial not done after 150 s: {stamped} stamped, tied {tied:?}"
        );
        let Ok(Ok(s)) = tokio::time::timeout(Duration::from_secs(1), events.recv_async()).await
        else {
            continue;
        };
        let env = decode::<TaskEventMsg>(&s).unwrap();
        match env.body.event {
            TaskEvent::Tied { goal, .. } => tied.push((goal.to_string(), env.stamp)),
            TaskEvent::Stamped { .. } => stamped += 1,
            TaskEvent::TrialEnded { completed } => {
                assert!(completed);
                break;
            }
            _ => {}
        }
    }
    assert_eq!(stamped, 4);
    let mut goals: Vec<&str> = tied.iter().map(|(g, _)| g.as_str()).collect();
    goals.sort_unstable();
    assert_eq!(goals, ["box1", "box2", "box3", "box4"], "{tied:?}");
    eprintln!(
        "trial ended on detected ties in {:.1} s wall: {tied:?}",
        started.elapsed().as_secs_f64()
    );
}

/// A latch file no earlier run left behind, for a simulated arm's driver.
fn fresh_latch_file(name: &str) -> String {
    let path = std::env::temp_dir().join(format!("hrc-{name}-latch-{}.json", std::process::id()));
    let _ = std::fs::remove_file(&path);
    path.display().to_string()
}
