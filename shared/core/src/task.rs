//! The robot's task (paper §IV-A): a stamping action per box — reach from home, stamp (a dwell at the
//! box), retract home — repeated until every box is stamped. Every policy drives the reach phase;
//! stamping and retracting are the same for all of them.
//!
//! Beyond the paper, the task hears the arm's protective stop (issue 25): an approach or a stamp
//! whose box a tracked hand has entered (within `yield_radius`), that has been held in a protective
//! stop for `stop_patience`, or an approach that gains nothing on its box for `stall_time`, is
//! given up ([`TaskEvent::Abandoned`]). The box is closed to every policy until no hand is at it and
//! `retry_after` has passed, and the policy chooses again. Without it an approach ends only within
//! `arrive_tolerance` of its box, so a hand at the box holds the arm against it for as long as the
//! person stays.

use crate::Vec3;
use crate::cost::{Attractor, clamp_speed};
use crate::policy::{People, Policy, PolicyInput};
use crate::precedence::{Agent, Precedence};
use crate::restrict::RestrictionSet;
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TaskConfig {
    /// Where each stamping action starts and ends.
    pub home: [f64; 3],
    /// The arm's Cartesian speed limit for the marker tip, m/s.
    pub max_speed: f64,
    /// How long pressing the stamp takes, s.
    pub stamp_time: f64,
    /// How close to a box or to home counts as there, m.
    pub arrive_tolerance: f64,
    /// Within this of a box the policy is asked whether to commit to it; the final approach is then
    /// part of stamping, m. Near a goal its pull is weak (the quadratic part of the cost), so a robot
    /// hedging between goals could otherwise hover just short of a box for as long as the belief
    /// stays split.
    pub commit_radius: f64,
    /// Whether the robot waits for task precedence ([`crate::precedence`]): `false` lets it ignore
    /// the scene's order, which shows that the study sees the violations that follow.
    pub follow_precedence: bool,
    /// The far-field action of one goal, in units of `max_speed`. Above 1 the arm runs at its limit
    /// until the belief-weighted actions disagree by more than this factor (the `λ` of the action cost).
    pub decisiveness: f64,
    /// A tracked hand this close to the box the robot approaches or stamps makes it give the box
    /// up: the person is working there (0: never), m. The hindsight policy's `occupied_radius`.
    pub yield_radius: f64,
    /// A protective stop this long during an approach or a stamp gives the box up (0: never), s.
    /// Half a second: longer than a hand passing by, and what ISO/TS 15066 lets a contact last
    /// before it counts as quasi-static (the driver starts to back away then too).
    pub stop_patience: f64,
    /// An approach that gains less than 5 mm on its box for this long is given up (0: never), s.
    pub stall_time: f64,
    /// A box given up stays closed to the policies this long at least, and until no hand is within
    /// `yield_radius` of it, s.
    pub retry_after: f64,
}

impl Default for TaskConfig {
    fn default() -> Self {
        Self {
            home: [0.30, 0.0, 0.05],
            max_speed: 0.12,
            stamp_time: 2.5,
            arrive_tolerance: 0.01,
            commit_radius: 0.07,
            decisiveness: 2.0,
            follow_precedence: true,
            yield_radius: 0.1,
            stop_patience: 0.5,
            stall_time: 2.0,
            retry_after: 1.0,
        }
    }
}

impl TaskConfig {
    pub fn home(&self) -> Vec3 {
        Vec3::from(self.home)
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Phase {
    Reach,
    /// Committed to `goal`: the final approach.
    Approach {
        goal: usize,
    },
    Stamp {
        goal: usize,
        until: f64,
    },
    Retract {
        goal: usize,
    },
    Done,
}

/// What happened this tick, for task events.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum TaskEvent {
    /// The robot committed to a box: it will stamp it now.
    Committed { goal: usize },
    /// The robot reached the box and started stamping it.
    StampStarted { goal: usize },
    /// The box is stamped.
    Stamped { goal: usize },
    /// Every box is stamped and the robot is home.
    RobotDone,
    /// The robot gave up its approach to, or its stamp of, a box; it chooses again.
    Abandoned { goal: usize },
}

/// Why an approach or a stamp was given up.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GiveUp {
    /// A tracked hand came within `yield_radius` of the box.
    HandAtBox,
    /// The arm was in a protective stop for `stop_patience`.
    ProtectiveStop,
    /// The approach gained nothing for `stall_time`.
    NoProgress,
}

