//! The arm driver on a real zenoh bus: commands in, state out, the watchdog, and bad input. Each
//! scenario runs twice: on one in-process session, and across a router with the cell's access control
//! (`deploy/zenoh/router.json5`), the driver, the planner and the observer each their own
//! authenticated client. There, clients without the right to command the arm try to.

use hrc_arm::backend::SimWam;
use hrc_arm::control::ArmConfig;
use hrc_arm::driver::{Driver, DriverConfig, Latch};
use hrc_arm::ssm::SsmConfig;
use hrc_arm_driver::latch::LatchFile;
use hrc_arm_driver::{Counters, run};
use hrc_core::Vec3;
use hrc_msgs::msg::{ArmAction, ArmCommand, ArmMode, EStopAction, EStopMsg, Fault, RobotState};
use hrc_msgs::{ArmId, Envelope, Service};
use hrc_node::testing::TestBus;
use hrc_node::wire::{Publisher, Qos, decode};
use hrc_node::{Clock, Node};
use std::sync::Arc;
use std::time::{Duration, Instant};

fn sim_wam() -> SimWam {
    SimWam::at_home(&ArmConfig::default(), Vec3::new(0.3, 0.0, 0.05)).unwrap()
}

/// The driver's defaults without speed and separation monitoring.
fn no_ssm() -> DriverConfig {
    DriverConfig {
        ssm: SsmConfig {
            enabled: false,
            ..SsmConfig::default()
        },
        ..DriverConfig::default()
    }
}

type Driven = tokio::task::JoinHandle<Result<(), hrc_node::NodeError>>;

/// The driver service on `node`, until the sender is used (or dropped).
fn drive(
    node: Node,
    arm: &ArmId,
    driver: Driver<SimWam>,
    clock: &Clock,
    counters: &Arc<Counters>,
    latch: Option<LatchFile>,
) -> (tokio::sync::oneshot::Sender<()>, Driven) {
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let (arm, clock, counters) = (arm.clone(), clock.clone(), counters.clone());
    let task = tokio::spawn(async move {
        run(&node, &arm, driver, clock, counters, latch, async {
            let _ = stop_rx.await;
        })
        .await
    });
    (stop_tx, task)
}

