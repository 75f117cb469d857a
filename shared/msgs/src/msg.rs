//! The message types. Stamps (seconds on the cell's clock) and sequence numbers travel in the
//! [`Envelope`](crate::codec::Envelope); bodies carry the rest. Positions are metres in the robot's
//! base frame. Every message validates on decode: no non-finite number gets past the codec.

use crate::ids::{GoalId, HumanId};
use serde::{Deserialize, Serialize};
use std::fmt;
use thiserror::Error;

/// Why a decoded message is not valid: a field outside its domain.
#[derive(Clone, Debug, Error, PartialEq)]
pub enum Invalid {
    #[error("{field} is not finite ({value})")]
    NotFinite { field: &'static str, value: f64 },
    #[error("goal {goal}'s position is not finite ({value})")]
    GoalPosition { goal: GoalId, value: f64 },
    #[error("confidence {0} is outside [0, 1]")]
    Confidence(f32),
    #[error("goal {0} appears twice")]
    DuplicateGoal(GoalId),
    #[error("probability of {goal} is {p}")]
    Probability { goal: GoalId, p: f64 },
    #[error("probabilities sum to {0}")]
    NotNormalised(f64),
    #[error("rate {0} is not positive")]
    Rate(f64),
    #[error("e-stop reason of {0} bytes, more than {ESTOP_REASON_MAX}")]
    ReasonTooLong(usize),
    #[error("{field} has {got} entries for {want}")]
    Mismatch {
        field: &'static str,
        got: usize,
        want: usize,
    },
}

/// A message type of the wire: its kind byte, name and validation.
pub trait Message: Serialize + for<'de> Deserialize<'de> {
    /// The kind byte of the envelope; never reused for another type.
    const KIND: u8;
    /// Short name, as in the Encoding string.
    const NAME: &'static str;
    /// The zenoh Encoding of samples holding this message: `application/x-hrc-<name>;v6`.
    const ENCODING: &'static str;
    /// `Err(what is wrong)` if a field is out of its domain.
    fn validate(&self) -> Result<(), Invalid>;
}

macro_rules! message {
    ($ty:ty, $kind:literal, $name:literal) => {
        impl Message for $ty {
            const KIND: u8 = $kind;
            const NAME: &'static str = $name;
            const ENCODING: &'static str = concat!("application/x-hrc-", $name, ";v6");
            fn validate(&self) -> Result<(), Invalid> {
                self.check()
            }
        }
    };
}

fn finite(field: &'static str, v: &[f64]) -> Result<(), Invalid> {
    match v.iter().find(|x| !x.is_finite()) {
        Some(&value) => Err(Invalid::NotFinite { field, value }),
        None => Ok(()),
    }
}

/// One tracked hand position.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HandSample {
    pub position: [f64; 3],
    /// The tracker's confidence in [0, 1].
    pub confidence: f32,
}

impl HandSample {
    fn check(&self) -> Result<(), Invalid> {
        finite("position", &self.position)?;
        if !(0.0..=1.0).contains(&self.confidence) {
            return Err(Invalid::Confidence(self.confidence));
        }
        Ok(())
    }
}
message!(HandSample, 1, "hand");

/// A box and whether each side is done with it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GoalState {
    pub id: GoalId,
    pub position: [f64; 3],
    /// The person's task on it is done (tied).
    pub human_done: bool,
    /// The robot's task on it is done (stamped).
    pub robot_done: bool,
}

/// The goals of the cell, in scene order.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GoalSet {
    pub goals: Vec<GoalState>,
}

impl GoalSet {
    /// Goals named and placed as given, nothing done yet (a scene's goals at the start of a trial).
    pub fn fresh<'a>(
        goals: impl IntoIterator<Item = (&'a str, [f64; 3])>,
    ) -> Result<Self, crate::IdError> {
        let goals = goals
            .into_iter()
            .map(|(name, position)| {
                Ok(GoalState {
                    id: name.parse()?,
                    position,
                    human_done: false,
                    robot_done: false,
                })
            })
            .collect::<Result<_, crate::IdError>>()?;
        Ok(Self { goals })
    }

