//! rmw_zenoh's conventions, as its Jazzy (0.2.4 and later), Kilted and Rolling releases put them on
//! the wire (<https://github.com/ros2/rmw_zenoh/blob/rolling/docs/design.md>, and
//! `rmw_zenoh_cpp/src/detail/liveliness_utils.cpp` and `attachment_helpers.cpp` for the bytes):
//!
//! - a topic's key is `<domain>/<topic without its leading />/<pkg>::msg::dds_::<Type>_/RIHS01_<hash>`;
//! - every sample carries a 33-byte attachment: sequence number (i64 LE, from 1 per publisher),
//!   source timestamp (i64 LE, ns since the UNIX epoch), `0x10` (the length of what follows), and
//!   the publisher's GID; a subscriber of rmw_zenoh drops a sample without one, and reads these
//!   fields from the start of a longer one, ignoring what follows (so do we: a later release may
//!   append fields);
//! - each node, publisher and subscription holds a liveliness token,
//!   `@ros2_lv/<domain>/<zid>/<node id>/<entity id>/<NN|MP|MS>/<enclave>/<namespace>/<node>` and, for
//!   publishers and subscriptions, `/<topic>/<type>/<hash>/<qos>`, with every `/` inside a name
//!   written `%`; graph tools (`ros2 node list`, `ros2 topic list`) read these;
//! - a GID is the XXH3-128 of the entity's token, low 64 bits first, little-endian.
//!
//! The pure part (keys, tokens, attachments, the per-publisher order check) is here with no I/O;
//! [`RosNode`] declares them on a zenoh session.

use crate::msgs::{self, CdrError, RosMessage};
use std::collections::HashMap;
use std::marker::PhantomData;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use thiserror::Error;
use zenoh::Wait as _;

/// The QoS every entity of ours declares: reliable, volatile, keep last 10, default times (rclcpp's
/// `QoS(10)`), in rmw_zenoh's compact form, where a field at rmw_zenoh's default is left empty.
pub const QOS_DEFAULT_10: &str = "::,10:,:,:,,";

/// A name inside a token: every `/` as `%` (the root namespace `/` is `%`).
pub fn mangle(name: &str) -> String {
    name.replace('/', "%")
}

/// The key of `topic` (fully qualified, `/like/this`) of type `M` in `domain`.
pub fn topic_key<M: RosMessage>(domain: u32, topic: &str) -> String {
    format!(
        "{domain}/{}/{}/{}",
        topic.trim_matches('/'),
        msgs::dds_name(M::NAME),
        M::HASH
    )
}

/// What kind of entity a token is for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EntityKind {
    Node,
    Publisher,
    Subscription,
}

impl EntityKind {
    fn code(self) -> &'static str {
        match self {
            EntityKind::Node => "NN",
            EntityKind::Publisher => "MP",
            EntityKind::Subscription => "MS",
        }
    }
}

/// Who a node is, for its tokens.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct NodeName {
    pub domain: u32,
    /// The zenoh session's id, as zenoh prints it.
    pub zid: String,
    pub id: u64,
    /// `/` for the root.
    pub namespace: String,
    pub name: String,
}

impl NodeName {
    /// The liveliness token of the node itself.
    pub fn node_token(&self) -> String {
        self.prefix(self.id, EntityKind::Node)
    }

    /// The token of publisher or subscription `entity` on `topic` of type `M`.
    pub fn entity_token<M: RosMessage>(
        &self,
        entity: u64,
        kind: EntityKind,
        topic: &str,
    ) -> String {
        format!(
            "{}/{}/{}/{}/{QOS_DEFAULT_10}",
            self.prefix(entity, kind),
            mangle(topic),
            mangle(&msgs::dds_name(M::NAME)),
            M::HASH
        )
    }

    fn prefix(&self, entity: u64, kind: EntityKind) -> String {
        let ns = if self.namespace.is_empty() {
            "/"
        } else {
            &self.namespace
        };
        format!(
            "@ros2_lv/{}/{}/{}/{entity}/{}/%/{}/{}",
            self.domain,
            self.zid,
            self.id,
            kind.code(),
            mangle(ns),
            self.name
        )
    }
}

