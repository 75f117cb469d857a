//! The intent service's state and logic, with no I/O: goal sets, hand samples and task events in,
//! beliefs out, a bounded history per person.

use hrc_core::Vec3;
use hrc_core::completion::{CompletionConfig, CompletionDetector};
use hrc_core::precedence::{Agent, Precedence};
use hrc_core::predict::{GoalPredictor, HandSample, PredictError, PredictorConfig};
use hrc_msgs::Envelope;
use hrc_msgs::msg::{
    BeliefMsg, GoalProb, GoalSet, HandSample as HandMsg, Side, TaskEvent, TaskInputJson,
};
use hrc_msgs::{GoalId, HumanId};
use std::collections::{BTreeMap, VecDeque};
use std::sync::Arc;
use thiserror::Error;

#[derive(Debug, Error, Clone, PartialEq)]
pub enum HandReject {
    #[error("no goal set yet")]
    NoGoals,
    #[error("{0} would be person {MAX_PEOPLE} + 1: refused")]
    TooManyPeople(HumanId),
    #[error("predictor: {0}")]
    Predictor(#[from] PredictError),
}

#[derive(Debug, Error, Clone, PartialEq)]
pub enum EventReject {
    #[error("unknown goal {0}")]
    UnknownGoal(GoalId),
    #[error("{0} is already done by the person")]
    AlreadyDone(GoalId),
    #[error("{0} is already stamped: the robot is not done with it twice")]
    AlreadyStamped(GoalId),
    #[error("the robot has not stamped {0}: it never started on it")]
    NotStamping(GoalId),
}

struct Person {
    predictor: GoalPredictor,
    /// Ties from the hand track, when the scene asks for them.
    detector: Option<CompletionDetector>,
    history: VecDeque<Recorded>,
    last: Option<Envelope<BeliefMsg>>,
}

/// A belief of the history, compact: its probabilities, and the open goals they are over, shared
/// by every belief until a goal is done or the goal set changes. A belief over 256 goals takes 2 KiB
/// here instead of about 15 KiB as a message (`hrc soak` found 8 people × 256 goals at 100 Hz
/// growing intent by 12 MiB a second).
struct Recorded {
    seq: u64,
    stamp: f64,
    hand: [f64; 3],
    goals: Arc<[GoalId]>,
    probs: Box<[f64]>,
}

impl Recorded {
    fn message(&self, human: &HumanId) -> Envelope<BeliefMsg> {
        Envelope {
            seq: self.seq,
            stamp: self.stamp,
            body: BeliefMsg {
                human: human.clone(),
                goals: self
                    .goals
                    .iter()
                    .zip(&self.probs)
                    .map(|(goal, &p)| GoalProb {
                        goal: goal.clone(),
                        p,
                    })
                    .collect(),
                hand_seq: self.seq,
                hand: self.hand,
            },
        }
    }
}

/// The most people intent follows at once, and how long (s of their stamps) a person unseen has
/// left, by default: the cell's one presence rule ([`hrc_msgs::presence`]).
pub use hrc_msgs::presence::{FORGET_AFTER, MAX_PEOPLE};

/// Beliefs for every person seen, over the cell's goals.
pub struct Intent {
    config: PredictorConfig,
    goal_ids: Vec<GoalId>,
    positions: Vec<Vec3>,
    /// Goals some person already achieved: out of every person's belief.
    done: Vec<bool>,
    people: BTreeMap<HumanId, Person>,
    /// The ids of the goals not done, in order: what every belief is over now.
    open: Arc<[GoalId]>,
    history_seconds: f64,
    history_max: usize,
    completion: CompletionConfig,
    /// The scene's task precedence over its goals (by id): a goal not yet available to the people
    /// gets no mass. Applied while the goal set is the scene's goals.
    precedence: Option<(Vec<GoalId>, Precedence)>,
    /// Goals the robot has stamped, for precedence and the robot's "done".
    stamped: Vec<bool>,
    /// Goals the robot started stamping (the planner said so).
    stamping: Vec<bool>,
    forget_after: f64,
}

impl Intent {
    pub fn new(config: PredictorConfig, history_seconds: f64) -> Self {
        Self {
            config,
            goal_ids: vec![],
            positions: vec![],
            done: vec![],
            people: BTreeMap::new(),
            open: Arc::from(Vec::new()),
            history_seconds,
            history_max: 8192,
            completion: CompletionConfig::default(),
            precedence: None,
            stamped: vec![],
            stamping: vec![],
            forget_after: FORGET_AFTER,
        }
    }

