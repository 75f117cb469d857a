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
//! the hand and of the arm. The driver measures the separation `S` from every place a hand may be
//! ([`Hands`]: each person's samples, worst case, each grown by `v_h` for the time since it was
//! stamped past `T_r`) to the whole arm (the four link capsules, not only the tool) and caps the
//! tool speed at the largest `v` with `S_p(v) ≤ S`, down to 0, a protective stop, when
//! `S ≤ S_p(0)`.
//!
//! No tracking is the worst case, not the best: a hand that was seen and has gone stale, or no hand
//! at all, caps the speed at `stale_speed`; a hand unseen for `lost_after` holds the arm.
//!
//! Near and inside that distance the arm may still back away, at up to `retreat_speed` (and no
//! more than `stale_speed` while tracking is stale): when, 50 ms ahead, no hand within `S_p` of
//! the arm is closer to it and the closest has gained at least half the tool's motion. And after
//! `release_after` in a protective stop with a freshly seen hand still inside `S_p(0)`, the driver
//! releases the arm by itself, whatever the command ([`crate::driver`]). Without them, an arm
//! stopped where a person then puts their hand stays there, in contact, until they leave.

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
    /// A hand no longer seen stays where it was last seen, its reach growing at `human_speed`,
    /// and holds the arm once lost (`false`: a stale hand is left out of the separation, as before
    /// issue 25; the ablation's row).
    pub keep_occluded: bool,
    /// A person's hand unseen for this long is lost: the arm holds, s. One second: by then the
    /// hand's reach has grown by `human_speed` × (1 s − `reaction_time`), 45 cm, most of the table.
    pub lost_after: f64,
    /// A hand sample that no newer one explains (two sources that disagree, or a jump faster than
    /// `human_speed`) still counts this long after its stamp, s.
    pub window: f64,
    /// A person's hand unseen for this long is forgotten: the person has left the cell, and no
    /// longer holds the arm at the stale speed, s.
    pub forget_after: f64,
    /// The tool speed cap while tracking is stale or absent, m/s.
    pub stale_speed: f64,
    /// Inside the protective distance the arm may still back away, at up to this tool speed, when
    /// the command takes the arm away from every hand near it, and it releases itself from a
    /// protective stop at this speed (0: a protective stop holds the arm where it is until the
    /// hand leaves), m/s.
    pub retreat_speed: f64,
    /// A protective stop with a freshly seen hand still inside the protective distance this long
    /// starts the release, s. ISO/TS 15066 takes a contact longer than 0.5 s as quasi-static (a
    /// clamp, with half the transient limits); a release begun at 0.3 s has the 0.05 s ramp to
    /// 0.1 m/s and a tracker frame to spare before a contact that began with the stop is one.
    pub release_after: f64,
    /// The tool speed of the release, m/s: ISO 10218-1's reduced speed, 250 mm/s (§5.6: the tool's
    /// limit in manual mode, with a person within reach of the arm). The release moves away from every
    /// hand near the arm, so its speed adds nothing to a contact; and at 0.25 m/s it clears 5 cm of
    /// intrusion in 0.2 s, so a contact that began with the stop is over within the 0.5 s that
    /// ISO/TS 15066 calls transient.
    pub release_speed: f64,
    /// Whether the driver releases itself from a protective stop (`false`: only a command that
    /// backs away moves the arm out; the ablation's row).
    pub release: bool,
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
            keep_occluded: true,
            lost_after: 1.0,
            window: 0.25,
            forget_after: 10.0,
            stale_speed: 0.05,
            retreat_speed: 0.1,
            release_after: 0.3,
            release_speed: 0.25,
            release: true,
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
            ("lost_after", self.lost_after),
            ("window", self.window),
            ("forget_after", self.forget_after),
            ("stale_speed", self.stale_speed),
            ("retreat_speed", self.retreat_speed),
            ("release_after", self.release_after),
            ("release_speed", self.release_speed),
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
/// The most samples kept of one person (sources that disagree, each kept for `window`).
pub const MAX_SAMPLES: usize = 16;
/// A sample stamped this far after now is refused; one stamped less far is taken as now, s (the
/// bus's horizon, `--future-tolerance-ms`, refuses the same before the driver sees it).
pub const FUTURE_TOLERANCE: f64 = 0.05;

