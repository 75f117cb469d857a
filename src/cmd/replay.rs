//! `hrc replay`: a recording's raw samples back onto the bus, in their recorded order, with their
//! recorded spacing scaled by `--speed`, each with its recorded Encoding. The services cannot tell
//! a replayed sample from a live one: a fresh intent service fed a replayed trial publishes the
//! recorded beliefs, bit for bit.

use anyhow::Context as _;
use hrc_record::Recording;
use std::collections::HashMap;
use std::path::PathBuf;
use std::time::{Duration, Instant};
use zenoh::key_expr::OwnedKeyExpr;
use zenoh::qos::{CongestionControl, Priority};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The recording.
    file: PathBuf,
    #[command(flatten)]
    bus: super::ClientArgs,
    /// Recorded seconds per wall second (2 plays twice as fast).
    #[arg(long, default_value_t = 1.0)]
    speed: f64,
    /// Play again from the start when the recording ends, until stopped.
    #[arg(long = "loop")]
    repeat: bool,
    /// Replay only keys matching these key expressions (e.g. 'hrc/cell1/human/**').
    #[arg(long, num_args = 1..)]
    keys: Vec<String>,
    /// Also replay the arm's keys (commands, e-stops and their resets, robot state) and the
    /// clock. Without it they are left out: a recorded command or e-stop reset must not reach a
    /// live arm. Only into a cell with no arm of its own.
    #[arg(long)]
    arm: bool,
    /// Before the first sample, wait at most this long for a subscriber to match, ms.
    #[arg(long, default_value_t = 2000)]
    wait_ms: u64,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    anyhow::ensure!(
        args.speed > 0.0 && args.speed.is_finite(),
        "--speed must be positive"
    );
    let rec =
        Recording::open(&args.file).with_context(|| format!("reading {}", args.file.display()))?;
    if let Some(why) = &rec.truncated {
        eprintln!(
            "hrc replay: {} ends early (its recorder did not finish it); replaying up to {why}",
            args.file.display()
        );
    }
    let filters = super::record::parse_filters(&args.keys)?;
    let runtime = super::runtime()?;
    runtime.block_on(replay(args, rec, filters))
}

async fn replay(args: Args, rec: Recording, filters: Vec<OwnedKeyExpr>) -> anyhow::Result<()> {
    hrc_node::log::init_with_default("warn");
    let session = super::bus_client(&args.bus, None).await?;
    let mut messages = vec![];
    let mut held_back = 0usize;
    for m in &rec.messages {
        let key = OwnedKeyExpr::autocanonize(m.key.clone())
            .map_err(|e| anyhow::anyhow!("{} holds a key that is not one: {e}", m.key))?;
        if !(filters.is_empty() || filters.iter().any(|f| f.intersects(&key))) {
            continue;
        }
        if !args.arm && drives_the_arm(&m.key) {
            held_back += 1;
            continue;
        }
        messages.push(m);
    }
    if held_back > 0 {
        eprintln!(
            "hrc replay: leaving out {held_back} samples of the arm's keys and the clock (--arm replays them, into a cell with no arm of its own)"
        );
    }
    anyhow::ensure!(!messages.is_empty(), "nothing to replay: no sample matches");
    // One publisher per key. One priority and reliability for all, so the router keeps the
    // recorded order across keys.
    let mut publishers = HashMap::new();
    for m in &messages {
        if !publishers.contains_key(m.key.as_str()) {
            let p = session
                .declare_publisher(m.key.clone())
                .encoding(m.encoding.as_str())
                .congestion_control(CongestionControl::Block)
                .priority(Priority::Data)
                .await
                .map_err(|e| anyhow::anyhow!("cannot publish on {}: {e}", m.key))?;
            publishers.insert(m.key.as_str(), p);
        }
    }
    let deadline = Instant::now() + Duration::from_millis(args.wait_ms);
    'wait: while Instant::now() < deadline {
        for p in publishers.values() {
            if p.matching_status().await.is_ok_and(|s| s.matching()) {
                break 'wait;
            }
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    let first = messages[0].log_time;
    let span = messages
        .last()
        .map_or(0, |m| m.log_time.saturating_sub(first));
    eprintln!(
        "hrc replay: {} samples on {} keys, {:.1} s recorded, at {}× ",
        messages.len(),
        publishers.len(),
        span as f64 / 1e9,
        args.speed
    );
    let stop = hrc_node::shutdown::signal();
    tokio::pin!(stop);
    let mut rounds = 0u64;
    loop {
        let start = tokio::time::Instant::now();
        for m in &messages {
            let due =
                Duration::from_secs_f64(m.log_time.saturating_sub(first) as f64 / 1e9 / args.speed);
            tokio::select! {
                _ = &mut stop => return finish(session, rounds, messages.len()).await,
                _ = tokio::time::sleep_until(start + due) => {}
            }
            publishers[m.key.as_str()]
                .put(m.data.as_slice())
                .await
                .map_err(|e| anyhow::anyhow!("cannot publish on {}: {e}", m.key))?;
        }
        rounds += 1;
        if !args.repeat {
            return finish(session, rounds, messages.len()).await;
        }
    }
}

/// An arm's command, e-stop or state, or the clock: what would move, stop, release or re-time a
/// live cell.
fn drives_the_arm(key: &str) -> bool {
    let parts: Vec<&str> = key.split('/').collect();
    matches!(
        parts.as_slice(),
        ["hrc", _, "robot", ..] | ["hrc", _, "clock"]
    )
}

async fn finish(session: zenoh::Session, rounds: u64, per_round: usize) -> anyhow::Result<()> {
    println!(
        "replayed {} samples ({rounds} time{})",
        rounds * per_round as u64,
        if rounds == 1 { "" } else { "s" }
    );
    // Closing flushes what is still queued to the router.
    session
        .close()
        .await
        .map_err(|e| anyhow::anyhow!("closing the session: {e}"))
}
