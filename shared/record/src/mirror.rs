//! The JSON mirror of a raw sample: decoded with the codec every service uses, so a malformed
//! sample is refused here exactly as a subscriber would refuse it (and is still recorded raw).

use hrc_msgs::keys::Key;
use hrc_msgs::msg::{
    ArmCommand, BeliefMsg, ClockTick, EStopMsg, GoalSet, HandSample, Message, RobotState, SimTruth,
    TaskEventMsg, TaskInputJson, TrackerJson, TrackerJsonError,
};
use hrc_msgs::{DecodeError, decode};
use thiserror::Error;

#[derive(Debug, Error)]
pub enum MirrorError {
    #[error(transparent)]
    Decode(#[from] DecodeError),
    #[error(transparent)]
    Tracker(#[from] TrackerJsonError),
    #[error("not a task input: {0}")]
    Json(String),
    #[error("liveliness tokens carry no message")]
    NoMessage,
}

/// The JSON of the message `payload` holds on `key`.
pub fn to_json(key: &Key, payload: &[u8]) -> Result<String, MirrorError> {
    fn env<M: Message>(payload: &[u8]) -> Result<String, MirrorError> {
        Ok(hrc_msgs::to_json(&decode::<M>(payload)?))
    }
    match key {
        Key::Hand(_) => env::<HandSample>(payload),
        Key::Goals => env::<GoalSet>(payload),
        Key::Belief(_) => env::<BeliefMsg>(payload),
        Key::RobotState(_) => env::<RobotState>(payload),
        Key::RobotCmd(_) => env::<ArmCommand>(payload),
        Key::EStop(_) | Key::Operator(_) => env::<EStopMsg>(payload),
        Key::TaskEvents => env::<TaskEventMsg>(payload),
        Key::Clock => env::<ClockTick>(payload),
        Key::SimTruth => env::<SimTruth>(payload),
        Key::Tracker(_) => {
            let m = TrackerJson::parse(payload)?;
            // A parsed sample holds only finite numbers: serde_json cannot fail on it.
            Ok(serde_json::to_string(&m).unwrap_or_default())
        }
        Key::TaskInput => {
            let m = TaskInputJson::parse(payload).map_err(|e| MirrorError::Json(e.to_string()))?;
            Ok(serde_json::to_string(&m).unwrap_or_default())
        }
        Key::Alive(..) => Err(MirrorError::NoMessage),
    }
}
