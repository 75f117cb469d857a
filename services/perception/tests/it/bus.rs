//! Perception on a real zenoh bus: a replayed track through intent gives the beliefs `hrc predict`
//! gives; the external source validates tracker JSON and republishes it. It runs on one in-process
//! session, and again across a router with the cell's access control, where only the tracker may
//! feed perception.

use hrc_cell::Intent;
use hrc_core::predict::GoalPredictor;
use hrc_msgs::msg::{BeliefMsg, HandSample};
use hrc_msgs::{HumanId, Service};
use hrc_node::testing::TestBus;
use hrc_node::wire::decode;
use hrc_node::{Clock, CommonArgs, Node};
use hrc_perception::{Counters, run_external, run_replay};
use hrc_scene::Scene;
use std::path::Path;
use std::sync::Arc;
use std::time::{Duration, Instant};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn replay_through_intent_equals_predict_and_external_json_is_validated() {
    scenario(TestBus::local(&"perc-test".parse().unwrap()).await).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn with_access_control_the_same_and_only_the_tracker_feeds_perception() {
    scenario(TestBus::secure(&"perc-acl".parse().unwrap()).await).await;
}

async fn scenario(bus: TestBus) {
    let args = bus.args();
    let session = bus.session("observer").await;
    let perception = bus.session("perception").await;
    let keys = hrc_msgs::Keys::new(&args.cell);
    let scene =
        Scene::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/gift-wrapping.toml"))
            .unwrap();
    let track = hrc_world::track::load(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data/reach-box3.csv"),
    )
    .unwrap();
    let (stop_tx, stop_rx) = tokio::sync::watch::channel(false);
    let stopped = |mut rx: tokio::sync::watch::Receiver<bool>| async move {
        let _ = rx.wait_for(|s| *s).await;
    };

    // Intent with the scene's goals and predictor.
    let mut intent = Intent::new(scene.predictor.clone(), 60.0);
    intent
        .set_goals(&hrc_cell::goal_set(&scene).unwrap())
        .unwrap();
    let intent_node = Node::on(bus.session("intent").await, &args, Service::Intent)
        .await
        .unwrap();
    let intent_task = {
        let stop = stopped(stop_rx.clone());
        tokio::spawn(async move {
            hrc_intent::run(
                &intent_node,
                intent,
                Clock::wall(),
                Arc::new(hrc_intent::Counters::default()),
                stop,
            )
            .await
        })
    };
    let alive = session
        .liveliness()
        .declare_subscriber(keys.alive_service(Service::Intent))
        .history(true)
        .await
        .unwrap();
    tokio::time::timeout(Duration::from_secs(5), alive.recv_async())
        .await
        .unwrap()
        .unwrap();

    // Replay at 20× into it.
    let h: HumanId = "h1".parse().unwrap();
    let beliefs = session.declare_subscriber(keys.belief(&h)).await.unwrap();
    let replay_node = Node::on(perception.clone(), &args, Service::Perception)
        .await
        .unwrap();
    {
        let (track, h, stop) = (track.clone(), h.clone(), stopped(stop_rx.clone()));
        tokio::spawn(async move {
            run_replay(&replay_node, &h, &track, 20.0, false, Clock::wall(), stop)
                .await
                .unwrap()
        });
    }
    // The predictor `hrc predict` runs, on the same file.
    let mut reference =
        GoalPredictor::new(scene.predictor.clone(), scene.goal_positions()).unwrap();
    for s in &track {
        let sample = tokio::time::timeout(Duration::from_secs(5), beliefs.recv_async())
            .await
            .expect("a belief per sample")
            .unwrap();
        let b = decode::<BeliefMsg>(&sample).unwrap();
        let want = reference.observe(s.sample).unwrap().clone();
        assert_eq!(b.stamp, s.sample.t, "replay keeps the track's times");
        assert_eq!(
            b.body.goals.iter().map(|g| g.p).collect::<Vec<_>>(),
            want.probs(),
            "line {}",
            s.line
        );
    }

    // External tracker JSON: good ones republished, bad ones counted.
    let counters = Arc::new(Counters::default());
    let ext_args = CommonArgs {
        instance: Some("ext".parse().unwrap()),
        ..args.clone()
    };
    let ext_node = Node::on(perception.clone(), &ext_args, Service::Perception)
        .await
        .unwrap();
    {
        let (counters, stop) = (counters.clone(), stopped(stop_rx.clone()));
        tokio::spawn(async move {
            run_external(&ext_node, Clock::wall(), counters, stop)
                .await
                .unwrap()
        });
    }
    let h2: HumanId = "h2".parse().unwrap();
    let hands = session.declare_subscriber(keys.hand(&h2)).await.unwrap();
    let ext_up = session
        .liveliness()
        .declare_subscriber(keys.alive(Service::Perception, &"ext".parse().unwrap()))
        .history(true)
        .await
        .unwrap();
    tokio::time::timeout(Duration::from_secs(5), ext_up.recv_async())
        .await
        .expect("the external source announces itself")
        .unwrap();
    let good = br#"{"t": 1.23, "x": 0.4, "y": 0.1, "z": -0.25, "skeleton": 12}"#;
    // With access control, an observer and intent try: nothing reaches the external source. (Not
    // perception itself: a session's puts reach its own subscribers without crossing the router.)
    if bus.is_secure() {
        for user in ["observer", "intent"] {
            let rogue = bus.session(user).await;
            rogue.put(keys.tracker(&h2), good.to_vec()).await.unwrap();
            rogue
                .put(keys.tracker(&h2), b"not json".to_vec())
                .await
                .unwrap();
        }
        let nothing = tokio::time::timeout(Duration::from_millis(500), hands.recv_async()).await;
        assert!(nothing.is_err(), "a hand sample from a rogue tracker");
        assert_eq!(
            counters.malformed.count(),
            0,
            "rogue input reached perception"
        );
    }
    let tracker = bus.session("tracker").await;
    for bad in [
        &b"not json"[..],
        br#"{"t": 1, "x": 0.4}"#,
        br#"{"t": 1, "x": 0.4, "y": 0, "z": 1e999}"#,
        br#"{"t": 1, "x": 0.4, "y": 0, "z": 0, "confidence": 7}"#,
    ] {
        tracker.put(keys.tracker(&h2), bad.to_vec()).await.unwrap();
    }
    tracker.put(keys.tracker(&h2), good.to_vec()).await.unwrap();
    let sample = tokio::time::timeout(Duration::from_secs(5), hands.recv_async())
        .await
        .expect("the good one comes through")
        .unwrap();
    let hand = decode::<HandSample>(&sample).unwrap();
    assert_eq!(hand.body.position, [0.4, 0.1, -0.25]);
    assert_eq!(hand.body.confidence, 1.0);
    let deadline = Instant::now() + Duration::from_secs(5);
    while counters.malformed.count() < 4 && Instant::now() < deadline {
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    assert_eq!(counters.malformed.count(), 4);

    stop_tx.send(true).unwrap();
    intent_task.await.unwrap().unwrap();
}