/// The GID of the entity that holds `token`.
pub fn gid(token: &str) -> [u8; 16] {
    xxhash_rust::xxh3::xxh3_128(token.as_bytes()).to_le_bytes()
}

/// The attachment of one sample.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Attachment {
    pub seq: i64,
    /// ns since the UNIX epoch, when the publisher sent it.
    pub source_timestamp: i64,
    pub gid: [u8; 16],
}

pub const ATTACHMENT_LEN: usize = 33;

impl Attachment {
    pub fn to_bytes(&self) -> [u8; ATTACHMENT_LEN] {
        let mut b = [0u8; ATTACHMENT_LEN];
        b[..8].copy_from_slice(&self.seq.to_le_bytes());
        b[8..16].copy_from_slice(&self.source_timestamp.to_le_bytes());
        b[16] = 16;
        b[17..].copy_from_slice(&self.gid);
        b
    }

    /// The fields at the start of `b`; bytes after them are ignored, as rmw_zenoh does.
    pub fn parse(b: &[u8]) -> Result<Self, Reject> {
        if b.len() < ATTACHMENT_LEN || b[16] != 16 {
            return Err(Reject::Attachment(b.len()));
        }
        let i64_at = |i: usize| i64::from_le_bytes(b[i..i + 8].try_into().expect("8 bytes"));
        Ok(Self {
            seq: i64_at(0),
            source_timestamp: i64_at(8),
            gid: b[17..ATTACHMENT_LEN].try_into().expect("16 bytes"),
        })
    }
}

