//! The cell's clock. By default it is wall time: seconds since the UNIX epoch, so services on one host,
//! or on hosts whose clocks are synchronised (NTP, PTP), agree on stamps, command expiry and staleness.
//! For tests and demos every
//! service can follow one accelerated simulation clock instead (like ROS's `use_sim_time`): a
//! [`ClockSource`] publishes [`ClockTick`]s on `hrc/{cell}/clock` with `time = rate × wall elapsed`, and
//! each follower takes the latest tick as now. Timers (`sleep_until`) then run in cell time, so a
//! trial at rate 10 takes a tenth of its simulated length.

use crate::error::NodeError;
use crate::wire::{Depth, Publisher, Qos, Rejects, Subscriber};
use hrc_msgs::msg::ClockTick;
use hrc_msgs::{Envelope, Keys};
use std::sync::Arc;
use std::time::{Duration, SystemTime};
use tokio::sync::watch;

#[derive(Clone, Debug)]
pub enum Clock {
    /// The system's real-time clock.
    Wall,
    Sim {
        /// The latest tick: cell time and rate.
        rx: watch::Receiver<(f64, f64)>,
    },
}

impl Clock {
    pub fn wall() -> Self {
        Clock::Wall
    }

    /// Follow the simulation clock of the cell; ticks that fail to decode are counted in `rejects`.
    pub async fn follow(
        session: &zenoh::Session,
        keys: &Keys,
        rejects: Arc<Rejects>,
    ) -> Result<Self, NodeError> {
        let (tx, rx) = watch::channel((0.0, 1.0));
        let sub: Subscriber<Envelope<ClockTick>> =
            Subscriber::declare(session, keys.clock(), Depth::Latest).await?;
        tokio::spawn(async move {
            while let Some(received) = sub.recv().await {
                // Time never runs backwards for a follower, even if a restarted source starts at 0.
                if let Some(env) = received.accept(&rejects) {
                    tx.send_if_modified(|(t, rate)| {
                        let newer = env.body.time > *t;
                        if newer {
                            *t = env.body.time;
                            *rate = env.body.rate;
                        }
                        newer
                    });
                }
                if tx.is_closed() {
                    break;
                }
            }
        });
        Ok(Clock::Sim { rx })
    }

    /// Cell time, seconds.
    pub fn now(&self) -> f64 {
        match self {
            Clock::Wall => unix_now(),
            Clock::Sim { rx } => rx.borrow().0,
        }
    }

    /// Cell seconds per wall second: 1 on the wall clock, the latest tick's rate on a simulation's.
    pub fn rate(&self) -> f64 {
        match self {
            Clock::Wall => 1.0,
            Clock::Sim { rx } => rx.borrow().1,
        }
    }

    /// Wait until cell time reaches `t`.
    pub async fn sleep_until(&mut self, t: f64) {
        match self {
            Clock::Wall => {
                let left = t - unix_now();
                if left > 0.0 {
                    tokio::time::sleep(Duration::from_secs_f64(left)).await
                }
            }
            Clock::Sim { rx } => {
                // A dropped source freezes time: waiting forever is right, the service is idle.
                let _ = rx.wait_for(|(now, _)| *now >= t).await;
            }
        }
    }
}

/// Seconds since the UNIX epoch (0 on a clock set before 1970).
pub fn unix_now() -> f64 {
    SystemTime::now()
        .duration_since(SystemTime::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

/// The cadence of a control loop in cell time: the time of the next tick, and what to do after one.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ticker {
    next: f64,
    period: f64,
}

impl Ticker {
    /// Ticks every `period` seconds, the first at `first`.
    pub fn new(first: f64, period: f64) -> Self {
        Self {
            next: first,
            period,
        }
    }

    /// Cell time of the next tick.
    pub fn due(&self) -> f64 {
        self.next
    }

    pub fn period(&self) -> f64 {
        self.period
    }

    /// The tick at [`Self::due`] ran and it is now `now`: move to the next. After a stall of more than
    /// ten periods (a suspended process, a slow machine) skip ahead instead of replaying missed ticks.
    pub fn advance(&mut self, now: f64) {
        self.next += self.period;
        if self.next < now - 10.0 * self.period {
            self.next = now + self.period;
        }
    }
}

/// Publishes the simulation clock: `rate` cell seconds per wall second, a tick every `period`.
pub struct ClockSource {
    publisher: Publisher<ClockTick>,
    rate: f64,
    period: Duration,
}

impl ClockSource {
    pub async fn new(
        session: &zenoh::Session,
        keys: &Keys,
        rate: f64,
        period: Duration,
    ) -> Result<Self, NodeError> {
        Ok(Self {
            publisher: Publisher::declare(session, keys.clock(), Qos::Latest).await?,
            rate,
            period,
        })
    }

    /// Tick until `stop` resolves.
    pub async fn run(
        mut self,
        stop: impl std::future::Future<Output = ()>,
    ) -> Result<(), NodeError> {
        let start = std::time::Instant::now();
        let mut interval = tokio::time::interval(self.period);
        interval.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
        tokio::pin!(stop);
        loop {
            tokio::select! {
                _ = &mut stop => return Ok(()),
                _ = interval.tick() => {
                    let time = start.elapsed().as_secs_f64() * self.rate;
                    self.publisher.put(time, ClockTick { time, rate: self.rate }).await?;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticker_keeps_its_cadence_and_skips_after_a_stall() {
        let mut t = Ticker::new(1.0, 0.01);
        t.advance(1.0);
        assert!((t.due() - 1.01).abs() < 1e-12);
        // Five periods late: catch up tick by tick.
        t.advance(1.06);
        assert!((t.due() - 1.02).abs() < 1e-12);
        // A second late: skip ahead rather than replay a hundred ticks.
        t.advance(2.0);
        assert!((t.due() - 2.01).abs() < 1e-12);
    }
}
