//! The one table from a key of the cell to the message its samples carry: [`Sample::decode`] turns
//! a key and its bytes into a typed message, with the codec every service uses. The recorder's JSON
//! mirror, the analysis, the view and the fuzzers all read samples through it, so a malformed
//! sample is refused by each of them exactly as a subscriber refuses it.

use crate::keys::Key;
use crate::msg::{
    ArmCommand, BeliefMsg, ClockTick, EStopMsg, GoalSet, HandSample, RobotState, SimTruth,
    TaskEventMsg, TaskInputError, TaskInputJson, TrackerJson, TrackerJsonError,
};
use crate::{ArmId, DecodeError, Envelope, HumanId, decode, to_json};
use thiserror::Error;

/// A sample of the cell's bus, decoded: the key's names and the message.
#[derive(Clone, Debug, PartialEq)]
pub enum Sample {
    Hand(HumanId, Envelope<HandSample>),
    /// A tracker's JSON, as perception's external source takes it.
    Tracker(HumanId, TrackerJson),
    Goals(Envelope<GoalSet>),
    Belief(HumanId, Envelope<BeliefMsg>),
    RobotState(ArmId, Envelope<RobotState>),
    RobotCmd(ArmId, Envelope<ArmCommand>),
    /// An e-stop request on the arm's e-stop key.
    EStop(ArmId, Envelope<EStopMsg>),
    /// The operator's reset or resume on the arm's operator key.
    Operator(ArmId, Envelope<EStopMsg>),
    TaskEvent(Envelope<TaskEventMsg>),
    /// JSON from a console, pedal or button.
    TaskInput(TaskInputJson),
    Clock(Envelope<ClockTick>),
    SimTruth(Envelope<SimTruth>),
}

#[derive(Debug, Error)]
pub enum SampleError {
    #[error(transparent)]
    Decode(#[from] DecodeError),
    #[error(transparent)]
    Tracker(#[from] TrackerJsonError),
    #[error("not a task input: {0}")]
    TaskInput(#[from] TaskInputError),
    #[error("liveliness tokens carry no message")]
    NoMessage,
}

impl Sample {
    /// The message `payload` holds on `key`.
    pub fn decode(key: Key, payload: &[u8]) -> Result<Self, SampleError> {
        Ok(match key {
            Key::Hand(h) => Self::Hand(h, decode(payload)?),
            Key::Tracker(h) => Self::Tracker(h, TrackerJson::parse(payload)?),
            Key::Goals => Self::Goals(decode(payload)?),
            Key::Belief(h) => Self::Belief(h, decode(payload)?),
            Key::RobotState(a) => Self::RobotState(a, decode(payload)?),
            Key::RobotCmd(a) => Self::RobotCmd(a, decode(payload)?),
            Key::EStop(a) => Self::EStop(a, decode(payload)?),
            Key::Operator(a) => Self::Operator(a, decode(payload)?),
            Key::TaskEvents => Self::TaskEvent(decode(payload)?),
            Key::TaskInput => Self::TaskInput(TaskInputJson::parse(payload)?),
            Key::Clock => Self::Clock(decode(payload)?),
            Key::SimTruth => Self::SimTruth(decode(payload)?),
            Key::Alive(..) => return Err(SampleError::NoMessage),
        })
    }

    /// The message as JSON: the envelope's, or the JSON the sample came as.
    pub fn to_json(&self) -> String {
        match self {
            Self::Hand(_, e) => to_json(e),
            Self::Goals(e) => to_json(e),
            Self::Belief(_, e) => to_json(e),
            Self::RobotState(_, e) => to_json(e),
            Self::RobotCmd(_, e) => to_json(e),
            Self::EStop(_, e) | Self::Operator(_, e) => to_json(e),
            Self::TaskEvent(e) => to_json(e),
            Self::Clock(e) => to_json(e),
            Self::SimTruth(e) => to_json(e),
            // A parsed sample holds only finite numbers: serde_json cannot fail on it.
            Self::Tracker(_, m) => serde_json::to_string(m).unwrap_or_default(),
            Self::TaskInput(m) => serde_json::to_string(m).unwrap_or_default(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Keys;
    use crate::msg::TaskEvent;

    #[test]
    fn a_key_and_its_bytes_give_the_message_and_a_wrong_type_is_refused() {
        let keys = Keys::new(&"cell1".parse().unwrap());
        let env = Envelope {
            seq: 3,
            stamp: 1.5,
            body: TaskEventMsg {
                event: TaskEvent::RobotDone,
            },
        };
        let bytes = crate::encode(&env).unwrap();
        let key = keys.parse(&keys.task_events()).unwrap();
        assert_eq!(
            Sample::decode(key, &bytes).unwrap(),
            Sample::TaskEvent(env.clone())
        );
        let hand = keys.parse(&keys.hand(&HumanId::numbered(1))).unwrap();
        assert!(matches!(
            Sample::decode(hand, &bytes),
            Err(SampleError::Decode(_))
        ));
        let tracker = keys.parse(&keys.tracker(&HumanId::numbered(1))).unwrap();
        assert!(matches!(
            Sample::decode(tracker, b"{"),
            Err(SampleError::Tracker(_))
        ));
        assert_eq!(
            Sample::TaskEvent(env).to_json(),
            r#"{"seq":3,"stamp":1.5,"body":{"event":"robot_done"}}"#
        );
    }
}
