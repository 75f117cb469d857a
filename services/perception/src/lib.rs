//! # hrc-perception
//!
//! Hand samples for `hrc/{cell}/human/{human}/hand`, from one of three sources chosen at start-up
//! (swap sources by restarting perception alone; nothing else notices):
//!
//! - **sim** ([`hrc_world::source::SimPeople`]): the scene's simulated people, who see the arm through
//!   `hrc/{cell}/robot/{arm}/state`; hands as the scene's tracker gives them (its rate, noise,
//!   latency and dropouts; stamped with their frame's time); ties published as
//!   `tied` events on `hrc/{cell}/task/events`, and the goal set with its done flags on
//!   `hrc/{cell}/scene/goals` on every tie and once a second, so a restarted intent catches up.
//!   People are `h1`, `h2`, … in scene order.
//! - **replay** ([`run_replay`]): a track file (CSV `t,x,y,z` or JSON Lines), at recorded speed or
//!   scaled, optionally looping. Stamps are the track's own times (plus the loop offset), so intent
//!   computes exactly what `hrc predict` computes on the same file.
//! - **external** ([`run_external`]): a tracker outside our code puts JSON on
//!   `hrc/{cell}/tracker/{human}/hand`, `{"t": 1.23, "x": 0.4, "y": 0.1, "z": -0.25}` with an optional
//!   `"confidence"` in [0, 1]; perception validates it and republishes it, stamped with the cell clock.
//!   Malformed or non-finite messages are counted and dropped.
//! - **synthetic** ([`run_synthetic`]): one hand, or several (`--humans N`, spread along the round),
//!   going from box to box at any rate, stamped when it is published; the source of
//!   `hrc bench latency` and `hrc soak`.

use hrc_core::Vec3;
use hrc_msgs::keys::Key;
use hrc_msgs::msg::{GoalSet, HandSample, RobotState, TaskEvent, TaskEventMsg, TrackerJson};
use hrc_msgs::{ArmId, Envelope, HumanId};
use hrc_node::clock::Ticker;
use hrc_node::wire::Qos;
use hrc_node::{Clock, Depth, Node, NodeError, PerKey, Publisher, Received, Rejects, Subscriber};
use hrc_world::source::SimPeople;
use hrc_world::track::TrackSample;
use std::collections::BTreeMap;
use std::future::Future;
use std::sync::Arc;

#[derive(Debug)]
pub struct Counters {
    pub malformed: Rejects,
}

impl Default for Counters {
    fn default() -> Self {
        Self {
            malformed: Rejects::new("malformed sample"),
        }
    }
}

/// What the simulated source's loop waits for.
enum SimInput {
    Stop,
    /// The session closed under us.
    Closed,
    State(Received<Envelope<RobotState>>),
    Event(Received<Envelope<TaskEventMsg>>),
    /// Time for the people's next step.
    Step,
}

/// How often the goal set is published besides on every tie, so an intent started or restarted
/// mid-trial learns within a second which boxes are done (s, cell time).
pub const GOAL_SET_EVERY: f64 = 1.0;

/// A tracked person unseen this long (s) has left: forgotten, and their hand's publisher undeclared;
/// an outside tracker may feed at most this many at once. The cell's one presence rule
/// ([`hrc_msgs::presence`]).
pub use hrc_msgs::presence::{FORGET_AFTER, MAX_PEOPLE as MAX_TRACKED};

/// Before the arm reports where it is, the simulated people see it far away, above its base.
const TOOL_UNKNOWN: [f64; 3] = [0.0, 0.0, 1.0];

/// Run the simulated people at `rate_hz` (cell time) until `stop`; returns them, with the trial's
/// ground-truth metrics.
fn robot_event(people: &mut SimPeople, env: Option<Envelope<TaskEventMsg>>, now: f64) {
    let Some(env) = env else { return };
    // The robot finished when the planner says it did, not when the event reached us: on a loaded
    // machine it can arrive steps later (at 20× a few milliseconds of wall time are a tenth of a
    // second of cell time), and the truth's robot time would then disagree with the recording's
    // events. Never later than now: a planner's clock a little ahead is not the future.
    let at = if env.stamp.is_finite() {
        env.stamp.min(now)
    } else {
        now
    };
    match env.body.event {
        TaskEvent::Stamped { goal } => people.on_robot_event(Some(&goal), now),
        TaskEvent::RobotDone => people.on_robot_event(None, at),
        _ => {}
    }
}

