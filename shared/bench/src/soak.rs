//! `hrc soak`: many people and many goals through the services, as a deployment runs them, for a
//! bounded time. Every process is separate: `hrc router` with the shipped access control and fresh
//! credentials, `hrc-perception --source synthetic --humans N` over a generated scene of G goals,
//! `hrc-intent`, `hrc-planner` (hindsight) and `hrc-arm-driver`, each its own authenticated client.
//! This process watches as the observer.
//!
//! It reports, over the window after a warm-up:
//! - hand samples put, and how many never became a belief (lost on the way or never answered);
//! - hand sample → belief latency, over every person's samples;
//! - tick → arm command latency: perception puts every person's sample of one tick with the same
//!   seq, and the planner's command names the newest seq it used; a tick is answered by the first
//!   command naming it or a later one (the planner coalesces what arrived while it planned);
//! - the age of the oldest belief each command used, the beliefs coalesced into commands (plans
//!   skipped), and the commands that held;
//! - commands per second, the longest gap between two, and the arm driver's watchdog stops;
//! - every process's resident memory at the start and the end of the window.

use anyhow::Context as _;
use hrc_harness::{Proc, READY_WITHIN, RunBus, SERVICES, beside, percentile, wait_until};
use hrc_msgs::keys::Key;
use hrc_msgs::msg::{ArmAction, ArmCommand, ArmMode, BeliefMsg, Fault, HandSample, RobotState};
use hrc_msgs::{ArmId, HumanId, Keys};
use hrc_node::clock::unix_now;
use hrc_node::session::alive_services;
use serde::Serialize;
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex};
use std::time::Duration;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// People, each with a synthetic hand.
    #[arg(long, default_value_t = 8)]
    humans: usize,
    /// Goals on the table (a grid), shared by everyone.
    #[arg(long, default_value_t = 256)]
    goals: usize,
    /// Hand samples per second per person.
    #[arg(long, default_value_t = 100.0)]
    rate: f64,
    /// How long to measure, s (after a 2 s warm-up).
    #[arg(long, default_value_t = 60.0)]
    seconds: f64,
    /// Seconds of belief history intent keeps (its `--history-seconds`). The window starts once it
    /// is full, so that resident memory is measured in the steady state.
    #[arg(long, default_value_t = 10.0)]
    history: f64,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
    /// Also run `hrc record` (as the observer) from before perception starts to after the window,
    /// and report what it took: samples and MB a second, drops, and the window's hand samples and
    /// beliefs missing from its file.
    #[arg(long)]
    record: bool,
    /// Also run `hrc view` (as the observer) serving at this address, e.g. 127.0.0.1:8090, and
    /// report what it cost: CPU, memory, samples it dropped, frames its pages skipped.
    #[arg(long, value_name = "ADDR")]
    view: Option<String>,
    /// With --view: the view also serves Foxglove at this address, e.g. 127.0.0.1:8765, with a
    /// client connected that subscribes to every channel; report what it took and what was lost.
    #[arg(long, value_name = "ADDR", requires = "view")]
    foxglove: Option<String>,
}

/// Warm-up after the first command, on top of the history filling.
const WARMUP: f64 = 2.0;
/// After the window, how long a late belief or command may still arrive.
const GRACE: f64 = 0.5;

/// What the observer records.
#[derive(Default)]
struct Record {
    /// (person, seq) → when perception put the sample.
    hands: HashMap<(HumanId, u64), f64>,
    /// (person, hand seq) → when its belief arrived.
    beliefs: HashMap<(HumanId, u64), f64>,
    /// hand seq → when the first command naming it arrived.
    commands: BTreeMap<u64, f64>,
    /// Arrival of every command.
    command_times: Vec<f64>,
    /// Of every command: its belief age (none for a hold), the beliefs coalesced into it, and
    /// whether it held the arm.
    command_info: Vec<(Option<f64>, u32, bool)>,
    /// Every robot state's arrival, and whether the watchdog had stopped the arm in it for want
    /// of a command.
    states: Vec<(f64, bool)>,
}