    /// Forget a person unseen for `seconds` (default [`FORGET_AFTER`]).
    pub fn with_forget_after(mut self, seconds: f64) -> Self {
        self.forget_after = seconds;
        self
    }

    /// Forget everyone whose newest hand sample is more than the timeout older than `now`; who
    /// they were.
    pub fn forget_gone(&mut self, now: f64) -> Vec<HumanId> {
        let gone: Vec<HumanId> = self
            .people
            .iter()
            .filter(|(_, p)| {
                p.last
                    .as_ref()
                    .is_some_and(|b| now - b.stamp > self.forget_after)
            })
            .map(|(h, _)| h.clone())
            .collect();
        for h in &gone {
            self.people.remove(h);
        }
        gone
    }

    /// Follow the scene's task precedence ([`hrc_core::precedence`]), over its goals by id.
    pub fn with_precedence(mut self, goals: Vec<GoalId>, order: Precedence) -> Self {
        self.precedence = (!order.is_empty()).then_some((goals, order));
        self
    }

    /// Close, in every person's belief, the goals precedence does not allow the people yet, and
    /// open those it now does (unless they are done).
    fn apply_precedence(&mut self) {
        let Some((ids, order)) = &self.precedence else {
            return;
        };
        if *ids != self.goal_ids {
            return;
        }
        let mut available = vec![];
        order.available_to(Agent::Human, &self.done, &self.stamped, &mut available);
        for p in self.people.values_mut() {
            for (i, (&done, &ok)) in self.done.iter().zip(&available).enumerate() {
                if p.predictor.is_active(i) != (!done && ok) {
                    // In range by construction.
                    let _ = p.predictor.set_active(i, !done && ok);
                }
            }
        }
    }

    /// Infer ties from each person's hand track as `completion` says (when it is enabled).
    pub fn with_completion(mut self, completion: CompletionConfig) -> Self {
        self.completion = completion;
        self
    }

    /// After [`Self::on_hand`] took `env`: the tie it ends, if the completion detector is on and
    /// this sample is the departure after a long enough dwell. The goal is then done here, as if a
    /// `tied` event had come.
    pub fn detect(&mut self, human: &HumanId, env: &Envelope<HandMsg>) -> Option<TaskEvent> {
        let detector = self.people.get_mut(human)?.detector.as_mut()?;
        let i = detector.observe(env.stamp, Vec3::from(env.body.position))?;
        self.mark_done(i);
        Some(TaskEvent::Tied {
            human: human.clone(),
            goal: self.goal_ids[i].clone(),
        })
    }

    pub fn has_goals(&self) -> bool {
        !self.goal_ids.is_empty()
    }

    /// Take a goal set. New goals (ids or positions changed) restart every person's predictor;
    /// otherwise only the done flags are applied.
    pub fn set_goals(&mut self, goals: &GoalSet) -> Result<(), PredictError> {
        let ids: Vec<GoalId> = goals.goals.iter().map(|g| g.id.clone()).collect();
        let positions: Vec<Vec3> = goals.goals.iter().map(|g| Vec3::from(g.position)).collect();
        if ids != self.goal_ids || positions != self.positions {
            // Validate before changing anything.
            GoalPredictor::new(self.config.clone(), positions.clone())?;
            self.goal_ids = ids;
            self.positions = positions;
            self.done = vec![false; self.goal_ids.len()];
            self.stamped = vec![false; self.goal_ids.len()];
            self.stamping = vec![false; self.goal_ids.len()];
            self.people.clear();
            self.open = Arc::from(self.goal_ids.clone());
        }
        for (i, g) in goals.goals.iter().enumerate() {
            if g.human_done {
                self.mark_done(i);
            }
            self.stamped[i] |= g.robot_done;
        }
        self.apply_precedence();
        Ok(())
    }

