//! # hrc-recorder: everything of one cell on the bus, and its liveliness, into an MCAP file
//!
//! The recorder never slows the bus: zenoh's callbacks only copy a sample into a bounded queue
//! ([`QUEUE`]), dropping (and counting, per key) what does not fit, and one thread writes the file.
//! It flushes once a second: a recorder killed mid-run leaves a file readable up to its last
//! flush. The counts and the drops go into the file's `hrc.recorder` metadata on a clean stop.
//! `hrc data record` runs it as a client of the cell's router ([`run`]); `hrc run --record` and the
//! session attach one to the embedded stack's own session ([`Recorder::start`]).

use anyhow::Context as _;
use hrc_msgs::{CellId, Keys};
use hrc_record::{Counts, Meta, RecordWriter, Sample, WriteError};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant, SystemTime};
use zenoh::key_expr::OwnedKeyExpr;
use zenoh::sample::SampleKind;

/// Samples the recorder holds before it drops: the soak (8 people × 256 goals at 100 Hz) puts
/// about 2,500 samples a second, so this is 26 s of its load, about 250 MB if all were beliefs.
pub const QUEUE: usize = 1 << 16;
/// How often the file is flushed (the open chunk closed), at most.
pub const FLUSH_EVERY: Duration = Duration::from_secs(1);

