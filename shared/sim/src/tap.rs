//! What a simulated trial would have put on the bus, for `hrc study --record`: the same keys and
//! messages the deployed services publish (hands, beliefs, commands, robot state, task events, the
//! goal set) and the simulation's ground truth, handed to a [`Tap`] instead of a zenoh session.
//! Two differences: the commands name no hand sample (`hand_seq` is `None`: the study's policy
//! reads every person's latest sample), and robot state comes once a control tick.

use hrc_core::Vec3;
use hrc_core::predict::Belief;
use hrc_msgs::msg::{
    ArmCommand, BeliefMsg, GoalProb, GoalSet, GoalState, HandSample, Message, RobotState, SimTruth,
    TaskEvent, TaskEventMsg,
};
use hrc_msgs::{Envelope, GoalId, HumanId, IdError, Keys};
use hrc_scene::Scene;

/// Where a trial's messages go. Stamps are the trial's time, s.
pub trait Tap {
    /// Whether anything listens: a trial builds no message for a tap that does not.
    const ON: bool = true;
    fn put<M: Message>(&mut self, key: &str, env: Envelope<M>);
}

/// No tap.
pub struct NoTap;

impl Tap for NoTap {
    const ON: bool = false;
    fn put<M: Message>(&mut self, _: &str, _: Envelope<M>) {}
}

/// Names, keys and sequence numbers for one trial's messages.
pub(crate) struct Publish<'a, T: Tap> {
    tap: &'a mut T,
    keys: Keys,
    humans: Vec<HumanId>,
    goals: Vec<GoalId>,
    boxes: Vec<Vec3>,
    hand_seq: Vec<u64>,
    /// Per key, as each publisher of the stack numbers its own: goal sets, task events, robot
    /// state, truth (a gap in one is a lost message).
    seq: [u64; 4],
}

const GOALS: usize = 0;
const EVENTS: usize = 1;
const STATE: usize = 2;
const TRUTH: usize = 3;

impl<'a, T: Tap> Publish<'a, T> {
    pub(crate) fn new(
        tap: &'a mut T,
        keys: Keys,
        scene: &Scene,
        people: usize,
    ) -> Result<Self, IdError> {
        Ok(Self {
            tap,
            keys,
            humans: (1..=people).map(HumanId::numbered).collect(),
            // A scene may name goals that are not bus ids; only a trial that publishes needs them.
            goals: match T::ON {
                true => scene
                    .goals
                    .iter()
                    .map(|g| g.name.parse())
                    .collect::<Result<_, _>>()?,
                false => vec![],
            },
            boxes: scene.goal_positions(),
            hand_seq: vec![0; people],
            seq: [0; 4],
        })
    }

    fn next(&mut self, key: usize) -> u64 {
        self.seq[key] += 1;
        self.seq[key]
    }

    pub(crate) fn goal_set(&mut self, t: f64, tied: &[bool], stamped: &[bool]) {
        let body = GoalSet {
            goals: (0..self.goals.len())
                .map(|i| GoalState {
                    id: self.goals[i].clone(),
                    position: self.boxes[i].into(),
                    human_done: tied[i],
                    robot_done: stamped[i],
                })
                .collect(),
        };
        let seq = self.next(GOALS);
        self.tap.put(
            &self.keys.goals(),
            Envelope {
                seq,
                stamp: t,
                body,
            },
        );
    }

    pub(crate) fn event(&mut self, t: f64, event: TaskEvent) {
        let seq = self.next(EVENTS);
        let body = TaskEventMsg { event };
        self.tap.put(
            &self.keys.task_events(),
            Envelope {
                seq,
                stamp: t,
                body,
            },
        );
    }

    pub(crate) fn tied(&mut self, t: f64, human: usize, goal: usize) {
        let event = TaskEvent::Tied {
            human: self.humans[human].clone(),
            goal: self.goals[goal].clone(),
        };
        self.event(t, event);
    }

    pub(crate) fn goal(&self, goal: usize) -> GoalId {
        self.goals[goal].clone()
    }

    /// A tracked hand, and the belief it gave (over the goals not yet tied).
    pub(crate) fn hand(
        &mut self,
        t: f64,
        human: usize,
        position: Vec3,
        belief: &Belief,
        tied: &[bool],
    ) {
        self.hand_seq[human] += 1;
        let seq = self.hand_seq[human];
        let id = &self.humans[human];
        let body = HandSample {
            position: position.into(),
            confidence: 1.0,
        };
        self.tap.put(
            &self.keys.hand(id),
            Envelope {
                seq,
                stamp: t,
                body,
            },
        );
        let body = BeliefMsg {
            human: id.clone(),
            goals: self
                .goals
                .iter()
                .zip(belief.probs())
                .zip(tied)
                .filter(|(_, tied)| !**tied)
                .map(|((goal, &p), _)| GoalProb {
                    goal: goal.clone(),
                    p,
                })
                .collect(),
            hand_seq: seq,
            hand: position.into(),
        };
        self.tap.put(
            &self.keys.belief(id),
            Envelope {
                seq,
                stamp: t,
                body,
            },
        );
    }

    pub(crate) fn command(&mut self, env: Envelope<ArmCommand>) {
        self.tap.put(&self.keys.robot_cmd(&arm()), env);
    }

    pub(crate) fn robot_state(&mut self, t: f64, state: RobotState) {
        let seq = self.next(STATE);
        self.tap.put(
            &self.keys.robot_state(&arm()),
            Envelope {
                seq,
                stamp: t,
                body: state,
            },
        );
    }

    pub(crate) fn truth(&mut self, t: f64, body: SimTruth) {
        let seq = self.next(TRUTH);
        self.tap.put(
            &self.keys.sim_truth(),
            Envelope {
                seq,
                stamp: t,
                body,
            },
        );
    }
}

/// The arm of a simulated cell, as `hrc run` names it.
pub fn arm() -> hrc_msgs::ArmId {
    "wam".parse().expect("a valid id")
}
