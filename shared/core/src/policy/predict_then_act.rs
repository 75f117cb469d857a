//! Predict-then-act (paper §IV-C): run the predictor until one human goal reaches a confidence
//! threshold (default 50 %), commit to the closest robot goal not restricted by the predicted goals,
//! and execute the whole stamping action without looking again.

use super::{Policy, PolicyInput, PolicyKind, closest};
use crate::Vec3;
use crate::cost::Attractor;
use crate::predict::Belief;

#[derive(Clone, Debug)]
pub struct PredictThenAct {
    threshold: f64,
    attractor: Attractor,
    target: Option<usize>,
}

impl PredictThenAct {
    pub fn new(threshold: f64, attractor: Attractor) -> Self {
        Self {
            threshold,
            attractor,
            target: None,
        }
    }

    fn choose(&self, input: &PolicyInput) -> Option<usize> {
        // Every person must be predicted confidently; a person with no goal left restricts nothing.
        let beliefs = input.people.beliefs;
        if beliefs
            .iter()
            .any(|b| b.argmax().is_some_and(|(_, p)| p < self.threshold))
        {
            return None;
        }
        let allowed = input.open_goals().filter(|&r| {
            beliefs
                .iter()
                .filter_map(Belief::argmax)
                .all(|(g, _)| !input.restrictions.is_restricted(g, r))
        });
        closest(&input.ee, input.targets, allowed)
    }
}

impl Policy for PredictThenAct {
    fn kind(&self) -> PolicyKind {
        PolicyKind::PredictThenAct
    }
    fn reach(&mut self, input: &PolicyInput) -> Vec3 {
        if self.target.is_none() {
            self.target = self.choose(input);
        }
        match self.target {
            Some(r) => self.attractor.action(&input.ee, &input.targets[r]),
            None => Vec3::zeros(),
        }
    }
    fn may_commit(&mut self, _input: &PolicyInput, r: usize) -> bool {
        self.target == Some(r)
    }
    fn on_achieved(&mut self, r: usize) {
        if self.target == Some(r) {
            self.target = None;
        }
    }
    fn on_abandoned(&mut self, r: usize) {
        self.on_achieved(r);
    }
}
