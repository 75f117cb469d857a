//! The JSON mirror of a raw sample: decoded with the codec every service uses, so a malformed
//! sample is refused here exactly as a subscriber would refuse it (and is still recorded raw).

use hrc_msgs::keys::Key;
use hrc_msgs::{Sample, SampleError};

/// Why a sample has no JSON mirror.
pub type MirrorError = SampleError;

/// The JSON of the message `payload` holds on `key`.
pub fn to_json(key: &Key, payload: &[u8]) -> Result<String, MirrorError> {
    Ok(Sample::decode(key.clone(), payload)?.to_json())
}
