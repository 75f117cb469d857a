//! # hrc-planner
//!
//! | module | what it holds |
//! |---|---|
//! | [`state`] | [`state::Planner`]: the policy and the stamping task, the inputs, the safe hold. No I/O |
//! | this file | [`run`]: the service loop at the control rate |
//!
//! Keys: subscribes `hrc/{cell}/belief/*`, `hrc/{cell}/robot/{arm}/state`, `hrc/{cell}/task/events`,
//! `hrc/{cell}/scene/goals` (to catch up on ties it missed) and the liveliness of
//! `hrc/{cell}/alive/intent/*`; publishes `hrc/{cell}/robot/{arm}/cmd` every tick (real-time
//! priority, express, dropped rather than late) and `hrc/{cell}/task/events`.
//!
//! It plans on every fresh belief at once, and at least once a control period: a command then answers
//! the hand sample it names (`hand_seq`) within microseconds of the belief arriving, instead of
//! waiting up to a period for the next tick.

pub mod state;

use hrc_msgs::msg::{ArmCommand, BeliefMsg, GoalSet, RobotState, TaskEventMsg};
use hrc_msgs::{ArmId, Service};
use hrc_node::clock::Ticker;
use hrc_node::wire::{Qos, decode};
use hrc_node::{Clock, Node, NodeError, Publisher, Rejects};
use state::Planner;
use std::collections::BTreeSet;
use std::future::Future;
use std::sync::Arc;
use zenoh::sample::SampleKind;

#[derive(Debug)]
pub struct Counters {
    pub malformed: Rejects,
    pub refused_beliefs: Rejects,
}

impl Default for Counters {
    fn default() -> Self {
        Self {
            malformed: Rejects::new("malformed sample"),
            refused_beliefs: Rejects::new("belief"),
        }
    }
}

fn zerr(e: impl std::fmt::Display) -> NodeError {
    NodeError::Zenoh(e.to_string())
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
    let beliefs = node
        .session
        .declare_subscriber(keys.beliefs())
        .await
        .map_err(zerr)?;
    let states = node
        .session
        .declare_subscriber(keys.robot_state(arm))
        .with(zenoh::handlers::RingChannel::new(1))
        .await
        .map_err(zerr)?;
    let events_in = node
        .session
        .declare_subscriber(keys.task_events())
        .await
        .map_err(zerr)?;
    let goals = node
        .session
        .declare_subscriber(keys.goals())
        .with(zenoh::handlers::RingChannel::new(1))
        .await
        .map_err(zerr)?;
    let intent = node
        .session
        .liveliness()
        .declare_subscriber(keys.alive_service(Service::Intent))
        .history(true)
        .await
        .map_err(zerr)?;
    let mut commands: Publisher<ArmCommand> =
        Publisher::declare(&node.session, keys.robot_cmd(arm), Qos::Command).await?;
    let mut events: Publisher<TaskEventMsg> =
        Publisher::declare(&node.session, keys.task_events(), Qos::Event).await?;
    let _alive = node.announce().await?;
    let period = 1.0 / planner.config().rate_hz;
    tracing::info!(algorithm = %planner.config().algorithm, rate_hz = planner.config().rate_hz, "planner up");

    let mut intents: BTreeSet<String> = BTreeSet::new();
    let mut ticker = Ticker::new(clock.now() + period, period);
    let mut held: Option<state::Hold> = None;
    tokio::pin!(stop);
    loop {
        tokio::select! {
            biased;
            _ = &mut stop => break,
            token = intent.recv_async() => {
                let Ok(token) = token else { break };
                let key = token.key_expr().as_str().to_owned();
                match token.kind() {
                    SampleKind::Put => { intents.insert(key); }
                    SampleKind::Delete => { intents.remove(&key); }
                }
                planner.set_intent_alive(!intents.is_empty());
            }
            sample = states.recv_async() => {
                let Ok(sample) = sample else { break };
                match decode::<RobotState>(&sample) {
                    Ok(env) => planner.on_robot_state(&env),
                    Err(e) => counters.malformed.reject(sample.key_expr().as_str(), e),
                }
            }
            sample = beliefs.recv_async() => {
                let Ok(sample) = sample else { break };
                match decode::<BeliefMsg>(&sample) {
                    Ok(env) => match planner.on_belief(&env) {
                        Ok(()) => {
                            let now = clock.now();
                            step(&mut planner, now, &mut commands, &mut events, &mut held).await?;
                            ticker = Ticker::new(now + period, period);
                        }
                        Err(e) => counters.refused_beliefs.reject(sample.key_expr().as_str(), e),
                    },
                    Err(e) => counters.malformed.reject(sample.key_expr().as_str(), e),
                }
            }
            sample = goals.recv_async() => {
                let Ok(sample) = sample else { break };
                match decode::<GoalSet>(&sample) {
                    Ok(env) => planner.on_goals(&env.body),
                    Err(e) => counters.malformed.reject(sample.key_expr().as_str(), e),
                }
            }
            sample = events_in.recv_async() => {
                let Ok(sample) = sample else { break };
                match decode::<TaskEventMsg>(&sample) {
                    Ok(env) => planner.on_event(&env.body.event),
                    Err(e) => counters.malformed.reject(sample.key_expr().as_str(), e),
                }
            }
            _ = clock.sleep_until(ticker.due()) => {
                step(&mut planner, ticker.due(), &mut commands, &mut events, &mut held).await?;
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
                expires: now + 1.0,
                hand_seq: None,
            },
        )
        .await?;
    Ok(())
}

/// One control step at cell time `now`: the command, any task event, and a log line when the hold
/// state changes.
async fn step(
    planner: &mut Planner,
    now: f64,
    commands: &mut Publisher<ArmCommand>,
    events: &mut Publisher<TaskEventMsg>,
    held: &mut Option<state::Hold>,
) -> Result<(), NodeError> {
    let (cmd, event) = planner.tick(now);
    commands.put(now, cmd).await?;
    if let Some(event) = event {
        tracing::info!(?event, "task");
        events.put(now, TaskEventMsg { event }).await?;
    }
    if planner.hold() != held.as_ref() {
        *held = planner.hold().cloned();
        match held {
            Some(why) => tracing::warn!(?why, "holding the arm"),
            None => tracing::info!("resuming"),
        }
    }
    Ok(())
}
