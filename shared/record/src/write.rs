//! Writing a recording: per key a raw channel and its JSON mirror, created as keys first appear;
//! the run's metadata and its scene at the start; the recorder's own counts at the end.
//!
//! The file is chunked (1 MiB chunks, as the MCAP library writes them) and [`RecordWriter::flush`]
//! closes the open chunk and flushes the file: a recorder that dies leaves a file whose every
//! complete chunk is readable (readers scan it when the summary at the end is missing; ours does,
//! and so does `mcap recover`). `hrc record` flushes once a second.

use crate::mirror;
use crate::schema;
use crate::{Meta, ROLE, ROLE_JSON, ROLE_RAW};
use hrc_msgs::Keys;
use std::collections::{BTreeMap, HashMap};
use std::io::{Seek, Write};
use std::sync::Arc;
use thiserror::Error;

#[derive(Debug, Error)]
#[error("cannot write the recording")]
pub struct WriteError(#[from] pub mcap::McapError);

impl From<std::io::Error> for WriteError {
    fn from(e: std::io::Error) -> Self {
        Self(mcap::McapError::Io(e))
    }
}

impl WriteError {
    /// The operating system's error underneath, when there is one (disk full, permission denied).
    pub fn io_error(&self) -> Option<&std::io::Error> {
        match &self.0 {
            mcap::McapError::Io(e) => Some(e),
            _ => None,
        }
    }
}

/// One sample off the bus, as a recorder saw it.
#[derive(Clone, Copy, Debug)]
pub struct Sample<'a> {
    pub key: &'a str,
    /// The sample's zenoh Encoding, e.g. `application/x-hrc-hand;v6`.
    pub encoding: &'a str,
    pub payload: &'a [u8],
    /// When it was received, ns (UNIX time for a live recording; the cell's clock for a simulated one).
    pub log_time: u64,
}

/// What a recorder counted; written into the file as the `hrc.recorder` metadata on finish.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Counts {
    /// Samples written, per key.
    pub messages: BTreeMap<String, u64>,
    pub bytes: u64,
    /// Samples recorded raw only: their bytes are not a valid message of their key (what a
    /// subscriber would have refused), or the key is not one of the cell's.
    pub not_mirrored: BTreeMap<String, u64>,
    /// Liveliness changes written.
    pub liveliness: u64,
    /// Messages of the channels derived from the samples ([`Derive`]).
    pub derived: u64,
}

/// The schema of a channel a recording derives from its samples, and its messages' encoding.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct DerivedSchema {
    pub name: String,
    /// `protobuf` (a FileDescriptorSet), `jsonschema`, …
    pub encoding: String,
    pub data: Vec<u8>,
    /// `protobuf`, `json`, …
    pub message_encoding: String,
}

/// A message of a derived channel.
#[derive(Clone, Debug)]
pub struct Derived {
    pub topic: String,
    pub schema: Arc<DerivedSchema>,
    pub data: Vec<u8>,
    pub log_time: u64,
}

/// Channels a recording derives from the samples it takes, written beside them: the cell in
/// Foxglove's own schemas (`hrc-foxglove`), which draws what the samples say.
pub trait Derive: Send {
    /// A sample just written (whatever it holds: judging it is the deriver's).
    fn sample(&mut self, key: &str, payload: &[u8], log_time: u64, out: &mut Vec<Derived>);
    /// The recording ends: its last messages.
    fn finish(&mut self, _out: &mut Vec<Derived>) {}
}

impl Counts {
    pub fn total(&self) -> u64 {
        self.messages.values().sum()
    }
}

struct Channels {
    raw: u16,
    json: Option<u16>,
    raw_seq: u32,
    json_seq: u32,
}

/// An MCAP recording being written.
pub struct RecordWriter<W: Write + Seek> {
    mcap: Option<mcap::Writer<W>>,
    keys: Keys,
    /// By key and Encoding: a key whose samples change Encoding gets a raw channel for each, so
    /// every sample replays with its own.
    channels: HashMap<(String, String), Channels>,
    /// By name and encoding.
    schemas: HashMap<(String, String), u16>,
    liveliness: Option<(u16, u32)>,
    counts: Counts,
    derive: Option<Box<dyn Derive>>,
    /// By topic: channel id and the next sequence number.
    derived: HashMap<String, (u16, u32)>,
    pending: Vec<Derived>,
}

