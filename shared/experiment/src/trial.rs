//! One trial: one algorithm, the simulated participants, and the cell as it ships: perception's
//! simulated source, intent and the planner ([`hrc_cell`]), and the arm driver over the simulated
//! WAM, from start until every box is stamped and tied (or the time limit).
//!
//! Each control tick (`sim.dt`), in the order the bus delivers them in the stack:
//! - the people move and the tracker samples them ([`SimPeople`], what perception publishes); a
//!   person's tie goes to intent and the planner as a task event, with the goal set;
//! - each delivered sample goes to the driver's speed and separation monitor and to intent
//!   ([`Intent::on_hand`]), whose belief goes to the planner at once ([`Planner::on_belief`]);
//! - the planner ticks ([`Planner::tick`]): its command goes to the driver, its task event back to
//!   intent and to the people;
//! - the driver ticks at its own rate with its ramps, watchdog and monitor ([`hrc_arm::Driver`],
//!   the code the arm driver service runs), and its state goes to the planner and the people.
//!
//! The trial keeps no policy, task or belief code of its own: a rule added to the planner or to
//! intent is in the study's tables at once.

use crate::tap::Publish;
use hrc_arm::backend::SimWam;
use hrc_arm::control::ArmError;
use hrc_arm::driver::{CommandReject, Driver};
use hrc_cell::intent::{EventReject, HandReject as IntentReject};
use hrc_cell::{CellError, Goals, Intent, Planner};
use hrc_core::Vec3;
use hrc_core::metrics::TrialMetrics;
use hrc_core::policy::PolicyKind;
use hrc_core::precedence::{Agent, Task};
use hrc_core::predict::Belief;
use hrc_core::task::{Phase, TaskEvent as TaskStep};
use hrc_msgs::msg::{ArmMode, RobotState, TaskEvent};
use hrc_msgs::tap::{NoTap, Tap};
use hrc_msgs::{Envelope, Keys};
use hrc_scene::Scene;
use hrc_world::cast::TrialSetup;
use hrc_world::source::SimPeople;
use serde::Serialize;
use thiserror::Error;