    fn check(&self) -> Result<(), Invalid> {
        for (i, g) in self.goals.iter().enumerate() {
            if let Some(&value) = g.position.iter().find(|x| !x.is_finite()) {
                return Err(Invalid::GoalPosition {
                    goal: g.id.clone(),
                    value,
                });
            }
            if self.goals[..i].iter().any(|o| o.id == g.id) {
                return Err(Invalid::DuplicateGoal(g.id.clone()));
            }
        }
        Ok(())
    }
}
message!(GoalSet, 2, "goals");

/// One goal's probability.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GoalProb {
    pub goal: GoalId,
    pub p: f64,
}

/// A person's belief over their goals.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BeliefMsg {
    pub human: HumanId,
    /// Goals still open for the person, with probabilities summing to 1 (empty when none is open).
    pub goals: Vec<GoalProb>,
    /// Sequence number of the hand sample this belief includes.
    pub hand_seq: u64,
    /// That sample's position.
    pub hand: [f64; 3],
}

impl BeliefMsg {
    fn check(&self) -> Result<(), Invalid> {
        finite("hand", &self.hand)?;
        let mut sum = 0.0;
        for g in &self.goals {
            if !(g.p.is_finite() && (0.0..=1.0).contains(&g.p)) {
                return Err(Invalid::Probability {
                    goal: g.goal.clone(),
                    p: g.p,
                });
            }
            sum += g.p;
        }
        if !self.goals.is_empty() && (sum - 1.0).abs() > 1e-6 {
            return Err(Invalid::NotNormalised(sum));
        }
        Ok(())
    }
}
message!(BeliefMsg, 3, "belief");

/// What the arm is doing.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ArmMode {
    /// Following commands.
    Moving,
    /// Commanded to hold.
    Holding,
    /// No fresh command: decelerating to a stop and holding (the watchdog).
    Stopping,
    /// The emergency stop is latched.
    EStop,
    Fault,
    /// A hand is inside the protective separation distance: stopped until it leaves.
    ProtectiveStop,
    /// Holding, and refusing every command, until the operator resumes: after an e-stop reset, and
    /// after the driver starts (ISO 13850: a reset does not restart the machine).
    AwaitingResume,
    /// Out of a protective stop by itself, at the release speed, away from every hand, whatever
    /// the command: a hand was held against the stopped arm (wire version 6).
    Releasing,
}

impl ArmMode {
    /// Stopped, or releasing itself, for a hand inside the protective distance: what the task and
    /// the metrics take as a protective stop.
    pub fn is_protective(self) -> bool {
        matches!(self, ArmMode::ProtectiveStop | ArmMode::Releasing)
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RobotState {
    pub joints: [f64; 7],
    pub joint_velocities: [f64; 7],
    /// The tool (marker tip).
    pub tool: [f64; 3],
    pub tool_velocity: [f64; 3],
    pub mode: ArmMode,
    /// Why the arm is not following commands, while it is not (or why it last stopped).
    pub fault: Option<Fault>,
    /// Sequence number of the last command applied.
    pub cmd_seq: u64,
}

/// Why the arm is not following commands: what the driver decided, for people (its `Display`)
/// and for programs (a match, not a grep).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Fault {
    /// No command has arrived since the driver started, or since the arm came back from a fault.
    NoCommandYet,
    /// The last command's expiry passed (the planner's stream stopped or lags).
    CommandExpired { seq: u64 },
    /// The watchdog: no fresh command for this long, s.
    Watchdog { silent_for: f64 },
    /// Speed and separation monitoring: a hand this close to the arm, m (`None`: no hand is
    /// tracked, and the stale-tracking speed is 0).
    ProtectiveStop { separation: Option<f64> },
    /// The e-stop is latched, engaged for this reason.
    EStop { reason: String },
    /// The operator resumed after an e-stop reset or a start; the arm holds until a command newer
    /// than the resume. (Named for the reset that once released the arm by itself.)
    EStopReset,
    /// The arm itself cannot be commanded (its joint states stale, its link down): the driver
    /// sends it nothing until this clears. Appended last, so older messages decode as before.
    Arm { reason: String },
    /// Holding until the operator resumes, for this reason: the e-stop was reset, or the driver
    /// (re)started.
    AwaitingResume { why: String },
    /// Holding for people the cell has lost: they may be anywhere they could have reached since
    /// last seen, until seen again, seen leaving, or cleared by the operator (`hrc cell clear`), and
    /// for a newcomer the monitor had no room for (`overflow`). Wire version 6.
    PersonLost {
        people: Vec<LostHand>,
        overflow: bool,
    },
}

/// A person the arm's monitor has lost: where they were last seen, and for how long not.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LostHand {
    pub human: HumanId,
    pub position: [f64; 3],
    /// Seconds since last seen.
    pub unseen: f64,
}

