//! # hrc-msgs: what travels on the bus
//!
//! | module | what it holds |
//! |---|---|
//! | [`ids`] | validated ids (cell, human, arm, instance) and the service names |
//! | [`dataflow`] | the one table of which topics each role on the bus takes, puts and answers |
//! | [`keys`] | every key expression, built here and nowhere else, and parsed back |
//! | [`presence`] | one rule for a person's presence, with its bounds, for every node |
//! | [`msg`] | the message types |
//! | [`codec`] | the one codec: postcard in a versioned envelope; JSON for query replies |
//! | [`sample`] | the one table from a key to the message its samples carry |
//! | [`tap`] | where a simulated cell's messages go instead of a session |
//!
//! Wire format, version 6: two bytes `[WIRE_VERSION, kind]`, then postcard of
//! `{seq: u64 (varint), stamp: f64, body}`. Trailing bytes are an error. Each message kind has its own
//! zenoh Encoding string (`application/x-hrc-<kind>;v6`) so other tools know what a sample holds.
//! The bytes of every message are pinned by a golden vector in `codec`'s tests.

pub mod codec;
pub mod dataflow;
pub mod ids;
pub mod keys;
pub mod msg;
pub mod presence;
pub mod sample;
pub mod tap;

pub use codec::{DecodeError, Envelope, WIRE_VERSION, decode, encode, to_json};
pub use ids::{ArmId, CellId, GoalId, GoalIds, HumanId, IdError, InstanceId, Service};
pub use keys::Keys;
pub use sample::{Sample, SampleError};
