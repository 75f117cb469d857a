//! Where a simulated cell's messages go instead of a zenoh session: the same keys and envelopes the
//! deployed services publish, handed to a [`Tap`] (a recorder, a test). The simulator drives one; a
//! recorder implements one; neither needs the other's crate.

use crate::Envelope;
use crate::msg::Message;

/// Where a trial's messages go. Stamps are the trial's time, s.
pub trait Tap {
    /// Whether anything listens: a trial builds no message for a tap that does not.
    const ON: bool = true;
    fn put<M: Message>(&mut self, key: &str, env: Envelope<M>);
}

/// No tap.
pub struct NoTap;

impl Tap for NoTap {
    const ON: bool = false;
    fn put<M: Message>(&mut self, _: &str, _: Envelope<M>) {}
}
