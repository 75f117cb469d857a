//! The message types. Stamps (seconds on the cell's clock) and sequence numbers travel in the
//! [`Envelope`](crate::codec::Envelope); bodies carry the rest. Positions are metres in the robot's
//! base frame. Every message validates on decode: no non-finite number gets past the codec.

use crate::ids::{GoalId, HumanId};
use serde::{Deserialize, Serialize};

/// A message type of the wire: its kind byte, name and validation.
pub trait Message: Serialize + for<'de> Deserialize<'de> {
    /// The kind byte of the envelope; never reused for another type.
    const KIND: u8;
    /// Short name, as in the Encoding string.
    const NAME: &'static str;
    /// The zenoh Encoding of samples holding this message: `application/x-hrc-<name>;v1`.
    const ENCODING: &'static str;
    /// `Err(what is wrong)` if a field is out of its domain.
    fn validate(&self) -> Result<(), String>;
}

macro_rules! message {
    ($ty:ty, $kind:literal, $name:literal) => {
        impl Message for $ty {
            const KIND: u8 = $kind;
            const NAME: &'static str = $name;
            const ENCODING: &'static str = concat!("application/x-hrc-", $name, ";v1");
            fn validate(&self) -> Result<(), String> {
                self.check()
            }
        }
    };
}

fn finite(name: &str, v: &[f64]) -> Result<(), String> {
    match v.iter().find(|x| !x.is_finite()) {
        Some(x) => Err(format!("{name} is not finite ({x})")),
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
    fn check(&self) -> Result<(), String> {
        finite("position", &self.position)?;
        if !(0.0..=1.0).contains(&self.confidence) {
            return Err(format!("confidence {} is outside [0, 1]", self.confidence));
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

    fn check(&self) -> Result<(), String> {
        for (i, g) in self.goals.iter().enumerate() {
            finite(&format!("goal {} position", g.id), &g.position)?;
            if self.goals[..i].iter().any(|o| o.id == g.id) {
                return Err(format!("goal {} appears twice", g.id));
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
    fn check(&self) -> Result<(), String> {
        finite("hand", &self.hand)?;
        let mut sum = 0.0;
        for g in &self.goals {
            if !(g.p.is_finite() && (0.0..=1.0).contains(&g.p)) {
                return Err(format!("probability of {} is {}", g.goal, g.p));
            }
            sum += g.p;
        }
        if !self.goals.is_empty() && (sum - 1.0).abs() > 1e-6 {
            return Err(format!("probabilities sum to {sum}"));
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
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RobotState {
    pub joints: [f64; 7],
    pub joint_velocities: [f64; 7],
    /// The tool (marker tip).
    pub tool: [f64; 3],
    pub tool_velocity: [f64; 3],
    pub mode: ArmMode,
    /// Why the arm is in `Fault` (or why it last stopped).
    pub fault: Option<String>,
    /// Sequence number of the last command applied.
    pub cmd_seq: u64,
}

impl RobotState {
    fn check(&self) -> Result<(), String> {
        finite("joints", &self.joints)?;
        finite("joint_velocities", &self.joint_velocities)?;
        finite("tool", &self.tool)?;
        finite("tool_velocity", &self.tool_velocity)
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
    /// The hand sample the decision was made from, when there was one (for end-to-end latency).
    pub hand_seq: Option<u64>,
}

impl ArmCommand {
    fn check(&self) -> Result<(), String> {
        finite("expires", &[self.expires])?;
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
    TrialStarted { algorithm: String },
    Committed { goal: GoalId },
    StampStarted { goal: GoalId },
    Stamped { goal: GoalId },
    RobotDone,
    Tied { human: HumanId, goal: GoalId },
    TrialEnded { completed: bool },
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TaskEventMsg {
    pub event: TaskEvent,
}

impl TaskEventMsg {
    fn check(&self) -> Result<(), String> {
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
    fn check(&self) -> Result<(), String> {
        finite("time", &[self.time, self.rate])?;
        if self.rate <= 0.0 {
            return Err(format!("rate {} is not positive", self.rate));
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
    /// Release a latched e-stop; the arm then holds until a fresh command.
    Reset,
}

/// An emergency stop for one arm, on `hrc/{cell}/robot/{arm}/estop`.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct EStopMsg {
    pub action: EStopAction,
    /// Who or what asked, and why (shown in robot state).
    pub reason: String,
}

/// The longest reason an e-stop may carry, bytes.
pub const ESTOP_REASON_MAX: usize = 200;

impl EStopMsg {
    fn check(&self) -> Result<(), String> {
        if self.reason.len() > ESTOP_REASON_MAX {
            return Err(format!(
                "e-stop reason of {} bytes, more than {ESTOP_REASON_MAX}",
                self.reason.len()
            ));
        }
        Ok(())
    }
}
message!(EStopMsg, 8, "estop");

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

impl TrackerJson {
    /// Parse and validate one tracker message.
    pub fn parse(bytes: &[u8]) -> Result<Self, String> {
        let m: TrackerJson =
            serde_json::from_slice(bytes).map_err(|e| format!("not tracker JSON: {e}"))?;
        finite("t, x, y, z", &[m.t, m.x, m.y, m.z])?;
        if !(0.0..=1.0).contains(&m.confidence) {
            return Err(format!("confidence {} is outside [0, 1]", m.confidence));
        }
        Ok(m)
    }
}
