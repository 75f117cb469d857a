//! The completion detector ([`hrc_core::completion`]) against the simulated people, whose ties are
//! known: each trial's tracked hands (noise, latency, dropouts, as intent would get them) go
//! through one detector per person, in the order they were published, and every detection is
//! matched with the true tie of its goal. A goal a detector fires on is closed for every person, as
//! intent does; the true ties close nothing, as in a cell where the detector is all there is.

use crate::trial::{TrialError, run_trial_tapped};
use hrc_core::Vec3;
use hrc_core::completion::{CompletionConfig, CompletionDetector};
use hrc_core::policy::PolicyKind;
use hrc_msgs::keys::Key;
use hrc_msgs::msg::TaskEvent;
use hrc_msgs::msg::{HandSample, Message};
use hrc_msgs::tap::Tap;
use hrc_msgs::{Envelope, Keys};
use hrc_scene::Scene;
use hrc_world::cast::trial_setup;
use serde::Serialize;

/// A detection this much before the true tie still counts as that tie (the tie's last moments
/// and the departure can overlap by a sample or two), s.
pub const EARLY_TOLERANCE: f64 = 0.5;

/// A tie the trial's hand samples end less than this after is cut off: no departure to see, s.
pub const CUT_OFF: f64 = 1.0;

/// How the detector did over some trials.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Score {
    pub trials: usize,
    /// True ties.
    pub ties: usize,
    /// Detections.
    pub detected: usize,
    /// Detections of a tie, on time.
    pub correct: usize,
    /// Detections more than [`EARLY_TOLERANCE`] before their goal's tie (the goal then closed
    /// while the person was still at it), or of a goal never tied.
    pub false_alarms: usize,
    /// Ties never detected.
    pub missed: usize,
    /// Of those, ties the trial ended on before the hand could leave (a simulated trial stops at its
    /// last tie; a real person then walks away, and the detector sees it).
    pub cut_off: usize,
    /// Detection time less tie time of every correct detection, s.
    pub delays: Vec<f64>,
}

impl Score {
    pub fn precision(&self) -> f64 {
        self.correct as f64 / self.detected.max(1) as f64
    }
    pub fn recall(&self) -> f64 {
        self.correct as f64 / self.ties.max(1) as f64
    }
    /// Recall over the ties a hand could be seen leaving.
    pub fn recall_observable(&self) -> f64 {
        self.correct as f64 / (self.ties - self.cut_off).max(1) as f64
    }
    fn add(&mut self, other: Score) {
        self.trials += other.trials;
        self.ties += other.ties;
        self.detected += other.detected;
        self.correct += other.correct;
        self.false_alarms += other.false_alarms;
        self.missed += other.missed;
        self.cut_off += other.cut_off;
        self.delays.extend(other.delays);
    }
}

/// The hand samples of a trial, in the order the trial published them: (person, stamp, position).
struct Hands {
    keys: Keys,
    samples: Vec<(usize, f64, Vec3)>,
}

impl Tap for Hands {
    fn put<M: Message>(&mut self, key: &str, env: Envelope<M>) {
        if M::KIND != HandSample::KIND {
            return;
        }
        let Some(Key::Hand(h)) = self.keys.parse(key) else {
            return;
        };
        let Some(person) = h
            .as_str()
            .strip_prefix('h')
            .and_then(|n| n.parse::<usize>().ok())
        else {
            return;
        };
        // The same message, as a HandSample: through the codec, as a subscriber would get it.
        let Ok(bytes) = hrc_msgs::encode(&env) else {
            return;
        };
        if let Ok(hand) = hrc_msgs::decode::<HandSample>(&bytes) {
            self.samples
                .push((person - 1, hand.stamp, Vec3::from(hand.body.position)));
        }
    }
}

/// Score `config` on one trial.
pub fn score_trial(
    scene: &Scene,
    config: &CompletionConfig,
    participant: usize,
    seed: u64,
    algorithm: PolicyKind,
) -> Result<Score, TrialError> {
    let setup = trial_setup(scene, seed, participant, algorithm);
    let keys = Keys::new(&crate::trial::cell());
    let mut hands = Hands {
        keys: keys.clone(),
        samples: vec![],
    };
    let outcome = run_trial_tapped(scene, &setup, &keys, &mut hands)?;
    let goals: Vec<Vec3> = scene.goals.iter().map(|g| Vec3::from(g.position)).collect();
    let people = scene.human.rest.len();
    let mut detectors: Vec<CompletionDetector> = (0..people)
        .map(|_| CompletionDetector::new(config.clone(), goals.clone()))
        .collect();
    let mut tied_at: Vec<Option<f64>> = vec![None; goals.len()];
    let ids = hrc_cell::Goals::of(scene)?;
    for e in &outcome.events {
        if let TaskEvent::Tied { goal, .. } = &e.event
            && let Some(i) = ids.index(goal)
        {
            tied_at[i].get_or_insert(e.t);
        }
    }
    let mut score = Score {
        trials: 1,
        ties: tied_at.iter().flatten().count(),
        ..Score::default()
    };
    let mut found = vec![false; goals.len()];
    let last_sample = hands.samples.last().map_or(f64::NEG_INFINITY, |s| s.1);
    for (person, t, p) in hands.samples {
        let Some(d) = detectors.get_mut(person) else {
            continue;
        };
        let Some(g) = d.observe(t, p) else {
            continue;
        };
        for d in &mut detectors {
            d.close(g);
        }
        score.detected += 1;
        match tied_at[g] {
            Some(tie) if t >= tie - EARLY_TOLERANCE => {
                score.correct += 1;
                found[g] = true;
                score.delays.push(t - tie);
            }
            _ => score.false_alarms += 1,
        }
    }
    let missed: Vec<f64> = tied_at
        .iter()
        .zip(&found)
        .filter(|(_, f)| !**f)
        .filter_map(|(tie, _)| *tie)
        .collect();
    score.missed = missed.len();
    score.cut_off = missed
        .iter()
        .filter(|&&tie| last_sample < tie + CUT_OFF)
        .count();
    Ok(score)
}

/// Score `config` on the study's trials: `participants` of them, every algorithm.
pub fn score_study(
    scene: &Scene,
    config: &CompletionConfig,
    participants: usize,
    seed: u64,
) -> Result<Score, TrialError> {
    let mut total = Score::default();
    for i in 0..participants {
        for algorithm in PolicyKind::ALL {
            total.add(score_trial(scene, config, i, seed, algorithm)?);
        }
    }
    Ok(total)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// On the shipped cell the default detector finds the ties soon after they end; a dwell longer
    /// than a tie (11 to 16 s there) finds none: the score can fail.
    #[test]
    fn the_detector_finds_the_simulated_ties_and_a_short_dwell_is_worse() {
        let scene = Scene::default();
        let on = CompletionConfig {
            enabled: true,
            ..CompletionConfig::default()
        };
        let s = score_study(&scene, &on, 2, 1).unwrap();
        assert_eq!(s.trials, 6);
        assert!(s.ties > 0);
        assert!(
            s.recall_observable() >= 0.9 && s.precision() >= 0.9,
            "{s:?}"
        );
        assert!(
            s.delays.iter().all(|d| (-EARLY_TOLERANCE..5.0).contains(d)),
            "{s:?}"
        );
        let patient = CompletionConfig { dwell: 20.0, ..on };
        let t = score_study(&scene, &patient, 2, 1).unwrap();
        assert!(t.recall() < 0.1, "{t:?}");
    }
}
