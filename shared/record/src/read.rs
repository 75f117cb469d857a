//! Reading a recording back: a complete file, or one whose recorder died, read up to its last
//! complete record (every chunk the recorder flushed).

use crate::{META_RUN, ROLE, ROLE_LIVELINESS, ROLE_RAW};
use mcap::records::Record;
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use std::collections::{BTreeMap, HashMap};
use std::path::Path;
use thiserror::Error;

#[derive(Debug, Error)]
pub enum ReadError {
    #[error("cannot read {path}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("not an MCAP recording")]
    NotMcap(#[source] mcap::McapError),
    #[error(
        "its chunks are {0}-compressed: hrc reads uncompressed recordings (what it writes); `mcap decompress` brings one back"
    )]
    Compressed(String),
}

/// One raw sample of a recording.
#[derive(Clone, Debug, PartialEq)]
pub struct RawMessage {
    pub key: String,
    /// Its zenoh Encoding.
    pub encoding: String,
    /// ns, as the recorder logged it.
    pub log_time: u64,
    pub data: Vec<u8>,
}

/// A liveliness token appearing or going away.
#[derive(Clone, Debug, PartialEq)]
pub struct Liveliness {
    pub log_time: u64,
    pub key: String,
    pub alive: bool,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Attachment {
    pub name: String,
    pub media_type: String,
    pub data: Vec<u8>,
}

/// A recording, read.
#[derive(Clone, Debug, Default)]
pub struct Recording {
    /// Metadata records by name (`hrc`, `hrc.recorder`).
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    pub attachments: Vec<Attachment>,
    /// The raw samples, in the order they were recorded.
    pub messages: Vec<RawMessage>,
    pub liveliness: Vec<Liveliness>,
    /// Why reading stopped before the end of a complete file (a recorder that died): everything
    /// before that point is here.
    pub truncated: Option<String>,
}

enum Role {
    Raw(String, String),
    Liveliness,
    Other,
}

impl Recording {
    pub fn open(path: &Path) -> Result<Self, ReadError> {
        let bytes = std::fs::read(path).map_err(|source| ReadError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_bytes(&bytes)
    }

    pub fn from_bytes(bytes: &[u8]) -> Result<Self, ReadError> {
        let records = Records::new(bytes);
        let mut rec = Recording::default();
        let mut channels: HashMap<u16, Role> = HashMap::new();
        let mut first = true;
        let mut ended = false;
        for r in records {
            let r = match r {
                Ok(r) => r,
                // Not even a header: not MCAP at all.
                Err(RecordError::Compressed(kind)) => return Err(ReadError::Compressed(kind)),
                Err(RecordError::Mcap(e)) if first => return Err(ReadError::NotMcap(e)),
                Err(RecordError::Mcap(e)) => {
                    rec.truncated = Some(format!("it is cut mid-record ({e})"));
                    break;
                }
            };
            first = false;
            match r {
                Record::Channel(c) => {
                    let role = match c.metadata.get(ROLE).map(String::as_str) {
                        Some(ROLE_RAW) => Role::Raw(c.topic, c.message_encoding),
                        Some(ROLE_LIVELINESS) => Role::Liveliness,
                        _ => Role::Other,
                    };
                    channels.entry(c.id).or_insert(role);
                }
                Record::Message { header, data } => match channels.get(&header.channel_id) {
                    Some(Role::Raw(key, encoding)) => rec.messages.push(RawMessage {
                        key: key.clone(),
                        encoding: encoding.clone(),
                        log_time: header.log_time,
                        data: data.into_owned(),
                    }),
                    Some(Role::Liveliness) => {
                        let v: serde_json::Value =
                            serde_json::from_slice(&data).unwrap_or_default();
                        rec.liveliness.push(Liveliness {
                            log_time: header.log_time,
                            key: v["key"].as_str().unwrap_or_default().to_owned(),
                            alive: v["alive"].as_bool().unwrap_or_default(),
                        });
                    }
                    _ => {}
                },
                Record::Metadata(m) => {
                    rec.metadata.entry(m.name).or_insert(m.metadata);
                }
                Record::Attachment { header, data, .. }
                    if !rec.attachments.iter().any(|a| a.name == header.name) =>
                {
                    rec.attachments.push(Attachment {
                        name: header.name,
                        media_type: header.media_type,
                        data: data.into_owned(),
                    });
                }
                // The summary repeats the data section's records; nothing after it is new.
                Record::DataEnd(_) => {
                    ended = true;
                    break;
                }
                _ => {}
            }
        }
        if !ended && rec.truncated.is_none() {
            rec.truncated = Some("it has no end of data".into());
        }
        Ok(rec)
    }

    /// A field of the run's `hrc` metadata.
    pub fn meta(&self, field: &str) -> Option<&str> {
        self.metadata.get(META_RUN)?.get(field).map(String::as_str)
    }

    /// The attached scene (name, TOML), when there is one.
    pub fn scene(&self) -> Option<(&str, &str)> {
        self.attachments
            .iter()
            .find(|a| a.media_type == "application/toml")
            .and_then(|a| Some((a.name.as_str(), std::str::from_utf8(&a.data).ok()?)))
    }
}

/// Every record of a file, chunks unpacked and their CRCs checked, up to the first error. The
/// library reads the file's records, bounded by the file's length; the records inside a chunk are
/// read here, bounded by the chunk's. (The library's own chunk reading trusts a length inside a
/// chunk, and its arithmetic overflows on a corrupt one: found by `fuzz/run.sh`.)
struct Records<'a> {
    buf: &'a [u8],
    reader: LinearReader,
    inner: std::collections::VecDeque<Record<'static>>,
}

impl<'a> Records<'a> {
    fn new(buf: &'a [u8]) -> Self {
        let options = LinearReaderOptions::default()
            .with_skip_end_magic(true)
            .with_emit_chunks(true)
            .with_record_length_limit(buf.len());
        Self {
            buf,
            reader: LinearReader::new_with_options(options),
            inner: Default::default(),
        }
    }
}

/// Why [`Records`] stopped.
enum RecordError {
    /// Not MCAP, or cut short, or corrupt.
    Mcap(mcap::McapError),
    /// A chunk compressed with this.
    Compressed(String),
}

impl From<mcap::McapError> for RecordError {
    fn from(e: mcap::McapError) -> Self {
        Self::Mcap(e)
    }
}

fn corrupt(what: &str) -> RecordError {
    RecordError::Mcap(mcap::McapError::Io(std::io::Error::new(
        std::io::ErrorKind::InvalidData,
        what.to_owned(),
    )))
}

/// One record, parsed by the library once its layout is known to fit its body. (The library
/// slices an attachment's body before checking its length: found by `fuzz/run.sh`.)
fn parse(opcode: u8, body: &[u8]) -> Result<Record<'static>, RecordError> {
    if opcode == mcap::records::op::ATTACHMENT {
        // log time, create time, name, media type, data length, data, CRC.
        let mut at = 16;
        for _ in 0..2 {
            let n = body
                .get(at..at + 4)
                .map(|b| u32::from_le_bytes(b.try_into().expect("four bytes")) as usize)
                .ok_or_else(|| corrupt("an attachment cut short"))?;
            at = at
                .checked_add(4 + n)
                .ok_or_else(|| corrupt("an attachment cut short"))?;
        }
        if body.len() < at.saturating_add(8 + 4) {
            return Err(corrupt("an attachment cut short"));
        }
    }
    Ok(mcap::parse_record(opcode, body)?.into_owned())
}

