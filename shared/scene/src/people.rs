//! The people at the table, as a scene configures them: where they sit, how their hands move, and the
//! populations the simulated participants are drawn from (`[human]`, `[[human.populations]]`).
//!
//! A scene may mix populations: each participant is drawn from one, with probability its `share`
//! (the shares are normalised). Behaviour toward the robot is a trait of the population, not of the
//! cell, so a careless population can sit beside a cooperative one.

use serde::{Deserialize, Serialize};

/// Where people sit and how their hands move, and the populations participants are drawn from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HumanConfig {
    /// Where each person's hand rests before and after the task (one entry per person).
    pub rest: Vec<[f64; 3]>,
    /// Where the hand ties, relative to the box's top centre.
    pub tie_offset: [f64; 3],
    /// Where the hand waits, relative to the box's top centre (toward the person and up).
    pub standoff_offset: [f64; 3],
    /// Amplitude of the hand's motion while tying, m.
    pub tie_jitter: f64,
    /// How far a reach between boxes bows toward the body and up at its middle, m.
    pub reach_arc: f64,
    /// The populations participants are drawn from; the cooperative one if absent.
    pub populations: Vec<Population>,
}

impl Default for HumanConfig {
    fn default() -> Self {
        Self {
            rest: vec![[1.05, 0.0, -0.25]],
            tie_offset: [0.03, 0.0, 0.0],
            standoff_offset: [0.16, 0.0, 0.06],
            tie_jitter: 0.01,
            reach_arc: 0.04,
            populations: vec![Population::default()],
        }
    }
}

/// One population: its name, its share of the participants, the ranges `[low, high]` each
/// participant's traits are drawn from uniformly, and how its people behave toward the robot.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Population {
    pub name: String,
    /// Relative share of the participants (normalised over the scene's populations).
    pub share: f64,
    /// Average hand speed of a reach of [`REACH_REFERENCE`] (0.4 m), m/s. Other distances follow
    /// Fitts's law (`reach_intercept`, `reach_width`): farther reaches are faster on average.
    pub reach_speed: [f64; 2],
    /// Fitts's law for a reach of distance D: `T = a + b·log2(1 + D/W)`. This is `a`, s; `b` is
    /// each participant's, set so that a reach of [`REACH_REFERENCE`] takes
    /// `REACH_REFERENCE / reach_speed`.
    pub reach_intercept: f64,
    /// `W` of Fitts's law: the width of the target, m.
    pub reach_width: f64,
    /// How often each habit of box order is drawn for a participant, as relative weights.
    pub habits: Habits,
    /// Mean time to tie one bow, s.
    pub tie_time: [f64; 2],
    /// Spread of tying time from box to box, as a fraction of the mean.
    pub tie_spread: f64,
    /// Reaction time, s.
    pub reaction: [f64; 2],
    /// Probability that a reach changes goal midway.
    pub switch_prob: [f64; 2],
    /// Probability of choosing another box over one the robot is at.
    pub avoid_prob: [f64; 2],
    /// Fractional speed-up of tying per trial already done.
    pub learning: [f64; 2],
    /// The robot is "at" a box, for these people, when its tool is within this of the box's top
    /// centre: they avoid it (with `avoid_prob`) or wait at the stand-off. 0: they never notice, m.
    pub occupy_radius: f64,
    /// A tying person pulls back when the tool comes this close to the hand; 0: never, m.
    pub flinch_radius: f64,
    /// A reach whose straight path would pass closer than this to the tool bows around it; 0:
    /// reaches go straight through, m.
    pub tool_clearance: f64,
}

/// The reach whose duration a population's `reach_speed` gives, m.
pub const REACH_REFERENCE: f64 = 0.4;

/// Relative weights of the orders a participant may like to take the boxes in.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Habits {
    /// In the scene's order of the boxes.
    pub ascending: f64,
    /// In the reverse order.
    pub descending: f64,
    /// The nearest open box first.
    pub nearest: f64,
    /// Any open box, at random.
    pub unordered: f64,
}

impl Default for Habits {
    /// Each habit as likely as the others.
    fn default() -> Self {
        Self {
            ascending: 1.0,
            descending: 1.0,
            nearest: 1.0,
            unordered: 1.0,
        }
    }
}

