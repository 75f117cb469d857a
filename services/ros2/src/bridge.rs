//! The bridge's loop: the cell's streams out as ROS 2 topics, a ROS 2 tracker's hands in.
//!
//! | hrc key | ROS 2 topic (defaults) | type |
//! |---|---|---|
//! | `hrc/{cell}/robot/{arm}/state` → | `/hrc/{arm}/joint_states` | `sensor_msgs/msg/JointState` |
//! | `hrc/{cell}/human/{human}/hand` → | `/hrc/{human}/hand` | `geometry_msgs/msg/PointStamped` |
//! | `hrc/{cell}/belief/{human}` → | `/hrc/{human}/belief` | `sensor_msgs/msg/JointState` |
//! | `hrc/{cell}/task/events` → | `/hrc/task_events` | `std_msgs/msg/String` (JSON) |
//! | ← `hrc/{cell}/human/{human}/hand` | `/hrc/tracker/{human}/hand` | `geometry_msgs/msg/PointStamped` or `PoseStamped` |
//!
//! Hands in are stamped with their header's stamp (when the tracker saw them) and numbered with
//! their attachment's sequence number, as a tracker would number its samples; the person is the
//! topic's `{human}`. A sample that is not what it claims (bytes, type hash, attachment, order,
//! frame, NaN) is counted and dropped; nothing stops the bridge but its stop.

use crate::config::Ros2Config;
use crate::msgs::{
    Header, JointState, Point, PointStamped, PoseStamped, RosMessage, StringMsg, Time,
};
use crate::rmw::{self, RawSample, RmwError, RosNode, RosPublisher};
use hrc_msgs::keys::Key;
use hrc_msgs::msg::{BeliefMsg, HandSample, RobotState, TaskEventMsg};
use hrc_msgs::{ArmId, Envelope, HumanId};
use hrc_node::wire::{Inbox, Qos};
use hrc_node::{Node, NodeError, PerKey, Received, Rejects};
use serde::Serialize;
use std::collections::BTreeMap;
use std::future::Future;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use thiserror::Error;

#[derive(Debug, Error)]
pub enum BridgeError {
    #[error(transparent)]
    Node(#[from] NodeError),
    #[error(transparent)]
    Rmw(#[from] RmwError),
    #[error("people = [.. {0:?} ..] in the ROS 2 config: {1}")]
    Person(String, String),
}

/// What the bridge refused, by stream.
#[derive(Debug)]
pub struct Counters {
    /// hrc samples that are not valid messages.
    pub malformed: Rejects,
    /// ROS 2 hand samples refused (see [`rmw::Reject`], plus the frame and the person's name).
    pub hands_in: Rejects,
    /// ROS 2 hand samples the queue had no room for.
    pub hands_in_dropped: Arc<AtomicU64>,
}

impl Default for Counters {
    fn default() -> Self {
        Self {
            malformed: Rejects::new("malformed sample"),
            hands_in: Rejects::new("ROS 2 hand"),
            hands_in_dropped: Arc::new(AtomicU64::new(0)),
        }
    }
}

/// What went through, for the summary the bridge prints when it stops.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Stats {
    pub joint_states_out: u64,
    pub hands_out: u64,
    pub beliefs_out: u64,
    pub events_out: u64,
    pub hands_in: u64,
    pub hands_in_refused: u64,
    pub hands_in_dropped: u64,
    pub malformed: u64,
}

enum Input {
    Stop,
    Closed,
    State(Received<Envelope<RobotState>>),
    Hand(Received<Envelope<HandSample>>),
    Belief(Received<Envelope<BeliefMsg>>),
    Event(Received<Envelope<TaskEventMsg>>),
    RosHand(RawSample),
}

/// ROS 2 hand samples waiting for the bridge: 8 people at 100 Hz for over a second.
const HANDS_IN_QUEUE: usize = 1024;

/// The cell's samples the bridge holds before delivery waits.
const INBOX: usize = 4096;

/// Where `{human}` is among the chunks of the hands-in topic.
struct HandsIn {
    /// The topic with `*` for the person.
    pattern: String,
    /// Which `/`-separated chunk of the topic (without its leading `/`) names the person.
    chunk: usize,
}

impl HandsIn {
    fn new(config: &Ros2Config) -> Self {
        let pattern = config.resolve(&config.topics.hands_in, "", "*");
        let chunk = pattern
            .trim_start_matches('/')
            .split('/')
            .position(|c| c == "*")
            .expect("the config check asks for one {human}");
        Self { pattern, chunk }
    }

