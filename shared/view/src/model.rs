//! The cell as the page draws it, folded from bus samples. Pure: samples in with the time they were
//! seen, [`Frame`]s out. A sample that does not decode is counted against its stream and goes no
//! further, so nothing malformed reaches a page.
//!
//! Everything is bounded: a trail holds [`ViewConfig::trail`] seconds of a hand, the belief
//! history [`ViewConfig::chart_window`] seconds sampled every [`ViewConfig::chart_every`], the
//! timeline the last [`ViewConfig::events_kept`] events, and at most [`MAX_PEOPLE`] people and
//! [`MAX_STREAMS`] streams are followed (more are counted as refused).

use hrc_arm::ArmConfig;
use hrc_arm::control::{distance_to_arm, link_capsules};
use hrc_arm::ssm::SsmConfig;
use hrc_arm::wam::{DOF, Wam};
use hrc_core::Vec3;
use hrc_msgs::keys::Key;
use hrc_msgs::msg::{
    ArmAction, ArmCommand, ArmMode, BeliefMsg, ClockTick, EStopMsg, Fault, GoalSet, GoalState,
    RobotState, SimTruth, TaskEvent,
};
use hrc_msgs::{ArmId, CellId, DecodeError, GoalId, HumanId, Keys, Sample, SampleError};
use serde::Serialize;
use std::collections::{BTreeMap, HashMap, VecDeque};
use thiserror::Error;

/// People the view follows, as many as the arm's monitor does ([`hrc_msgs::presence`]); a belief
/// or hand of one more is refused (and counted).
pub const MAX_PEOPLE: usize = hrc_msgs::presence::MAX_MONITORED;
/// Streams (keys) the view keeps rates for.
pub const MAX_STREAMS: usize = 256;
/// A stream's rate is counted over this window, s.
const RATE_WINDOW: f64 = 2.0;
/// Points of each person's belief history a frame repeats, so a page that missed a frame or two
/// still has every point.
const CHART_TAIL: usize = 5;
/// Points of each person's history a snapshot sends at most (it thins a longer history).
const SNAPSHOT_POINTS: usize = 150;
/// Samples a hand's trail holds at most, whatever its stamps say (a 1 kHz tracker's 1.5 s).
const TRAIL_POINTS: usize = 1500;
/// A stamp this far behind the cell's now is a clock that started again (a new run on the same
/// bus): the cell's now follows it back, and a person's trail or history before it is cleared. s.
const CLOCK_RESTART: f64 = 10.0;
/// A hand not seen for this long is not drawn and not counted as the closest to the arm, s.
const HAND_GONE: f64 = 10.0;
/// Services (instances) kept: past it, the longest gone is forgotten.
const MAX_SERVICES: usize = 256;

/// What the view draws with: the arm's geometry and its speed and separation monitoring, from the
/// scene the cell runs.
#[derive(Clone, Debug)]
pub struct ViewConfig {
    pub cell: CellId,
    pub arm: ArmConfig,
    pub ssm: SsmConfig,
    /// The driver's stop deceleration, m/s² (for the protective separation distance).
    pub stop_decel: f64,
    /// Seconds of each hand's trail.
    pub trail: f64,
    /// Seconds of belief history.
    pub chart_window: f64,
    /// Spacing of belief history points, s.
    pub chart_every: f64,
    /// Task events the timeline keeps.
    pub events_kept: usize,
}

impl ViewConfig {
    pub fn new(cell: CellId, scene: &hrc_scene::Scene) -> Self {
        Self {
            cell,
            arm: scene.robot.arm.clone(),
            ssm: scene.robot.driver.ssm.clone(),
            stop_decel: scene.robot.driver.stop_decel,
            trail: 1.5,
            chart_window: 30.0,
            chart_every: 0.1,
            events_kept: 200,
        }
    }
}

impl From<SampleError> for Refused {
    fn from(e: SampleError) -> Self {
        match e {
            SampleError::Decode(e) => Self::Decode(e),
            SampleError::Tracker(e) => Self::Tracker(e.to_string()),
            SampleError::TaskInput(e) => Self::Tracker(e.to_string()),
            // A liveliness token's key is no sample's.
            SampleError::NoMessage => Self::Key,
        }
    }
}

