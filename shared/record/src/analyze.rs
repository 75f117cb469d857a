//! The paper's metrics of a recorded trial, through the study's metrics code
//! ([`hrc_core::metrics::TrialRecorder`]).
//!
//! Two ways to score, said in [`Score::scored_from`]:
//! - **ground truth**: a simulated trial's recording holds the simulation's truth after every step
//!   (`hrc/{cell}/sim/truth`: true hands, who is idle, the whole-arm distance). The recorder takes
//!   exactly the ticks the simulation took, so the metrics are the simulation's, to the bit.
//! - **tracked**: a real trial has only what travelled on the bus. One tick per robot state: the
//!   latest tracked hand of each person, the tool and the arm's links from the state's joints; a
//!   person is idle while their tracked hand moves slower than [`IDLE_SPEED`] (the paper's "hands
//!   still"), counted while the robot still works and before the last box is tied. The times come
//!   from the task events: the trial's start, the robot done, the last box tied.
//!
//! What cannot be computed is said, with why, in [`Score::missing`] (a recording with no robot state
//! has no tool to measure a distance to).

use hrc_arm::control::distance_to_arm;
use hrc_arm::wam::{Joints, Wam};
use hrc_core::Vec3;
use hrc_core::metrics::{Metric, Metrics, Tick, TrialMetrics, TrialRecorder};
use hrc_msgs::keys::Key;
use hrc_msgs::msg::{GoalSet, RobotState, SimTruth, TaskEvent};
use hrc_msgs::{CellId, GoalId, HumanId, Keys, Sample};
use hrc_scene::Scene;
use serde::Serialize;
use std::collections::{BTreeMap, BTreeSet, VecDeque};

use crate::Recording;

/// A tracked hand is still (idle, when the person is not done and the robot still works) when the
/// mean of its samples over the second half of the last [`SPEED_WINDOW`] is this close to the mean
/// over the first half, per second, m/s. Means, not sample to sample: a tracker's noise averages
/// out. Against the simulation's own idle on recordings of the simulated study (README), 1 cm/s
/// comes closest in total (8.2 s for 12.7 s) but agrees poorly trial by trial: the simulated bow
/// moves the hand 1 cm, barely above the default tracker's noise.
pub const IDLE_SPEED: f64 = 0.01;
/// The window a hand's speed is taken over, s.
pub const SPEED_WINDOW: f64 = 0.5;
/// A hand not seen for this long is lost: not counted idle, and no distance to it, s.
pub const HAND_LOST_AFTER: f64 = 0.5;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ScoredFrom {
    /// The simulation's ground truth, recorded beside the bus's samples.
    GroundTruth,
    /// The tracked hands, robot state and task events.
    Tracked,
}

/// Metrics that cannot be computed from a recording, and why.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Missing {
    pub metrics: Vec<Metric>,
    pub reason: String,
}

/// A recorded trial, scored.
#[derive(Clone, Debug, Serialize)]
pub struct Score {
    /// Each metric (named as in `summary.json`), `None` where it cannot be computed.
    pub metrics: Metrics<Option<f64>>,
    pub missing: Vec<Missing>,
    /// What a reader of the figures should know (ground truth with gaps, so scored tracked).
    pub notes: Vec<String>,
    pub scored_from: ScoredFrom,
    /// Every box stamped and tied.
    pub completed: bool,
    /// From the trial's start to its last step, s.
    pub duration_s: f64,
    /// Time the arm spent in a protective stop, from robot state, s.
    pub protective_stop_s: Option<f64>,
    /// Samples in the recording that are not valid messages of their key, per key (skipped).
    pub invalid: BTreeMap<String, u64>,
    /// The tasks the events show begun out of the scene's order ([`violations`]); `None` when the
    /// scene declares no precedence.
    pub precedence_violations: Option<Vec<Violation>>,
}

/// A task begun before a task it must follow was done ([`hrc_core::precedence`]).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Violation {
    /// When, from the trial's start, s.
    pub t: f64,
    /// The task begun, `robot:box2` or `human:box3`.
    pub task: String,
    /// The tasks it must follow that were not yet done.
    pub waiting_on: Vec<String>,
}

impl Score {
    /// Every metric, or the first reason one is missing.
    pub fn complete(&self) -> Result<TrialMetrics, &Missing> {
        match self.missing.first() {
            Some(m) => Err(m),
            None => Ok(TrialMetrics::from_array(
                self.metrics.into_array().map(|v| v.unwrap_or(f64::NAN)),
            )),
        }
    }
}