#[derive(Debug, Serialize)]
struct Report {
    humans: usize,
    goals: usize,
    #[serde(rename = "rate_hz")]
    rate: f64,
    #[serde(rename = "history_s")]
    history: f64,
    seconds: f64,
    hand_samples: usize,
    lost_samples: usize,
    /// Samples the observer missed whose belief came: the observer's loss, not the services'.
    unseen_samples: usize,
    belief_p50_us: f64,
    belief_p99_us: f64,
    belief_max_us: f64,
    ticks: usize,
    ticks_without_command: usize,
    command_p50_us: f64,
    command_p99_us: f64,
    /// Age of the oldest belief a moving command used, ms.
    belief_age_p50_ms: f64,
    belief_age_p99_ms: f64,
    belief_age_max_ms: f64,
    /// Beliefs folded into a command with no plan of their own, over the window.
    coalesced: u64,
    /// Commands that held the arm (no belief used) in the window.
    hold_commands: usize,
    commands_per_s: f64,
    max_command_gap_ms: f64,
    watchdog_states: usize,
    states: usize,
    /// (process, RSS at the start, at the end), MiB; in JSON `{process: {start_mib, end_mib}}`.
    #[serde(serialize_with = "rss_map")]
    rss: Vec<(String, f64, f64)>,
    #[serde(skip_serializing_if = "Option::is_none")]
    recorder: Option<RecorderReport>,
    #[serde(skip_serializing_if = "Option::is_none")]
    view: Option<ViewReport>,
}

/// What `hrc view` took during the window.
#[derive(Debug, Serialize)]
struct ViewReport {
    /// Its CPU time over the window, percent of one core.
    cpu_pct: f64,
    rss_mib: f64,
    /// Samples its queue dropped before its model, and samples its model refused, since it began.
    dropped: u64,
    refused: u64,
    /// Pages that connected, frames sent to them, and frames they skipped (slower than the rate).
    pages: u64,
    frames_sent: u64,
    frames_skipped: u64,
    #[serde(skip_serializing_if = "Option::is_none")]
    foxglove: Option<FoxgloveReport>,
}

/// What the view's Foxglove server sent its one client over the window.
#[derive(Debug, Serialize)]
struct FoxgloveReport {
    /// Channels the client subscribed to.
    channels: u64,
    /// Messages the server gave the SDK, and the client received, over the window and the grace
    /// after it (both read at its end: what is still on its way then counts as lost).
    sent: u64,
    received: u64,
    /// Sent and not received (the SDK's queue dropped them, or they were still in flight).
    lost: u64,
    /// MB a second the client received, over the window and the grace.
    mb_per_s: f64,
    /// Clients the gate dropped (none should be: the one client reads all the time).
    dropped_slow: u64,
    dropped_garbage: u64,
}

/// What `hrc record` took during the window.
#[derive(Debug, Serialize)]
struct RecorderReport {
    /// Samples it wrote whose arrival falls in the window, per second.
    samples_per_s: f64,
    /// Their bytes as they travelled, MB per second.
    bus_mb_per_s: f64,
    /// The file (raw and JSON mirror), MB per second of the recording.
    file_mb_per_s: f64,
    file_mb: f64,
    /// Its CPU time over the window, percent of one core.
    cpu_pct: f64,
    /// Its resident memory at the end of the window, MiB.
    rss_mib: f64,
    /// Samples its queue dropped (written into the file on stop).
    dropped: u64,
    /// Hand samples of the window, and their beliefs, that the observer saw and the file lacks.
    missing_hand_samples: usize,
    missing_beliefs: usize,
}

fn rss_map<S: serde::Serializer>(rss: &[(String, f64, f64)], s: S) -> Result<S::Ok, S::Error> {
    #[derive(Serialize)]
    struct Mib {
        start_mib: f64,
        end_mib: f64,
    }
    s.collect_map(rss.iter().map(|(name, a, b)| {
        (
            name,
            Mib {
                start_mib: *a,
                end_mib: *b,
            },
        )
    }))
}