    /// Task events that change what people may still do (or, through precedence, may do now).
    pub fn on_event(&mut self, event: &TaskEvent) -> Result<(), EventReject> {
        let index = |goal: &GoalId| {
            self.goal_ids
                .iter()
                .position(|g| g == goal)
                .ok_or_else(|| EventReject::UnknownGoal(goal.clone()))
        };
        match event {
            TaskEvent::Tied { goal, .. } => {
                let i = index(goal)?;
                self.mark_done(i);
            }
            TaskEvent::StampStarted { goal } => {
                let i = index(goal)?;
                self.stamping[i] = true;
            }
            // A stamp given up is not being stamped: the robot's "done" cannot confirm it.
            TaskEvent::Abandoned { goal } => {
                let i = index(goal)?;
                self.stamping[i] = false;
            }
            TaskEvent::Stamped { goal } => {
                let i = index(goal)?;
                self.stamped[i] = true;
                self.apply_precedence();
            }
            _ => {}
        }
        Ok(())
    }

    /// A task input (a pedal, a button, `hrc task done`): the event it stands for, applied here
    /// already. A person's done without a name is the person whose hand was last closest to the
    /// goal (`h1` while nobody is tracked).
    pub fn on_input(&mut self, input: &TaskInputJson) -> Result<TaskEvent, EventReject> {
        let i = self
            .goal_ids
            .iter()
            .position(|g| *g == input.goal)
            .ok_or_else(|| EventReject::UnknownGoal(input.goal.clone()))?;
        let goal = input.goal.clone();
        match input.done {
            // The robot's "done" confirms a stamp the planner started; it cannot skip a box, or
            // open what precedence puts after it, by saying so.
            Side::Robot if self.stamped[i] => Err(EventReject::AlreadyStamped(goal)),
            Side::Robot if !self.stamping[i] => Err(EventReject::NotStamping(goal)),
            Side::Robot => {
                self.stamped[i] = true;
                self.apply_precedence();
                Ok(TaskEvent::Stamped { goal })
            }
            Side::Human => {
                if self.done[i] {
                    return Err(EventReject::AlreadyDone(goal));
                }
                let at = self.positions[i];
                let human = input.human.clone().unwrap_or_else(|| {
                    self.people
                        .iter()
                        .filter_map(|(h, p)| {
                            let b = p.last.as_ref()?;
                            Some((h, (Vec3::from(b.body.hand) - at).norm()))
                        })
                        .min_by(|a, b| a.1.total_cmp(&b.1))
                        .map_or_else(|| HumanId::numbered(1), |(h, _)| h.clone())
                });
                self.mark_done(i);
                Ok(TaskEvent::Tied { human, goal })
            }
        }
    }

    /// The newest stamp of any belief: cell time as far as intent knows it.
    pub fn newest_stamp(&self) -> Option<f64> {
        self.people
            .values()
            .filter_map(|p| p.last.as_ref().map(|b| b.stamp))
            .max_by(f64::total_cmp)
    }

    fn mark_done(&mut self, i: usize) {
        if self.done[i] {
            return;
        }
        self.done[i] = true;
        self.open = self
            .goal_ids
            .iter()
            .zip(&self.done)
            .filter(|(_, done)| !**done)
            .map(|(g, _)| g.clone())
            .collect();
        for p in self.people.values_mut() {
            // In range by construction.
            let _ = p.predictor.remove_goal(i);
            if let Some(d) = &mut p.detector {
                d.close(i);
            }
        }
        self.apply_precedence();
    }

