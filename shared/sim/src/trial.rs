//! One trial: one algorithm, the simulated participants, the deployed arm driver over the simulated
//! WAM, from start until every box is stamped and tied (or the time limit).
//!
//! Each control tick (`sim.dt`): the people move and the tracker samples them ([`People`], the same
//! cell loop perception's simulated source runs); delivered samples feed one predictor per person
//! and the driver's speed and separation monitor; the policy turns the beliefs into a tool velocity;
//! it goes to the driver as a command, as the planner's would, and the driver ticks at its own rate
//! with its ramps, watchdog and monitor ([`hrc_arm::Driver`], the code the arm driver service runs).

use crate::human::Participant;
use crate::people::{ArmSeen, Output, People};
use crate::tap::{NoTap, Publish, Tap};
use hrc_arm::backend::SimWam;
use hrc_arm::control::ArmError;
use hrc_arm::driver::{CommandReject, Driver};
use hrc_core::Vec3;
use hrc_core::metrics::TrialMetrics;
use hrc_core::policy::{self, PolicyKind};
use hrc_core::precedence::{Agent, Task};
use hrc_core::predict::{Belief, GoalPredictor, HandSample, PredictError};
use hrc_core::task::{ArmNow, Phase, StampTask, TaskEvent};
use hrc_msgs::msg::{ArmAction, ArmCommand, ArmMode};
use hrc_msgs::{Envelope, HumanId, Keys};
use hrc_scene::Scene;
use serde::Serialize;
use thiserror::Error;

/// How long a command stays valid: the planner's default (`hrc-planner`'s `command_ttl`), s.
pub const COMMAND_TTL: f64 = 0.1;

