//! The paper's per-trial metrics (§IV-B), accumulated one tick at a time.
//!
//! - minimum distance between a hand and the robot's end effector;
//! - percent of trial time with that distance under the collision threshold (8 cm);
//! - robot task time, human task time, total time (the larger of the two);
//! - human idle time: hands still, not working, counted only while the robot is still working
//!   (idle after the robot finished cannot be the robot's fault); idle percent of the human's time;
//! - boxes completed (stamped and tied);
//! - beyond the paper: the minimum distance between a hand and any part of the arm;
//! - beyond the paper, the hazard a monitor can create (issue 25's endpoints, fixed before the
//!   monitor changed): **contact** seconds, a hand within the collision distance of the tool (the
//!   paper's collision, in seconds rather than percent), split into the tool still
//!   ([`STILL_SPEED`]) and moving, the longest unbroken contact, and **clamp episodes**: a
//!   protective stop lasting longer than [`CLAMP_AFTER`] with a hand within the collision distance
//!   of any part of the arm the whole time (ISO/TS 15066's quasi-static contact: the arm holds a
//!   hand and does not let go).

use crate::Vec3;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// The paper's metrics, one `T` each: `f64` for one trial ([`TrialMetrics`]), a mean and SD for a
/// study. Field names are the keys of `summary.json` and the columns of `trials.csv`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Metrics<T> {
    pub collision_time_pct: T,
    pub min_distance_m: T,
    pub arm_min_distance_m: T,
    pub robot_time_s: T,
    pub human_time_s: T,
    pub total_time_s: T,
    pub idle_time_s: T,
    pub idle_pct: T,
    pub boxes_completed: T,
    pub contact_s: T,
    pub contact_still_s: T,
    pub contact_moving_s: T,
    pub longest_contact_s: T,
    pub clamp_episodes: T,
}

/// Below this tool speed a contact is with the tool still, m/s.
pub const STILL_SPEED: f64 = 0.005;
/// A protective stop with a hand this long within the collision distance of the arm is a clamp, s.
pub const CLAMP_AFTER: f64 = 1.0;

/// The metrics of one trial.
pub type TrialMetrics = Metrics<f64>;

/// One metric: a field of [`Metrics`], by name. The names are `summary.json`'s keys and
/// `trials.csv`'s columns; [`Metric::ALL`] is their output order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Metric {
    CollisionTimePct,
    MinDistanceM,
    ArmMinDistanceM,
    RobotTimeS,
    HumanTimeS,
    TotalTimeS,
    IdleTimeS,
    IdlePct,
    BoxesCompleted,
    ContactS,
    ContactStillS,
    ContactMovingS,
    LongestContactS,
    ClampEpisodes,
}

impl Metric {
    /// Every metric, in output order (the fields' order).
    pub const ALL: [Metric; 14] = [
        Metric::CollisionTimePct,
        Metric::MinDistanceM,
        Metric::ArmMinDistanceM,
        Metric::RobotTimeS,
        Metric::HumanTimeS,
        Metric::TotalTimeS,
        Metric::IdleTimeS,
        Metric::IdlePct,
        Metric::BoxesCompleted,
        Metric::ContactS,
        Metric::ContactStillS,
        Metric::ContactMovingS,
        Metric::LongestContactS,
        Metric::ClampEpisodes,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Metric::CollisionTimePct => "collision_time_pct",
            Metric::MinDistanceM => "min_distance_m",
            Metric::ArmMinDistanceM => "arm_min_distance_m",
            Metric::RobotTimeS => "robot_time_s",
            Metric::HumanTimeS => "human_time_s",
            Metric::TotalTimeS => "total_time_s",
            Metric::IdleTimeS => "idle_time_s",
            Metric::IdlePct => "idle_pct",
            Metric::BoxesCompleted => "boxes_completed",
            Metric::ContactS => "contact_s",
            Metric::ContactStillS => "contact_still_s",
            Metric::ContactMovingS => "contact_moving_s",
            Metric::LongestContactS => "longest_contact_s",
            Metric::ClampEpisodes => "clamp_episodes",
        }
    }

    /// Their names, comma-separated.
    pub fn list(metrics: &[Metric]) -> String {
        metrics
            .iter()
            .map(|m| m.name())
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// Its place in [`Self::ALL`], and in [`Metrics::into_array`].
    pub fn index(self) -> usize {
        self as usize
    }
}

impl fmt::Display for Metric {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.pad(self.name())
    }
}

/// A name that is no metric.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{0:?} is not a metric (one of {names})", names = Metric::ALL.map(Metric::name).join(", "))]
pub struct UnknownMetric(pub String);

impl FromStr for Metric {
    type Err = UnknownMetric;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Metric::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| UnknownMetric(s.to_owned()))
    }
}