/// With `publish_ties` false the people still tie their boxes, but say nothing of it: no `tied`
/// events and no goal sets, as in a real cell, where the completion detector, a pedal or a button
/// must tell (the truth still goes to `sim/truth`, for the metrics).
#[allow(clippy::too_many_arguments)]
pub async fn run_sim(
    node: &Node,
    arm: &ArmId,
    mut people: SimPeople,
    rate_hz: f64,
    publish_ties: bool,
    mut clock: Clock,
    counters: Arc<Counters>,
    stop: impl Future<Output = ()>,
) -> Result<SimPeople, NodeError> {
    let keys = &node.keys;
    let states: Subscriber<Envelope<RobotState>> =
        Subscriber::declare(node, keys.robot_state(arm), Depth::Latest).await?;
    let robot_events: Subscriber<Envelope<TaskEventMsg>> =
        Subscriber::declare(node, keys.task_events(), Depth::All).await?;
    let mut hands = BTreeMap::new();
    for id in people.people() {
        hands.insert(
            id.clone(),
            Publisher::<HandSample>::declare(node, keys.hand(id), Qos::Stream).await?,
        );
    }
    let mut events: Publisher<TaskEventMsg> =
        Publisher::declare(node, keys.task_events(), Qos::Event).await?;
    let mut goals: Publisher<hrc_msgs::msg::GoalSet> =
        Publisher::declare(node, keys.goals(), Qos::Latest).await?;
    // Only a simulation knows the truth; recorders keep it to score the trial exactly.
    let mut truth: Publisher<hrc_msgs::msg::SimTruth> =
        Publisher::declare(node, keys.sim_truth(), Qos::Stream).await?;
    let _alive = node.announce().await?;
    let period = 1.0 / rate_hz;
    let mut next_goals = clock.now();
    let mut tool = Vec3::from(TOOL_UNKNOWN);
    let mut ticker = Ticker::new(clock.now(), period);
    tokio::pin!(stop);
    loop {
        // Robot state and events first (`biased`), so a step sees the newest arm; they are rare next
        // to the 100 Hz step, which comes last.
        let input = tokio::select! {
            biased;
            _ = &mut stop => SimInput::Stop,
            r = states.recv() => r.map_or(SimInput::Closed, SimInput::State),
            r = robot_events.recv() => r.map_or(SimInput::Closed, SimInput::Event),
            _ = clock.sleep_until(ticker.due()) => SimInput::Step,
        };
        match input {
            SimInput::Stop | SimInput::Closed => {
                // The robot's news that has arrived counts (the robot done that ended the trial),
                // then the last step goes out again with the finish as known now; with dt = 0 it
                // adds nothing else to the metrics.
                while let Some(r) = robot_events.try_recv() {
                    robot_event(
                        &mut people,
                        node.horizon.accept(r, &counters.malformed, &clock),
                        clock.now(),
                    );
                }
                let mut last = people.truth();
                last.dt = 0.0;
                truth.put(clock.now(), last).await?;
                break;
            }
            SimInput::State(r) => {
                if let Some(env) = node.horizon.accept(r, &counters.malformed, &clock) {
                    tool = Vec3::from(env.body.tool);
                    people.set_robot(&env.body);
                }
            }
            SimInput::Event(r) => robot_event(
                &mut people,
                node.horizon.accept(r, &counters.malformed, &clock),
                clock.now(),
            ),
            SimInput::Step => {
                let now = ticker.due();
                let out = people.step(now, tool);
                // Stamped with the tracker frame's time: a late sample says how old it is.
                for (id, frame, sample) in out.samples {
                    if let Some(p) = hands.get_mut(&id) {
                        p.put(frame, sample).await?;
                    }
                }
                truth.put(now, people.truth()).await?;
                let tied = !out.events.is_empty();
                for event in out.events {
                    tracing::info!(?event, "person");
                    if publish_ties {
                        events.put(now, TaskEventMsg { event }).await?;
                    }
                }
                if publish_ties && (tied || now >= next_goals) {
                    goals.put(now, people.goal_set()).await?;
                    next_goals = now + GOAL_SET_EVERY;
                }
                ticker.advance(clock.now());
            }
        }
    }
    Ok(people)
}