/// The arm as the task sees it at a tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmNow {
    pub tool: Vec3,
    /// The driver is in a protective stop (robot state's mode).
    pub protective_stop: bool,
}

/// How far an approach must gain on its box to count as progress, m.
const PROGRESS: f64 = 0.005;

/// The stamping task, driven one control tick at a time.
#[derive(Clone, Debug)]
pub struct StampTask {
    config: TaskConfig,
    targets: Vec<Vec3>,
    achieved: Vec<bool>,
    /// Achieved, or not yet available (task precedence): what the policies may not pursue.
    closed: Vec<bool>,
    /// Whether precedence allows each goal yet (all true without precedence).
    available: Vec<bool>,
    phase: Phase,
    attractor: Attractor,
    /// Per goal, while it stays closed: when the robot gave it up, and how many boxes it had
    /// stamped then.
    given_up: Vec<Option<(f64, usize)>>,
    /// Since when the arm has been in a protective stop.
    stopped_since: Option<f64>,
    /// The closest the approach came to its box, and when.
    best: Option<(f64, f64)>,
    /// Why the last box was given up, and how many were.
    last_give_up: Option<GiveUp>,
    gave_up: usize,
}

impl StampTask {
    pub fn new(config: TaskConfig, targets: Vec<Vec3>, attractor: Attractor) -> Self {
        let n = targets.len();
        Self {
            config,
            targets,
            achieved: vec![false; n],
            closed: vec![false; n],
            available: vec![true; n],
            phase: Phase::Reach,
            attractor,
            given_up: vec![None; n],
            stopped_since: None,
            best: None,
            last_give_up: None,
            gave_up: 0,
        }
    }

    /// Why the last approach or stamp was given up, if one was.
    pub fn last_give_up(&self) -> Option<GiveUp> {
        self.last_give_up
    }

    /// Approaches and stamps given up so far.
    pub fn gave_up(&self) -> usize {
        self.gave_up
    }

    pub fn phase(&self) -> Phase {
        self.phase
    }
    pub fn achieved(&self) -> &[bool] {
        &self.achieved
    }
    pub fn targets(&self) -> &[Vec3] {
        &self.targets
    }
    pub fn is_done(&self) -> bool {
        self.phase == Phase::Done
    }

    /// Which goals task precedence allows the robot yet ([`crate::precedence`]); goals not
    /// available are closed to every policy until they are. Availability only grows as work is
    /// done, so a goal the arm is already committed to stays available.
    pub fn set_available(&mut self, available: &[bool]) {
        let n = self.achieved.len();
        self.available.clear();
        let missing = std::iter::repeat(true);
        self.available
            .extend(available.iter().copied().chain(missing).take(n));
        self.close();
    }

    fn close(&mut self) {
        let lanes = self
            .closed
            .iter_mut()
            .zip(&self.achieved)
            .zip(&self.available)
            .zip(&self.given_up);
        for (((closed, &achieved), &available), given_up) in lanes {
            *closed = achieved || !available || given_up.is_some();
        }
    }

    /// Follow task precedence: the robot's goals whose prerequisites are not done yet (`tied` by
    /// the people, or stamped by the robot) are closed. Nothing to do without precedence, or when
    /// the task is told not to follow it.
    pub fn follow_precedence(&mut self, order: &Precedence, tied: &[bool]) {
        if order.is_empty() || !self.config.follow_precedence {
            return;
        }
        let mut available = std::mem::take(&mut self.available);
        order.available_to(Agent::Robot, tied, &self.achieved, &mut available);
        self.available = available;
        self.close();
    }