#[derive(Clone, Copy, Debug)]
pub struct Options {
    /// Score from the ground truth when the recording has it (otherwise from the tracked hands).
    pub ground_truth: bool,
    /// A tracked hand slower than this is still, m/s ([`IDLE_SPEED`]).
    pub idle_speed: f64,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            ground_truth: true,
            idle_speed: IDLE_SPEED,
        }
    }
}

/// What the recording holds, decoded.
#[derive(Default)]
pub(crate) struct Decoded {
    pub(crate) hands: Vec<(f64, HumanId, Vec3)>,
    states: Vec<(f64, RobotState)>,
    pub(crate) events: Vec<(f64, TaskEvent)>,
    /// With each its envelope's sequence number.
    truth: Vec<(u64, SimTruth)>,
    goals: Option<GoalSet>,
    invalid: BTreeMap<String, u64>,
}

pub(crate) fn decoded(rec: &Recording, keys: &Keys) -> Decoded {
    let mut d = Decoded::default();
    let mut arm = None;
    for m in &rec.messages {
        let Some(key) = keys.parse(&m.key) else {
            continue;
        };
        // Only what the metrics need is decoded.
        if !matches!(
            key,
            Key::Hand(_) | Key::RobotState(_) | Key::TaskEvents | Key::SimTruth | Key::Goals
        ) {
            continue;
        }
        let Ok(sample) = Sample::decode(key, &m.data) else {
            *d.invalid.entry(m.key.clone()).or_default() += 1;
            continue;
        };
        match sample {
            Sample::Hand(h, e) => d.hands.push((e.stamp, h, Vec3::from(e.body.position))),
            // One arm is scored: the first that reported.
            Sample::RobotState(a, e) if arm.get_or_insert_with(|| a.clone()) == &a => {
                d.states.push((e.stamp, e.body));
            }
            Sample::TaskEvent(e) => d.events.push((e.stamp, e.body.event)),
            Sample::SimTruth(e) => d.truth.push((e.seq, e.body)),
            Sample::Goals(e) => {
                d.goals.get_or_insert(e.body);
            }
            _ => {}
        }
    }
    d
}

/// The task's course, from the events.
struct Course {
    /// Trials started: one, in a recording of a trial.
    trials: usize,
    start: Option<f64>,
    robot_done: Option<f64>,
    /// When the last box was tied.
    human_done: Option<f64>,
    boxes_completed: usize,
    ended: Option<bool>,
}

fn course(d: &Decoded, goals: usize) -> Course {
    let (mut tied, mut stamped) = (BTreeSet::<&GoalId>::new(), BTreeSet::<&GoalId>::new());
    let mut c = Course {
        trials: 0,
        start: None,
        robot_done: None,
        human_done: None,
        boxes_completed: 0,
        ended: None,
    };
    for (t, e) in &d.events {
        match e {
            TaskEvent::TrialStarted { .. } => {
                c.trials += 1;
                c.start.get_or_insert(*t);
            }
            TaskEvent::Stamped { goal } => {
                stamped.insert(goal);
            }
            TaskEvent::RobotDone => {
                c.robot_done.get_or_insert(*t);
            }
            TaskEvent::Tied { goal, .. } => {
                tied.insert(goal);
                if tied.len() >= goals {
                    c.human_done.get_or_insert(*t);
                }
            }
            TaskEvent::TrialEnded { completed } => c.ended = Some(*completed),
            TaskEvent::Committed { .. }
            | TaskEvent::StampStarted { .. }
            | TaskEvent::Abandoned { .. } => {}
        }
    }
    c.boxes_completed = tied.intersection(&stamped).count();
    c
}

/// The violations of `scene`'s task precedence that the task events show, `None` when it declares
/// none. The robot's task begins at its `stamp_started`. A person's has no event of its start, so
/// it is checked when it ends, at its `tied`: a prerequisite still undone then was undone when the
/// tie began. A tie begun early and ended after its prerequisite is not seen (the simulation, which
/// knows when a tie begins, counts those too). Goals the scene does not know are skipped.
pub fn violations(events: &[(f64, TaskEvent)], scene: &Scene) -> Option<Vec<Violation>> {
    use hrc_core::precedence::{Agent, Task};
    let order = scene.precedence();
    if order.is_empty() {
        return None;
    }
    let n = scene.goals.len();
    let (mut tied, mut stamped) = (vec![false; n], vec![false; n]);
    let start = events
        .iter()
        .find(|(_, e)| matches!(e, TaskEvent::TrialStarted { .. }))
        .or(events.first())
        .map_or(0.0, |(t, _)| *t);
    let name = |t: Task| format!("{}:{}", t.agent.name(), scene.goals[t.goal].name);
    let mut found = vec![];
    for (t, e) in events {
        let (agent, goal) = match e {
            TaskEvent::StampStarted { goal } => (Agent::Robot, goal),
            TaskEvent::Tied { goal, .. } => (Agent::Human, goal),
            TaskEvent::Stamped { goal } => {
                if let Some(g) = scene.goal_index(goal.as_str()) {
                    stamped[g] = true;
                }
                continue;
            }
            _ => continue,
        };
        let Some(goal) = scene.goal_index(goal.as_str()) else {
            continue;
        };
        let task = Task { agent, goal };
        let waiting_on: Vec<String> = order.waiting_on(task, &tied, &stamped).map(name).collect();
        if !waiting_on.is_empty() {
            found.push(Violation {
                t: t - start,
                task: name(task),
                waiting_on,
            });
        }
        if agent == Agent::Human {
            tied[goal] = true;
        }
    }
    Some(found)
}

