//! Robot policies (paper §III-B and §IV-C). Every policy drives the *reach* phase of the stamping
//! action (see [`crate::task`]): given the beliefs over the humans' goals and the end-effector
//! position, it returns a Cartesian velocity and says whether the robot may start stamping the box it
//! has reached.
//!
//! - [`Hindsight`]: QMDP / hindsight optimisation over the belief, replanned every tick;
//! - [`PredictThenAct`]: wait for a confident prediction, commit, execute without monitoring;
//! - [`Control`]: a seeded random order, never looking at the human.

mod control;
mod hindsight;
mod predict_then_act;

pub use control::Control;
pub use hindsight::{Hindsight, HindsightConfig};
pub use predict_then_act::PredictThenAct;

use crate::Vec3;
use crate::predict::Belief;
use crate::restrict::RestrictionSet;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// What the robot knows about the people this tick.
#[derive(Clone, Copy, Debug)]
pub struct People<'a> {
    /// One belief per person, over the human goals.
    pub beliefs: &'a [Belief],
    /// The latest tracked hand of each person (may be empty when no tracker reports positions).
    pub hands: &'a [Vec3],
    /// Human goals someone still has to achieve (the robot goals they restrict may be contended later).
    pub open: &'a [bool],
}

/// What a policy sees each control tick.
#[derive(Clone, Copy, Debug)]
pub struct PolicyInput<'a> {
    /// Seconds on the cell's clock.
    pub t: f64,
    /// End-effector (marker tip) position.
    pub ee: Vec3,
    pub people: People<'a>,
    /// Where the robot must be to achieve each robot goal (the stamp point on each box).
    pub targets: &'a [Vec3],
    /// Robot goals closed to the policy: achieved, or not yet allowed by task precedence.
    pub achieved: &'a [bool],
    pub restrictions: &'a RestrictionSet,
    /// Where the robot is out of the way.
    pub home: Vec3,
}

impl PolicyInput<'_> {
    /// Robot goals still to do, in index order.
    pub fn open_goals(&self) -> impl Iterator<Item = usize> + '_ {
        (0..self.targets.len()).filter(|&r| !self.achieved[r])
    }

    /// Whether a tracked hand is within `radius` of robot goal `r`: the box is physically in use,
    /// whatever the belief says about goals (a person may rest their hands at a box they are done with).
    pub fn hand_at(&self, r: usize, radius: f64) -> bool {
        self.people
            .hands
            .iter()
            .any(|h| (h - self.targets[r]).norm() < radius)
    }

    /// Whether some person still has a goal that robot goal `r` conflicts with.
    pub fn contended(&self, r: usize) -> bool {
        self.restrictions
            .restrictors(r)
            .iter()
            .any(|&h| self.people.open.get(h).copied().unwrap_or(false))
    }

    /// Probability that at least one human is using a goal that restricts robot goal `r`
    /// (humans independent).
    pub fn blocked_probability(&self, r: usize) -> f64 {
        1.0 - self
            .people
            .beliefs
            .iter()
            .map(|b| 1.0 - self.restrictions.blocked_probability(b.probs(), r).min(1.0))
            .product::<f64>()
    }
}

/// A robot policy: what to do during the reach phase.
pub trait Policy: Send {
    fn kind(&self) -> PolicyKind;
    /// The end-effector velocity for this tick (the task clamps it to the arm's speed limit).
    fn reach(&mut self, input: &PolicyInput) -> Vec3;
    /// The robot is at robot goal `r`: may it start stamping?
    fn may_commit(&mut self, input: &PolicyInput, r: usize) -> bool;
    /// The robot finished robot goal `r`.
    fn on_achieved(&mut self, _r: usize) {}
    /// The task gave robot goal `r` up ([`crate::task::TaskEvent::Abandoned`]): it is closed for a
    /// while, and the policy chooses again.
    fn on_abandoned(&mut self, _r: usize) {}
}

/// The three algorithms of the study, by their names on the command line and in files.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PolicyKind {
    Hindsight,
    PredictThenAct,
    Control,
}

impl PolicyKind {
    pub const ALL: [PolicyKind; 3] = [
        PolicyKind::Hindsight,
        PolicyKind::PredictThenAct,
        PolicyKind::Control,
    ];

    pub fn name(self) -> &'static str {
        match self {
            PolicyKind::Hindsight => "hindsight",
            PolicyKind::PredictThenAct => "predict_then_act",
            PolicyKind::Control => "control",
        }
    }
}

impl fmt::Display for PolicyKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

#[derive(Debug, thiserror::Error)]
#[error("unknown algorithm {0:?}: expected hindsight, predict_then_act or control")]
pub struct UnknownPolicy(pub String);

impl FromStr for PolicyKind {
    type Err = UnknownPolicy;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| UnknownPolicy(s.to_owned()))
    }
}

/// The robot goal closest to `x` (by distance, ties to the lower index) among `candidates`.
pub(crate) fn closest(
    x: &Vec3,
    targets: &[Vec3],
    candidates: impl Iterator<Item = usize>,
) -> Option<usize> {
    candidates
        .map(|r| (r, (x - targets[r]).norm_squared()))
        .fold(None, |best: Option<(usize, f64)>, (r, d)| match best {
            Some((_, bd)) if bd <= d => best,
            _ => Some((r, d)),
        })
        .map(|(r, _)| r)
}
