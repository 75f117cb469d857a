//! One trial: one algorithm, the simulated participants, the simulated WAM, from start until every
//! box is stamped and tied (or the time limit).
//!
//! Each control tick (`sim.dt`): the people move; at the tracker rate their hands are sampled with
//! noise and fed to one predictor per person; the policy turns the beliefs into a tool velocity; the
//! arm tracks it within its limits; the metrics take the true positions.

use crate::arm::{ArmError, SimArm};
use crate::human::{HumanEvent, Participant, SimHuman, View};
use crate::scene::Scene;
use hrc_core::Vec3;
use hrc_core::metrics::{Tick, TrialMetrics, TrialRecorder};
use hrc_core::policy::{People, PolicyKind};
use hrc_core::predict::{Belief, GoalPredictor, HandSample, PredictError};
use hrc_core::rng::Rng;
use hrc_core::task::{Phase, StampTask, TaskEvent};
use serde::Serialize;
use thiserror::Error;

#[derive(Debug, Error)]
pub enum TrialError {
    #[error(transparent)]
    Arm(#[from] ArmError),
    #[error("predictor: {0}")]
    Predictor(#[from] PredictError),
}

/// Something that happened in a trial, for logs and task events.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Event {
    pub t: f64,
    #[serde(flatten)]
    pub what: EventKind,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum EventKind {
    Committed { goal: usize },
    StampStarted { goal: usize },
    Stamped { goal: usize },
    RobotDone,
    Tied { human: usize, goal: usize },
    HumanDone { human: usize },
}

#[derive(Clone, Debug, Serialize)]
pub struct TrialOutcome {
    pub algorithm: PolicyKind,
    pub metrics: TrialMetrics,
    /// Every box stamped and tied before the time limit.
    pub completed: bool,
    /// Simulated seconds run.
    pub sim_time: f64,
    pub events: Vec<Event>,
}

/// Who takes part and with which random streams.
#[derive(Clone, Debug)]
pub struct TrialSetup {
    pub algorithm: PolicyKind,
    /// One participant per person in the scene (`human.rest`).
    pub participants: Vec<Participant>,
    /// 0-based position of this trial in each participant's sequence (for learning effects).
    pub trial_index: usize,
    /// Seeds the people's motion, the tracker noise and the control order.
    pub seed: u64,
}

/// The cell's state after one control tick, for traces and live displays.
#[derive(Clone, Copy, Debug)]
pub struct TraceTick<'a> {
    pub t: f64,
    pub tool: Vec3,
    pub hands: &'a [Vec3],
    pub beliefs: &'a [Belief],
    pub phase: Phase,
}

/// Run one trial to the end.
pub fn run_trial(scene: &Scene, setup: &TrialSetup) -> Result<TrialOutcome, TrialError> {
    run_trial_traced(scene, setup, |_| {})
}

/// Run one trial to the end, calling `trace` after every control tick.
pub fn run_trial_traced(
    scene: &Scene,
    setup: &TrialSetup,
    mut trace: impl FnMut(&TraceTick),
) -> Result<TrialOutcome, TrialError> {
    let sim = &scene.sim;
    let boxes = scene.goal_positions();
    let n_boxes = boxes.len();
    let restrictions = scene.restriction_set();
    let mut arm = SimArm::at(scene.robot.arm.clone(), scene.robot.task.home())?;
    let mut task = StampTask::new(scene.robot.task.clone(), boxes.clone(), scene.attractor());
    let mut policy = scene.policy(setup.algorithm, setup.seed);

    let mut humans: Vec<SimHuman> = setup
        .participants
        .iter()
        .enumerate()
        .map(|(i, p)| {
            SimHuman::new(
                &scene.human,
                i,
                p.clone(),
                setup.trial_index,
                n_boxes,
                Rng::derive(setup.seed, "human", i as u64),
            )
        })
        .collect();
    let mut predictors = humans
        .iter()
        .map(|_| GoalPredictor::new(scene.predictor.clone(), boxes.clone()))
        .collect::<Result<Vec<_>, _>>()?;
    let mut beliefs: Vec<Belief> = predictors.iter().map(|p| p.belief().clone()).collect();
    let mut noise = Rng::derive(setup.seed, "tracker", 0);

    let mut recorder = TrialRecorder::new(sim.collision_distance);
    let mut tied = vec![false; n_boxes];
    let mut claimed = vec![false; n_boxes];
    let mut human_open = vec![true; n_boxes];
    let mut tracked = humans.iter().map(|h| h.hand()).collect::<Vec<_>>();
    let mut hands = vec![Vec3::zeros(); humans.len()];
    let mut events = Vec::new();
    let mut robot_time = None;
    let mut human_done = vec![false; humans.len()];
    let mut human_time: f64 = 0.0;

    let track_period = 1.0 / sim.tracker_rate;
    let mut next_track = 0.0;
    let mut tick: u64 = 0;
    loop {
        let t = tick as f64 * sim.dt;
        let tool = arm.tool();

        // People.
        for i in 0..humans.len() {
            claimed.iter_mut().for_each(|c| *c = false);
            for (j, other) in humans.iter().enumerate() {
                if j != i
                    && let Some(b) = other.claim()
                {
                    claimed[b] = true;
                }
            }
            let view = View {
                t,
                tool,
                boxes: &boxes,
                tied: &tied,
                claimed: &claimed,
            };
            if let Some(ev) = humans[i].step(&view) {
                let goal = match ev {
                    HumanEvent::Tied { goal } => goal,
                    HumanEvent::AllTied => (0..n_boxes).find(|&b| !tied[b]).unwrap_or(0),
                };
                tied[goal] = true;
                human_time = human_time.max(t);
                events.push(Event {
                    t,
                    what: EventKind::Tied { human: i, goal },
                });
                // Everyone's predictor learns that the box needs no more work from a person.
                for (pred, belief) in predictors.iter_mut().zip(beliefs.iter_mut()) {
                    belief.clone_from(pred.remove_goal(goal)?);
                }
            }
            if !human_done[i] && tied.iter().all(|&x| x) {
                human_done[i] = true;
                events.push(Event {
                    t,
                    what: EventKind::HumanDone { human: i },
                });
            }
            hands[i] = humans[i].hand();
        }

        // Tracker.
        if t + 1e-9 >= next_track {
            next_track += track_period;
            for (i, pred) in predictors.iter_mut().enumerate() {
                let noisy = hands[i]
                    + Vec3::new(noise.normal(), noise.normal(), noise.normal()) * sim.tracker_noise;
                beliefs[i].clone_from(pred.observe(HandSample { t, position: noisy })?);
                tracked[i] = noisy;
            }
        }

        // Robot.
        human_open
            .iter_mut()
            .zip(&tied)
            .for_each(|(open, &tied)| *open = !tied);
        let people = People {
            beliefs: &beliefs,
            hands: &tracked,
            open: &human_open,
        };
        let (v, ev) = task.step(t, tool, people, &restrictions, policy.as_mut());
        if let Some(ev) = ev {
            events.push(Event {
                t,
                what: match ev {
                    TaskEvent::Committed { goal } => EventKind::Committed { goal },
                    TaskEvent::StampStarted { goal } => EventKind::StampStarted { goal },
                    TaskEvent::Stamped { goal } => EventKind::Stamped { goal },
                    TaskEvent::RobotDone => {
                        robot_time = Some(t);
                        EventKind::RobotDone
                    }
                },
            });
        }
        arm.step(v, sim.dt);

        let arm_distance = hands
            .iter()
            .map(|h| arm.distance_to(h))
            .fold(f64::INFINITY, f64::min);
        recorder.record(&Tick {
            dt: sim.dt,
            hands: &hands,
            ee: arm.tool(),
            arm_distance,
            idle_humans: humans.iter().filter(|h| h.is_idle()).count(),
            robot_working: robot_time.is_none(),
        });

        trace(&TraceTick {
            t,
            tool: arm.tool(),
            hands: &hands,
            beliefs: &beliefs,
            phase: task.phase(),
        });

        tick += 1;
        let all_tied = tied.iter().all(|&x| x);
        if (robot_time.is_some() && all_tied) || t >= sim.max_trial_time {
            let completed = robot_time.is_some() && all_tied;
            let robot_time = robot_time.unwrap_or(t);
            let human_time = if all_tied { human_time } else { t };
            let stamped = task.achieved();
            let boxes_completed = (0..n_boxes).filter(|&b| stamped[b] && tied[b]).count();
            return Ok(TrialOutcome {
                algorithm: setup.algorithm,
                metrics: recorder.finish(robot_time, human_time, boxes_completed),
                completed,
                sim_time: t,
                events,
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn setup(algorithm: PolicyKind, seed: u64) -> TrialSetup {
        let scene = Scene::default();
        let mut rng = Rng::derive(seed, "participant", 0);
        let who = Participant::draw(0, &scene.human.population, &mut rng);
        TrialSetup {
            algorithm,
            participants: vec![who],
            trial_index: 0,
            seed,
        }
    }

    #[test]
    fn every_algorithm_completes_a_trial() {
        let scene = Scene::default();
        for kind in PolicyKind::ALL {
            let out = run_trial(&scene, &setup(kind, 11)).unwrap();
            assert!(out.completed, "{kind}: {:?}", out.metrics);
            assert_eq!(out.metrics.boxes_completed, 4.0);
            assert!(
                out.metrics.robot_time_s > 10.0 && out.metrics.robot_time_s < 200.0,
                "{kind}: {:?}",
                out.metrics
            );
            let stamped: Vec<usize> = out
                .events
                .iter()
                .filter_map(|e| {
                    if let EventKind::Stamped { goal } = e.what {
                        Some(goal)
                    } else {
                        None
                    }
                })
                .collect();
            let mut sorted = stamped.clone();
            sorted.sort_unstable();
            assert_eq!(
                sorted,
                vec![0, 1, 2, 3],
                "{kind}: each box stamped exactly once"
            );
        }
    }

    #[test]
    fn hindsight_never_stamps_a_box_the_person_is_tying() {
        let scene = Scene::default();
        for seed in 0..6 {
            let out = run_trial(&scene, &setup(PolicyKind::Hindsight, seed)).unwrap();
            assert!(out.completed);
            assert_eq!(
                out.metrics.collision_time_pct, 0.0,
                "seed {seed}: {:?}",
                out.metrics
            );
        }
    }

    #[test]
    fn same_seed_same_trial() {
        let scene = Scene::default();
        let a = run_trial(&scene, &setup(PolicyKind::Hindsight, 5)).unwrap();
        let b = run_trial(&scene, &setup(PolicyKind::Hindsight, 5)).unwrap();
        assert_eq!(
            serde_json::to_string(&a).unwrap(),
            serde_json::to_string(&b).unwrap()
        );
    }
}

#[cfg(test)]
mod several_people {
    use super::*;
    use std::path::Path;

    #[test]
    fn two_people_and_the_robot_finish_every_box_and_hindsight_keeps_clear_of_both() {
        let scene = Scene::load(
            &Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/two-people.toml"),
        )
        .unwrap();
        assert_eq!(scene.human.rest.len(), 2);
        for seed in 0..4 {
            let people = crate::study::participant(&scene, seed, 0);
            assert_eq!(people.len(), 2);
            let setup = TrialSetup {
                algorithm: PolicyKind::Hindsight,
                participants: people,
                trial_index: 0,
                seed,
            };
            let out = run_trial(&scene, &setup).unwrap();
            assert!(out.completed, "seed {seed}: {:?}", out.metrics);
            assert_eq!(out.metrics.boxes_completed, 6.0);
            assert_eq!(
                out.metrics.collision_time_pct, 0.0,
                "seed {seed}: {:?}",
                out.metrics
            );
            let tied_by = |h: usize| {
                out.events
                    .iter()
                    .filter(|e| matches!(e.what, EventKind::Tied { human, .. } if human == h))
                    .count()
            };
            assert!(tied_by(0) > 0 && tied_by(1) > 0, "both people work");
            assert_eq!(tied_by(0) + tied_by(1), 6, "each box tied once");
        }
    }
}
