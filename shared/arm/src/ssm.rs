//! Speed and separation monitoring (ISO/TS 15066:2016 §5.5.4), in the driver and so under every
//! planner, policy and backend. No I/O.
//!
//! The protective separation distance for a tool speed `v`, braking at `a` (the driver's stop
//! deceleration, so the stopping time is `T_s = v / a` and the stopping distance `v² / 2a`):
//!
//! `S_p(v) = v_h·(T_r + T_s) + v·T_r + v²/(2a) + C + Z_d + Z_r`
//!
//! with `v_h` the hand's speed toward the arm, `T_r` the reaction time (tracker frame, perception,
//! bus, one driver period), `C` the intrusion distance, `Z_d` and `Z_r` the position uncertainty of
//! the hand and of the arm. The driver measures the separation `S` from the latest hand samples to
//! the whole arm (the four link capsules, not only the tool) and caps the tool speed at the largest
//! `v` with `S_p(v) ≤ S`, down to 0, a protective stop, when `S ≤ S_p(0)`. Near and inside that
//! distance the arm may still back away, at up to `retreat_speed` (and no more than `stale_speed`
//! while tracking is stale): when, 50 ms ahead, no hand within `S_p` of the arm (its last place if
//! stale) is closer to it and the closest has gained at least half the tool's motion. Without it,
//! an arm stopped where a person then puts their hand stays there, in contact, until they leave. A hand that was seen and
//! has gone stale, or no hand at all, caps the speed at `stale_speed`: no tracking is treated as
//! the worst case, not the best.

use hrc_core::Vec3;
use hrc_msgs::HumanId;
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// A scene's `[robot.driver.ssm]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SsmConfig {
    /// Off only where a safety-rated monitor outside this software does the job, or as the
    /// study's ablation (`hrc study --no-ssm`).
    pub enabled: bool,
    /// `v_h`, m/s. ISO/TS 15066 takes 1.6 m/s (walking, ISO 13855) when the speed is not measured;
    /// for a seated person's hand over a table we take 0.5 m/s, a brisk reach (raise it for cells
    /// where people walk up to the arm).
    pub human_speed: f64,
    /// `T_r`, s: a 30 Hz tracker frame (33 ms), perception and the bus (a few ms), a driver period,
    /// rounded up.
    pub reaction_time: f64,
    /// `C`, m: 0, as the tracker sees the hand itself (ISO 13855 intrusion applies to light curtains).
    pub intrusion: f64,
    /// `Z_d`, m: the tracker's noise (1 cm standard deviation in the simulated cell), twice.
    pub sensor_uncertainty: f64,
    /// `Z_r`, m: the arm's position uncertainty.
    pub robot_uncertainty: f64,
    /// A person's hand unseen for this long is stale, s.
    pub stale_after: f64,
    /// A person's hand unseen for this long is forgotten: the person has left the cell, and no
    /// longer holds the arm at the stale speed, s.
    pub forget_after: f64,
    /// The tool speed cap while tracking is stale or absent, m/s.
    pub stale_speed: f64,
    /// Inside the protective distance the arm may still back away, at up to this tool speed, when
    /// the command takes the arm away from every hand near it (0: a protective stop holds the arm
    /// where it is until the hand leaves), m/s.
    pub retreat_speed: f64,
}

impl Default for SsmConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            human_speed: 0.5,
            reaction_time: 0.1,
            intrusion: 0.0,
            sensor_uncertainty: 0.02,
            robot_uncertainty: 0.01,
            stale_after: 0.25,
            forget_after: 10.0,
            stale_speed: 0.05,
            retreat_speed: 0.1,
        }
    }
}

impl SsmConfig {
    /// `S_p(v)` with braking at `decel`, m.
    pub fn protective_distance(&self, v: f64, decel: f64) -> f64 {
        let v = v.max(0.0);
        let stop_time = v / decel;
        self.human_speed * (self.reaction_time + stop_time)
            + v * self.reaction_time
            + v * v / (2.0 * decel)
            + self.intrusion
            + self.sensor_uncertainty
            + self.robot_uncertainty
    }

