//! The simulated people at the table, their tracker, and the task's bookkeeping: the one cell loop
//! that both the study (hrc-experiment's trial) and perception's simulated source step.
//!
//! Each [`People::step`]:
//! 1. every person moves, seeing the tool and which boxes are tied and which another person claims;
//!    a finished bow is a tie;
//! 2. the paper's metrics take the true hands, the tool and the whole arm (ground truth only the
//!    simulation has);
//! 3. at the tracker's rate every hand that is not lost is sampled with the tracker's noise, and the
//!    samples whose latency has passed are delivered, stamped with their frame's time.
//!
//! Times are since the first step, so a caller on a wall clock (UNIX time) runs the same trial as one
//! that starts at zero.

use crate::human::{HumanEvent, Participant, SimHuman, View};
use hrc_arm::control::distance_to_arm;
use hrc_arm::wam::{Joints, Wam};
use hrc_core::Vec3;
use hrc_core::metrics::{Tick, TrialMetrics, TrialRecorder};
use hrc_core::precedence::{Agent, Precedence};
use hrc_core::rng::Rng;
use hrc_msgs::msg::SimTruth;
use hrc_scene::{Scene, TrackerConfig};
use std::collections::VecDeque;

/// A hand sample as the tracker delivers it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    /// Index of the person (scene order).
    pub human: usize,
    /// The frame's time, since the first step, s.
    pub t: f64,
    pub position: Vec3,
}

/// What one step produced.
#[derive(Clone, Debug, Default)]
pub struct Output {
    /// `(person, box)` for every bow finished this step.
    pub ties: Vec<(usize, usize)>,
    /// People who finished their last box this step.
    pub done: Vec<usize>,
    /// `(person, box)` for every bow started this step that task precedence did not allow yet.
    pub violations: Vec<(usize, usize)>,
    /// Samples delivered this step, in frame order.
    pub samples: Vec<Sample>,
}

impl Output {
    fn clear(&mut self) {
        self.ties.clear();
        self.done.clear();
        self.violations.clear();
        self.samples.clear();
    }
}

/// The simulated hand tracker: a frame every `1/rate`, Gaussian noise, a fixed latency, and
/// dropouts that start as a Poisson process per person.
#[derive(Clone, Debug)]
struct Tracker {
    period: f64,
    next_frame: f64,
    noise_sd: f64,
    latency: f64,
    /// Mean time between dropouts, s (infinite: none).
    mean_gap: f64,
    dropout: [f64; 2],
    noise: Rng,
    dropouts: Rng,
    /// Per person: lost until, and when the next dropout starts.
    lost_until: Vec<f64>,
    next_dropout: Vec<f64>,
    in_flight: VecDeque<Sample>,
}

impl Tracker {
    fn new(config: &TrackerConfig, people: usize, seed: u64) -> Self {
        // The trial's draws come from streams of their own, so a tracker with fixed values and no
        // dropouts gives the noise of one that never had those settings.
        let mut setup = Rng::derive(seed, "tracker-setup", 0);
        let noise_sd = setup.range(config.noise[0], config.noise[1]);
        let latency = setup.range(config.latency[0], config.latency[1]);
        let mean_gap = if config.dropouts_per_min > 0.0 {
            60.0 / config.dropouts_per_min
        } else {
            f64::INFINITY
        };
        let mut dropouts = Rng::derive(seed, "tracker-dropout", 0);
        let next_dropout = (0..people)
            .map(|_| exponential(&mut dropouts, mean_gap))
            .collect();
        Self {
            period: 1.0 / config.rate,
            next_frame: 0.0,
            noise_sd,
            latency,
            mean_gap,
            dropout: config.dropout,
            noise: Rng::derive(seed, "tracker", 0),
            dropouts,
            lost_until: vec![f64::NEG_INFINITY; people],
            next_dropout,
            in_flight: VecDeque::new(),
        }
    }

