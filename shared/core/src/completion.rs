//! A person's task done, inferred from the hand track alone: a dwell at a goal for at least `dwell`
//! seconds (the hand within `radius` of it), then a departure (the hand farther than `depart`). A
//! real cell has no simulator to say a box is tied; a foot pedal or a button can
//! (`hrc/{cell}/task/input`), and where nobody presses one, this can. A scene's `[completion]`.
//!
//! It fires on the departure, not at the end of the dwell: a person who stops at a box and waits
//! (for the robot to leave it, say) has not tied it yet, and a tie ends when the hand leaves. The
//! gap between `radius` and `depart` is hysteresis, so tracker noise at the edge neither starts nor
//! ends a dwell. O(goals) per sample.

use crate::Vec3;
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CompletionConfig {
    /// Infer ties from the hand track (intent then publishes `tied` events).
    pub enabled: bool,
    /// A dwell is the hand within this of a goal, m.
    pub radius: f64,
    /// And ends when the hand is farther than this, m (≥ `radius`).
    pub depart: f64,
    /// A dwell at least this long, then a departure, is a tie, s.
    pub dwell: f64,
}

impl Default for CompletionConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            radius: 0.08,
            depart: 0.15,
            dwell: 5.0,
        }
    }
}

impl CompletionConfig {
    pub fn check(&self) -> Result<(), String> {
        for (name, v) in [
            ("completion.radius", self.radius),
            ("completion.depart", self.depart),
            ("completion.dwell", self.dwell),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("{name} must be a positive number, got {v}"));
            }
        }
        if self.depart < self.radius {
            return Err(format!(
                "completion.depart ({}) must be at least completion.radius ({})",
                self.depart, self.radius
            ));
        }
        Ok(())
    }
}

/// One person's dwell, and the goals still open.
#[derive(Clone, Debug)]
pub struct CompletionDetector {
    config: CompletionConfig,
    goals: Vec<Vec3>,
    open: Vec<bool>,
    /// The goal the hand dwells at, and since when.
    dwell: Option<(usize, f64)>,
}

impl CompletionDetector {
    pub fn new(config: CompletionConfig, goals: Vec<Vec3>) -> Self {
        let open = vec![true; goals.len()];
        Self {
            config,
            goals,
            open,
            dwell: None,
        }
    }

    /// Goal `i` is done (by anyone): never detected again.
    pub fn close(&mut self, i: usize) {
        if let Some(o) = self.open.get_mut(i) {
            *o = false;
        }
        if self.dwell.is_some_and(|(g, _)| g == i) {
            self.dwell = None;
        }
    }

    /// A hand sample at time `t`: the goal it finished, if this sample is the departure that ends a
    /// long enough dwell.
    pub fn observe(&mut self, t: f64, hand: Vec3) -> Option<usize> {
        if let Some((g, since)) = self.dwell {
            let d = (hand - self.goals[g]).norm();
            if d <= self.config.depart {
                return None;
            }
            self.dwell = None;
            if t - since >= self.config.dwell {
                self.close(g);
                return Some(g);
            }
        }
        // The nearest open goal within the radius starts a dwell.
        self.dwell = self
            .goals
            .iter()
            .enumerate()
            .filter(|&(i, _)| self.open[i])
            .map(|(i, p)| (i, (hand - p).norm()))
            .filter(|&(_, d)| d <= self.config.radius)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(i, _)| (i, t));
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn detector() -> CompletionDetector {
        CompletionDetector::new(
            CompletionConfig {
                enabled: true,
                dwell: 2.0,
                ..CompletionConfig::default()
            },
            vec![Vec3::new(0.5, 0.0, 0.0), Vec3::new(0.5, 0.3, 0.0)],
        )
    }

    #[test]
    fn a_long_dwell_then_a_departure_is_a_tie_and_a_short_one_is_not() {
        let mut d = detector();
        let at = Vec3::new(0.52, 0.0, 0.0);
        let away = Vec3::new(0.9, 0.0, 0.0);
        // 1 s at box 0, then away: too short.
        for k in 0..=10 {
            assert_eq!(d.observe(f64::from(k) * 0.1, at), None);
        }
        assert_eq!(d.observe(1.1, away), None);
        // 3 s at box 0, wandering inside the hysteresis band, then away: a tie at the departure.
        for k in 0..=30 {
            let wobble = if k % 2 == 0 { 0.0 } else { 0.1 };
            let p = at + Vec3::new(wobble, 0.0, 0.0);
            assert_eq!(d.observe(2.0 + f64::from(k) * 0.1, p), None, "sample {k}");
        }
        assert_eq!(d.observe(5.2, away), Some(0));
        // Done: dwelling there again is nothing.
        for k in 0..=40 {
            assert_eq!(d.observe(6.0 + f64::from(k) * 0.1, at), None);
        }
        assert_eq!(d.observe(10.2, away), None);
        // The other box, closed from outside (a pedal) mid-dwell, is not detected either.
        let other = Vec3::new(0.5, 0.31, 0.0);
        for k in 0..=30 {
            d.observe(11.0 + f64::from(k) * 0.1, other);
        }
        d.close(1);
        assert_eq!(d.observe(14.2, away), None);
    }

    #[test]
    fn bad_settings_are_named() {
        let bad = CompletionConfig {
            depart: 0.05,
            ..CompletionConfig::default()
        };
        assert!(bad.check().unwrap_err().contains("completion.depart"));
        let bad = CompletionConfig {
            dwell: f64::NAN,
            ..CompletionConfig::default()
        };
        assert!(bad.check().unwrap_err().contains("completion.dwell"));
        CompletionConfig::default().check().unwrap();
    }
}