/// Why a sample on a ROS 2 key was not taken.
#[derive(Debug, Error)]
pub enum Reject {
    #[error("no attachment (rmw_zenoh sends one with every sample)")]
    NoAttachment,
    #[error("attachment of {0} bytes is not rmw_zenoh's (at least 33: sequence, timestamp, GID)")]
    Attachment(usize),
    #[error("sequence number {seq} after {last} from the same publisher: out of order or repeated")]
    OutOfOrder { seq: i64, last: i64 },
    #[error("type {got:?} on a {want} topic")]
    Type { got: String, want: String },
    #[error("type hash {got} is not {want}'s ({expected}): another version of the type")]
    Hash {
        got: String,
        want: &'static str,
        expected: &'static str,
    },
    #[error("not a key of this topic")]
    Key,
    #[error(transparent)]
    Cdr(#[from] CdrError),
}

/// The last sequence number of each publisher a subscription heard: samples must come in order.
#[derive(Debug, Default)]
pub struct Order {
    last: HashMap<[u8; 16], i64>,
}

/// Publishers remembered per subscription; past this the oldest entries are forgotten at random
/// (a flood of made-up GIDs must not grow memory).
const ORDER_MAX: usize = 1024;

impl Order {
    /// Check `a` against what came before from its publisher, and remember it if it is newer.
    pub fn check(&mut self, a: &Attachment) -> Result<(), Reject> {
        match self.last.get_mut(&a.gid) {
            Some(last) if a.seq <= *last => Err(Reject::OutOfOrder {
                seq: a.seq,
                last: *last,
            }),
            Some(last) => {
                *last = a.seq;
                Ok(())
            }
            None => {
                if self.last.len() >= ORDER_MAX {
                    self.last.clear();
                }
                self.last.insert(a.gid, a.seq);
                Ok(())
            }
        }
    }
}

/// A sample of a subscription as it arrived: its key, bytes and attachment, to be judged by
/// [`accept`] on the subscriber's side of the queue.
#[derive(Debug)]
pub struct RawSample {
    pub key: String,
    pub payload: Vec<u8>,
    pub attachment: Option<Vec<u8>>,
}

/// Judge one sample of a subscription to `M` whose key was `<prefix>/<type>/<hash>`: the type and
/// its hash, the attachment and the publisher's order, then the CDR. The chunks of `key` between
/// `prefix`'s end and the type are returned (a wildcard's match, e.g. the person of a hand topic).
pub fn accept<M: RosMessage>(
    raw: &RawSample,
    order: &mut Order,
) -> Result<(M, Attachment), Reject> {
    let (rest, hash) = raw.key.rsplit_once('/').ok_or(Reject::Key)?;
    let (_, ty) = rest.rsplit_once('/').ok_or(Reject::Key)?;
    let want = msgs::dds_name(M::NAME);
    if ty != want {
        return Err(Reject::Type {
            got: ty.to_owned(),
            want,
        });
    }
    if hash != M::HASH {
        return Err(Reject::Hash {
            got: hash.to_owned(),
            want: M::NAME,
            expected: M::HASH,
        });
    }
    let a = Attachment::parse(raw.attachment.as_deref().ok_or(Reject::NoAttachment)?)?;
    let msg = msgs::decode::<M>(&raw.payload)?;
    // Only a good sample moves the publisher's count on: garbage with a high number must not mask
    // the good ones after it.
    order.check(&a)?;
    Ok((msg, a))
}

/// The topic part of a key `<domain>/<topic>/<type>/<hash>`, `/`-prefixed.
pub fn key_topic(key: &str) -> Option<String> {
    let (_, rest) = key.split_once('/')?;
    let (rest, _) = rest.rsplit_once('/')?;
    let (topic, _) = rest.rsplit_once('/')?;
    Some(format!("/{topic}"))
}

#[derive(Debug, Error)]
#[error("{action} {key}")]
pub struct RmwError {
    action: &'static str,
    key: String,
    #[source]
    source: zenoh::Error,
}

fn zerr(action: &'static str, key: &str) -> impl FnOnce(zenoh::Error) -> RmwError {
    let key = key.to_owned();
    move |source| RmwError {
        action,
        key,
        source,
    }
}

/// A ROS 2 node on a zenoh session: its token, and the entities it declares.
pub struct RosNode {
    session: zenoh::Session,
    name: NodeName,
    next_entity: Arc<AtomicU64>,
    _token: zenoh::liveliness::LivelinessToken,
}

impl RosNode {
    /// Declare node `name` in `namespace` (`/` or empty for the root) on `session`.
    pub async fn declare(
        session: &zenoh::Session,
        domain: u32,
        namespace: &str,
        name: &str,
    ) -> Result<Self, RmwError> {
        let name = NodeName {
            domain,
            zid: session.zid().to_string(),
            id: 0,
            namespace: if namespace.is_empty() {
                "/".into()
            } else {
                namespace.to_owned()
            },
            name: name.to_owned(),
        };
        let token = name.node_token();
        let token_handle = session
            .liveliness()
            .declare_token(&token)
            .await
            .map_err(zerr("declare the node's token", &token))?;
        Ok(Self {
            session: session.clone(),
            name,
            next_entity: Arc::new(AtomicU64::new(1)),
            _token: token_handle,
        })
    }

    pub fn name(&self) -> &NodeName {
        &self.name
    }

    fn entity_id(&self) -> u64 {
        self.next_entity.fetch_add(1, Ordering::Relaxed)
    }

    /// A publisher of `M` on `topic` (fully qualified).
    pub async fn publisher<M: RosMessage>(&self, topic: &str) -> Result<RosPublisher<M>, RmwError> {
        let key = topic_key::<M>(self.name.domain, topic);
        let publisher = self
            .session
            .declare_publisher(key.clone())
            // A slow ROS 2 reader never holds up the cell.
            .congestion_control(zenoh::qos::CongestionControl::Drop)
            .await
            .map_err(zerr("declare a publisher on", &key))?;
        let token = self
            .name
            .entity_token::<M>(self.entity_id(), EntityKind::Publisher, topic);
        let gid = gid(&token);
        let token_handle = self
            .session
            .liveliness()
            .declare_token(&token)
            .await
            .map_err(zerr("declare the publisher's token", &token))?;
        Ok(RosPublisher {
            publisher,
            gid,
            seq: 0,
            _token: token_handle,
            _type: PhantomData,
        })
    }

