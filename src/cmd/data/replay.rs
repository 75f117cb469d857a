//! `hrc replay`: a recording's raw samples back onto the bus, in their recorded order, with their
//! recorded spacing scaled by `--speed`, each with its recorded Encoding. The services cannot tell
//! a replayed sample from a live one: a fresh intent service fed a replayed trial publishes the
//! recorded beliefs, bit for bit.
//!
//! Because the services cannot tell, a replay must never reach a live cell by accident:
//! - it replays into a cell of its own, `replay-<recorded cell>`, unless `--cell` names another:
//!   every recorded key `hrc/<recorded cell>/...` is rebuilt as the same key of that cell;
//! - before it sends anything it asks the bus whether that cell's arm driver is alive, and refuses
//!   if it is, unless the cell was named with `--cell` and `--into-live-cell` is given; an arm
//!   driver that comes up mid-replay stops it the same way;
//! - it sends only what it knows to be safe to repeat ([`hrc_record::replay`], after
//!   [`Key::replay`](hrc_msgs::keys::Key::replay)): hands, tracker hands, goal sets,
//!   beliefs, task events and the simulation's truth; robot state, arm commands and the clock only
//!   with `--arm`. E-stops and their resets, task input (a pedal marking a goal done), operator
//!   actions and any key it does not know are never sent, whatever the flags; what was left out is
//!   counted, by kind.

use anyhow::Context as _;
use hrc_msgs::{CellId, Keys, Service};
use hrc_record::Recording;
use hrc_record::replay::Plan;
use std::collections::{BTreeSet, HashMap};
use std::path::PathBuf;
use std::time::{Duration, Instant};
use zenoh::key_expr::OwnedKeyExpr;
use zenoh::qos::{CongestionControl, Priority};
use zenoh::sample::SampleKind;

/// How long the bus has to say which arm drivers are alive in the target cell. The router answers
/// from its own table at once; this only bounds a router that does not answer.
const LIVELINESS_TIMEOUT: Duration = Duration::from_secs(2);

/// The prefix of the cell a replay goes into when `--cell` names none.
pub const REPLAY_CELL_PREFIX: &str = "replay-";

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The recording.
    file: PathBuf,
    #[command(flatten)]
    bus: crate::cmd::BusArgs,
    /// The cell to replay into: every recorded key `hrc/<recorded cell>/...` becomes the same key
    /// of this cell. Default: `replay-<recorded cell>`, a cell of its own that no live stack uses.
    /// Never taken from HRC_CELL: the target of a replay is named on the command line or is the
    /// replay's own.
    #[arg(long)]
    cell: Option<CellId>,
    /// Replay even though an arm driver is alive in the cell named by `--cell`. Without it a
    /// replay into a cell with a live arm driver is refused: the cell's services would act on the
    /// replayed hands and goals as on live ones, and its arm would move.
    #[arg(long, requires = "cell")]
    into_live_cell: bool,
    /// Recorded seconds per wall second (2 plays twice as fast).
    #[arg(long, default_value_t = 1.0)]
    speed: f64,
    /// Play again from the start when the recording ends, until stopped.
    #[arg(long = "loop")]
    repeat: bool,
    /// Replay only the recorded keys matching these key expressions (e.g. 'hrc/cell1/human/**'):
    /// they select among the keys as recorded, before they move to the target cell.
    #[arg(long, num_args = 1..)]
    keys: Vec<String>,
    /// Also replay the robot's state, the arm's commands and the clock. Without it they are left
    /// out: a recorded command must not reach a live arm. E-stops, their resets, operator actions
    /// and task input are never replayed, with or without it.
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
    let recorded = recorded_cell(&rec)?;
    let target = match &args.cell {
        Some(cell) => cell.clone(),
        None => default_target(&recorded)?,
    };
    let filters = hrc_recorder::parse_filters(&args.keys)?;
    let plan = Plan::new(
        &rec.messages,
        &Keys::new(&recorded),
        &Keys::new(&target),
        args.arm,
        |key| selected(&filters, key),
    );
    if let Some(left) = plan.left_out() {
        eprintln!("hrc replay: {left}");
    }
    anyhow::ensure!(
        !plan.messages.is_empty(),
        "nothing to replay: no sample of the recording matches and may be replayed (--keys selects among the recorded keys, hrc/{recorded}/...)"
    );
    let runtime = crate::cmd::runtime()?;
    runtime.block_on(replay(args, plan, recorded, target))
}

