//! # hrc-planner
//!
//! [`run`]: the service loop at the control rate around [`hrc_cell::Planner`] (the policy and the
//! stamping task, the inputs, the safe hold; no I/O, and the same code the study steps).
//!
//! Keys: subscribes `hrc/{cell}/belief/*`, `hrc/{cell}/robot/{arm}/state`, `hrc/{cell}/task/events`,
//! `hrc/{cell}/scene/goals` (to catch up on ties it missed) and the liveliness of
//! `hrc/{cell}/alive/intent/*`; publishes `hrc/{cell}/robot/{arm}/cmd` every tick (real-time
//! priority, express, dropped rather than late) and `hrc/{cell}/task/events`.
//!
//! It plans as soon as beliefs arrive, and at least once a control period: a command then answers
//! the hand sample it names (`hand_seq`) within microseconds of the belief arriving, instead of
//! waiting up to a period for the next tick. Beliefs are kept newest-per-person
//! ([`hrc_node::LatestPerKey`]): whatever arrived while it planned is taken at once and planned on
//! once, so a plan that costs more than the time between beliefs never builds a queue. What it
//! folded in is counted in each command (`coalesced`), with the age of the oldest belief used.

use hrc_cell::planner::{self as state, Planner};
use hrc_msgs::msg::{ArmCommand, BeliefMsg, GoalSet, RobotState, TaskEventMsg};
use hrc_msgs::{ArmId, Envelope, Service};
use hrc_node::clock::Ticker;
use hrc_node::wire::Qos;
use hrc_node::{
    Clock, Depth, LatestPerKey, Node, NodeError, Publisher, Received, Rejects, Subscriber,
};
use std::collections::BTreeSet;
use std::future::Future;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use zenoh::sample::SampleKind;

#[derive(Debug)]
pub struct Counters {
    pub malformed: Rejects,
    pub refused_beliefs: Rejects,
    /// Beliefs older than `max_belief_age` when they came (the arm held on them).
    pub late_beliefs: Rejects,
    /// Beliefs a newer one of the same person replaced before the planner took them (coalesced).
    pub replaced_beliefs: AtomicU64,
}

impl Default for Counters {
    fn default() -> Self {
        Self {
            malformed: Rejects::new("malformed sample"),
            refused_beliefs: Rejects::new("belief"),
            late_beliefs: Rejects::new("late belief, holding the arm"),
            replaced_beliefs: AtomicU64::new(0),
        }
    }
}

/// The most people whose beliefs the planner holds (the soak runs up to 64): the cell's one bound
/// ([`hrc_msgs::presence`]). A belief of one more is refused and logged, and the arm holds:
/// someone in the cell would not be seen.
pub use hrc_msgs::presence::MAX_PEOPLE;

/// How long the planner's last command, a hold, stays valid as it stops (s, cell time): long
/// enough that a driver still running holds on it rather than on its watchdog's stop, short enough
/// that no planner started after it is overruled.
pub const FINAL_HOLD: f64 = 1.0;

/// What the planner's loop waits for.
enum Input {
    Stop,
    /// The session closed under us.
    Closed,
    /// Intent's liveliness token came or went.
    Intent(zenoh::sample::Sample),
    State(Received<Envelope<RobotState>>),
    /// The newest belief of every person whose belief changed.
    Beliefs,
    Goals(Received<Envelope<GoalSet>>),
    Event(Received<Envelope<TaskEventMsg>>),
    /// The control period is up.
    Tick,
}