#[derive(Debug, Error)]
pub enum TrialError {
    #[error(transparent)]
    Arm(#[from] ArmError),
    #[error("the cell: {0}")]
    Cell(#[from] CellError),
    #[error("intent refused a simulated hand sample: {0}")]
    Intent(#[from] IntentReject),
    #[error("intent refused a task event: {0}")]
    Event(#[from] EventReject),
    #[error("the planner refused intent's belief: {0}")]
    Belief(#[from] hrc_cell::planner::InputReject),
    #[error("the arm driver refused the planner's command: {0}")]
    Command(#[from] CommandReject),
    #[error("the arm driver's monitor refused a simulated hand sample: {0}")]
    Hand(#[from] hrc_arm::ssm::HandReject),
    #[error("a goal's name is not a bus id")]
    GoalId(#[from] hrc_msgs::IdError),
    /// The trial ticks the planner once a control period; another rate would be another planner.
    #[error("robot.planner.rate_hz = {rate} Hz, and the trial plans once a control period (sim.dt = {dt} s, {} Hz): make them agree", 1.0 / dt)]
    PlannerRate { rate: f64, dt: f64 },
}

/// Something that happened in a trial: a task event as it went on the bus, at trial time `t`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Event {
    pub t: f64,
    pub event: TaskEvent,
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

/// The cell's state after one control tick, for traces and live displays.
#[derive(Clone, Copy, Debug)]
pub struct TraceTick<'a> {
    pub t: f64,
    pub tool: Vec3,
    /// True hands.
    pub hands: &'a [Vec3],
    /// What the planner planned on, per person (uniform before a person's first sample).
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

/// Intent and the planner, and what goes between them and to everyone else in one control tick.
struct Cell<'a, T: Tap> {
    intent: Intent,
    planner: Planner,
    goals: Goals,
    bus: Publish<'a, T>,
    events: Vec<Event>,
}

impl<T: Tap> Cell<'_, T> {
    /// A task event, as the bus hands it to intent and the planner (and to the planner's own
    /// subscription, where it changes nothing). Intent may refuse a tie it inferred itself already.
    fn event(&mut self, t: f64, event: TaskEvent) -> Result<(), TrialError> {
        match self.intent.on_event(&event) {
            Ok(()) | Err(EventReject::AlreadyDone(_)) => {}
            Err(e) => return Err(e.into()),
        }
        self.planner.on_event(&event);
        if T::ON {
            self.bus.event(t, event.clone());
        }
        self.events.push(Event { t, event });
        Ok(())
    }
}

fn run_trial_with<T: Tap>(
    scene: &Scene,
    setup: &TrialSetup,
    mut trace: impl FnMut(&TraceTick),
    keys: &Keys,
    tap: &mut T,
) -> Result<TrialOutcome, TrialError> {
    let sim = &scene.sim;
    let rate = scene.planner_rate();
    if (rate * sim.dt - 1.0).abs() > 1e-9 {
        return Err(TrialError::PlannerRate { rate, dt: sim.dt });
    }
    let home = scene.robot.task.home();
    let backend = SimWam::at_home(&scene.robot.arm, home)?;
    let mut driver = Driver::new(backend, scene.robot.arm.clone(), scene.robot.driver.clone());
    // The driver runs at its own rate: whole periods per control tick.
    let substeps = (sim.dt * scene.robot.driver.rate_hz).round().max(1.0) as u32;
    let period = sim.dt / f64::from(substeps);
    let order = scene.precedence();

    let mut people = SimPeople::for_trial(scene, setup)?;
    let ids: Vec<_> = people.people().cloned().collect();
    let mut cell = Cell {
        // No history: nobody queries a simulated trial's intent.
        intent: hrc_cell::intent(scene, 0.0)?,
        planner: hrc_cell::planner(scene, setup.algorithm, setup.seed)?,
        goals: Goals::of(scene)?,
        bus: Publish::new(tap, keys.clone()),
        events: Vec::new(),
    };
    // Intent is up before the first tick, as `hrc run` waits for it.
    cell.planner.set_intent_alive(true);
    let n_goals = cell.goals.ids().len();
    let mut beliefs = vec![Belief::from_probs(vec![1.0 / n_goals as f64; n_goals]); ids.len()];
    let mut hand_seq = vec![0u64; ids.len()];
    let mut protective_stop_s = 0.0;
    let mut precedence_violations = 0;
    let mut state_seq = 0;
    let mut robot_state = |t: f64, state: RobotState| {
        state_seq += 1;
        Envelope {
            seq: state_seq,
            stamp: t,
            body: state,
        }
    };
    let state = robot_state(0.0, driver.state());
    cell.planner.on_robot_state(&state);
    people.set_robot(&state.body);
    if T::ON {
        cell.bus.goal_set(0.0, people.goal_set());
        cell.bus.robot_state(state);
    }

    let mut tick: u64 = 0;
    let mut tool = driver.tool();
    loop {
        let t = tick as f64 * sim.dt;

        // Perception.
        let step = people.step(t, tool);
        precedence_violations += step.violations;
        let tied = !step.events.is_empty();
        for event in step.events {
            cell.event(t, event)?;
        }
        if tied {
            let goals = people.goal_set();
            cell.intent.set_goals(&goals).map_err(CellError::from)?;
            cell.planner.on_goals(&goals);
            if T::ON {
                cell.bus.goal_set(t, goals);
            }
        }
        for (human, stamp, body) in step.samples {
            let k = ids
                .iter()
                .position(|h| *h == human)
                .expect("one of the people");
            hand_seq[k] += 1;
            let (position, confidence) = (Vec3::from(body.position), f64::from(body.confidence));
            let hand = Envelope {
                seq: hand_seq[k],
                stamp,
                body,
            };
            // Stamped at the frame's time, delivered now: a late sample goes stale sooner.
            driver.hand(&human, position, confidence, stamp, t)?;
            let belief = cell.intent.on_hand(&human, &hand)?;
            cell.planner.on_belief(&belief, t)?;
            if T::ON {
                cell.bus.hand(&human, hand.clone());
                cell.bus.belief(&human, belief);
            }
            if let Some(tie) = cell.intent.detect(&human, &hand) {
                cell.event(t, tie)?;
            }
        }

        // The planner: its command, then its event, as the service publishes them.
        let (command, event) = cell.planner.tick(t);
        let command = Envelope {
            seq: tick + 1,
            stamp: t,
            body: command,
        };
        if T::ON {
            cell.bus.command(command.clone());
        }
        if let Some(event) = event {
            match cell.goals.from_wire(&event) {
                Some(TaskStep::StampStarted { goal }) => {
                    let stamp = Task {
                        agent: Agent::Robot,
                        goal,
                    };
                    if !order.available(stamp, people.sim().tied(), people.sim().stamped()) {
                        precedence_violations += 1;
                    }
                }
                Some(TaskStep::Stamped { goal }) => {
                    people.on_robot_event(Some(cell.goals.id(goal)), t)
                }
                Some(TaskStep::RobotDone) => people.on_robot_event(None, t),
                _ => {}
            }
            let stamped = matches!(event, TaskEvent::Stamped { .. });
            cell.event(t, event)?;
            if T::ON && stamped {
                cell.bus.goal_set(t, people.goal_set());
            }
        }

        // The arm driver.
        driver.command(t, command)?;
        for k in 1..=substeps {
            driver.tick(t + f64::from(k) * period, period);
            if driver.mode().is_protective() {
                protective_stop_s += period;
            }
        }
        tool = driver.tool();
        // Stamped as the next tick will be: the arm as the people and the planner see it then.
        let state = robot_state((tick + 1) as f64 * sim.dt, driver.state());
        cell.planner.on_robot_state(&state);
        people.set_robot(&state.body);
        if T::ON {
            cell.bus.robot_state(state);
            cell.bus.truth(t, people.truth());
        }
        for (belief, human) in beliefs.iter_mut().zip(&ids) {
            if let Some(planned) = cell.planner.belief(human) {
                belief.clone_from(planned);
            }
        }
        trace(&TraceTick {
            t,
            tool,
            hands: people.sim().hands(),
            beliefs: &beliefs,
            phase: cell.planner.phase(),
            mode: driver.mode(),
            arm_distance: people.sim().arm_distance(),
        });

        tick += 1;
        let completed = people.robot_done() && people.all_tied();
        if completed || t >= sim.max_trial_time {
            if T::ON {
                cell.bus.event(t, TaskEvent::TrialEnded { completed });
            }
            return Ok(TrialOutcome {
                algorithm: setup.algorithm,
                metrics: people.sim().metrics(t),
                completed,
                sim_time: t,
                protective_stop_s,
                precedence_violations,
                events: cell.events,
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
        let who = hrc_world::human::Participant::draw(0, &scene.human, &mut rng);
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
            let mut stamped: Vec<&str> = out
                .events
                .iter()
                .filter_map(|e| match &e.event {
                    TaskEvent::Stamped { goal } => Some(goal.as_str()),
                    _ => None,
                })
                .collect();
            stamped.sort_unstable();
            assert_eq!(
                stamped,
                ["box1", "box2", "box3", "box4"],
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
                let setup = hrc_world::cast::trial_setup(&scene, 1, i, PolicyKind::Control);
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
                let setup = hrc_world::cast::trial_setup(&scene, 1, i, kind);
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

    /// Careless people under a tracker that loses a hand for 11–15 s, three times a minute: the arm
    /// holds for the person it lost, and the hand it occludes is often the one tying the box under
    /// the held tool. Backing away from the lost person's reach (`release_lost`) cuts the contact;
    /// without it the same trials are in contact longer, so the metric can see it. (It does not
    /// bring every trial under 3 s: docs/safety.md says what remains.)
    #[test]
    fn a_lost_person_next_to_the_held_arm_is_backed_away_from() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../scenes/careless-occluded.toml");
        let scene = Scene::load(&path).unwrap();
        let mut blind = scene.clone();
        blind.robot.driver.ssm.release_lost = false;
        let (mut contact, mut contact_before) = (0.0, 0.0);
        let (mut long, mut long_before) = (0, 0);
        for seed in 1..=2 {
            for kind in [PolicyKind::Hindsight, PolicyKind::Control] {
                for i in 0..28 {
                    let setup = hrc_world::cast::trial_setup(&scene, seed, i, kind);
                    let now = run_trial(&scene, &setup).unwrap().metrics.contact_s;
                    let before = run_trial(&blind, &setup).unwrap().metrics.contact_s;
                    (contact, contact_before) = (contact + now, contact_before + before);
                    long += usize::from(now > 3.0);
                    long_before += usize::from(before > 3.0);
                }
            }
        }
        eprintln!(
            "112 trials: {contact:.1} s of contact, {long} trials over 3 s backing away; \
             {contact_before:.1} s, {long_before} holding"
        );
        assert!(contact < contact_before && long < long_before);
        assert!(long_before >= 3, "holding: {long_before} trials over 3 s");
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
            let people = hrc_world::cast::participant(&scene, seed, 0);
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
            let tied_by = |h: &str| {
                out.events
                    .iter()
                    .filter(|e| matches!(&e.event, TaskEvent::Tied { human, .. } if human.as_str() == h))
                    .count()
            };
            assert!(tied_by("h1") > 0 && tied_by("h2") > 0, "both people work");
            assert_eq!(tied_by("h1") + tied_by("h2"), 6, "each box tied once");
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

/// The study steps what the services run: a trial's bus, replayed through a fresh intent and
/// planner through the one decoder, reproduces every belief, command and task event they gave in
/// the trial, byte for byte.
#[cfg(test)]
mod replayed {
    use super::*;
    use hrc_msgs::msg::{Message, TaskEventMsg};
    use hrc_msgs::{Sample, encode};
    use std::path::Path;

    /// Every sample a trial put on the bus, encoded as the stack sends it, in order.
    #[derive(Default)]
    struct Wire(Vec<(String, Vec<u8>)>);

    impl Tap for Wire {
        fn put<M: Message>(&mut self, key: &str, env: Envelope<M>) {
            self.0
                .push((key.to_owned(), encode(&env).expect("encodes")));
        }
    }

    #[derive(Debug, Default, PartialEq)]
    struct Matched {
        beliefs: usize,
        commands: usize,
        events: usize,
    }

    fn replay(scene: &Scene, setup: &TrialSetup) -> Matched {
        let keys = Keys::new(&cell());
        let mut wire = Wire::default();
        let out = run_trial_tapped(scene, setup, &keys, &mut wire).unwrap();
        assert!(out.completed, "{:?}", out.metrics);
        let mut intent = hrc_cell::intent(scene, 0.0).unwrap();
        let mut planner = hrc_cell::planner(scene, setup.algorithm, setup.seed).unwrap();
        planner.set_intent_alive(true);
        let (mut now, mut matched) = (0.0, Matched::default());
        let mut belief: Option<Envelope<hrc_msgs::msg::BeliefMsg>> = None;
        let mut own: Option<TaskEvent> = None;
        for (i, (key, bytes)) in wire.0.iter().enumerate() {
            let sample = Sample::decode(keys.parse(key).expect("a key of the cell"), bytes)
                .unwrap_or_else(|e| panic!("message {i} on {key}: {e}"));
            assert!(
                belief.is_none() || matches!(sample, Sample::Belief(..)),
                "message {i}: intent gave a belief the trial did not publish"
            );
            match sample {
                Sample::Hand(h, env) => {
                    belief = Some(intent.on_hand(&h, &env).unwrap());
                    own = intent.detect(&h, &env);
                }
                Sample::Belief(_, env) => {
                    assert_eq!(belief.take().as_ref(), Some(&env), "message {i}");
                    planner.on_belief(&env, now).unwrap();
                    matched.beliefs += 1;
                }
                Sample::RobotCmd(_, env) => {
                    assert!(
                        own.is_none(),
                        "message {i}: an event of the planner is missing"
                    );
                    let (command, event) = planner.tick(env.stamp);
                    assert_eq!(command, env.body, "message {i} at {} s", env.stamp);
                    own = event;
                    matched.commands += 1;
                }
                Sample::TaskEvent(env) => {
                    let TaskEventMsg { event } = env.body;
                    if let Some(mine) = own.take() {
                        assert_eq!(mine, event, "message {i}");
                        matched.events += 1;
                    }
                    match intent.on_event(&event) {
                        Ok(()) | Err(hrc_cell::intent::EventReject::AlreadyDone(_)) => {}
                        Err(e) => panic!("message {i}: {e}"),
                    }
                    planner.on_event(&event);
                }
                Sample::Goals(env) => {
                    intent.set_goals(&env.body).unwrap();
                    planner.on_goals(&env.body);
                }
                Sample::RobotState(_, env) => {
                    now = env.stamp;
                    planner.on_robot_state(&env);
                }
                _ => {}
            }
        }
        assert!(belief.is_none() && own.is_none());
        matched
    }

    fn scene(name: &str) -> Scene {
        Scene::load(
            &Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("../../scenes")
                .join(name),
        )
        .unwrap()
    }

    #[test]
    fn a_trials_bus_replayed_through_intent_and_the_planner_gives_what_they_gave() {
        // The default cell under every algorithm; a late, lossy tracker (the planner holds on late
        // beliefs); ties inferred from the hand track (intent's detector).
        for (name, kind) in [
            ("gift-wrapping.toml", PolicyKind::Hindsight),
            ("gift-wrapping.toml", PolicyKind::PredictThenAct),
            ("gift-wrapping.toml", PolicyKind::Control),
            ("kinect.toml", PolicyKind::Hindsight),
            ("live-ties.toml", PolicyKind::Hindsight),
        ] {
            let scene = scene(name);
            let setup = hrc_world::cast::trial_setup(&scene, 3, 1, kind);
            let m = replay(&scene, &setup);
            assert!(
                m.beliefs > 100 && m.commands > 1000 && m.events >= 9,
                "{name} {kind}: {m:?}"
            );
        }
    }

    /// The replay can fail: a planner with another configuration than the trial's gives other
    /// commands, and the comparison sees it.
    #[test]
    fn a_planner_configured_otherwise_does_not_replay_the_trial() {
        let scene = scene("gift-wrapping.toml");
        let setup = hrc_world::cast::trial_setup(&scene, 3, 1, PolicyKind::Hindsight);
        let mut other = scene.clone();
        other.robot.task.max_speed *= 0.9;
        let keys = Keys::new(&cell());
        let mut wire = Wire::default();
        run_trial_tapped(&scene, &setup, &keys, &mut wire).unwrap();
        let differ = {
            let mut planner = hrc_cell::planner(&other, setup.algorithm, setup.seed).unwrap();
            planner.set_intent_alive(true);
            let mut intent = hrc_cell::intent(&other, 0.0).unwrap();
            let mut now = 0.0;
            let mut differ = 0;
            for (key, bytes) in &wire.0 {
                match Sample::decode(keys.parse(key).unwrap(), bytes).unwrap() {
                    Sample::Hand(h, env) => {
                        let b = intent.on_hand(&h, &env).unwrap();
                        planner.on_belief(&b, now).unwrap();
                    }
                    Sample::RobotState(_, env) => {
                        now = env.stamp;
                        planner.on_robot_state(&env);
                    }
                    Sample::TaskEvent(env) => {
                        let _ = intent.on_event(&env.body.event);
                        planner.on_event(&env.body.event);
                    }
                    Sample::RobotCmd(_, env) => {
                        differ += usize::from(planner.tick(env.stamp).0 != env.body)
                    }
                    _ => {}
                }
            }
            differ
        };
        assert!(differ > 0, "another planner gave the same commands");
    }
}
