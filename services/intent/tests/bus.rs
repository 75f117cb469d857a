//! The intent service on a real zenoh bus: beliefs published per hand sample equal the core
//! predictor's, the queryable answers postcard, JSON and history, and bad input is counted. It runs
//! on one in-process session, and again across a router with the cell's access control, where
//! perception, the planner and an observer are each their own authenticated client, and clients
//! without the right try to put hand samples and goal sets.

use hrc_cell::Intent;
use hrc_core::Vec3;
use hrc_core::predict::{GoalPredictor, HandSample as CoreSample, PredictorConfig};
use hrc_intent::{Counters, run};
use hrc_msgs::msg::{BeliefMsg, GoalSet, GoalState, HandSample};
use hrc_msgs::{Envelope, HumanId, Service};
use hrc_node::Node;
use hrc_node::testing::TestBus;
use hrc_node::wire::{Publisher, Qos, decode};
use std::sync::Arc;
use std::time::{Duration, Instant};

fn goals() -> GoalSet {
    let g = |id: &str, y: f64| GoalState {
        id: id.parse().unwrap(),
        position: [0.6, y, -0.3],
        human_done: false,
        robot_done: false,
    };
    GoalSet {
        goals: vec![
            g("box1", -0.3),
            g("box2", -0.1),
            g("box3", 0.1),
            g("box4", 0.3),
        ],
    }
}