/// Why a sample was not taken.
#[derive(Debug, Error)]
pub enum Refused {
    #[error("not a key of this cell")]
    Key,
    #[error(transparent)]
    Decode(#[from] DecodeError),
    #[error("tracker message: {0}")]
    Tracker(String),
    #[error("more than {MAX_PEOPLE} people")]
    TooManyPeople,
    #[error("the belief is for {0} but came on {1}'s key")]
    WrongPerson(HumanId, HumanId),
}

#[derive(Clone, Debug, Default)]
struct Stream {
    count: u64,
    refused: u64,
    /// When samples arrived, the last [`RATE_WINDOW`] seconds.
    seen: VecDeque<f64>,
    last: Option<f64>,
    last_error: Option<String>,
}

#[derive(Clone, Debug)]
struct Hand {
    /// (cell time of the sample, position).
    trail: VecDeque<(f64, [f64; 3])>,
    /// When the newest sample was seen.
    at: f64,
    confidence: f32,
    seq: u64,
}

#[derive(Clone, Debug)]
struct Belief {
    goals: Vec<(GoalId, f64)>,
    at: f64,
    /// Cell time of the belief's hand sample (its envelope's stamp).
    stamp: f64,
}

#[derive(Clone, Debug)]
struct Arm {
    state: RobotState,
    at: f64,
    cmd: Option<(ArmCommand, f64)>,
    estop_asked: Option<(EStopMsg, f64)>,
}

#[derive(Clone, Debug, Serialize)]
pub struct Service {
    pub service: String,
    pub instance: String,
    pub alive: bool,
    /// When it appeared or went away, s.
    pub since: f64,
}

/// The bus as this process sees it.
#[derive(Clone, Debug, Serialize)]
pub struct Bus {
    pub connected: bool,
    /// Since when, s.
    pub since: f64,
    /// The routers or peers this process is connected to.
    pub peers: usize,
}

/// The cell, folded.
#[derive(Clone, Debug)]
pub struct Model {
    config: ViewConfig,
    keys: Keys,
    wam: Wam,
    goals: Vec<GoalState>,
    goal_index: HashMap<GoalId, usize>,
    /// Goals the robot committed to or began stamping and has not finished.
    claimed: Vec<GoalId>,
    hands: BTreeMap<HumanId, Hand>,
    beliefs: BTreeMap<HumanId, Belief>,
    /// Per person: (cell time of the belief's hand sample, probabilities in goal order), one point
    /// per `chart_every`.
    history: BTreeMap<HumanId, VecDeque<(f64, Vec<f32>)>>,
    arms: BTreeMap<ArmId, Arm>,
    /// (cell time, event).
    events: VecDeque<(f64, TaskEvent)>,
    /// The newest envelope stamp seen: the cell's now, on its own clock (a simulation's, sped up,
    /// or the hosts' wall clocks), which trails, charts and the timeline are drawn against.
    cell_now: Option<f64>,
    events_total: u64,
    services: BTreeMap<(String, String), Service>,
    streams: BTreeMap<String, Stream>,
    refused_streams: u64,
    refused_total: u64,
    clock: Option<ClockTick>,
    truth: Option<SimTruth>,
    bus: Bus,
    /// Samples the transport dropped before they reached the model (a full queue), reported by
    /// whoever feeds it.
    dropped: u64,
}

impl Model {
    pub fn new(config: ViewConfig) -> Self {
        Self {
            keys: Keys::new(&config.cell),
            wam: Wam::new(config.arm.tool_length),
            config,
            goals: Vec::new(),
            goal_index: HashMap::new(),
            claimed: Vec::new(),
            hands: BTreeMap::new(),
            beliefs: BTreeMap::new(),
            history: BTreeMap::new(),
            arms: BTreeMap::new(),
            events: VecDeque::new(),
            events_total: 0,
            cell_now: None,
            services: BTreeMap::new(),
            streams: BTreeMap::new(),
            refused_streams: 0,
            refused_total: 0,
            clock: None,
            truth: None,
            bus: Bus {
                connected: true,
                since: 0.0,
                peers: 0,
            },
            dropped: 0,
        }
    }

    /// An arm's mode, as its last state said.
    pub fn arm_mode(&self, arm: &ArmId) -> Option<ArmMode> {
        self.arms
            .get(arm)
            .filter(|a| a.at.is_finite())
            .map(|a| a.state.mode)
    }

    /// The transport's count of samples it dropped before the model.
    pub fn set_dropped(&mut self, dropped: u64) {
        self.dropped = dropped;
    }

    /// Whether this process reaches the bus, as of `t`.
    pub fn set_bus(&mut self, peers: usize, t: f64) {
        let connected = peers > 0;
        if connected != self.bus.connected {
            self.bus.since = t;
        }
        self.bus.connected = connected;
        self.bus.peers = peers;
    }

    /// One sample on `key`, seen at `t` (s, on any one clock the caller keeps).
    pub fn ingest(&mut self, key: &str, payload: &[u8], t: f64) -> Result<(), Refused> {
        let parsed = self.keys.parse(key);
        let taken = match &parsed {
            Some(k) => self.take(k, payload, t),
            None => Err(Refused::Key),
        };
        self.count(key, t, taken.as_ref().err());
        taken
    }

    /// A liveliness token of the cell appeared (`alive`) or went away.
    pub fn liveliness(&mut self, key: &str, alive: bool, t: f64) {
        let Some(Key::Alive(service, instance)) = self.keys.parse(key) else {
            return;
        };
        let id = (service.to_string(), instance.to_string());
        if !alive && !self.services.contains_key(&id) {
            return;
        }
        let entry = self.services.entry(id).or_insert_with(|| Service {
            service: service.to_string(),
            instance: instance.to_string(),
            alive,
            since: t,
        });
        if entry.alive != alive {
            entry.since = t;
        }
        entry.alive = alive;
        if self.services.len() > MAX_SERVICES {
            let gone = self
                .services
                .iter()
                .filter(|(_, s)| !s.alive)
                .min_by(|a, b| a.1.since.total_cmp(&b.1.since))
                .map(|(k, _)| k.clone());
            if let Some(k) = gone {
                self.services.remove(&k);
            }
        }
    }