impl<W: Write + Seek> RecordWriter<W> {
    /// Start a recording of `meta.cell` on `out`: the header, the run's metadata and the scene.
    pub fn new(out: W, meta: &Meta) -> Result<Self, WriteError> {
        let mut mcap = mcap::WriteOptions::new()
            .profile("")
            .library(concat!("hrc ", env!("CARGO_PKG_VERSION"), "; mcap"))
            .compression(None)
            .create(out)?;
        mcap.write_metadata(&mcap::records::Metadata {
            name: crate::META_RUN.into(),
            metadata: meta.to_map(),
        })?;
        if let Some(scene) = &meta.scene {
            mcap.attach(&mcap::Attachment {
                log_time: meta.start_ns,
                create_time: meta.start_ns,
                name: scene.name.clone(),
                media_type: "application/toml".into(),
                data: scene.text.as_bytes().into(),
            })?;
        }
        // The metadata and the scene reach the disk before the first message.
        mcap.flush()?;
        Ok(Self {
            mcap: Some(mcap),
            keys: Keys::new(&meta.cell),
            channels: HashMap::new(),
            schemas: HashMap::new(),
            liveliness: None,
            counts: Counts::default(),
            derive: None,
            derived: HashMap::new(),
            pending: Vec::new(),
        })
    }

    /// Write `derive`'s channels beside the samples from now on.
    pub fn with_derive(mut self, derive: Box<dyn Derive>) -> Self {
        self.derive = Some(derive);
        self
    }

    fn mcap(&mut self) -> &mut mcap::Writer<W> {
        // `finish` takes `self`: the writer is there until then.
        self.mcap
            .as_mut()
            .expect("a recording is open until finish")
    }

    fn schema(
        &mut self,
        name: &'static str,
        schema: &serde_json::Value,
    ) -> Result<u16, WriteError> {
        let key = (name.to_owned(), "jsonschema".to_owned());
        if let Some(&id) = self.schemas.get(&key) {
            return Ok(id);
        }
        let data = serde_json::to_vec(schema).unwrap_or_default();
        let id = self.mcap().add_schema(name, "jsonschema", &data)?;
        self.schemas.insert(key, id);
        Ok(id)
    }

