//! # hrc-record: recordings of the cell
//!
//! A recording is an MCAP file. For every key that carried a sample:
//! - a **raw** channel, topic = the key, message encoding = the sample's zenoh Encoding
//!   (`application/x-hrc-hand;v6`, …): the envelope bytes exactly as they travelled, for replay;
//! - its **JSON mirror**, topic `json/<key>`, encoding `json`, with a `jsonschema` schema: what
//!   Foxglove and scripts read with no plugin.
//!
//! With a [`Derive`] (`hrc-foxglove`'s), the cell in Foxglove's own schemas too: a
//! `foxglove.SceneUpdate`, `foxglove.FrameTransforms`, the beliefs as plottable numbers and the
//! task events as `foxglove.Log`, drawn from the samples.
//!
//! Liveliness tokens appearing and going away are one JSON channel, `liveliness/hrc/<cell>/alive/**`.
//! The `hrc` metadata record names the cell, the source, the algorithm, participant, seed, hrc's
//! version and the wall-clock start; the scene is attached as TOML. The `hrc.recorder` metadata,
//! written on finish, holds the recorder's counts, and how many samples its queue dropped.
//!
//! | module | what it holds |
//! |---|---|
//! | [`schema`] | the JSON schema of each message's mirror |
//! | [`mirror`] | a raw sample to JSON, through the one codec |
//! | [`write`] | [`RecordWriter`]: samples and liveliness in, an MCAP file out |
//! | [`read`] | [`Recording`]: a file (complete or cut short) back to samples, metadata and scene |
//! | [`tracks`] | labelled hand tracks for calibration: track files and recordings, labels checked against the scene |
//! | [`replay`] | what a recording replays as: which samples, on which key of the target cell, what is left out and why |
//! | [`tap`] | a simulated trial (the study) straight into a recording |
//! | [`analyze`] | the paper's metrics of a recorded trial, with the study's metrics code |
//! | [`labels`] | each person's hand track labelled with the goal they tie next, for `hrc calibrate` |

pub mod analyze;
pub mod labels;
pub mod mirror;
pub mod quality;
pub mod read;
pub mod replay;
pub mod schema;
pub mod tap;
pub mod tracks;
pub mod write;

pub use read::{ReadError, Recording};
pub use write::{Counts, Derive, Derived, DerivedSchema, RecordWriter, Sample, WriteError};

use hrc_msgs::{CellId, Keys};
use std::collections::BTreeMap;

/// Channel metadata naming what a channel holds: [`ROLE_RAW`], [`ROLE_JSON`], [`ROLE_LIVELINESS`]
/// or [`ROLE_DERIVED`].
pub const ROLE: &str = "hrc.role";
pub const ROLE_RAW: &str = "raw";
pub const ROLE_JSON: &str = "json";
pub const ROLE_LIVELINESS: &str = "liveliness";
/// A channel derived from the samples (the Foxglove scene): drawn from them, never replayed.
pub const ROLE_DERIVED: &str = "derived";
/// The metadata record of the run.
pub const META_RUN: &str = "hrc";
/// The metadata record of the recorder's counts, written on finish.
pub const META_RECORDER: &str = "hrc.recorder";

/// The topic of `key`'s JSON mirror.
pub fn json_topic(key: &str) -> String {
    format!("json/{key}")
}

/// The topic of the liveliness channel.
pub fn liveliness_topic(keys: &Keys) -> String {
    format!("liveliness/{}", keys.alive_all())
}

/// A scene file, attached to the recording.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneFile {
    pub name: String,
    pub text: String,
}

/// What a recording says about its run: the `hrc` metadata record.
#[derive(Clone, Debug, PartialEq)]
pub struct Meta {
    pub cell: CellId,
    /// What wrote it: `hrc record`, `hrc run`, `hrc study`.
    pub source: String,
    pub algorithm: Option<String>,
    /// 1-based.
    pub participant: Option<usize>,
    pub seed: Option<u64>,
    /// Wall-clock start, ns since the UNIX epoch.
    pub start_ns: u64,
    pub scene: Option<SceneFile>,
    /// Anything else worth keeping (`order`, `population`, …).
    pub extra: BTreeMap<String, String>,
}

impl Meta {
    pub fn new(cell: CellId, source: &str, start_ns: u64) -> Self {
        Self {
            cell,
            source: source.into(),
            algorithm: None,
            participant: None,
            seed: None,
            start_ns,
            scene: None,
            extra: BTreeMap::new(),
        }
    }

    fn to_map(&self) -> BTreeMap<String, String> {
        let mut m = self.extra.clone();
        m.insert("cell".into(), self.cell.to_string());
        m.insert("source".into(), self.source.clone());
        m.insert("hrc_version".into(), env!("CARGO_PKG_VERSION").into());
        m.insert("wall_clock_start".into(), rfc3339(self.start_ns));
        m.insert("wall_clock_start_ns".into(), self.start_ns.to_string());
        let mut opt = |k: &str, v: Option<String>| {
            if let Some(v) = v {
                m.insert(k.into(), v);
            }
        };
        opt("algorithm", self.algorithm.clone());
        opt("participant", self.participant.map(|p| p.to_string()));
        opt("seed", self.seed.map(|s| s.to_string()));
        opt("scene", self.scene.as_ref().map(|s| s.name.clone()));
        m
    }
}

/// `ns` since the UNIX epoch as RFC 3339 UTC, to the millisecond.
pub fn rfc3339(ns: u64) -> String {
    let secs = ns / 1_000_000_000;
    let millis = (ns / 1_000_000) % 1000;
    let (days, rem) = (secs / 86_400, secs % 86_400);
    // Civil date from days since 1970-01-01 (Howard Hinnant's algorithm).
    let z = days as i64 + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}.{millis:03}Z",
        rem / 3600,
        (rem / 60) % 60,
        rem % 60
    )
}

#[cfg(test)]
mod tests {
    #[test]
    fn rfc3339_of_known_instants() {
        assert_eq!(super::rfc3339(0), "1970-01-01T00:00:00.000Z");
        // 2026-12-16T21:39:02.5Z
        assert_eq!(
            super::rfc3339(1_797_457_142_500_000_000),
            "2026-12-16T21:39:02.500Z"
        );
        assert_eq!(
            super::rfc3339(951_782_400_000_000_000),
            "2000-02-29T00:00:00.000Z"
        );
    }
}