/// The next robot state; the subscriber keeps only the latest (a ring channel), so this is fresh.
async fn next_state(
    sub: &zenoh::pubsub::Subscriber<zenoh::handlers::RingChannelHandler<zenoh::sample::Sample>>,
) -> RobotState {
    let sample = tokio::time::timeout(Duration::from_secs(5), sub.recv_async())
        .await
        .expect("robot state within 5 s")
        .expect("subscriber open");
    decode::<RobotState>(&sample)
        .expect("valid robot state")
        .body
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn follows_commands_stops_when_they_stop_and_survives_bad_input() {
    commands_and_bad_input(TestBus::local(&"drv-test".parse().unwrap()).await).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn with_access_control_only_the_planner_moves_the_arm_and_bad_input_is_still_survived() {
    commands_and_bad_input(TestBus::secure(&"drv-acl".parse().unwrap()).await).await;
}

async fn commands_and_bad_input(bus: TestBus) {
    let args = bus.args();
    let node = Node::on(bus.session("arm-driver").await, &args, Service::ArmDriver)
        .await
        .unwrap();
    let (session, planner) = (bus.session("observer").await, bus.session("planner").await);
    let keys = node.keys.clone();
    let arm: ArmId = "wam".parse().unwrap();
    let clock = Clock::wall();
    let counters = Arc::new(Counters::default());
    // Speed and separation monitoring is off: these tests are about commands (ssm.rs tests it).
    let driver = Driver::new(sim_wam(), ArmConfig::default(), no_ssm());

    let states = session
        .declare_subscriber(keys.robot_state(&arm))
        .with(zenoh::handlers::RingChannel::new(1))
        .await
        .unwrap();
    let (stop_tx, task) = drive(node, &arm, driver, &clock, &counters, None);
    let start = next_state(&states).await;
    assert_eq!(start.mode, ArmMode::Holding);
    // It announced itself.
    let alive = session
        .liveliness()
        .get(keys.alive_service(Service::ArmDriver))
        .timeout(Duration::from_secs(2))
        .await
        .unwrap();
    assert!(
        alive.recv_async().await.is_ok_and(|r| r.result().is_ok()),
        "the arm driver's liveliness token"
    );

    // With access control, clients without the right try first: the observer, and perception (which
    // may put hand samples, not commands). Valid commands and garbage, on the key and by wildcard:
    // none reaches the driver, which counts every message it gets.
    if bus.is_secure() {
        for user in ["observer", "perception"] {
            let rogue = bus.session(user).await;
            let mut cmds: Publisher<ArmCommand> =
                Publisher::declare(&rogue, keys.robot_cmd(&arm), Qos::Command)
                    .await
                    .unwrap();
            command_for(&mut cmds, &clock, Duration::from_millis(300)).await;
            for key in [keys.robot_cmd(&arm), "hrc/drv-acl/robot/*/cmd".into()] {
                rogue.put(key, b"garbage".to_vec()).await.unwrap();
            }
            let still = next_state(&states).await;
            assert_eq!(
                still.mode,
                ArmMode::Holding,
                "{user} moved the arm: {still:?}"
            );
            assert!(Vec3::from(still.tool_velocity).norm() < 1e-9, "{still:?}");
            assert_eq!(
                (counters.malformed.count(), counters.refused.count()),
                (0, 0),
                "{user}'s commands reached the driver"
            );
        }
    }

    // 0.5 s of commands at 100 Hz toward +x at 0.1 m/s.
    let mut cmds: Publisher<ArmCommand> =
        Publisher::declare(&planner, keys.robot_cmd(&arm), Qos::Command)
            .await
            .unwrap();
    command_for(&mut cmds, &clock, Duration::from_millis(500)).await;
    let moving = next_state(&states).await;
    assert_eq!(moving.mode, ArmMode::Moving, "{moving:?}");
    assert!(
        moving.tool[0] - start.tool[0] > 0.02,
        "moved only {:?} -> {:?}",
        start.tool,
        moving.tool
    );

    // Silence: the watchdog stops the arm (50 ms + 50 ms of deceleration; a loaded machine gets slack).
    let silent = Instant::now();
    let held = loop {
        let s = next_state(&states).await;
        if s.mode == ArmMode::Holding && Vec3::from(s.tool_velocity).norm() < 1e-9 {
            break s;
        }
        assert!(
            silent.elapsed() < Duration::from_secs(2),
            "arm still moving 2 s after the last command: {s:?}"
        );
    };
    assert!(
        held.fault.as_ref().is_some_and(Fault::is_watchdog),
        "{held:?}"
    );

    // Bad input: garbage bytes, a wrong message kind, a NaN velocity, an out-of-order and an expired command.
    for _ in 0..10 {
        planner
            .put(keys.robot_cmd(&arm), b"garbage".to_vec())
            .await
            .unwrap();
    }
    let wrong_kind = hrc_msgs::encode(&Envelope {
        seq: 1,
        stamp: 0.0,
        body: hrc_msgs::msg::ClockTick {
            time: 0.0,
            rate: 1.0,
        },
    })
    .unwrap();
    planner.put(keys.robot_cmd(&arm), wrong_kind).await.unwrap();
    let nan = hrc_msgs::encode(&Envelope {
        seq: 999,
        stamp: 0.0,
        body: ArmCommand {
            action: ArmAction::Velocity([f64::NAN, 0.0, 0.0]),
            expires: 1e9,
            hand_seq: None,
            belief_age: None,
            coalesced: 0,
            epoch: 0,
        },
    })
    .unwrap();
    planner.put(keys.robot_cmd(&arm), nan).await.unwrap();
    let old = hrc_msgs::encode(&Envelope {
        seq: 3,
        stamp: 0.0,
        body: ArmCommand {
            action: ArmAction::Velocity([0.1, 0.0, 0.0]),
            expires: 1e9,
            hand_seq: None,
            belief_age: None,
            coalesced: 0,
            epoch: 0,
        },
    })
    .unwrap();
    planner.put(keys.robot_cmd(&arm), old).await.unwrap();
    let expired = hrc_msgs::encode(&Envelope {
        seq: 1000,
        stamp: 0.0,
        body: ArmCommand {
            action: ArmAction::Velocity([0.1, 0.0, 0.0]),
            expires: 0.001,
            hand_seq: None,
            belief_age: None,
            coalesced: 0,
            epoch: 0,
        },
    })
    .unwrap();
    planner.put(keys.robot_cmd(&arm), expired).await.unwrap();

    let deadline = Instant::now() + Duration::from_secs(5);
    while (counters.malformed.count() < 12 || counters.refused.count() < 2)
        && Instant::now() < deadline
    {
        let _ = next_state(&states).await;
    }
    assert_eq!(
        counters.malformed.count(),
        12,
        "10 garbage, 1 wrong kind, 1 NaN"
    );
    assert_eq!(counters.refused.count(), 2, "1 out of order, 1 expired");
    let after = next_state(&states).await;
    assert_eq!(
        after.mode,
        ArmMode::Holding,
        "bad input never moves the arm: {after:?}"
    );
    assert!(Vec3::from(after.tool_velocity).norm() < 1e-9);

    stop_tx.send(()).unwrap();
    task.await.unwrap().unwrap();
}

/// Commands toward +x at 0.1 m/s, at 100 Hz, for `how_long`.
async fn command_for(cmds: &mut Publisher<ArmCommand>, clock: &Clock, how_long: Duration) {
    let mut interval = tokio::time::interval(Duration::from_millis(10));
    for _ in 0..how_long.as_millis() / 10 {
        interval.tick().await;
        let now = clock.now();
        cmds.put(
            now,
            ArmCommand {
                action: ArmAction::Velocity([0.1, 0.0, 0.0]),
                expires: now + 0.1,
                hand_seq: None,
                belief_age: None,
                coalesced: 0,
                epoch: 0,
            },
        )
        .await
        .unwrap();
    }
}

/// A planner that never stops commanding, and an e-stop put on the bus: the arm is still from one
/// control period after the e-stop, stays latched while commands keep coming, and moves again only
/// after a reset. A malformed e-stop message is counted and does nothing.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_estop_stops_within_a_control_period_and_survives_a_commanding_planner() {
    estop_scenario(TestBus::local(&"estop-test".parse().unwrap()).await).await;
}

/// The same with access control: the operator's e-stop crosses the router; an observer's does not.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn with_access_control_the_operators_estop_latches_and_an_observers_is_not_delivered() {
    estop_scenario(TestBus::secure(&"estop-acl".parse().unwrap()).await).await;
}

