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
//! at all, caps the speed at `stale_speed`; a hand unseen for `lost_after` holds the arm. Losing
//! track never makes the arm faster: a lost person is never forgotten on a timeout. They stay where
//! they were last seen, their reach growing, until they are seen again (under their id, or under a
//! new id their reach explains), seen leaving the workspace, or cleared by the operator.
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
    /// `v_h`, m/s: ISO/TS 15066's 1.6 m/s (ISO 13855's walking speed, taken when the speed is not
    /// measured). The paper-era value, 0.5 m/s, a seated person's brisk reach, needs a risk
    /// assessment that says why (the study's ablation has its row).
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
    /// `None`, the default: a person is never forgotten on a timeout (only seen again, seen
    /// leaving the workspace, or cleared by the operator). `Some(s)`: forgotten once unseen this
    /// long, as before issue 37 (the ablation's row: the arm then moves into a hand the camera lost).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub forget_after: Option<f64>,
    /// The workspace, an axis-aligned box in the robot's base frame, m: a person whose last sample
    /// was outside it has been seen leaving, and is let go once stale. `None`: nobody is seen leaving.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub workspace: Option<Workspace>,
    /// A sample whose tracker confidence is below this says the tracker lost the hand: the person
    /// is kept where they were, their reach growing, and the sample moves nothing.
    pub min_confidence: f64,
    /// A new id first seen this close to where a person not seen since `stale_after` was last
    /// seen (and within their reach) is taken as that person renamed by the tracker, m. Beyond it a
    /// newcomer is someone else, however far the lost person's reach has grown: their reach soon
    /// spans the cell, and anyone walking in would otherwise let them go.
    pub reidentify_radius: f64,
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
    /// Whether the release also backs away from a lost person whose reach has come to the arm
    /// (`false`: only from a hand seen inside the protective distance; the ablation's row). The
    /// hand the arm occludes is often the one tying the box under the held tool.
    pub release_lost: bool,
}

impl Default for SsmConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            human_speed: 1.6,
            reaction_time: 0.1,
            intrusion: 0.0,
            sensor_uncertainty: 0.02,
            robot_uncertainty: 0.01,
            stale_after: 0.25,
            keep_occluded: true,
            lost_after: 1.0,
            window: 0.25,
            forget_after: None,
            workspace: None,
            min_confidence: 0.5,
            reidentify_radius: 0.3,
            stale_speed: 0.05,
            retreat_speed: 0.1,
            release_after: 0.3,
            release_speed: 0.25,
            release: true,
            release_lost: true,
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
            ("forget_after", self.forget_after.unwrap_or(0.0)),
            ("min_confidence", self.min_confidence),
            ("reidentify_radius", self.reidentify_radius),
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
        if let Some(w) = &self.workspace {
            for (field, v) in [("workspace.min", w.min), ("workspace.max", w.max)] {
                if let Some(&value) = v.iter().find(|x| !x.is_finite()) {
                    return Err(SsmConfigError { field, value });
                }
            }
            if let Some(i) = (0..3).find(|&i| w.min[i] >= w.max[i]) {
                return Err(SsmConfigError {
                    field: "workspace.max",
                    value: w.max[i],
                });
            }
        }
        Ok(())
    }
}

/// The workspace's boundary: inside it, a person may reach the arm.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Workspace {
    pub min: [f64; 3],
    pub max: [f64; 3],
}

impl Workspace {
    pub fn contains(&self, p: &Vec3) -> bool {
        (0..3).all(|i| (self.min[i]..=self.max[i]).contains(&p[i]))
    }
}

/// A monitor setting that is not finite, or negative (or a workspace whose `max` is not above its `min`).
#[derive(Clone, Debug, Error, PartialEq)]
#[error(
    "robot.driver.ssm.{field} = {value}: must be finite, not negative, and a workspace's max above its min"
)]
pub struct SsmConfigError {
    pub field: &'static str,
    pub value: f64,
}

