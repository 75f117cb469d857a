//! Typed publishing and decoding: the only place services touch payload bytes.

use crate::error::NodeError;
use hrc_msgs::codec::{DecodeError, Envelope};
use hrc_msgs::dataflow::Access;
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

/// What publishers and subscribers are declared on: a service's [`Node`](crate::Node), which may
/// declare only what its row of the dataflow table names, or a bare session (a tool, a test), which
/// may declare anything the router lets it.
pub trait Bus {
    fn session(&self) -> &zenoh::Session;
    /// Whether this may `access` `key`; the error says why not.
    fn may(&self, access: Access, key: &str) -> Result<(), NodeError>;
}

impl Bus for zenoh::Session {
    fn session(&self) -> &zenoh::Session {
        self
    }
    fn may(&self, _: Access, _: &str) -> Result<(), NodeError> {
        Ok(())
    }
}

/// A publisher of one message type on one key, numbering its messages.
pub struct Publisher<M> {
    inner: zenoh::pubsub::Publisher<'static>,
    seq: u64,
    _m: PhantomData<fn(M)>,
}

impl<M: Message> Publisher<M> {
    pub async fn declare(bus: &impl Bus, key: String, qos: Qos) -> Result<Self, NodeError> {
        bus.may(Access::Put, &key)?;
        let (cc, prio, express) = qos.zenoh();
        let inner = bus
            .session()
            .declare_publisher(key.clone())
            .encoding(Encoding::from(M::ENCODING))
            .congestion_control(cc)
            .priority(prio)
            .express(express)
            .await
            .map_err(NodeError::zenoh("declare a publisher on", &key))?;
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
        })?;
        self.put_bytes(bytes).await?;
        Ok(self.seq)
    }

    /// Publish an envelope whose sequence number the caller chose (e.g. a belief carries the seq of
    /// the hand sample it came from).
    pub async fn put_envelope(&mut self, env: &Envelope<M>) -> Result<(), NodeError> {
        self.seq = env.seq;
        self.put_bytes(hrc_msgs::encode(env)?).await
    }

    async fn put_bytes(&self, bytes: Vec<u8>) -> Result<(), NodeError> {
        let key = self.inner.key_expr().as_str();
        self.inner
            .put(bytes)
            .await
            .map_err(NodeError::zenoh("put on", key))
    }

    pub fn key(&self) -> &str {
        self.inner.key_expr().as_str()
    }
}

/// Decode a sample's payload as `M`.
pub fn decode<M: Message>(sample: &Sample) -> Result<Envelope<M>, DecodeError> {
    hrc_msgs::decode(&sample.payload().to_bytes())
}

/// What a [`Subscriber`] can turn a sample into: any bus message in its envelope, or an outside
/// format (a tracker's JSON).
pub trait Incoming: Sized {
    type Error: Display;
    fn from_sample(sample: &Sample) -> Result<Self, Self::Error>;
}

impl<M: Message> Incoming for Envelope<M> {
    type Error = DecodeError;
    fn from_sample(sample: &Sample) -> Result<Self, DecodeError> {
        decode(sample)
    }
}

impl Incoming for hrc_msgs::msg::TrackerJson {
    type Error = hrc_msgs::msg::TrackerJsonError;
    fn from_sample(sample: &Sample) -> Result<Self, Self::Error> {
        Self::parse(&sample.payload().to_bytes())
    }
}

impl Incoming for hrc_msgs::msg::TaskInputJson {
    type Error = hrc_msgs::msg::TaskInputError;
    fn from_sample(sample: &Sample) -> Result<Self, Self::Error> {
        Self::parse(&sample.payload().to_bytes())
    }
}

/// How much a [`Subscriber`] keeps while its service is busy.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Depth {
    /// Every sample, in order: streams where each one counts (hands, events, commands).
    All,
    /// Only the newest: state where a newer sample replaces an older one (robot state, goal sets).
    Latest,
}

