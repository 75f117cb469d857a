//! # hrc-arm-driver
//!
//! [`run`]: the service loop that feeds [`hrc_arm::Driver`] (commands, the control tick, ramps,
//! watchdog, e-stop, speed and separation monitoring, robot state; pure, and the very driver the
//! simulated study steps) from the bus and publishes its state. Nothing else lives here: the arm's
//! logic is `hrc-arm`'s.
//!
//! Keys: subscribes `hrc/{cell}/robot/{arm}/cmd`, `hrc/{cell}/robot/{arm}/estop` (engage),
//! `hrc/{cell}/robot/{arm}/operator` (the operator's reset and resume) and
//! `hrc/{cell}/human/*/hand` (speed and separation monitoring, [`hrc_arm::ssm`]); publishes
//! `hrc/{cell}/robot/{arm}/state`; holds `hrc/{cell}/alive/arm-driver/{instance}`.
//!
//! The e-stop's latch is kept in a [`latch::LatchFile`]: an engage stops the arm at the next tick
//! and is written and synced right after it, before the state that confirms it goes out; a reset
//! or a resume is written before it takes effect, and refused if it cannot be.
//!
//! With `--backend ros2` the arm is a ros2_control arm on the ROS 2 wire ([`ros2::Ros2Arm`], over
//! [`hrc_rmw`]); [`plausible`] says whether a joint state is one that arm could have sent.

pub mod latch;
pub mod plausible;
pub mod ros2;

use hrc_arm::Driver;
use hrc_arm::backend::ArmBackend;
use hrc_msgs::keys::Key;
use hrc_msgs::msg::{ArmCommand, ArmMode, EStopAction, EStopMsg, Fault, HandSample, RobotState};
use hrc_msgs::{ArmId, Envelope};
use hrc_node::clock::Ticker;
use hrc_node::wire::Qos;
use hrc_node::{Clock, Depth, Node, NodeError, Publisher, Received, Rejects, Subscriber};
use latch::LatchFile;
use std::future::Future;
use std::sync::Arc;

/// What the driver refused, for logs, status and tests.
#[derive(Debug)]
pub struct Counters {
    /// Samples on the command key that are not a valid command (bytes, version, kind, NaN).
    pub malformed: Rejects,
    /// Valid commands refused: out of order, expired on arrival, or while the e-stop is engaged.
    pub refused: Rejects,
    /// Hand samples that are not valid (bytes, NaN): the monitor goes on with the last good one,
    /// which goes stale.
    pub malformed_hand: Rejects,
    /// Samples on the e-stop key that are not a valid e-stop message (bytes, an older wire
    /// version, a reason too long). They are counted and logged, and they engage the e-stop: a
    /// stop is never lost for its wording.
    pub malformed_estop: Rejects,
    /// Valid e-stop messages not acted on: a reset or resume off the operator's key (which engages),
    /// a resume while engaged, a reset with nothing to reset, one the latch file could not take.
    pub refused_estop: Rejects,
    /// The latch file could not be written (an engage is tried again every [`LATCH_RETRY`]).
    pub latch_file: Rejects,
}

impl Default for Counters {
    fn default() -> Self {
        Self {
            malformed: Rejects::new("malformed arm command"),
            refused: Rejects::new("arm command"),
            malformed_estop: Rejects::new("malformed e-stop"),
            malformed_hand: Rejects::new("malformed hand sample"),
            refused_estop: Rejects::new("e-stop message"),
            latch_file: Rejects::new("latch file write"),
        }
    }
}

/// How often an engage the latch file could not take is written again, s.
pub const LATCH_RETRY: f64 = 0.1;

/// What the driver's loop waits for.
enum Input {
    Stop,
    /// The session closed under us.
    Closed,
    EStop(Received<Envelope<EStopMsg>>),
    Operator(Received<Envelope<EStopMsg>>),
    Hand(Received<Envelope<HandSample>>),
    Command(Received<Envelope<ArmCommand>>),
    /// The control period is up.
    Tick,
}