    /// Goal `i` was done elsewhere (stamped by hand, reported on the task input): never reach for
    /// it again; if the arm was on its way there or stamping it, it goes back to choosing.
    pub fn mark_achieved(&mut self, i: usize) {
        if i >= self.achieved.len() || self.achieved[i] {
            return;
        }
        self.achieved[i] = true;
        self.closed[i] = true;
        if matches!(self.phase, Phase::Approach { goal } | Phase::Stamp { goal, .. } if goal == i) {
            self.phase = Phase::Reach;
        }
    }

    /// One control tick: the commanded end-effector velocity and what happened.
    pub fn step(
        &mut self,
        t: f64,
        arm: ArmNow,
        people: People,
        restrictions: &RestrictionSet,
        policy: &mut dyn Policy,
    ) -> (Vec3, Option<TaskEvent>) {
        let ee = arm.tool;
        let tol = self.config.arrive_tolerance;
        let home = self.config.home();
        self.stopped_since = match (arm.protective_stop, self.stopped_since) {
            (true, since) => since.or(Some(t)),
            (false, _) => None,
        };
        self.reopen(t, people.hands);
        if let Some(goal) = self.give_up(t, ee, people.hands) {
            policy.on_abandoned(goal);
            self.phase = Phase::Reach;
            self.best = None;
            return (Vec3::zeros(), Some(TaskEvent::Abandoned { goal }));
        }
        match self.phase {
            Phase::Reach => {
                let input = PolicyInput {
                    t,
                    ee,
                    people,
                    targets: &self.targets,
                    achieved: &self.closed,
                    restrictions,
                    home,
                };
                let near = input
                    .open_goals()
                    .find(|&r| (ee - self.targets[r]).norm() <= self.config.commit_radius);
                if let Some(r) = near
                    && policy.may_commit(&input, r)
                {
                    self.phase = Phase::Approach { goal: r };
                    self.best = Some(((ee - self.targets[r]).norm(), t));
                    return (
                        self.toward(ee, self.targets[r]),
                        Some(TaskEvent::Committed { goal: r }),
                    );
                }
                if input.open_goals().next().is_none() {
                    self.phase = Phase::Retract { goal: usize::MAX };
                    return (self.toward(ee, home), None);
                }
                (
                    clamp_speed(policy.reach(&input), self.config.max_speed),
                    None,
                )
            }
            Phase::Approach { goal } => {
                if (ee - self.targets[goal]).norm() <= tol {
                    self.phase = Phase::Stamp {
                        goal,
                        until: t + self.config.stamp_time,
                    };
                    return (
                        self.toward(ee, self.targets[goal]),
                        Some(TaskEvent::StampStarted { goal }),
                    );
                }
                (self.toward(ee, self.targets[goal]), None)
            }
            Phase::Stamp { goal, until } => {
                if t + 1e-9 >= until {
                    self.achieved[goal] = true;
                    self.closed[goal] = true;
                    policy.on_achieved(goal);
                    self.phase = Phase::Retract { goal };
                    return (self.toward(ee, home), Some(TaskEvent::Stamped { goal }));
                }
                (self.toward(ee, self.targets[goal]), None)
            }
            Phase::Retract { .. } => {
                if (ee - home).norm() <= tol {
                    if self.achieved.iter().all(|&a| a) {
                        self.phase = Phase::Done;
                        return (Vec3::zeros(), Some(TaskEvent::RobotDone));
                    }
                    self.phase = Phase::Reach;
                    return (Vec3::zeros(), None);
                }
                (self.toward(ee, home), None)
            }
            Phase::Done => (self.toward(ee, home), None),
        }
    }