/// The most lost people a robot state lists (the monitor tracks at most 64).
pub const LOST_LISTED_MAX: usize = 64;

impl Fault {
    /// The watchdog stopped the arm: commands stopped coming, or the last one expired.
    pub fn is_watchdog(&self) -> bool {
        matches!(self, Fault::Watchdog { .. } | Fault::CommandExpired { .. })
    }
}

impl fmt::Display for Fault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Fault::NoCommandYet => f.write_str("no command yet"),
            Fault::CommandExpired { seq } => write!(f, "command {seq} expired"),
            Fault::Watchdog { silent_for } => {
                write!(f, "no command for {:.0} ms", 1000.0 * silent_for)
            }
            Fault::ProtectiveStop {
                separation: Some(d),
            } => write!(f, "protective stop: a hand {d:.3} m from the arm"),
            Fault::ProtectiveStop { separation: None } => {
                f.write_str("protective stop: no hand tracked")
            }
            Fault::EStop { reason } if reason.is_empty() => f.write_str("e-stop"),
            Fault::EStop { reason } => write!(f, "e-stop: {reason}"),
            Fault::EStopReset => f.write_str("resumed; waiting for a command"),
            Fault::Arm { reason } => write!(f, "arm fault: {reason}"),
            Fault::AwaitingResume { why } => write!(f, "{why}; waiting for the operator's resume"),
            Fault::PersonLost { people, overflow } => {
                f.write_str("holding for people the cell cannot see:")?;
                for p in people {
                    let [x, y, z] = p.position;
                    write!(
                        f,
                        " {} unseen {:.1} s, last at ({x:.2}, {y:.2}, {z:.2});",
                        p.human, p.unseen
                    )?;
                }
                if *overflow {
                    f.write_str(" a newcomer was refused for room;")?;
                }
                f.write_str(" clear with `hrc cell clear` once nobody is there")
            }
        }
    }
}

impl RobotState {
    fn check(&self) -> Result<(), Invalid> {
        finite("joints", &self.joints)?;
        finite("joint_velocities", &self.joint_velocities)?;
        finite("tool", &self.tool)?;
        finite("tool_velocity", &self.tool_velocity)?;
        match &self.fault {
            Some(Fault::Watchdog { silent_for }) => finite("fault.silent_for", &[*silent_for]),
            Some(Fault::ProtectiveStop {
                separation: Some(d),
            }) => finite("fault.separation", &[*d]),
            Some(
                Fault::EStop { reason }
                | Fault::Arm { reason }
                | Fault::AwaitingResume { why: reason },
            ) if reason.len() > ESTOP_REASON_MAX => Err(Invalid::ReasonTooLong(reason.len())),
            Some(Fault::PersonLost { people, .. }) => {
                if people.len() > LOST_LISTED_MAX {
                    return Err(Invalid::Mismatch {
                        field: "fault.people",
                        got: people.len(),
                        want: LOST_LISTED_MAX,
                    });
                }
                for p in people {
                    finite("fault.people.position", &p.position)?;
                    finite("fault.people.unseen", &[p.unseen])?;
                }
                Ok(())
            }
            _ => Ok(()),
        }
    }
}
message!(RobotState, 4, "robot-state");

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ArmAction {
    /// Tool velocity, m/s.
    Velocity([f64; 3]),
    /// Stay where you are.
    Hold,
}

/// A command for the arm driver.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ArmCommand {
    pub action: ArmAction,
    /// Cell time after which the command must not be applied.
    pub expires: f64,
    /// The newest hand sample the decision was made from, when there was one (for end-to-end
    /// latency).
    pub hand_seq: Option<u64>,
    /// How old the oldest belief the decision used was, s of cell time since its hand sample was
    /// measured; `None` when it used none (a hold).
    pub belief_age: Option<f64>,
    /// Beliefs that arrived since the previous command and were folded into this decision with no
    /// plan of their own (the planner plans once on the newest of each person).
    pub coalesced: u32,
    /// The planner instance that sent it, drawn when it starts: the driver obeys a new epoch at
    /// once and refuses the commands of one it has left, so a restarted planner is never locked out
    /// by its predecessor's sequence numbers, nor a stale one let back in.
    pub epoch: u64,
}