async fn estop_scenario(bus: TestBus) {
    let args = bus.args();
    let node = Node::on(bus.session("arm-driver").await, &args, Service::ArmDriver)
        .await
        .unwrap();
    let (session, operator) = (bus.session("observer").await, bus.session("operator").await);
    let keys = node.keys.clone();
    let arm: ArmId = "wam".parse().unwrap();
    let clock = Clock::wall();
    let counters = Arc::new(Counters::default());
    let config = no_ssm();
    let period = 1.0 / config.rate_hz;
    // The latch on disk; released to start with, as a simulated arm's may be.
    let dir = std::env::temp_dir().join(format!(
        "hrc-estop-{}-{}",
        std::process::id(),
        bus.is_secure()
    ));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let latch = LatchFile::new(dir.join("latch.json"));
    let (start, _) = latch.starting_latch(true, true);
    assert_eq!(start, Latch::Released);
    let driver = Driver::new(sim_wam(), ArmConfig::default(), config).with_latch(start);
    let states = session
        .declare_subscriber(keys.robot_state(&arm))
        .await
        .unwrap();
    let (stop_tx, task) = drive(node, &arm, driver, &clock, &counters, Some(latch.clone()));
    // The hostile planner: 100 Hz of "move", whatever happens, until told to stop.
    let (quiet_tx, mut quiet_rx) = tokio::sync::oneshot::channel::<()>();
    let planner = {
        let (session, keys, arm, clock) = (
            bus.session("planner").await,
            keys.clone(),
            arm.clone(),
            clock.clone(),
        );
        tokio::spawn(async move {
            let mut cmds: Publisher<ArmCommand> =
                Publisher::declare(&session, keys.robot_cmd(&arm), Qos::Command)
                    .await
                    .unwrap();
            let mut interval = tokio::time::interval(Duration::from_millis(10));
            loop {
                tokio::select! {
                    _ = &mut quiet_rx => break,
                    _ = interval.tick() => {}
                }
                let now = clock.now();
                let body = ArmCommand {
                    action: ArmAction::Velocity([0.1, 0.0, 0.0]),
                    expires: now + 0.1,
                    hand_seq: None,
                    belief_age: None,
                    coalesced: 0,
                    epoch: 0,
                };
                cmds.put(now, body).await.unwrap();
            }
        })
    };
    let mut estop: Publisher<EStopMsg> =
        Publisher::declare(&operator, keys.estop(&arm), Qos::Safety)
            .await
            .unwrap();
    let state = async || {
        let s = tokio::time::timeout(Duration::from_secs(5), states.recv_async())
            .await
            .expect("robot state within 5 s")
            .unwrap();
        decode::<RobotState>(&s).unwrap()
    };
    // Moving.
    loop {
        if state().await.body.mode == ArmMode::Moving {
            break;
        }
    }
    // An observer may not even stop the arm: its e-stop is never delivered.
    if bus.is_secure() {
        let mut observers: Publisher<EStopMsg> =
            Publisher::declare(&session, keys.estop(&arm), Qos::Safety)
                .await
                .unwrap();
        observers
            .put(
                clock.now(),
                EStopMsg {
                    action: EStopAction::Engage,
                    reason: "observer".into(),
                },
            )
            .await
            .unwrap();
        session
            .put(keys.estop(&arm), b"stop!".to_vec())
            .await
            .unwrap();
        let until = Instant::now() + Duration::from_millis(300);
        while Instant::now() < until {
            let st = state().await.body;
            assert_ne!(st.mode, ArmMode::EStop, "the observer's e-stop: {st:?}");
        }
    }
    // Engage.
    let engaged_at = clock.now();
    estop
        .put(
            engaged_at,
            EStopMsg {
                action: EStopAction::Engage,
                reason: "test".into(),
            },
        )
        .await
        .unwrap();
    // Every state stamped more than one control period (plus 1 ms for delivery) after the e-stop
    // shows the arm latched and every joint at rest, for a second of continued commands.
    let until = Instant::now() + Duration::from_secs(1);
    let mut checked = 0;
    let mut first_latched: Option<f64> = None;
    while Instant::now() < until {
        let env = state().await;
        let st = env.body;
        if st.mode == ArmMode::EStop {
            first_latched.get_or_insert(env.stamp);
        }
        if env.stamp > engaged_at + period + 1e-3 {
            assert_eq!(st.mode, ArmMode::EStop, "{st:?}");
            assert!(st.joint_velocities.iter().all(|&v| v == 0.0), "{st:?}");
            assert_eq!(
                st.fault,
                Some(Fault::EStop {
                    reason: "test".into()
                })
            );
            checked += 1;
        }
    }
    // 100 a second when nothing else runs; the latch's fsync holds the loop once (longer on a disk
    // busy with other work), by design: the state that confirms the latch waits for the disk.
    assert!(checked >= 25, "only {checked} states after the e-stop");
    assert!(
        counters.refused.count() >= 50,
        "commands refused while latched"
    );
    assert_eq!(counters.malformed_estop.count(), 0);
    eprintln!(
        "first latched state stamped {:.2} ms after the e-stop was put (states every 10 ms)",
        (first_latched.unwrap() - engaged_at) * 1e3
    );
    // The latch is on disk before the state confirming it went out.
    assert!(latch.load().unwrap().unwrap().is_engaged());
    let msg = |action, reason: &str| EStopMsg {
        action,
        reason: reason.into(),
    };
    // A reset on the e-stop key is refused by the driver, and keeps it engaged (on main at 353c9a4
    // it released the arm, and the planner's commands moved it 12-23 ms later).
    estop
        .put(clock.now(), msg(EStopAction::Reset, "not here"))
        .await
        .unwrap();
    // With access control, a console's reset on the operator's key is not even delivered.
    if bus.is_secure() {
        let console = bus.session("console").await;
        let mut theirs: Publisher<EStopMsg> =
            Publisher::declare(&console, keys.operator(&arm), Qos::Safety)
                .await
                .unwrap();
        theirs
            .put(clock.now(), msg(EStopAction::Reset, "console"))
            .await
            .unwrap();
    }
    let until = Instant::now() + Duration::from_millis(300);
    while Instant::now() < until {
        assert_eq!(state().await.body.mode, ArmMode::EStop);
    }
    assert_eq!(
        counters.refused_estop.count(),
        1,
        "the reset off the operator's key"
    );
    // The operator's reset: the planner is still commanding, and the arm still does not move.
    let mut operator_key: Publisher<EStopMsg> =
        Publisher::declare(&operator, keys.operator(&arm), Qos::Safety)
            .await
            .unwrap();
    operator_key
        .put(clock.now(), msg(EStopAction::Reset, "test over"))
        .await
        .unwrap();
    let reset = Instant::now();
    let mut waiting = 0;
    while reset.elapsed() < Duration::from_millis(500) {
        let st = state().await.body;
        assert_ne!(st.mode, ArmMode::Moving, "moved after a reset: {st:?}");
        if st.mode == ArmMode::AwaitingResume {
            waiting += 1;
            assert_eq!(
                st.fault.as_ref().map(ToString::to_string).as_deref(),
                Some("e-stop reset; waiting for the operator's resume")
            );
        }
    }
    assert!(waiting > 5, "{waiting} states said so");
    assert!(matches!(
        latch.load().unwrap(),
        Some(Latch::AwaitingResume { .. })
    ));
    // The operator's resume: the planner's next command moves it.
    operator_key
        .put(clock.now(), msg(EStopAction::Resume, "go"))
        .await
        .unwrap();
    let resumed = Instant::now();
    loop {
        let st = state().await.body;
        if st.mode == ArmMode::Moving {
            break;
        }
        assert!(
            resumed.elapsed() < Duration::from_secs(2),
            "not moving after the resume: {st:?}"
        );
    }
    eprintln!(
        "moving {:.1} ms after the resume",
        resumed.elapsed().as_secs_f64() * 1e3
    );
    // Engaged again, and the driver stops: a driver started from its file starts latched.
    estop
        .put(clock.now(), msg(EStopAction::Engage, "before a restart"))
        .await
        .unwrap();
    loop {
        if state().await.body.mode == ArmMode::EStop {
            break;
        }
    }
    stop_tx.send(()).unwrap();
    task.await.unwrap().unwrap();
    let (start, _) = latch.starting_latch(true, true);
    assert!(start.is_engaged(), "{start:?}");
    let node = Node::on(bus.session("arm-driver").await, &args, Service::ArmDriver)
        .await
        .unwrap();
    let driver = Driver::new(sim_wam(), ArmConfig::default(), no_ssm()).with_latch(start);
    let (stop_tx, task) = drive(node, &arm, driver, &clock, &counters, Some(latch.clone()));
    let restarted = Instant::now();
    while restarted.elapsed() < Duration::from_millis(500) {
        let st = state().await.body;
        assert_eq!(st.mode, ArmMode::EStop, "a restarted driver: {st:?}");
    }
    let _ = quiet_tx.send(());
    planner.await.unwrap();
    stop_tx.send(()).unwrap();
    task.await.unwrap().unwrap();
    let _ = std::fs::remove_dir_all(latch.path().parent().unwrap());
}