    /// A hand sample of `human`: the belief it gives.
    pub fn on_hand(
        &mut self,
        human: &HumanId,
        env: &Envelope<HandMsg>,
    ) -> Result<Envelope<BeliefMsg>, HandReject> {
        if self.goal_ids.is_empty() {
            return Err(HandReject::NoGoals);
        }
        if !self.people.contains_key(human) {
            if self.people.len() >= MAX_PEOPLE {
                return Err(HandReject::TooManyPeople(human.clone()));
            }
            let mut predictor = GoalPredictor::new(self.config.clone(), self.positions.clone())?;
            for (i, done) in self.done.iter().enumerate() {
                if *done {
                    let _ = predictor.remove_goal(i);
                }
            }
            let detector = self.completion.enabled.then(|| {
                let mut d =
                    CompletionDetector::new(self.completion.clone(), self.positions.clone());
                for (i, done) in self.done.iter().enumerate() {
                    if *done {
                        d.close(i);
                    }
                }
                d
            });
            self.people.insert(
                human.clone(),
                Person {
                    detector,
                    predictor,
                    history: VecDeque::new(),
                    last: None,
                },
            );
            self.apply_precedence();
        }
        let person = self.people.get_mut(human).ok_or(HandReject::NoGoals)?;
        let belief = person.predictor.observe(HandSample {
            t: env.stamp,
            position: Vec3::from(env.body.position),
        })?;
        let goals = self
            .goal_ids
            .iter()
            .zip(belief.probs())
            .zip(&self.done)
            .filter(|(_, done)| !**done)
            .map(|((goal, &p), _)| GoalProb {
                goal: goal.clone(),
                p,
            })
            .collect();
        let msg = Envelope {
            seq: env.seq,
            stamp: env.stamp,
            body: BeliefMsg {
                human: human.clone(),
                goals,
                hand_seq: env.seq,
                hand: env.body.position,
            },
        };
        person.history.push_back(Recorded {
            seq: env.seq,
            stamp: env.stamp,
            hand: env.body.position,
            goals: self.open.clone(),
            probs: msg.body.goals.iter().map(|g| g.p).collect(),
        });
        while person.history.len() > self.history_max
            || person
                .history
                .front()
                .is_some_and(|b| b.stamp < env.stamp - self.history_seconds)
        {
            person.history.pop_front();
        }
        person.last = Some(msg.clone());
        Ok(msg)
    }

    pub fn people(&self) -> impl Iterator<Item = &HumanId> {
        self.people.keys()
    }

    pub fn current(&self, human: &HumanId) -> Option<&Envelope<BeliefMsg>> {
        self.people.get(human)?.last.as_ref()
    }

