//! Planner and arm driver on a real zenoh bus, the test playing intent: the arm moves off toward a
//! box the person is not at; when intent's token goes, the planner holds the arm; when it comes back,
//! the arm moves again. Bad input on every key the planner reads is counted. It runs on one
//! in-process session, and again across a router with the cell's access control, each role its own
//! authenticated client.

use hrc_arm::Driver;
use hrc_arm::backend::SimWam;
use hrc_cell::{Planner, PlannerConfig};
use hrc_core::Vec3;
use hrc_msgs::msg::{ArmMode, BeliefMsg, GoalProb, RobotState};
use hrc_msgs::{ArmId, HumanId, InstanceId, Service};
use hrc_node::testing::TestBus;
use hrc_node::wire::{Publisher, Qos, decode};
use hrc_node::{Clock, Node};
use hrc_scene::Scene;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

type Ring = zenoh::pubsub::Subscriber<zenoh::handlers::RingChannelHandler<zenoh::sample::Sample>>;

/// The next valid robot state. The test itself puts garbage on the robot-state key (bad input for
/// the planner), which this subscriber may see too: it is skipped.
async fn state(sub: &Ring) -> RobotState {
    let deadline = tokio::time::Instant::now() + Duration::from_secs(5);
    loop {
        let s = tokio::time::timeout_at(deadline, sub.recv_async())
            .await
            .expect("robot state within 5 s")
            .unwrap();
        if let Ok(env) = decode::<RobotState>(&s) {
            return env.body;
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn moves_for_a_free_box_holds_without_intent_and_resumes() {
    scenario(TestBus::local(&"plan-test".parse().unwrap()).await).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn with_access_control_the_same_and_bad_input_is_still_survived() {
    scenario(TestBus::secure(&"plan-acl".parse().unwrap()).await).await;
}

async fn scenario(bus: TestBus) {
    let args = bus.args();
    let session = bus.session("observer").await;
    let (intent_s, driver_s) = (bus.session("intent").await, bus.session("arm-driver").await);
    let perception = bus.session("perception").await;
    let scene = Scene::default();
    let arm_id: ArmId = "wam".parse().unwrap();
    let clock = Clock::wall();
    let keys = hrc_msgs::Keys::new(&args.cell);
    let (stop_tx, stop_rx) = tokio::sync::watch::channel(false);
    let stopped = |mut rx: tokio::sync::watch::Receiver<bool>| async move {
        let _ = rx.wait_for(|s| *s).await;
    };

    // The arm driver.
    let backend = SimWam::at_home(&scene.robot.arm, scene.robot.task.home()).unwrap();
    let driver = Driver::new(backend, scene.robot.arm.clone(), scene.robot.driver.clone());
    let drv_node = Node::on(driver_s.clone(), &args, Service::ArmDriver)
        .await
        .unwrap();
    let drv = {
        let (arm, clock, stop) = (arm_id.clone(), clock.clone(), stopped(stop_rx.clone()));
        tokio::spawn(async move {
            hrc_arm_driver::run(
                &drv_node,
                &arm,
                driver,
                clock,
                Arc::new(hrc_arm_driver::Counters::default()),
                None,
                stop,
            )
            .await
        })
    };
    // The planner.
    let planner = Planner::new(&scene, PlannerConfig::default()).unwrap();
    let plan_node = Node::on(bus.session("planner").await, &args, Service::Planner)
        .await
        .unwrap();
    let plan_counters = Arc::new(hrc_planner::Counters::default());
    let plan_horizon = plan_node.horizon.clone();
    let plan = {
        let (arm, clock, stop, counters) = (
            arm_id.clone(),
            clock.clone(),
            stopped(stop_rx.clone()),
            plan_counters.clone(),
        );
        tokio::spawn(async move {
            hrc_planner::run(&plan_node, &arm, planner, clock, counters, stop).await
        })
    };

    let states: Ring = session
        .declare_subscriber(keys.robot_state(&arm_id))
        .with(zenoh::handlers::RingChannel::new(1))
        .await
        .unwrap();
    let home = Vec3::from(state(&states).await.tool);

    // The test plays intent: a token, and the person's belief at 30 Hz, all on box2.
    let h: HumanId = "h1".parse().unwrap();
    let box2 = scene.goal_positions()[1];
    let belief_task = {
        let (session, keys, clock, h) = (intent_s.clone(), keys.clone(), clock.clone(), h.clone());
        let mut stop = stop_rx.clone();
        tokio::spawn(async move {
            let mut beliefs: Publisher<BeliefMsg> =
                Publisher::declare(&session, keys.belief(&h), Qos::Latest)
                    .await
                    .unwrap();
            let mut tick = tokio::time::interval(Duration::from_millis(33));
            while !*stop.borrow_and_update() {
                tick.tick().await;
                let goals = (1..=4)
                    .map(|i| GoalProb {
                        goal: format!("box{i}").parse().unwrap(),
                        p: if i == 2 { 1.0 } else { 0.0 },
                    })
                    .collect();
                let body = BeliefMsg {
                    human: h.clone(),
                    goals,
                    hand_seq: 0,
                    hand: (box2 + Vec3::new(0.03, 0.0, 0.0)).into(),
                };
                beliefs.put(clock.now(), body).await.unwrap();
            }
        })
    };
    let intent = intent_s
        .liveliness()
        .declare_token(keys.alive(Service::Intent, &"fake".parse::<InstanceId>().unwrap()))
        .await
        .unwrap();

    // The arm sets off, away from box2.
    let deadline = Instant::now() + Duration::from_secs(10);
    let moving = loop {
        let s = state(&states).await;
        if (Vec3::from(s.tool) - home).norm() > 0.05 {
            break s;
        }
        assert!(Instant::now() < deadline, "the arm never left home: {s:?}");
    };
    assert_eq!(moving.mode, ArmMode::Moving);
    let tool = Vec3::from(moving.tool);
    assert!(
        (tool - box2).norm() > (home - box2).norm() - 0.05,
        "heading for the person's box: {tool:?}"
    );

    // Bad input on every key the planner reads: garbage, a wrong kind, a NaN belief, an unknown goal.
    for _ in 0..5 {
        intent_s
            .put(keys.belief(&h), b"garbage".to_vec())
            .await
            .unwrap();
        driver_s
            .put(keys.robot_state(&arm_id), b"\x01\x04".to_vec())
            .await
            .unwrap();
        perception
            .put(keys.task_events(), b"".to_vec())
            .await
            .unwrap();
    }
    let mut nan = BeliefMsg {
        human: h.clone(),
        goals: vec![GoalProb {
            goal: "box1".parse().unwrap(),
            p: 1.0,
        }],
        hand_seq: 0,
        hand: [f64::NAN, 0.0, 0.0],
    };
    intent_s
        .put(
            keys.belief(&h),
            hrc_msgs::encode(&hrc_msgs::Envelope {
                seq: 1,
                stamp: clock.now(),
                body: nan.clone(),
            })
            .unwrap(),
        )
        .await
        .unwrap();
    nan.hand = [1.0, 0.0, -0.25];
    nan.goals[0].goal = "box9".parse().unwrap();
    let unknown = hrc_msgs::Envelope {
        seq: 2,
        stamp: clock.now(),
        body: nan,
    };
    intent_s
        .put(keys.belief(&h), hrc_msgs::encode(&unknown).unwrap())
        .await
        .unwrap();

    let deadline = Instant::now() + Duration::from_secs(5);
    // Robot state is a latest-value stream (a ring of one), and beliefs are kept newest per person:
    // garbage there may be replaced by the next sample before the planner reads it, so only events
    // are counted exactly; a belief is either read (and counted malformed) or counted replaced.
    while (plan_counters.malformed.count() < 5 || plan_counters.refused_beliefs.count() < 1)
        && Instant::now() < deadline
    {
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    let malformed = plan_counters.malformed.count();
    let replaced = plan_counters.replaced_beliefs.load(Ordering::Relaxed);
    assert!(
        (5..=16).contains(&malformed) && malformed - 5 + replaced >= 6,
        "5 events, 5 garbage beliefs + 1 NaN read or replaced ({replaced}), and up to 5 states: \
         {malformed}"
    );
    assert_eq!(plan_counters.refused_beliefs.count(), 1, "the unknown goal");
    // A belief of the same person stamped a second ahead: refused and counted. On main at 353c9a4
    // it was taken, and every belief after it refused as not newer, the arm moving on it for good.
    let mut ahead = unknown.clone();
    ahead.stamp = clock.now() + 1.0;
    ahead.body.goals = (1..=4)
        .map(|i| GoalProb {
            goal: format!("box{i}").parse().unwrap(),
            p: 0.25,
        })
        .collect();
    intent_s
        .put(keys.belief(&h), hrc_msgs::encode(&ahead).unwrap())
        .await
        .unwrap();
    // A few more beliefs of the stream, all taken.
    tokio::time::sleep(Duration::from_millis(200)).await;
    assert_eq!(
        plan_counters.refused_beliefs.count(),
        1,
        "the unknown goal only: the beliefs after the one from the future are taken"
    );
    assert!(
        plan_horizon.refused() <= 1,
        "the belief from the future, unless a newer one replaced it unread"
    );
    let still = state(&states).await;
    assert_eq!(
        still.mode,
        ArmMode::Moving,
        "bad input does not stop the planner: {still:?}"
    );

    // Intent disappears: the arm holds.
    drop(intent);
    let gone = Instant::now();
    let held = loop {
        let s = state(&states).await;
        if s.mode == ArmMode::Holding && Vec3::from(s.tool_velocity).norm() < 1e-9 {
            break s;
        }
        assert!(
            gone.elapsed() < Duration::from_secs(3),
            "arm not held 3 s after intent went: {s:?}"
        );
    };
    let hold_time = gone.elapsed();
    // It stays put while intent is down.
    tokio::time::sleep(Duration::from_millis(300)).await;
    let still = state(&states).await;
    assert!(
        (Vec3::from(still.tool) - Vec3::from(held.tool)).norm() < 1e-6,
        "moved while intent was down"
    );

    // Intent is back: motion resumes.
    let _intent = intent_s
        .liveliness()
        .declare_token(keys.alive(Service::Intent, &"fake".parse::<InstanceId>().unwrap()))
        .await
        .unwrap();
    let back = Instant::now();
    loop {
        let s = state(&states).await;
        if s.mode == ArmMode::Moving && (Vec3::from(s.tool) - Vec3::from(held.tool)).norm() > 0.01 {
            break;
        }
        assert!(
            back.elapsed() < Duration::from_secs(5),
            "did not resume: {s:?}"
        );
    }
    eprintln!(
        "held {:.0} ms after intent's token went",
        hold_time.as_secs_f64() * 1e3
    );

    stop_tx.send(true).unwrap();
    belief_task.await.unwrap();
    plan.await.unwrap().unwrap();
    drv.await.unwrap().unwrap();
}
