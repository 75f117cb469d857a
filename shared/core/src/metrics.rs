//! The paper's per-trial metrics (§IV-B), accumulated one tick at a time.
//!
//! - minimum distance between a hand and the robot's end effector;
//! - percent of trial time with that distance under the collision threshold (8 cm);
//! - robot task time, human task time, total time (the larger of the two);
//! - human idle time: hands still, not working, counted only while the robot is still working
//!   (idle after the robot finished cannot be the robot's fault); idle percent of the human's time;
//! - boxes completed (stamped and tied);
//! - beyond the paper: the minimum distance between a hand and any part of the arm.

use crate::Vec3;
use serde::{Deserialize, Serialize};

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
}

/// The metrics of one trial.
pub type TrialMetrics = Metrics<f64>;

impl<T> Metrics<T> {
    /// Metric names in output order.
    pub const NAMES: [&'static str; 9] = [
        "collision_time_pct",
        "min_distance_m",
        "arm_min_distance_m",
        "robot_time_s",
        "human_time_s",
        "total_time_s",
        "idle_time_s",
        "idle_pct",
        "boxes_completed",
    ];

    /// Values in the order of [`Self::NAMES`].
    pub fn into_array(self) -> [T; 9] {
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
        ]
    }

    /// From values in the order of [`Self::NAMES`].
    pub fn from_array(v: [T; 9]) -> Self {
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
        }
    }

    /// Build each metric from its index in [`Self::NAMES`].
    pub fn from_fn(f: impl FnMut(usize) -> T) -> Self {
        Self::from_array(std::array::from_fn(f))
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
}

#[derive(Clone, Debug)]
pub struct TrialRecorder {
    collision_distance: f64,
    elapsed: f64,
    collision: f64,
    min_ee: f64,
    min_arm: f64,
    idle: f64,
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
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
    }
}