/// A subscriber of one kind of message on one key expression.
pub struct Subscriber<T> {
    inner: Handler,
    _t: PhantomData<fn() -> T>,
}

enum Handler {
    All(zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<Sample>>),
    Latest(zenoh::pubsub::Subscriber<zenoh::handlers::RingChannelHandler<Sample>>),
}

/// One sample from a [`Subscriber`]: the message, or why the bytes are not one.
pub struct Received<T: Incoming> {
    pub sample: Sample,
    pub msg: Result<T, T::Error>,
}

impl<T: Incoming> Received<T> {
    /// The key the sample came on.
    pub fn key(&self) -> &str {
        self.sample.key_expr().as_str()
    }

    /// The message; a sample that is not one is counted in `rejects` (and logged, rate-limited).
    pub fn accept(self, rejects: &Rejects) -> Option<T> {
        match self.msg {
            Ok(m) => Some(m),
            Err(e) => {
                rejects.reject(self.sample.key_expr().as_str(), e);
                None
            }
        }
    }
}

impl<T: Incoming> Subscriber<T> {
    pub async fn declare(bus: &impl Bus, key: String, depth: Depth) -> Result<Self, NodeError> {
        bus.may(Access::Take, &key)?;
        let builder = bus.session().declare_subscriber(key.clone());
        let inner = match depth {
            Depth::All => Handler::All(builder.await.map_err(NodeError::zenoh("subscribe", &key))?),
            Depth::Latest => Handler::Latest(
                builder
                    .with(zenoh::handlers::RingChannel::new(1))
                    .await
                    .map_err(NodeError::zenoh("subscribe", &key))?,
            ),
        };
        Ok(Self {
            inner,
            _t: PhantomData,
        })
    }

    /// The next sample, decoded; `None` once the session has closed.
    pub async fn recv(&self) -> Option<Received<T>> {
        let sample = match &self.inner {
            Handler::All(s) => s.recv_async().await.ok()?,
            Handler::Latest(s) => s.recv_async().await.ok()?,
        };
        let msg = T::from_sample(&sample);
        Some(Received { sample, msg })
    }

    /// A sample that has already arrived, if any (what is left to handle on stop).
    pub fn try_recv(&self) -> Option<Received<T>> {
        let sample = match &self.inner {
            Handler::All(s) => s.try_recv().ok()??,
            Handler::Latest(s) => s.try_recv().ok()??,
        };
        let msg = T::from_sample(&sample);
        Some(Received { sample, msg })
    }
}

/// Several subscriptions feeding one FIFO queue, in the order their samples arrived: a service
/// whose result depends on the order of different keys' samples (intent: a goal done, then a hand)
/// handles them exactly in arrival order, so a recording replayed into it gives the same output.
/// Separate queues polled by a biased `select!` would order them by readiness instead.
///
/// Bounded like zenoh's own FIFO handler: when it is full, delivery waits for the service.
pub struct Inbox<I> {
    tx: flume::Sender<I>,
    rx: flume::Receiver<I>,
    subscribers: Vec<zenoh::pubsub::Subscriber<()>>,
}

impl<I: Send + 'static> Inbox<I> {
    /// An inbox holding at most `capacity` inputs.
    pub fn new(capacity: usize) -> Self {
        let (tx, rx) = flume::bounded(capacity);
        Self {
            tx,
            rx,
            subscribers: vec![],
        }
    }

    /// Subscribe to `key`, decoding each sample as a `T` and queueing it as `wrap` makes it.
    pub async fn subscribe<T: Incoming + 'static>(
        &mut self,
        bus: &impl Bus,
        key: String,
        wrap: fn(Received<T>) -> I,
    ) -> Result<(), NodeError> {
        bus.may(Access::Take, &key)?;
        let tx = self.tx.clone();
        let sub = bus
            .session()
            .declare_subscriber(key.clone())
            .callback(move |sample: Sample| {
                let msg = T::from_sample(&sample);
                // Only fails once the inbox is gone, and then nobody wants the sample.
                let _ = tx.send(wrap(Received { sample, msg }));
            })
            .await
            .map_err(NodeError::zenoh("subscribe", &key))?;
        self.subscribers.push(sub);
        Ok(())
    }

    /// The next input, in arrival order.
    pub async fn recv(&self) -> Option<I> {
        self.rx.recv_async().await.ok()
    }
}

