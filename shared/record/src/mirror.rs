//! The JSON mirror of a raw sample: decoded with the codec every service uses, so a malformed
//! sample is refused here exactly as a subscriber would refuse it (and is still recorded raw), then
//! put in its [`schema`](crate::schema) shape, the one Foxglove parses.

use crate::schema::{self, ShapeError};
use hrc_msgs::keys::Key;
use hrc_msgs::{Sample, SampleError};
use thiserror::Error;

/// Why a sample has no JSON mirror.
#[derive(Debug, Error)]
pub enum MirrorError {
    #[error(transparent)]
    Sample(#[from] SampleError),
    #[error("the message is not its mirror's shape at {0}")]
    Shape(#[from] ShapeError),
}

/// The JSON of the message `payload` holds on `key`, in its mirror's shape.
pub fn to_json(key: &Key, payload: &[u8]) -> Result<String, MirrorError> {
    let sample = Sample::decode(key.clone(), payload)?;
    let mirror = schema::for_key(key).ok_or(SampleError::NoMessage)?;
    // Through the codec's JSON text, so an f32 keeps its short form (0.9, not 0.8999999761581421).
    let value = serde_json::from_str(&sample.to_json())
        .map_err(|e| ShapeError::new("", format!("the codec's JSON does not parse: {e}")))?;
    Ok(mirror.reshape(value)?.to_string())
}