    fn person(&self, key: &str) -> Result<HumanId, String> {
        let topic = rmw::key_topic(key).ok_or("not a topic key")?;
        let name = topic
            .trim_start_matches('/')
            .split('/')
            .nth(self.chunk)
            .ok_or("no person in the topic")?;
        name.parse()
            .map_err(|e| format!("{name:?} does not name a person: {e}"))
    }
}

/// A hand from a ROS 2 tracker: who, and the hrc sample.
fn hand_in(
    raw: &RawSample,
    hands_in: &HandsIn,
    frame: &str,
    order: &mut BTreeMap<&'static str, rmw::Order>,
) -> Result<(HumanId, Envelope<HandSample>), String> {
    let human = hands_in.person(&raw.key)?;
    let pose = raw.key.contains(&crate::msgs::dds_name(PoseStamped::NAME));
    let (header, p, a) = if pose {
        let (m, a) = rmw::accept::<PoseStamped>(raw, order.entry("pose").or_default())
            .map_err(|e| e.to_string())?;
        (m.header, m.pose.position, a)
    } else {
        let (m, a) = rmw::accept::<PointStamped>(raw, order.entry("point").or_default())
            .map_err(|e| e.to_string())?;
        (m.header, m.point, a)
    };
    if !frame.is_empty() && header.frame_id != frame {
        return Err(format!(
            "frame {:?}, not the robot's base frame {frame:?}",
            header.frame_id
        ));
    }
    let seq = u64::try_from(a.seq).map_err(|_| format!("sequence number {} < 0", a.seq))?;
    Ok((
        human,
        Envelope {
            seq,
            stamp: header.stamp.as_secs(),
            body: HandSample {
                position: [p.x, p.y, p.z],
                confidence: 1.0,
            },
        },
    ))
}

/// The belief of a person as a `JointState`: a name per open goal, its probability as the position.
pub fn belief_msg(env: &Envelope<BeliefMsg>) -> JointState {
    JointState {
        header: Header {
            stamp: Time::from_secs(env.stamp),
            frame_id: env.body.human.to_string(),
        },
        name: env.body.goals.iter().map(|g| g.goal.to_string()).collect(),
        position: env.body.goals.iter().map(|g| g.p).collect(),
        velocity: vec![],
        effort: vec![],
    }
}

/// Publishers made on first use, one per arm or person.
struct Lazy<K, M> {
    publishers: BTreeMap<K, RosPublisher<M>>,
}

impl<K: Ord + Clone, M: RosMessage> Lazy<K, M> {
    fn new() -> Self {
        Self {
            publishers: BTreeMap::new(),
        }
    }

    async fn put(
        &mut self,
        ros: &RosNode,
        id: &K,
        topic: impl FnOnce() -> String,
        msg: &M,
    ) -> Result<(), RmwError> {
        if !self.publishers.contains_key(id) {
            let p = ros.publisher::<M>(&topic()).await?;
            self.publishers.insert(id.clone(), p);
        }
        self.publishers
            .get_mut(id)
            .expect("inserted above")
            .put(msg)
    }