impl Habits {
    /// The weights, in the order ascending, descending, nearest, unordered.
    pub fn weights(&self) -> [f64; 4] {
        [
            self.ascending,
            self.descending,
            self.nearest,
            self.unordered,
        ]
    }
}

impl Default for Population {
    /// The cooperative people of the paper's study: they watch the arm, wait for it, flinch, and
    /// plan around it.
    fn default() -> Self {
        Self {
            name: "cooperative".into(),
            share: 1.0,
            reach_speed: [0.35, 0.7],
            reach_intercept: 0.2,
            reach_width: 0.05,
            habits: Habits::default(),
            tie_time: [11.0, 16.0],
            tie_spread: 0.12,
            reaction: [0.2, 0.4],
            switch_prob: [0.0, 0.25],
            avoid_prob: [0.6, 1.0],
            learning: [0.0, 0.08],
            occupy_radius: 0.12,
            flinch_radius: 0.10,
            tool_clearance: 0.15,
        }
    }
}

impl HumanConfig {
    /// Why the people's settings cannot work, if they cannot.
    pub(crate) fn check(&self) -> Result<(), String> {
        if self.rest.is_empty() {
            return Err("human.rest needs at least one position".into());
        }
        if self.populations.is_empty() {
            return Err("human.populations needs at least one population".into());
        }
        for (i, p) in self.populations.iter().enumerate() {
            let at = format!("human.populations[{i}] ({:?})", p.name);
            if p.name.is_empty() {
                return Err(format!("{at}: the name is empty"));
            }
            if self.populations[..i].iter().any(|o| o.name == p.name) {
                return Err(format!("{at}: the name is used twice"));
            }
            if !(p.share.is_finite() && p.share > 0.0) {
                return Err(format!("{at}: share must be positive, got {}", p.share));
            }
            let ranges = [
                ("reach_speed", p.reach_speed, false),
                ("tie_time", p.tie_time, false),
                ("reaction", p.reaction, false),
                ("switch_prob", p.switch_prob, true),
                ("avoid_prob", p.avoid_prob, true),
                ("learning", p.learning, true),
            ];
            for (field, [lo, hi], probability) in ranges {
                crate::check_range(&format!("{at}: {field}"), [lo, hi])?;
                if probability && hi > 1.0 {
                    return Err(format!("{at}: {field} = [{lo}, {hi}] must lie in [0, 1]"));
                }
            }
            if p.reach_speed[0] <= 0.0 {
                return Err(format!("{at}: reach_speed must be positive"));
            }
            let slowest = REACH_REFERENCE / p.reach_speed[1];
            if !(p.reach_intercept.is_finite()
                && p.reach_intercept >= 0.0
                && p.reach_intercept < slowest)
            {
                return Err(format!(
                    "{at}: reach_intercept must be at least 0 and less than a {REACH_REFERENCE} m reach at the fastest reach_speed ({slowest:.3} s), got {}",
                    p.reach_intercept
                ));
            }
            if !(p.reach_width.is_finite() && p.reach_width > 0.0) {
                return Err(format!(
                    "{at}: reach_width must be positive, got {}",
                    p.reach_width
                ));
            }
            let w = p.habits.weights();
            if !(w.iter().all(|x| x.is_finite() && *x >= 0.0) && w.iter().sum::<f64>() > 0.0) {
                return Err(format!(
                    "{at}: habits must be non-negative weights, not all 0, got {w:?}"
                ));
            }
            for (field, v) in [
                ("tie_spread", p.tie_spread),
                ("occupy_radius", p.occupy_radius),
                ("flinch_radius", p.flinch_radius),
                ("tool_clearance", p.tool_clearance),
            ] {
                if !(v.is_finite() && v >= 0.0) {
                    return Err(format!(
                        "{at}: {field} must be a non-negative number, got {v}"
                    ));
                }
            }
        }
        Ok(())
    }

    /// The population whose cumulative share covers `u` in [0, 1).
    pub fn population_at(&self, u: f64) -> Population {
        let total: f64 = self.populations.iter().map(|p| p.share).sum();
        let mut acc = 0.0;
        self.populations
            .iter()
            .find(|p| {
                acc += p.share / total;
                u < acc
            })
            // Rounding can leave the last share's end a hair under 1.
            .or(self.populations.last())
            .cloned()
            .unwrap_or_default()
    }
}