    fn count(&mut self, key: &str, t: f64, error: Option<&Refused>) {
        if error.is_some() {
            self.refused_total += 1;
        }
        if !self.streams.contains_key(key) && self.streams.len() >= MAX_STREAMS {
            self.refused_streams += 1;
            return;
        }
        // Looked up by the borrowed key: a new key is copied once, not every sample.
        if !self.streams.contains_key(key) {
            self.streams.insert(key.to_owned(), Stream::default());
        }
        let Some(s) = self.streams.get_mut(key) else {
            return;
        };
        match error {
            Some(e) => {
                s.refused += 1;
                s.last_error = Some(e.to_string());
            }
            None => {
                s.count += 1;
                s.last = Some(t);
                s.seen.push_back(t);
                while s.seen.front().is_some_and(|&x| x < t - RATE_WINDOW) {
                    s.seen.pop_front();
                }
            }
        }
    }

    fn take(&mut self, key: &Key, payload: &[u8], t: f64) -> Result<(), Refused> {
        match Sample::decode(key.clone(), payload)? {
            Sample::Hand(h, env) => {
                let b = env.body;
                self.hand(&h, b.position, b.confidence, env.seq, env.stamp, t)?;
                self.saw(env.stamp);
            }
            // Checked only. Intent answers a task input with a task event, which is what the page
            // shows.
            Sample::Tracker(..) | Sample::TaskInput(_) => {}
            Sample::Goals(env) => self.goals_changed(env.body),
            Sample::Belief(h, env) => {
                self.belief(&h, env.body, env.stamp, t)?;
                self.saw(env.stamp);
            }
            Sample::RobotState(a, env) => {
                let arm = self.arm(&a);
                arm.state = env.body;
                arm.at = t;
                self.saw(env.stamp);
            }
            Sample::RobotCmd(a, env) => self.arm(&a).cmd = Some((env.body, t)),
            Sample::EStop(a, env) | Sample::Operator(a, env) => {
                self.arm(&a).estop_asked = Some((env.body, t));
            }
            Sample::TaskEvent(env) => {
                self.event(env.body.event, env.stamp);
                self.saw(env.stamp);
            }
            Sample::Clock(env) => {
                self.clock = Some(env.body);
                self.saw(env.body.time);
            }
            Sample::SimTruth(env) => self.truth = Some(env.body),
        }
        Ok(())
    }

    /// A stamp on the cell's clock: the newest is the cell's now.
    fn saw(&mut self, stamp: f64) {
        // A clock that started again (or one sample that jumped ahead) is followed back.
        if stamp.is_finite()
            && self
                .cell_now
                .is_none_or(|now| stamp > now || stamp < now - CLOCK_RESTART)
        {
            self.cell_now = Some(stamp);
        }
    }

    fn person_allowed(&self, human: &HumanId) -> Result<(), Refused> {
        if self.hands.contains_key(human) || self.beliefs.contains_key(human) {
            return Ok(());
        }
        let only_believed = self
            .beliefs
            .keys()
            .filter(|h| !self.hands.contains_key(*h))
            .count();
        let people = self.hands.len() + only_believed;
        if people < MAX_PEOPLE {
            Ok(())
        } else {
            Err(Refused::TooManyPeople)
        }
    }

    fn hand(
        &mut self,
        human: &HumanId,
        position: [f64; 3],
        confidence: f32,
        seq: u64,
        stamp: f64,
        t: f64,
    ) -> Result<(), Refused> {
        self.person_allowed(human)?;
        let trail = self.config.trail;
        let hand = self.hands.entry(human.clone()).or_insert_with(|| Hand {
            trail: VecDeque::new(),
            at: t,
            confidence,
            seq,
        });
        hand.confidence = confidence;
        hand.seq = seq;
        hand.at = t;
        if hand
            .trail
            .back()
            .is_some_and(|&(last, _)| stamp < last - CLOCK_RESTART)
        {
            hand.trail.clear();
        }
        hand.trail.push_back((stamp, position));
        while hand.trail.len() > TRAIL_POINTS {
            hand.trail.pop_front();
        }
        while hand
            .trail
            .front()
            .is_some_and(|&(at, _)| at < stamp - trail)
        {
            hand.trail.pop_front();
        }
        Ok(())
    }

    fn goals_changed(&mut self, set: GoalSet) {
        let same_ids = set.goals.len() == self.goals.len()
            && set.goals.iter().zip(&self.goals).all(|(a, b)| a.id == b.id);
        self.goal_index = set
            .goals
            .iter()
            .enumerate()
            .map(|(i, g)| (g.id.clone(), i))
            .collect();
        self.goals = set.goals;
        self.claimed.retain(|g| {
            self.goal_index
                .get(g)
                .is_some_and(|&i| !self.goals[i].robot_done)
        });
        if !same_ids {
            // A new table: the old history is over goals that are not there.
            self.history.clear();
        }
    }

