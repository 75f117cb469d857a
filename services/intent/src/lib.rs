//! # hrc-intent
//!
//! | module | what it holds |
//! |---|---|
//! The loop around [`hrc_cell::Intent`] (a goal predictor per person, the goal set, bounded
//! histories; no I/O, and the same code the study steps): [`run`], the service loop, and the
//! belief queryable.
//!
//! Keys: subscribes `hrc/{cell}/human/*/hand`, `hrc/{cell}/scene/goals`, `hrc/{cell}/task/events`
//! and `hrc/{cell}/task/input` (JSON from a console, pedal or button, turned into the task event it
//! stands for and published on `hrc/{cell}/task/events`);
//! publishes `hrc/{cell}/belief/{human}` on every hand sample (its seq is the hand sample's);
//! answers queries on `hrc/{cell}/belief/*`:
//!
//! - `hrc/{cell}/belief/{human}`: the current belief, postcard (Encoding `application/x-hrc-belief;v6`);
//! - `?format=json`: the same as JSON, `{"seq", "stamp", "body": {"human", "goals": [{"goal", "p"}], "hand_seq", "hand"}}`;
//! - `?history=SECONDS`: every belief of the last SECONDS, one reply each, oldest first. The replies
//!   share one key, so ask with `ConsolidationMode::None` (Python: `consolidation=zenoh.ConsolidationMode.NONE`),
//!   or zenoh hands you only the latest.

use hrc_cell::Intent;
use hrc_msgs::keys::Key;
use hrc_msgs::msg::{BeliefMsg, GoalSet, HandSample, Message, TaskEventMsg, TaskInputJson};
use hrc_msgs::{Envelope, HumanId};
use hrc_node::wire::{Inbox, Qos};
use hrc_node::{Clock, Node, NodeError, PerKey, Publisher, Received, Rejects};
use std::future::Future;
use std::sync::Arc;
use zenoh::bytes::Encoding;
use zenoh::key_expr::KeyExpr;

#[derive(Debug)]
pub struct Counters {
    pub malformed: Rejects,
    pub refused_hands: Rejects,
    pub refused_goals: Rejects,
    pub refused_events: Rejects,
    pub refused_inputs: Rejects,
    pub bad_queries: Rejects,
    /// People forgotten: unseen past the timeout, their belief publisher undeclared.
    pub forgotten: std::sync::atomic::AtomicU64,
}

impl Default for Counters {
    fn default() -> Self {
        Self {
            malformed: Rejects::new("malformed sample"),
            refused_hands: Rejects::new("hand sample"),
            refused_goals: Rejects::new("goal set"),
            refused_events: Rejects::new("task event"),
            refused_inputs: Rejects::new("task input"),
            bad_queries: Rejects::new("belief query"),
            forgotten: Default::default(),
        }
    }
}

/// What intent's loop waits for.
enum Input {
    Stop,
    /// The session closed under us.
    Closed,
    Goals(Received<Envelope<GoalSet>>),
    Event(Received<Envelope<TaskEventMsg>>),
    Hand(Received<Envelope<HandSample>>),
    Done(Received<TaskInputJson>),
    Query(zenoh::query::Query),
}

/// Inputs intent holds before delivery waits: hands, goal sets and events, in arrival order.
/// 8 people at 100 Hz fill it in over a second; intent answers each in microseconds.
const INBOX: usize = 1024;

