//! The future-stamp horizon: what a service refuses as stamped ahead of the cell's clock.

use crate::clock::Clock;
use crate::wire::{Received, Rejects};
use hrc_msgs::Envelope;
use hrc_msgs::msg::Message;

/// Refuses samples stamped further ahead of the cell's clock than a tolerance, and counts them: a
/// sample from the future would pass every "newer than" and "fresh" check, so one such belief
/// would make the planner refuse every real one after it, and one such hand would keep a gone
/// hand fresh. The tolerance is wall seconds, scaled by the simulation clock's rate.
#[derive(Debug)]
pub struct Horizon {
    tolerance: f64,
    refused: Rejects,
}

impl Horizon {
    /// The default tolerance, s: clocks synchronised by NTP on one network agree far better.
    pub const DEFAULT_TOLERANCE: f64 = 0.05;

    pub fn new(tolerance: f64) -> Self {
        Self {
            tolerance,
            refused: Rejects::new("sample stamped ahead of the cell's clock"),
        }
    }

    /// The latest stamp admitted now: the clock's time plus the tolerance at its rate.
    pub fn latest(&self, clock: &Clock) -> f64 {
        clock.now() + self.tolerance * clock.rate()
    }

    /// Whether `stamp`, of a sample on `key`, is no further ahead of `clock` than the tolerance;
    /// a refusal is counted and logged.
    pub fn admits(&self, key: &str, stamp: f64, clock: &Clock) -> bool {
        let latest = self.latest(clock);
        // NaN never reaches here (the codec refuses it), but is refused too.
        if stamp <= latest {
            return true;
        }
        self.refused.reject(
            key,
            format_args!(
                "stamped {:.3} s ahead of the cell's clock (tolerance {:.3} s)",
                stamp - clock.now(),
                self.tolerance * clock.rate()
            ),
        );
        false
    }

    /// [`Received::accept`] and [`Self::admits`] in one.
    pub fn accept<M: Message>(
        &self,
        received: Received<Envelope<M>>,
        rejects: &Rejects,
        clock: &Clock,
    ) -> Option<Envelope<M>> {
        if let Ok(env) = &received.msg
            && !self.admits(received.key(), env.stamp, clock)
        {
            return None;
        }
        received.accept(rejects)
    }

    /// Samples refused as stamped ahead.
    pub fn refused(&self) -> u64 {
        self.refused.count()
    }

    pub fn tolerance(&self) -> f64 {
        self.tolerance
    }
}