    /// Take a frame of `hands` if one is due at `t`, then deliver what has arrived.
    fn step(&mut self, t: f64, hands: &[Vec3], out: &mut Vec<Sample>) {
        if t + 1e-9 >= self.next_frame {
            // The next frame a period on, or past a gap in the steps: at most one frame a step.
            while self.next_frame <= t + 1e-9 {
                self.next_frame += self.period;
            }
            for (human, hand) in hands.iter().enumerate() {
                let n = Vec3::new(
                    self.noise.normal(),
                    self.noise.normal(),
                    self.noise.normal(),
                ) * self.noise_sd;
                if t >= self.next_dropout[human] {
                    let length = self.dropouts.range(self.dropout[0], self.dropout[1]);
                    self.lost_until[human] = t + length;
                    self.next_dropout[human] =
                        t + length + exponential(&mut self.dropouts, self.mean_gap);
                }
                if t >= self.lost_until[human] {
                    self.in_flight.push_back(Sample {
                        human,
                        t,
                        position: hand + n,
                    });
                }
            }
        }
        while let Some(s) = self.in_flight.front()
            && s.t + self.latency <= t + 1e-9
        {
            out.push(*s);
            self.in_flight.pop_front();
        }
    }
}

/// Exponentially distributed with `mean` (infinite for an infinite mean).
fn exponential(rng: &mut Rng, mean: f64) -> f64 {
    if mean.is_infinite() {
        return f64::INFINITY;
    }
    -mean * (1.0 - rng.uniform()).ln()
}

/// The people of one trial, their tracker and the task's bookkeeping.
#[derive(Clone, Debug)]
pub struct People {
    humans: Vec<SimHuman>,
    boxes: Vec<Vec3>,
    tied: Vec<bool>,
    stamped: Vec<bool>,
    /// Scratch: boxes another person claims.
    claimed: Vec<bool>,
    /// The scene's task precedence, and which boxes it does not allow the people yet.
    precedence: Precedence,
    blocked: Vec<bool>,
    /// The box each person was tying at the last step, to see bows start.
    tying: Vec<Option<usize>>,
    hands: Vec<Vec3>,
    finished: Vec<bool>,
    tracker: Tracker,
    // Ground truth for the paper's metrics.
    recorder: TrialRecorder,
    wam: Wam,
    link_radii: [f64; 4],
    origin: Option<f64>,
    last_t: Option<f64>,
    robot_done: Option<f64>,
    human_done: Option<f64>,
    /// The last step's contribution to the metrics, for [`People::truth`].
    last_dt: f64,
    last_arm_distance: f64,
    last_tool: Vec3,
    last_tool_speed: f64,
    last_protective_stop: bool,
    last_robot_working: bool,
}

/// The arm as the people see it at a step.
#[derive(Clone, Copy, Debug)]
pub struct ArmSeen<'a> {
    pub tool: Vec3,
    /// For the whole-arm distance; `None` before the arm has reported them.
    pub joints: Option<&'a Joints>,
    /// How fast the tool moves, m/s.
    pub tool_speed: f64,
    /// The driver is in a protective stop.
    pub protective_stop: bool,
}

impl ArmSeen<'_> {
    /// An arm standing still at `tool`, its joints unknown: for tests and benches of the people.
    pub fn parked(tool: Vec3) -> Self {
        Self {
            tool,
            joints: None,
            tool_speed: 0.0,
            protective_stop: false,
        }
    }
}