/// Whether `--keys` selects a recorded key; `None` for one that is no key expression.
fn selected(filters: &[OwnedKeyExpr], key: &str) -> Option<bool> {
    let key = OwnedKeyExpr::autocanonize(key.to_owned()).ok()?;
    Some(filters.is_empty() || filters.iter().any(|f| f.intersects(&key)))
}

/// The cell the recording was made in: its `hrc` metadata says; a file without it (written by
/// another tool) has it in its keys, all of one cell.
fn recorded_cell(rec: &Recording) -> anyhow::Result<CellId> {
    if let Some(cell) = rec.meta("cell") {
        return cell
            .parse()
            .with_context(|| format!("the recording's metadata names the cell {cell:?}"));
    }
    let cells: BTreeSet<&str> = rec
        .messages
        .iter()
        .filter_map(|m| m.key.strip_prefix("hrc/")?.split('/').next())
        .collect();
    match cells.into_iter().collect::<Vec<_>>().as_slice() {
        [one] => one
            .parse()
            .with_context(|| format!("the recording's keys are of the cell {one:?}")),
        [] => anyhow::bail!("the recording names no cell and holds no key of one"),
        many => anyhow::bail!(
            "the recording names no cell and its keys are of several ({}): which to replay is unclear",
            many.join(", ")
        ),
    }
}

/// `replay-<recorded cell>`: the cell a replay goes into unless named.
fn default_target(recorded: &CellId) -> anyhow::Result<CellId> {
    format!("{REPLAY_CELL_PREFIX}{recorded}")
        .parse()
        .with_context(|| {
            format!("the recording's cell {recorded} is too long to replay into {REPLAY_CELL_PREFIX}{recorded}: name the cell with --cell")
        })
}