/// The records of an uncompressed chunk.
fn unchunk(
    header: &mcap::records::ChunkHeader,
    mut data: &[u8],
) -> Result<Vec<Record<'static>>, RecordError> {
    if !header.compression.is_empty() {
        return Err(RecordError::Compressed(header.compression.clone()));
    }
    if header.uncompressed_crc != 0 && crc32fast::hash(data) != header.uncompressed_crc {
        return Err(corrupt("a chunk whose CRC does not match"));
    }
    let mut out = vec![];
    while !data.is_empty() {
        // A record: opcode (1 byte), length (8 bytes, little-endian), body.
        let head = data
            .get(..9)
            .ok_or_else(|| corrupt("a chunk cut mid-record"))?;
        let (opcode, len) = (
            head[0],
            u64::from_le_bytes(head[1..].try_into().expect("eight bytes")),
        );
        let body = usize::try_from(len)
            .ok()
            .and_then(|n| data.get(9..9usize.checked_add(n)?))
            .ok_or_else(|| corrupt("a record longer than its chunk"))?;
        out.push(parse(opcode, body)?);
        data = &data[9 + body.len()..];
    }
    Ok(out)
}

impl Iterator for Records<'_> {
    type Item = Result<Record<'static>, RecordError>;

    fn next(&mut self) -> Option<Self::Item> {
        if let Some(r) = self.inner.pop_front() {
            return Some(Ok(r));
        }
        while let Some(event) = self.reader.next_event() {
            match event {
                Ok(LinearReadEvent::ReadRequest(need)) => {
                    let n = need.min(self.buf.len());
                    self.reader.insert(n).copy_from_slice(&self.buf[..n]);
                    self.reader.notify_read(n);
                    self.buf = &self.buf[n..];
                }
                Ok(LinearReadEvent::Record { data, opcode }) => {
                    return Some(match parse(opcode, data) {
                        Ok(Record::Chunk { header, data }) => match unchunk(&header, &data) {
                            Ok(records) => {
                                self.inner.extend(records);
                                match self.inner.pop_front() {
                                    Some(r) => Ok(r),
                                    None => continue,
                                }
                            }
                            Err(e) => Err(e),
                        },
                        other => other,
                    });
                }
                Err(e) => return Some(Err(e.into())),
            }
        }
        None
    }
}