/// The most people the monitor tracks at once. A newcomer past it is refused, never put in the
/// place of someone tracked: the arm holds until the operator clears the lost (counted).
pub const MAX_HANDS: usize = hrc_msgs::presence::MAX_MONITORED;
/// The most samples kept of one person (sources that disagree, each kept for `window`). Past it the
/// two oldest merge into one sphere that holds both, so no sample is ever dropped for room.
pub const MAX_SAMPLES: usize = 16;
/// A sample stamped this far after now is refused; one stamped less far is taken as now, s (the
/// bus's horizon, `--future-tolerance-ms`, refuses the same before the driver sees it).
pub const FUTURE_TOLERANCE: f64 = 0.05;

/// The people's hands as the driver saw them: at most [`MAX_HANDS`] people, none ever forgotten
/// on a timeout.
///
/// Each person's hand is the worst case over their samples: a sample stays until a newer one
/// *explains* it (the hand could have gone from there to the newer place at `human_speed`, within
/// the sensor uncertainty), or `window` after it was stamped. So a far sample cannot hide a near
/// one: two sources that disagree are both believed, and an old-stamped sample that arrives late
/// removes nothing newer. Each sample's hand may have moved since it was stamped: its reach grows
/// at `human_speed` for every second past the reaction time `T_r`, which the protective distance
/// already covers (ISO/TS 15066 assumes the hand approaches at `v_h` all the while). A hand that is
/// no longer seen (occluded, often by the arm itself) keeps its last sample and so a growing
/// reach, and once unseen for `lost_after` the arm holds, until the person is seen again (under
/// their id, or a new id their reach explains), seen leaving the workspace, or cleared by the
/// operator ([`Hands::clear`]).
#[derive(Clone, Debug, Default)]
pub struct Hands {
    people: Vec<Person>,
    /// A newcomer was refused for room since the operator last cleared: the arm holds.
    overflowed: bool,
    counts: HandCounts,
}

/// How people stopped counting, and how many newcomers were refused.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct HandCounts {
    /// Seen again under a new id that their reach explains.
    pub reidentified: u64,
    /// Seen leaving the workspace.
    pub left: u64,
    /// Cleared by the operator.
    pub cleared: u64,
    /// Forgotten on the ablation's timeout (`forget_after`).
    pub forgotten: u64,
    /// Newcomers refused because the table was full.
    pub refused: u64,
    /// Samples whose tracker said it had lost the hand (below `min_confidence`).
    pub unsure: u64,
}

#[derive(Clone, Debug)]
struct Person {
    id: HumanId,
    /// Samples, oldest stamp first; never empty.
    samples: Vec<Sample>,
}

/// A place the hand was at `at`, within `spread` (two samples merged for room), m.
#[derive(Clone, Copy, Debug)]
struct Sample {
    position: Vec3,
    at: f64,
    spread: f64,
}

impl Person {
    fn newest(&self) -> f64 {
        self.samples.last().map_or(f64::NEG_INFINITY, |s| s.at)
    }

    /// Whether a new id's first sample at `p`, stamped `at`, is this person renamed: every place
    /// they may have been (a merged sphere whole) is within `reidentify_radius` of `p`, and the
    /// hand could have gone from there to `p` by `at`.
    fn explained_by(&self, config: &SsmConfig, p: &Vec3, at: f64) -> bool {
        self.samples.iter().all(|s| {
            let d = (s.position - p).norm() + s.spread;
            d <= config.reidentify_radius
                && d <= config.human_speed * (at - s.at).max(0.0) + config.sensor_uncertainty
        })
    }
}

/// A hand sample the monitor refuses.
#[derive(Clone, Debug, Error, PartialEq)]
pub enum HandReject {
    #[error("hand sample of {human} is not finite")]
    NotFinite { human: HumanId },
    #[error("hand sample of {human} is stamped {ahead:.3} s in the future")]
    Future { human: HumanId, ahead: f64 },
    #[error(
        "hand sample of {human} refused: the monitor tracks {MAX_HANDS} people already; the arm holds until the operator clears the lost"
    )]
    Full { human: HumanId },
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
    /// Some hand has been unseen for `lost_after`, or a newcomer was refused for room: the arm holds.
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