    /// A subscription to `M` on `topic` (fully qualified; a `*` chunk matches one name, and the
    /// subscription's token is declared only for names without one): the samples of any type hash
    /// land in `queue`, to be judged by [`accept`], so a wrong hash is counted, not silently missed.
    /// What does not fit in `queue` is dropped, and counted in `dropped`.
    pub async fn subscription<M: RosMessage>(
        &self,
        topic: &str,
        queue: flume::Sender<RawSample>,
        dropped: Arc<AtomicU64>,
    ) -> Result<RosSubscription, RmwError> {
        let exact = topic_key::<M>(self.name.domain, topic);
        let (prefix, _) = exact.rsplit_once('/').expect("a key has a hash");
        let any_hash = format!("{prefix}/*");
        let subscriber = self
            .session
            .declare_subscriber(any_hash.clone())
            .callback(move |sample| {
                let raw = RawSample {
                    key: sample.key_expr().as_str().to_owned(),
                    payload: sample.payload().to_bytes().into_owned(),
                    attachment: sample.attachment().map(|a| a.to_bytes().into_owned()),
                };
                if queue.try_send(raw).is_err() {
                    dropped.fetch_add(1, Ordering::Relaxed);
                }
            })
            .await
            .map_err(zerr("subscribe to", &any_hash))?;
        let token = if topic.contains('*') {
            None
        } else {
            Some(self.subscription_token::<M>(topic).await?)
        };
        Ok(RosSubscription {
            _subscriber: subscriber,
            _token: token,
        })
    }

    /// Announce a subscription to `topic` to the graph (for a name a wildcard subscription covers).
    pub async fn subscription_token<M: RosMessage>(
        &self,
        topic: &str,
    ) -> Result<zenoh::liveliness::LivelinessToken, RmwError> {
        let token = self
            .name
            .entity_token::<M>(self.entity_id(), EntityKind::Subscription, topic);
        self.session
            .liveliness()
            .declare_token(&token)
            .await
            .map_err(zerr("declare the subscription's token", &token))
    }
}

/// A publisher of `M`: numbers its samples and attaches what rmw_zenoh expects.
pub struct RosPublisher<M> {
    publisher: zenoh::pubsub::Publisher<'static>,
    gid: [u8; 16],
    seq: i64,
    _token: zenoh::liveliness::LivelinessToken,
    _type: PhantomData<fn(M)>,
}

impl<M: RosMessage> RosPublisher<M> {
    /// Put `msg` (sent at once; dropped, not queued, if the link is congested).
    pub fn put(&mut self, msg: &M) -> Result<(), RmwError> {
        self.seq += 1;
        let attachment = Attachment {
            seq: self.seq,
            source_timestamp: unix_ns(),
            gid: self.gid,
        };
        self.publisher
            .put(msgs::encode(msg))
            .attachment(attachment.to_bytes().to_vec())
            .wait()
            .map_err(zerr("put on", self.publisher.key_expr().as_str()))
    }

    pub fn gid(&self) -> [u8; 16] {
        self.gid
    }
}

/// A subscription: undeclared (subscriber and token) when dropped.
pub struct RosSubscription {
    _subscriber: zenoh::pubsub::Subscriber<()>,
    _token: Option<zenoh::liveliness::LivelinessToken>,
}

fn unix_ns() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as i64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msgs::{JointState, StringMsg};

