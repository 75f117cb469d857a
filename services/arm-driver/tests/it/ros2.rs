//! The ROS 2 arm backend on a real zenoh session: a stand-in ros2_control arm puts joint states on
//! rmw_zenoh's keys (through our rmw layer, attachments and GIDs included) and the backend follows
//! them; a second publisher on the topic, or a jump past the velocity limits, faults it for good
//! and it follows nothing more.

use hrc_arm::backend::ArmBackend;
use hrc_arm::wam::{DOF, Joints, VELOCITY_LIMITS};
use hrc_arm_driver::ros2::{ArmCounters, ArmLink, Ros2Arm, connect};
use hrc_node::CommonArgs;
use hrc_rmw::Ros2Config;
use hrc_rmw::msgs::{Header, JointState, Time};
use hrc_rmw::rmw::{RosNode, RosPublisher};
use std::sync::Arc;
use std::time::{Duration, Instant};

fn joint_state(q: &Joints, t: f64) -> JointState {
    JointState {
        header: Header {
            stamp: Time::from_secs(t),
            frame_id: "base_link".into(),
        },
        name: (1..=DOF).map(|j| format!("wam_j{j}")).collect(),
        position: q.iter().copied().collect(),
        velocity: vec![0.0; DOF],
        effort: vec![],
    }
}

/// A stand-in arm that moves joint 1 at half its limit, stamping each state with the wall clock,
/// at 200 Hz until dropped; `jump` (rad) is added to joint 2 from when it is set.
struct Standin {
    task: tokio::task::JoinHandle<()>,
    jump: tokio::sync::watch::Sender<f64>,
    start: Joints,
    started: Instant,
}

impl Drop for Standin {
    fn drop(&mut self) {
        self.task.abort();
    }
}

impl Standin {
    fn unix_now() -> f64 {
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap()
            .as_secs_f64()
    }

    /// Where it is `elapsed` after its start.
    fn q_at(start: &Joints, elapsed: f64) -> Joints {
        let mut q = *start;
        q[0] += 0.5 * VELOCITY_LIMITS[0] * elapsed;
        q
    }

    fn start(mut publisher: RosPublisher<JointState>) -> Self {
        let start = Joints::from([0.1, 0.5, 0.0, 2.0, 0.0, 1.0, 0.0]);
        let (jump, jumps) = tokio::sync::watch::channel(0.0);
        let started = Instant::now();
        let task = tokio::spawn(async move {
            let mut tick = tokio::time::interval(Duration::from_millis(5));
            loop {
                tick.tick().await;
                let mut q = Self::q_at(&start, started.elapsed().as_secs_f64());
                q[1] += *jumps.borrow();
                publisher.put(&joint_state(&q, Self::unix_now())).unwrap();
            }
        });
        Self {
            task,
            jump,
            start,
            started,
        }
    }

    fn now(&self) -> Joints {
        Self::q_at(&self.start, self.started.elapsed().as_secs_f64())
    }
}

/// One session (a peer of its own, no network): the arm's node and the driver's backend on it.
async fn arm() -> (
    zenoh::Session,
    RosNode,
    Standin,
    Ros2Arm,
    ArmLink,
    Arc<ArmCounters>,
) {
    let args = CommonArgs::local("ros2arm".parse().unwrap());
    let session = zenoh::open(hrc_node::session::zenoh_config(&args).unwrap())
        .await
        .unwrap();
    let node = RosNode::declare(&session, 0, "/", "standin_arm")
        .await
        .unwrap();
    let standin = Standin::start(node.publisher::<JointState>("/joint_states").await.unwrap());
    let counters = Arc::new(ArmCounters::default());
    let (backend, link) = connect(&session, &Ros2Config::default(), counters.clone())
        .await
        .unwrap();
    (session, node, standin, backend, link, counters)
}

/// Wait, within a bound, until `done` holds of the backend.
async fn until(backend: &Ros2Arm, what: &str, done: impl Fn(&Ros2Arm) -> bool) {
    let deadline = Instant::now() + Duration::from_secs(5);
    while !done(backend) {
        assert!(Instant::now() < deadline, "{what} not within 5 s");
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
}

/// The good outcome the faults are seen against: the arm's own stream, moving, is followed.
async fn followed(standin: &Standin, backend: &Ros2Arm) {
    until(backend, "following the arm", |b| {
        (b.joints().0 - standin.now()).abs().max() < 0.01 && b.fault().is_none()
    })
    .await;
    let q0 = backend.joints().0[0];
    until(backend, "the arm moving on", |b| {
        b.joints().0[0] > q0 + 0.05
    })
    .await;
    assert_eq!(backend.fault(), None);
}

/// Not following any more: the arm moves on (0.1 rad of joint 1), the backend's joints do not.
async fn frozen(standin: &Standin, backend: &Ros2Arm) {
    let held = backend.joints().0;
    let moved_to = standin.now()[0] + 0.1;
    while standin.now()[0] < moved_to {
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    assert_eq!(backend.joints().0, held);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_second_publisher_on_the_joint_states_latches_a_fault() {
    let (session, _node, standin, backend, _link, counters) = arm().await;
    followed(&standin, &backend).await;

    // Another node's publisher puts one state, exactly where the arm is.
    let intruder = RosNode::declare(&session, 0, "/", "intruder")
        .await
        .unwrap();
    let mut other = intruder
        .publisher::<JointState>("/joint_states")
        .await
        .unwrap();
    other
        .put(&joint_state(&standin.now(), Standin::unix_now()))
        .unwrap();
    until(&backend, "the fault", |b| b.fault().is_some()).await;
    let fault = backend.fault().unwrap();
    assert!(fault.contains("second publisher"), "{fault}");
    assert_eq!(counters.implausible.count(), 1);
    // Latched: the arm's own states, still coming and plausible, are not followed.
    frozen(&standin, &backend).await;
    assert_eq!(backend.fault(), Some(fault));
    eprintln!("latched: {}", backend.fault().unwrap());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_jump_past_the_velocity_limit_latches_a_fault() {
    let (_session, _node, standin, backend, _link, counters) = arm().await;
    followed(&standin, &backend).await;

    // Joint 2 (0.75 rad/s) jumps 0.2 rad between two states 5 ms apart.
    standin.jump.send_replace(0.2);
    until(&backend, "the fault", |b| b.fault().is_some()).await;
    let fault = backend.fault().unwrap();
    assert!(fault.contains("joint 2 jumped"), "{fault}");
    assert_eq!(counters.implausible.count(), 1);
    // The jump itself was never followed, nor anything after it.
    assert!((backend.joints().0[1] - standin.start[1]).abs() < 1e-9);
    frozen(&standin, &backend).await;
    eprintln!("latched: {fault}");
}