impl ArmCommand {
    fn check(&self) -> Result<(), Invalid> {
        finite("expires", &[self.expires])?;
        if let Some(age) = self.belief_age {
            finite("belief_age", &[age])?;
        }
        if let ArmAction::Velocity(v) = &self.action {
            finite("velocity", v)?;
        }
        Ok(())
    }
}
message!(ArmCommand, 5, "arm-cmd");

/// Externally tagged (postcard cannot decode internally tagged enums): in JSON,
/// `{"tied": {"human": "h1", "goal": "box2"}}` or `"robot_done"`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TaskEvent {
    TrialStarted {
        algorithm: String,
    },
    Committed {
        goal: GoalId,
    },
    StampStarted {
        goal: GoalId,
    },
    Stamped {
        goal: GoalId,
    },
    RobotDone,
    Tied {
        human: HumanId,
        goal: GoalId,
    },
    TrialEnded {
        completed: bool,
    },
    /// The robot gave up its approach to, or its stamp of, `goal`: a hand came into the box, or
    /// the arm made no progress in a protective stop. It chooses again; the box is still to stamp.
    Abandoned {
        goal: GoalId,
    },
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TaskEventMsg {
    pub event: TaskEvent,
}

impl TaskEventMsg {
    fn check(&self) -> Result<(), Invalid> {
        Ok(())
    }
}
message!(TaskEventMsg, 6, "task-event");

/// The shared simulation clock: every service that follows it takes `time` as now.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ClockTick {
    /// Cell time, s.
    pub time: f64,
    /// Simulated seconds per wall second.
    pub rate: f64,
}

impl ClockTick {
    fn check(&self) -> Result<(), Invalid> {
        finite("time", &[self.time])?;
        finite("rate", &[self.rate])?;
        if self.rate <= 0.0 {
            return Err(Invalid::Rate(self.rate));
        }
        Ok(())
    }
}
message!(ClockTick, 7, "clock");

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EStopAction {
    /// Stop at once and stay stopped, whatever else arrives, until a reset.
    Engage,
    /// Release a latched e-stop (the operator's alone, on `hrc/{cell}/robot/{arm}/operator`); the
    /// arm then holds, refusing every command, until the operator resumes.
    Reset,
    /// The operator's go-ahead after a reset or a driver start (on the operator key only); the arm
    /// then follows the first command newer than it.
    Resume,
    /// The operator's word that a person the monitor lost is not at the cell (on the operator key
    /// only): the reason names them (`h7`), or is empty for everyone lost. Wire version 6.
    Clear,
}

/// An emergency stop for one arm: an engage on `hrc/{cell}/robot/{arm}/estop` (open to many roles),
/// or the operator's reset and resume on `hrc/{cell}/robot/{arm}/operator` (the operator's alone).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct EStopMsg {
    pub action: EStopAction,
    /// Who or what asked, and why (shown in robot state).
    pub reason: String,
}

/// The longest reason an e-stop may carry, bytes.
pub const ESTOP_REASON_MAX: usize = 200;

/// `reason` cut to at most [`ESTOP_REASON_MAX`] bytes, at a character boundary.
pub fn bounded_reason(reason: &str) -> &str {
    if reason.len() <= ESTOP_REASON_MAX {
        return reason;
    }
    let mut end = ESTOP_REASON_MAX;
    while !reason.is_char_boundary(end) {
        end -= 1;
    }
    &reason[..end]
}

impl EStopMsg {
    /// An e-stop message whose reason is cut to fit ([`bounded_reason`]): every one built this
    /// way encodes, however long its reason.
    pub fn new(action: EStopAction, reason: &str) -> Self {
        Self {
            action,
            reason: bounded_reason(reason).to_owned(),
        }
    }

    fn check(&self) -> Result<(), Invalid> {
        if self.reason.len() > ESTOP_REASON_MAX {
            return Err(Invalid::ReasonTooLong(self.reason.len()));
        }
        Ok(())
    }
}
message!(EStopMsg, 8, "estop");