/// Whatever comes on the e-stop key engages, and the arm's state confirms it: bytes that are no
/// message, an older wire version, a reason past 200 bytes (300 ASCII, or 150 characters of three
/// bytes each), a reset. On main each was counted as malformed or refused, and the arm kept moving.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn anything_on_the_estop_key_engages() {
    let bus = TestBus::local(&"drv-anything".parse().unwrap()).await;
    let args = bus.args();
    let arm: ArmId = "wam".parse().unwrap();
    let clock = Clock::wall();
    let encoded = |reason: String, action| {
        let env = Envelope {
            seq: 1,
            stamp: clock.now(),
            body: EStopMsg { action, reason },
        };
        hrc_msgs::codec::encode(&env).unwrap()
    };
    let mut older = encoded("old peer".into(), EStopAction::Engage);
    older[0] = hrc_msgs::codec::WIRE_VERSION - 1;
    let cases: [(&str, Vec<u8>); 5] = [
        ("garbage", b"stop!".to_vec()),
        ("an older wire version", older),
        (
            "a 300-byte reason",
            encoded("x".repeat(300), EStopAction::Engage),
        ),
        (
            "150 three-byte characters",
            encoded("停".repeat(150), EStopAction::Engage),
        ),
        ("a reset", encoded("wrong key".into(), EStopAction::Reset)),
    ];
    for (what, bytes) in cases {
        let node = Node::on(bus.session("arm-driver").await, &args, Service::ArmDriver)
            .await
            .unwrap();
        let keys = node.keys.clone();
        let session = bus.session("operator").await;
        let states = session
            .declare_subscriber(keys.robot_state(&arm))
            .with(zenoh::handlers::RingChannel::new(1))
            .await
            .unwrap();
        let counters = Arc::new(Counters::default());
        let driver = Driver::new(sim_wam(), ArmConfig::default(), no_ssm());
        let (stop_tx, task) = drive(node, &arm, driver, &clock, &counters, None);
        assert_ne!(next_state(&states).await.mode, ArmMode::EStop, "{what}");
        let sent = Instant::now();
        session.put(keys.estop(&arm), bytes).await.unwrap();
        let st = loop {
            let st = next_state(&states).await;
            if st.mode == ArmMode::EStop {
                break st;
            }
            assert!(
                sent.elapsed() < Duration::from_secs(1),
                "{what}: not engaged: {st:?}"
            );
        };
        eprintln!(
            "{what}: engaged, confirmed in {:.1} ms: {:?}",
            sent.elapsed().as_secs_f64() * 1e3,
            st.fault
        );
        assert!(
            counters.malformed_estop.count() + counters.refused_estop.count() == 1,
            "{what}: counted"
        );
        stop_tx.send(()).unwrap();
        task.await.unwrap().unwrap();
    }
}