/// Score one recorded trial of `cell` in `scene` (its collision distance, arm and goals).
pub fn score(rec: &Recording, cell: &CellId, scene: &Scene, options: Options) -> Score {
    let keys = Keys::new(cell);
    let mut d = decoded(rec, &keys);
    // Samples in the order they were stamped, whatever order they arrived in.
    d.hands.sort_by(|a, b| a.0.total_cmp(&b.0));
    d.states.sort_by(|a, b| a.0.total_cmp(&b.0));
    let goals = d
        .goals
        .as_ref()
        .map_or(scene.goals.len(), |g| g.goals.len());
    let course = course(&d, goals);
    let protective_stop_s = (!d.states.is_empty()).then(|| {
        d.states
            .windows(2)
            .filter(|w| w[0].1.mode.is_protective())
            .map(|w| w[1].0 - w[0].0)
            // From +0: an empty sum of floats is -0.
            .fold(0.0, |a, b| a + b)
    });
    let restarts = d
        .truth
        .windows(2)
        .filter(|w| w[1].1.trial_time < w[0].1.trial_time)
        .count();
    // Steps of the truth lost on the bus (its seq skips) would be time missing from every metric.
    let lost: u64 = d
        .truth
        .windows(2)
        .map(|w| w[1].0.saturating_sub(w[0].0 + 1))
        .sum();
    let mut notes = vec![];
    let scoring = if course.trials > 1 || restarts > 0 {
        several_trials(course.trials.max(restarts + 1))
    } else if options.ground_truth && !d.truth.is_empty() && lost == 0 {
        from_truth(&d.truth, scene)
    } else {
        if options.ground_truth && lost > 0 {
            notes.push(format!(
                "the ground truth lost {lost} of {} steps on the bus: scored from the tracked hands",
                d.truth.len() as u64 + lost
            ));
        }
        tracked(&d, scene, &course, options)
    };
    Score {
        metrics: scoring.metrics,
        missing: scoring.missing,
        notes,
        scored_from: scoring.scored_from,
        completed: course
            .ended
            .unwrap_or(course.robot_done.is_some() && course.human_done.is_some()),
        duration_s: scoring.duration_s,
        protective_stop_s,
        precedence_violations: violations(&d.events, scene),
        invalid: d.invalid,
    }
}

/// What one way of scoring gives; [`score`] adds what every way shares.
struct Scoring {
    metrics: Metrics<Option<f64>>,
    missing: Vec<Missing>,
    scored_from: ScoredFrom,
    duration_s: f64,
}

/// A recording that holds several trials (an `hrc record` across `hrc run`'s three): refused, not
/// scored as one.
fn several_trials(n: usize) -> Scoring {
    Scoring {
        metrics: Metrics::from_fn(|_| None),
        missing: vec![Missing {
            metrics: Metric::ALL.to_vec(),
            reason: format!(
                "the recording holds {n} trials; score one trial per file (`hrc run --record` and `hrc study --record` write them so, and `hrc record --seconds` can cut one)"
            ),
        }],
        scored_from: ScoredFrom::Tracked,
        duration_s: 0.0,
    }
}

fn some(m: TrialMetrics) -> Metrics<Option<f64>> {
    Metrics::from_array(m.into_array().map(Some))
}

