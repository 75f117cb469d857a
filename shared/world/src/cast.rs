//! Who takes part in which trial: the study's design as the simulated world draws it. Participant
//! `i`'s traits come from the stream `("participant", i)` of the seed and each trial's randomness
//! from `("trial", 3i + position)`, with the positions counterbalanced over the six orders
//! ([`ORDERS`]), so a trial's people do not depend on how many threads run a study, and the same
//! seed gives the same bytes.

use crate::human::Participant;
use hrc_core::design::ORDERS;
use hrc_core::policy::PolicyKind;
use hrc_core::rng::Rng;
use hrc_scene::Scene;

/// Who takes part and with which random streams.
#[derive(Clone, Debug)]
pub struct TrialSetup {
    pub algorithm: PolicyKind,
    /// One participant per person in the scene (`human.rest`).
    pub participants: Vec<Participant>,
    /// 0-based position of this trial in each participant's sequence (for learning effects).
    pub trial_index: usize,
    /// Seeds the people's motion, the tracker and the control order.
    pub seed: u64,
}

/// The participant's traits for this study.
pub fn participant(scene: &Scene, seed: u64, i: usize) -> Vec<Participant> {
    (0..scene.human.rest.len())
        .map(|h| {
            Participant::draw(
                i,
                &scene.human,
                &mut Rng::derive(seed, "participant", (i * 64 + h) as u64),
            )
        })
        .collect()
}

/// The study's trial of participant `i` (0-based) with `algorithm`: who, in which position of their
/// sequence, with which seed.
pub fn trial_setup(scene: &Scene, seed: u64, i: usize, algorithm: PolicyKind) -> TrialSetup {
    let order = ORDERS[i % ORDERS.len()];
    let pos = order.iter().position(|&k| k == algorithm).unwrap_or(0);
    TrialSetup {
        algorithm,
        participants: participant(scene, seed, i),
        trial_index: pos,
        seed: Rng::derive(seed, "trial", (3 * i + pos) as u64).next_u64(),
    }
}
