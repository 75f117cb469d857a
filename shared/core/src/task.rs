//! The robot's task (paper §IV-A): a stamping action per box — reach from home, stamp (a dwell at the
//! box), retract home — repeated until every box is stamped. Every policy drives the reach phase;
//! stamping and retracting are the same for all of them.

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
}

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
        }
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
            .zip(&self.available);
        for ((closed, &achieved), &available) in lanes {
            *closed = achieved || !available;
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
        ee: Vec3,
        people: People,
        restrictions: &RestrictionSet,
        policy: &mut dyn Policy,
    ) -> (Vec3, Option<TaskEvent>) {
        let tol = self.config.arrive_tolerance;
        let home = self.config.home();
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

    fn toward(&self, ee: Vec3, goal: Vec3) -> Vec3 {
        clamp_speed(self.attractor.action(&ee, &goal), self.config.max_speed)
    }
}