fn from_truth(truth: &[(u64, SimTruth)], scene: &Scene) -> Scoring {
    let mut rec = TrialRecorder::new(scene.sim.collision_distance);
    let mut hands = vec![];
    for (_, t) in truth {
        hands.clear();
        hands.extend(t.hands.iter().map(|&h| Vec3::from(h)));
        rec.record(&Tick {
            dt: t.dt,
            hands: &hands,
            ee: Vec3::from(t.tool),
            arm_distance: t.arm_distance.unwrap_or(f64::INFINITY),
            idle_humans: t.idle.iter().filter(|&&i| i).count(),
            robot_working: t.robot_working,
            tool_speed: t.tool_speed,
            protective_stop: t.protective_stop,
        });
    }
    let (_, last) = truth
        .last()
        .expect("scored from truth only when there is some");
    let cut = last.trial_time;
    Scoring {
        metrics: some(rec.finish(
            last.robot_done.unwrap_or(cut),
            last.human_done.unwrap_or(cut),
            last.boxes_completed as usize,
        )),
        missing: vec![],
        scored_from: ScoredFrom::GroundTruth,
        duration_s: cut,
    }
}

/// The metrics that need where the tool and the arm were, and where the hands were.
const DISTANCES: &[Metric] = &[
    Metric::CollisionTimePct,
    Metric::MinDistanceM,
    Metric::ArmMinDistanceM,
];
/// The contact metrics, which need that and the arm's speed and mode too.
const CONTACT: &[Metric] = &[
    Metric::ContactS,
    Metric::ContactStillS,
    Metric::ContactMovingS,
    Metric::LongestContactS,
    Metric::ClampEpisodes,
];

/// One person's tracked hand: its latest position and the samples of the speed window.
struct Track {
    window: VecDeque<(f64, Vec3)>,
}

impl Track {
    fn push(&mut self, t: f64, p: Vec3) {
        self.window.push_back((t, p));
        while self
            .window
            .front()
            .is_some_and(|&(t0, _)| t - t0 > SPEED_WINDOW)
        {
            self.window.pop_front();
        }
    }
    fn latest(&self) -> Option<(f64, Vec3)> {
        self.window.back().copied()
    }
    /// Still at `now`: seen lately, the window at least half full, and the mean of its second half
    /// of samples moved from the first half's slower than `speed`.
    fn still(&self, now: f64, speed: f64) -> bool {
        let n = self.window.len();
        let (Some(&(t0, _)), Some(&(t1, _))) = (self.window.front(), self.window.back()) else {
            return false;
        };
        if n < 4 || now - t1 >= HAND_LOST_AFTER || t1 - t0 < 0.5 * SPEED_WINDOW {
            return false;
        }
        let mean = |from: usize, to: usize| {
            let (t, p) = self
                .window
                .range(from..to)
                .fold((0.0, Vec3::zeros()), |(t, p), (ti, pi)| (t + ti, p + pi));
            let k = (to - from) as f64;
            (t / k, p / k)
        };
        let ((ta, a), (tb, b)) = (mean(0, n / 2), mean(n / 2, n));
        (b - a).norm() < speed * (tb - ta)
    }
}

