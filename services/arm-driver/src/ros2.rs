//! A ros2_control arm behind the arm driver ([`Ros2Arm`], an [`ArmBackend`]): joint states in from
//! its `joint_state_broadcaster` (`sensor_msgs/msg/JointState`), joint positions out to a
//! `forward_command_controller` of positions (`std_msgs/msg/Float64MultiArray` on
//! `/forward_position_controller/commands`).
//!
//! Why positions, not velocities or trajectories: the driver already makes every step (its
//! Cartesian controller, joint limiter, ramps, watchdog and speed and separation monitoring run at
//! 500 Hz), so what the arm needs is each step's target; a forwarded position holds where it is when
//! the stream stops (our driver killed, the link cut), where a forwarded velocity keeps moving
//! until the hardware's own timeout; and a `JointTrajectory` per 2 ms step would make the
//! controller re-plan 500 times a second for nothing.
//!
//! Joint states older than `arm.stale_after` are a fault ([`ArmBackend::fault`]): the driver then
//! sends nothing (the controller holds the last position) and shows the fault in its state until
//! they are fresh again. A joint state the arm could not have sent (another publisher's, or a jump
//! past the velocity limits: [`crate::plausible`]) is not followed: it latches a fault until the
//! driver restarts.

use crate::plausible::Plausible;
use hrc_arm::backend::ArmBackend;
use hrc_arm::wam::{Joints, VELOCITY_LIMITS};
use hrc_node::Rejects;
use hrc_rmw::Ros2Config;
use hrc_rmw::msgs::{Float64MultiArray, JointState, MultiArrayDimension, MultiArrayLayout};
use hrc_rmw::rmw::{self, RawSample, RmwError, RosNode};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use thiserror::Error;

/// What the arm backend refused or lost.
#[derive(Debug)]
pub struct ArmCounters {
    /// Joint states that are not valid (bytes, hash, attachment, order, NaN, a joint missing).
    pub joint_states: Rejects,
    /// Joint states that arrived faster than they were read (the newest always wins).
    pub dropped: AtomicU64,
    /// Commands that could not be put.
    pub commands_failed: Rejects,
    /// Valid joint states the arm could not have sent (another publisher's, a jump): each latches
    /// the backend's fault.
    pub implausible: Rejects,
}

impl Default for ArmCounters {
    fn default() -> Self {
        Self {
            joint_states: Rejects::new("ROS 2 joint state"),
            dropped: AtomicU64::new(0),
            commands_failed: Rejects::new("ROS 2 arm command"),
            implausible: Rejects::new("implausible ROS 2 joint state"),
        }
    }
}

/// The newest joint state followed and when it came, or why none is followed any more.
struct Latest {
    q: Joints,
    qd: Joints,
    at: Instant,
    /// The first implausible state's reason: from then on nothing is followed.
    latched: Option<String>,
}

/// One valid joint state: the driver's joints, its publisher and its header's stamp (s).
struct State {
    q: Joints,
    qd: Joints,
    gid: [u8; 16],
    seq: i64,
    stamp: f64,
}

/// Where each of the driver's joints is in a joint state's arrays: by name, as ros2_control does not
/// promise an order.
pub fn joints_by_name(names: &[String], msg: &JointState) -> Result<(Joints, Joints), String> {
    let mut q = Joints::zeros();
    let mut qd = Joints::zeros();
    for (j, name) in names.iter().enumerate() {
        let i = msg
            .name
            .iter()
            .position(|n| n == name)
            .ok_or_else(|| format!("joint {name} is not in the joint state"))?;
        q[j] = *msg
            .position
            .get(i)
            .ok_or_else(|| format!("joint {name} has no position"))?;
        qd[j] = msg.velocity.get(i).copied().unwrap_or(0.0);
    }
    Ok((q, qd))
}

/// The arm, as the driver sees it.
pub struct Ros2Arm {
    latest: Arc<Mutex<Latest>>,
    commands: tokio::sync::watch::Sender<Option<Joints>>,
    stale_after: Duration,
}

impl ArmBackend for Ros2Arm {
    fn joints(&self) -> (Joints, Joints) {
        let l = self.latest.lock().unwrap_or_else(|e| e.into_inner());
        (l.q, l.qd)
    }

    fn apply(&mut self, _qd: &Joints, q_next: &Joints, _dt: f64) {
        // The newest target only: if the publisher fell behind, an older one is worth nothing.
        self.commands.send_replace(Some(*q_next));
    }

    fn fault(&self) -> Option<String> {
        let latest = self.latest.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(why) = &latest.latched {
            return Some(why.clone());
        }
        let age = latest.at.elapsed();
        (age > self.stale_after).then(|| {
            format!(
                "joint states stale: the newest is {:.0} ms old (limit {:.0} ms)",
                age.as_secs_f64() * 1e3,
                self.stale_after.as_secs_f64() * 1e3
            )
        })
    }

    fn name(&self) -> &'static str {
        "ROS 2 arm (ros2_control)"
    }
}