/// A planner restarted mid-run is obeyed from its first command, however far its predecessor's
/// sequence numbers went (on main at 353c9a4: refused, `command 1 is not newer than command 937`,
/// and a command with seq `u64::MAX` locked the driver out for good); the predecessor's late
/// commands are refused; a command stamped a second ahead of the cell's clock is refused and
/// counted, and does not shut out the ones after it.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_restarted_planner_is_obeyed_at_once_and_a_stamp_from_the_future_is_refused() {
    let bus = TestBus::local(&"drv-epoch".parse().unwrap()).await;
    let args = bus.args();
    let node = Node::on(bus.session("arm-driver").await, &args, Service::ArmDriver)
        .await
        .unwrap();
    let horizon = node.horizon.clone();
    let keys = node.keys.clone();
    let arm: ArmId = "wam".parse().unwrap();
    let clock = Clock::wall();
    let counters = Arc::new(Counters::default());
    let driver = Driver::new(sim_wam(), ArmConfig::default(), no_ssm());
    let session = bus.session("planner").await;
    let states = session
        .declare_subscriber(keys.robot_state(&arm))
        .with(zenoh::handlers::RingChannel::new(1))
        .await
        .unwrap();
    let (stop_tx, task) = drive(node, &arm, driver, &clock, &counters, None);
    let put = async |seq: u64, epoch: u64, ahead: f64| {
        let now = clock.now();
        let env = Envelope {
            seq,
            stamp: now + ahead,
            body: ArmCommand {
                action: ArmAction::Velocity([0.05, 0.0, 0.0]),
                expires: now + ahead + 0.1,
                hand_seq: None,
                belief_age: None,
                coalesced: 0,
                epoch,
            },
        };
        session
            .put(keys.robot_cmd(&arm), hrc_msgs::encode(&env).unwrap())
            .await
            .unwrap();
    };
    let seq_shown = async |want: u64| {
        let t = Instant::now();
        loop {
            let st = next_state(&states).await;
            if st.cmd_seq == want {
                return t.elapsed();
            }
            assert!(
                t.elapsed() < Duration::from_secs(2),
                "never took {want}: {st:?}"
            );
        }
    };
    // The driver is up once it sends its state (its subscriptions come before).
    next_state(&states).await;
    // The first planner, far along.
    for seq in [900, 937, u64::MAX] {
        put(seq, 0xA, 0.0).await;
    }
    seq_shown(u64::MAX).await;
    // Its successor counts from 1: taken at once.
    put(1, 0xB, 0.0).await;
    let took = seq_shown(1).await;
    eprintln!(
        "the restarted planner's first command shown {:.1} ms after it was sent (states every 10 ms)",
        took.as_secs_f64() * 1e3
    );
    // The old planner's late command is refused.
    put(u64::MAX, 0xA, 0.0).await;
    // A command a second ahead of the clock is refused, and the next one of now is taken.
    put(1000, 0xB, 1.0).await;
    put(2, 0xB, 0.0).await;
    seq_shown(2).await;
    assert_eq!(horizon.refused(), 1, "the command from the future");
    assert!(
        counters.refused.count() >= 1,
        "the old planner's late command"
    );
    let st = next_state(&states).await;
    assert_eq!(st.cmd_seq, 2, "{st:?}");
    stop_tx.send(()).unwrap();
    task.await.unwrap().unwrap();
}