    fn belief(
        &mut self,
        human: &HumanId,
        msg: BeliefMsg,
        stamp: f64,
        t: f64,
    ) -> Result<(), Refused> {
        if &msg.human != human {
            return Err(Refused::WrongPerson(msg.human, human.clone()));
        }
        self.person_allowed(human)?;
        let goals: Vec<(GoalId, f64)> = msg.goals.into_iter().map(|g| (g.goal, g.p)).collect();
        let point = self.aligned(&goals);
        self.beliefs.insert(
            human.clone(),
            Belief {
                goals,
                at: t,
                stamp,
            },
        );
        let (every, window) = (self.config.chart_every, self.config.chart_window);
        let history = self.history.entry(human.clone()).or_default();
        if history
            .back()
            .is_some_and(|&(last, _)| stamp < last - CLOCK_RESTART)
        {
            history.clear();
        }
        if history
            .back()
            .is_none_or(|&(last, _)| stamp >= last + every)
        {
            history.push_back((stamp, point));
            while history.front().is_some_and(|&(at, _)| at < stamp - window) {
                history.pop_front();
            }
        }
        Ok(())
    }

    /// Probabilities in goal order (0 for a goal the belief does not name: it is closed for the
    /// person), to 1e-4, finer than a page can draw: a frame of 256 goals is then a third as long.
    fn aligned(&self, goals: &[(GoalId, f64)]) -> Vec<f32> {
        let mut p = vec![0.0f32; self.goals.len()];
        for (id, prob) in goals {
            if let Some(&i) = self.goal_index.get(id) {
                p[i] = ((prob * 1e4).round() / 1e4) as f32;
            }
        }
        p
    }

    fn arm(&mut self, id: &ArmId) -> &mut Arm {
        self.arms.entry(id.clone()).or_insert_with(|| Arm {
            state: RobotState {
                joints: [0.0; DOF],
                joint_velocities: [0.0; DOF],
                tool: [0.0; 3],
                tool_velocity: [0.0; 3],
                mode: ArmMode::Holding,
                fault: None,
                cmd_seq: 0,
            },
            at: f64::NEG_INFINITY,
            cmd: None,
            estop_asked: None,
        })
    }

    fn event(&mut self, event: TaskEvent, stamp: f64) {
        match &event {
            TaskEvent::TrialStarted { .. } => self.claimed.clear(),
            TaskEvent::Committed { goal } | TaskEvent::StampStarted { goal }
                if !self.claimed.contains(goal) =>
            {
                self.claimed.push(goal.clone());
            }
            TaskEvent::Stamped { goal } | TaskEvent::Abandoned { goal } => {
                self.claimed.retain(|g| g != goal)
            }
            _ => {}
        }
        self.events_total += 1;
        self.events.push_back((stamp, event));
        while self.events.len() > self.config.events_kept {
            self.events.pop_front();
        }
    }

    /// What the page draws at `t`.
    pub fn frame(&self, t: f64) -> Frame {
        let goals = self
            .goals
            .iter()
            .map(|g| GoalView {
                id: g.id.to_string(),
                position: g.position,
                state: match (g.robot_done, g.human_done) {
                    (true, true) => "done",
                    (false, true) => "tied",
                    (true, false) => "stamped",
                    (false, false) if self.claimed.contains(&g.id) => "claimed",
                    (false, false) => "open",
                },
            })
            .collect();
        let hands = self
            .hands
            .iter()
            .filter(|(_, hand)| t - hand.at < HAND_GONE)
            .filter_map(|(h, hand)| {
                let &(_, position) = hand.trail.back()?;
                Some(HandView {
                    human: h.to_string(),
                    position,
                    age: t - hand.at,
                    confidence: hand.confidence,
                    seq: hand.seq,
                    trail: thin(&hand.trail, 30)
                        .map(|&(_, p)| p.map(round_mm))
                        .collect(),
                })
            })
            .collect();
        let beliefs = self
            .beliefs
            .iter()
            .map(|(h, b)| {
                let tail = self.history.get(h).map_or_else(Vec::new, |hist| {
                    let skip = hist.len().saturating_sub(CHART_TAIL);
                    hist.iter().skip(skip).map(ChartPoint::from).collect()
                });
                BeliefView {
                    human: h.to_string(),
                    p: self.aligned(&b.goals),
                    open: b.goals.len(),
                    top: top(&b.goals),
                    age: t - b.at,
                    stamp: b.stamp,
                    chart: tail,
                }
            })
            .collect();
        // An arm is drawn once its state came (a command or an e-stop alone says nothing of it).
        let arms = self
            .arms
            .iter()
            .filter(|(_, arm)| arm.at.is_finite())
            .map(|(id, arm)| self.arm_view(id, arm, t))
            .collect();
        let skip = self.events.len().saturating_sub(64);
        let events = self
            .events
            .iter()
            .skip(skip)
            .map(|(at, e)| EventView::new(*at, e))
            .collect();
        // The cell's own streams first, then each person's (which many people make many of).
        let prefix = format!("hrc/{}/", self.config.cell);
        let mut streams: Vec<StreamView> = self
            .streams
            .iter()
            .map(|(key, s)| {
                let name = key.strip_prefix(&prefix).unwrap_or(key);
                StreamView {
                    key: name.to_owned(),
                    count: s.count,
                    rate: s.seen.iter().filter(|&&x| x >= t - RATE_WINDOW).count() as f64
                        / RATE_WINDOW,
                    age: s.last.map(|l| t - l),
                    refused: s.refused,
                    last_error: s.last_error.clone(),
                }
            })
            .collect();
        streams.sort_by_key(|s| {
            ["human/", "belief/", "tracker/"]
                .iter()
                .any(|p| s.key.starts_with(p))
        });
        Frame {
            t,
            cell: self.config.cell.to_string(),
            bus: self.bus.clone(),
            cell_time: self.cell_now,
            clock_rate: self.clock.map(|c| c.rate),
            trial_time: self.truth.as_ref().map(|s| s.trial_time),
            goals,
            hands,
            beliefs,
            arms,
            events,
            events_total: self.events_total,
            services: self.services.values().cloned().collect(),
            streams,
            refused: self.refused_total,
            refused_streams: self.refused_streams,
            dropped: self.dropped,
        }
    }