/// The newest sample of every key under one key expression (a belief per person): a newer sample
/// of a key replaces the one not yet taken, and [`Self::recv`] takes them all at once. Bounded by
/// the number of keys it holds; a sample of a key past `max_keys` is refused, counted and logged
/// (once a second), and a key once seen keeps its slot. A service that handles a batch in one go
/// (the planner plans once on every person's newest belief) can never fall behind a stream: what
/// it had no time for was replaced, and counted. Newest means last to arrive: with one publisher
/// per key, as zenoh delivers a publisher's samples in order, that is the newest one sent.
pub struct LatestPerKey<T> {
    slots: std::sync::Arc<Mutex<Slots>>,
    ready: flume::Receiver<()>,
    _subscriber: zenoh::pubsub::Subscriber<()>,
    _t: PhantomData<fn() -> T>,
}

#[derive(Default)]
struct Slots {
    newest: std::collections::BTreeMap<String, Option<Sample>>,
    replaced: u64,
    refused: u64,
}

impl<T: Incoming> LatestPerKey<T> {
    pub async fn declare(bus: &impl Bus, key: String, max_keys: usize) -> Result<Self, NodeError> {
        bus.may(Access::Take, &key)?;
        let session = bus.session();
        let slots = std::sync::Arc::new(Mutex::new(Slots::default()));
        // A doorbell: one pending ring is enough, whatever arrived since.
        let (ring, ready) = flume::bounded(1);
        let shared = slots.clone();
        let refusals = Rejects::new("sample of a new key");
        let subscriber = session
            .declare_subscriber(key.clone())
            .callback(move |sample: Sample| {
                let mut guard = shared.lock().unwrap_or_else(|e| e.into_inner());
                let slots = &mut *guard;
                let key = sample.key_expr().as_str();
                if let Some(slot) = slots.newest.get_mut(key) {
                    if slot.replace(sample).is_some() {
                        slots.replaced += 1;
                    }
                } else if slots.newest.len() < max_keys {
                    slots.newest.insert(key.to_owned(), Some(sample));
                } else {
                    slots.refused += 1;
                    drop(guard);
                    refusals.reject(key, format_args!("more than {max_keys} keys"));
                    return;
                }
                drop(guard);
                let _ = ring.try_send(());
            })
            .await
            .map_err(NodeError::zenoh("subscribe", &key))?;
        Ok(Self {
            slots,
            ready,
            _subscriber: subscriber,
            _t: PhantomData,
        })
    }

    /// Wait for at least one new sample, then move every key's newest into `out` (in key order),
    /// decoded; false once the session has closed.
    pub async fn recv(&self, out: &mut Vec<Received<T>>) -> bool {
        out.clear();
        while out.is_empty() {
            if self.ready.recv_async().await.is_err() {
                return false;
            }
            let taken: Vec<Sample> = {
                let mut slots = self.slots.lock().unwrap_or_else(|e| e.into_inner());
                slots.newest.values_mut().filter_map(Option::take).collect()
            };
            out.extend(taken.into_iter().map(|sample| Received {
                msg: T::from_sample(&sample),
                sample,
            }));
        }
        true
    }

    /// Free the slot of `key` (a person who has gone): a sample of it later takes a new one.
    pub fn forget(&self, key: &str) {
        self.slots
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .newest
            .remove(key);
    }