/// The people's hands as the driver saw them: at most [`MAX_HANDS`] people, each forgotten once
/// unseen for `forget_after`.
///
/// Each person's hand is the worst case over their samples: a sample stays until a newer one
/// *explains* it (the hand could have gone from there to the newer place at `human_speed`, within
/// the sensor uncertainty), or `window` after it was stamped. So a far sample cannot hide a near
/// one: two sources that disagree are both believed, and an old-stamped sample that arrives late
/// removes nothing newer. Each sample's hand may have moved since it was stamped: its reach grows
/// at `human_speed` for every second past the reaction time `T_r`, which the protective distance
/// already covers (ISO/TS 15066 assumes the hand approaches at `v_h` all the while). A hand that is
/// no longer seen (occluded, often by the arm itself) keeps its last sample and so a growing
/// reach, and once unseen for `lost_after` the arm holds.
#[derive(Clone, Debug, Default)]
pub struct Hands {
    people: Vec<Person>,
    /// People forgotten: gone past `forget_after`, or pushed out by a newer one past `MAX_HANDS`.
    forgotten: u64,
}

#[derive(Clone, Debug)]
struct Person {
    id: HumanId,
    /// Positions and stamps, oldest stamp first; never empty.
    samples: Vec<(Vec3, f64)>,
}

impl Person {
    fn newest(&self) -> f64 {
        self.samples.last().map_or(f64::NEG_INFINITY, |s| s.1)
    }
}

/// A hand sample the monitor refuses.
#[derive(Clone, Debug, Error, PartialEq)]
pub enum HandReject {
    #[error("hand sample of {human} is not finite")]
    NotFinite { human: HumanId },
    #[error("hand sample of {human} is stamped {ahead:.3} s in the future")]
    Future { human: HumanId, ahead: f64 },
}

/// What the monitor allows now.
#[derive(Clone, Debug, PartialEq)]
pub struct Limit {
    /// The tool speed cap, m/s.
    pub speed: f64,
    /// The smallest separation between a hand's reach and the arm, m (infinite with none): each
    /// sample's distance less what the hand may have moved since.
    pub separation: f64,
    /// The smallest distance between a freshly seen hand and the arm, m (infinite with none).
    pub fresh_separation: f64,
    /// Some hand is stale, or none was ever seen.
    pub stale: bool,
    /// Some hand has been unseen for `lost_after`: the arm holds.
    pub lost: bool,
}

/// A place a hand may be: a sample, and how far the hand may have moved from it since.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reach {
    pub position: Vec3,
    pub radius: f64,
    /// The person was seen within `stale_after`.
    pub fresh: bool,
}

impl Hands {
    /// A hand sample of `human` at `position`, stamped `stamp` (cell time of the tracker's
    /// frame), arrived at cell time `now`.
    pub fn seen(
        &mut self,
        config: &SsmConfig,
        human: &HumanId,
        position: Vec3,
        stamp: f64,
        now: f64,
    ) -> Result<(), HandReject> {
        if !(position.iter().all(|x| x.is_finite()) && stamp.is_finite()) {
            return Err(HandReject::NotFinite {
                human: human.clone(),
            });
        }
        if stamp > now + FUTURE_TOLERANCE {
            return Err(HandReject::Future {
                human: human.clone(),
                ahead: stamp - now,
            });
        }
        let stamp = stamp.min(now);
        let person = match self.people.iter().position(|p| p.id == *human) {
            Some(i) => &mut self.people[i],
            None => {
                if self.people.len() >= MAX_HANDS
                    && let Some(stalest) = (0..self.people.len()).min_by(|&a, &b| {
                        self.people[a].newest().total_cmp(&self.people[b].newest())
                    })
                {
                    self.people.swap_remove(stalest);
                    self.forgotten += 1;
                }
                self.people.push(Person {
                    id: human.clone(),
                    samples: Vec::with_capacity(4),
                });
                self.people.last_mut().expect("just pushed")
            }
        };
        // Older samples this one explains go; newer ones stay whatever this one says.
        let slack = config.sensor_uncertainty;
        person.samples.retain(|&(p, at)| {
            !(at <= stamp && (p - position).norm() <= config.human_speed * (stamp - at) + slack)
        });
        let at = person.samples.partition_point(|s| s.1 <= stamp);
        person.samples.insert(at, (position, stamp));
        let newest = person.newest();
        let n = person.samples.len();
        // Unexplained samples last `window`; the newest always stays.
        let mut keep = n;
        person.samples.retain(|s| {
            keep -= 1;
            keep == 0 || newest - s.1 <= config.window
        });
        if person.samples.len() > MAX_SAMPLES {
            let extra = person.samples.len() - MAX_SAMPLES;
            person.samples.drain(..extra);
        }
        Ok(())
    }