    /// The beliefs of the last `seconds` (by stamp, up to the latest), oldest first.
    pub fn history(&self, human: &HumanId, seconds: f64) -> Vec<Envelope<BeliefMsg>> {
        let Some(p) = self.people.get(human) else {
            return vec![];
        };
        let Some(latest) = p.last.as_ref().map(|b| b.stamp) else {
            return vec![];
        };
        p.history
            .iter()
            .filter(|b| b.stamp >= latest - seconds)
            .map(|b| b.message(human))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hrc_msgs::msg::GoalState;

    fn goals() -> GoalSet {
        let g = |id: &str, y: f64| GoalState {
            id: id.parse().unwrap(),
            position: [0.6, y, -0.3],
            human_done: false,
            robot_done: false,
        };
        GoalSet {
            goals: vec![
                g("box1", -0.3),
                g("box2", -0.1),
                g("box3", 0.1),
                g("box4", 0.3),
            ],
        }
    }

    fn hand(seq: u64, t: f64, p: [f64; 3]) -> Envelope<HandMsg> {
        Envelope {
            seq,
            stamp: t,
            body: HandMsg {
                position: p,
                confidence: 1.0,
            },
        }
    }

    #[test]
    fn beliefs_equal_the_core_predictor_and_follow_goal_events() {
        let mut intent = Intent::new(PredictorConfig::default(), 60.0);
        let h: HumanId = "h1".parse().unwrap();
        assert_eq!(
            intent.on_hand(&h, &hand(1, 0.0, [1.0, 0.0, -0.25])),
            Err(HandReject::NoGoals)
        );
        intent.set_goals(&goals()).unwrap();
        let positions: Vec<Vec3> = goals()
            .goals
            .iter()
            .map(|g| Vec3::from(g.position))
            .collect();
        let mut reference = GoalPredictor::new(PredictorConfig::default(), positions).unwrap();
        for k in 0..30u32 {
            let s = f64::from(k) / 29.0;
            let p = [1.0 - 0.4 * s, 0.1 * s, -0.25 - 0.05 * s];
            let t = f64::from(k) / 30.0;
            let b = intent.on_hand(&h, &hand(u64::from(k) + 1, t, p)).unwrap();
            let r = reference
                .observe(HandSample {
                    t,
                    position: Vec3::from(p),
                })
                .unwrap();
            let probs: Vec<f64> = b.body.goals.iter().map(|g| g.p).collect();
            assert_eq!(probs, r.probs(), "sample {k}");
            assert_eq!(b.body.hand_seq, u64::from(k) + 1);
        }
        // box3 is tied: it leaves the belief, which renormalises.
        intent
            .on_event(&TaskEvent::Tied {
                human: h.clone(),
                goal: "box3".parse().unwrap(),
            })
            .unwrap();
        let b = intent
            .on_hand(&h, &hand(100, 1.1, [0.6, 0.1, -0.3]))
            .unwrap();
        assert_eq!(b.body.goals.len(), 3);
        assert!(b.body.goals.iter().all(|g| g.goal.as_str() != "box3"));
        assert!((b.body.goals.iter().map(|g| g.p).sum::<f64>() - 1.0).abs() < 1e-12);
        assert!(matches!(
            intent.on_event(&TaskEvent::Tied {
                human: h.clone(),
                goal: "box9".parse().unwrap()
            }),
            Err(EventReject::UnknownGoal(_))
        ));
        // A person who appears later starts without box3 too.
        let late: HumanId = "h2".parse().unwrap();
        assert_eq!(
            intent
                .on_hand(&late, &hand(1, 1.2, [1.0, 0.0, -0.25]))
                .unwrap()
                .body
                .goals
                .len(),
            3
        );
    }

    #[test]
    fn bad_samples_are_refused_and_change_nothing() {
        let mut intent = Intent::new(PredictorConfig::default(), 60.0);
        intent.set_goals(&goals()).unwrap();
        let h: HumanId = "h1".parse().unwrap();
        let good = intent
            .on_hand(&h, &hand(1, 1.0, [1.0, 0.0, -0.25]))
            .unwrap();
        assert!(matches!(
            intent.on_hand(&h, &hand(2, 0.5, [0.9, 0.0, -0.25])),
            Err(HandReject::Predictor(PredictError::NotNewer { .. }))
        ));
        assert!(matches!(
            intent.on_hand(&h, &hand(3, 2.0, [f64::NAN, 0.0, -0.25])),
            Err(HandReject::Predictor(PredictError::NonFinite { .. }))
        ));
        assert_eq!(intent.current(&h), Some(&good));
    }

    #[test]
    fn history_gives_back_each_belief_as_published_across_a_goal_being_done() {
        let mut intent = Intent::new(PredictorConfig::default(), 10.0);
        intent.set_goals(&goals()).unwrap();
        let h: HumanId = "h1".parse().unwrap();
        let mut published = vec![];
        for k in 0..20u32 {
            if k == 10 {
                intent
                    .on_event(&TaskEvent::Tied {
                        human: h.clone(),
                        goal: "box2".parse().unwrap(),
                    })
                    .unwrap();
            }
            let t = f64::from(k) / 30.0;
            published.push(
                intent
                    .on_hand(&h, &hand(u64::from(k) + 1, t, [0.9, -0.1, -0.25]))
                    .unwrap(),
            );
        }
        assert_eq!(intent.history(&h, 100.0), published);
        assert_eq!(published[9].body.goals.len(), 4);
        assert_eq!(published[10].body.goals.len(), 3);
    }

    #[test]
    fn history_is_bounded_by_time() {
        let mut intent = Intent::new(PredictorConfig::default(), 2.0);
        intent.set_goals(&goals()).unwrap();
        let h: HumanId = "h1".parse().unwrap();
        for k in 0..300u32 {
            intent
                .on_hand(
                    &h,
                    &hand(u64::from(k) + 1, f64::from(k) / 30.0, [1.0, 0.0, -0.25]),
                )
                .unwrap();
        }
        let all = intent.history(&h, 100.0);
        assert!(
            all.len() <= 61 && all.len() >= 59,
            "{} kept for 2 s at 30 Hz",
            all.len()
        );
        let last_second = intent.history(&h, 1.0);
        assert!(
            (30..=31).contains(&last_second.len()),
            "{}",
            last_second.len()
        );
        assert!(last_second.windows(2).all(|w| w[0].stamp < w[1].stamp));
    }

    #[test]
    fn a_task_input_becomes_its_event_for_the_closest_person() {
        let mut intent = Intent::new(PredictorConfig::default(), 10.0);
        intent.set_goals(&goals()).unwrap();
        let (h1, h2): (HumanId, HumanId) = ("h1".parse().unwrap(), "h2".parse().unwrap());
        let box1 = goals().goals[0].position;
        intent
            .on_hand(&h1, &hand(1, 0.0, [1.0, 0.0, -0.25]))
            .unwrap();
        intent.on_hand(&h2, &hand(1, 0.0, box1)).unwrap();
        let input = |goal: &str, done, human: Option<&str>| TaskInputJson {
            goal: goal.parse().unwrap(),
            done,
            human: human.map(|h| h.parse().unwrap()),
        };
        assert_eq!(
            intent.on_input(&input("box1", Side::Human, None)),
            Ok(TaskEvent::Tied {
                human: h2.clone(),
                goal: "box1".parse().unwrap()
            })
        );
        assert_eq!(
            intent.on_input(&input("box1", Side::Human, Some("h1"))),
            Err(EventReject::AlreadyDone("box1".parse().unwrap()))
        );
        assert_eq!(
            intent.on_input(&input("box2", Side::Human, Some("h1"))),
            Ok(TaskEvent::Tied {
                human: h1.clone(),
                goal: "box2".parse().unwrap()
            })
        );
        let b = intent
            .on_hand(&h1, &hand(2, 0.1, [1.0, 0.0, -0.25]))
            .unwrap();
        assert_eq!(b.body.goals.len(), 2, "box1 and box2 left every belief");
        // The robot's "done" is refused for a box the robot never started stamping (on main at
        // 353c9a4 it was taken, and the planner skipped the box), taken once it is stamping,
        // and refused a second time.
        let box3: GoalId = "box3".parse().unwrap();
        assert_eq!(
            intent.on_input(&input("box3", Side::Robot, None)),
            Err(EventReject::NotStamping(box3.clone()))
        );
        intent
            .on_event(&TaskEvent::StampStarted { goal: box3.clone() })
            .unwrap();
        assert_eq!(
            intent.on_input(&input("box3", Side::Robot, None)),
            Ok(TaskEvent::Stamped { goal: box3.clone() })
        );
        assert_eq!(
            intent.on_input(&input("box3", Side::Robot, None)),
            Err(EventReject::AlreadyStamped(box3.clone()))
        );
        // Stamped by the planner itself: a "done" after it is a second one.
        let box4: GoalId = "box4".parse().unwrap();
        intent
            .on_event(&TaskEvent::StampStarted { goal: box4.clone() })
            .unwrap();
        intent
            .on_event(&TaskEvent::Stamped { goal: box4.clone() })
            .unwrap();
        assert_eq!(
            intent.on_input(&input("box4", Side::Robot, None)),
            Err(EventReject::AlreadyStamped(box4))
        );
        assert!(matches!(
            intent.on_input(&input("box9", Side::Human, None)),
            Err(EventReject::UnknownGoal(_))
        ));
        assert!(
            TaskInputJson::parse(br#"{"goal": "box1", "done": "human", "hmuan": "h1"}"#).is_err()
        );
        assert!(TaskInputJson::parse(br#"{"goal": "box1", "done": "both"}"#).is_err());
    }

    #[test]
    fn a_goal_precedence_does_not_allow_yet_has_no_mass_until_it_does() {
        use hrc_core::precedence::{Agent, Task};
        let task = |agent, goal| Task { agent, goal };
        // box2 after box1 is tied; box4 after box3 is stamped.
        let mut order = Precedence::none(4);
        order.add(task(Agent::Human, 0), task(Agent::Human, 1));
        order.add(task(Agent::Robot, 2), task(Agent::Human, 3));
        let ids = goals().goals.iter().map(|g| g.id.clone()).collect();
        let mut intent = Intent::new(PredictorConfig::default(), 60.0).with_precedence(ids, order);
        intent.set_goals(&goals()).unwrap();
        let h: HumanId = "h1".parse().unwrap();
        // The belief over the goals not done, by name.
        let p = |intent: &mut Intent, seq: u64| -> BTreeMap<String, f64> {
            let b = intent
                .on_hand(&h, &hand(seq, seq as f64 * 0.1, [1.0, 0.0, -0.25]))
                .unwrap();
            b.body
                .goals
                .iter()
                .map(|g| (g.goal.to_string(), g.p))
                .collect()
        };
        let b = p(&mut intent, 1);
        assert!(b["box1"] > 0.0 && b["box3"] > 0.0, "{b:?}");
        assert_eq!((b["box2"], b["box4"]), (0.0, 0.0), "{b:?}");
        let box_ = |name: &str| -> GoalId { name.parse().unwrap() };
        intent
            .on_event(&TaskEvent::Tied {
                human: h.clone(),
                goal: box_("box1"),
            })
            .unwrap();
        let b = p(&mut intent, 2);
        assert!(b["box2"] > 0.0 && b["box4"] == 0.0, "{b:?}");
        intent
            .on_event(&TaskEvent::Stamped { goal: box_("box3") })
            .unwrap();
        let b = p(&mut intent, 3);
        assert!(b["box4"] > 0.0, "{b:?}");
        assert!((b.values().sum::<f64>() - 1.0).abs() < 1e-12);
    }

    /// Someone who left is forgotten after the timeout, and not before; the table is bounded.
    #[test]
    fn people_gone_are_forgotten_and_the_table_is_bounded() {
        let mut intent = Intent::new(PredictorConfig::default(), 10.0).with_forget_after(5.0);
        intent.set_goals(&goals()).unwrap();
        let (h1, h2): (HumanId, HumanId) = ("h1".parse().unwrap(), "h2".parse().unwrap());
        intent
            .on_hand(&h1, &hand(1, 0.0, [1.0, 0.0, -0.25]))
            .unwrap();
        intent
            .on_hand(&h2, &hand(1, 4.0, [1.0, 0.0, -0.25]))
            .unwrap();
        assert!(intent.forget_gone(4.9).is_empty());
        assert_eq!(intent.forget_gone(5.5), vec![h1.clone()]);
        assert_eq!(intent.people().count(), 1);
        for i in 0..MAX_PEOPLE {
            let h: HumanId = format!("p{i}").parse().unwrap();
            let _ = intent.on_hand(&h, &hand(1, 5.0, [1.0, 0.0, -0.25]));
        }
        assert_eq!(intent.people().count(), MAX_PEOPLE);
        assert!(matches!(
            intent.on_hand(&h1, &hand(2, 5.0, [1.0, 0.0, -0.25])),
            Err(HandReject::TooManyPeople(_))
        ));
    }
}