    /// The goal of an approach or a stamp to give up now, and why; `None` to go on.
    fn give_up(&mut self, t: f64, ee: Vec3, hands: &[Vec3]) -> Option<usize> {
        let c = &self.config;
        let (goal, approaching) = match self.phase {
            Phase::Approach { goal } => (goal, true),
            Phase::Stamp { goal, .. } => (goal, false),
            _ => return None,
        };
        let box_at = self.targets[goal];
        let hand_at_box =
            c.yield_radius > 0.0 && hands.iter().any(|h| (h - box_at).norm() <= c.yield_radius);
        let held = c.stop_patience > 0.0
            && self
                .stopped_since
                .is_some_and(|since| t - since >= c.stop_patience);
        let distance = (ee - box_at).norm();
        let stalled = match &mut self.best {
            Some((best, at)) if approaching => {
                if distance < *best - PROGRESS {
                    (*best, *at) = (distance, t);
                }
                c.stall_time > 0.0 && t - *at >= c.stall_time
            }
            _ => false,
        };
        let why = if hand_at_box {
            GiveUp::HandAtBox
        } else if held {
            GiveUp::ProtectiveStop
        } else if stalled {
            GiveUp::NoProgress
        } else {
            return None;
        };
        self.last_give_up = Some(why);
        self.gave_up += 1;
        let stamped = self.achieved.iter().filter(|&&a| a).count();
        self.given_up[goal] = Some((t, stamped));
        self.close();
        Some(goal)
    }

    /// Open again every box given up `retry_after` ago or more that no hand is at, once the robot
    /// has stamped another box since, or has no other box open: a box given up is not the next one
    /// chosen while another can be done, so the arm and a person waiting for it do not take turns
    /// giving way.
    fn reopen(&mut self, t: f64, hands: &[Vec3]) {
        let c = &self.config;
        let stamped = self.achieved.iter().filter(|&&a| a).count();
        let others_open =
            |i: usize, closed: &[bool]| (0..closed.len()).any(|j| j != i && !closed[j]);
        let mut changed = false;
        for i in 0..self.given_up.len() {
            let Some((at, stamped_then)) = self.given_up[i] else {
                continue;
            };
            let target = self.targets[i];
            if t - at >= c.retry_after
                && hands.iter().all(|h| (h - target).norm() > c.yield_radius)
                && (stamped > stamped_then || !others_open(i, &self.closed))
            {
                self.given_up[i] = None;
                changed = true;
            }
        }
        if changed {
            self.close();
        }
    }

