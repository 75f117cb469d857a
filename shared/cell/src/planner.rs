//! The planner's state and logic, with no I/O (the planner service runs it on the bus, the study
//! in the simulated cell): beliefs, robot state, task events and intent's
//! presence in; one arm command (and any task events) out per control tick.
//!
//! Safe hold: with no robot state yet, with intent's liveliness token gone, with no belief newer
//! than `belief_timeout` for a person who was seen, or while a person's newest belief came in
//! older than `max_belief_age` (the pipeline is behind), the planner commands `Hold` instead of
//! asking the policy, and resumes when that is over.
//!
//! Every command says how old the oldest belief it used was, and how many beliefs were folded into
//! it without a plan of their own.
//!
//! The task hears the driver's protective stop from robot state, and gives up an approach or a
//! stamp that a hand or the stop holds ([`hrc_core::task`]; the same code the study steps).

use hrc_core::Vec3;
use hrc_core::policy::{People, Policy, PolicyKind};
use hrc_core::precedence::Precedence;
use hrc_core::predict::Belief;
use hrc_core::restrict::RestrictionSet;
use hrc_core::task::{ArmNow, StampTask};
use hrc_msgs::msg::{ArmAction, ArmCommand, BeliefMsg, GoalSet, RobotState, TaskEvent};
use hrc_msgs::{Envelope, GoalId, HumanId};
use hrc_scene::{PlannerTiming, Scene};
use std::collections::BTreeMap;
use thiserror::Error;

#[derive(Clone, Debug, PartialEq)]
pub struct PlannerConfig {
    pub algorithm: PolicyKind,
    /// Seeds the control condition's order.
    pub seed: u64,
    /// Control rate, Hz: the scene's ([`Scene::planner_rate`]).
    pub rate_hz: f64,
    /// When it holds for want of beliefs: the scene's `[robot.planner]`.
    pub timing: PlannerTiming,
}

impl PlannerConfig {
    /// `algorithm` with `seed`, timed as `scene` says.
    pub fn of(scene: &Scene, algorithm: PolicyKind, seed: u64) -> Self {
        Self {
            algorithm,
            seed,
            rate_hz: scene.planner_rate(),
            timing: scene.robot.planner.clone(),
        }
    }
}

impl Default for PlannerConfig {
    fn default() -> Self {
        Self {
            algorithm: PolicyKind::Hindsight,
            seed: 1,
            rate_hz: 100.0,
            timing: PlannerTiming::default(),
        }
    }
}

/// Whether a belief the planner took was on time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Arrival {
    Timely,
    /// Older than `max_belief_age` by the time it came: the arm holds until a timely one.
    Late {
        age: f64,
    },
}

#[derive(Debug, Error, Clone, PartialEq)]
pub enum InputReject {
    #[error("belief of {human} names goal {goal}, which is not in the scene")]
    UnknownGoal { human: HumanId, goal: GoalId },
    #[error("belief of {human} at {stamp} s is not newer than the last one")]
    NotNewer { human: HumanId, stamp: f64 },
}

/// Why the planner is holding the arm, if it is.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Hold {
    NoRobotState,
    IntentDown,
    StaleBelief(HumanId),
    LateBelief(HumanId),
    /// Beliefs of more people than the planner holds came: someone in the cell is not seen.
    TooManyPeople,
}

struct PersonView {
    belief: Belief,
    hand: Vec3,
    hand_seq: u64,
    stamp: f64,
    late: bool,
}

pub struct Planner {
    config: PlannerConfig,
    /// The scene's goal ids, in order, for beliefs in and the task's events out.
    goals: crate::Goals,
    restrictions: RestrictionSet,
    task: StampTask,
    policy: Box<dyn Policy>,
    people: BTreeMap<HumanId, PersonView>,
    human_open: Vec<bool>,
    /// The scene's task precedence, and scratch for the boxes tied, which it needs.
    precedence: Precedence,
    tied: Vec<bool>,
    tool: Option<Vec3>,
    /// The driver's protective stop, as the latest robot state says: the task gives up a box the
    /// arm is held short of.
    protective_stop: bool,
    intent_alive: bool,
    hold: Option<Hold>,
    started: bool,
    ended: bool,
    /// Beliefs taken (or replaced unseen) since the last command.
    beliefs_since_command: u32,
    /// A person's beliefs were refused for want of room: hold until restarted.
    overflow: bool,
    // Scratch for the policy input, in person order, and for a belief being read.
    beliefs: Vec<Belief>,
    hands: Vec<Vec3>,
    probs: Vec<f64>,
}