/// Nanoseconds since the UNIX epoch, now.
pub fn now_ns() -> u64 {
    SystemTime::now()
        .duration_since(SystemTime::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

/// Record everything of `cell` on `session` (the keys matching `filters`, when there are any) into
/// `path` until `stop` resolves or writing fails (a full disk ends the recording at once), then
/// finish the file: the recorder as a service runs. `ready` is called once it records.
#[allow(clippy::too_many_arguments)]
pub async fn run(
    session: &zenoh::Session,
    cell: &CellId,
    filters: Vec<OwnedKeyExpr>,
    path: &Path,
    meta: &Meta,
    queue: usize,
    ready: impl FnOnce(),
    stop: impl std::future::Future<Output = ()>,
) -> anyhow::Result<Report> {
    anyhow::ensure!(
        queue > 0,
        "the recorder's queue must hold at least 1 sample"
    );
    let recorder = Recorder::start(session, cell, filters, path, meta, queue).await?;
    ready();
    tokio::select! {
        () = stop => {}
        () = recorder.failed() => {}
    }
    recorder.stop().await
}

/// `--keys` of `hrc record` and `hrc replay`.
pub fn parse_filters(exprs: &[String]) -> anyhow::Result<Vec<OwnedKeyExpr>> {
    exprs
        .iter()
        .map(|k| {
            OwnedKeyExpr::autocanonize(k.clone())
                .map_err(|e| anyhow::anyhow!("--keys {k}: not a key expression: {e}"))
        })
        .collect()
}

enum Item {
    Sample {
        key: String,
        encoding: String,
        payload: Vec<u8>,
        log_time: u64,
    },
    Liveliness {
        key: String,
        alive: bool,
        log_time: u64,
    },
    /// Finish, with the samples the subscribers dropped, per key.
    Stop(BTreeMap<String, u64>),
}

/// What a recording took, for people.
#[derive(Debug)]
pub struct Report {
    pub path: PathBuf,
    pub counts: Counts,
    pub dropped: BTreeMap<String, u64>,
    pub file_bytes: u64,
    pub seconds: f64,
}

impl std::fmt::Display for Report {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let n = self.counts.total();
        let dropped: u64 = self.dropped.values().sum();
        writeln!(
            f,
            "recorded {n} samples on {} keys ({:.1} MB on the bus, {:.1} MB file) in {:.1} s: {:.0} samples/s, {:.2} MB/s; {dropped} dropped",
            self.counts.messages.len(),
            self.counts.bytes as f64 / 1e6,
            self.file_bytes as f64 / 1e6,
            self.seconds,
            n as f64 / self.seconds.max(1e-9),
            self.file_bytes as f64 / 1e6 / self.seconds.max(1e-9),
        )?;
        for (key, n) in &self.counts.messages {
            let bad = self.counts.not_mirrored.get(key).copied().unwrap_or(0);
            let lost = self.dropped.get(key).copied().unwrap_or(0);
            write!(f, "  {key}: {n}")?;
            if bad > 0 {
                write!(f, " ({bad} not valid messages: raw only)")?;
            }
            if lost > 0 {
                write!(f, " ({lost} dropped)")?;
            }
            writeln!(f)?;
        }
        write!(f, "wrote {}", self.path.display())
    }
}

/// The cell in Foxglove's schemas beside the samples, drawn with the recording's scene (the
/// built-in cell's when none is attached).
pub fn foxglove_scene(meta: &Meta) -> Box<dyn hrc_record::Derive> {
    let scene = match &meta.scene {
        Some(f) => hrc_scene::Scene::from_toml(&f.text, &f.name).unwrap_or_else(|e| {
            tracing::warn!("the recording's scene: {e}; Foxglove's scene draws the built-in cell");
            hrc_scene::Scene::default()
        }),
        None => hrc_scene::Scene::default(),
    };
    hrc_foxglove::RecordScene::boxed(hrc_view::ViewConfig::new(meta.cell.clone(), &scene))
}

/// A recorder on a session: subscribers that only queue, and the thread that writes.
pub struct Recorder {
    path: PathBuf,
    tx: SyncSender<Item>,
    dropped: Arc<Mutex<BTreeMap<String, u64>>>,
    samples: zenoh::pubsub::Subscriber<()>,
    liveliness: zenoh::pubsub::Subscriber<()>,
    writer: std::thread::JoinHandle<Result<(Counts, u64), WriteError>>,
    failed: tokio::sync::watch::Receiver<bool>,
    started: Instant,
}

impl Recorder {
    /// Create `path` and record everything of `cell` on `session` (the keys matching `filters`,
    /// when there are any) until [`Recorder::stop`], holding at most `queue` samples.
    pub async fn start(
        session: &zenoh::Session,
        cell: &CellId,
        filters: Vec<OwnedKeyExpr>,
        path: &Path,
        meta: &Meta,
        queue: usize,
    ) -> anyhow::Result<Self> {
        let file =
            File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
        let writer = RecordWriter::new(BufWriter::new(file), meta)
            .map_err(|e| explain(e, path))?
            .with_derive(foxglove_scene(meta));
        let keys = Keys::new(cell);
        let (tx, rx) = std::sync::mpsc::sync_channel(queue);
        let dropped = Arc::new(Mutex::new(BTreeMap::new()));
        let (failed_tx, failed) = tokio::sync::watch::channel(false);
        let writer = std::thread::Builder::new()
            .name("hrc-record".into())
            .spawn(move || write_loop(writer, rx, failed_tx))
            .context("cannot start the recorder's thread")?;

        let (q, lost) = (tx.clone(), dropped.clone());
        let samples = session
            .declare_subscriber(keys.all())
            .callback(move |s: zenoh::sample::Sample| {
                if s.kind() != SampleKind::Put {
                    return;
                }
                let key = s.key_expr().as_str();
                if !filters.is_empty() && !filters.iter().any(|f| f.intersects(s.key_expr())) {
                    return;
                }
                let item = Item::Sample {
                    key: key.to_owned(),
                    encoding: s.encoding().to_string(),
                    payload: s.payload().to_bytes().into_owned(),
                    log_time: now_ns(),
                };
                offer(&q, &lost, key, item);
            })
            .await
            .map_err(|e| anyhow::anyhow!("cannot subscribe to {}: {e}", keys.all()))?;
        let (q, lost) = (tx.clone(), dropped.clone());
        let liveliness = session
            .liveliness()
            .declare_subscriber(keys.alive_all())
            .history(true)
            .callback(move |s: zenoh::sample::Sample| {
                let key = s.key_expr().as_str();
                let item = Item::Liveliness {
                    key: key.to_owned(),
                    alive: s.kind() == SampleKind::Put,
                    log_time: now_ns(),
                };
                offer(&q, &lost, key, item);
            })
            .await
            .map_err(|e| {
                anyhow::anyhow!("cannot follow the liveliness of {}: {e}", keys.alive_all())
            })?;
        Ok(Self {
            path: path.to_owned(),
            tx,
            dropped,
            samples,
            liveliness,
            writer,
            failed,
            started: Instant::now(),
        })
    }

    /// Resolves when writing has failed (the error comes from [`Recorder::stop`]).
    pub async fn failed(&self) {
        let mut rx = self.failed.clone();
        let _ = rx.wait_for(|f| *f).await;
    }

    /// Stop subscribing, write what is queued, and finish the file.
    pub async fn stop(self) -> anyhow::Result<Report> {
        let _ = self.samples.undeclare().await;
        let _ = self.liveliness.undeclare().await;
        let seconds = self.started.elapsed().as_secs_f64();
        let dropped = std::mem::take(&mut *self.dropped.lock().unwrap_or_else(|e| e.into_inner()));
        // After everything queued (the queue is FIFO); blocking, since the queue may be full.
        let tx = self.tx.clone();
        let stop = dropped.clone();
        let _ = tokio::task::spawn_blocking(move || tx.send(Item::Stop(stop))).await;
        let joined = tokio::task::spawn_blocking(move || self.writer.join())
            .await
            .context("the recorder's thread")?;
        let (counts, file_bytes) = joined
            .map_err(|_| anyhow::anyhow!("the recorder's thread panicked"))?
            .map_err(|e| explain(e, &self.path))?;
        Ok(Report {
            path: self.path,
            counts,
            dropped,
            file_bytes,
            seconds,
        })
    }
}

/// Queue an item without waiting; count it as dropped when the queue is full.
fn offer(q: &SyncSender<Item>, dropped: &Mutex<BTreeMap<String, u64>>, key: &str, item: Item) {
    if let Err(TrySendError::Full(_)) = q.try_send(item) {
        let mut d = dropped.lock().unwrap_or_else(|e| e.into_inner());
        *d.entry(key.to_owned()).or_default() += 1;
    }
}

/// A write error, said with the file and what the system said (a full disk, no permission).
fn explain(e: WriteError, path: &Path) -> anyhow::Error {
    let why = e.io_error().map(ToString::to_string);
    let why = why.unwrap_or_else(|| format!("{:#}", anyhow::Error::from(e)));
    anyhow::anyhow!("cannot write the recording {}: {why}", path.display())
}

/// The writer thread: samples in order until [`Item::Stop`], a flush a second; then the counts
/// and the subscribers' drops into the file, and its size.
fn write_loop(
    mut writer: RecordWriter<BufWriter<File>>,
    rx: Receiver<Item>,
    failed: tokio::sync::watch::Sender<bool>,
) -> Result<(Counts, u64), WriteError> {
    let mut last_flush = Instant::now();
    let mut step = || -> Result<Option<BTreeMap<String, u64>>, WriteError> {
        match rx.recv_timeout(FLUSH_EVERY) {
            Ok(Item::Sample {
                key,
                encoding,
                payload,
                log_time,
            }) => writer.write(&Sample {
                key: &key,
                encoding: &encoding,
                payload: &payload,
                log_time,
            })?,
            Ok(Item::Liveliness {
                key,
                alive,
                log_time,
            }) => writer.liveliness(&key, alive, log_time)?,
            Ok(Item::Stop(dropped)) => return Ok(Some(dropped)),
            Err(RecvTimeoutError::Disconnected) => return Ok(Some(BTreeMap::new())),
            Err(RecvTimeoutError::Timeout) => {}
        }
        if last_flush.elapsed() >= FLUSH_EVERY {
            writer.flush()?;
            last_flush = Instant::now();
        }
        Ok(None)
    };
    let dropped = loop {
        match step() {
            Ok(None) => {}
            Ok(Some(dropped)) => break dropped,
            Err(e) => {
                let _ = failed.send(true);
                return Err(e);
            }
        }
    };
    let (counts, out) = writer.finish(&dropped)?;
    let file = out.into_inner().map_err(|e| e.into_error())?;
    file.sync_all()?;
    let size = file.metadata().map_or(0, |m| m.len());
    Ok((counts, size))
}
