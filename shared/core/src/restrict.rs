//! The goal restriction set R (paper §III): pairs (human goal, robot goal) that cannot be achieved at
//! the same time. The default is "the same box".

/// A dense `human goals × robot goals` table of restricted pairs, with each robot goal's list of the
/// human goals that restrict it (a policy's per-tick work follows the pairs, not the whole table).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RestrictionSet {
    human_goals: usize,
    robot_goals: usize,
    restricted: Vec<bool>,
    /// Per robot goal, the human goals restricted with it, ascending.
    restrictors: Vec<Vec<usize>>,
    /// Per human goal, how many robot goals it restricts.
    widths: Vec<usize>,
    /// The largest of `widths`.
    widest: usize,
}

impl RestrictionSet {
    /// No pair restricted.
    pub fn none(human_goals: usize, robot_goals: usize) -> Self {
        Self {
            human_goals,
            robot_goals,
            restricted: vec![false; human_goals * robot_goals],
            restrictors: vec![Vec::new(); robot_goals],
            widths: vec![0; human_goals],
            widest: 0,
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
        let cell = &mut self.restricted[h * self.robot_goals + r];
        if !*cell {
            *cell = true;
            let list = &mut self.restrictors[r];
            let at = list.partition_point(|&x| x < h);
            list.insert(at, h);
            self.widths[h] += 1;
            self.widest = self.widest.max(self.widths[h]);
        }
    }

    pub fn is_restricted(&self, h: usize, r: usize) -> bool {
        h < self.human_goals && r < self.robot_goals && self.restricted[h * self.robot_goals + r]
    }

    /// The human goals restricted with robot goal `r`, ascending (none for an index out of range).
    pub fn restrictors(&self, r: usize) -> &[usize] {
        self.restrictors.get(r).map_or(&[], Vec::as_slice)
    }

    /// The most robot goals any one human goal restricts (1 for "the same box"): what one person
    /// can block at once.
    pub fn widest(&self) -> usize {
        self.widest
    }

    pub fn human_goals(&self) -> usize {
        self.human_goals
    }
    pub fn robot_goals(&self) -> usize {
        self.robot_goals
    }

    /// The probability that robot goal `r` is restricted by what one human is doing.
    pub fn blocked_probability(&self, belief: &[f64], r: usize) -> f64 {
        self.restrictors(r)
            .iter()
            .filter_map(|&h| belief.get(h))
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_lists_follow_the_table() {
        let mut r = RestrictionSet::none(3, 2);
        r.restrict(2, 1);
        r.restrict(0, 1);
        r.restrict(0, 1);
        r.restrict(0, 0);
        assert_eq!(r.restrictors(1), [0, 2]);
        assert_eq!(r.restrictors(0), [0]);
        assert_eq!(r.restrictors(5), [] as [usize; 0]);
        assert_eq!(r.widest(), 2);
        assert!((r.blocked_probability(&[0.5, 0.2, 0.3], 1) - 0.8).abs() < 1e-15);
        assert_eq!(RestrictionSet::same_goal(4).widest(), 1);
        assert_eq!(RestrictionSet::none(4, 4).widest(), 0);
    }
}