impl Planner {
    pub fn new(scene: &Scene, config: PlannerConfig) -> Result<Self, hrc_msgs::IdError> {
        let goals = crate::Goals::of(scene)?;
        let n = goals.ids().len();
        Ok(Self {
            task: StampTask::new(
                scene.robot.task.clone(),
                scene.goal_positions(),
                scene.attractor(),
            ),
            policy: scene.policy(config.algorithm, config.seed),
            restrictions: scene.restriction_set(),
            config,
            goals,
            people: BTreeMap::new(),
            human_open: vec![true; n],
            precedence: scene.precedence(),
            tied: vec![false; n],
            tool: None,
            protective_stop: false,
            intent_alive: false,
            hold: Some(Hold::NoRobotState),
            started: false,
            ended: false,
            beliefs_since_command: 0,
            overflow: false,
            beliefs: vec![],
            hands: vec![],
            probs: vec![],
        })
    }

    pub fn config(&self) -> &PlannerConfig {
        &self.config
    }
    pub fn hold(&self) -> Option<&Hold> {
        self.hold.as_ref()
    }
    pub fn is_done(&self) -> bool {
        self.task.is_done()
    }
    /// Where the stamping task is.
    pub fn phase(&self) -> hrc_core::task::Phase {
        self.task.phase()
    }
    /// What the planner plans on for `human`: their newest belief, if any came.
    pub fn belief(&self, human: &HumanId) -> Option<&Belief> {
        self.people.get(human).map(|p| &p.belief)
    }
    pub fn goal_ids(&self) -> &[GoalId] {
        self.goals.ids()
    }

    pub fn set_intent_alive(&mut self, alive: bool) {
        self.intent_alive = alive;
    }

    pub fn on_robot_state(&mut self, env: &Envelope<RobotState>) {
        self.tool = Some(Vec3::from(env.body.tool));
        self.protective_stop = env.body.mode.is_protective();
    }

    /// Beliefs of a person the planner has no room for were refused: it holds the arm from now on,
    /// since someone in the cell is not seen.
    pub fn on_refused_person(&mut self) {
        self.overflow = true;
    }

    /// Beliefs that a newer one of the same person replaced before the planner took them: they
    /// count as coalesced into the next command.
    pub fn on_replaced(&mut self, n: u64) {
        let n = u32::try_from(n).unwrap_or(u32::MAX);
        self.beliefs_since_command = self.beliefs_since_command.saturating_add(n);
    }

    /// Take a person's belief at cell time `now`. A late one is kept (it is the newest there is)
    /// but the arm holds until a timely one comes.
    pub fn on_belief(
        &mut self,
        env: &Envelope<BeliefMsg>,
        now: f64,
    ) -> Result<Arrival, InputReject> {
        let b = &env.body;
        // Every belief is planned on at once: read it into reused buffers, no allocation.
        let probs = &mut self.probs;
        probs.clear();
        probs.resize(self.goals.ids().len(), 0.0);
        for (k, g) in b.goals.iter().enumerate() {
            // Intent lists the goals in the scene's order: look there first, then up the index.
            let i = match self.goals.ids().get(k) {
                Some(id) if *id == g.goal => Some(k),
                _ => self.goals.index(&g.goal),
            }
            .ok_or_else(|| InputReject::UnknownGoal {
                human: b.human.clone(),
                goal: g.goal.clone(),
            })?;
            probs[i] = g.p;
        }
        if let Some(prev) = self.people.get(&b.human)
            && env.stamp <= prev.stamp
        {
            return Err(InputReject::NotNewer {
                human: b.human.clone(),
                stamp: env.stamp,
            });
        }
        let age = now - env.stamp;
        let late = age > self.config.timing.max_belief_age;
        match self.people.get_mut(&b.human) {
            Some(view) => {
                view.belief.set_probs(&self.probs);
                view.hand = Vec3::from(b.hand);
                view.hand_seq = b.hand_seq;
                view.stamp = env.stamp;
                view.late = late;
            }
            None => {
                self.people.insert(
                    b.human.clone(),
                    PersonView {
                        belief: Belief::from_probs(self.probs.clone()),
                        hand: Vec3::from(b.hand),
                        hand_seq: b.hand_seq,
                        stamp: env.stamp,
                        late,
                    },
                );
            }
        }
        self.beliefs_since_command = self.beliefs_since_command.saturating_add(1);
        Ok(if late {
            Arrival::Late { age }
        } else {
            Arrival::Timely
        })
    }