    /// Forget every person unseen for longer than `config.forget_after` at cell time `now`.
    pub fn forget_gone(&mut self, config: &SsmConfig, now: f64) {
        let before = self.people.len();
        self.people
            .retain(|p| now - p.newest() <= config.forget_after);
        self.forgotten += (before - self.people.len()) as u64;
    }

    /// How many people are tracked.
    pub fn len(&self) -> usize {
        self.people.len()
    }

    pub fn is_empty(&self) -> bool {
        self.people.is_empty()
    }

    /// People forgotten so far (gone, or pushed out past [`MAX_HANDS`]).
    pub fn forgotten(&self) -> u64 {
        self.forgotten
    }

    /// Every place a hand may be at cell time `now`: each kept sample with its grown reach.
    pub fn reaches<'a>(
        &'a self,
        config: &'a SsmConfig,
        now: f64,
    ) -> impl Iterator<Item = Reach> + 'a {
        self.people.iter().flat_map(move |person| {
            let fresh = now - person.newest() <= config.stale_after;
            let grows = if config.keep_occluded {
                config.human_speed
            } else {
                0.0
            };
            person.samples.iter().map(move |&(position, at)| Reach {
                position,
                radius: grows * (now - at - config.reaction_time).max(0.0),
                fresh,
            })
        })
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
        let mut fresh_separation = f64::INFINITY;
        let mut stale = self.people.is_empty();
        let mut lost = false;
        for person in &self.people {
            let unseen = now - person.newest();
            stale |= unseen > config.stale_after;
            lost |= config.keep_occluded && unseen > config.lost_after;
        }
        for reach in self.reaches(config, now) {
            if !(reach.fresh || config.keep_occluded) {
                continue;
            }
            let d = distance(&reach.position);
            separation = separation.min(d - reach.radius);
            if reach.fresh {
                fresh_separation = fresh_separation.min(d);
            }
        }
        let mut speed = config.speed_limit(separation, decel);
        if stale {
            speed = speed.min(config.stale_speed);
        }
        if lost {
            speed = 0.0;
        }
        Limit {
            speed,
            separation,
            fresh_separation,
            stale,
            lost,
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
        hands.seen(&c, &h1, Vec3::zeros(), 1.0, 1.0).unwrap();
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
        hands.seen(&c, &h1, Vec3::zeros(), 1.0, 1.0).unwrap();
        let soon = 1.0 + c.forget_after - 0.5;
        hands.forget_gone(&c, soon);
        assert_eq!(hands.len(), 1, "not yet forgotten");
        let limit = hands.limit(&c, 2.0, soon, far);
        assert!(limit.lost && limit.speed == 0.0, "lost, not yet gone: held");
        let later = 1.0 + c.forget_after + 0.5;
        hands.forget_gone(&c, later);
        assert!(hands.is_empty());
        assert_eq!(hands.forgotten(), 1);
        for i in 0..(MAX_HANDS + 10) {
            let h: HumanId = format!("p{i}").parse().unwrap();
            let at = later + i as f64 * 1e-3;
            hands.seen(&c, &h, Vec3::zeros(), at, at).unwrap();
        }
        assert_eq!(hands.len(), MAX_HANDS);
        assert_eq!(hands.forgotten(), 11);
        // The newest are kept.
        let newest: HumanId = format!("p{}", MAX_HANDS + 9).parse().unwrap();
        assert!(hands.people.iter().any(|p| p.id == newest));
    }
}