    /// Undeclare the publisher of `id` (an arm or person gone).
    fn remove(&mut self, id: &K) {
        self.publishers.remove(id);
    }
}

/// An arm or person unseen this long is forgotten, topics and all, making room for new ones: the
/// cell's one presence rule ([`hrc_msgs::presence`]).
const FORGET_AFTER: std::time::Duration =
    std::time::Duration::from_secs(hrc_msgs::presence::FORGET_AFTER as u64);

/// The most arms and people the bridge makes topics for (a flood of made-up ids must not grow it).
const MAX_IDS: usize = 256;

/// Bridge the cell and ROS 2 until `stop`; what went through.
pub async fn run(
    node: &Node,
    config: &Ros2Config,
    counters: Arc<Counters>,
    stop: impl Future<Output = ()>,
) -> Result<Stats, BridgeError> {
    let keys = &node.keys;
    let session = &node.session;
    let wall = hrc_node::Clock::wall();
    let ros = RosNode::declare(session, config.domain_id, &config.namespace, &config.node).await?;

    let mut inbox = Inbox::new(INBOX);
    inbox
        .subscribe::<Envelope<RobotState>>(node, keys.robot_states(), Input::State)
        .await?;
    inbox
        .subscribe::<Envelope<HandSample>>(node, keys.hands(), Input::Hand)
        .await?;
    inbox
        .subscribe::<Envelope<BeliefMsg>>(node, keys.beliefs(), Input::Belief)
        .await?;
    inbox
        .subscribe::<Envelope<TaskEventMsg>>(node, keys.task_events(), Input::Event)
        .await?;

    let hands_in = HandsIn::new(config);
    let (tx, ros_hands) = flume::bounded(HANDS_IN_QUEUE);
    let _point_in = ros
        .subscription::<PointStamped>(
            &hands_in.pattern,
            tx.clone(),
            counters.hands_in_dropped.clone(),
        )
        .await?;
    let _pose_in = ros
        .subscription::<PoseStamped>(&hands_in.pattern, tx, counters.hands_in_dropped.clone())
        .await?;
    // The graph lists a subscription for each configured person from the start, so a tracker that
    // publishes only while someone subscribes starts at once; anyone else's, and a PoseStamped
    // tracker's, once their topic has carried a hand.
    let mut standing: BTreeMap<(HumanId, &'static str), zenoh::liveliness::LivelinessToken> =
        BTreeMap::new();
    for person in &config.people {
        let human: HumanId = person
            .parse()
            .map_err(|e| BridgeError::Person(person.clone(), format!("{e}")))?;
        let topic = config.resolve(&config.topics.hands_in, "", person);
        let token = ros.subscription_token::<PointStamped>(&topic).await?;
        standing.insert((human, PointStamped::NAME), token);
    }
    let mut announced: BTreeMap<(HumanId, &'static str), zenoh::liveliness::LivelinessToken> =
        BTreeMap::new();
    let mut order = BTreeMap::new();
    let mut hands_to_cell: PerKey<HumanId, HandSample> = PerKey::new(Qos::Stream);

    let mut joint_states: Lazy<ArmId, JointState> = Lazy::new();
    let mut hands: Lazy<HumanId, PointStamped> = Lazy::new();
    let mut beliefs: Lazy<HumanId, JointState> = Lazy::new();
    let events_topic = config.resolve(&config.topics.events, "", "");
    let mut events = ros.publisher::<StringMsg>(&events_topic).await?;
    let joint_names = config.arm.joints.clone();
    let mut stats = Stats::default();
    // Every arm and person with topics, and when the bridge last heard of them.
    let mut ids: BTreeMap<String, std::time::Instant> = BTreeMap::new();
    let mut next_sweep = std::time::Instant::now() + FORGET_AFTER;
    let _alive = node.announce().await?;
    tracing::info!(
        node = %config.node,
        namespace = %config.namespace,
        domain = config.domain_id,
        hands_in = %hands_in.pattern,
        "ROS 2 bridge up"
    );

    tokio::pin!(stop);
    loop {
        let input = tokio::select! {
            biased;
            _ = &mut stop => Input::Stop,
            r = ros_hands.recv_async() => r.map_or(Input::Closed, Input::RosHand),
            i = inbox.recv() => i.unwrap_or(Input::Closed),
        };
        // Whoever has been gone a while is forgotten: their publishers and tokens go.
        let now = std::time::Instant::now();
        if now >= next_sweep {
            next_sweep = now + std::time::Duration::from_secs(1);
            let gone: Vec<String> = ids
                .iter()
                .filter(|(_, at)| now.duration_since(**at) > FORGET_AFTER)
                .map(|(id, _)| id.clone())
                .collect();
            for id in gone {
                ids.remove(&id);
                if let Ok(h) = id.parse::<HumanId>() {
                    hands.remove(&h);
                    beliefs.remove(&h);
                    announced.retain(|(who, _), _| *who != h);
                    hands_to_cell.remove(&h);
                }
                if let Ok(a) = id.parse::<ArmId>() {
                    joint_states.remove(&a);
                }
                tracing::info!(id, "gone for {} s: forgotten", FORGET_AFTER.as_secs());
            }
        }
        // A new arm or person gets topics only while there is room for them.
        let mut room = |id: &str| {
            if let Some(at) = ids.get_mut(id) {
                *at = now;
                true
            } else if ids.len() < MAX_IDS {
                ids.insert(id.to_owned(), now);
                true
            } else {
                false
            }
        };
        match input {
            Input::Stop | Input::Closed => break,
            Input::State(r) => {
                let key = r.key().to_owned();
                let (Some(Key::RobotState(arm)), Some(env)) =
                    (keys.parse(&key), r.accept(&counters.malformed))
                else {
                    continue;
                };
                if !room(arm.as_str()) {
                    continue;
                }
                let msg = JointState {
                    header: Header {
                        stamp: Time::from_secs(env.stamp),
                        frame_id: config.frame_id.clone(),
                    },
                    name: joint_names.clone(),
                    position: env.body.joints.to_vec(),
                    velocity: env.body.joint_velocities.to_vec(),
                    effort: vec![],
                };
                let topic = || config.resolve(&config.topics.joint_states, arm.as_str(), "");
                joint_states.put(&ros, &arm, topic, &msg).await?;
                stats.joint_states_out += 1;
            }
            Input::Hand(r) => {
                let key = r.key().to_owned();
                let (Some(Key::Hand(human)), Some(env)) =
                    (keys.parse(&key), r.accept(&counters.malformed))
                else {
                    continue;
                };
                if !room(human.as_str()) {
                    continue;
                }
                let [x, y, z] = env.body.position;
                let msg = PointStamped {
                    header: Header {
                        stamp: Time::from_secs(env.stamp),
                        frame_id: config.frame_id.clone(),
                    },
                    point: Point { x, y, z },
                };
                let topic = || config.resolve(&config.topics.hand, "", human.as_str());
                hands.put(&ros, &human, topic, &msg).await?;
                stats.hands_out += 1;
            }
            Input::Belief(r) => {
                let key = r.key().to_owned();
                let (Some(Key::Belief(human)), Some(env)) =
                    (keys.parse(&key), r.accept(&counters.malformed))
                else {
                    continue;
                };
                if !room(human.as_str()) {
                    continue;
                }
                let topic = || config.resolve(&config.topics.belief, "", human.as_str());
                beliefs.put(&ros, &human, topic, &belief_msg(&env)).await?;
                stats.beliefs_out += 1;
            }
            Input::Event(r) => {
                let Some(env) = r.accept(&counters.malformed) else {
                    continue;
                };
                events.put(&StringMsg {
                    data: hrc_msgs::to_json(&env),
                })?;
                stats.events_out += 1;
            }
            Input::RosHand(raw) => match hand_in(&raw, &hands_in, &config.frame_id, &mut order) {
                Ok((human, env)) => {
                    // A header stamped ahead of now would keep this hand fresh after it is gone
                    // (ROS 2 stamps are wall time; a `use_sim_time` tracker's are behind it).
                    if !node.horizon.admits(&raw.key, env.stamp, &wall) {
                        continue;
                    }
                    if !room(human.as_str()) {
                        counters.hands_in.reject(&raw.key, "too many people");
                        continue;
                    }
                    let pose = raw.key.contains(&crate::msgs::dds_name(PoseStamped::NAME));
                    let kind = if pose {
                        PoseStamped::NAME
                    } else {
                        PointStamped::NAME
                    };
                    let id = (human.clone(), kind);
                    if !standing.contains_key(&id) && !announced.contains_key(&id) {
                        let topic = config.resolve(&config.topics.hands_in, "", human.as_str());
                        let token = if pose {
                            ros.subscription_token::<PoseStamped>(&topic).await?
                        } else {
                            ros.subscription_token::<PointStamped>(&topic).await?
                        };
                        announced.insert(id, token);
                    }
                    hands_to_cell
                        .get(node, &human, |h| keys.hand(h))
                        .await?
                        .put_envelope(&env)
                        .await?;
                    stats.hands_in += 1;
                }
                Err(why) => counters.hands_in.reject(&raw.key, why),
            },
        }
    }
    stats.hands_in_refused = counters.hands_in.count();
    stats.hands_in_dropped = counters.hands_in_dropped.load(Ordering::Relaxed);
    stats.malformed = counters.malformed.count();
    Ok(stats)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msgs;
    use crate::rmw::Attachment;

    #[test]
    fn a_hand_in_names_its_person_by_topic_and_keeps_its_stamp_and_number() {
        let config = Ros2Config::default();
        let hands_in = HandsIn::new(&config);
        assert_eq!(hands_in.pattern, "/hrc/tracker/*/hand");
        let raw = |topic: &str, frame: &str, seq: i64| RawSample {
            key: rmw::topic_key::<PointStamped>(0, topic),
            payload: msgs::encode(&PointStamped {
                header: Header {
                    stamp: Time {
                        sec: 12,
                        nanosec: 500_000_000,
                    },
                    frame_id: frame.into(),
                },
                point: Point {
                    x: 0.5,
                    y: 0.1,
                    z: 0.0,
                },
            }),
            attachment: Some(
                Attachment {
                    seq,
                    source_timestamp: 0,
                    gid: [1; 16],
                }
                .to_bytes()
                .to_vec(),
            ),
        };
        let mut order = BTreeMap::new();
        let (who, env) = hand_in(
            &raw("/hrc/tracker/h2/hand", "base_link", 3),
            &hands_in,
            "base_link",
            &mut order,
        )
        .unwrap();
        assert_eq!(who.as_str(), "h2");
        assert_eq!((env.seq, env.stamp), (3, 12.5));
        assert_eq!(env.body.position, [0.5, 0.1, 0.0]);
        let wrong_frame = hand_in(
            &raw("/hrc/tracker/h2/hand", "camera", 4),
            &hands_in,
            "base_link",
            &mut order,
        );
        assert!(wrong_frame.unwrap_err().contains("camera"));
        let bad_name = hand_in(
            &raw("/hrc/tracker/H!/hand", "base_link", 5),
            &hands_in,
            "base_link",
            &mut order,
        );
        assert!(bad_name.is_err());
    }
}