impl People {
    /// `participants`, one per person of `scene` (`human.rest`), on their `trial_index`-th trial
    /// (0-based, for learning), with the random streams of `seed`.
    pub fn new(scene: &Scene, participants: &[Participant], trial_index: usize, seed: u64) -> Self {
        let n_boxes = scene.goals.len();
        let humans: Vec<SimHuman> = participants
            .iter()
            .enumerate()
            .map(|(i, p)| {
                SimHuman::new(
                    &scene.human,
                    i,
                    p.clone(),
                    trial_index,
                    n_boxes,
                    Rng::derive(seed, "human", i as u64),
                )
            })
            .collect();
        let hands = humans.iter().map(SimHuman::hand).collect();
        Self {
            tracker: Tracker::new(&scene.sim.tracker, humans.len(), seed),
            finished: vec![false; humans.len()],
            humans,
            boxes: scene.goal_positions(),
            tied: vec![false; n_boxes],
            stamped: vec![false; n_boxes],
            claimed: vec![false; n_boxes],
            precedence: scene.precedence(),
            blocked: vec![false; n_boxes],
            tying: vec![None; participants.len()],
            hands,
            recorder: TrialRecorder::new(scene.sim.collision_distance),
            wam: Wam::new(scene.robot.arm.tool_length),
            link_radii: scene.robot.arm.link_radii,
            origin: None,
            last_t: None,
            robot_done: None,
            human_done: None,
            last_dt: 0.0,
            last_arm_distance: f64::INFINITY,
            last_tool: Vec3::zeros(),
            last_tool_speed: 0.0,
            last_protective_stop: false,
            last_robot_working: true,
        }
    }

    pub fn len(&self) -> usize {
        self.humans.len()
    }
    pub fn is_empty(&self) -> bool {
        self.humans.is_empty()
    }
    /// The true hands, after the last step.
    pub fn hands(&self) -> &[Vec3] {
        &self.hands
    }
    pub fn tied(&self) -> &[bool] {
        &self.tied
    }
    pub fn stamped(&self) -> &[bool] {
        &self.stamped
    }
    /// Which boxes task precedence does not allow the people yet (as of the last step).
    pub fn blocked(&self) -> &[bool] {
        &self.blocked
    }

    fn update_blocked(&mut self) {
        if self.precedence.is_empty() {
            return;
        }
        let mut available = std::mem::take(&mut self.blocked);
        self.precedence
            .available_to(Agent::Human, &self.tied, &self.stamped, &mut available);
        available.iter_mut().for_each(|a| *a = !*a);
        self.blocked = available;
    }

    pub fn all_tied(&self) -> bool {
        self.tied.iter().all(|&t| t)
    }
    pub fn robot_done(&self) -> bool {
        self.robot_done.is_some()
    }

    /// Cell time `t` as time since the first step.
    pub fn trial_time(&self, t: f64) -> f64 {
        self.origin.map_or(0.0, |o| t - o)
    }

    /// The robot stamped box `b`.
    pub fn stamped_box(&mut self, b: usize) {
        if let Some(s) = self.stamped.get_mut(b) {
            *s = true;
        }
    }

    /// The robot finished its task at cell time `t` (the first report counts).
    pub fn robot_finished(&mut self, t: f64) {
        let t = self.trial_time(t);
        self.robot_done.get_or_insert(t);
    }

    /// The closest any hand came to any part of the arm at the last step, m (infinite before the
    /// arm reported its joints).
    pub fn arm_distance(&self) -> f64 {
        self.last_arm_distance
    }

    /// The paper's metrics so far (a trial cut off at cell time `t` counts its times up to `t`).
    pub fn metrics(&self, t: f64) -> TrialMetrics {
        self.finish_at(self.trial_time(t))
    }

    /// The ground truth of the last step, as the metrics took it, with the robot's and the
    /// people's finish as known now. Recorded, it lets `hrc analyze` score the trial exactly as
    /// [`People::metrics`] does.
    pub fn truth(&self) -> SimTruth {
        SimTruth {
            trial_time: self.last_t.unwrap_or(0.0),
            dt: self.last_dt,
            hands: self.hands.iter().map(|&h| h.into()).collect(),
            idle: self.humans.iter().map(SimHuman::is_idle).collect(),
            tool: self.last_tool.into(),
            arm_distance: Some(self.last_arm_distance).filter(|d| d.is_finite()),
            tool_speed: self.last_tool_speed,
            protective_stop: self.last_protective_stop,
            robot_working: self.last_robot_working,
            robot_done: self.robot_done,
            human_done: self.human_done,
            boxes_completed: self.boxes_completed() as u32,
        }
    }