    /// The largest tool speed whose protective distance fits in `separation`: the positive root of
    /// `v²/(2a) + v·(T_r + v_h/a) + (S_p(0) − S) = 0`; 0 when `separation ≤ S_p(0)`.
    pub fn speed_limit(&self, separation: f64, decel: f64) -> f64 {
        let slack = separation - self.protective_distance(0.0, decel);
        if slack <= 0.0 || separation.is_nan() {
            return 0.0;
        }
        let a = 1.0 / (2.0 * decel);
        let b = self.reaction_time + self.human_speed / decel;
        (-b + (b * b + 4.0 * a * slack).sqrt()) / (2.0 * a)
    }

    /// Every field finite and none negative.
    pub fn check(&self) -> Result<(), SsmConfigError> {
        let fields = [
            ("human_speed", self.human_speed),
            ("reaction_time", self.reaction_time),
            ("intrusion", self.intrusion),
            ("sensor_uncertainty", self.sensor_uncertainty),
            ("robot_uncertainty", self.robot_uncertainty),
            ("stale_after", self.stale_after),
            ("forget_after", self.forget_after),
            ("stale_speed", self.stale_speed),
            ("retreat_speed", self.retreat_speed),
        ];
        for (name, v) in fields {
            if !v.is_finite() || v < 0.0 {
                return Err(SsmConfigError {
                    field: name,
                    value: v,
                });
            }
        }
        Ok(())
    }
}

/// A monitor setting that is not finite, or negative.
#[derive(Clone, Debug, Error, PartialEq)]
#[error("robot.driver.ssm.{field} = {value}: must be finite and not negative")]
pub struct SsmConfigError {
    pub field: &'static str,
    pub value: f64,
}

/// The most people the monitor tracks at once; a new person past it takes the place of the one
/// unseen the longest.
pub const MAX_HANDS: usize = 64;

/// The people's hands as the driver last saw them: at most [`MAX_HANDS`], each forgotten once
/// unseen for `forget_after`.
#[derive(Clone, Debug, Default)]
pub struct Hands {
    latest: Vec<(HumanId, Vec3, f64)>,
    /// People forgotten: gone past `forget_after`, or pushed out by a newer one past `MAX_HANDS`.
    forgotten: u64,
}

/// What the monitor allows now.
#[derive(Clone, Debug, PartialEq)]
pub struct Limit {
    /// The tool speed cap, m/s.
    pub speed: f64,
    /// The smallest separation between a fresh hand and the arm, m (infinite with none).
    pub separation: f64,
    /// Some hand is stale, or none was ever seen.
    pub stale: bool,
}

impl Hands {
    /// A hand sample of `human` at `position`, arrived at cell time `now`.
    pub fn seen(&mut self, human: &HumanId, position: Vec3, now: f64) {
        match self.latest.iter_mut().find(|(h, _, _)| h == human) {
            Some(entry) => {
                entry.1 = position;
                entry.2 = now;
            }
            None => {
                if self.latest.len() >= MAX_HANDS
                    && let Some(stalest) = (0..self.latest.len())
                        .min_by(|&a, &b| self.latest[a].2.total_cmp(&self.latest[b].2))
                {
                    self.latest.swap_remove(stalest);
                    self.forgotten += 1;
                }
                self.latest.push((human.clone(), position, now))
            }
        }
    }

    /// Forget every hand unseen for longer than `config.forget_after` at cell time `now`.
    pub fn forget_gone(&mut self, config: &SsmConfig, now: f64) {
        let before = self.latest.len();
        self.latest
            .retain(|(_, _, at)| now - at <= config.forget_after);
        self.forgotten += (before - self.latest.len()) as u64;
    }

    /// How many people are tracked.
    pub fn len(&self) -> usize {
        self.latest.len()
    }

    pub fn is_empty(&self) -> bool {
        self.latest.is_empty()
    }

    /// People forgotten so far (gone, or pushed out past [`MAX_HANDS`]).
    pub fn forgotten(&self) -> u64 {
        self.forgotten
    }

    /// Where every hand was last seen, fresh or stale.
    pub fn positions(&self) -> impl Iterator<Item = &Vec3> {
        self.latest.iter().map(|(_, p, _)| p)
    }

