//! What a simulated trial would have put on the bus, for `hrc study --record`: the same keys and
//! messages the deployed services publish (hands, beliefs, commands, robot state, task events, the
//! goal set) and the simulation's ground truth, handed to a [`Tap`] (hrc-msgs') instead of a zenoh
//! session. They are the messages intent and the planner gave in the trial; one difference from the stack:
//! robot state comes once a control tick.

use hrc_msgs::msg::{
    ArmCommand, BeliefMsg, GoalSet, HandSample, RobotState, SimTruth, TaskEvent, TaskEventMsg,
};
use hrc_msgs::tap::Tap;
use hrc_msgs::{Envelope, HumanId, Keys};

/// Keys and sequence numbers for one trial's messages.
pub(crate) struct Publish<'a, T: Tap> {
    tap: &'a mut T,
    keys: Keys,
    /// Per key, as each publisher of the stack numbers its own: goal sets, task events, truth
    /// (a gap in one is a lost message).
    seq: [u64; 3],
}

const GOALS: usize = 0;
const EVENTS: usize = 1;
const TRUTH: usize = 2;

impl<'a, T: Tap> Publish<'a, T> {
    pub(crate) fn new(tap: &'a mut T, keys: Keys) -> Self {
        Self {
            tap,
            keys,
            seq: [0; 3],
        }
    }

    fn next(&mut self, key: usize) -> u64 {
        self.seq[key] += 1;
        self.seq[key]
    }

    pub(crate) fn goal_set(&mut self, t: f64, body: GoalSet) {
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

    /// A tracked hand, as perception publishes it.
    pub(crate) fn hand(&mut self, human: &HumanId, env: Envelope<HandSample>) {
        self.tap.put(&self.keys.hand(human), env);
    }

    /// The belief intent gave for it.
    pub(crate) fn belief(&mut self, human: &HumanId, env: Envelope<BeliefMsg>) {
        self.tap.put(&self.keys.belief(human), env);
    }

    pub(crate) fn command(&mut self, env: Envelope<ArmCommand>) {
        self.tap.put(&self.keys.robot_cmd(&arm()), env);
    }

    pub(crate) fn robot_state(&mut self, env: Envelope<RobotState>) {
        self.tap.put(&self.keys.robot_state(&arm()), env);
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