async fn replay(
    args: Args,
    plan: Plan<'_>,
    recorded: CellId,
    target: CellId,
) -> anyhow::Result<()> {
    hrc_node::log::init_with_default("warn");
    let client = crate::cmd::ClientArgs {
        cell: target.clone(),
        bus: args.bus.clone(),
    };
    let session = crate::cmd::bus_client(&client, None).await?;
    let keys = Keys::new(&target);
    // Watch before asking, so an arm driver coming up between the two is not missed.
    let watch = session
        .liveliness()
        .declare_subscriber(keys.alive_service(Service::ArmDriver))
        .await
        .map_err(|e| anyhow::anyhow!("cannot watch the liveliness of {target}: {e}"))?;
    let live = if args.into_live_cell {
        vec![]
    } else {
        alive_arm_drivers(&session, &keys).await?
    };
    if !live.is_empty() {
        let _ = session.close().await;
        anyhow::bail!(
            "refusing to replay into cell {target}: its arm driver is alive ({}); its services would act on the replayed samples as on live ones. Replay into another cell with --cell, or, if this cell is meant, --cell {target} --into-live-cell",
            live.join(", ")
        );
    }
    let messages = &plan.messages;
    // One publisher per key. One priority and reliability for all, so the router keeps the
    // recorded order across keys.
    let mut publishers = HashMap::new();
    for m in messages {
        if !publishers.contains_key(m.key.as_str()) {
            let p = session
                .declare_publisher(m.key.clone())
                .encoding(m.raw.encoding.as_str())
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
    let first = messages[0].raw.log_time;
    let span = messages
        .last()
        .map_or(0, |m| m.raw.log_time.saturating_sub(first));
    eprintln!(
        "hrc replay: {} samples on {} keys, {:.1} s recorded in cell {recorded}, into cell {target}, at {}× ",
        messages.len(),
        publishers.len(),
        span as f64 / 1e9,
        args.speed
    );
    let watch = (!args.into_live_cell).then_some(&watch);
    let stop = hrc_node::shutdown::signal();
    tokio::pin!(stop);
    let (mut rounds, mut sent) = (0u64, 0u64);
    loop {
        let start = tokio::time::Instant::now();
        for m in messages {
            let due = Duration::from_secs_f64(
                m.raw.log_time.saturating_sub(first) as f64 / 1e9 / args.speed,
            );
            match wake(start + due, &mut stop, watch).await {
                Wake::Due => {}
                Wake::Stop => return finish(session, rounds, sent).await,
                Wake::ArmDriver(token) => {
                    let _ = session.close().await;
                    anyhow::bail!(
                        "an arm driver came up in cell {target} ({token}): replay stopped after {sent} samples"
                    );
                }
            }
            publishers[m.key.as_str()]
                .put(m.raw.data.as_slice())
                .await
                .map_err(|e| anyhow::anyhow!("cannot publish on {}: {e}", m.key))?;
            sent += 1;
        }
        rounds += 1;
        if !args.repeat {
            return finish(session, rounds, sent).await;
        }
    }
}

/// What ended a wait for the next sample's time.
enum Wake {
    Due,
    Stop,
    /// An arm driver's liveliness token appeared in the target cell (or the watch on it ended).
    ArmDriver(String),
}

/// Wait until `at`, unless stopped first or an arm driver appears on `watch` (when watching).
async fn wake(
    at: tokio::time::Instant,
    stop: &mut std::pin::Pin<&mut impl std::future::Future<Output = ()>>,
    watch: Option<&ArmWatch>,
) -> Wake {
    loop {
        let token = async {
            match watch {
                Some(w) => w.recv_async().await,
                None => std::future::pending().await,
            }
        };
        tokio::select! {
            _ = stop.as_mut() => return Wake::Stop,
            _ = tokio::time::sleep_until(at) => return Wake::Due,
            token = token => match token {
                // A driver going away changes nothing.
                Ok(t) if t.kind() == SampleKind::Delete => {}
                Ok(t) => return Wake::ArmDriver(t.key_expr().to_string()),
                Err(_) => return Wake::ArmDriver("the watch on its liveliness ended".into()),
            },
        }
    }
}

/// The subscriber to the target cell's arm-driver liveliness tokens.
type ArmWatch =
    zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>;

/// The liveliness tokens of the arm drivers alive in `keys`' cell now.
async fn alive_arm_drivers(session: &zenoh::Session, keys: &Keys) -> anyhow::Result<Vec<String>> {
    let key = keys.alive_service(Service::ArmDriver);
    let alive = hrc_node::session::alive_tokens(session, &key, LIVELINESS_TIMEOUT)
        .await
        .with_context(|| format!("cannot ask the bus who is alive on {key}"))?;
    Ok(alive.into_iter().collect())
}

async fn finish(session: zenoh::Session, rounds: u64, sent: u64) -> anyhow::Result<()> {
    println!(
        "replayed {sent} samples ({rounds} time{})",
        if rounds == 1 { "" } else { "s" }
    );
    // Closing flushes what is still queued to the router.
    session
        .close()
        .await
        .map_err(|e| anyhow::anyhow!("closing the session: {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn raw(key: &str) -> hrc_record::read::RawMessage {
        hrc_record::read::RawMessage {
            key: key.into(),
            encoding: "application/octet-stream".into(),
            log_time: 0,
            data: vec![1],
        }
    }

    #[test]
    fn the_recorded_cell_comes_from_the_metadata_or_else_the_keys() {
        let mut rec = Recording {
            messages: vec![raw("hrc/lab-a/human/h1/hand"), raw("hrc/lab-a/clock")],
            ..Recording::default()
        };
        assert_eq!(recorded_cell(&rec).unwrap().as_str(), "lab-a");
        rec.metadata.insert(
            hrc_record::META_RUN.into(),
            [("cell".to_owned(), "lab-b".to_owned())].into(),
        );
        assert_eq!(recorded_cell(&rec).unwrap().as_str(), "lab-b");
        rec.metadata.clear();
        rec.messages.push(raw("hrc/lab-c/clock"));
        let err = recorded_cell(&rec).unwrap_err().to_string();
        assert!(err.contains("lab-a, lab-c"), "{err}");
        assert_eq!(
            default_target(&"cell1".parse().unwrap()).unwrap().as_str(),
            "replay-cell1"
        );
        let long: CellId = "c".repeat(64).parse().unwrap();
        let err = default_target(&long).unwrap_err().to_string();
        assert!(err.contains("--cell"), "{err}");
    }
}
