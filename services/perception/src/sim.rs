//! The simulated source: the scene's people (as the study draws them), seeing the arm through robot
//! state, their hands sampled at the tracker rate with the tracker's noise. No I/O.

use hrc_core::Vec3;
use hrc_core::metrics::{Tick, TrialMetrics, TrialRecorder};
use hrc_core::rng::Rng;
use hrc_msgs::msg::{HandSample, TaskEvent};
use hrc_msgs::{GoalId, HumanId};
use hrc_sim::arm::distance_to_arm;
use hrc_sim::human::{HumanEvent, SimHuman, View};
use hrc_sim::scene::Scene;
use hrc_sim::wam::{Joints, Wam};

pub struct SimPeople {
    humans: Vec<(HumanId, SimHuman)>,
    boxes: Vec<Vec3>,
    goal_ids: Vec<GoalId>,
    tied: Vec<bool>,
    claimed: Vec<bool>,
    noise: Rng,
    noise_sd: f64,
    period: f64,
    next_sample: f64,
    // Ground truth for the paper's metrics: only the simulation knows true hands and who is idle.
    recorder: TrialRecorder,
    wam: Wam,
    link_radii: [f64; 4],
    joints: Option<Joints>,
    last_t: Option<f64>,
    // Cell time of the first step: the people's trial starts there (the wall clock is UNIX time).
    origin: Option<f64>,
    robot_done: Option<f64>,
    human_done: Option<f64>,
    stamped: Vec<bool>,
}

/// What one step produced.
#[derive(Debug, Default)]
pub struct Output {
    pub samples: Vec<(HumanId, HandSample)>,
    pub events: Vec<TaskEvent>,
}