fn tracked(d: &Decoded, scene: &Scene, course: &Course, options: Options) -> Scoring {
    let mut missing = vec![];
    if d.states.is_empty() {
        missing.push(Missing {
            metrics: [DISTANCES, CONTACT].concat(),
            reason: "the recording has no robot state: where the tool and the arm were is unknown"
                .into(),
        });
    }
    if d.hands.is_empty() {
        missing.push(Missing {
            metrics: [DISTANCES, CONTACT, &[Metric::IdleTimeS, Metric::IdlePct]].concat(),
            reason: "the recording has no tracked hand".into(),
        });
    }
    if d.events.is_empty() {
        missing.push(Missing {
            metrics: vec![
                Metric::RobotTimeS,
                Metric::HumanTimeS,
                Metric::TotalTimeS,
                Metric::BoxesCompleted,
            ],
            reason: "the recording has no task events: when the robot and the person finished is unknown"
                .into(),
        });
    }
    let first = [
        d.hands.first().map(|h| h.0),
        d.states.first().map(|s| s.0),
        d.events.first().map(|e| e.0),
    ]
    .into_iter()
    .flatten()
    .fold(f64::INFINITY, f64::min);
    let start = course.start.unwrap_or(first);
    let last = [
        d.hands.last().map(|h| h.0),
        d.states.last().map(|s| s.0),
        d.events.last().map(|e| e.0),
    ]
    .into_iter()
    .flatten()
    .fold(f64::NEG_INFINITY, f64::max);
    let cut = (last - start).max(0.0);

    // People in the order they first appear.
    let mut people: Vec<&HumanId> = vec![];
    for (_, h, _) in &d.hands {
        if !people.contains(&h) {
            people.push(h);
        }
    }
    let mut tracks: Vec<Track> = people
        .iter()
        .map(|_| Track {
            window: VecDeque::new(),
        })
        .collect();
    let wam = Wam::new(scene.robot.arm.tool_length);
    let mut rec = TrialRecorder::new(scene.sim.collision_distance);
    let (mut next_hand, mut last_tick) = (0, None);
    let mut hands = Vec::with_capacity(people.len());
    let ticks: Vec<(f64, Option<&RobotState>)> = if d.states.is_empty() {
        d.hands.iter().map(|h| (h.0, None)).collect()
    } else {
        d.states.iter().map(|(t, s)| (*t, Some(s))).collect()
    };
    for (t, state) in ticks {
        if t < start {
            continue;
        }
        while let Some((th, h, p)) = d.hands.get(next_hand)
            && *th <= t
        {
            if let Some(i) = people.iter().position(|q| *q == h) {
                tracks[i].push(*th, *p);
            }
            next_hand += 1;
        }
        // The hands seen lately: a lost one is nowhere, not where it was last.
        hands.clear();
        hands.extend(
            tracks
                .iter()
                .filter_map(|k| k.latest())
                .filter(|l| t - l.0 < HAND_LOST_AFTER)
                .map(|l| l.1),
        );
        let human_working = course.human_done.is_none_or(|done| t < done);
        let idle = if human_working {
            tracks
                .iter()
                .filter(|k| k.still(t, options.idle_speed))
                .count()
        } else {
            0
        };
        let (ee, arm_distance, tool_speed, protective_stop) = match state {
            Some(s) => {
                let frames = wam.frames(&Joints::from(s.joints));
                let arm = hands
                    .iter()
                    .map(|h| distance_to_arm(&frames, scene.robot.arm.link_radii, h))
                    .fold(f64::INFINITY, f64::min);
                let speed = Vec3::from(s.tool_velocity).norm();
                let stopped = s.mode.is_protective();
                (Vec3::from(s.tool), arm, speed, stopped)
            }
            None => (Vec3::repeat(f64::INFINITY), f64::INFINITY, 0.0, false),
        };
        rec.record(&Tick {
            dt: last_tick.map_or(0.0, |l| t - l),
            hands: &hands,
            ee,
            arm_distance,
            idle_humans: idle,
            robot_working: course.robot_done.is_none_or(|done| t < done),
            tool_speed,
            protective_stop,
        });
        last_tick = Some(t);
    }
    let m = rec.finish(
        course.robot_done.map_or(cut, |t| t - start),
        course.human_done.map_or(cut, |t| t - start),
        course.boxes_completed,
    );
    let gone = |metric: Metric| missing.iter().any(|m| m.metrics.contains(&metric));
    let metrics = Metrics::from_fn(|metric| Some(*m.get(metric)).filter(|_| !gone(metric)));
    Scoring {
        metrics,
        missing,
        scored_from: ScoredFrom::Tracked,
        duration_s: cut,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene(file: &str) -> Scene {
        let path = format!("{}/../../scenes/{file}", env!("CARGO_MANIFEST_DIR"));
        Scene::from_toml(&std::fs::read_to_string(&path).unwrap(), file).unwrap()
    }

    fn tied(goal: &str) -> TaskEvent {
        TaskEvent::Tied {
            human: "h1".parse().unwrap(),
            goal: goal.parse().unwrap(),
        }
    }

    #[test]
    fn a_task_begun_out_of_order_is_a_violation_and_one_in_order_is_not() {
        let events = vec![
            (
                1.0,
                TaskEvent::TrialStarted {
                    algorithm: "hindsight".into(),
                },
            ),
            // Stamped before it is tied: the robot's violation.
            (
                2.0,
                TaskEvent::StampStarted {
                    goal: "box1".parse().unwrap(),
                },
            ),
            // box3 before box1: the person's.
            (3.0, tied("box3")),
            (4.0, tied("box1")),
            (4.5, tied("box4")),
            (
                5.0,
                TaskEvent::StampStarted {
                    goal: "box3".parse().unwrap(),
                },
            ),
        ];
        let v = violations(&events, &scene("precedence.toml")).unwrap();
        assert_eq!(
            v,
            vec![
                Violation {
                    t: 1.0,
                    task: "robot:box1".into(),
                    waiting_on: vec!["human:box1".into()],
                },
                Violation {
                    t: 2.0,
                    task: "human:box3".into(),
                    waiting_on: vec!["human:box1".into()],
                },
            ]
        );
        // A scene with no order has nothing to violate, and says so apart from "none found".
        assert_eq!(violations(&events, &scene("gift-wrapping.toml")), None);
        assert_eq!(
            violations(&events[3..5], &scene("precedence.toml")),
            Some(vec![])
        );
    }
}
