//! The cell as ROS 2 sees it, with no ROS install: `hrc-ros2` and the arm driver's ROS 2 backend,
//! checked by peers in Python (`tests/python/ros2_peer.py`) that speak rmw_zenoh's keys through
//! PyPI eclipse-zenoh and read and write messages with PyPI rosbags, whose CDR and RIHS01 hashes are
//! computed from the ROS 2 Jazzy message definitions, not from ours.

use hrc_core::Vec3;
use hrc_harness::{Proc, RunBus};
use hrc_msgs::Keys;
use hrc_msgs::msg::{
    ArmMode, BeliefMsg, EStopAction, EStopMsg, Fault, RobotState, TaskEvent, TaskEventMsg,
};
use hrc_node::CommonArgs;
use hrc_node::session::zenoh_config;
use hrc_node::wire::decode;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use crate::support::HRC;
const PYTHON_PACKAGES: [&str; 3] = ["rosbags==0.11.0", "eclipse-zenoh==1.10.2", "xxhash==3.6.0"];
const PEER: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/python/ros2_peer.py");
const SCENE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/gift-wrapping.toml");

fn python() -> PathBuf {
    crate::support::python("pyvenv-ros2", &PYTHON_PACKAGES)
}

/// The binaries of the cell beside `hrc`, built if missing.
fn bins() -> PathBuf {
    let all = [
        "hrc-perception",
        "hrc-intent",
        "hrc-planner",
        "hrc-arm-driver",
        "hrc-ros2",
    ];
    crate::support::bins(&all)
}

fn log(name: &str) -> std::fs::File {
    std::fs::File::create(
        std::env::temp_dir().join(format!("hrc-ros2-test-{}-{name}.log", std::process::id())),
    )
    .unwrap()
}

/// The bridge on `bus`, its summary going to `out` when it stops.
fn bridge(bus: &RunBus, out: &Path) -> Proc {
    Proc::start(
        Command::new(bins().join("hrc-ros2"))
            .args(bus.service_args("ros2"))
            .env("RUST_LOG", "warn")
            .stdout(std::fs::File::create(out).unwrap())
            .stderr(log("bridge")),
    )
    .unwrap()
}

async fn watch(bus: &RunBus) -> zenoh::Session {
    let mut me = CommonArgs::local(bus.cell.clone());
    me.mode = Some("client".into());
    me.connect = vec![bus.endpoint.clone()];
    me.cfg = vec!["connect/timeout_ms:-1".into()];
    zenoh::open(zenoh_config(&me).unwrap()).await.unwrap()
}

async fn wait_alive(session: &zenoh::Session, keys: &Keys, services: &[hrc_msgs::Service]) {
    let deadline = Instant::now() + hrc_harness::READY_WITHIN;
    loop {
        let up = hrc_node::session::alive_services(session, keys, Duration::from_millis(300))
            .await
            .unwrap();
        if services.iter().all(|s| up.contains(s)) {
            return;
        }
        assert!(Instant::now() < deadline, "only {up:?} came up");
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

fn json_out(out: std::process::Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&out.stdout)))
}