    fn arm_view(&self, id: &ArmId, arm: &Arm, t: f64) -> ArmView {
        let s = &arm.state;
        let frames = self.wam.frames(&nalgebra::SVector::from(s.joints));
        let links = link_capsules(&frames, self.config.arm.link_radii)
            .map(|(a, b, r)| [a.x, a.y, a.z, b.x, b.y, b.z, r].map(round_mm));
        let speed = Vec3::from(s.tool_velocity).norm();
        let separation = self
            .hands
            .values()
            .filter(|h| t - h.at < HAND_GONE)
            .filter_map(|h| h.trail.back())
            .map(|(_, p)| distance_to_arm(&frames, self.config.arm.link_radii, &Vec3::from(*p)))
            .fold(None, |m: Option<f64>, d| Some(m.map_or(d, |m| m.min(d))));
        let why = match (&s.fault, s.mode) {
            (Some(f), _) => f.to_string(),
            (None, ArmMode::Moving) => "following the planner".to_owned(),
            (None, ArmMode::Holding) => "the planner holds the arm".to_owned(),
            (None, mode) => format!("{mode:?}"),
        };
        ArmView {
            arm: id.to_string(),
            mode: mode_name(s.mode),
            lost: matches!(s.fault, Some(Fault::PersonLost { .. })),
            why,
            links,
            tool: s.tool,
            speed,
            protective_distance: self.config.ssm.enabled.then(|| {
                self.config
                    .ssm
                    .protective_distance(speed, self.config.stop_decel)
            }),
            separation,
            age: t - arm.at,
            command: arm.cmd.as_ref().map(|(c, at)| CommandView {
                action: match c.action {
                    ArmAction::Hold => "hold".to_owned(),
                    ArmAction::Velocity(v) => format!("{:.3} m/s", Vec3::from(v).norm()),
                },
                belief_age: c.belief_age,
                coalesced: c.coalesced,
                age: t - at,
            }),
            estop_asked: arm.estop_asked.as_ref().map(|(m, at)| EStopView {
                action: format!("{:?}", m.action).to_lowercase(),
                reason: m.reason.clone(),
                age: t - at,
            }),
        }
    }

    /// A frame with every person's whole belief history (thinned to at most 150 points each): what
    /// a page that just connected, or just seeked, starts from.
    pub fn snapshot(&self, t: f64) -> Snapshot {
        let history = self
            .history
            .iter()
            .map(|(h, hist)| {
                let points = thin(hist, SNAPSHOT_POINTS).map(ChartPoint::from).collect();
                (h.to_string(), points)
            })
            .collect();
        Snapshot {
            frame: self.frame(t),
            history,
        }
    }
}

fn mode_name(mode: ArmMode) -> &'static str {
    match mode {
        ArmMode::Moving => "moving",
        ArmMode::Holding => "holding",
        ArmMode::Stopping => "stopping",
        ArmMode::EStop => "estop",
        ArmMode::Fault => "fault",
        ArmMode::ProtectiveStop => "protective_stop",
        ArmMode::AwaitingResume => "awaiting_resume",
        ArmMode::Releasing => "releasing",
    }
}

/// At most `n` items, evenly spaced, always with the last.
fn thin<T>(items: &VecDeque<T>, n: usize) -> impl Iterator<Item = &T> {
    let len = items.len();
    let step = len.div_ceil(n.max(1)).max(1);
    items
        .iter()
        .enumerate()
        .filter(move |(i, _)| (len - 1 - i).is_multiple_of(step))
        .map(|(_, x)| x)
}

/// Metres to the nearest 0.1 mm: nothing a page can show is lost, and a frame is a third shorter.
fn round_mm(x: f64) -> f64 {
    (x * 1e4).round() / 1e4
}

/// The most likely goals, best first (at most 3).
fn top(belief: &[(GoalId, f64)]) -> Vec<(String, f64)> {
    let mut best: Vec<&(GoalId, f64)> = belief.iter().collect();
    best.sort_by(|a, b| b.1.total_cmp(&a.1));
    best.iter()
        .take(3)
        .map(|(g, p)| (g.to_string(), *p))
        .collect()
}