    /// Samples replaced by a newer one of their key before they were taken.
    pub fn replaced(&self) -> u64 {
        self.slots
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .replaced
    }

    /// Samples of keys past `max_keys`, refused.
    pub fn refused(&self) -> u64 {
        self.slots.lock().unwrap_or_else(|e| e.into_inner()).refused
    }
}

/// One publisher per key, declared the first time it is needed: a belief or a hand per person, for
/// people who appear while the service runs.
pub struct PerKey<K, M> {
    qos: Qos,
    publishers: std::collections::BTreeMap<K, Publisher<M>>,
}

impl<K: Ord + Clone, M: Message> PerKey<K, M> {
    pub fn new(qos: Qos) -> Self {
        Self {
            qos,
            publishers: std::collections::BTreeMap::new(),
        }
    }

    /// The publisher of `id`, declaring it on `key(id)` if it is new.
    pub async fn get(
        &mut self,
        bus: &impl Bus,
        id: &K,
        key: impl FnOnce(&K) -> String,
    ) -> Result<&mut Publisher<M>, NodeError> {
        if !self.publishers.contains_key(id) {
            let p = Publisher::declare(bus, key(id), self.qos).await?;
            self.publishers.insert(id.clone(), p);
        }
        // Inserted just above if it was missing.
        self.publishers
            .get_mut(id)
            .ok_or(NodeError::Missing("a publisher declared a moment ago"))
    }

    /// Undeclare the publisher of `id` (someone who has gone); a later `get` declares it again.
    pub fn remove(&mut self, id: &K) -> bool {
        self.publishers.remove(id).is_some()
    }

    /// How many publishers are declared.
    pub fn len(&self) -> usize {
        self.publishers.len()
    }

    pub fn is_empty(&self) -> bool {
        self.publishers.is_empty()
    }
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

    /// A consumer that does not keep up gets the newest sample of each key and a count of the rest.
    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn latest_per_key_keeps_the_newest_of_each_key_and_counts_the_rest() {
        let mut config = zenoh::Config::default();
        for (key, value) in [
            ("scouting/multicast/enabled", "false"),
            ("listen/endpoints", "[]"),
        ] {
            config.insert_json5(key, value).unwrap();
        }
        let session = zenoh::open(config).await.unwrap();
        let latest: LatestPerKey<Envelope<hrc_msgs::msg::ClockTick>> =
            LatestPerKey::declare(&session, "t/*".into(), 2)
                .await
                .unwrap();
        let tick = |seq: u64| {
            hrc_msgs::encode(&Envelope {
                seq,
                stamp: seq as f64,
                body: hrc_msgs::msg::ClockTick {
                    time: seq as f64,
                    rate: 1.0,
                },
            })
            .unwrap()
        };
        for seq in 1..=100 {
            session.put("t/a", tick(seq)).await.unwrap();
            if seq <= 50 {
                session.put("t/b", tick(seq)).await.unwrap();
            }
        }
        session.put("t/c", tick(1)).await.unwrap();
        let mut out = vec![];
        assert!(latest.recv(&mut out).await);
        let got: Vec<(String, u64)> = out
            .iter()
            .map(|r| (r.key().to_owned(), r.msg.as_ref().unwrap().seq))
            .collect();
        assert_eq!(got, [("t/a".to_owned(), 100), ("t/b".to_owned(), 50)]);
        assert_eq!((latest.replaced(), latest.refused()), (148, 1));
        // Taken: the next recv waits for something new.
        session.put("t/b", tick(51)).await.unwrap();
        assert!(latest.recv(&mut out).await);
        assert_eq!(out.len(), 1);
        session.close().await.unwrap();
    }

    #[test]
    fn rejects_count_everything_and_log_sparingly() {
        let r = Rejects::new("hand sample");
        for i in 0..1000 {
            r.reject("hrc/c/human/h/hand", format!("bad {i}"));
        }
        assert_eq!(r.count(), 1000);
    }
}
