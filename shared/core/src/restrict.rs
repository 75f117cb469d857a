//! The goal restriction set R (paper §III): pairs (human goal, robot goal) that cannot be achieved at
//! the same time. The default is "the same box".

/// A dense `human goals × robot goals` table of restricted pairs.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RestrictionSet {
    human_goals: usize,
    robot_goals: usize,
    restricted: Vec<bool>,
}

impl RestrictionSet {
    /// No pair restricted.
    pub fn none(human_goals: usize, robot_goals: usize) -> Self {
        Self {
            human_goals,
            robot_goals,
            restricted: vec![false; human_goals * robot_goals],
        }
    }

    /// The default: human goal i and robot goal i are the same object.
    pub fn same_goal(goals: usize) -> Self {
        let mut r = Self::none(goals, goals);
        for i in 0..goals {
            r.restrict(i, i);
        }
        r
    }

    /// Restrict (human goal `h`, robot goal `r`); out-of-range indices are a bug in the caller.
    pub fn restrict(&mut self, h: usize, r: usize) {
        assert!(
            h < self.human_goals && r < self.robot_goals,
            "restriction ({h}, {r}) out of range"
        );
        self.restricted[h * self.robot_goals + r] = true;
    }

    pub fn is_restricted(&self, h: usize, r: usize) -> bool {
        h < self.human_goals && r < self.robot_goals && self.restricted[h * self.robot_goals + r]
    }

    pub fn human_goals(&self) -> usize {
        self.human_goals
    }
    pub fn robot_goals(&self) -> usize {
        self.robot_goals
    }

    /// The probability that robot goal `r` is restricted by what one human is doing.
    pub fn blocked_probability(&self, belief: &[f64], r: usize) -> f64 {
        belief
            .iter()
            .enumerate()
            .filter(|&(h, _)| self.is_restricted(h, r))
            .map(|(_, p)| p)
            .sum()
    }
}
