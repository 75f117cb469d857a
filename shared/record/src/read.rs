//! Reading a recording back: a complete file, or one whose recorder died, read up to its last
//! complete record (every chunk the recorder flushed).

use crate::{META_RUN, ROLE, ROLE_LIVELINESS, ROLE_RAW};
use mcap::read::{ChunkFlattener, Options};
use mcap::records::Record;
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
        let options = Options::IgnoreEndMagic | Options::ValidateChunkCrcs;
        let records =
            ChunkFlattener::new_with_options(bytes, options).map_err(ReadError::NotMcap)?;
        let mut rec = Recording::default();
        let mut channels: HashMap<u16, Role> = HashMap::new();
        let mut first = true;
        for r in records {
            let r = match r {
                Ok(r) => r,
                // Not even a header: not MCAP at all.
                Err(e) if first => return Err(ReadError::NotMcap(e)),
                Err(e) => {
                    rec.truncated = Some(e.to_string());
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
                Record::DataEnd(_) => break,
                _ => {}
            }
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