    /// The vectors of rmw_zenoh's design document (its talker, domain 0), with their GIDs from
    /// python `xxhash`.
    #[test]
    fn tokens_gids_and_attachments_match_rmw_zenoh() {
        let node = NodeName {
            domain: 0,
            zid: "aac3178e146ba6f1fc6e6a4085e77f21".into(),
            id: 0,
            namespace: "/".into(),
            name: "talker".into(),
        };
        assert_eq!(
            node.node_token(),
            "@ros2_lv/0/aac3178e146ba6f1fc6e6a4085e77f21/0/0/NN/%/%/talker"
        );
        let hex = |b: &[u8]| b.iter().map(|x| format!("{x:02x}")).collect::<String>();
        assert_eq!(
            hex(&gid(&node.node_token())),
            "34e0f0eaf0a5e0c897d90e747bb8850d"
        );
        let mp = node.entity_token::<StringMsg>(10, EntityKind::Publisher, "/chatter");
        assert_eq!(
            mp,
            "@ros2_lv/0/aac3178e146ba6f1fc6e6a4085e77f21/0/10/MP/%/%/talker/%chatter/\
             std_msgs::msg::dds_::String_/\
             RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18/::,10:,:,:,,"
        );
        let g = gid(&mp);
        assert_eq!(hex(&g), "6b722eb99c993f2f5516bada05e9086c");
        let a = Attachment {
            seq: 1,
            source_timestamp: 1_700_000_000_123_456_789,
            gid: g,
        };
        assert_eq!(
            hex(&a.to_bytes()),
            "0100000000000000\
             15cd853dfe9c9717\
             10\
             6b722eb99c993f2f5516bada05e9086c"
        );
        assert_eq!(Attachment::parse(&a.to_bytes()).unwrap(), a);
        assert!(Attachment::parse(&a.to_bytes()[..32]).is_err());
        // Longer: the fields from its start, the rest ignored; a wrong GID length is still refused.
        let mut longer = a.to_bytes().to_vec();
        longer.extend([0xee; 7]);
        assert_eq!(Attachment::parse(&longer).unwrap(), a);
        longer[16] = 8;
        assert!(Attachment::parse(&longer).is_err());
        let ns = NodeName {
            namespace: "/hrc".into(),
            ..node
        };
        assert!(ns.node_token().ends_with("/NN/%/%hrc/talker"));
        assert_eq!(
            topic_key::<JointState>(0, "/hrc/wam/joint_states"),
            "0/hrc/wam/joint_states/sensor_msgs::msg::dds_::JointState_/\
             RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e"
        );
        assert_eq!(
            key_topic(&topic_key::<JointState>(0, "/hrc/wam/joint_states")).as_deref(),
            Some("/hrc/wam/joint_states")
        );
    }

    #[test]
    fn samples_are_judged_by_type_hash_attachment_order_and_bytes() {
        let key = topic_key::<StringMsg>(0, "/t");
        let att = |seq| {
            Some(
                Attachment {
                    seq,
                    source_timestamp: 0,
                    gid: [7; 16],
                }
                .to_bytes()
                .to_vec(),
            )
        };
        let good = |seq| RawSample {
            key: key.clone(),
            payload: msgs::encode(&StringMsg { data: "x".into() }),
            attachment: att(seq),
        };
        let mut order = Order::default();
        assert!(accept::<StringMsg>(&good(1), &mut order).is_ok());
        assert!(matches!(
            accept::<StringMsg>(&good(1), &mut order),
            Err(Reject::OutOfOrder { seq: 1, last: 1 })
        ));
        let cases = [
            RawSample {
                attachment: None,
                ..good(5)
            },
            RawSample {
                attachment: Some(vec![1, 2, 3]),
                ..good(5)
            },
            RawSample {
                key: key.replace("RIHS01_df", "RIHS01_00"),
                ..good(5)
            },
            RawSample {
                key: key.replace("String_", "Strung_"),
                ..good(5)
            },
            RawSample {
                payload: vec![0, 1, 0, 0, 9],
                ..good(5)
            },
        ];
        for raw in &cases {
            assert!(accept::<StringMsg>(raw, &mut order).is_err(), "{raw:?}");
        }
        // None of the bad ones moved the count: 2 is still next.
        assert!(accept::<StringMsg>(&good(2), &mut order).is_ok());
    }
}