/// Replay `samples` as `human`'s hand, `speed` times recorded speed, looping if asked, until `stop`
/// (or the end of the track).
pub async fn run_replay(
    node: &Node,
    human: &HumanId,
    samples: &[TrackSample],
    speed: f64,
    looping: bool,
    mut clock: Clock,
    stop: impl Future<Output = ()>,
) -> Result<(), NodeError> {
    let mut hands: Publisher<HandSample> =
        Publisher::declare(node, node.keys.hand(human), Qos::Stream).await?;
    let _alive = node.announce().await?;
    let (Some(first), Some(last)) = (samples.first(), samples.last()) else {
        return Ok(());
    };
    let span = last.sample.t - first.sample.t;
    // Between loops, one typical sample gap, so stamps keep increasing.
    let gap = if samples.len() > 1 {
        span / (samples.len() - 1) as f64
    } else {
        1.0
    };
    let start = clock.now();
    tokio::pin!(stop);
    for lap in 0u64.. {
        let offset = lap as f64 * (span + gap);
        for s in samples {
            let t = s.sample.t + offset;
            let due = start + (t - first.sample.t) / speed;
            tokio::select! {
                biased;
                _ = &mut stop => return Ok(()),
                _ = clock.sleep_until(due) => {}
            }
            let p = s.sample.position;
            // Numbered by line, plus a stride per lap, so seqs keep rising across laps.
            let seq = lap * LAP_STRIDE + s.line as u64;
            hands
                .put_envelope(&hrc_msgs::Envelope {
                    seq,
                    stamp: t,
                    body: HandSample {
                        position: [p.x, p.y, p.z],
                        confidence: 1.0,
                    },
                })
                .await?;
        }
        if !looping {
            break;
        }
    }
    Ok(())
}

const LAP_STRIDE: u64 = 1 << 32;

/// Seconds the synthetic hand takes from one box to the next.
const SYNTHETIC_LEG: f64 = 2.0;

/// Where the synthetic hand is at `t` seconds after it started: from box to box in order, easing in
/// and out, and round again.
pub fn synthetic_hand(boxes: &[Vec3], t: f64) -> Vec3 {
    let Some(&first) = boxes.first() else {
        return Vec3::zeros();
    };
    let legs = t.max(0.0) / SYNTHETIC_LEG;
    let leg = legs.floor();
    let from = boxes[leg as usize % boxes.len()];
    let to = boxes
        .get((leg as usize + 1) % boxes.len())
        .copied()
        .unwrap_or(first);
    let s = legs - leg;
    let ease = s * s * (3.0 - 2.0 * s);
    from + (to - from) * ease
}