    fn toward(&self, ee: Vec3, goal: Vec3) -> Vec3 {
        clamp_speed(self.attractor.action(&ee, &goal), self.config.max_speed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cost::Huber;
    use crate::policy::Control;
    use crate::predict::Belief;

    fn boxes() -> Vec<Vec3> {
        [-0.3, -0.1, 0.1, 0.3]
            .iter()
            .map(|&y| Vec3::new(0.6, y, -0.3))
            .collect()
    }

    struct Cell {
        task: StampTask,
        policy: Control,
        ee: Vec3,
        t: f64,
    }

    impl Cell {
        fn new(config: TaskConfig) -> Self {
            let attractor = Attractor::with_far_speed(Huber::default(), 0.24);
            Self {
                ee: config.home(),
                task: StampTask::new(config, boxes(), attractor),
                policy: Control::with_order(vec![0, 1, 2, 3], 4, attractor),
                t: 0.0,
            }
        }

        /// One 10 ms tick with a hand at `hand`; the arm follows the command unless `stopped`.
        fn tick(&mut self, hand: Vec3, stopped: bool) -> Option<TaskEvent> {
            let beliefs = [Belief::default()];
            let people = People {
                beliefs: &beliefs,
                hands: &[hand],
                open: &[true; 4],
            };
            let arm = ArmNow {
                tool: self.ee,
                protective_stop: stopped,
            };
            let restrictions = RestrictionSet::same_goal(4);
            let (v, ev) = self
                .task
                .step(self.t, arm, people, &restrictions, &mut self.policy);
            if !stopped {
                self.ee += v * 0.01;
            }
            self.t += 0.01;
            ev
        }

        /// Tick until the task is in `phase` (or 30 s).
        fn until(&mut self, hand: Vec3, stopped: bool, phase: fn(Phase) -> bool) -> Vec<TaskEvent> {
            let mut events = vec![];
            while !phase(self.task.phase()) && self.t < 30.0 {
                events.extend(self.tick(hand, stopped));
            }
            events
        }
    }

    const AWAY: Vec3 = Vec3::new(1.5, 0.0, 0.5);

    /// A hand that comes to the box being approached, or being stamped, makes the task give it
    /// up; the box stays closed while the hand is there and for `retry_after`, and the robot
    /// stamps another box meanwhile, then comes back for it.
    #[test]
    fn a_hand_at_the_box_gives_the_approach_or_the_stamp_up() {
        for stamping in [false, true] {
            let mut c = Cell::new(TaskConfig::default());
            let phase = if stamping {
                |p| matches!(p, Phase::Stamp { goal: 0, .. })
            } else {
                |p| matches!(p, Phase::Approach { goal: 0 })
            };
            c.until(AWAY, false, phase);
            let at_box = boxes()[0] + Vec3::new(0.0, 0.02, 0.03);
            assert_eq!(
                c.tick(at_box, false),
                Some(TaskEvent::Abandoned { goal: 0 })
            );
            assert_eq!(c.task.last_give_up(), Some(GiveUp::HandAtBox));
            // The next box in the order, while the hand stays at the first.
            let events = c.until(at_box, false, |p| matches!(p, Phase::Stamp { .. }));
            assert!(
                events.contains(&TaskEvent::StampStarted { goal: 1 }),
                "stamping={stamping}: {events:?}"
            );
            // The hand leaves: box 1 is stamped, and then box 0 is taken up again.
            let events = c.until(AWAY, false, |p| matches!(p, Phase::Stamp { goal: 0, .. }));
            assert!(
                events.contains(&TaskEvent::Stamped { goal: 1 }),
                "{events:?}"
            );
            assert!(
                events.contains(&TaskEvent::StampStarted { goal: 0 }),
                "{events:?}"
            );
            assert_eq!(c.task.gave_up(), 1);
        }
    }

    /// Held in a protective stop for `stop_patience` during an approach: given up. Held for less:
    /// not. And an approach that gains nothing for `stall_time` is given up without any stop.
    #[test]
    fn a_held_or_stalled_approach_is_given_up() {
        let config = TaskConfig::default();
        let mut c = Cell::new(config.clone());
        c.until(AWAY, false, |p| matches!(p, Phase::Approach { .. }));
        let ticks = (config.stop_patience / 0.01).round() as usize;
        for _ in 0..ticks - 5 {
            assert_eq!(c.tick(AWAY, true), None);
        }
        // Free again for a moment: the patience starts over.
        c.tick(AWAY, false);
        let (mut events, stopped) = (vec![], c.t);
        while events.is_empty() && c.t < stopped + 1.0 {
            events.extend(c.tick(AWAY, true));
        }
        assert_eq!(events, [TaskEvent::Abandoned { goal: 0 }]);
        let held = c.t - 0.01 - stopped;
        assert!(
            (held - config.stop_patience).abs() < 0.015,
            "given up after {held:.3} s"
        );
        assert_eq!(c.task.last_give_up(), Some(GiveUp::ProtectiveStop));

        // Stalled without a stop (the arm does not move, nothing says why).
        let mut c = Cell::new(TaskConfig {
            stop_patience: 0.0,
            ..config.clone()
        });
        c.until(AWAY, false, |p| matches!(p, Phase::Approach { .. }));
        let (mut events, start) = (vec![], c.t);
        while events.is_empty() && c.t < start + 10.0 {
            let ee = c.ee;
            events.extend(c.tick(AWAY, false));
            c.ee = ee;
        }
        assert_eq!(events, [TaskEvent::Abandoned { goal: 0 }]);
        assert_eq!(c.task.last_give_up(), Some(GiveUp::NoProgress));
        assert!(
            (c.t - start - config.stall_time).abs() < 0.05,
            "{}",
            c.t - start
        );

        // Every rule off: the approach never ends, as before.
        let mut c = Cell::new(TaskConfig {
            yield_radius: 0.0,
            stop_patience: 0.0,
            stall_time: 0.0,
            ..config
        });
        c.until(AWAY, false, |p| matches!(p, Phase::Approach { .. }));
        let at_box = boxes()[0];
        for _ in 0..1000 {
            assert_eq!(c.tick(at_box, true), None);
        }
        assert!(matches!(c.task.phase(), Phase::Approach { goal: 0 }));
    }
}