#[derive(Debug, Error)]
pub enum TrialError {
    #[error(transparent)]
    Arm(#[from] ArmError),
    #[error("predictor: {0}")]
    Predictor(#[from] PredictError),
    #[error("the arm driver refused the policy's command: {0}")]
    Command(#[from] CommandReject),
    #[error("the arm driver's monitor refused a simulated hand sample: {0}")]
    Hand(#[from] hrc_arm::ssm::HandReject),
    #[error("a goal's name is not a bus id")]
    GoalId(#[from] hrc_msgs::IdError),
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
    Abandoned { goal: usize },
}

#[derive(Clone, Debug, Serialize)]
pub struct TrialOutcome {
    pub algorithm: PolicyKind,
    pub metrics: TrialMetrics,
    /// Every box stamped and tied before the time limit.
    pub completed: bool,
    /// Simulated seconds run.
    pub sim_time: f64,
    /// Simulated seconds the arm spent in a protective stop (speed and separation monitoring).
    pub protective_stop_s: f64,
    /// Tasks started before task precedence allowed them: a person's bow, or the robot's stamp
    /// (0 in every trial unless something ignores the scene's order).
    pub precedence_violations: usize,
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
    /// Seeds the people's motion, the tracker and the control order.
    pub seed: u64,
}

/// The cell's state after one control tick, for traces and live displays.
#[derive(Clone, Copy, Debug)]
pub struct TraceTick<'a> {
    pub t: f64,
    pub tool: Vec3,
    /// True hands.
    pub hands: &'a [Vec3],
    pub beliefs: &'a [Belief],
    pub phase: Phase,
    /// The driver's mode after the tick.
    pub mode: ArmMode,
    /// The closest any true hand came to any part of the arm at the tick's start, m.
    pub arm_distance: f64,
}

/// Run one trial to the end.
pub fn run_trial(scene: &Scene, setup: &TrialSetup) -> Result<TrialOutcome, TrialError> {
    run_trial_traced(scene, setup, |_| {})
}

/// Run one trial to the end, calling `trace` after every control tick.
pub fn run_trial_traced(
    scene: &Scene,
    setup: &TrialSetup,
    trace: impl FnMut(&TraceTick),
) -> Result<TrialOutcome, TrialError> {
    run_trial_with(scene, setup, trace, &Keys::new(&cell()), &mut NoTap)
}

/// Run one trial to the end, handing `tap` every message the deployed services would have put on
/// `keys`' bus, and the simulation's ground truth after every tick.
pub fn run_trial_tapped(
    scene: &Scene,
    setup: &TrialSetup,
    keys: &Keys,
    tap: &mut impl Tap,
) -> Result<TrialOutcome, TrialError> {
    run_trial_with(scene, setup, |_| {}, keys, tap)
}

/// The cell a simulated trial's messages name by default, as `hrc run` does.
pub fn cell() -> hrc_msgs::CellId {
    "cell1".parse().expect("a valid id")
}

fn run_trial_with<T: Tap>(
    scene: &Scene,
    setup: &TrialSetup,
    mut trace: impl FnMut(&TraceTick),
    keys: &Keys,
    tap: &mut T,
) -> Result<TrialOutcome, TrialError> {
    let sim = &scene.sim;
    let boxes = scene.goal_positions();
    let n_boxes = boxes.len();
    let restrictions = scene.restriction_set();
    let home = scene.robot.task.home();
    let backend = SimWam::at_home(&scene.robot.arm, home)?;
    let mut driver = Driver::new(backend, scene.robot.arm.clone(), scene.robot.driver.clone());
    // The driver runs at its own rate: whole periods per control tick.
    let substeps = (sim.dt * scene.robot.driver.rate_hz).round().max(1.0) as u32;
    let period = sim.dt / f64::from(substeps);
    let mut task = StampTask::new(scene.robot.task.clone(), boxes.clone(), scene.attractor());
    let mut policy = scene.policy(setup.algorithm, setup.seed);

    let mut people = People::new(scene, &setup.participants, setup.trial_index, setup.seed);
    let ids: Vec<HumanId> = (1..=people.len()).map(HumanId::numbered).collect();
    let mut predictors = (0..people.len())
        .map(|_| GoalPredictor::new(scene.predictor.clone(), boxes.clone()))
        .collect::<Result<Vec<_>, _>>()?;
    let mut beliefs: Vec<Belief> = predictors.iter().map(|p| p.belief().clone()).collect();
    let mut tracked: Vec<Vec3> = people.hands().to_vec();
    let mut open = vec![true; n_boxes];
    let mut out = Output::default();
    let mut events = Vec::new();
    let mut protective_stop_s = 0.0;
    let order = scene.precedence();
    let mut precedence_violations = 0;
    let mut bus = Publish::new(tap, keys.clone(), scene, people.len())?;
    if T::ON {
        let algorithm = setup.algorithm.name().to_owned();
        bus.event(0.0, hrc_msgs::msg::TaskEvent::TrialStarted { algorithm });
        bus.goal_set(0.0, people.tied(), people.stamped());
    }

    let mut tick: u64 = 0;
    // Where the tool is: computed once after the driver's ticks, used by the trace and by the next
    // control tick (nothing moves the arm in between).
    let mut tool = driver.tool();
    let mut tool_speed = 0.0;
    loop {
        let t = tick as f64 * sim.dt;

        let arm = ArmSeen {
            tool,
            joints: Some(&driver.joints()),
            tool_speed,
            protective_stop: driver.mode() == ArmMode::ProtectiveStop,
        };
        people.step(t, arm, &mut out);
        for &(human, goal) in &out.ties {
            events.push(Event {
                t,
                what: EventKind::Tied { human, goal },
            });
            // Everyone's predictor learns that the box needs no more work from a person.
            for (pred, belief) in predictors.iter_mut().zip(beliefs.iter_mut()) {
                belief.clone_from(pred.remove_goal(goal)?);
            }
            if T::ON {
                bus.tied(t, human, goal);
            }
        }
        if T::ON && !out.ties.is_empty() {
            bus.goal_set(t, people.tied(), people.stamped());
        }
        precedence_violations += out.violations.len();
        if !order.is_empty() {
            // A box the people may not work on yet has no mass in anyone's belief.
            for (pred, belief) in predictors.iter_mut().zip(beliefs.iter_mut()) {
                for g in 0..n_boxes {
                    let open = !people.tied()[g] && !people.blocked()[g];
                    if pred.is_active(g) != open {
                        belief.clone_from(pred.set_active(g, open)?);
                    }
                }
            }
        }
        for &human in &out.done {
            events.push(Event {
                t,
                what: EventKind::HumanDone { human },
            });
        }
        for s in &out.samples {
            let sample = HandSample {
                t: s.t,
                position: s.position,
            };
            beliefs[s.human].clone_from(predictors[s.human].observe(sample)?);
            tracked[s.human] = s.position;
            // Stamped at the frame's time, delivered now: a late sample goes stale sooner.
            driver.hand(&ids[s.human], s.position, s.t, t)?;
            if T::ON {
                bus.hand(s.t, s.human, s.position, &beliefs[s.human], people.tied());
            }
        }

        // The policy, as the planner runs it.
        open.iter_mut()
            .zip(people.tied())
            .for_each(|(open, &tied)| *open = !tied);
        let who = policy::People {
            beliefs: &beliefs,
            hands: &tracked,
            open: &open,
        };
        task.follow_precedence(&order, people.tied());
        let arm = ArmNow {
            tool,
            protective_stop: driver.mode() == ArmMode::ProtectiveStop,
        };
        let (v, ev) = task.step(t, arm, who, &restrictions, policy.as_mut());
        if let Some(TaskEvent::StampStarted { goal }) = ev {
            let stamp = Task {
                agent: Agent::Robot,
                goal,
            };
            if !order.available(stamp, people.tied(), people.stamped()) {
                precedence_violations += 1;
            }
        }
        if let Some(ev) = ev {
            if T::ON {
                use hrc_msgs::msg::TaskEvent as Msg;
                let msg = match ev {
                    TaskEvent::Committed { goal } => Msg::Committed {
                        goal: bus.goal(goal),
                    },
                    TaskEvent::StampStarted { goal } => Msg::StampStarted {
                        goal: bus.goal(goal),
                    },
                    TaskEvent::Stamped { goal } => Msg::Stamped {
                        goal: bus.goal(goal),
                    },
                    TaskEvent::RobotDone => Msg::RobotDone,
                    TaskEvent::Abandoned { goal } => Msg::Abandoned {
                        goal: bus.goal(goal),
                    },
                };
                bus.event(t, msg);
            }
            events.push(Event {
                t,
                what: match ev {
                    TaskEvent::Committed { goal } => EventKind::Committed { goal },
                    TaskEvent::StampStarted { goal } => EventKind::StampStarted { goal },
                    TaskEvent::Stamped { goal } => {
                        people.stamped_box(goal);
                        EventKind::Stamped { goal }
                    }
                    TaskEvent::RobotDone => {
                        people.robot_finished(t);
                        EventKind::RobotDone
                    }
                    TaskEvent::Abandoned { goal } => EventKind::Abandoned { goal },
                },
            });
        }

        // The arm, as the driver runs it.
        let command = Envelope {
            seq: tick + 1,
            stamp: t,
            body: ArmCommand {
                action: ArmAction::Velocity(v.into()),
                expires: t + COMMAND_TTL,
                hand_seq: None,
                belief_age: None,
                coalesced: 0,
                epoch: 0,
            },
        };
        if T::ON {
            bus.command(command.clone());
            if matches!(ev, Some(TaskEvent::Stamped { .. })) {
                bus.goal_set(t, people.tied(), people.stamped());
            }
        }
        driver.command(t, command)?;
        for k in 1..=substeps {
            driver.tick(t + f64::from(k) * period, period);
            if driver.mode() == ArmMode::ProtectiveStop {
                protective_stop_s += period;
            }
        }

        let moved = driver.tool();
        tool_speed = (moved - tool).norm() / sim.dt;
        tool = moved;
        if T::ON {
            // Stamped as the next tick will be: the arm as the people see it then.
            bus.robot_state((tick + 1) as f64 * sim.dt, driver.state());
            bus.truth(t, people.truth());
        }
        trace(&TraceTick {
            t,
            tool,
            hands: people.hands(),
            beliefs: &beliefs,
            phase: task.phase(),
            mode: driver.mode(),
            arm_distance: people.arm_distance(),
        });

        tick += 1;
        let completed = people.robot_done() && people.all_tied();
        if completed || t >= sim.max_trial_time {
            if T::ON {
                bus.event(t, hrc_msgs::msg::TaskEvent::TrialEnded { completed });
            }
            return Ok(TrialOutcome {
                algorithm: setup.algorithm,
                metrics: people.metrics(t),
                completed,
                sim_time: t,
                protective_stop_s,
                precedence_violations,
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
        let mut rng = hrc_core::rng::Rng::derive(seed, "participant", 0);
        let who = Participant::draw(0, &scene.human, &mut rng);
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

    /// Hindsight keeps the hand clear of the tool; on the same people and seeds, control with the
    /// monitor off does not, so the metric can see a collision here.
    #[test]
    fn hindsight_never_stamps_a_box_the_person_is_tying() {
        let scene = Scene::default();
        let mut unmonitored = Scene::default();
        unmonitored.robot.driver.ssm.enabled = false;
        // Nor a task that gives up a box a hand comes to (which keeps control clear of these
        // people by itself).
        unmonitored.robot.task.yield_radius = 0.0;
        let mut control_collided = 0;
        for seed in 0..6 {
            let out = run_trial(&scene, &setup(PolicyKind::Hindsight, seed)).unwrap();
            assert!(out.completed);
            assert_eq!(
                out.metrics.collision_time_pct, 0.0,
                "seed {seed}: {:?}",
                out.metrics
            );
            let control = run_trial(&unmonitored, &setup(PolicyKind::Control, seed)).unwrap();
            if control.metrics.collision_time_pct > 0.0 {
                control_collided += 1;
            }
        }
        assert!(
            control_collided >= 2,
            "control collided in {control_collided} of 6 trials"
        );
    }

    /// The simulator can produce a collision: careless people under the control condition, with
    /// the arm's monitor on, come within the collision distance of the tool.
    #[test]
    fn careless_people_collide_with_the_control_condition() {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/careless.toml");
        let scene = Scene::load(&path).unwrap();
        assert!(scene.robot.driver.ssm.enabled);
        let collisions: Vec<f64> = (0..6)
            .map(|i| {
                let setup = crate::study::trial_setup(&scene, 1, i, PolicyKind::Control);
                assert_eq!(setup.participants[0].population, "careless");
                run_trial(&scene, &setup)
                    .unwrap()
                    .metrics
                    .collision_time_pct
            })
            .collect();
        let mean = collisions.iter().sum::<f64>() / collisions.len() as f64;
        assert!(mean > 0.0, "careless people never collided: {collisions:?}");
    }

    /// Careless people reach through a tool the monitor stopped. With the release from a protective
    /// stop, occluded hands kept and the task giving up a held box, none of them is clamped or in
    /// contact for long, under hindsight or control; with those rules off (the arm as it was before
    /// them) the same people are clamped, so the metric can see it.
    #[test]
    fn careless_people_are_never_clamped_and_without_the_rules_they_are() {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/careless.toml");
        let scene = Scene::load(&path).unwrap();
        let mut before = scene.clone();
        let ssm = &mut before.robot.driver.ssm;
        (ssm.release, ssm.keep_occluded, ssm.window) = (false, false, 0.0);
        let task = &mut before.robot.task;
        (task.yield_radius, task.stop_patience, task.stall_time) = (0.0, 0.0, 0.0);
        let mut clamped_before = 0.0;
        for (kind, participants) in [(PolicyKind::Hindsight, 0..5), (PolicyKind::Control, 8..13)] {
            for i in participants {
                let setup = crate::study::trial_setup(&scene, 1, i, kind);
                let m = run_trial(&scene, &setup).unwrap().metrics;
                assert_eq!(m.clamp_episodes, 0.0, "{kind} participant {i}: {m:?}");
                assert!(m.contact_s <= 3.0, "{kind} participant {i}: {m:?}");
                clamped_before += run_trial(&before, &setup).unwrap().metrics.clamp_episodes;
            }
        }
        assert!(
            clamped_before >= 3.0,
            "{clamped_before} clamps without the rules"
        );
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
        let mut unmonitored = scene.clone();
        unmonitored.robot.driver.ssm.enabled = false;
        // Nor a task that gives up a box a hand comes to (which keeps control clear of these
        // people by itself).
        unmonitored.robot.task.yield_radius = 0.0;
        let mut control_collided = 0;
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
            // The same people, control, no monitor: a collision shows when there is one.
            let setup = TrialSetup {
                algorithm: PolicyKind::Control,
                ..setup
            };
            if run_trial(&unmonitored, &setup)
                .unwrap()
                .metrics
                .collision_time_pct
                > 0.0
            {
                control_collided += 1;
            }
        }
        assert!(
            control_collided > 0,
            "control never collided with two people"
        );
    }
}