impl SimPeople {
    /// The people of `scene` as participant `participant` (0-based) of the study with `seed`.
    pub fn new(scene: &Scene, seed: u64, participant: usize) -> Result<Self, hrc_msgs::IdError> {
        let setup = hrc_sim::study::trial_setup(
            scene,
            seed,
            participant,
            hrc_core::policy::PolicyKind::Hindsight,
        );
        let n = scene.goals.len();
        let humans = setup
            .participants
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let id: HumanId = format!("h{}", i + 1).parse()?;
                Ok((
                    id,
                    SimHuman::new(
                        &scene.human,
                        i,
                        p.clone(),
                        0,
                        n,
                        Rng::derive(setup.seed, "human", i as u64),
                    ),
                ))
            })
            .collect::<Result<Vec<_>, hrc_msgs::IdError>>()?;
        Ok(Self {
            humans,
            boxes: scene.goal_positions(),
            goal_ids: scene
                .goals
                .iter()
                .map(|g| g.name.parse())
                .collect::<Result<_, _>>()?,
            tied: vec![false; n],
            claimed: vec![false; n],
            noise: Rng::derive(setup.seed, "tracker", 0),
            noise_sd: scene.sim.tracker_noise,
            period: 1.0 / scene.sim.tracker_rate,
            next_sample: 0.0,
            recorder: TrialRecorder::new(scene.sim.collision_distance),
            wam: Wam::new(scene.robot.arm.tool_length),
            link_radii: scene.robot.arm.link_radii,
            joints: None,
            last_t: None,
            origin: None,
            robot_done: None,
            human_done: None,
            stamped: vec![false; n],
        })
    }

    /// The arm's joints, from robot state (for the whole-arm distance).
    pub fn set_joints(&mut self, q: [f64; 7]) {
        self.joints = Some(Joints::from(q));
    }

    /// A box was stamped; or the robot finished (`goal = None`) at `t`.
    pub fn on_robot_event(&mut self, goal: Option<&GoalId>, t: f64) {
        let t = self.trial_time(t);
        match goal {
            Some(g) => {
                if let Some(i) = self.goal_ids.iter().position(|id| id == g) {
                    self.stamped[i] = true;
                }
            }
            None => self.robot_done = Some(self.robot_done.unwrap_or(t)),
        }
    }

    /// The goals as the simulation knows them: who is done with which box.
    pub fn goal_set(&self) -> hrc_msgs::msg::GoalSet {
        hrc_msgs::msg::GoalSet {
            goals: (0..self.goal_ids.len())
                .map(|i| hrc_msgs::msg::GoalState {
                    id: self.goal_ids[i].clone(),
                    position: self.boxes[i].into(),
                    human_done: self.tied[i],
                    robot_done: self.stamped[i],
                })
                .collect(),
        }
    }

    /// Cell time `t` as time since the people's first step.
    fn trial_time(&self, t: f64) -> f64 {
        self.origin.map_or(0.0, |o| t - o)
    }

    pub fn robot_done(&self) -> bool {
        self.robot_done.is_some()
    }

    /// The paper's metrics so far (a trial cut off at `t` counts its times up to `t`).
    pub fn metrics(&self, t: f64) -> TrialMetrics {
        let t = self.trial_time(t);
        let done = (0..self.tied.len())
            .filter(|&b| self.tied[b] && self.stamped[b])
            .count();
        self.recorder.finish(
            self.robot_done.unwrap_or(t),
            self.human_done.unwrap_or(t),
            done,
        )
    }

    pub fn all_tied(&self) -> bool {
        self.tied.iter().all(|&t| t)
    }

    pub fn people(&self) -> impl Iterator<Item = &HumanId> {
        self.humans.iter().map(|(id, _)| id)
    }

    /// Advance everyone to cell time `t`, the arm's tool at `tool`.
    pub fn step(&mut self, t: f64, tool: Vec3) -> Output {
        let t = t - *self.origin.get_or_insert(t);
        let mut out = Output::default();
        for i in 0..self.humans.len() {
            self.claimed.iter_mut().for_each(|c| *c = false);
            for (j, (_, other)) in self.humans.iter().enumerate() {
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
            };
            let (id, human) = &mut self.humans[i];
            if let Some(ev) = human.step(&view) {
                let goal = match ev {
                    HumanEvent::Tied { goal } => goal,
                    HumanEvent::AllTied => {
                        (0..self.tied.len()).find(|&b| !self.tied[b]).unwrap_or(0)
                    }
                };
                self.tied[goal] = true;
                out.events.push(TaskEvent::Tied {
                    human: id.clone(),
                    goal: self.goal_ids[goal].clone(),
                });
            }
        }
        if self.all_tied() && self.human_done.is_none() {
            self.human_done = Some(t);
        }
        let hands: Vec<Vec3> = self.humans.iter().map(|(_, h)| h.hand()).collect();
        let arm_distance = match &self.joints {
            Some(q) => {
                let frames = self.wam.frames(q);
                hands
                    .iter()
                    .map(|h| distance_to_arm(&frames, self.link_radii, h))
                    .fold(f64::INFINITY, f64::min)
            }
            None => f64::INFINITY,
        };
        let dt = self.last_t.map_or(0.0, |last| t - last);
        self.last_t = Some(t);
        self.recorder.record(&Tick {
            dt,
            hands: &hands,
            ee: tool,
            arm_distance,
            idle_humans: self.humans.iter().filter(|(_, h)| h.is_idle()).count(),
            robot_working: self.robot_done.is_none(),
        });
        if t + 1e-9 >= self.next_sample {
            self.next_sample += self.period;
            for (id, human) in &self.humans {
                let n = Vec3::new(
                    self.noise.normal(),
                    self.noise.normal(),
                    self.noise.normal(),
                ) * self.noise_sd;
                out.samples.push((
                    id.clone(),
                    HandSample {
                        position: (human.hand() + n).into(),
                        confidence: 1.0,
                    },
                ));
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn people_reach_tie_every_box_and_are_sampled_at_the_tracker_rate() {
        let scene = Scene::default();
        let mut sim = SimPeople::new(&scene, 1, 0).unwrap();
        let far = Vec3::new(0.0, 0.0, 1.0);
        let (mut samples, mut ties) = (0, vec![]);
        for k in 0..12_000u32 {
            let out = sim.step(f64::from(k) * 0.01, far);
            samples += out.samples.len();
            ties.extend(out.events);
            if sim.all_tied() {
                break;
            }
        }
        assert!(sim.all_tied());
        assert_eq!(ties.len(), 4);
        // 30 Hz from the first tick.
        assert!(samples > 30 * 20, "{samples}");
    }

    #[test]
    fn the_trial_starts_at_the_first_step_whatever_the_clock_reads() {
        // On the wall clock cell time is UNIX time: the people must behave as they do from zero (up
        // to the coarser rounding of times near 1.8e9 s, 0.24 µs, which can shift a decision a tick).
        let scene = Scene::default();
        let far = Vec3::new(0.0, 0.0, 1.0);
        let run = |t0: f64| {
            let mut sim = SimPeople::new(&scene, 1, 0).unwrap();
            let (mut samples, mut ties) = (0usize, 0usize);
            let mut k = 0u32;
            while !sim.all_tied() && k < 12_000 {
                let out = sim.step(t0 + f64::from(k) * 0.01, far);
                samples += out.samples.len();
                ties += out.events.len();
                k += 1;
            }
            (
                samples,
                ties,
                sim.metrics(t0 + f64::from(k) * 0.01).human_time_s,
            )
        };
        let (samples0, ties0, time0) = run(0.0);
        let (samples1, ties1, time1) = run(1.8e9);
        assert_eq!((ties0, ties1), (4, 4));
        assert!((time0 - time1).abs() < 1.0, "{time0} vs {time1}");
        // 30 Hz in both, not a sample per step.
        let rate = |n: usize, t: f64| n as f64 / t;
        assert!((rate(samples0, time0) - 30.0).abs() < 1.0);
        assert!((rate(samples1, time1) - 30.0).abs() < 1.0);
    }
}