pub fn run(args: Args) -> anyhow::Result<()> {
    anyhow::ensure!(
        (1..=64).contains(&args.humans),
        "--humans must be in 1..=64"
    );
    anyhow::ensure!(
        (1..=4096).contains(&args.goals),
        "--goals must be in 1..=4096"
    );
    anyhow::ensure!(
        args.rate > 0.0 && args.rate <= 1000.0,
        "--rate must be in (0, 1000] Hz"
    );
    anyhow::ensure!(
        args.seconds > 0.0 && args.seconds <= 3600.0,
        "--seconds must be in (0, 3600]"
    );
    anyhow::ensure!(
        args.history >= 0.0 && args.history <= 600.0,
        "--history must be in [0, 600] s"
    );
    let hrc = std::env::current_exe()?;
    let bin_dir = beside(&hrc, &SERVICES)?;
    let dir = std::env::temp_dir().join(format!("hrc-soak-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let _cleanup = RemoveOnDrop(dir.clone());
    let scene = dir.join("scene.toml");
    std::fs::write(&scene, grid_scene(args.goals))?;
    let bus = RunBus::secure(&hrc, format!("soak{}", std::process::id()).parse()?)?;
    crate::runtime()?.block_on(soak(&args, &bin_dir, &scene, bus))
}

async fn soak(args: &Args, bin_dir: &Path, scene: &Path, mut bus: RunBus) -> anyhow::Result<()> {
    let keys = Keys::new(&bus.cell);
    let arm: ArmId = "wam".parse()?;
    let session = crate::observer(&bus).await?;
    let record = Arc::new(Mutex::new(Record::default()));
    let _subs = observe(&session, &keys, &arm, &record).await?;

    let scene = scene.display().to_string();
    let svc = |name: &str, user: &str, extra: &[&str]| bus.spawn(&bin_dir.join(name), user, extra);
    let driver = svc("hrc-arm-driver", "arm-driver", &[])?;
    let history = args.history.to_string();
    let intent = svc(
        "hrc-intent",
        "intent",
        &["--scene", &scene, "--history-seconds", &history],
    )?;
    let planner = svc(
        "hrc-planner",
        "planner",
        &["--scene", &scene, "--algorithm", "hindsight"],
    )?;
    wait_until(READY_WITHIN, || async {
        Ok(alive_services(&session, &keys, Duration::from_millis(300))
            .await?
            .len()
            == 3)
    })
    .await?;
    let recording = Path::new(&scene).with_file_name("soak.mcap");
    let mut recorder = match args.record {
        true => Some(bus.recorder(&std::env::current_exe()?, &recording, &[])?),
        false => None,
    };
    let mut viewer = match (&args.view, &args.foxglove) {
        (Some(addr), Some(fox)) => {
            Some(bus.viewer(&std::env::current_exe()?, addr, &["--foxglove", fox])?)
        }
        (Some(addr), None) => Some(bus.viewer(&std::env::current_exe()?, addr, &[])?),
        (None, _) => None,
    };
    let taken = Arc::new(hrc_foxglove::client::Taken::default());
    let fox_client = args.foxglove.as_ref().map(|fox| {
        let (url, taken) = (format!("ws://{fox}"), taken.clone());
        tokio::spawn(async move { hrc_foxglove::client::watch(&url, taken).await })
    });
    let (rate, humans) = (args.rate.to_string(), args.humans.to_string());
    let perception = svc(
        "hrc-perception",
        "perception",
        &[
            "--source",
            "synthetic",
            "--scene",
            &scene,
            "--rate",
            &rate,
            "--humans",
            &humans,
        ],
    )?;
    let mut services = vec![
        ("perception", perception),
        ("intent", intent),
        ("planner", planner),
        ("arm-driver", driver),
    ];
    // The first command: everything is flowing.
    wait_until(READY_WITHIN, || {
        let r = record.clone();
        async move {
            Ok(!r
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .commands
                .is_empty())
        }
    })
    .await?;
    tokio::time::sleep(Duration::from_secs_f64(WARMUP + args.history)).await;
    let rss_now = |bus: &mut RunBus, services: &[(&str, Proc)]| -> Vec<Option<u64>> {
        std::iter::once(bus.router().rss_kib())
            .chain(services.iter().map(|(_, p)| p.rss_kib()))
            .collect()
    };
    let from = unix_now();
    let cpu_start = recorder.as_ref().and_then(Proc::cpu_seconds);
    let view_cpu_start = viewer.as_ref().and_then(Proc::cpu_seconds);
    let fox_start = match &args.view {
        Some(addr) if args.foxglove.is_some() => Some(foxglove_counts(addr, &taken)?),
        _ => None,
    };
    let rss_start = rss_now(&mut bus, &services);
    tokio::time::sleep(Duration::from_secs_f64(args.seconds)).await;
    let to = unix_now();
    let rss_end = rss_now(&mut bus, &services);
    // A watcher's CPU over the window (percent of one core) and its memory at its end (MiB).
    let used = |p: &Proc, cpu_start: Option<f64>| {
        let cpu = p.cpu_seconds().zip(cpu_start).map(|(b, a)| b - a);
        let pct = cpu.map_or(f64::NAN, |c| 100.0 * c / (to - from));
        (pct, p.rss_kib().map_or(f64::NAN, |k| k as f64 / 1024.0))
    };
    let recorder_use = recorder.as_ref().map(|p| used(p, cpu_start));
    let view_use = viewer.as_ref().map(|p| used(p, view_cpu_start));
    let mut view_counts = match &args.view {
        Some(addr) => Some(view_counts(addr)?),
        None => None,
    };
    if let (Some(addr), Some(start), Some(v)) = (&args.view, fox_start, view_counts.as_mut()) {
        // The grace: the view publishes on, and what was on its way at the window's end arrives.
        tokio::time::sleep(Duration::from_secs_f64(GRACE)).await;
        let end = foxglove_counts(addr, &taken)?;
        let (sent, received) = (end.sent - start.sent, end.received - start.received);
        v.foxglove = Some(FoxgloveReport {
            channels: taken.channels.load(Ordering::Relaxed),
            sent,
            received,
            lost: sent.saturating_sub(received),
            mb_per_s: (end.bytes - start.bytes) as f64 / 1e6 / (to - from + GRACE),
            dropped_slow: end.dropped_slow,
            dropped_garbage: end.dropped_garbage,
        });
    }
    if let Some(task) = fox_client {
        anyhow::ensure!(
            !task.is_finished(),
            "the Foxglove client stopped during the soak: {:?}",
            task.await
        );
        task.abort();
    }
    tokio::time::sleep(Duration::from_secs_f64(GRACE)).await;
    anyhow::ensure!(bus.router().running(), "the router exited during the soak");
    for (name, p) in &mut services {
        anyhow::ensure!(p.running(), "{name} exited during the soak");
    }
    let mib = |k: Option<u64>| k.map_or(f64::NAN, |k| k as f64 / 1024.0);
    let rss = std::iter::once("router")
        .chain(services.iter().map(|(name, _)| *name))
        .zip(rss_start.iter().zip(&rss_end))
        .map(|(name, (a, b))| (name.to_string(), mib(*a), mib(*b)))
        .collect();
    let mut report = {
        let r = record.lock().unwrap_or_else(|e| e.into_inner());
        summarise(args, &r, from, to, rss)?
    };
    if let Some(mut p) = recorder.take() {
        anyhow::ensure!(p.running(), "the recorder exited during the soak");
        let status = p.interrupt(Duration::from_secs(120))?;
        anyhow::ensure!(status.success(), "the recorder failed: {status}");
        let r = record.lock().unwrap_or_else(|e| e.into_inner());
        let mut rec = recorded(&recording, &keys, &r, from, to)?;
        (rec.cpu_pct, rec.rss_mib) = recorder_use.unwrap_or((f64::NAN, f64::NAN));
        report.recorder = Some(rec);
    }
    if let (Some(mut p), Some(mut v), Some((cpu_pct, rss_mib))) =
        (viewer.take(), view_counts, view_use)
    {
        anyhow::ensure!(p.running(), "the view exited during the soak");
        (v.cpu_pct, v.rss_mib) = (cpu_pct, rss_mib);
        report.view = Some(v);
        let _ = p.interrupt(Duration::from_secs(10));
    }
    print(args, &report);
    let _ = session.close().await;
    Ok(())
}

/// The observer's subscriptions, recording into `record` in zenoh's callbacks.
async fn observe(
    session: &zenoh::Session,
    keys: &Keys,
    arm: &ArmId,
    record: &Arc<Mutex<Record>>,
) -> anyhow::Result<Vec<zenoh::pubsub::Subscriber<()>>> {
    let z = |e: zenoh::Error| anyhow::anyhow!("{e}");
    let mut subs = vec![];
    {
        let (r, keys) = (record.clone(), keys.clone());
        subs.push(
            session
                .declare_subscriber(keys.hands())
                .callback(move |s| {
                    let Some(Key::Hand(human)) = keys.parse(s.key_expr().as_str()) else {
                        return;
                    };
                    let Ok(env) = hrc_msgs::decode::<HandSample>(&s.payload().to_bytes()) else {
                        return;
                    };
                    with(&r, &mut |rec| {
                        rec.hands.insert((human.clone(), env.seq), env.stamp);
                    });
                })
                .await
                .map_err(z)?,
        );
    }
    {
        let r = record.clone();
        subs.push(
            session
                .declare_subscriber(keys.beliefs())
                .callback(move |s| {
                    let now = unix_now();
                    let Ok(env) = hrc_msgs::decode::<BeliefMsg>(&s.payload().to_bytes()) else {
                        return;
                    };
                    with(&r, &mut |rec| {
                        rec.beliefs
                            .entry((env.body.human.clone(), env.body.hand_seq))
                            .or_insert(now);
                    });
                })
                .await
                .map_err(z)?,
        );
    }
    {
        let r = record.clone();
        subs.push(
            session
                .declare_subscriber(keys.robot_cmd(arm))
                .callback(move |s| {
                    let now = unix_now();
                    let Ok(env) = hrc_msgs::decode::<ArmCommand>(&s.payload().to_bytes()) else {
                        return;
                    };
                    with(&r, &mut |rec| {
                        rec.command_times.push(now);
                        rec.command_info.push((
                            env.body.belief_age,
                            env.body.coalesced,
                            env.body.action == ArmAction::Hold,
                        ));
                        if let Some(seq) = env.body.hand_seq {
                            rec.commands.entry(seq).or_insert(now);
                        }
                    });
                })
                .await
                .map_err(z)?,
        );
    }
    {
        let r = record.clone();
        subs.push(
            session
                .declare_subscriber(keys.robot_state(arm))
                .callback(move |s| {
                    let now = unix_now();
                    let Ok(env) = hrc_msgs::decode::<RobotState>(&s.payload().to_bytes()) else {
                        return;
                    };
                    let watchdog = env.body.mode == ArmMode::Holding
                        && env.body.fault.as_ref().is_some_and(Fault::is_watchdog);
                    with(&r, &mut |rec| rec.states.push((now, watchdog)));
                })
                .await
                .map_err(z)?,
        );
    }
    Ok(subs)
}

fn summarise(
    args: &Args,
    r: &Record,
    from: f64,
    to: f64,
    rss: Vec<(String, f64, f64)>,
) -> anyhow::Result<Report> {
    // Every sample put in the window, by person; seqs the observer never saw are lost too.
    let mut by_human: BTreeMap<&HumanId, Vec<(u64, f64)>> = BTreeMap::new();
    for ((h, seq), &t) in &r.hands {
        if t >= from && t < to {
            by_human.entry(h).or_default().push((*seq, t));
        }
    }
    let (mut expected, mut lost, mut unseen) = (0usize, 0usize, 0usize);
    let mut belief_us = vec![];
    // seq → the earliest stamp of that tick, over everyone.
    let mut ticks: BTreeMap<u64, f64> = BTreeMap::new();
    for (h, samples) in &mut by_human {
        samples.sort_by_key(|s| s.0);
        let (first, last) = (samples[0].0, samples[samples.len() - 1].0);
        let stamps: HashMap<u64, f64> = samples.iter().copied().collect();
        // Every seq in the range was put; a sample the observer itself missed still counts as
        // delivered if its belief came.
        for seq in first..=last {
            expected += 1;
            let belief = r.beliefs.get(&((*h).clone(), seq));
            match (stamps.get(&seq), belief) {
                (Some(&t), Some(a)) => {
                    belief_us.push((a - t) * 1e6);
                    let tick = ticks.entry(seq).or_insert(t);
                    *tick = tick.min(t);
                }
                (None, Some(_)) => unseen += 1,
                (_, None) => lost += 1,
            }
        }
    }
    anyhow::ensure!(!belief_us.is_empty(), "no belief in the window");
    belief_us.sort_by(f64::total_cmp);
    // A tick is answered by the first command that names it or a newer one.
    let mut answered: BTreeMap<u64, f64> = BTreeMap::new();
    let mut earliest = f64::INFINITY;
    for (&seq, &a) in r.commands.iter().rev() {
        earliest = earliest.min(a);
        answered.insert(seq, earliest);
    }
    let mut command_us: Vec<f64> = ticks
        .iter()
        .filter_map(|(seq, t)| answered.range(seq..).next().map(|(_, a)| (a - t) * 1e6))
        .collect();
    command_us.sort_by(f64::total_cmp);
    let window: Vec<(f64, Option<f64>, u32, bool)> = r
        .command_times
        .iter()
        .zip(&r.command_info)
        .filter(|(t, _)| **t >= from && **t < to)
        .map(|(&t, &(age, coalesced, hold))| (t, age, coalesced, hold))
        .collect();
    let in_window: Vec<f64> = window.iter().map(|c| c.0).collect();
    let mut ages_ms: Vec<f64> = window.iter().filter_map(|c| c.1).map(|a| a * 1e3).collect();
    ages_ms.sort_by(f64::total_cmp);
    let max_gap = in_window
        .windows(2)
        .map(|w| w[1] - w[0])
        .fold(0.0, f64::max);
    let states: Vec<&(f64, bool)> = r
        .states
        .iter()
        .filter(|s| s.0 >= from && s.0 < to)
        .collect();
    Ok(Report {
        humans: args.humans,
        goals: args.goals,
        rate: args.rate,
        history: args.history,
        seconds: to - from,
        hand_samples: expected,
        lost_samples: lost,
        unseen_samples: unseen,
        belief_p50_us: percentile(&belief_us, 0.5),
        belief_p99_us: percentile(&belief_us, 0.99),
        belief_max_us: percentile(&belief_us, 1.0),
        ticks: ticks.len(),
        ticks_without_command: ticks.len() - command_us.len(),
        command_p50_us: percentile(&command_us, 0.5),
        command_p99_us: percentile(&command_us, 0.99),
        belief_age_p50_ms: percentile(&ages_ms, 0.5),
        belief_age_p99_ms: percentile(&ages_ms, 0.99),
        belief_age_max_ms: percentile(&ages_ms, 1.0),
        coalesced: window.iter().map(|c| u64::from(c.2)).sum(),
        hold_commands: window.iter().filter(|c| c.3).count(),
        commands_per_s: in_window.len() as f64 / (to - from),
        max_command_gap_ms: max_gap * 1e3,
        watchdog_states: states.iter().filter(|s| s.1).count(),
        states: states.len(),
        rss,
        recorder: None,
        view: None,
    })
}

/// The view's counts, from its own API.
fn view_counts(addr: &str) -> anyhow::Result<ViewReport> {
    let frame = http_get_json(addr, "/api/frame")?;
    let stats = http_get_json(addr, "/api/stats")?;
    let n = |v: &serde_json::Value, k: &str| v[k].as_u64().unwrap_or(0);
    Ok(ViewReport {
        cpu_pct: f64::NAN,
        rss_mib: f64::NAN,
        dropped: n(&frame, "dropped"),
        refused: n(&frame, "refused"),
        pages: n(&stats, "pages"),
        frames_sent: n(&stats, "frames_sent"),
        frames_skipped: n(&stats, "frames_skipped"),
        foxglove: None,
    })
}

/// The Foxglove server's counts (through the view's API) and the client's, at one moment.
#[derive(Clone, Copy)]
struct FoxgloveCounts {
    sent: u64,
    received: u64,
    bytes: u64,
    dropped_slow: u64,
    dropped_garbage: u64,
}

fn foxglove_counts(
    addr: &str,
    taken: &hrc_foxglove::client::Taken,
) -> anyhow::Result<FoxgloveCounts> {
    let stats = http_get_json(addr, "/api/stats")?;
    let fox = &stats["foxglove"];
    anyhow::ensure!(fox.is_object(), "the view at {addr} serves no Foxglove");
    let n = |k: &str| fox[k].as_u64().unwrap_or(0);
    Ok(FoxgloveCounts {
        sent: n("messages"),
        received: taken.messages.load(Ordering::Relaxed),
        bytes: taken.bytes.load(Ordering::Relaxed),
        dropped_slow: n("dropped_slow"),
        dropped_garbage: n("dropped_garbage"),
    })
}

/// `GET path` of the HTTP server at `addr`: its JSON body (HTTP/1.0, so the body ends the
/// connection; enough for our own server, and no HTTP client in the build for it).
fn http_get_json(addr: &str, path: &str) -> anyhow::Result<serde_json::Value> {
    use std::io::{Read as _, Write as _};
    let what = || format!("the view at {addr}{path}");
    let mut s = std::net::TcpStream::connect(addr).with_context(what)?;
    s.set_read_timeout(Some(Duration::from_secs(10)))?;
    write!(s, "GET {path} HTTP/1.0\r\nHost: {addr}\r\n\r\n").with_context(what)?;
    let mut reply = Vec::new();
    s.read_to_end(&mut reply).with_context(what)?;
    let reply = String::from_utf8_lossy(&reply);
    let (_, body) = reply
        .split_once("\r\n\r\n")
        .ok_or_else(|| anyhow::anyhow!("{}: no HTTP reply", what()))?;
    serde_json::from_str(body).with_context(what)
}

/// What the recording holds of the window, against what the observer saw.
fn recorded(
    path: &Path,
    keys: &Keys,
    r: &Record,
    from: f64,
    to: f64,
) -> anyhow::Result<RecorderReport> {
    let file_mb = std::fs::metadata(path)?.len() as f64 / 1e6;
    let rec = hrc_record::Recording::open(path)?;
    anyhow::ensure!(
        rec.truncated.is_none(),
        "the recorder did not finish its file"
    );
    let dropped = rec
        .metadata
        .get(hrc_record::META_RECORDER)
        .and_then(|m| m.get("dropped"))
        .and_then(|d| d.parse().ok())
        .ok_or_else(|| anyhow::anyhow!("the recording has no recorder counts"))?;
    let (mut samples, mut bytes) = (0usize, 0usize);
    let (mut hands, mut beliefs) = (
        std::collections::HashSet::new(),
        std::collections::HashSet::new(),
    );
    let window = (from * 1e9) as u64..(to * 1e9) as u64;
    for m in &rec.messages {
        if window.contains(&m.log_time) {
            samples += 1;
            bytes += m.data.len();
        }
        match keys.parse(&m.key) {
            Some(Key::Hand(h)) => {
                if let Ok(e) = hrc_msgs::decode::<HandSample>(&m.data) {
                    hands.insert((h, e.seq));
                }
            }
            Some(Key::Belief(h)) => {
                if let Ok(e) = hrc_msgs::decode::<BeliefMsg>(&m.data) {
                    beliefs.insert((h, e.body.hand_seq));
                }
            }
            _ => {}
        }
    }
    let in_window = |t: f64| t >= from && t < to;
    let secs = to - from;
    let span = match (rec.messages.first(), rec.messages.last()) {
        (Some(a), Some(b)) => (b.log_time.saturating_sub(a.log_time) as f64 / 1e9).max(1e-9),
        _ => secs,
    };
    Ok(RecorderReport {
        cpu_pct: f64::NAN,
        rss_mib: f64::NAN,
        samples_per_s: samples as f64 / secs,
        bus_mb_per_s: bytes as f64 / 1e6 / secs,
        file_mb_per_s: file_mb / span,
        file_mb,
        dropped,
        missing_hand_samples: r
            .hands
            .iter()
            .filter(|(k, t)| in_window(**t) && !hands.contains(*k))
            .count(),
        missing_beliefs: r
            .beliefs
            .iter()
            .filter(|(k, t)| in_window(**t) && !beliefs.contains(*k))
            .count(),
    })
}

fn print(args: &Args, r: &Report) {
    if args.json {
        match serde_json::to_string(r) {
            Ok(json) => println!("{json}"),
            Err(e) => eprintln!("hrc soak: cannot write the report as JSON: {e}"),
        }
        return;
    }
    println!(
        "soak: {} people × {} goals at {} Hz for {:.1} s, every service its own process, through a router with access control",
        r.humans, r.goals, r.rate, r.seconds
    );
    println!(
        "  (the window began once intent's {} s of belief history had filled)",
        r.history
    );
    println!(
        "  hand samples   {:>8} put, {} never became a belief ({} the observer missed became one)",
        r.hand_samples, r.lost_samples, r.unseen_samples
    );
    println!(
        "  hand → belief  p50 {:>8.1} µs, p99 {:>8.1} µs, max {:>9.1} µs",
        r.belief_p50_us, r.belief_p99_us, r.belief_max_us
    );
    println!(
        "  tick → command p50 {:>8.1} µs, p99 {:>8.1} µs; {} of {} ticks answered by no command",
        r.command_p50_us, r.command_p99_us, r.ticks_without_command, r.ticks
    );
    println!(
        "  belief age     p50 {:>8.1} ms, p99 {:>8.1} ms, max {:>9.1} ms (the oldest belief a command used); {} beliefs coalesced (plans skipped), {} holds",
        r.belief_age_p50_ms, r.belief_age_p99_ms, r.belief_age_max_ms, r.coalesced, r.hold_commands
    );
    println!(
        "  commands       {:.1} per s, longest gap {:.1} ms; {} of {} robot states a watchdog stop",
        r.commands_per_s, r.max_command_gap_ms, r.watchdog_states, r.states
    );
    if let Some(rec) = &r.recorder {
        println!(
            "  recorder       {:.0} samples/s, {:.2} MB/s off the bus, {:.2} MB/s to disk ({:.0} MB), {:.0} % of a core, {:.0} MiB; {} dropped; {} hand samples and {} beliefs of the window missing from the file",
            rec.samples_per_s,
            rec.bus_mb_per_s,
            rec.file_mb_per_s,
            rec.file_mb,
            rec.cpu_pct,
            rec.rss_mib,
            rec.dropped,
            rec.missing_hand_samples,
            rec.missing_beliefs
        );
    }
    if let Some(v) = &r.view {
        println!(
            "  view           {:.0} % of a core, {:.0} MiB; {} samples dropped, {} refused; {} pages, {} frames sent, {} skipped",
            v.cpu_pct, v.rss_mib, v.dropped, v.refused, v.pages, v.frames_sent, v.frames_skipped
        );
        if let Some(f) = &v.foxglove {
            println!(
                "  foxglove       1 client on {} channels: {} messages sent, {} received, {} lost; {:.2} MB/s; clients dropped: {} slow, {} garbage",
                f.channels,
                f.sent,
                f.received,
                f.lost,
                f.mb_per_s,
                f.dropped_slow,
                f.dropped_garbage
            );
        }
    }
    println!("  resident memory, start → end of the window:");
    for (name, a, b) in &r.rss {
        println!(
            "    {name:<11} {a:>7.1} MiB → {b:>7.1} MiB ({:+.1} MiB)",
            b - a
        );
    }
}

/// The scene of the soak: `n` goals in a grid on the table in front of the arm.
fn grid_scene(n: usize) -> String {
    let side = (n as f64).sqrt().ceil() as usize;
    let mut s = String::from("# hrc soak: a grid of goals on the table.\n");
    for i in 0..n {
        let (row, col) = (i / side, i % side);
        let step = |k: usize, lo: f64, hi: f64| {
            if side <= 1 {
                (lo + hi) / 2.0
            } else {
                lo + (hi - lo) * k as f64 / (side - 1) as f64
            }
        };
        let (x, y) = (step(row, 0.45, 0.75), step(col, -0.45, 0.45));
        s.push_str(&format!(
            "[[goals]]\nname = \"g{i:04}\"\nposition = [{x:.4}, {y:.4}, -0.30]\n"
        ));
    }
    s
}

/// Update the record (a poisoned lock still holds good data: no callback panics half-way).
fn with(r: &Mutex<Record>, f: &mut dyn FnMut(&mut Record)) {
    f(&mut r.lock().unwrap_or_else(|e| e.into_inner()));
}

/// A directory removed when dropped.
struct RemoveOnDrop(PathBuf);

impl Drop for RemoveOnDrop {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_grid_scene_loads_with_every_goal() {
        for n in [1, 2, 5, 256] {
            let scene = hrc_scene::Scene::from_toml(&grid_scene(n), "grid").unwrap();
            assert_eq!(scene.goals.len(), n);
        }
    }
}