impl<T> Metrics<T> {
    /// The value of `m`.
    pub fn get(&self, m: Metric) -> &T {
        match m {
            Metric::CollisionTimePct => &self.collision_time_pct,
            Metric::MinDistanceM => &self.min_distance_m,
            Metric::ArmMinDistanceM => &self.arm_min_distance_m,
            Metric::RobotTimeS => &self.robot_time_s,
            Metric::HumanTimeS => &self.human_time_s,
            Metric::TotalTimeS => &self.total_time_s,
            Metric::IdleTimeS => &self.idle_time_s,
            Metric::IdlePct => &self.idle_pct,
            Metric::BoxesCompleted => &self.boxes_completed,
            Metric::ContactS => &self.contact_s,
            Metric::ContactStillS => &self.contact_still_s,
            Metric::ContactMovingS => &self.contact_moving_s,
            Metric::LongestContactS => &self.longest_contact_s,
            Metric::ClampEpisodes => &self.clamp_episodes,
        }
    }

    /// Values in the order of [`Metric::ALL`].
    pub fn into_array(self) -> [T; 14] {
        [
            self.collision_time_pct,
            self.min_distance_m,
            self.arm_min_distance_m,
            self.robot_time_s,
            self.human_time_s,
            self.total_time_s,
            self.idle_time_s,
            self.idle_pct,
            self.boxes_completed,
            self.contact_s,
            self.contact_still_s,
            self.contact_moving_s,
            self.longest_contact_s,
            self.clamp_episodes,
        ]
    }

    /// From values in the order of [`Metric::ALL`].
    pub fn from_array(v: [T; 14]) -> Self {
        let [
            collision_time_pct,
            min_distance_m,
            arm_min_distance_m,
            robot_time_s,
            human_time_s,
            total_time_s,
            idle_time_s,
            idle_pct,
            boxes_completed,
            contact_s,
            contact_still_s,
            contact_moving_s,
            longest_contact_s,
            clamp_episodes,
        ] = v;
        Self {
            collision_time_pct,
            min_distance_m,
            arm_min_distance_m,
            robot_time_s,
            human_time_s,
            total_time_s,
            idle_time_s,
            idle_pct,
            boxes_completed,
            contact_s,
            contact_still_s,
            contact_moving_s,
            longest_contact_s,
            clamp_episodes,
        }
    }

    /// Build each metric from what it is.
    pub fn from_fn(mut f: impl FnMut(Metric) -> T) -> Self {
        Self::from_array(std::array::from_fn(|i| f(Metric::ALL[i])))
    }
}

/// What one tick contributes.
#[derive(Clone, Copy, Debug)]
pub struct Tick<'a> {
    pub dt: f64,
    /// True hand positions, one per human.
    pub hands: &'a [Vec3],
    pub ee: Vec3,
    /// Minimum distance from any hand to any part of the arm.
    pub arm_distance: f64,
    /// How many humans are idle (waiting, hands still) this tick.
    pub idle_humans: usize,
    /// The robot still has work to do.
    pub robot_working: bool,
    /// How fast the tool moves, m/s.
    pub tool_speed: f64,
    /// The arm's driver is in a protective stop (speed and separation monitoring).
    pub protective_stop: bool,
}

#[derive(Clone, Debug)]
pub struct TrialRecorder {
    collision_distance: f64,
    elapsed: f64,
    collision: f64,
    min_ee: f64,
    min_arm: f64,
    idle: f64,
    contact_still: f64,
    contact_moving: f64,
    /// The unbroken contact now, and the longest.
    contact_run: f64,
    longest_contact: f64,
    /// How long the arm has been stopped with a hand near it; whether that stretch was counted.
    clamp_run: f64,
    clamp_counted: bool,
    clamp_episodes: usize,
}

impl TrialRecorder {
    pub fn new(collision_distance: f64) -> Self {
        Self {
            collision_distance,
            elapsed: 0.0,
            collision: 0.0,
            min_ee: f64::INFINITY,
            min_arm: f64::INFINITY,
            idle: 0.0,
            contact_still: 0.0,
            contact_moving: 0.0,
            contact_run: 0.0,
            longest_contact: 0.0,
            clamp_run: 0.0,
            clamp_counted: false,
            clamp_episodes: 0,
        }
    }

    pub fn record(&mut self, tick: &Tick) {
        self.elapsed += tick.dt;
        let d = tick
            .hands
            .iter()
            .map(|h| (h - tick.ee).norm())
            .fold(f64::INFINITY, f64::min);
        self.min_ee = self.min_ee.min(d);
        self.min_arm = self.min_arm.min(tick.arm_distance);
        if d < self.collision_distance {
            self.collision += tick.dt;
            if tick.tool_speed < STILL_SPEED {
                self.contact_still += tick.dt;
            } else {
                self.contact_moving += tick.dt;
            }
            self.contact_run += tick.dt;
            self.longest_contact = self.longest_contact.max(self.contact_run);
        } else {
            self.contact_run = 0.0;
        }
        if tick.protective_stop && tick.arm_distance < self.collision_distance {
            self.clamp_run += tick.dt;
            if self.clamp_run > CLAMP_AFTER && !self.clamp_counted {
                self.clamp_counted = true;
                self.clamp_episodes += 1;
            }
        } else {
            self.clamp_run = 0.0;
            self.clamp_counted = false;
        }
        if tick.robot_working && !tick.hands.is_empty() {
            self.idle += tick.dt * tick.idle_humans as f64 / tick.hands.len() as f64;
        }
    }