    /// The cell's goal set, with who is done with what: a box a person finished while this planner
    /// was cut off (its `tied` event lost) is closed here. Goals it does not know are ignored.
    pub fn on_goals(&mut self, goals: &GoalSet) {
        for g in goals.goals.iter().filter(|g| g.human_done) {
            if let Some(i) = self.goals.index(&g.id) {
                self.human_open[i] = false;
            }
        }
    }

    /// Task events from elsewhere: a person tied a box, or a box was stamped by other means (the
    /// task input). The planner's own `stamped` events come back here too, and change nothing.
    pub fn on_event(&mut self, event: &TaskEvent) {
        match event {
            TaskEvent::Tied { goal, .. } => {
                if let Some(i) = self.goals.index(goal) {
                    self.human_open[i] = false;
                }
            }
            TaskEvent::Stamped { goal } => {
                if let Some(i) = self.goals.index(goal) {
                    self.task.mark_achieved(i);
                }
            }
            _ => {}
        }
    }

    /// One control tick at cell time `now`: the command to send, and what happened. The trial starts
    /// at the first tick the planner can act, and ends when the robot is done and every box is tied.
    pub fn tick(&mut self, now: f64) -> (ArmCommand, Option<TaskEvent>) {
        let expires = now + self.config.timing.command_ttl;
        let coalesced = std::mem::take(&mut self.beliefs_since_command).saturating_sub(1);
        let hold = ArmCommand {
            action: ArmAction::Hold,
            expires,
            hand_seq: None,
            belief_age: None,
            coalesced,
            epoch: 0,
        };
        self.hold = self.hold_reason(now);
        let (Some(tool), None) = (self.tool, &self.hold) else {
            return (hold, None);
        };
        if !self.started {
            self.started = true;
            return (
                hold,
                Some(TaskEvent::TrialStarted {
                    algorithm: self.config.algorithm.name().to_owned(),
                }),
            );
        }
        if self.task.is_done() && !self.ended && self.human_open.iter().all(|open| !open) {
            self.ended = true;
            return (hold, Some(TaskEvent::TrialEnded { completed: true }));
        }
        // Copy into the reused scratch: no allocation per tick once the people are known.
        self.beliefs.resize_with(self.people.len(), Belief::default);
        self.hands.clear();
        for (dst, p) in self.beliefs.iter_mut().zip(self.people.values()) {
            dst.clone_from(&p.belief);
            self.hands.push(p.hand);
        }
        let hand_seq = self.people.values().map(|p| p.hand_seq).max();
        let belief_age = self
            .people
            .values()
            .map(|p| now - p.stamp)
            .max_by(f64::total_cmp);
        let people = People {
            beliefs: &self.beliefs,
            hands: &self.hands,
            open: &self.human_open,
        };
        if !self.precedence.is_empty() {
            for (tied, open) in self.tied.iter_mut().zip(&self.human_open) {
                *tied = !open;
            }
            self.task.follow_precedence(&self.precedence, &self.tied);
        }
        let arm = ArmNow {
            tool,
            protective_stop: self.protective_stop,
        };
        let (v, event) = self
            .task
            .step(now, arm, people, &self.restrictions, self.policy.as_mut());
        let event = event.map(|e| self.goals.to_wire(e));
        (
            ArmCommand {
                action: ArmAction::Velocity(v.into()),
                expires,
                hand_seq,
                belief_age,
                coalesced,
                epoch: 0,
            },
            event,
        )
    }

    /// Forget everyone whose newest belief is older than `forget_after` at `now`; who they were.
    pub fn forget_gone(&mut self, now: f64) -> Vec<HumanId> {
        let after = self.config.timing.forget_after;
        let gone: Vec<HumanId> = self
            .people
            .iter()
            .filter(|(_, p)| now - p.stamp > after)
            .map(|(h, _)| h.clone())
            .collect();
        for h in &gone {
            self.people.remove(h);
        }
        gone
    }