/// A live trial (`hrc run --listen`) through the bridge: ROS 2 graph tools would find its node and
/// four publishers by their tokens; rosbags agrees with every key's type hash and decodes every
/// sample; every attachment is rmw_zenoh's, with the GID of its token and rising numbers.
#[test]
fn the_bridge_is_a_ros2_node_whose_topics_rosbags_reads() {
    let _alone = crate::support::alone();
    let py = python();
    let port = hrc_harness::free_port().unwrap();
    let ep = format!("tcp/127.0.0.1:{port}");
    let _cell = Proc::start(
        Command::new(HRC)
            .args([
                "run",
                "--algorithm",
                "hindsight",
                "--speed",
                "2",
                "--listen",
                &ep,
            ])
            .env("RUST_LOG", "warn")
            .stdout(Stdio::null())
            .stderr(log("run")),
    )
    .unwrap();
    std::thread::sleep(Duration::from_millis(500));
    let out = std::env::temp_dir().join(format!("hrc-ros2-{}-bridge1.json", std::process::id()));
    let mut b = Proc::start(
        Command::new(bins().join("hrc-ros2"))
            .args(["--mode", "client", "--connect", &ep, "--cell", "cell1"])
            .args(["--cfg", "connect/timeout_ms:-1"])
            .env("RUST_LOG", "warn")
            .stdout(std::fs::File::create(&out).unwrap())
            .stderr(log("bridge1")),
    )
    .unwrap();
    let g = json_out(
        Command::new(&py)
            .args([
                PEER,
                "graph",
                &ep,
                "--seconds",
                "8",
                "--min-publishers",
                "4",
            ])
            .output()
            .unwrap(),
    );
    b.interrupt(Duration::from_secs(5)).unwrap();
    let nodes = g["nodes"].as_array().unwrap();
    assert!(
        nodes
            .iter()
            .any(|n| n["namespace"] == "/hrc" && n["name"] == "hrc_bridge"),
        "{nodes:?}"
    );
    let publishers = g["publishers"].as_array().unwrap();
    let want = [
        ("/hrc/wam/joint_states", "sensor_msgs/msg/JointState"),
        ("/hrc/h1/hand", "geometry_msgs/msg/PointStamped"),
        ("/hrc/h1/belief", "sensor_msgs/msg/JointState"),
        ("/hrc/task_events", "std_msgs/msg/String"),
    ];
    for (topic, ty) in want {
        let p = publishers
            .iter()
            .find(|p| p["topic"] == topic)
            .unwrap_or_else(|| panic!("no publisher of {topic} among {publishers:?}"));
        assert_eq!(p["type"], ty, "{p}");
        assert_eq!(p["hash_ok"], true, "rosbags disagrees with {p}");
        let t = &g["topics"][topic];
        let n = t["count"].as_u64().unwrap();
        assert!(n >= 1, "nothing on {topic}: {t}");
        assert_eq!(t["decoded"].as_u64(), Some(n), "{topic}: {t}");
        for check in ["seq_increasing", "gid_ok", "attachments_ok"] {
            assert_eq!(t[check], true, "{topic}: {check} in {t}");
        }
    }
    let js = &g["topics"]["/hrc/wam/joint_states"]["last"];
    assert_eq!(js["name"].as_array().unwrap().len(), 7, "{js}");
    assert_eq!(js["position"].as_array().unwrap().len(), 7, "{js}");
    let belief = &g["topics"]["/hrc/h1/belief"]["last"];
    let total: f64 = belief["position"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p.as_f64().unwrap())
        .sum();
    assert!((total - 1.0).abs() < 1e-6, "{belief}");
    assert!(
        belief["name"]
            .as_array()
            .unwrap()
            .iter()
            .all(|n| n.as_str().unwrap().starts_with("box")),
        "{belief}"
    );
    assert_eq!(belief["header"]["frame_id"], "h1");
    let event = g["topics"]["/hrc/task_events"]["last"]["data"]
        .as_str()
        .unwrap();
    let event: serde_json::Value = serde_json::from_str(event).unwrap();
    assert!(
        event["body"]["event"].is_object() || event["body"]["event"].is_string(),
        "{event}"
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(summary["malformed"], 0, "{summary}");
    eprintln!(
        "graph: {} nodes, {} publishers; samples {}",
        nodes.len(),
        publishers.len(),
        want.map(|(t, _)| format!("{t} {}", g["topics"][t]["count"]))
            .join(", ")
    );
}

/// The same track as a ROS 2 tracker's PointStamped (h1, through the bridge) and through
/// `hrc-perception --source replay` (h2) gives the same beliefs, sample by sample; and a sample of
/// every kind of bad input before it (truncated CDR, another type hash, NaN in a PointStamped and in
/// a PoseStamped, no attachment, a short one, a repeated and an older sequence number, another
/// frame) is counted, and nothing else.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[allow(clippy::await_holding_lock)]
async fn a_ros2_tracker_gives_the_beliefs_of_the_same_track_replayed() {
    let _alone = crate::support::alone();
    let py = python();
    let bins = bins();
    let bus = RunBus::open(Path::new(HRC), "ros2track".parse().unwrap()).unwrap();
    let keys = Keys::new(&bus.cell);
    let session = watch(&bus).await;
    let beliefs = session.declare_subscriber(keys.beliefs()).await.unwrap();
    let _intent = bus
        .spawn(&bins.join("hrc-intent"), "intent", &["--scene", SCENE])
        .unwrap();
    let out = std::env::temp_dir().join(format!("hrc-ros2-{}-bridge2.json", std::process::id()));
    let mut b = bridge(&bus, &out);
    wait_alive(
        &session,
        &keys,
        &[hrc_msgs::Service::Intent, hrc_msgs::Service::Ros2],
    )
    .await;
    let track = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/reach-box3.csv");
    let tracker = Command::new(&py)
        .args([
            PEER,
            "tracker",
            &bus.endpoint,
            "--track",
            track,
            "--human",
            "h1",
            "--bad",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let _replay = bus
        .spawn(
            &bins.join("hrc-perception"),
            "perception",
            &["--source", "replay", "--track", track, "--human", "h2"],
        )
        .unwrap();
    let sent = json_out(tracker.wait_with_output().unwrap());
    let rows = sent["sent"].as_u64().unwrap() as usize;
    let mut got: std::collections::BTreeMap<String, Vec<Vec<f64>>> = Default::default();
    let deadline = Instant::now() + Duration::from_secs(20);
    let len = |got: &std::collections::BTreeMap<String, Vec<Vec<f64>>>, h: &str| {
        got.get(h).map_or(0, Vec::len)
    };
    while (len(&got, "h1") < rows || len(&got, "h2") < rows) && Instant::now() < deadline {
        if let Ok(Ok(s)) = tokio::time::timeout(Duration::from_secs(1), beliefs.recv_async()).await
        {
            let b = decode::<BeliefMsg>(&s).unwrap().body;
            got.entry(b.human.to_string())
                .or_default()
                .push(b.goals.iter().map(|g| g.p).collect());
        }
    }
    // The task input: `hrc task done` as a console would; intent answers with the event.
    let task = |goal: &str| {
        Command::new(HRC)
            .args([
                "task",
                "done",
                goal,
                "--cell",
                bus.cell.as_str(),
                "--connect",
                &bus.endpoint,
            ])
            .output()
            .unwrap()
    };
    let done = task("box3");
    let said = String::from_utf8_lossy(&done.stdout);
    assert!(
        done.status.success(),
        "{said} {}",
        String::from_utf8_lossy(&done.stderr)
    );
    assert!(said.starts_with("box3: tied by h"), "{said}");
    for refused in ["box3", "box9"] {
        let again = task(refused);
        assert!(
            !again.status.success(),
            "{refused} done twice, or unknown, was taken"
        );
        assert!(String::from_utf8_lossy(&again.stderr).contains("no task event"));
    }
    b.interrupt(Duration::from_secs(5)).unwrap();
    let (ros, replay) = (&got["h1"], &got["h2"]);
    assert_eq!((ros.len(), replay.len()), (rows, rows));
    let worst = ros
        .iter()
        .zip(replay)
        .flat_map(|(a, b)| a.iter().zip(b).map(|(x, y)| (x - y).abs()))
        .fold(0.0, f64::max);
    assert!(worst < 1e-9, "beliefs differ by up to {worst}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    // The track, and one good PointStamped and one good PoseStamped among the bad ones.
    assert_eq!(
        summary["hands_in"].as_u64(),
        Some(rows as u64 + 2),
        "{summary}"
    );
    assert_eq!(summary["hands_in_refused"], sent["bad"], "{summary}");
    eprintln!("{rows} samples each way, beliefs equal to {worst:e}; bridge: {summary}");
}

/// A whole trial with the arm a stand-in ros2_control arm in Python (rosbags' CDR on rmw_zenoh's
/// keys), driven by `hrc-arm-driver --backend ros2` behind the usual limits, watchdog and monitor;
/// bad joint states on its key are counted and survived. Killing the planner stops the arm within
/// the watchdog's bound; joint states that stop fault the driver, which then sends nothing.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[allow(clippy::await_holding_lock)]
async fn a_whole_trial_drives_a_standin_ros2_control_arm() {
    let _alone = crate::support::alone();
    let py = python();
    let bins = bins();
    let bus = RunBus::open(Path::new(HRC), "ros2arm".parse().unwrap()).unwrap();
    let keys = Keys::new(&bus.cell);
    let scene = hrc_scene::Scene::load(Path::new(SCENE)).unwrap();
    let q = hrc_arm::control::rest_posture(&scene.robot.arm, scene.robot.task.home()).unwrap();
    let initial = q
        .iter()
        .map(|v| v.to_string())
        .collect::<Vec<_>>()
        .join(",");
    // The stand-in moves no faster than the arm the driver's limits are of.
    let limits = hrc_arm::wam::VELOCITY_LIMITS
        .map(|v| v.to_string())
        .join(",");
    let speed = 5.0;
    let arm_out = std::env::temp_dir().join(format!("hrc-ros2-{}-arm.json", std::process::id()));
    let mut standin = Proc::start(
        Command::new(&py)
            .args([PEER, "arm", &bus.endpoint, "--initial", &initial, "--bad"])
            .args(["--velocity-limits", &limits])
            .args(["--time-scale", &speed.to_string()])
            .stdout(std::fs::File::create(&arm_out).unwrap())
            .stderr(log("standin")),
    )
    .unwrap();
    let session = watch(&bus).await;
    let events = session
        .declare_subscriber(keys.task_events())
        .await
        .unwrap();
    let states = session
        .declare_subscriber(keys.robot_state(&"wam".parse().unwrap()))
        .with(zenoh::handlers::RingChannel::new(1))
        .await
        .unwrap();
    let driver_log =
        std::env::temp_dir().join(format!("hrc-ros2-test-{}-driver.log", std::process::id()));
    let _driver = Proc::start(
        Command::new(bins.join("hrc-arm-driver"))
            .args(bus.service_args("arm-driver"))
            .args([
                "--scene",
                SCENE,
                "--sim-clock",
                "--backend",
                "ros2",
                "--rate",
                "100",
                "--first-start",
            ])
            .arg("--latch-file")
            .arg(bus.latch_file())
            .env("RUST_LOG", "warn")
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(&driver_log).unwrap()),
    )
    .unwrap();
    let _intent = bus
        .spawn(&bins.join("hrc-intent"), "intent", &["--scene", SCENE])
        .unwrap();
    let mut planner = Some(
        bus.spawn(
            &bins.join("hrc-planner"),
            "planner",
            &["--scene", SCENE, "--algorithm", "hindsight", "--sim-clock"],
        )
        .unwrap(),
    );
    let _perception = bus
        .spawn(
            &bins.join("hrc-perception"),
            "perception",
            &["--scene", SCENE, "--sim-clock"],
        )
        .unwrap();
    let bridge_out =
        std::env::temp_dir().join(format!("hrc-ros2-{}-bridge3.json", std::process::id()));
    let _bridge = bridge(&bus, &bridge_out);
    wait_alive(&session, &keys, &hrc_msgs::Service::ALL).await;
    let _clock = Proc::start(
        Command::new(HRC)
            .args([
                "clock",
                "--speed",
                &speed.to_string(),
                "--cell",
                bus.cell.as_str(),
            ])
            .args(["--connect", &bus.endpoint])
            .stdout(Stdio::null())
            .stderr(log("clock")),
    )
    .unwrap();
    // A real arm's driver holds after it starts until the operator resumes (docs/safety.md); this
    // bus is open, so the test may.
    let resume = hrc_msgs::encode(&hrc_msgs::Envelope {
        seq: 1,
        stamp: 0.0,
        body: EStopMsg {
            action: EStopAction::Resume,
            reason: "ros2 test".into(),
        },
    })
    .unwrap();
    session
        .put(keys.operator(&"wam".parse().unwrap()), resume)
        .await
        .unwrap();

    let (mut stamped, mut tied, mut robot_done) = (0, 0, false);
    let started = Instant::now();
    let mut moved = 0.0f64;
    let mut last_tool: Option<Vec3> = None;
    while !(robot_done && tied == 4) {
        assert!(
            started.elapsed() < Duration::from_secs(150),
            "trial not done after 150 s: {stamped} stamped, {tied} tied"
        );
        tokio::select! {
            s = events.recv_async() => match decode::<TaskEventMsg>(&s.unwrap()).unwrap().body.event {
                TaskEvent::Stamped { .. } => stamped += 1,
                TaskEvent::Tied { .. } => tied += 1,
                TaskEvent::RobotDone => robot_done = true,
                _ => {}
            },
            s = states.recv_async() => {
                let st = decode::<RobotState>(&s.unwrap()).unwrap().body;
                let tool = Vec3::from(st.tool);
                if let Some(prev) = last_tool {
                    moved += (tool - prev).norm();
                }
                last_tool = Some(tool);
            }
        }
    }
    assert_eq!(stamped, 4);
    let trial = started.elapsed();

    // The planner killed: no commands, the watchdog stops the arm the stand-in reports.
    drop(planner.take());
    let gone = Instant::now();
    loop {
        let st = decode::<RobotState>(&states.recv_async().await.unwrap())
            .unwrap()
            .body;
        let still = st.joint_velocities.iter().all(|v| v.abs() < 1e-6);
        if st.mode == ArmMode::Holding && st.fault.as_ref().is_some_and(Fault::is_watchdog) && still
        {
            break;
        }
        assert!(
            gone.elapsed() < Duration::from_secs(2),
            "the stand-in arm still moves 2 s after the planner died: {st:?}"
        );
    }
    let stopped = gone.elapsed();

    // The stand-in's joint states stop: the driver faults, says why, and sends nothing more.
    let kill = |sig: &str, pid: u32| {
        assert!(
            Command::new("kill")
                .args([sig, &pid.to_string()])
                .status()
                .unwrap()
                .success()
        )
    };
    kill("-USR1", standin.pid());
    let silent = Instant::now();
    let fault = loop {
        let st = decode::<RobotState>(&states.recv_async().await.unwrap())
            .unwrap()
            .body;
        if st.mode == ArmMode::Fault {
            break st.fault;
        }
        assert!(
            silent.elapsed() < Duration::from_secs(2),
            "no fault 2 s after the joint states stopped: {st:?}"
        );
    };
    let faulted = silent.elapsed();
    assert!(
        matches!(&fault, Some(Fault::Arm { reason }) if reason.contains("stale")),
        "{fault:?}"
    );
    tokio::time::sleep(Duration::from_millis(500)).await;
    kill("-TERM", standin.pid());
    standin.wait(Duration::from_secs(5)).unwrap();
    let got: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&arm_out).unwrap()).unwrap();
    let last_after = got["last_after_silence_s"].as_f64().unwrap_or(0.0);
    // The driver's staleness bound (0.1 s) and one tick of its loop, on a loaded machine.
    assert!(
        last_after < 0.25,
        "commands went on {last_after} s into the silence: {got}"
    );
    assert_eq!(got["bad_commands"], 0, "{got}");
    let log = std::fs::read_to_string(&driver_log).unwrap();
    assert!(log.contains("rejected ROS 2 joint state"), "{log}");
    eprintln!(
        "trial through the ROS 2 arm in {:.1} s wall (tool moved {moved:.2} m), {} commands; \
         stopped {:.0} ms after the planner died; fault shown {:.0} ms after the joint states stopped \
         ({fault:?}); last command {:.0} ms into the silence",
        trial.as_secs_f64(),
        got["commands"],
        stopped.as_secs_f64() * 1e3,
        faulted.as_secs_f64() * 1e3,
        last_after * 1e3
    );
}

/// A stock ROS 2 node on the cell's router: a zenoh session built from rmw_zenoh's default session
/// settings (`deploy/ros2/rmw_zenoh_session.json5`) with the `ros2` user's password, as
/// `ZENOH_CONFIG_OVERRIDE` would give it, through the shipped router and its access control. It
/// sees the bridge's node and publishers by their `@ros2_lv` tokens, the bridge's subscription to
/// the tracker's topic of every configured person before any hand was sent there, and receives and
/// decodes the bridge's samples. The same session without the password reaches no router and sees
/// and hears nothing.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[allow(clippy::await_holding_lock)]
async fn a_stock_ros2_node_logs_in_to_the_cells_router_and_sees_the_bridge() {
    let _alone = crate::support::alone();
    let py = python();
    let bus = RunBus::secure(Path::new(HRC), "cell1".parse().unwrap()).unwrap();
    let out = std::env::temp_dir().join(format!("hrc-ros2-{}-node.json", std::process::id()));
    let mut b = Proc::start(
        Command::new(bins().join("hrc-ros2"))
            .args(bus.service_args("ros2"))
            .env("RUST_LOG", "warn")
            .stdout(std::fs::File::create(&out).unwrap())
            .stderr(log("bridge-node")),
    )
    .unwrap();
    // Perception's hands, which the bridge publishes as /hrc/h1/hand.
    let perception = {
        let mut me = CommonArgs::local(bus.cell.clone());
        me.mode = Some("client".into());
        me.connect = vec![bus.endpoint.clone()];
        me.cfg = vec!["connect/timeout_ms:-1".into()];
        let (user, file) = bus.credentials("perception").unwrap();
        me.credentials.user = Some(user);
        me.credentials.password_file = Some(file);
        zenoh::open(zenoh_config(&me).unwrap()).await.unwrap()
    };
    let keys = Keys::new(&bus.cell);
    let hand_key = keys.hand(&hrc_msgs::HumanId::numbered(1));
    let feeding = tokio::spawn(async move {
        for seq in 1..=1500u64 {
            let env = hrc_msgs::Envelope {
                seq,
                stamp: hrc_node::clock::unix_now(),
                body: hrc_msgs::msg::HandSample {
                    position: [0.5, 0.1, 0.05],
                    confidence: 1.0,
                },
            };
            let bytes = hrc_msgs::encode(&env).unwrap();
            perception.put(&hand_key, bytes).await.unwrap();
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    });
    let config = Path::new(env!("CARGO_MANIFEST_DIR")).join("deploy/ros2/rmw_zenoh_session.json5");
    let node = |password: Option<&Path>, seconds: &str| {
        let mut cmd = Command::new(&py);
        cmd.args([PEER, "node", &bus.endpoint, "--seconds", seconds])
            .args(["--expect-publisher", "/hrc/h1/hand"])
            .args(["--expect-subscription", "/hrc/tracker/h1/hand"])
            .arg("--config")
            .arg(&config);
        if let Some(p) = password {
            cmd.arg("--password-file").arg(p);
        }
        json_out(cmd.output().unwrap())
    };
    let (_, password) = bus.credentials("ros2").unwrap();
    let seen = node(Some(&password), "15");
    let refused = node(None, "4");
    feeding.abort();
    b.interrupt(Duration::from_secs(5)).unwrap();
    eprintln!("a ROS 2 node with the password: {seen}\nwithout: {refused}");
    assert_eq!(seen["routers"].as_array().unwrap().len(), 1, "{seen}");
    assert!(
        seen["nodes"]
            .as_array()
            .unwrap()
            .iter()
            .any(|n| n == "/hrc/hrc_bridge"),
        "{seen}"
    );
    let has = |what: &str, topic: &str| {
        seen[what]
            .as_array()
            .unwrap()
            .iter()
            .any(|p| p["topic"] == topic)
    };
    assert!(has("subscriptions", "/hrc/tracker/h1/hand"), "{seen}");
    assert!(has("publishers", "/hrc/h1/hand"), "{seen}");
    let hand = &seen["topics"]["/hrc/h1/hand"];
    assert!(hand["count"].as_u64().unwrap_or(0) > 10, "{hand}");
    assert_eq!(hand["decoded"], hand["count"], "{hand}");
    assert_eq!(hand["attachments_ok"], true, "{hand}");
    assert_eq!(refused["routers"], serde_json::json!([]), "{refused}");
    assert_eq!(refused["nodes"], serde_json::json!([]), "{refused}");
    assert_eq!(refused["topics"], serde_json::json!({}), "{refused}");
}