    /// The cap at cell time `now`, the arm's distance to a point given by `distance`.
    pub fn limit(
        &self,
        config: &SsmConfig,
        decel: f64,
        now: f64,
        distance: impl Fn(&Vec3) -> f64,
    ) -> Limit {
        let mut separation = f64::INFINITY;
        let mut stale = self.latest.is_empty();
        for (_, p, at) in &self.latest {
            if now - at > config.stale_after {
                stale = true;
            } else {
                separation = separation.min(distance(p));
            }
        }
        let mut speed = config.speed_limit(separation, decel);
        if stale {
            speed = speed.min(config.stale_speed);
        }
        Limit {
            speed,
            separation,
            stale,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_speed_limit_inverts_the_protective_distance() {
        let c = SsmConfig::default();
        let a = 2.0;
        // At rest: v_h·T_r + Z_d + Z_r = 0.05 + 0.03.
        assert!((c.protective_distance(0.0, a) - 0.08).abs() < 1e-12);
        assert_eq!(c.speed_limit(0.08, a), 0.0);
        assert_eq!(c.speed_limit(0.0, a), 0.0);
        assert_eq!(c.speed_limit(f64::NAN, a), 0.0);
        for v in [0.01, 0.05, 0.12, 0.5, 1.0] {
            let s = c.protective_distance(v, a);
            assert!((c.speed_limit(s, a) - v).abs() < 1e-9, "v = {v}");
        }
        // More room, more speed.
        assert!(c.speed_limit(0.2, a) > c.speed_limit(0.1, a));
        assert_eq!(c.speed_limit(f64::INFINITY, a), f64::INFINITY);
    }

    #[test]
    fn no_tracking_and_stale_tracking_cap_at_the_stale_speed() {
        let c = SsmConfig::default();
        let far = |_: &Vec3| 10.0;
        let mut hands = Hands::default();
        let none = hands.limit(&c, 2.0, 0.0, far);
        assert!(none.stale && none.speed == c.stale_speed);
        let h1: HumanId = "h1".parse().unwrap();
        hands.seen(&h1, Vec3::zeros(), 1.0);
        let fresh = hands.limit(&c, 2.0, 1.1, far);
        assert!(!fresh.stale && fresh.speed > 1.0 && fresh.separation == 10.0);
        let stale = hands.limit(&c, 2.0, 1.0 + c.stale_after + 0.01, far);
        assert!(stale.stale && stale.speed == c.stale_speed);
        let near = hands.limit(&c, 2.0, 1.1, |_| 0.05);
        assert_eq!(
            near.speed, 0.0,
            "inside the protective distance: a protective stop"
        );
    }

    /// A person who has left stops limiting the arm once forgotten, and until then still does; a
    /// crowd of ids past the bound pushes out the stalest, never grows the table.
    #[test]
    fn a_person_gone_is_forgotten_and_the_table_is_bounded() {
        let c = SsmConfig::default();
        let far = |_: &Vec3| 10.0;
        let mut hands = Hands::default();
        let h1: HumanId = "h1".parse().unwrap();
        hands.seen(&h1, Vec3::zeros(), 1.0);
        let soon = 1.0 + c.forget_after - 0.5;
        hands.forget_gone(&c, soon);
        assert_eq!(hands.len(), 1, "not yet forgotten");
        assert!(hands.limit(&c, 2.0, soon, far).speed == c.stale_speed);
        let later = 1.0 + c.forget_after + 0.5;
        hands.forget_gone(&c, later);
        assert!(hands.is_empty());
        assert_eq!(hands.forgotten(), 1);
        for i in 0..(MAX_HANDS + 10) {
            let h: HumanId = format!("p{i}").parse().unwrap();
            hands.seen(&h, Vec3::zeros(), later + i as f64 * 1e-3);
        }
        assert_eq!(hands.len(), MAX_HANDS);
        assert_eq!(hands.forgotten(), 11);
        // The newest are kept.
        let newest: HumanId = format!("p{}", MAX_HANDS + 9).parse().unwrap();
        assert!(hands.latest.iter().any(|(h, _, _)| *h == newest));
    }
}