/// A frame: everything the page draws, once per display period.
#[derive(Clone, Debug, Serialize)]
pub struct Frame {
    /// The view's time, s.
    pub t: f64,
    pub cell: String,
    pub bus: Bus,
    /// The cell's now: the newest stamp seen on its clock (what `t` of the trails, the belief
    /// history and the events is on).
    pub cell_time: Option<f64>,
    pub clock_rate: Option<f64>,
    /// A simulated trial's time (its ground truth), when there is one.
    pub trial_time: Option<f64>,
    pub goals: Vec<GoalView>,
    pub hands: Vec<HandView>,
    pub beliefs: Vec<BeliefView>,
    pub arms: Vec<ArmView>,
    /// The last 64 task events.
    pub events: Vec<EventView>,
    pub events_total: u64,
    pub services: Vec<Service>,
    pub streams: Vec<StreamView>,
    pub refused: u64,
    pub refused_streams: u64,
    pub dropped: u64,
}

#[derive(Clone, Debug, Serialize)]
pub struct GoalView {
    pub id: String,
    pub position: [f64; 3],
    /// open, claimed (by the robot), stamped, tied, done (both).
    pub state: &'static str,
}

#[derive(Clone, Debug, Serialize)]
pub struct HandView {
    pub human: String,
    pub position: [f64; 3],
    pub age: f64,
    pub confidence: f32,
    pub seq: u64,
    /// The last [`ViewConfig::trail`] seconds, oldest first, at most 30 points.
    pub trail: Vec<[f64; 3]>,
}

#[derive(Clone, Debug, Serialize)]
pub struct BeliefView {
    pub human: String,
    /// In goal order; 0 for goals closed to the person.
    pub p: Vec<f32>,
    /// Goals open to the person.
    pub open: usize,
    pub top: Vec<(String, f64)>,
    pub age: f64,
    /// Cell time of the hand sample it includes.
    pub stamp: f64,
    /// The newest history points.
    pub chart: Vec<ChartPoint>,
}

#[derive(Clone, Debug, Serialize)]
pub struct ChartPoint {
    /// Cell time.
    pub t: f64,
    pub p: Vec<f32>,
}

impl From<&(f64, Vec<f32>)> for ChartPoint {
    fn from((t, p): &(f64, Vec<f32>)) -> Self {
        Self {
            t: *t,
            p: p.clone(),
        }
    }
}

#[derive(Clone, Debug, Serialize)]
pub struct ArmView {
    pub arm: String,
    /// moving, holding, stopping, estop, fault, protective_stop.
    pub mode: &'static str,
    /// Why, in words.
    pub why: String,
    /// The monitor holds for people it has lost (the page offers the operator's clear).
    pub lost: bool,
    /// Link capsules: from (x, y, z), to (x, y, z), radius; m.
    pub links: [[f64; 7]; 4],
    pub tool: [f64; 3],
    /// Tool speed, m/s.
    pub speed: f64,
    /// The protective separation distance at this speed, m (`None` with monitoring off).
    pub protective_distance: Option<f64>,
    /// The closest hand to the arm's surface, m.
    pub separation: Option<f64>,
    pub age: f64,
    pub command: Option<CommandView>,
    /// The last e-stop request seen on the bus.
    pub estop_asked: Option<EStopView>,
}

