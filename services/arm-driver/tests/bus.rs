//! The arm driver on a real zenoh bus: commands in, state out, the watchdog, and bad input. Each
//! scenario runs twice: on one in-process session, and across a router with the cell's access control
//! (`deploy/zenoh/router.json5`), the driver, the planner and the observer each their own
//! authenticated client. There, clients without the right to command the arm try to.

use hrc_arm::backend::SimWam;
use hrc_arm::control::ArmConfig;
use hrc_arm::driver::{Driver, DriverConfig};
use hrc_arm::ssm::SsmConfig;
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
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let task = {
        let (arm, clock, counters) = (arm.clone(), clock.clone(), counters.clone());
        tokio::spawn(async move {
            run(&node, &arm, driver, clock, counters, None, async {
                let _ = stop_rx.await;
            })
            .await
        })
    };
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
    let driver = Driver::new(sim_wam(), ArmConfig::default(), config);
    let states = session
        .declare_subscriber(keys.robot_state(&arm))
        .await
        .unwrap();
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let task = {
        let (arm, clock, counters) = (arm.clone(), clock.clone(), counters.clone());
        tokio::spawn(async move {
            run(&node, &arm, driver, clock, counters, None, async {
                let _ = stop_rx.await;
            })
            .await
        })
    };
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
    // Garbage on the e-stop key is counted and changes nothing.
    operator
        .put(keys.estop(&arm), b"stop!".to_vec())
        .await
        .unwrap();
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
    assert!(checked >= 50, "only {checked} states after the e-stop");
    assert!(
        counters.refused.count() >= 50,
        "commands refused while latched"
    );
    assert_eq!(counters.malformed_estop.count(), 1);
    eprintln!(
        "first latched state stamped {:.2} ms after the e-stop was put (states every 10 ms)",
        (first_latched.unwrap() - engaged_at) * 1e3
    );
    // Reset: the planner is still commanding, so the arm moves again.
    estop
        .put(
            clock.now(),
            EStopMsg {
                action: EStopAction::Reset,
                reason: "test over".into(),
            },
        )
        .await
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(2);
    loop {
        let st = state().await.body;
        if st.mode == ArmMode::Moving {
            break;
        }
        assert!(
            Instant::now() < deadline,
            "not moving after the reset: {st:?}"
        );
    }
    let _ = quiet_tx.send(());
    planner.await.unwrap();
    stop_tx.send(()).unwrap();
    task.await.unwrap().unwrap();
}