/// The simulation's ground truth after one step of the cell loop, on `hrc/{cell}/sim/truth`: what
/// the paper's metrics take and only a simulation knows (true hands, who is idle). Recorded, it lets
/// `hrc analyze` score a simulated trial exactly as the simulation did; a real cell never
/// publishes it, and its recordings are scored from the tracked hands instead.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimTruth {
    /// Seconds since the trial's first step.
    pub trial_time: f64,
    /// Seconds since the previous step: 0 for the first, and for the last step sent again on stop
    /// (with the robot's and the people's finish as known then; it adds nothing else to the metrics).
    pub dt: f64,
    /// The true hands, one per person in scene order.
    pub hands: Vec<[f64; 3]>,
    /// Per person: hands still, not working (the paper's idle).
    pub idle: Vec<bool>,
    /// The tool the people saw this step.
    pub tool: [f64; 3],
    /// The closest any hand came to any part of the arm, m (`None` before the arm reported joints).
    pub arm_distance: Option<f64>,
    /// How fast the tool moved, m/s.
    pub tool_speed: f64,
    /// The arm's driver was in a protective stop.
    pub protective_stop: bool,
    /// The robot still had work to do at this step (idle counts only then).
    pub robot_working: bool,
    /// Trial time the robot finished its task, when it has.
    pub robot_done: Option<f64>,
    /// Trial time the people finished theirs, when they have.
    pub human_done: Option<f64>,
    /// Boxes both stamped and tied.
    pub boxes_completed: u32,
}

impl SimTruth {
    fn check(&self) -> Result<(), Invalid> {
        finite("trial_time", &[self.trial_time])?;
        finite("dt", &[self.dt])?;
        finite("tool", &self.tool)?;
        finite("tool_speed", &[self.tool_speed])?;
        for h in &self.hands {
            finite("hands", h)?;
        }
        if self.idle.len() != self.hands.len() {
            return Err(Invalid::Mismatch {
                field: "idle",
                got: self.idle.len(),
                want: self.hands.len(),
            });
        }
        let opt = [self.arm_distance, self.robot_done, self.human_done];
        finite(
            "arm_distance, robot_done, human_done",
            &opt.map(|x| x.unwrap_or(0.0)),
        )
    }
}
message!(SimTruth, 9, "sim-truth");

/// Who finished their part of a goal.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Side {
    /// The person's task (tied).
    Human,
    /// The robot's task (stamped).
    Robot,
}

/// What a foot pedal, a button, a tablet or `hrc task done` puts on `hrc/{cell}/task/input`, as
/// JSON: `{"goal": "box3", "done": "human"}`, with an optional `"human": "h2"` (by default the
/// person whose hand was last closest to the goal). Intent turns it into the task event. Unknown
/// fields are refused: a typo must not mark the wrong thing done.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskInputJson {
    pub goal: GoalId,
    pub done: Side,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub human: Option<HumanId>,
}

/// Why bytes on the task input are not a task input.
pub type TaskInputError = serde_json::Error;

impl TaskInputJson {
    pub fn parse(bytes: &[u8]) -> Result<Self, TaskInputError> {
        serde_json::from_slice(bytes)
    }
}

/// What an external tracker publishes on `hrc/{cell}/tracker/{human}/hand`, as JSON:
/// `{"t": 1.23, "x": 0.4, "y": 0.1, "z": -0.25}`, with an optional `"confidence"` in [0, 1]
/// (default 1). `t` is seconds on the tracker's clock; x, y, z are metres in the robot's base frame.
/// Unknown fields are ignored.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrackerJson {
    pub t: f64,
    pub x: f64,
    pub y: f64,
    pub z: f64,
    #[serde(default = "one")]
    pub confidence: f32,
}

fn one() -> f32 {
    1.0
}

/// Why bytes on a tracker key are not a tracker message.
#[derive(Debug, Error)]
pub enum TrackerJsonError {
    #[error("not tracker JSON")]
    Json(#[from] serde_json::Error),
    #[error(transparent)]
    Invalid(#[from] Invalid),
}

impl TrackerJson {
    /// Parse and validate one tracker message.
    pub fn parse(bytes: &[u8]) -> Result<Self, TrackerJsonError> {
        let m: TrackerJson = serde_json::from_slice(bytes)?;
        finite("t", &[m.t])?;
        finite("x, y, z", &[m.x, m.y, m.z])?;
        if !(0.0..=1.0).contains(&m.confidence) {
            return Err(Invalid::Confidence(m.confidence).into());
        }
        Ok(m)
    }
}
