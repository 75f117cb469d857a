//! Perception's simulated source: the scene's people as the study draws them ([`People`], the
//! cell loop), seeing the arm through robot state, their hands sampled by the scene's tracker. This
//! adds only the bus's names: people `h1`, `h2`, … and the scene's goal ids. No I/O: the perception
//! service publishes what it gives, and a study's trial (hrc-experiment's) hands it to intent.

use crate::people::{ArmSeen, Output, People};
use hrc_arm::wam::Joints;
use hrc_core::Vec3;
use hrc_core::metrics::TrialMetrics;
use hrc_msgs::msg::{GoalSet, GoalState, HandSample, RobotState, TaskEvent};
use hrc_msgs::{GoalId, GoalIds, HumanId};
use hrc_scene::Scene;

pub struct SimPeople {
    people: People,
    ids: Vec<HumanId>,
    boxes: Vec<Vec3>,
    goal_ids: GoalIds,
    joints: Option<Joints>,
    tool_speed: f64,
    protective_stop: bool,
    out: Output,
}

/// What one step produced.
#[derive(Debug, Default)]
pub struct Step {
    /// Each with its frame's cell time.
    pub samples: Vec<(HumanId, f64, HandSample)>,
    pub events: Vec<TaskEvent>,
    /// Bows started this step that task precedence did not allow yet.
    pub violations: usize,
}

impl SimPeople {
    /// The people of `scene` as participant `participant` (0-based) of the study with `seed`, in
    /// their hindsight trial (its seed and its place in their sequence).
    pub fn new(scene: &Scene, seed: u64, participant: usize) -> Result<Self, hrc_msgs::IdError> {
        let setup = crate::cast::trial_setup(
            scene,
            seed,
            participant,
            hrc_core::policy::PolicyKind::Hindsight,
        );
        Self::for_trial(scene, &setup)
    }

    /// The people of a trial as `setup` draws them.
    pub fn for_trial(
        scene: &Scene,
        setup: &crate::cast::TrialSetup,
    ) -> Result<Self, hrc_msgs::IdError> {
        let people = People::new(scene, &setup.participants, setup.trial_index, setup.seed);
        Ok(Self {
            ids: (1..=people.len()).map(HumanId::numbered).collect(),
            people,
            boxes: scene.goal_positions(),
            goal_ids: GoalIds::new(scene.goals.iter().map(|g| g.name.as_str()))?,
            joints: None,
            tool_speed: 0.0,
            protective_stop: false,
            out: Output::default(),
        })
    }

    /// The arm as its latest robot state says: its joints (for the whole-arm distance), its tool's
    /// speed and whether it is in a protective stop (for the contact metrics).
    pub fn set_robot(&mut self, state: &RobotState) {
        self.joints = Some(Joints::from(state.joints));
        self.tool_speed = Vec3::from(state.tool_velocity).norm();
        self.protective_stop = state.mode.is_protective();
    }

    /// A box was stamped; or the robot finished (`goal = None`) at cell time `t`.
    pub fn on_robot_event(&mut self, goal: Option<&GoalId>, t: f64) {
        match goal {
            Some(g) => {
                if let Some(i) = self.goal_ids.index(g) {
                    self.people.stamped_box(i);
                }
            }
            None => self.people.robot_finished(t),
        }
    }

    /// The goals as the simulation knows them: who is done with which box.
    pub fn goal_set(&self) -> GoalSet {
        GoalSet {
            goals: (0..self.goal_ids.len())
                .map(|i| GoalState {
                    id: self.goal_ids.id(i).clone(),
                    position: self.boxes[i].into(),
                    human_done: self.people.tied()[i],
                    robot_done: self.people.stamped()[i],
                })
                .collect(),
        }
    }

    pub fn robot_done(&self) -> bool {
        self.people.robot_done()
    }

    /// The paper's metrics as of the last step (what a recording of the trial scores to).
    pub fn metrics_at_last_step(&self) -> TrialMetrics {
        self.people.metrics_at_last_step()
    }

    /// The simulation's ground truth after the last step.
    pub fn truth(&self) -> hrc_msgs::msg::SimTruth {
        self.people.truth()
    }

    pub fn all_tied(&self) -> bool {
        self.people.all_tied()
    }

    pub fn people(&self) -> impl Iterator<Item = &HumanId> {
        self.ids.iter()
    }

    /// The simulation underneath: true hands, who tied what, the metrics.
    pub fn sim(&self) -> &People {
        &self.people
    }

    /// Advance everyone to cell time `t`, the arm's tool at `tool`.
    pub fn step(&mut self, t: f64, tool: Vec3) -> Step {
        let arm = ArmSeen {
            tool,
            joints: self.joints.as_ref(),
            tool_speed: self.tool_speed,
            protective_stop: self.protective_stop,
        };
        self.people.step(t, arm, &mut self.out);
        // Frames are stamped in trial time; the bus's stamps are cell time.
        let origin = t - self.people.trial_time(t);
        Step {
            samples: self
                .out
                .samples
                .iter()
                .map(|s| {
                    let sample = HandSample {
                        position: s.position.into(),
                        confidence: 1.0,
                    };
                    (self.ids[s.human].clone(), origin + s.t, sample)
                })
                .collect(),
            events: self
                .out
                .ties
                .iter()
                .map(|&(human, goal)| TaskEvent::Tied {
                    human: self.ids[human].clone(),
                    goal: self.goal_ids.id(goal).clone(),
                })
                .collect(),
            violations: self.out.violations.len(),
        }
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
        let t0 = 1.8e9;
        for k in 0..12_000u32 {
            let t = t0 + f64::from(k) * 0.01;
            let out = sim.step(t, far);
            for (id, stamp, _) in &out.samples {
                assert_eq!(id.as_str(), "h1");
                assert!((stamp - t).abs() < 1e-6, "stamped in cell time");
            }
            samples += out.samples.len();
            ties.extend(out.events);
            if sim.all_tied() {
                break;
            }
        }
        assert!(sim.all_tied());
        assert_eq!(ties.len(), 4);
        assert!(sim.goal_set().goals.iter().all(|g| g.human_done));
        // 30 Hz from the first tick.
        assert!(samples > 30 * 20, "{samples}");
    }
}