/// A person unseen for `lost_after`: where they were last seen, and for how long not, s.
#[derive(Clone, Debug, PartialEq)]
pub struct LostPerson {
    pub human: HumanId,
    pub position: Vec3,
    pub unseen: f64,
}

impl Hands {
    /// A hand sample of `human` at `position` with the tracker's `confidence`, stamped `stamp`
    /// (cell time of the tracker's frame), arrived at cell time `now`.
    pub fn seen(
        &mut self,
        config: &SsmConfig,
        human: &HumanId,
        position: Vec3,
        confidence: f64,
        stamp: f64,
        now: f64,
    ) -> Result<(), HandReject> {
        if !(position.iter().all(|x| x.is_finite()) && stamp.is_finite() && confidence.is_finite())
        {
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
        let known = self.people.iter().position(|p| p.id == *human);
        if confidence < config.min_confidence {
            // The tracker says it lost the hand: the person stays where they were, growing. A
            // person not yet known is taken as seen there, which holds more, never less.
            self.counts.unsure += 1;
            if known.is_some() {
                return Ok(());
            }
        }
        let sure = confidence >= config.min_confidence;
        let i = match known {
            Some(i) => i,
            // An unsure sample never renames a lost person: its place is the tracker's guess.
            None => self.newcomer(config, human, &position, stamp, now, sure)?,
        };
        let person = &mut self.people[i];
        // Older samples this one explains go; newer ones stay whatever this one says.
        let slack = config.sensor_uncertainty;
        person.samples.retain(|s| {
            !(s.at <= stamp
                && (s.position - position).norm()
                    <= config.human_speed * (stamp - s.at) + slack - s.spread)
        });
        let at = person.samples.partition_point(|s| s.at <= stamp);
        person.samples.insert(
            at,
            Sample {
                position,
                at: stamp,
                spread: 0.0,
            },
        );
        let newest = person.newest();
        let n = person.samples.len();
        // Unexplained samples last `window`; the newest always stays.
        let mut keep = n;
        person.samples.retain(|s| {
            keep -= 1;
            keep == 0 || newest - s.at <= config.window
        });
        // For room, the two oldest become one sphere holding both, stamped the older: it grows at
        // least as fast as either did, so nothing either covered is given up.
        while person.samples.len() > MAX_SAMPLES {
            let (a, b) = (person.samples[0], person.samples[1]);
            let half = (b.position - a.position).norm() / 2.0;
            person.samples[1] = Sample {
                position: (a.position + b.position) / 2.0,
                at: a.at.min(b.at),
                // b grows from its own, later stamp: from a's it grows no less.
                spread: half + a.spread.max(b.spread),
            };
            person.samples.remove(0);
        }
        Ok(())
    }

    /// Where a newcomer goes: in the place of a person not seen since `stale_after` whose reach
    /// explains the sample (the tracker gave them a new id), or a new place if there is room.
    fn newcomer(
        &mut self,
        config: &SsmConfig,
        human: &HumanId,
        position: &Vec3,
        stamp: f64,
        now: f64,
        may_rename: bool,
    ) -> Result<usize, HandReject> {
        let explained = (0..self.people.len())
            .filter(|_| may_rename)
            .filter(|&i| {
                let p = &self.people[i];
                now - p.newest() > config.stale_after && p.explained_by(config, position, stamp)
            })
            .min_by(|&a, &b| self.people[b].newest().total_cmp(&self.people[a].newest()));
        let fresh = Person {
            id: human.clone(),
            samples: Vec::with_capacity(4),
        };
        if let Some(i) = explained {
            self.counts.reidentified += 1;
            // The old id's samples stay with the new one until a newer sample explains them.
            let old = std::mem::replace(&mut self.people[i], fresh);
            self.people[i].samples = old.samples;
            return Ok(i);
        }
        if self.people.len() >= MAX_HANDS {
            self.overflowed = true;
            self.counts.refused += 1;
            return Err(HandReject::Full {
                human: human.clone(),
            });
        }
        self.people.push(fresh);
        Ok(self.people.len() - 1)
    }

    /// Let go of those who are gone at cell time `now`: a person whose every kept sample is
    /// outside the workspace, and who has since been unseen for `stale_after`, has left. With the
    /// ablation's `forget_after`, also everyone unseen that long.
    pub fn drop_gone(&mut self, config: &SsmConfig, now: f64) {
        let counts = &mut self.counts;
        let workspace = config.workspace.as_ref();
        self.people.retain(|p| {
            let unseen = now - p.newest();
            let outside =
                workspace.is_some_and(|w| p.samples.iter().all(|s| !w.contains(&s.position)));
            if outside && unseen > config.stale_after {
                counts.left += 1;
                false
            } else if config.forget_after.is_some_and(|after| unseen > after) {
                counts.forgotten += 1;
                false
            } else {
                true
            }
        });
    }

    /// The operator's word that `human` (`None`: everyone lost, unseen for `lost_after`) is not at
    /// the cell. Clearing everyone, or anyone by name, also ends the hold of a refused newcomer (room
    /// was made, or the operator has seen that nobody else is there); a name the monitor does not
    /// track changes nothing. How many people were let go.
    pub fn clear(&mut self, config: &SsmConfig, human: Option<&HumanId>, now: f64) -> usize {
        let before = self.people.len();
        self.people.retain(|p| match human {
            Some(h) => p.id != *h,
            None => now - p.newest() <= config.lost_after,
        });
        let cleared = before - self.people.len();
        self.counts.cleared += cleared as u64;
        if human.is_none() || cleared > 0 {
            self.overflowed = false;
        }
        cleared
    }

    /// How many people are tracked.
    pub fn len(&self) -> usize {
        self.people.len()
    }

    pub fn is_empty(&self) -> bool {
        self.people.is_empty()
    }

    /// How people stopped counting, and the newcomers refused.
    pub fn counts(&self) -> HandCounts {
        self.counts
    }

    /// A newcomer was refused for room since the operator last cleared.
    pub fn overflowed(&self) -> bool {
        self.overflowed
    }

    /// Everyone unseen for `lost_after` at cell time `now`, the longest unseen first.
    pub fn lost(&self, config: &SsmConfig, now: f64) -> Vec<LostPerson> {
        let mut lost: Vec<LostPerson> = self
            .people
            .iter()
            .filter(|p| now - p.newest() > config.lost_after)
            .filter_map(|p| {
                let last = p.samples.last()?;
                Some(LostPerson {
                    human: p.id.clone(),
                    position: last.position,
                    unseen: now - last.at,
                })
            })
            .collect();
        lost.sort_by(|a, b| b.unseen.total_cmp(&a.unseen));
        lost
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
            person.samples.iter().map(move |s| Reach {
                position: s.position,
                radius: s.spread + grows * (now - s.at - config.reaction_time).max(0.0),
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
        let mut lost = self.overflowed;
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
        // At rest: v_h·T_r + Z_d + Z_r = 0.16 + 0.03.
        assert!((c.protective_distance(0.0, a) - 0.19).abs() < 1e-12);
        assert_eq!(c.speed_limit(0.19, a), 0.0);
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
        hands.seen(&c, &h1, Vec3::zeros(), 1.0, 1.0, 1.0).unwrap();
        let fresh = hands.limit(&c, 2.0, 1.1, far);
        assert!(!fresh.stale && fresh.speed > 1.0 && fresh.separation == 10.0);
        let stale = hands.limit(&c, 2.0, 1.0 + c.stale_after + 0.01, far);
        assert!(stale.stale && stale.speed == c.stale_speed);
        let near = hands.limit(&c, 2.0, 1.1, |_| 0.15);
        assert_eq!(
            near.speed, 0.0,
            "inside the protective distance: a protective stop"
        );
    }

    fn h(name: &str) -> HumanId {
        name.parse().unwrap()
    }

    /// A person the camera lost is never forgotten on a timeout: a minute later they still hold
    /// the arm, where main forgot them after 10 s and let the arm go at full speed. The ablation's
    /// timeout shows the bad outcome can be seen. Seen again, they hold no more.
    #[test]
    fn a_lost_person_is_never_forgotten_and_holds_the_arm() {
        let c = SsmConfig::default();
        let far = |_: &Vec3| 10.0;
        let mut hands = Hands::default();
        let (h1, h2) = (h("h1"), h("h2"));
        hands.seen(&c, &h1, Vec3::zeros(), 1.0, 1.0, 1.0).unwrap();
        // Someone else in view, as in the occlusion study: main's cap jumped to full speed then.
        for t in [30.0, 61.0] {
            hands
                .seen(&c, &h2, Vec3::new(5.0, 0.0, 0.0), 1.0, t, t)
                .unwrap();
            hands.drop_gone(&c, t);
            assert_eq!(hands.len(), 2, "nobody forgotten at {t} s");
            let limit = hands.limit(&c, 2.0, t, far);
            assert!(limit.lost && limit.speed == 0.0, "held at {t} s: {limit:?}");
            let lost = hands.lost(&c, t);
            assert_eq!(lost.len(), 1);
            assert_eq!(lost[0].human, h1);
            assert!((lost[0].unseen - (t - 1.0)).abs() < 1e-12);
        }
        // The ablation: forgotten after 10 s, and the arm free beside a hand it cannot see.
        let forgetful = SsmConfig {
            forget_after: Some(10.0),
            ..c.clone()
        };
        let mut old = hands.clone();
        old.drop_gone(&forgetful, 61.0);
        assert_eq!(old.len(), 1);
        assert_eq!(old.counts().forgotten, 1);
        assert!(!old.limit(&forgetful, 2.0, 61.0, far).lost);
        // Seen again under their id: tracked, not lost.
        hands.seen(&c, &h1, Vec3::zeros(), 1.0, 62.0, 62.0).unwrap();
        assert!(hands.lost(&c, 62.0).is_empty());
        assert!(!hands.limit(&c, 2.0, 62.0, far).lost);
    }

    /// A lost person is let go when a new id's reach explains them (the tracker renamed them),
    /// when they were last seen outside the workspace, or when the operator clears them; nothing else.
    #[test]
    fn a_lost_person_is_let_go_only_when_renamed_seen_leaving_or_cleared() {
        let c = SsmConfig {
            workspace: Some(Workspace {
                min: [-1.0, -1.0, -1.0],
                max: [1.0, 1.0, 1.0],
            }),
            ..SsmConfig::default()
        };
        let mut hands = Hands::default();
        // Renamed: h9 appears 0.2 m away 2 s later, within h1's reach.
        hands
            .seen(&c, &h("h1"), Vec3::zeros(), 1.0, 0.0, 0.0)
            .unwrap();
        hands
            .seen(&c, &h("h9"), Vec3::new(0.2, 0.0, 0.0), 1.0, 2.0, 2.0)
            .unwrap();
        assert_eq!(hands.len(), 1);
        assert_eq!(hands.counts().reidentified, 1);
        assert!(hands.lost(&c, 2.0).is_empty());
        // A newcomer farther away is someone else, though h9's reach would hold them.
        hands
            .seen(&c, &h("h3"), Vec3::new(0.9, 0.9, 0.0), 1.0, 4.0, 4.0)
            .unwrap();
        assert_eq!(hands.len(), 2);
        // Seen leaving: last seen outside the workspace, then unseen.
        hands
            .seen(&c, &h("h3"), Vec3::new(1.5, 0.0, 0.0), 1.0, 4.5, 4.5)
            .unwrap();
        hands.drop_gone(&c, 4.6);
        assert_eq!(hands.len(), 2, "outside but still seen");
        hands.drop_gone(&c, 4.5 + c.stale_after + 0.01);
        assert_eq!(hands.len(), 1);
        assert_eq!(hands.counts().left, 1);
        // Inside the workspace and unseen: kept however long.
        hands.drop_gone(&c, 1e6);
        assert_eq!(hands.len(), 1);
        // The operator clears the lost: the arm is free again.
        // An unsure sample of a new id beside them renames nobody.
        hands
            .seen(&c, &h("h8"), Vec3::new(0.2, 0.0, 0.0), 0.1, 99.0, 99.0)
            .unwrap();
        assert_eq!(hands.counts().reidentified, 1);
        assert_eq!(hands.len(), 2);
        assert_eq!(hands.clear(&c, None, 101.0), 2);
        assert!(hands.is_empty());
        assert_eq!(hands.counts().cleared, 2);
    }

    /// A crowd of new ids past the bound is refused and holds the arm; the people already tracked,
    /// the stalest included (the real person, where main pushed them out), all stay.
    #[test]
    fn a_full_table_refuses_newcomers_keeps_everyone_and_holds() {
        let c = SsmConfig::default();
        let far = |_: &Vec3| 10.0;
        let mut hands = Hands::default();
        hands
            .seen(&c, &h("real"), Vec3::zeros(), 1.0, 0.0, 0.0)
            .unwrap();
        let mut refused = 0;
        for i in 0..(MAX_HANDS + 10) {
            // Far apart, so no newcomer explains anyone.
            let p = Vec3::new(100.0 + 10.0 * i as f64, 0.0, 0.0);
            let at = 0.01 + i as f64 * 1e-4;
            match hands.seen(&c, &h(&format!("p{i}")), p, 1.0, at, at) {
                Err(HandReject::Full { .. }) => refused += 1,
                r => r.unwrap(),
            }
        }
        assert_eq!(hands.len(), MAX_HANDS);
        assert_eq!(refused, 11);
        assert_eq!(hands.counts().refused, 11);
        assert!(hands.people.iter().any(|p| p.id == h("real")));
        let limit = hands.limit(&c, 2.0, 0.02, far);
        assert!(limit.lost && limit.speed == 0.0, "{limit:?}");
        // A name the monitor does not track changes nothing: still held.
        assert_eq!(hands.clear(&c, Some(&h("nobody")), 0.02), 0);
        assert!(hands.overflowed());
        // The operator clears a person: the hold ends, and a newcomer finds room.
        assert_eq!(hands.clear(&c, Some(&h("p3")), 0.02), 1);
        assert!(!hands.overflowed());
        hands
            .seen(&c, &h("late"), Vec3::new(-50.0, 0.0, 0.0), 1.0, 0.02, 0.02)
            .unwrap();
    }

    /// Past the per-person bound, far samples merge with each other and with the near one, never
    /// push it out: the reach still covers the near place (main dropped it after sixteen).
    #[test]
    fn far_samples_never_push_out_a_near_one() {
        let c = SsmConfig::default();
        let mut hands = Hands::default();
        let near = Vec3::new(0.5, 0.0, 0.0);
        let dist = |p: &Vec3| (p - near).norm();
        hands.seen(&c, &h("h1"), near, 1.0, 0.0, 0.0).unwrap();
        for i in 0..40 {
            // Each far from the others and from the near one, within the window.
            let p = Vec3::new(3.0, 3.0 * (i as f64), 0.0);
            let at = 0.001 * (i + 1) as f64;
            hands.seen(&c, &h("h1"), p, 1.0, at, at).unwrap();
        }
        let n = hands.people[0].samples.len();
        assert!(n <= MAX_SAMPLES, "{n} samples");
        let limit = hands.limit(&c, 2.0, 0.05, dist);
        assert!(
            limit.separation <= 0.0,
            "the near place is still covered: {limit:?}"
        );
    }

    /// A tracker that says it lost the hand (low confidence) moves nothing: the hand stays where it
    /// was, growing, and still goes stale, then lost.
    #[test]
    fn a_sample_the_tracker_is_unsure_of_keeps_the_hand() {
        let c = SsmConfig::default();
        let mut hands = Hands::default();
        let near = Vec3::new(0.3, 0.0, 0.0);
        hands.seen(&c, &h("h1"), near, 1.0, 0.0, 0.0).unwrap();
        for i in 1..=40 {
            let t = 0.033 * i as f64;
            hands
                .seen(&c, &h("h1"), Vec3::new(9.0, 9.0, 9.0), 0.1, t, t)
                .unwrap();
        }
        assert_eq!(hands.counts().unsure, 40);
        let t = 0.033 * 40.0;
        let limit = hands.limit(&c, 2.0, t, |p| (p - near).norm());
        assert!(limit.separation <= 0.0 && limit.lost, "{limit:?}");
    }
}
