//! # hrc-arm-driver
//!
//! [`run`]: the service loop that feeds [`hrc_arm::Driver`] (commands, the control tick, ramps,
//! watchdog, e-stop, speed and separation monitoring, robot state; pure, and the very driver the
//! simulated study steps) from the bus and publishes its state. Nothing else lives here: the arm's
//! logic is `hrc-arm`'s.
//!
//! Keys: subscribes `hrc/{cell}/robot/{arm}/cmd`, `hrc/{cell}/robot/{arm}/estop` and
//! `hrc/{cell}/human/*/hand` (speed and separation monitoring, [`hrc_arm::ssm`]); publishes
//! `hrc/{cell}/robot/{arm}/state`; holds `hrc/{cell}/alive/arm-driver/{instance}`.

use hrc_arm::Driver;
use hrc_arm::backend::ArmBackend;
use hrc_msgs::ArmId;
use hrc_msgs::keys::Key;
use hrc_msgs::msg::{ArmCommand, ArmMode, EStopAction, EStopMsg, HandSample, RobotState};
use hrc_node::clock::Ticker;
use hrc_node::wire::{Qos, decode};
use hrc_node::{Clock, Node, NodeError, Publisher, Rejects};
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
    /// Samples on the e-stop key that are not a valid e-stop message. They are counted and logged
    /// like any bad input; they do not stop the arm (nor does anything but a valid engage).
    pub malformed_estop: Rejects,
}

impl Default for Counters {
    fn default() -> Self {
        Self {
            malformed: Rejects::new("malformed arm command"),
            refused: Rejects::new("arm command"),
            malformed_estop: Rejects::new("malformed e-stop"),
            malformed_hand: Rejects::new("malformed hand sample"),
        }
    }
}

/// Drive `arm` from the bus until `stop` resolves.
pub async fn run<B: ArmBackend>(
    node: &Node,
    arm: &ArmId,
    mut driver: Driver<B>,
    mut clock: Clock,
    counters: Arc<Counters>,
    stop: impl Future<Output = ()>,
) -> Result<(), NodeError> {
    let commands = node
        .session
        .declare_subscriber(node.keys.robot_cmd(arm))
        .await
        .map_err(|e| NodeError::Zenoh(e.to_string()))?;
    let estops = node
        .session
        .declare_subscriber(node.keys.estop(arm))
        .await
        .map_err(|e| NodeError::Zenoh(e.to_string()))?;
    // Speed and separation monitoring takes the hands straight from perception, not through
    // intent or the planner.
    let hands = node
        .session
        .declare_subscriber(node.keys.hands())
        .await
        .map_err(|e| NodeError::Zenoh(e.to_string()))?;
    let mut state: Publisher<RobotState> =
        Publisher::declare(&node.session, node.keys.robot_state(arm), Qos::Latest).await?;
    let period = 1.0 / driver.config().rate_hz;
    let every = (driver.config().rate_hz / driver.config().state_rate_hz)
        .round()
        .max(1.0) as u64;
    let _alive = node.announce().await?;
    tracing::info!(arm = %arm, rate_hz = driver.config().rate_hz, watchdog_ms = driver.config().watchdog * 1e3, "arm driver up");

    let mut ticker = Ticker::new(clock.now() + period, period);
    let mut ticks: u64 = 0;
    let mut last_mode = ArmMode::Holding;
    tokio::pin!(stop);
    loop {
        tokio::select! {
            biased;
            _ = &mut stop => break,
            sample = estops.recv_async() => {
                let Ok(sample) = sample else { break };
                match decode::<EStopMsg>(&sample) {
                    Ok(env) => {
                        let m = env.body;
                        match m.action {
                            EStopAction::Engage => tracing::error!(reason = %m.reason, "E-STOP engaged"),
                            EStopAction::Reset => tracing::warn!(reason = %m.reason, "e-stop reset"),
                        }
                        driver.estop(m.action, &m.reason);
                    }
                    Err(e) => counters.malformed_estop.reject(sample.key_expr().as_str(), e),
                }
            }
            sample = hands.recv_async() => {
                let Ok(sample) = sample else { break };
                let key = sample.key_expr().as_str();
                match (node.keys.parse(key), decode::<HandSample>(&sample)) {
                    (Some(Key::Hand(human)), Ok(env)) => {
                        driver.hand(&human, env.body.position.into(), clock.now());
                    }
                    (_, Err(e)) => counters.malformed_hand.reject(key, e),
                    (_, Ok(_)) => counters.malformed_hand.reject(key, "not a hand key of this cell"),
                }
            }
            sample = commands.recv_async() => {
                let Ok(sample) = sample else { break };
                match decode::<ArmCommand>(&sample) {
                    Ok(env) => {
                        if let Err(e) = driver.command(clock.now(), env) {
                            counters.refused.reject(sample.key_expr().as_str(), e);
                        }
                    }
                    Err(e) => counters.malformed.reject(sample.key_expr().as_str(), e),
                }
            }
            _ = clock.sleep_until(ticker.due()) => {
                let now = ticker.due();
                driver.tick(now, period);
                ticks += 1;
                if ticks.is_multiple_of(every) {
                    let st = driver.state();
                    if st.mode != last_mode {
                        match st.mode {
                            ArmMode::Moving | ArmMode::Holding => tracing::info!(mode = ?st.mode, "arm"),
                            _ => tracing::warn!(mode = ?st.mode, why = st.fault.as_deref().unwrap_or(""), "arm"),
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
