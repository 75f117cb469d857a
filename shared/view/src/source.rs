//! The two sources of frames: the live cell (a model the bus side feeds) and a recording played
//! back. Each runs one loop at the display rate that builds a frame under a short lock, serialises
//! it outside the lock, and hands it to the server's `watch` channel.

use crate::model::{Frame, Model, Snapshot};
use crate::playback::{Playback, Status};
use crate::server::{Control, FrameMsg, Source};
use serde::Serialize;
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::time::{Duration, Instant};
use tokio::sync::watch;

/// The display rate's bounds, frames a second.
pub const RATES: std::ops::RangeInclusive<f64> = 1.0..=60.0;

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // A panic while holding the lock is a bug already reported; the model is still whole (every
    // update is a plain assignment), so go on drawing it.
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

/// The live cell: a model and the clock its times are on.
pub struct Live {
    model: Mutex<Model>,
    start: Instant,
}

impl Live {
    pub fn new(model: Model) -> Self {
        Self {
            model: Mutex::new(model),
            start: Instant::now(),
        }
    }

    /// Seconds since the view started: the model's clock.
    pub fn now(&self) -> f64 {
        self.start.elapsed().as_secs_f64()
    }

    /// Change the model (one sample, a liveliness change, the bus's state).
    pub fn with<R>(&self, f: impl FnOnce(&mut Model, f64) -> R) -> R {
        let now = self.now();
        f(&mut lock(&self.model), now)
    }

    /// The cell now, as the page draws it.
    pub fn frame(&self) -> Frame {
        let now = self.now();
        lock(&self.model).frame(now)
    }
}

impl Source for Live {
    fn snapshot(&self) -> (u64, String) {
        let now = self.now();
        let snapshot = lock(&self.model).snapshot(now);
        (0, to_json(&snapshot))
    }

    fn control(&self, _: Control) -> Result<(), String> {
        Err("a live view cannot be played or seeked".into())
    }
}

fn to_json(value: &impl Serialize) -> String {
    // Frames hold finite numbers and strings only (the model refuses the rest): this cannot fail.
    serde_json::to_string(value).unwrap_or_else(|e| format!("{{\"error\":\"{e}\"}}"))
}

/// Frames of the live cell at `rate` a second, until the server goes away; none is built while no
/// page is connected.
pub async fn live_frames(live: Arc<Live>, tx: watch::Sender<FrameMsg>, rate: f64) {
    frames(tx, rate, |watched| {
        watched.then(|| (0, to_json(&live.frame())))
    })
    .await;
}

/// Frames of a recording at `rate` a second, until the server goes away. It plays on whether or
/// not a page watches; a frame is built only for one.
pub async fn recorded_frames(rec: Arc<Recorded>, tx: watch::Sender<FrameMsg>, rate: f64) {
    frames(tx, rate, |watched| rec.step(watched)).await;
}

/// Each period, `make(watched)` (watched: a page is connected, beside the server's own receiver)
/// gives a frame's epoch and JSON, or nothing to send.
async fn frames(
    tx: watch::Sender<FrameMsg>,
    rate: f64,
    mut make: impl FnMut(bool) -> Option<(u64, String)>,
) {
    let mut tick = tokio::time::interval(period(rate));
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let mut seq = 0;
    loop {
        tick.tick().await;
        let Some((epoch, json)) = make(tx.receiver_count() > 1) else {
            continue;
        };
        seq += 1;
        let msg = FrameMsg {
            seq,
            epoch,
            json: json.into(),
        };
        if tx.send(msg).is_err() {
            return;
        }
    }
}

fn period(rate: f64) -> Duration {
    Duration::from_secs_f64(1.0 / rate.clamp(*RATES.start(), *RATES.end()))
}

/// A recording, played: where playback is, and when it last moved on.
pub struct Recorded {
    playback: Mutex<(Playback, Instant)>,
}

#[derive(Serialize)]
struct WithStatus<T> {
    #[serde(flatten)]
    inner: T,
    playback: Status,
}

impl Recorded {
    pub fn new(playback: Playback) -> Self {
        Self {
            playback: Mutex::new((playback, Instant::now())),
        }
    }

    /// Move on by the wall time since the last call; with `watched`, the frame there and its
    /// epoch.
    fn step(&self, watched: bool) -> Option<(u64, String)> {
        let mut guard = lock(&self.playback);
        let p = catch_up(&mut guard);
        let frame = watched.then(|| WithStatus {
            inner: p.model().frame(p.t()),
            playback: p.status(),
        })?;
        let epoch = p.epoch();
        drop(guard);
        Some((epoch, to_json(&frame)))
    }
}

/// Playback moved on by the wall time since it last did.
fn catch_up(state: &mut (Playback, Instant)) -> &mut Playback {
    let (p, last) = state;
    let now = Instant::now();
    p.advance(now.duration_since(*last).as_secs_f64());
    *last = now;
    p
}

impl Source for Recorded {
    fn snapshot(&self) -> (u64, String) {
        let guard = lock(&self.playback);
        let p = &guard.0;
        let snapshot: WithStatus<Snapshot> = WithStatus {
            inner: p.model().snapshot(p.t()),
            playback: p.status(),
        };
        let epoch = p.epoch();
        drop(guard);
        (epoch, to_json(&snapshot))
    }

    fn control(&self, control: Control) -> Result<(), String> {
        let mut guard = lock(&self.playback);
        // Playing until now counts before the change.
        let p = catch_up(&mut guard);
        match control {
            Control::Play(speed) if speed.is_finite() && speed > 0.0 => p.play(speed),
            Control::Play(speed) => return Err(format!("speed {speed}: must be positive")),
            Control::Pause(_) => p.pause(),
            Control::Seek(t) if t.is_finite() => p.seek(t),
            Control::Seek(t) => return Err(format!("seek to {t}: not a time")),
        }
        Ok(())
    }
}