async fn get(
    session: &zenoh::Session,
    selector: &str,
) -> Vec<Result<zenoh::sample::Sample, String>> {
    // History replies share one key: without ConsolidationMode::None zenoh keeps only the latest.
    let replies = session
        .get(selector)
        .consolidation(zenoh::query::ConsolidationMode::None)
        .timeout(Duration::from_secs(5))
        .await
        .unwrap();
    let mut out = vec![];
    while let Ok(r) = replies.recv_async().await {
        out.push(match r.result() {
            Ok(s) => Ok(s.clone()),
            Err(e) => Err(e
                .payload()
                .try_to_string()
                .map(|s| s.into_owned())
                .unwrap_or_default()),
        });
    }
    out
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn beliefs_queries_and_bad_input() {
    scenario(TestBus::local(&"intent-test".parse().unwrap()).await).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn with_access_control_only_perception_feeds_intent_and_bad_input_is_still_survived() {
    scenario(TestBus::secure(&"intent-acl".parse().unwrap()).await).await;
}

/// Puts that wait rather than drop when the router's queue is full: the flood below counts every
/// message.
async fn put(session: &zenoh::Session, key: String, payload: Vec<u8>) {
    session
        .put(key, payload)
        .congestion_control(zenoh::qos::CongestionControl::Block)
        .await
        .unwrap();
}

async fn scenario(bus: TestBus) {
    let args = bus.args();
    let node = Node::on(bus.session("intent").await, &args, Service::Intent)
        .await
        .unwrap();
    let session = bus.session("observer").await;
    let (perception, planner) = (
        bus.session("perception").await,
        bus.session("planner").await,
    );
    let keys = node.keys.clone();
    let mut intent = Intent::new(PredictorConfig::default(), 60.0);
    intent.set_goals(&goals()).unwrap();
    let counters = Arc::new(Counters::default());
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let task = {
        let counters = counters.clone();
        tokio::spawn(async move {
            run(&node, intent, hrc_node::Clock::wall(), counters, async {
                let _ = stop_rx.await;
            })
            .await
        })
    };

    let h: HumanId = "h1".parse().unwrap();
    let beliefs = session.declare_subscriber(keys.belief(&h)).await.unwrap();
    let mut hands: Publisher<HandSample> =
        Publisher::declare(&perception, keys.hand(&h), Qos::Latest)
            .await
            .unwrap();
    // Readiness: the service announces itself once its subscriptions are declared.
    let alive = session
        .liveliness()
        .declare_subscriber(keys.alive_service(Service::Intent))
        .history(true)
        .await
        .unwrap();
    tokio::time::timeout(Duration::from_secs(5), alive.recv_async())
        .await
        .expect("intent announces itself")
        .unwrap();

    // With access control, an observer and the planner try to feed intent a hand sample and a goal
    // set of one box: neither is delivered, so no belief comes.
    if bus.is_secure() {
        for user in ["observer", "planner"] {
            let rogue = bus.session(user).await;
            let mut fake: Publisher<HandSample> =
                Publisher::declare(&rogue, keys.hand(&h), Qos::Latest)
                    .await
                    .unwrap();
            fake.put(
                0.0,
                HandSample {
                    position: [0.6, 0.3, -0.3],
                    confidence: 1.0,
                },
            )
            .await
            .unwrap();
            let mut one = goals();
            one.goals.truncate(1);
            let goals = hrc_msgs::encode(&Envelope {
                seq: 1,
                stamp: 0.0,
                body: one,
            })
            .unwrap();
            put(&rogue, keys.goals(), goals).await;
            put(&rogue, keys.hand(&h), b"\x01\x01garbage".to_vec()).await;
        }
        let nothing = tokio::time::timeout(Duration::from_millis(500), beliefs.recv_async()).await;
        assert!(nothing.is_err(), "a belief from a rogue hand sample");
        assert_eq!(
            (counters.malformed.count(), counters.refused_hands.count()),
            (0, 0),
            "rogue samples reached intent"
        );
    }

    let positions: Vec<Vec3> = goals()
        .goals
        .iter()
        .map(|g| Vec3::from(g.position))
        .collect();
    let mut reference = GoalPredictor::new(PredictorConfig::default(), positions).unwrap();
    for k in 0..30u32 {
        let s = f64::from(k) / 29.0;
        let p = [1.05 - 0.45 * s, 0.1 * s, -0.25 - 0.05 * s];
        let t = f64::from(k) / 30.0;
        let seq = hands
            .put(
                t,
                HandSample {
                    position: p,
                    confidence: 1.0,
                },
            )
            .await
            .unwrap();
        let sample = tokio::time::timeout(Duration::from_secs(5), beliefs.recv_async())
            .await
            .unwrap()
            .unwrap();
        let b = decode::<BeliefMsg>(&sample).unwrap();
        assert_eq!(sample.encoding().to_string(), "application/x-hrc-belief;v6");
        let want = reference
            .observe(CoreSample {
                t,
                position: Vec3::from(p),
            })
            .unwrap();
        assert_eq!(
            b.body.goals.iter().map(|g| g.p).collect::<Vec<_>>(),
            want.probs(),
            "sample {k}"
        );
        assert_eq!((b.seq, b.body.hand_seq), (seq, seq));
    }

    // Queries: current (postcard), JSON, history, all people by wildcard.
    let current = get(&session, &keys.belief(&h)).await;
    assert_eq!(current.len(), 1);
    let b = decode::<BeliefMsg>(current[0].as_ref().unwrap()).unwrap();
    assert_eq!(b.body.hand_seq, 30);
    let json = get(&session, &format!("{}?format=json", keys.belief(&h))).await;
    let v: serde_json::Value =
        serde_json::from_str(&json[0].as_ref().unwrap().payload().try_to_string().unwrap())
            .unwrap();
    assert_eq!(v["body"]["human"], "h1");
    assert_eq!(v["body"]["goals"].as_array().unwrap().len(), 4);
    let total: f64 = v["body"]["goals"]
        .as_array()
        .unwrap()
        .iter()
        .map(|g| g["p"].as_f64().unwrap())
        .sum();
    assert!((total - 1.0).abs() < 1e-9);
    let history = get(&session, &format!("{}?history=0.5", keys.belief(&h))).await;
    assert!(
        (15..=17).contains(&history.len()),
        "{} beliefs in the last 0.5 s at 30 Hz",
        history.len()
    );
    assert_eq!(
        get(&session, &keys.beliefs()).await.len(),
        1,
        "one person so far"
    );
    let bad = get(&session, &format!("{}?history=soon", keys.belief(&h))).await;
    assert!(bad[0].as_ref().unwrap_err().contains("history"), "{bad:?}");

    // Bad input on every subscribed key; the service keeps going.
    for _ in 0..5 {
        put(&perception, keys.hand(&h), b"\x01\x01garbage".to_vec()).await;
        put(&perception, keys.goals(), b"nonsense".to_vec()).await;
        put(&planner, keys.task_events(), b"".to_vec()).await;
    }
    let nan = hrc_msgs::encode(&Envelope {
        seq: 99,
        stamp: 5.0,
        body: HandSample {
            position: [f64::NAN, 0.0, 0.0],
            confidence: 1.0,
        },
    })
    .unwrap();
    put(&perception, keys.hand(&h), nan).await;
    let stale = hrc_msgs::encode(&Envelope {
        seq: 100,
        stamp: 0.1,
        body: HandSample {
            position: [1.0, 0.0, -0.25],
            confidence: 1.0,
        },
    })
    .unwrap();
    put(&perception, keys.hand(&h), stale).await;
    let unknown_goal = hrc_msgs::encode(&Envelope {
        seq: 1,
        stamp: 1.0,
        body: hrc_msgs::msg::TaskEventMsg {
            event: hrc_msgs::msg::TaskEvent::Tied {
                human: h.clone(),
                goal: "box9".parse().unwrap(),
            },
        },
    })
    .unwrap();
    put(&planner, keys.task_events(), unknown_goal).await;
    // A flood: 2000 samples as fast as we can put them, all from the past, so all refused.
    for i in 0..2000u64 {
        let old = hrc_msgs::encode(&Envelope {
            seq: 200 + i,
            stamp: 0.2,
            body: HandSample {
                position: [1.0, 0.0, -0.25],
                confidence: 1.0,
            },
        })
        .unwrap();
        put(&perception, keys.hand(&h), old).await;
    }
    let deadline = Instant::now() + Duration::from_secs(10);
    while (counters.malformed.count() < 16 || counters.refused_hands.count() < 2001)
        && Instant::now() < deadline
    {
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    assert_eq!(
        counters.malformed.count(),
        16,
        "5 hands, 5 goals, 5 events garbage + 1 NaN"
    );
    assert_eq!(counters.refused_hands.count(), 2001, "stale samples");
    assert_eq!(counters.refused_events.count(), 1, "unknown goal");
    // Still the same belief, still answering.
    let after =
        decode::<BeliefMsg>(get(&session, &keys.belief(&h)).await[0].as_ref().unwrap()).unwrap();
    assert_eq!(after.body.hand_seq, 30);

    stop_tx.send(()).unwrap();
    task.await.unwrap().unwrap();
}