/// Plan for `arm` until `stop` resolves.
pub async fn run(
    node: &Node,
    arm: &ArmId,
    mut planner: Planner,
    mut clock: Clock,
    counters: Arc<Counters>,
    stop: impl Future<Output = ()>,
) -> Result<(), NodeError> {
    let keys = &node.keys;
    let session = &node.session;
    let beliefs: LatestPerKey<Envelope<BeliefMsg>> =
        LatestPerKey::declare(node, keys.beliefs(), MAX_PEOPLE).await?;
    let mut batch = Vec::new();
    let mut replaced = 0;
    let states: Subscriber<Envelope<RobotState>> =
        Subscriber::declare(node, keys.robot_state(arm), Depth::Latest).await?;
    let events_in: Subscriber<Envelope<TaskEventMsg>> =
        Subscriber::declare(node, keys.task_events(), Depth::All).await?;
    let goals: Subscriber<Envelope<GoalSet>> =
        Subscriber::declare(node, keys.goals(), Depth::Latest).await?;
    let intent_key = keys.alive_service(Service::Intent);
    let intent = session
        .liveliness()
        .declare_subscriber(&intent_key)
        .history(true)
        .await
        .map_err(NodeError::zenoh("watch the liveliness of", &intent_key))?;
    let mut commands: Publisher<ArmCommand> =
        Publisher::declare(node, keys.robot_cmd(arm), Qos::Command).await?;
    let mut events: Publisher<TaskEventMsg> =
        Publisher::declare(node, keys.task_events(), Qos::Event).await?;
    let _alive = node.announce().await?;
    let period = 1.0 / planner.config().rate_hz;
    // This instance's commands are told apart from a predecessor's by it (the driver obeys a new
    // epoch at once, and refuses an old one).
    let epoch = hrc_node::draw_epoch();
    tracing::info!(algorithm = %planner.config().algorithm, rate_hz = planner.config().rate_hz, epoch = format_args!("{epoch:#x}"), "planner up");

    let mut intents: BTreeSet<String> = BTreeSet::new();
    let mut ticker = Ticker::new(clock.now() + period, period);
    let mut held: Option<state::Hold> = None;
    tokio::pin!(stop);
    loop {
        // Intent's token and the arm's state before beliefs (`biased`), so a plan uses both as they
        // are now; the control tick last, as a floor: a fresh belief plans at once and pushes it back.
        let input = tokio::select! {
            biased;
            _ = &mut stop => Input::Stop,
            t = intent.recv_async() => t.map_or(Input::Closed, Input::Intent),
            r = states.recv() => r.map_or(Input::Closed, Input::State),
            open = beliefs.recv(&mut batch) => if open { Input::Beliefs } else { Input::Closed },
            r = goals.recv() => r.map_or(Input::Closed, Input::Goals),
            r = events_in.recv() => r.map_or(Input::Closed, Input::Event),
            _ = clock.sleep_until(ticker.due()) => Input::Tick,
        };
        match input {
            Input::Stop | Input::Closed => break,
            Input::Intent(token) => {
                let key = token.key_expr().as_str().to_owned();
                match token.kind() {
                    SampleKind::Put => {
                        intents.insert(key);
                    }
                    SampleKind::Delete => {
                        intents.remove(&key);
                    }
                }
                planner.set_intent_alive(!intents.is_empty());
            }
            Input::State(r) => {
                if let Some(env) = node.horizon.accept(r, &counters.malformed, &clock) {
                    planner.on_robot_state(&env);
                }
            }
            Input::Beliefs => {
                let now = clock.now();
                let total = beliefs.replaced();
                planner.on_replaced(total - replaced);
                replaced = total;
                if beliefs.refused() > 0 {
                    planner.on_refused_person();
                }
                counters.replaced_beliefs.store(total, Ordering::Relaxed);
                let mut fresh = false;
                for r in batch.drain(..) {
                    let key = r.key().to_owned();
                    let Some(env) = node.horizon.accept(r, &counters.malformed, &clock) else {
                        continue;
                    };
                    match planner.on_belief(&env, now) {
                        Ok(arrival) => {
                            fresh = true;
                            if let state::Arrival::Late { age } = arrival {
                                counters.late_beliefs.reject(
                                    &key,
                                    format_args!(
                                        "{age:.3} s old, over the {} s bound",
                                        planner.config().timing.max_belief_age
                                    ),
                                );
                            }
                        }
                        Err(e) => counters.refused_beliefs.reject(&key, e),
                    }
                }
                if fresh {
                    step(
                        &mut planner,
                        (now, &clock, epoch),
                        &mut commands,
                        &mut events,
                        &mut held,
                    )
                    .await?;
                    ticker = Ticker::new(now + period, period);
                }
            }
            Input::Goals(r) => {
                if let Some(env) = node.horizon.accept(r, &counters.malformed, &clock) {
                    planner.on_goals(&env.body);
                }
            }
            Input::Event(r) => {
                if let Some(env) = node.horizon.accept(r, &counters.malformed, &clock) {
                    planner.on_event(&env.body.event);
                }
            }
            Input::Tick => {
                for gone in planner.forget_gone(ticker.due()) {
                    beliefs.forget(&keys.belief(&gone));
                    tracing::info!(human = %gone, "no belief for {} s: forgotten", planner.config().timing.forget_after);
                }
                step(
                    &mut planner,
                    (ticker.due(), &clock, epoch),
                    &mut commands,
                    &mut events,
                    &mut held,
                )
                .await?;
                ticker.advance(clock.now());
            }
        }
    }
    // Leave the arm held.
    let now = clock.now();
    commands
        .put(
            now,
            ArmCommand {
                action: hrc_msgs::msg::ArmAction::Hold,
                expires: now + FINAL_HOLD,
                hand_seq: None,
                belief_age: None,
                coalesced: 0,
                epoch,
            },
        )
        .await?;
    Ok(())
}

/// One control step at cell time `now`: the command, any task event, and a log line when the hold
/// state changes. The command's belief age is taken as it is sent, so it counts the plan's own time.
async fn step(
    planner: &mut Planner,
    (now, clock, epoch): (f64, &Clock, u64),
    commands: &mut Publisher<ArmCommand>,
    events: &mut Publisher<TaskEventMsg>,
    held: &mut Option<state::Hold>,
) -> Result<(), NodeError> {
    let (mut cmd, event) = planner.tick(now);
    cmd.epoch = epoch;
    if let Some(age) = &mut cmd.belief_age {
        *age += (clock.now() - now).max(0.0);
    }
    commands.put(now, cmd).await?;
    if let Some(event) = event {
        tracing::info!(?event, "task");
        events.put(now, TaskEventMsg { event }).await?;
    }
    if planner.hold() != held.as_ref() {
        *held = planner.hold().cloned();
        match held {
            // Waiting for the arm's first state is how every trial starts, not an event.
            Some(state::Hold::NoRobotState) => {
                tracing::info!("holding the arm until it reports its state")
            }
            Some(why) => tracing::warn!(?why, "holding the arm"),
            None => tracing::info!("resuming"),
        }
    }
    Ok(())
}