    /// Seconds under the collision threshold so far.
    pub fn collision_time(&self) -> f64 {
        self.collision
    }

    pub fn finish(&self, robot_time: f64, human_time: f64, boxes_completed: usize) -> TrialMetrics {
        let total = robot_time.max(human_time);
        let pct = |x: f64, of: f64| if of > 0.0 { 100.0 * x / of } else { 0.0 };
        TrialMetrics {
            collision_time_pct: pct(self.collision, total.max(self.elapsed.min(total))),
            min_distance_m: self.min_ee,
            arm_min_distance_m: self.min_arm,
            robot_time_s: robot_time,
            human_time_s: human_time,
            total_time_s: total,
            idle_time_s: self.idle,
            idle_pct: pct(self.idle, human_time),
            boxes_completed: boxes_completed as f64,
            contact_s: self.collision,
            contact_still_s: self.contact_still,
            contact_moving_s: self.contact_moving,
            longest_contact_s: self.longest_contact,
            clamp_episodes: self.clamp_episodes as f64,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A metric's name is its field's: what serde writes for the field and for the enum alike.
    #[test]
    fn a_metric_is_named_as_its_field() {
        let m = Metrics::from_fn(|m| m.index() as f64);
        let json = serde_json::to_value(m).unwrap();
        let fields: Vec<&String> = json.as_object().unwrap().keys().collect();
        assert_eq!(fields.len(), Metric::ALL.len());
        for (i, metric) in Metric::ALL.into_iter().enumerate() {
            assert_eq!(metric.index(), i);
            assert_eq!(json[metric.name()], serde_json::json!(i as f64), "{metric}");
            assert_eq!(*m.get(metric), i as f64);
            assert_eq!(serde_json::to_value(metric).unwrap(), metric.name());
            assert_eq!(metric.name().parse::<Metric>(), Ok(metric));
        }
        assert!("contact".parse::<Metric>().is_err());
    }

    #[test]
    fn collision_and_idle_are_accumulated_as_defined() {
        let mut rec = TrialRecorder::new(0.08);
        let far = [Vec3::new(1.0, 0.0, 0.0)];
        let near = [Vec3::new(0.05, 0.0, 0.0)];
        // 10 s, 1 s of it in collision; idle 2 s while the robot works and 3 s after it is done.
        for k in 0..1000 {
            let hands = if (100..200).contains(&k) { &near } else { &far };
            let idle = usize::from((300..500).contains(&k) || k >= 700);
            rec.record(&Tick {
                dt: 0.01,
                hands,
                ee: Vec3::zeros(),
                arm_distance: 0.5,
                idle_humans: idle,
                robot_working: k < 700,
                tool_speed: if k < 150 { 0.0 } else { 0.1 },
                protective_stop: false,
            });
        }
        let m = rec.finish(7.0, 10.0, 4);
        assert!(
            (m.collision_time_pct - 10.0).abs() < 1e-9,
            "{}",
            m.collision_time_pct
        );
        assert!((m.idle_time_s - 2.0).abs() < 1e-9);
        assert!((m.idle_pct - 20.0).abs() < 1e-9);
        assert!((m.min_distance_m - 0.05).abs() < 1e-12);
        assert_eq!(m.total_time_s, 10.0);
        assert_eq!(m.boxes_completed, 4.0);
        assert!((m.contact_s - 1.0).abs() < 1e-9);
        assert!(
            (m.contact_still_s - 0.5).abs() < 1e-9,
            "{}",
            m.contact_still_s
        );
        assert!((m.contact_moving_s - 0.5).abs() < 1e-9);
        assert!((m.longest_contact_s - 1.0).abs() < 1e-9);
        assert_eq!(m.clamp_episodes, 0.0, "no protective stop");
    }

    /// A stop with a hand at the arm is a clamp once it lasts past `CLAMP_AFTER`, counted once per
    /// stretch; a short one, or one with the hand clear, is not.
    #[test]
    fn a_clamp_is_a_long_stop_with_a_hand_at_the_arm() {
        let mut rec = TrialRecorder::new(0.08);
        let hands = [Vec3::new(1.0, 0.0, 0.0)];
        let mut tick = |stop: bool, arm_distance: f64, n: usize| {
            for _ in 0..n {
                rec.record(&Tick {
                    dt: 0.01,
                    hands: &hands,
                    ee: Vec3::zeros(),
                    arm_distance,
                    idle_humans: 0,
                    robot_working: true,
                    tool_speed: 0.0,
                    protective_stop: stop,
                });
            }
        };
        tick(true, 0.02, 250); // one clamp, 2.5 s
        tick(false, 0.02, 10);
        tick(true, 0.02, 90); // 0.9 s: not a clamp
        tick(true, 0.5, 300); // stopped, hand clear: not a clamp
        tick(true, 0.02, 120); // a second clamp
        let m = rec.finish(10.0, 10.0, 4);
        assert_eq!(m.clamp_episodes, 2.0);
        assert_eq!(m.contact_s, 0.0, "the hand never came near the tool");
    }
}