#[derive(Debug, Error)]
pub enum ArmError {
    #[error(transparent)]
    Rmw(#[from] RmwError),
    #[error("no valid joint state on {topic} within {within:.1} s")]
    NoJointState { topic: String, within: f64 },
}

/// The tasks behind a [`Ros2Arm`]: joint states in, commands out. Dropping it stops them.
pub struct ArmLink {
    _node: Arc<RosNode>,
    tasks: Vec<tokio::task::JoinHandle<()>>,
}

impl Drop for ArmLink {
    fn drop(&mut self) {
        for t in &self.tasks {
            t.abort();
        }
    }
}

/// Connect to the arm on `session`: declare the node, its subscription and publisher, and wait for
/// the first valid joint state (the driver's rest posture is where the arm is).
pub async fn connect(
    session: &zenoh::Session,
    config: &Ros2Config,
    counters: Arc<ArmCounters>,
) -> Result<(Ros2Arm, ArmLink), ArmError> {
    let arm = &config.arm;
    let node =
        Arc::new(RosNode::declare(session, config.domain_id, &config.namespace, &arm.node).await?);
    let states_topic = config.resolve(&arm.joint_states, "", "");
    let command_topic = config.resolve(&arm.command, "", "");
    let (tx, rx) = flume::bounded::<RawSample>(64);
    let dropped = Arc::new(AtomicU64::new(0));
    let subscription = node
        .subscription::<JointState>(&states_topic, tx, dropped.clone())
        .await?;
    let mut publisher = node.publisher::<Float64MultiArray>(&command_topic).await?;

    // The first valid state, within the configured time: its publisher is the arm.
    let names = arm.joints.clone();
    let mut plausible = Plausible::new(Joints::from(VELOCITY_LIMITS));
    let within = Duration::from_secs_f64(arm.first_state_within);
    let deadline = tokio::time::Instant::now() + within;
    let first = loop {
        let raw = match tokio::time::timeout_at(deadline, rx.recv_async()).await {
            Ok(Ok(raw)) => raw,
            _ => {
                return Err(ArmError::NoJointState {
                    topic: states_topic,
                    within: arm.first_state_within,
                });
            }
        };
        match take_state(&raw, &names) {
            Ok(state) => match plausible.check(state.gid, state.seq, state.stamp, &state.q) {
                Ok(()) => break state,
                Err(why) => counters.implausible.reject(&raw.key, why),
            },
            Err(why) => counters.joint_states.reject(&raw.key, why),
        }
    };
    let latest = Arc::new(Mutex::new(Latest {
        q: first.q,
        qd: first.qd,
        at: Instant::now(),
        latched: None,
    }));

    let reader = {
        let latest = latest.clone();
        let counters = counters.clone();
        tokio::spawn(async move {
            let _subscription = subscription;
            while let Ok(raw) = rx.recv_async().await {
                counters
                    .dropped
                    .store(dropped.load(Ordering::Relaxed), Ordering::Relaxed);
                match take_state(&raw, &names) {
                    Ok(state) => follow(&latest, &mut plausible, state, &raw.key, &counters),
                    Err(why) => counters.joint_states.reject(&raw.key, why),
                }
            }
        })
    };
    let (commands, mut targets) = tokio::sync::watch::channel::<Option<Joints>>(None);
    let writer = {
        let counters = counters.clone();
        let names = arm.joints.clone();
        tokio::spawn(async move {
            while targets.changed().await.is_ok() {
                let Some(q) = *targets.borrow_and_update() else {
                    continue;
                };
                let msg = Float64MultiArray {
                    layout: MultiArrayLayout {
                        dim: vec![MultiArrayDimension {
                            label: "joints".into(),
                            size: names.len() as u32,
                            stride: names.len() as u32,
                        }],
                        data_offset: 0,
                    },
                    data: q.iter().copied().collect(),
                };
                if let Err(e) = publisher.put(&msg) {
                    counters.commands_failed.reject("arm command", e);
                }
            }
        })
    };
    tracing::info!(joint_states = %states_topic, command = %command_topic, "ROS 2 arm connected");
    Ok((
        Ros2Arm {
            latest,
            commands,
            stale_after: Duration::from_secs_f64(arm.stale_after),
        },
        ArmLink {
            _node: node,
            tasks: vec![reader, writer],
        },
    ))
}

/// The state in `raw`. Its order is judged by [`Plausible`], which faults on a state out of order
/// from the arm's GID, not here: an `rmw::Order` would drop the arm's own states as late after a
/// forged higher number, and follow the forger.
fn take_state(raw: &RawSample, names: &[String]) -> Result<State, String> {
    let (msg, a) =
        rmw::accept::<JointState>(raw, &mut rmw::Order::default()).map_err(|e| e.to_string())?;
    let (q, qd) = joints_by_name(names, &msg)?;
    let stamp = f64::from(msg.header.stamp.sec) + f64::from(msg.header.stamp.nanosec) * 1e-9;
    Ok(State {
        q,
        qd,
        gid: a.gid,
        seq: a.seq,
        stamp,
    })
}

/// Follow `state` if it is plausible; else latch the fault (counted), and follow nothing more.
fn follow(
    latest: &Mutex<Latest>,
    plausible: &mut Plausible,
    state: State,
    key: &str,
    counters: &ArmCounters,
) {
    let mut latest = latest.lock().unwrap_or_else(|e| e.into_inner());
    if latest.latched.is_some() {
        return;
    }
    match plausible.check(state.gid, state.seq, state.stamp, &state.q) {
        Ok(()) => {
            *latest = Latest {
                q: state.q,
                qd: state.qd,
                at: Instant::now(),
                latched: None,
            }
        }
        Err(why) => {
            tracing::error!(
                key,
                "ROS 2 arm faulted, latched until the driver restarts: {why}"
            );
            latest.latched = Some(why.to_string());
            counters.implausible.reject(key, why);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn joints_are_found_by_name_in_any_order() {
        let names: Vec<String> = (1..=7).map(|j| format!("j{j}")).collect();
        let mut msg = JointState {
            name: names.iter().rev().cloned().collect(),
            position: (0..7).map(f64::from).collect(),
            ..Default::default()
        };
        let (q, qd) = joints_by_name(&names, &msg).unwrap();
        assert_eq!(q[0], 6.0);
        assert_eq!(q[6], 0.0);
        assert_eq!(qd, Joints::zeros());
        msg.name[3] = "elbow".into();
        let err = joints_by_name(&names, &msg).unwrap_err();
        assert!(err.contains("j4"), "{err}");
    }
}