    fn boxes_completed(&self) -> usize {
        (0..self.tied.len())
            .filter(|&b| self.tied[b] && self.stamped[b])
            .count()
    }

    /// The paper's metrics as of the last step: a trial cut off counts its times up to it.
    pub fn metrics_at_last_step(&self) -> TrialMetrics {
        self.finish_at(self.last_t.unwrap_or(0.0))
    }

    fn finish_at(&self, t: f64) -> TrialMetrics {
        self.recorder.finish(
            self.robot_done.unwrap_or(t),
            self.human_done.unwrap_or(t),
            self.boxes_completed(),
        )
    }

    /// Advance everyone to cell time `t`, the arm as `arm`. Clears `out` first.
    pub fn step(&mut self, t: f64, arm: ArmSeen, out: &mut Output) {
        out.clear();
        let tool = arm.tool;
        let t = t - *self.origin.get_or_insert(t);
        self.update_blocked();
        for i in 0..self.humans.len() {
            self.claimed.iter_mut().for_each(|c| *c = false);
            for (j, other) in self.humans.iter().enumerate() {
                if j != i
                    && let Some(b) = other.claim()
                {
                    self.claimed[b] = true;
                }
            }
            let view = View {
                t,
                tool,
                boxes: &self.boxes,
                tied: &self.tied,
                claimed: &self.claimed,
                blocked: &self.blocked,
            };
            let event = self.humans[i].step(&view);
            let tying = self.humans[i].tying_box();
            if let Some(b) = tying
                && self.tying[i] != tying
                && self.blocked[b]
            {
                out.violations.push((i, b));
            }
            self.tying[i] = tying;
            if let Some(ev) = event {
                let goal = match ev {
                    HumanEvent::Tied { goal } => goal,
                    HumanEvent::AllTied => {
                        (0..self.tied.len()).find(|&b| !self.tied[b]).unwrap_or(0)
                    }
                };
                self.tied[goal] = true;
                out.ties.push((i, goal));
            }
            if !self.finished[i] && self.all_tied() {
                self.finished[i] = true;
                out.done.push(i);
            }
            self.hands[i] = self.humans[i].hand();
        }
        if self.all_tied() && self.human_done.is_none() {
            self.human_done = Some(t);
        }

        let arm_distance = match arm.joints {
            Some(q) => {
                let frames = self.wam.frames(q);
                self.hands
                    .iter()
                    .map(|h| distance_to_arm(&frames, self.link_radii, h))
                    .fold(f64::INFINITY, f64::min)
            }
            None => f64::INFINITY,
        };
        let dt = self.last_t.map_or(0.0, |last| t - last);
        self.last_t = Some(t);
        let robot_working = self.robot_done.is_none();
        (self.last_dt, self.last_arm_distance) = (dt, arm_distance);
        (self.last_tool, self.last_robot_working) = (tool, robot_working);
        (self.last_tool_speed, self.last_protective_stop) = (arm.tool_speed, arm.protective_stop);
        self.recorder.record(&Tick {
            dt,
            hands: &self.hands,
            ee: tool,
            arm_distance,
            idle_humans: self.humans.iter().filter(|h| h.is_idle()).count(),
            robot_working,
            tool_speed: arm.tool_speed,
            protective_stop: arm.protective_stop,
        });

        self.tracker.step(t, &self.hands, &mut out.samples);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cast::participant;

    fn people(scene: &Scene, seed: u64) -> People {
        People::new(scene, &participant(scene, seed, 0), 0, seed)
    }

    /// Steps everyone with the robot parked far away until every box is tied; returns the samples.
    fn run(scene: &Scene, seed: u64) -> (People, Vec<Sample>) {
        let mut p = people(scene, seed);
        let far = Vec3::new(0.0, 0.0, 1.0);
        let mut out = Output::default();
        let mut samples = vec![];
        for k in 0..30_000u32 {
            p.step(f64::from(k) * 0.01, ArmSeen::parked(far), &mut out);
            samples.extend(&out.samples);
            if p.all_tied() {
                break;
            }
        }
        (p, samples)
    }

    #[test]
    fn a_good_tracker_samples_every_hand_at_its_rate_on_time() {
        let scene = Scene::default();
        let (p, samples) = run(&scene, 1);
        assert!(p.all_tied());
        let span = samples.last().unwrap().t;
        let rate = samples.len() as f64 / span;
        assert!((rate - 30.0).abs() < 0.5, "{rate} Hz");
        assert!(samples.windows(2).all(|w| w[1].t > w[0].t));
    }

    #[test]
    fn a_kinect_grade_tracker_is_late_noisy_and_loses_hands() {
        let mut scene = Scene::default();
        scene.sim.tracker = TrackerConfig {
            noise: [0.02, 0.02],
            latency: [0.05, 0.05],
            dropouts_per_min: 6.0,
            dropout: [0.3, 0.3],
            ..TrackerConfig::default()
        };
        let mut p = people(&scene, 2);
        let far = Vec3::new(0.0, 0.0, 1.0);
        let mut out = Output::default();
        let (mut errors, mut gaps, mut last, mut late) = (vec![], 0, None::<f64>, 0.0f64);
        for k in 0..6000u32 {
            let t = f64::from(k) * 0.01;
            p.step(t, ArmSeen::parked(far), &mut out);
            let truth = p.hands()[0];
            for s in &out.samples {
                late = late.max(t - s.t);
                assert!(
                    t - s.t >= 0.05 - 1e-9,
                    "delivered {} s after its frame",
                    t - s.t
                );
                if let Some(prev) = last
                    && s.t - prev > 0.2
                {
                    gaps += 1;
                }
                last = Some(s.t);
                errors.push((s.position - truth).norm());
            }
        }
        assert!(gaps >= 2, "{gaps} dropouts in a minute at 6 a minute");
        assert!(
            late < 0.05 + 0.011,
            "at most a step late beyond the latency: {late}"
        );
        let mean = errors.iter().sum::<f64>() / errors.len() as f64;
        // |noise| of a 3-D Gaussian with 2 cm per axis is 3.2 cm on average (the hand's motion in the
        // 50 ms of latency adds to it or not).
        assert!(mean > 0.025, "{mean}");
    }

    #[test]
    fn the_trial_starts_at_the_first_step_whatever_the_clock_reads() {
        // On the wall clock cell time is UNIX time: the people must behave as they do from zero (up
        // to the coarser rounding of times near 1.8e9 s, 0.24 µs, which can shift a decision a tick).
        let scene = Scene::default();
        let far = Vec3::new(0.0, 0.0, 1.0);
        let run = |t0: f64| {
            let mut p = people(&scene, 1);
            let mut out = Output::default();
            let (mut samples, mut ties) = (0usize, 0usize);
            let mut k = 0u32;
            while !p.all_tied() && k < 12_000 {
                p.step(t0 + f64::from(k) * 0.01, ArmSeen::parked(far), &mut out);
                samples += out.samples.len();
                ties += out.ties.len();
                k += 1;
            }
            (
                samples,
                ties,
                p.metrics(t0 + f64::from(k) * 0.01).human_time_s,
            )
        };
        let (samples0, ties0, time0) = run(0.0);
        let (samples1, ties1, time1) = run(1.8e9);
        assert_eq!((ties0, ties1), (4, 4));
        assert!((time0 - time1).abs() < 1.0, "{time0} vs {time1}");
        let rate = |n: usize, t: f64| n as f64 / t;
        assert!((rate(samples0, time0) - 30.0).abs() < 1.0);
        assert!((rate(samples1, time1) - 30.0).abs() < 1.0);
    }
}