    fn hold_reason(&self, now: f64) -> Option<Hold> {
        if self.tool.is_none() {
            return Some(Hold::NoRobotState);
        }
        // Every policy holds without intent, control included: it does not use beliefs, but a cell
        // whose inference is down is not one to move an arm in.
        if !self.intent_alive {
            return Some(Hold::IntentDown);
        }
        if self.overflow {
            return Some(Hold::TooManyPeople);
        }
        self.people.iter().find_map(|(h, p)| {
            if now - p.stamp > self.config.timing.belief_timeout {
                Some(Hold::StaleBelief(h.clone()))
            } else if p.late {
                Some(Hold::LateBelief(h.clone()))
            } else {
                None
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hrc_msgs::msg::GoalProb;

    /// A tool that goes where it is told: these tests are about the planner, not the arm.
    struct PointArm(Vec3);

    impl PointArm {
        fn home(scene: &Scene) -> Self {
            Self(scene.robot.task.home())
        }
        fn tool(&self) -> Vec3 {
            self.0
        }
        fn step(&mut self, v: Vec3, dt: f64) {
            self.0 += v * dt;
        }
    }

    fn belief(seq: u64, stamp: f64, probs: [f64; 4], hand: [f64; 3]) -> Envelope<BeliefMsg> {
        let goals = probs
            .iter()
            .enumerate()
            .map(|(i, &p)| GoalProb {
                goal: format!("box{}", i + 1).parse().unwrap(),
                p,
            })
            .collect();
        Envelope {
            seq,
            stamp,
            body: BeliefMsg {
                human: "h1".parse().unwrap(),
                goals,
                hand_seq: seq,
                hand,
            },
        }
    }

    /// The planner and a simulated arm in a loop, no bus: the person works at box2 the whole time.
    #[test]
    fn stamps_every_other_box_and_leaves_the_persons_box() {
        let scene = Scene::default();
        let mut planner = Planner::new(&scene, PlannerConfig::default()).unwrap();
        let mut arm = PointArm::home(&scene);
        planner.set_intent_alive(true);
        let box2 = scene.goal_positions()[1];
        let mut stamped = vec![];
        let dt = 0.01;
        for k in 0..6000u32 {
            let t = f64::from(k) * dt;
            let state = Envelope {
                seq: u64::from(k) + 1,
                stamp: t,
                body: robot_state(arm.tool()),
            };
            planner.on_robot_state(&state);
            if k % 3 == 0 {
                take(
                    &mut planner,
                    belief(
                        u64::from(k) + 1,
                        t,
                        [0.0, 1.0, 0.0, 0.0],
                        (box2 + Vec3::new(0.03, 0.0, 0.0)).into(),
                    ),
                )
                .unwrap();
            }
            let (cmd, event) = planner.tick(t);
            match event {
                Some(TaskEvent::Stamped { goal }) => stamped.push(goal.to_string()),
                Some(TaskEvent::TrialStarted { algorithm }) => {
                    assert_eq!((k, algorithm.as_str()), (0, "hindsight"));
                    continue;
                }
                _ => {}
            }
            let ArmAction::Velocity(v) = cmd.action else {
                panic!("held at {t}: {:?}", planner.hold())
            };
            arm.step(Vec3::from(v), dt);
            assert!(
                (arm.tool() - box2).norm() > 0.1,
                "came within 10 cm of the person's box at t = {t}"
            );
        }
        stamped.sort();
        assert_eq!(
            stamped,
            ["box1", "box3", "box4"],
            "box2 is the person's until they leave it"
        );
        assert!(!planner.is_done());
    }

    /// The task hears the driver's protective stop in robot state: an approach the arm is held
    /// short of, in a protective stop, is given up and the planner chooses again.
    #[test]
    fn a_protective_stop_in_robot_state_gives_the_approach_up() {
        let scene = Scene::default();
        let mut planner = Planner::new(&scene, PlannerConfig::default()).unwrap();
        let mut arm = PointArm::home(&scene);
        planner.set_intent_alive(true);
        let (dt, mut stopped_at, mut events) = (0.01, None, vec![]);
        for k in 0..4000u32 {
            let t = f64::from(k) * dt;
            let mut body = robot_state(arm.tool());
            if stopped_at.is_some() {
                body.mode = hrc_msgs::msg::ArmMode::ProtectiveStop;
            }
            let seq = u64::from(k) + 1;
            planner.on_robot_state(&Envelope {
                seq,
                stamp: t,
                body,
            });
            if k % 3 == 0 {
                // Nobody near any box: only the stop can end the approach early.
                let away = belief(seq, t, [0.25; 4], [1.5, 0.0, 0.5]);
                take(&mut planner, away).unwrap();
            }
            let (cmd, event) = planner.tick(t);
            if let Some(e) = event {
                if matches!(e, TaskEvent::Committed { .. }) && stopped_at.is_none() {
                    stopped_at = Some(t);
                }
                let abandoned = matches!(e, TaskEvent::Abandoned { .. });
                events.push((t, e));
                if abandoned {
                    break;
                }
            }
            if let (ArmAction::Velocity(v), None) = (cmd.action, stopped_at) {
                arm.step(Vec3::from(v), dt);
            }
        }
        let stopped_at = stopped_at.expect("the robot committed to a box");
        let Some((t, TaskEvent::Abandoned { goal })) = events.last().cloned() else {
            panic!("never given up: {events:?}")
        };
        let Some((_, TaskEvent::Committed { goal: committed })) = events
            .iter()
            .find(|(_, e)| matches!(e, TaskEvent::Committed { .. }))
            .cloned()
        else {
            unreachable!("found above")
        };
        assert_eq!(goal, committed);
        let patience = scene.robot.task.stop_patience;
        assert!(
            (t - stopped_at - patience).abs() < 0.05,
            "given up {:.2} s into the stop",
            t - stopped_at
        );
    }

    #[test]
    fn holds_without_robot_state_without_intent_and_on_stale_beliefs_then_resumes() {
        let scene = Scene::default();
        let mut planner = Planner::new(&scene, PlannerConfig::default()).unwrap();
        let hold = |p: &mut Planner, t: f64| matches!(p.tick(t).0.action, ArmAction::Hold);
        assert!(hold(&mut planner, 0.0));
        assert_eq!(planner.hold(), Some(&Hold::NoRobotState));
        planner.on_robot_state(&Envelope {
            seq: 1,
            stamp: 0.0,
            body: robot_state(scene.robot.task.home()),
        });
        assert!(hold(&mut planner, 0.01));
        assert_eq!(planner.hold(), Some(&Hold::IntentDown));
        planner.set_intent_alive(true);
        take(&mut planner, belief(1, 0.0, [0.25; 4], [1.0, 0.0, -0.25])).unwrap();
        // The first tick it can act announces the trial; from the next one it moves.
        assert!(matches!(
            planner.tick(0.015).1,
            Some(TaskEvent::TrialStarted { .. })
        ));
        assert!(!hold(&mut planner, 0.02));
        // No belief for longer than the timeout: hold; a fresh one: resume.
        assert!(hold(&mut planner, 0.6));
        assert!(matches!(planner.hold(), Some(Hold::StaleBelief(_))));
        take(&mut planner, belief(2, 0.6, [0.25; 4], [1.0, 0.0, -0.25])).unwrap();
        assert!(!hold(&mut planner, 0.61));
        // Intent's token goes: hold at once.
        planner.set_intent_alive(false);
        assert!(hold(&mut planner, 0.62));
        // Bad beliefs are refused.
        assert!(matches!(
            take(&mut planner, belief(3, 0.5, [0.25; 4], [1.0, 0.0, -0.25])),
            Err(InputReject::NotNewer { .. })
        ));
        let mut odd = belief(4, 0.7, [0.25; 4], [1.0, 0.0, -0.25]);
        odd.body.goals[0].goal = "box9".parse().unwrap();
        assert!(matches!(
            take(&mut planner, odd.clone()),
            Err(InputReject::UnknownGoal { .. })
        ));
    }

    #[test]
    fn a_late_belief_holds_the_arm_and_every_command_says_how_old_its_beliefs_are() {
        let scene = Scene::default();
        let mut planner = Planner::new(&scene, PlannerConfig::default()).unwrap();
        planner.set_intent_alive(true);
        planner.on_robot_state(&Envelope {
            seq: 1,
            stamp: 0.0,
            body: robot_state(scene.robot.task.home()),
        });
        let hand = [1.0, 0.0, -0.25];
        take(&mut planner, belief(1, 0.0, [0.25; 4], hand)).unwrap();
        assert!(matches!(
            planner.tick(0.0).1,
            Some(TaskEvent::TrialStarted { .. })
        ));
        // Three beliefs before the next tick: one plan, two coalesced; the age is the oldest's.
        for seq in 2..=4 {
            take(
                &mut planner,
                belief(seq, 0.01 * seq as f64, [0.25; 4], hand),
            )
            .unwrap();
        }
        let (cmd, _) = planner.tick(0.045);
        assert!(matches!(cmd.action, ArmAction::Velocity(_)));
        assert_eq!((cmd.hand_seq, cmd.coalesced), (Some(4), 2));
        assert!((cmd.belief_age.unwrap() - 0.005).abs() < 1e-12);
        // Replaced before the planner took them: coalesced too.
        planner.on_replaced(5);
        take(&mut planner, belief(10, 0.05, [0.25; 4], hand)).unwrap();
        assert_eq!(planner.tick(0.05).0.coalesced, 5);
        // A belief 0.3 s old when it comes: late, and the arm holds, with no belief age.
        let late = planner.on_belief(&belief(11, 0.06, [0.25; 4], hand), 0.36);
        assert!(matches!(late, Ok(Arrival::Late { age }) if (age - 0.3).abs() < 1e-12));
        let (cmd, _) = planner.tick(0.36);
        assert_eq!((cmd.action, cmd.belief_age), (ArmAction::Hold, None));
        assert!(matches!(planner.hold(), Some(Hold::LateBelief(_))));
        // A timely one: it moves again.
        assert_eq!(
            planner.on_belief(&belief(12, 0.37, [0.25; 4], hand), 0.38),
            Ok(Arrival::Timely)
        );
        assert!(matches!(
            planner.tick(0.38).0.action,
            ArmAction::Velocity(_)
        ));
        assert_eq!(planner.hold(), None);
    }

    /// Every `tied` event lost (the planner was cut off): the goal set's done flags end the trial.
    #[test]
    fn the_goal_set_catches_up_on_ties_it_never_heard_of() {
        let scene = Scene::default();
        let mut planner = Planner::new(&scene, PlannerConfig::default()).unwrap();
        let mut arm = PointArm::home(&scene);
        planner.set_intent_alive(true);
        let dt = 0.01;
        let mut ended = None;
        let mut goals = fresh_goals(&scene);
        for k in 0..12_000u32 {
            let t = f64::from(k) * dt;
            planner.on_robot_state(&Envelope {
                seq: u64::from(k) + 1,
                stamp: t,
                body: robot_state(arm.tool()),
            });
            // Far from every box, not going anywhere.
            take(
                &mut planner,
                belief(u64::from(k) + 1, t, [0.25; 4], [1.5, 0.0, 0.5]),
            )
            .unwrap();
            if planner.is_done() && ended.is_none() {
                // The robot is done and no tie was heard: the trial must not end on its own.
                for _ in 0..10 {
                    assert!(!matches!(
                        planner.tick(t).1,
                        Some(TaskEvent::TrialEnded { .. })
                    ));
                }
                goals.goals.iter_mut().for_each(|g| g.human_done = true);
                planner.on_goals(&goals);
                ended = Some(planner.tick(t).1);
                break;
            }
            if let ArmAction::Velocity(v) = planner.tick(t).0.action {
                arm.step(Vec3::from(v), dt);
            }
        }
        assert_eq!(
            ended,
            Some(Some(TaskEvent::TrialEnded { completed: true })),
            "the robot finished and the goal set closed every box"
        );
    }

    /// A belief taken as it is stamped: on time.
    fn take(p: &mut Planner, env: Envelope<BeliefMsg>) -> Result<Arrival, InputReject> {
        let now = env.stamp;
        p.on_belief(&env, now)
    }

    fn fresh_goals(scene: &Scene) -> GoalSet {
        GoalSet::fresh(scene.goals.iter().map(|g| (g.name.as_str(), g.position))).unwrap()
    }

    fn robot_state(tool: Vec3) -> RobotState {
        RobotState {
            joints: [0.0; 7],
            joint_velocities: [0.0; 7],
            tool: tool.into(),
            tool_velocity: [0.0; 3],
            mode: hrc_msgs::msg::ArmMode::Moving,
            fault: None,
            cmd_seq: 0,
        }
    }
}