    fn write_derived(&mut self, d: &Derived) -> Result<(), WriteError> {
        let (id, seq) = match self.derived.get(&d.topic) {
            Some(&c) => c,
            None => {
                let key = (d.schema.name.clone(), d.schema.encoding.clone());
                let schema = match self.schemas.get(&key) {
                    Some(&id) => id,
                    None => {
                        let s = &d.schema;
                        let id = self.mcap().add_schema(&s.name, &s.encoding, &s.data)?;
                        self.schemas.insert(key, id);
                        id
                    }
                };
                let encoding = d.schema.message_encoding.clone();
                let id = self.mcap().add_channel(
                    schema,
                    &d.topic,
                    &encoding,
                    &BTreeMap::from([(ROLE.into(), crate::ROLE_DERIVED.into())]),
                )?;
                (id, 0)
            }
        };
        self.derived
            .insert(d.topic.clone(), (id, seq.wrapping_add(1)));
        self.mcap().write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: id,
                sequence: seq,
                log_time: d.log_time,
                publish_time: d.log_time,
            },
            &d.data,
        )?;
        self.counts.derived += 1;
        Ok(())
    }

    fn channels(&mut self, key: &str, encoding: &str) -> Result<&mut Channels, WriteError> {
        let id = (key.to_owned(), encoding.to_owned());
        if !self.channels.contains_key(&id) {
            let parsed = self.keys.parse(key);
            let raw = self.mcap().add_channel(
                0,
                key,
                encoding,
                &BTreeMap::from([(ROLE.into(), ROLE_RAW.into())]),
            )?;
            let json = match parsed.as_ref().and_then(schema::for_key) {
                Some(mirror) => {
                    let schema = self.schema(mirror.name, &mirror.schema())?;
                    Some(self.mcap().add_channel(
                        schema,
                        &crate::json_topic(key),
                        "json",
                        &BTreeMap::from([
                            (ROLE.into(), ROLE_JSON.into()),
                            ("hrc.key".into(), key.into()),
                        ]),
                    )?)
                }
                None => None,
            };
            self.channels.insert(
                id.clone(),
                Channels {
                    raw,
                    json,
                    raw_seq: 0,
                    json_seq: 0,
                },
            );
        }
        Ok(self.channels.get_mut(&id).expect("inserted above"))
    }

    /// Record one sample: its raw bytes, and its JSON when they are a valid message of its key.
    pub fn write(&mut self, s: &Sample) -> Result<(), WriteError> {
        let json = match self.keys.parse(s.key) {
            Some(key) => mirror::to_json(&key, s.payload).ok(),
            None => None,
        };
        let ch = self.channels(s.key, s.encoding)?;
        let (raw, raw_seq) = (ch.raw, ch.raw_seq);
        ch.raw_seq = ch.raw_seq.wrapping_add(1);
        let mirror = match (ch.json, &json) {
            (Some(id), Some(_)) => {
                let seq = ch.json_seq;
                ch.json_seq = seq.wrapping_add(1);
                Some((id, seq))
            }
            _ => None,
        };
        let header = |channel_id, sequence| mcap::records::MessageHeader {
            channel_id,
            sequence,
            log_time: s.log_time,
            publish_time: s.log_time,
        };
        self.mcap()
            .write_to_known_channel(&header(raw, raw_seq), s.payload)?;
        match (mirror, json) {
            (Some((id, seq)), Some(json)) => {
                self.mcap()
                    .write_to_known_channel(&header(id, seq), json.as_bytes())?;
            }
            _ => {
                *self
                    .counts
                    .not_mirrored
                    .entry(s.key.to_owned())
                    .or_default() += 1
            }
        }
        *self.counts.messages.entry(s.key.to_owned()).or_default() += 1;
        self.counts.bytes += s.payload.len() as u64;
        if let Some(derive) = self.derive.as_mut() {
            let mut out = std::mem::take(&mut self.pending);
            derive.sample(s.key, s.payload, s.log_time, &mut out);
            let written = out.iter().try_for_each(|d| self.write_derived(d));
            out.clear();
            self.pending = out;
            written?;
        }
        Ok(())
    }

    /// A liveliness token appeared (`alive`) or went away.
    pub fn liveliness(&mut self, key: &str, alive: bool, log_time: u64) -> Result<(), WriteError> {
        let (id, seq) = match self.liveliness {
            Some(ch) => ch,
            None => {
                let (name, schema) = schema::liveliness();
                let schema = self.schema(name, &schema)?;
                let topic = crate::liveliness_topic(&self.keys);
                let id = self.mcap().add_channel(
                    schema,
                    &topic,
                    "json",
                    &BTreeMap::from([(ROLE.into(), crate::ROLE_LIVELINESS.into())]),
                )?;
                (id, 0)
            }
        };
        self.liveliness = Some((id, seq.wrapping_add(1)));
        let (service, instance) = match self.keys.parse(key) {
            Some(hrc_msgs::keys::Key::Alive(s, i)) => (s.to_string(), i.to_string()),
            _ => (String::new(), String::new()),
        };
        let json = serde_json::json!({
            "key": key, "service": service, "instance": instance, "alive": alive,
        });
        self.mcap().write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: id,
                sequence: seq,
                log_time,
                publish_time: log_time,
            },
            json.to_string().as_bytes(),
        )?;
        self.counts.liveliness += 1;
        Ok(())
    }

    /// Close the open chunk and flush the file: everything written so far survives a crash.
    pub fn flush(&mut self) -> Result<(), WriteError> {
        self.mcap().flush()?;
        Ok(())
    }

    pub fn counts(&self) -> &Counts {
        &self.counts
    }

    /// Write the recorder's counts (and `dropped`: samples the recorder's queue had to drop, per
    /// key) as the `hrc.recorder` metadata, then the summary; give back the output.
    pub fn finish(mut self, dropped: &BTreeMap<String, u64>) -> Result<(Counts, W), WriteError> {
        if let Some(mut derive) = self.derive.take() {
            let mut out = vec![];
            derive.finish(&mut out);
            out.iter().try_for_each(|d| self.write_derived(d))?;
        }
        let json = |m: &BTreeMap<String, u64>| serde_json::to_string(m).unwrap_or_default();
        let counts = std::mem::take(&mut self.counts);
        let metadata = BTreeMap::from([
            ("messages".into(), counts.total().to_string()),
            ("bytes".into(), counts.bytes.to_string()),
            ("dropped".into(), dropped.values().sum::<u64>().to_string()),
            ("dropped_per_key".into(), json(dropped)),
            ("messages_per_key".into(), json(&counts.messages)),
            ("not_mirrored_per_key".into(), json(&counts.not_mirrored)),
            ("liveliness_changes".into(), counts.liveliness.to_string()),
            ("derived_messages".into(), counts.derived.to_string()),
        ]);
        let mut mcap = self.mcap.take().expect("a recording is open until finish");
        mcap.write_metadata(&mcap::records::Metadata {
            name: crate::META_RECORDER.into(),
            metadata,
        })?;
        mcap.finish()?;
        Ok((counts, mcap.into_inner()))
    }
}
