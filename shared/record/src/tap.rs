//! A simulated trial's messages into a recording (`hrc study --record`): the same channels a live
//! recording of the deployed services has, logged at the trial's time.

use crate::write::{RecordWriter, Sample, WriteError};
use hrc_msgs::msg::Message;
use hrc_msgs::tap::Tap;
use hrc_msgs::{Envelope, encode};
use std::io::{Seek, Write};

/// A [`Tap`] that writes every message into a recording; the first write error is kept (and the
/// rest of the trial not written) for [`RecordTap::finish`] to return.
pub struct RecordTap<W: Write + Seek> {
    writer: RecordWriter<W>,
    error: Option<WriteError>,
}

impl<W: Write + Seek> RecordTap<W> {
    pub fn new(writer: RecordWriter<W>) -> Self {
        Self {
            writer,
            error: None,
        }
    }

    pub fn finish(self) -> Result<W, WriteError> {
        if let Some(e) = self.error {
            return Err(e);
        }
        Ok(self.writer.finish(&Default::default())?.1)
    }
}

/// Seconds of the cell's clock as a log time, ns (0 for a negative time).
pub fn nanos(t: f64) -> u64 {
    (t.max(0.0) * 1e9).round() as u64
}

impl<W: Write + Seek> Tap for RecordTap<W> {
    fn put<M: Message>(&mut self, key: &str, env: Envelope<M>) {
        if self.error.is_some() {
            return;
        }
        let payload = match encode(&env) {
            Ok(p) => p,
            // Postcard cannot fail on our types (see `encode`): nothing to record.
            Err(_) => return,
        };
        let sample = Sample {
            key,
            encoding: M::ENCODING,
            payload: &payload,
            log_time: nanos(env.stamp),
        };
        if let Err(e) = self.writer.write(&sample) {
            self.error = Some(e);
        }
    }
}