/// Serve beliefs until `stop` resolves.
pub async fn run(
    node: &Node,
    mut intent: Intent,
    clock: Clock,
    counters: Arc<Counters>,
    stop: impl Future<Output = ()>,
) -> Result<(), NodeError> {
    let keys = &node.keys;
    // One queue for the three, in arrival order: a belief then depends only on what came before
    // its hand sample, and a replayed recording gives the recorded beliefs.
    let mut inbox = Inbox::new(INBOX);
    inbox
        .subscribe::<Envelope<GoalSet>>(node, keys.goals(), Input::Goals)
        .await?;
    inbox
        .subscribe::<Envelope<TaskEventMsg>>(node, keys.task_events(), Input::Event)
        .await?;
    inbox
        .subscribe::<Envelope<HandSample>>(node, keys.hands(), Input::Hand)
        .await?;
    inbox
        .subscribe::<TaskInputJson>(node, keys.task_input(), Input::Done)
        .await?;
    let mut events: Publisher<TaskEventMsg> =
        Publisher::declare(node, keys.task_events(), Qos::Event).await?;
    let queries = node.queryable(&keys.beliefs()).await?;
    let mut beliefs: PerKey<HumanId, BeliefMsg> = PerKey::new(Qos::Latest);
    let _alive = node.announce().await?;
    tracing::info!(goals = intent.has_goals(), "intent up");

    tokio::pin!(stop);
    loop {
        // Stop first (`biased`), then the bus's inputs in the order they arrived: a hand sample is
        // judged against the goals as they were when it came. Queries last. There is no tick:
        // intent answers what arrives.
        let input = tokio::select! {
            biased;
            _ = &mut stop => Input::Stop,
            i = inbox.recv() => i.unwrap_or(Input::Closed),
            q = queries.recv_async() => q.map_or(Input::Closed, Input::Query),
        };
        match input {
            Input::Stop | Input::Closed => break,
            Input::Goals(r) => {
                let key = r.key().to_owned();
                if let Some(env) = node.horizon.accept(r, &counters.malformed, &clock)
                    && let Err(e) = intent.set_goals(&env.body)
                {
                    counters.refused_goals.reject(&key, e);
                }
            }
            Input::Event(r) => {
                let key = r.key().to_owned();
                if let Some(env) = node.horizon.accept(r, &counters.malformed, &clock)
                    && let Err(e) = intent.on_event(&env.body.event)
                {
                    counters.refused_events.reject(&key, e);
                }
            }
            Input::Hand(r) => {
                let key = r.key().to_owned();
                let Some(Key::Hand(human)) = keys.parse(&key) else {
                    counters
                        .malformed
                        .reject(&key, "not a hand key of this cell");
                    continue;
                };
                let Some(env) = node.horizon.accept(r, &counters.malformed, &clock) else {
                    continue;
                };
                // People gone for good are forgotten, and so are their publishers.
                for gone in intent.forget_gone(env.stamp) {
                    beliefs.remove(&gone);
                    counters
                        .forgotten
                        .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    tracing::info!(human = %gone, "person gone: forgotten");
                }
                match intent.on_hand(&human, &env) {
                    Ok(belief) => {
                        beliefs
                            .get(node, &human, |h| keys.belief(h))
                            .await?
                            .put_envelope(&belief)
                            .await?;
                        if let Some(event) = intent.detect(&human, &env) {
                            tracing::info!(?event, "completion detector");
                            events.put(env.stamp, TaskEventMsg { event }).await?;
                        }
                    }
                    Err(e) => counters.refused_hands.reject(&key, e),
                }
            }
            Input::Done(r) => {
                let key = r.key().to_owned();
                let Some(input) = r.accept(&counters.refused_inputs) else {
                    continue;
                };
                match intent.on_input(&input) {
                    Ok(event) => {
                        tracing::info!(?event, "task input");
                        let now = intent
                            .newest_stamp()
                            .unwrap_or_else(hrc_node::clock::unix_now);
                        events.put(now, TaskEventMsg { event }).await?;
                    }
                    Err(e) => counters.refused_inputs.reject(&key, e),
                }
            }
            Input::Query(query) => answer(node, &intent, &counters, &query).await,
        }
    }
    Ok(())
}

/// Answer one belief query (see the crate docs for the forms).
async fn answer(node: &Node, intent: &Intent, counters: &Counters, query: &zenoh::query::Query) {
    let params = query.parameters();
    let json = match params.get("format") {
        None | Some("postcard") => false,
        Some("json") => true,
        Some(other) => {
            return refuse(
                counters,
                query,
                format!("unknown format {other:?}: postcard or json"),
            )
            .await;
        }
    };
    let history = match params.get("history").map(str::parse::<f64>) {
        None => None,
        Some(Ok(s)) if s.is_finite() && s >= 0.0 => Some(s),
        Some(_) => {
            return refuse(
                counters,
                query,
                "history must be a number of seconds, e.g. ?history=5".into(),
            )
            .await;
        }
    };
    for human in intent.people() {
        let key = node.keys.belief(human);
        let Ok(ke) = KeyExpr::try_from(key.as_str()) else {
            continue;
        };
        if !query.key_expr().intersects(&ke) {
            continue;
        }
        let beliefs: Vec<Envelope<BeliefMsg>> = match history {
            Some(s) => intent.history(human, s),
            None => intent.current(human).into_iter().cloned().collect(),
        };
        for b in beliefs {
            let result = if json {
                query
                    .reply(ke.clone(), hrc_msgs::to_json(&b))
                    .encoding(Encoding::APPLICATION_JSON)
                    .await
            } else {
                match hrc_msgs::encode(&b) {
                    Ok(bytes) => {
                        query
                            .reply(ke.clone(), bytes)
                            .encoding(Encoding::from(BeliefMsg::ENCODING))
                            .await
                    }
                    Err(e) => return refuse(counters, query, e.to_string()).await,
                }
            };
            if let Err(e) = result {
                tracing::debug!("belief reply failed: {e}");
            }
        }
    }
}

async fn refuse(counters: &Counters, query: &zenoh::query::Query, why: String) {
    counters.bad_queries.reject(query.key_expr().as_str(), &why);
    if let Err(e) = query.reply_err(why).await {
        tracing::debug!("error reply failed: {e}");
    }
}