#[derive(Clone, Debug, Serialize)]
pub struct CommandView {
    pub action: String,
    pub belief_age: Option<f64>,
    pub coalesced: u32,
    pub age: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct EStopView {
    pub action: String,
    pub reason: String,
    pub age: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct EventView {
    /// Cell time.
    pub t: f64,
    /// trial_started, committed, stamp_started, stamped, robot_done, tied, trial_ended, abandoned.
    pub kind: &'static str,
    pub goal: Option<String>,
    pub text: String,
}

impl EventView {
    fn new(t: f64, e: &TaskEvent) -> Self {
        let (kind, goal, text) = match e {
            TaskEvent::TrialStarted { algorithm } => {
                ("trial_started", None, format!("trial started: {algorithm}"))
            }
            TaskEvent::Committed { goal } => (
                "committed",
                Some(goal),
                format!("robot committed to {goal}"),
            ),
            TaskEvent::StampStarted { goal } => {
                ("stamp_started", Some(goal), format!("stamping {goal}"))
            }
            TaskEvent::Stamped { goal } => ("stamped", Some(goal), format!("stamped {goal}")),
            TaskEvent::RobotDone => ("robot_done", None, "robot done".to_owned()),
            TaskEvent::Tied { human, goal } => ("tied", Some(goal), format!("{human} tied {goal}")),
            TaskEvent::Abandoned { goal } => (
                "abandoned",
                Some(goal),
                format!("robot gave {goal} up for now"),
            ),
            TaskEvent::TrialEnded { completed } => (
                "trial_ended",
                None,
                format!(
                    "trial ended{}",
                    if *completed { "" } else { " (incomplete)" }
                ),
            ),
        };
        Self {
            t,
            kind,
            goal: goal.map(ToString::to_string),
            text,
        }
    }
}

#[derive(Clone, Debug, Serialize)]
pub struct StreamView {
    /// The key, without `hrc/{cell}/`.
    pub key: String,
    pub count: u64,
    /// Samples a second, over the last 2 s.
    pub rate: f64,
    /// Since the last good sample, s.
    pub age: Option<f64>,
    pub refused: u64,
    pub last_error: Option<String>,
}

/// A frame and every person's belief history.
#[derive(Clone, Debug, Serialize)]
pub struct Snapshot {
    #[serde(flatten)]
    pub frame: Frame,
    pub history: BTreeMap<String, Vec<ChartPoint>>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use hrc_msgs::msg::{GoalProb, HandSample, Message, TaskEventMsg};

    fn encode<M: Message + Clone>(seq: u64, stamp: f64, body: &M) -> Vec<u8> {
        let env = hrc_msgs::Envelope {
            seq,
            stamp,
            body: body.clone(),
        };
        hrc_msgs::encode(&env).unwrap()
    }

    fn model() -> Model {
        Model::new(ViewConfig::new(
            "cell1".parse().unwrap(),
            &hrc_scene::Scene::default(),
        ))
    }

    fn goals() -> Vec<u8> {
        let set = GoalSet::fresh([("box1", [0.6, -0.1, -0.3]), ("box2", [0.6, 0.1, -0.3])]);
        encode(1, 0.0, &set.unwrap())
    }

    fn belief(human: &str, p1: f64, stamp: f64) -> Vec<u8> {
        let msg = BeliefMsg {
            human: human.parse().unwrap(),
            goals: vec![
                GoalProb {
                    goal: "box1".parse().unwrap(),
                    p: p1,
                },
                GoalProb {
                    goal: "box2".parse().unwrap(),
                    p: 1.0 - p1,
                },
            ],
            hand_seq: 1,
            hand: [0.3, 0.0, -0.2],
        };
        encode(1, stamp, &msg)
    }

    #[test]
    fn a_belief_lands_in_goal_order_and_in_the_history() {
        let mut m = model();
        m.ingest("hrc/cell1/scene/goals", &goals(), 0.0).unwrap();
        for i in 0..10 {
            let t = 0.05 * f64::from(i);
            m.ingest("hrc/cell1/belief/h1", &belief("h1", 0.7, t), t)
                .unwrap();
        }
        let f = m.frame(0.5);
        assert_eq!(f.goals.len(), 2);
        assert_eq!(f.beliefs[0].p, vec![0.7f32, 0.3f32]);
        // One history point per 0.1 s of the 0.45 s of beliefs.
        let s = m.snapshot(0.5);
        assert_eq!(s.history["h1"].len(), 5);
        let stream = f.streams.iter().find(|s| s.key == "belief/h1").unwrap();
        assert_eq!(stream.count, 10);
        assert!((stream.rate - 5.0).abs() < 1e-9, "{}", stream.rate);
    }

    #[test]
    fn malformed_samples_are_counted_and_go_no_further() {
        let mut m = model();
        m.ingest("hrc/cell1/scene/goals", &goals(), 0.0).unwrap();
        let good = belief("h1", 0.7, 0.1);
        // Truncated, a wrong kind, a NaN, a belief under another person's key, another cell.
        assert!(
            m.ingest("hrc/cell1/belief/h1", &good[..good.len() - 3], 0.1)
                .is_err()
        );
        assert!(m.ingest("hrc/cell1/belief/h1", &goals(), 0.1).is_err());
        let mut nan = encode(
            2,
            0.0,
            &HandSample {
                position: [0.25, 0.0, 0.0],
                confidence: 1.0,
            },
        );
        // Header (2), seq (1), stamp (8): then x.
        nan[11..19].copy_from_slice(&f64::NAN.to_le_bytes());
        assert!(m.ingest("hrc/cell1/human/h1/hand", &nan, 0.1).is_err());
        assert!(matches!(
            m.ingest("hrc/cell1/belief/h2", &good, 0.1),
            Err(Refused::WrongPerson(..))
        ));
        assert!(matches!(
            m.ingest("hrc/cell2/belief/h1", &good, 0.1),
            Err(Refused::Key)
        ));
        let f = m.frame(0.2);
        assert!(f.beliefs.is_empty() && f.hands.is_empty());
        assert_eq!(f.refused, 5);
        // What was wrong is told (the stream's last error), the values are not passed on.
        let stream = f.streams.iter().find(|s| s.key == "human/h1/hand").unwrap();
        assert_eq!((stream.count, stream.refused), (0, 1));
        assert!(stream.last_error.as_deref().unwrap().contains("position"));
    }

    #[test]
    fn box_states_follow_the_events_and_the_goal_set() {
        let mut m = model();
        m.ingest("hrc/cell1/scene/goals", &goals(), 0.0).unwrap();
        let ev = |e: TaskEvent| encode(1, 0.0, &TaskEventMsg { event: e });
        let box1: GoalId = "box1".parse().unwrap();
        m.ingest(
            "hrc/cell1/task/events",
            &ev(TaskEvent::Committed { goal: box1.clone() }),
            0.1,
        )
        .unwrap();
        assert_eq!(m.frame(0.1).goals[0].state, "claimed");
        let mut set =
            GoalSet::fresh([("box1", [0.6, -0.1, -0.3]), ("box2", [0.6, 0.1, -0.3])]).unwrap();
        set.goals[0].robot_done = true;
        set.goals[1].human_done = true;
        m.ingest("hrc/cell1/scene/goals", &encode(2, 0.0, &set), 0.2)
            .unwrap();
        m.ingest(
            "hrc/cell1/task/events",
            &ev(TaskEvent::Stamped { goal: box1 }),
            0.2,
        )
        .unwrap();
        let f = m.frame(0.2);
        assert_eq!(f.goals[0].state, "stamped");
        assert_eq!(f.goals[1].state, "tied");
        assert_eq!(f.events.len(), 2);
    }

    #[test]
    fn people_past_the_bound_are_refused() {
        let mut m = model();
        let hand = encode(
            1,
            0.0,
            &HandSample {
                position: [0.3, 0.0, -0.2],
                confidence: 1.0,
            },
        );
        for i in 0..MAX_PEOPLE + 3 {
            let _ = m.ingest(&format!("hrc/cell1/human/p{i}/hand"), &hand, 0.0);
        }
        let f = m.frame(0.0);
        assert_eq!(f.hands.len(), MAX_PEOPLE);
        assert_eq!(f.refused, 3);
    }

    #[test]
    fn liveliness_marks_services_and_the_bus_its_state() {
        let mut m = model();
        m.liveliness("hrc/cell1/alive/planner/a", true, 1.0);
        m.liveliness("hrc/cell1/alive/planner/a", false, 2.0);
        m.liveliness("hrc/cell1/alive/intent/b", false, 2.0);
        m.set_bus(0, 3.0);
        let f = m.frame(3.0);
        assert_eq!(f.services.len(), 1);
        assert!(!f.services[0].alive && f.services[0].since == 2.0);
        assert!(!f.bus.connected && f.bus.since == 3.0);
    }

    #[test]
    fn a_restarted_clock_clears_the_trail_and_the_history_and_is_followed() {
        let mut m = model();
        m.ingest("hrc/cell1/scene/goals", &goals(), 0.0).unwrap();
        let hand = |stamp: f64| {
            let h = HandSample {
                position: [0.3, 0.0, -0.2],
                confidence: 1.0,
            };
            encode(1, stamp, &h)
        };
        for i in 0..20 {
            let stamp = 100.0 + 0.05 * f64::from(i);
            m.ingest("hrc/cell1/human/h1/hand", &hand(stamp), 0.0)
                .unwrap();
            m.ingest("hrc/cell1/belief/h1", &belief("h1", 0.5, stamp), 0.0)
                .unwrap();
        }
        // A new run on the same bus: its clock starts at 0.
        m.ingest("hrc/cell1/human/h1/hand", &hand(0.5), 1.0)
            .unwrap();
        m.ingest("hrc/cell1/belief/h1", &belief("h1", 0.5, 0.5), 1.0)
            .unwrap();
        let f = m.snapshot(1.0);
        assert_eq!(f.frame.cell_time, Some(0.5));
        assert_eq!(f.frame.hands[0].trail.len(), 1);
        assert_eq!(f.history["h1"].len(), 1);
    }

    #[test]
    fn an_arm_is_drawn_once_its_state_came_and_a_hand_long_gone_is_not() {
        let mut m = model();
        let estop = EStopMsg {
            action: hrc_msgs::msg::EStopAction::Engage,
            reason: String::new(),
        };
        m.ingest("hrc/cell1/robot/ghost/estop", &encode(1, 0.0, &estop), 0.0)
            .unwrap();
        assert!(m.frame(0.0).arms.is_empty());
        assert_eq!(m.arm_mode(&"ghost".parse().unwrap()), None);
        let hand = HandSample {
            position: [0.3, 0.0, -0.2],
            confidence: 1.0,
        };
        m.ingest("hrc/cell1/human/h1/hand", &encode(1, 0.0, &hand), 0.0)
            .unwrap();
        assert_eq!(m.frame(1.0).hands.len(), 1);
        assert!(m.frame(HAND_GONE + 1.0).hands.is_empty());
    }

    /// An arm that holds for a person its monitor lost says who, and the page gets `lost` (its
    /// cue for the operator's Clear button).
    #[test]
    fn an_arm_holding_for_a_lost_person_says_so() {
        let mut m = model();
        let state = RobotState {
            joints: [0.0; DOF],
            joint_velocities: [0.0; DOF],
            tool: [0.5, 0.0, 0.0],
            tool_velocity: [0.0; 3],
            mode: ArmMode::ProtectiveStop,
            fault: Some(Fault::PersonLost {
                people: vec![hrc_msgs::msg::LostHand {
                    human: "h1".parse().unwrap(),
                    position: [0.6, 0.1, -0.3],
                    unseen: 12.5,
                }],
                overflow: false,
            }),
            cmd_seq: 0,
        };
        m.ingest("hrc/cell1/robot/wam/state", &encode(1, 1.0, &state), 1.0)
            .unwrap();
        let frame = m.frame(1.0);
        let arm = &frame.arms[0];
        assert!(arm.lost);
        assert!(arm.why.contains("h1 unseen 12.5 s"), "{}", arm.why);
    }

    #[test]
    fn thin_keeps_the_last_and_at_most_n() {
        let d: VecDeque<u32> = (0..301).collect();
        let kept: Vec<u32> = thin(&d, 150).copied().collect();
        assert!(kept.len() <= 151, "{}", kept.len());
        assert_eq!(kept.last(), Some(&300));
        let small: VecDeque<u32> = (0..3).collect();
        assert_eq!(thin(&small, 150).count(), 3);
    }
}