/// Publish the synthetic hands of `humans` at `rate_hz` each until `stop`, among the goals of
/// `goals`, which are published too (at the start and once a second). The people are spread evenly
/// along the round of boxes. Each sample is stamped with the clock just before it is put, so a
/// subscriber on a synchronised clock can tell how long it travelled.
pub async fn run_synthetic(
    node: &Node,
    humans: &[HumanId],
    goals: GoalSet,
    rate_hz: f64,
    mut clock: Clock,
    stop: impl Future<Output = ()>,
) -> Result<(), NodeError> {
    let mut hands: Vec<Publisher<HandSample>> = Vec::with_capacity(humans.len());
    for human in humans {
        hands.push(Publisher::declare(node, node.keys.hand(human), Qos::Stream).await?);
    }
    let round = SYNTHETIC_LEG * goals.goals.len() as f64;
    let offsets: Vec<f64> = (0..humans.len())
        .map(|k| round * k as f64 / humans.len() as f64)
        .collect();
    let mut goal_pub: Publisher<GoalSet> =
        Publisher::declare(node, node.keys.goals(), Qos::Latest).await?;
    let boxes: Vec<Vec3> = goals.goals.iter().map(|g| Vec3::from(g.position)).collect();
    let _alive = node.announce().await?;
    let start = clock.now();
    let mut next_goals = start;
    let mut ticker = Ticker::new(start, 1.0 / rate_hz);
    tokio::pin!(stop);
    loop {
        tokio::select! {
            biased;
            _ = &mut stop => break,
            _ = clock.sleep_until(ticker.due()) => {
                let now = clock.now();
                if now >= next_goals {
                    goal_pub.put(now, goals.clone()).await?;
                    next_goals = now + GOAL_SET_EVERY;
                }
                for (publisher, offset) in hands.iter_mut().zip(&offsets) {
                    let p = synthetic_hand(&boxes, now - start + offset);
                    publisher.put(clock.now(), HandSample { position: p.into(), confidence: 1.0 }).await?;
                }
                ticker.advance(clock.now());
            }
        }
    }
    Ok(())
}

/// Validate and republish an external tracker's JSON until `stop`.
pub async fn run_external(
    node: &Node,
    clock: Clock,
    counters: Arc<Counters>,
    stop: impl Future<Output = ()>,
) -> Result<(), NodeError> {
    let keys = &node.keys;
    let tracker: Subscriber<TrackerJson> =
        Subscriber::declare(node, keys.trackers(), Depth::All).await?;
    let mut hands: PerKey<HumanId, HandSample> = PerKey::new(Qos::Stream);
    // When each tracked person was last seen: a person gone for good is forgotten, publisher and
    // all, and no more than `MAX_TRACKED` are followed at once.
    let mut seen: std::collections::BTreeMap<HumanId, f64> = Default::default();
    let _alive = node.announce().await?;
    tokio::pin!(stop);
    loop {
        let input = tokio::select! {
            biased;
            _ = &mut stop => None,
            r = tracker.recv() => r,
        };
        let Some(r) = input else { break };
        let Some(Key::Tracker(human)) = keys.parse(r.key()) else {
            counters
                .malformed
                .reject(r.key(), "not a tracker key of this cell");
            continue;
        };
        let Some(m) = r.accept(&counters.malformed) else {
            continue;
        };
        let now = clock.now();
        seen.retain(|h, at| {
            let here = now - *at <= FORGET_AFTER;
            if !here {
                hands.remove(h);
            }
            here
        });
        if !seen.contains_key(&human) && seen.len() >= MAX_TRACKED {
            counters.malformed.reject(
                &keys.tracker(&human),
                format_args!("more than {MAX_TRACKED} people tracked at once"),
            );
            continue;
        }
        seen.insert(human.clone(), now);
        let sample = HandSample {
            position: [m.x, m.y, m.z],
            confidence: m.confidence,
        };
        hands
            .get(node, &human, |h| keys.hand(h))
            .await?
            .put(clock.now(), sample)
            .await?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_synthetic_hand_goes_from_box_to_box_and_round_again() {
        let boxes = [
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(1.0, 1.0, 0.0),
        ];
        let at = |t: f64| synthetic_hand(&boxes, t);
        assert!((at(0.0) - boxes[0]).norm() < 1e-12);
        assert!((at(SYNTHETIC_LEG) - boxes[1]).norm() < 1e-12);
        assert!((at(3.0 * SYNTHETIC_LEG) - boxes[0]).norm() < 1e-12);
        // Continuous: no jumps between samples at 1 kHz.
        let mut t = 0.0;
        while t < 4.0 * SYNTHETIC_LEG {
            assert!((at(t + 1e-3) - at(t)).norm() < 2e-3, "jump at {t}");
            t += 1e-3;
        }
        assert_eq!(synthetic_hand(&[], 1.0), Vec3::zeros());
    }
}