/// Drive `arm` from the bus until `stop` resolves, keeping the e-stop's latch in `latch` (`None`:
/// in memory only, for an embedded simulation whose driver lives as long as its trial).
pub async fn run<B: ArmBackend>(
    node: &Node,
    arm: &ArmId,
    mut driver: Driver<B>,
    mut clock: Clock,
    counters: Arc<Counters>,
    latch: Option<LatchFile>,
    stop: impl Future<Output = ()>,
) -> Result<(), NodeError> {
    let commands = Subscriber::declare(node, node.keys.robot_cmd(arm), Depth::All).await?;
    let estops = Subscriber::declare(node, node.keys.estop(arm), Depth::All).await?;
    let operator = Subscriber::declare(node, node.keys.operator(arm), Depth::All).await?;
    // The latch as the file has it: an engage is written after the tick that applies it.
    let mut kept = driver.latch().clone();
    // Speed and separation monitoring takes the hands straight from perception, not through
    // intent or the planner.
    let hands = Subscriber::declare(node, node.keys.hands(), Depth::All).await?;
    let mut state: Publisher<RobotState> =
        Publisher::declare(node, node.keys.robot_state(arm), Qos::Latest).await?;
    let period = 1.0 / driver.config().rate_hz;
    let every = (driver.config().rate_hz / driver.config().state_rate_hz)
        .round()
        .max(1.0) as u64;
    let _alive = node.announce().await?;
    tracing::info!(arm = %arm, rate_hz = driver.config().rate_hz, watchdog_ms = driver.config().watchdog * 1e3, "arm driver up");

    let mut ticker = Ticker::new(clock.now() + period, period);
    let mut ticks: u64 = 0;
    let mut last_mode = ArmMode::Holding;
    let mut retry_at = f64::NEG_INFINITY;
    let mut shown = driver.latch().clone();
    tokio::pin!(stop);
    loop {
        // In order of precedence (`biased`): a stop, the e-stop before anything else, the hands the
        // monitor needs before the commands it limits, and the control tick last. Each input above
        // the tick takes microseconds, so the soak's 800 hand samples a second leave the 2 ms tick on
        // time; a flood that starved it would leave the arm where it is, as only ticks move it.
        let input = tokio::select! {
            biased;
            _ = &mut stop => Input::Stop,
            r = estops.recv() => r.map_or(Input::Closed, Input::EStop),
            r = operator.recv() => r.map_or(Input::Closed, Input::Operator),
            r = hands.recv() => r.map_or(Input::Closed, Input::Hand),
            r = commands.recv() => r.map_or(Input::Closed, Input::Command),
            _ = clock.sleep_until(ticker.due()) => Input::Tick,
        };
        match input {
            Input::Stop | Input::Closed => break,
            Input::EStop(r) | Input::Operator(r) => {
                let key = r.key().to_owned();
                // Engaging is never refused for its stamp: a stop is always welcome.
                let operator = match node.keys.parse(&key) {
                    Some(Key::EStop(a)) if &a == arm => false,
                    Some(Key::Operator(a)) if &a == arm => true,
                    _ => {
                        counters
                            .malformed_estop
                            .reject(&key, format_args!("not an e-stop key of arm {arm}"));
                        continue;
                    }
                };
                let msg = match r.msg {
                    Ok(env) => Some(env),
                    Err(e) if !operator => {
                        // Whatever comes on the e-stop key stops the arm.
                        counters
                            .malformed_estop
                            .reject(&key, format_args!("{e}; engaging"));
                        driver.engage(&format!("an e-stop that did not decode: {e}"));
                        tracing::error!(error = %e, "E-STOP engaged by a message that did not decode");
                        None
                    }
                    Err(e) => {
                        counters.malformed_estop.reject(&key, e);
                        None
                    }
                };
                if let Some(env) = msg {
                    let m = env.body;
                    let before = driver.latch().clone();
                    match driver.estop(m.action, &m.reason, operator) {
                        Err(e) if driver.latch() != &before => {
                            counters
                                .refused_estop
                                .reject(&key, format_args!("{e}; engaging"));
                            tracing::error!(reason = %m.reason, "E-STOP engaged by a {:?} on the e-stop key", m.action)
                        }
                        Err(e) => counters.refused_estop.reject(&key, e),
                        Ok(()) if m.action == EStopAction::Clear => {
                            tracing::warn!(who = %m.reason, "the operator cleared the people the monitor had lost");
                            state.put(clock.now(), driver.state()).await?;
                        }
                        Ok(()) if m.action == EStopAction::Engage => {
                            tracing::error!(reason = %m.reason, "E-STOP engaged")
                        }
                        Ok(()) if driver.latch() == &before => {}
                        Ok(()) => {
                            // A release is kept on disk before it takes effect: none is lost
                            // to a crash, and none happens that a restart would not know of.
                            if let Some(file) = &latch
                                && let Err(e) = file.store(driver.latch())
                            {
                                counters.latch_file.reject(&key, &e);
                                counters
                                    .refused_estop
                                    .reject(&key, format_args!("{:?} not kept: {e}", m.action));
                                driver.set_latch(before);
                                continue;
                            }
                            kept = driver.latch().clone();
                            match m.action {
                                EStopAction::Reset => tracing::warn!(
                                    reason = %m.reason,
                                    "e-stop reset by the operator; holding until resumed"
                                ),
                                _ => tracing::warn!(reason = %m.reason, "resumed by the operator"),
                            }
                            state.put(clock.now(), driver.state()).await?;
                        }
                    }
                }
            }
            Input::Hand(r) => match node.keys.parse(r.key()) {
                Some(Key::Hand(human)) => {
                    if let Some(env) = node.horizon.accept(r, &counters.malformed_hand, &clock) {
                        // Stamped when the tracker saw it: a late sample goes stale sooner. The
                        // horizon refused one stamped too far ahead (its tolerance scaled by the
                        // clock's rate); one stamped less far ahead counts as seen now.
                        let (position, now) = (env.body.position.into(), clock.now());
                        let stamp = env.stamp.min(now);
                        let confidence = f64::from(env.body.confidence);
                        if let Err(e) = driver.hand(&human, position, confidence, stamp, now) {
                            counters.malformed_hand.reject(&node.keys.hand(&human), e);
                        }
                    }
                }
                _ => counters
                    .malformed_hand
                    .reject(r.key(), "not a hand key of this cell"),
            },
            Input::Command(r) => {
                let key = r.key().to_owned();
                if !matches!(node.keys.parse(&key), Some(Key::RobotCmd(a)) if &a == arm) {
                    counters.refused.reject(
                        &key,
                        format_args!("not the command key of arm {arm} of this cell"),
                    );
                    continue;
                }
                if let Some(env) = node.horizon.accept(r, &counters.malformed, &clock)
                    && let Err(e) = driver.command(clock.now(), env)
                {
                    counters.refused.reject(&key, e);
                }
            }
            Input::Tick => {
                let now = ticker.due();
                driver.tick(now, period);
                ticks += 1;
                // An engage, applied by the tick above, is kept on disk before it is confirmed; one
                // the file could not take is tried again every LATCH_RETRY, and the state says so.
                let engaged = driver.latch() != &kept;
                if engaged && now >= retry_at {
                    match latch.as_ref().map(|file| file.store(driver.latch())) {
                        Some(Err(e)) => {
                            counters.latch_file.reject(&node.keys.estop(arm), &e);
                            driver.set_latch_unkept(Some(latch::chain(&e)));
                            retry_at = now + LATCH_RETRY;
                        }
                        _ => {
                            driver.set_latch_unkept(None);
                            kept = driver.latch().clone();
                        }
                    }
                }
                // A new engage is confirmed at once, kept on disk or not (its state says which).
                let confirm = driver.latch() != &shown;
                if confirm || ticks.is_multiple_of(every) {
                    shown = driver.latch().clone();
                    let st = driver.state();
                    if st.mode != last_mode {
                        let why = st.fault.as_ref().map_or(String::new(), Fault::to_string);
                        match st.mode {
                            ArmMode::Moving | ArmMode::Holding => {
                                tracing::info!(mode = ?st.mode, "arm")
                            }
                            _ => tracing::warn!(mode = ?st.mode, why, "arm"),
                        }
                        last_mode = st.mode;
                    }
                    state.put(now, st).await?;
                }
                ticker.advance(clock.now());
            }
        }
    }
    // Leave the arm held: the last state says so.
    state.put(clock.now(), driver.state()).await?;
    Ok(())
}
