//! The control condition (paper §IV-C): the boxes in a seeded random order, each stamped without
//! looking at the human.

use super::{Policy, PolicyInput, PolicyKind};
use crate::Vec3;
use crate::cost::Attractor;
use crate::rng::Rng;

#[derive(Clone, Debug)]
pub struct Control {
    order: Vec<usize>,
    attractor: Attractor,
}

impl Control {
    /// Visit the robot goals in `order` (goals missing from it are appended in index order).
    pub fn with_order(mut order: Vec<usize>, goals: usize, attractor: Attractor) -> Self {
        order.retain(|&r| r < goals);
        for r in 0..goals {
            if !order.contains(&r) {
                order.push(r);
            }
        }
        Self { order, attractor }
    }

    /// A random order drawn from `seed`.
    pub fn seeded(goals: usize, seed: u64, attractor: Attractor) -> Self {
        let mut order: Vec<usize> = (0..goals).collect();
        Rng::derive(seed, "control-order", 0).shuffle(&mut order);
        Self { order, attractor }
    }

    pub fn order(&self) -> &[usize] {
        &self.order
    }

    fn next(&self, input: &PolicyInput) -> Option<usize> {
        self.order.iter().copied().find(|&r| !input.achieved[r])
    }
}

impl Policy for Control {
    fn kind(&self) -> PolicyKind {
        PolicyKind::Control
    }
    fn reach(&mut self, input: &PolicyInput) -> Vec3 {
        match self.next(input) {
            Some(r) => self.attractor.action(&input.ee, &input.targets[r]),
            None => Vec3::zeros(),
        }
    }
    fn may_commit(&mut self, input: &PolicyInput, r: usize) -> bool {
        self.next(input) == Some(r)
    }
}
