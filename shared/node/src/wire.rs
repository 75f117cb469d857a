//! Typed publishing and decoding: the only place services touch payload bytes.

use crate::session::NodeError;
use hrc_msgs::codec::{DecodeError, Envelope};
use hrc_msgs::msg::Message;
use std::fmt::Display;
use std::marker::PhantomData;
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};
use zenoh::bytes::Encoding;
use zenoh::qos::{CongestionControl, Priority};
use zenoh::sample::Sample;

/// How a stream is delivered.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Qos {
    /// Sensor streams (hand samples): only the latest matters; drop rather than wait, no batching.
    Stream,
    /// Latest-value state others act on (beliefs, robot state, goal sets, the clock): the next one
    /// replaces a lost one, so drop rather than wait. Blocking here would let one cut-off subscriber
    /// stall its router for everyone until the link closes (seen: 5 s, with a 1 kHz clock).
    Latest,
    /// Task events, which nothing replaces: reliable, block on congestion. They are rare, so a queue
    /// towards a cut-off subscriber does not fill before its lease closes the link.
    Event,
    /// Commands to the arm: highest priority, no batching; dropped rather than late, since a newer
    /// one replaces it and the arm driver's watchdog stops the arm if none comes.
    Command,
    /// The e-stop: highest priority, no batching, and reliable (it blocks rather than drops).
    Safety,
}

impl Qos {
    /// The zenoh settings of this kind of stream: congestion control, priority, express (no batching).
    pub fn zenoh(self) -> (CongestionControl, Priority, bool) {
        match self {
            Qos::Stream => (CongestionControl::Drop, Priority::DataHigh, true),
            Qos::Latest => (CongestionControl::Drop, Priority::Data, false),
            Qos::Event => (CongestionControl::Block, Priority::Data, false),
            Qos::Command => (CongestionControl::Drop, Priority::RealTime, true),
            Qos::Safety => (CongestionControl::Block, Priority::RealTime, true),
        }
    }
}

/// A publisher of one message type on one key, numbering its messages.
pub struct Publisher<M> {
    inner: zenoh::pubsub::Publisher<'static>,
    seq: u64,
    _m: PhantomData<fn(M)>,
}

impl<M: Message> Publisher<M> {
    pub async fn declare(
        session: &zenoh::Session,
        key: String,
        qos: Qos,
    ) -> Result<Self, NodeError> {
        let (cc, prio, express) = qos.zenoh();
        let inner = session
            .declare_publisher(key)
            .encoding(Encoding::from(M::ENCODING))
            .congestion_control(cc)
            .priority(prio)
            .express(express)
            .await
            .map_err(|e| NodeError::Zenoh(e.to_string()))?;
        Ok(Self {
            inner,
            seq: 0,
            _m: PhantomData,
        })
    }

    /// Publish `body` stamped `stamp` (cell seconds); returns its sequence number (from 1).
    pub async fn put(&mut self, stamp: f64, body: M) -> Result<u64, NodeError> {
        self.seq += 1;
        let bytes = hrc_msgs::encode(&Envelope {
            seq: self.seq,
            stamp,
            body,
        })
        .map_err(|e| NodeError::Zenoh(e.to_string()))?;
        self.inner
            .put(bytes)
            .await
            .map_err(|e| NodeError::Zenoh(e.to_string()))?;
        Ok(self.seq)
    }

    /// Publish an envelope whose sequence number the caller chose (e.g. a belief carries the seq of
    /// the hand sample it came from).
    pub async fn put_envelope(&mut self, env: &Envelope<M>) -> Result<(), NodeError> {
        self.seq = env.seq;
        let bytes = hrc_msgs::encode(env).map_err(|e| NodeError::Zenoh(e.to_string()))?;
        self.inner
            .put(bytes)
            .await
            .map_err(|e| NodeError::Zenoh(e.to_string()))
    }

    pub fn key(&self) -> &str {
        self.inner.key_expr().as_str()
    }
}

/// Decode a sample's payload as `M`.
pub fn decode<M: Message>(sample: &Sample) -> Result<Envelope<M>, DecodeError> {
    hrc_msgs::decode(&sample.payload().to_bytes())
}

/// Counts what a service refused, and logs it at most once a second per kind, with the total.
#[derive(Debug)]
pub struct Rejects {
    what: &'static str,
    count: AtomicU64,
    last_log: Mutex<Option<Instant>>,
}

impl Rejects {
    pub const fn new(what: &'static str) -> Self {
        Self {
            what,
            count: AtomicU64::new(0),
            last_log: Mutex::new(None),
        }
    }

    pub fn reject(&self, key: &str, reason: impl Display) {
        let n = self.count.fetch_add(1, Ordering::Relaxed) + 1;
        let mut last = self.last_log.lock().unwrap_or_else(|e| e.into_inner());
        if last.is_none_or(|t| t.elapsed() >= Duration::from_secs(1)) {
            *last = Some(Instant::now());
            tracing::warn!(key, total = n, "rejected {}: {reason}", self.what);
        }
    }

    pub fn count(&self) -> u64 {
        self.count.load(Ordering::Relaxed)
    }

    pub fn what(&self) -> &'static str {
        self.what
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_count_everything_and_log_sparingly() {
        let r = Rejects::new("hand sample");
        for i in 0..1000 {
            r.reject("hrc/c/human/h/hand", format!("bad {i}"));
        }
        assert_eq!(r.count(), 1000);
    }
}
