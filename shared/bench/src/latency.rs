//! `hrc bench latency`: how long a hand sample takes to become an arm command, through the services
//! as separate processes on TCP loopback and a router, against a raw zenoh relay chain of the same
//! shape measured in the same run.
//!
//! | phase | first hop | second hop | third hop |
//! |---|---|---|---|
//! | services | `hrc-perception --source synthetic` puts a hand sample | `hrc-intent` puts the belief | `hrc-planner` puts the command |
//! | raw | a source process puts bytes | a relay forwards them | a relay forwards them |
//!
//! In both, the router also fans each hand out to one more process: the arm driver, which takes
//! the hands for its monitor; in the raw chain a sink that takes them and drops them. (The driver
//! also takes the commands, and its 500 Hz state goes to the planner; the raw chain has neither.)
//!
//! Every hop goes through the router, with the QoS of the stream it stands for. `hrc-arm-driver` runs
//! too (the planner holds without robot state) but is not on the measured path. This process is the
//! probe: it subscribes to the first key (seq → the stamp the sample was published with), to the
//! belief key (the first relay's output: it carries the sample's seq) and to the last (the command
//! names the sample's seq), and takes `arrival − stamp` on the system clock that every process
//! shares. The belief key splits each chain in two at the median: to the belief (the first two
//! hops) and belief to command (the third). Samples stamped during the first second are a warm-up
//! and not counted; a sample counted but never named by a command by the end is lost.
//!
//! With `--secure`, the services run a second time through a router of their own with the shipped
//! access control, every process authenticated as its user: what authentication and access
//! control cost, against the open router of the same run.

use anyhow::Context;
use hrc_harness::{Proc, READY_WITHIN, RunBus, SERVICES, beside, percentile, wait_until};
use hrc_msgs::msg::{ArmCommand, HandSample};
use hrc_msgs::{ArmId, HumanId, Keys, Service};
use hrc_node::clock::{Ticker, unix_now};
use hrc_node::session::alive_services;
use hrc_node::wire::Qos;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::{Arc, Mutex};
use std::time::Duration;

#[derive(clap::Args, Debug)]
pub struct LatencyArgs {
    /// Hand samples per second.
    #[arg(long, default_value_t = 100.0)]
    rate: f64,
    /// How long each phase measures, s (after a 1 s warm-up).
    #[arg(long, default_value_t = 10.0)]
    seconds: f64,
    /// Also run the services through a router with the shipped access control, every process
    /// authenticated, and compare.
    #[arg(long)]
    secure: bool,
    /// Also run the services a second time with `hrc record` attached to their router, and
    /// compare: what recording costs the bus.
    #[arg(long)]
    record: bool,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
}

/// A process of the raw chain (started by `hrc bench latency`, not by hand).
#[derive(clap::Args, Debug)]
pub struct RelayArgs {
    /// The router.
    #[arg(long)]
    connect: String,
    /// Forward what arrives on this key; without it, be the source.
    #[arg(long)]
    from: Option<String>,
    /// Where to put; without it (and with `--from`), take and drop, as the arm driver takes the
    /// hands for its monitor and answers none of them.
    #[arg(long)]
    to: Option<String>,
    /// The QoS of the stream this hop stands for.
    #[arg(long, value_parser = ["stream", "latest", "command"])]
    qos: String,
    /// Source: messages per second.
    #[arg(long, default_value_t = 100.0)]
    rate: f64,
    /// The liveliness token to declare once ready.
    #[arg(long)]
    token: String,
}

const WARMUP: f64 = 1.0;
/// After the window, how long a late command may still arrive.
const GRACE: f64 = 0.5;
/// The raw chain's payload: seq, stamp, and padding to a hand sample's size on the wire.
const RAW_PAYLOAD: usize = 44;

#[derive(Debug, Clone, Copy, PartialEq)]
struct Phase {
    samples: usize,
    lost: usize,
    p50_us: f64,
    p99_us: f64,
    max_us: f64,
    /// Where the time goes, at the median: sample to belief (the first two hops: perception →
    /// router → intent → router → probe), and belief to command (the third: → planner → router).
    to_belief_p50_us: f64,
    belief_to_command_p50_us: f64,
}

pub fn latency(args: LatencyArgs) -> anyhow::Result<()> {
    anyhow::ensure!(
        args.rate > 0.0 && args.rate <= 10_000.0,
        "--rate must be in (0, 10000] Hz"
    );
    anyhow::ensure!(
        args.seconds > 0.0 && args.seconds <= 600.0,
        "--seconds must be in (0, 600]"
    );
    let hrc = std::env::current_exe()?;
    let bin_dir = beside(&hrc, &SERVICES)?;
    let pid = std::process::id();
    let open = RunBus::open(&hrc, format!("bench{pid}").parse()?)?;
    let secure = match args.secure {
        true => Some(RunBus::secure(&hrc, format!("bench-acl{pid}").parse()?)?),
        false => None,
    };
    let recorded = match args.record {
        true => Some(RunBus::open(&hrc, format!("bench-rec{pid}").parse()?)?),
        false => None,
    };
    crate::runtime()?.block_on(async {
        let session = crate::observer(&open).await?;
        let raw = raw_phase(&session, &open.endpoint, &args).await?;
        let services = services_phase(&session, &bin_dir, &open, &args, None).await?;
        let secured = match &secure {
            Some(bus) => {
                let session = crate::observer(bus).await?;
                Some(services_phase(&session, &bin_dir, bus, &args, None).await?)
            }
            None => None,
        };
        let with_recorder = match &recorded {
            Some(bus) => {
                let session = crate::observer(bus).await?;
                let file = std::env::temp_dir().join(format!("hrc-bench-{pid}.mcap"));
                let phase =
                    services_phase(&session, &bin_dir, bus, &args, Some((&hrc, &file))).await;
                let _ = std::fs::remove_file(&file);
                Some(phase?)
            }
            None => None,
        };
        report(
            &args,
            &services,
            &raw,
            secured.as_ref(),
            with_recorder.as_ref(),
        );
        Ok(())
    })
}

/// `--json`: one object, the secure run's figures beside the others when there is one.
#[derive(Serialize)]
struct JsonReport {
    rate_hz: f64,
    samples: usize,
    p50_us: f64,
    p99_us: f64,
    max_us: f64,
    raw_p50_us: f64,
    raw_p99_us: f64,
    to_belief_p50_us: f64,
    belief_to_command_p50_us: f64,
    raw_to_belief_p50_us: f64,
    raw_belief_to_command_p50_us: f64,
    ratio_p50: f64,
    ratio_p99: f64,
    lost: usize,
    raw_samples: usize,
    raw_lost: usize,
    #[serde(flatten, skip_serializing_if = "Option::is_none")]
    secure: Option<SecureReport>,
    #[serde(flatten, skip_serializing_if = "Option::is_none")]
    recorded: Option<RecordedReport>,
}

#[derive(Serialize)]
struct RecordedReport {
    recorded_samples: usize,
    recorded_lost: usize,
    recorded_p50_us: f64,
    recorded_p99_us: f64,
    recorded_max_us: f64,
    recorded_ratio_p50: f64,
    recorded_ratio_p99: f64,
}

#[derive(Serialize)]
struct SecureReport {
    secure_samples: usize,
    secure_lost: usize,
    secure_p50_us: f64,
    secure_p99_us: f64,
    secure_max_us: f64,
    secure_ratio_p50: f64,
}

fn report(
    args: &LatencyArgs,
    s: &Phase,
    raw: &Phase,
    secure: Option<&Phase>,
    recorded: Option<&Phase>,
) {
    let (r50, r99) = (s.p50_us / raw.p50_us, s.p99_us / raw.p99_us);
    if args.json {
        let json = serde_json::to_string(&JsonReport {
            rate_hz: args.rate,
            samples: s.samples,
            p50_us: s.p50_us,
            p99_us: s.p99_us,
            max_us: s.max_us,
            raw_p50_us: raw.p50_us,
            raw_p99_us: raw.p99_us,
            to_belief_p50_us: s.to_belief_p50_us,
            belief_to_command_p50_us: s.belief_to_command_p50_us,
            raw_to_belief_p50_us: raw.to_belief_p50_us,
            raw_belief_to_command_p50_us: raw.belief_to_command_p50_us,
            ratio_p50: r50,
            ratio_p99: r99,
            lost: s.lost,
            raw_samples: raw.samples,
            raw_lost: raw.lost,
            secure: secure.map(|p| SecureReport {
                secure_samples: p.samples,
                secure_lost: p.lost,
                secure_p50_us: p.p50_us,
                secure_p99_us: p.p99_us,
                secure_max_us: p.max_us,
                secure_ratio_p50: p.p50_us / s.p50_us,
            }),
            recorded: recorded.map(|p| RecordedReport {
                recorded_samples: p.samples,
                recorded_lost: p.lost,
                recorded_p50_us: p.p50_us,
                recorded_p99_us: p.p99_us,
                recorded_max_us: p.max_us,
                recorded_ratio_p50: p.p50_us / s.p50_us,
                recorded_ratio_p99: p.p99_us / s.p99_us,
            }),
        });
        match json {
            Ok(json) => println!("{json}"),
            Err(e) => eprintln!("hrc bench latency: cannot write the report as JSON: {e}"),
        }
        return;
    }
    println!(
        "hand sample → arm command, {} Hz for {} s, three hops through a router on TCP loopback",
        args.rate, args.seconds
    );
    let rows = [
        ("services", Some(s)),
        ("access control", secure),
        ("with a recorder", recorded),
        ("raw zenoh relays", Some(raw)),
    ];
    for (name, p) in rows {
        let Some(p) = p else { continue };
        println!(
            "  {name:<17} {:>6} samples, {} lost: p50 {:>7.1} µs, p99 {:>7.1} µs, max {:>8.1} µs",
            p.samples, p.lost, p.p50_us, p.p99_us, p.max_us
        );
        println!(
            "  {:<17} hops at p50: to the belief {:>7.1} µs, belief to command {:>7.1} µs",
            "", p.to_belief_p50_us, p.belief_to_command_p50_us
        );
    }
    println!("  services / raw:   p50 {r50:.2}×, p99 {r99:.2}×");
    if let Some(p) = secure {
        println!(
            "  access control / services: p50 {:.2}×, p99 {:.2}×",
            p.p50_us / s.p50_us,
            p.p99_us / s.p99_us
        );
    }
    if let Some(p) = recorded {
        println!(
            "  with a recorder / services: p50 {:.2}×, p99 {:.2}×",
            p.p50_us / s.p50_us,
            p.p99_us / s.p99_us
        );
    }
}

/// The raw chain: source → relay → relay, each a process of its own.
async fn raw_phase(
    session: &zenoh::Session,
    endpoint: &str,
    args: &LatencyArgs,
) -> anyhow::Result<Phase> {
    let run = format!("hrc-bench/{}", std::process::id());
    let key = |k: &str| format!("{run}/{k}");
    let probe = Probe::new();
    let _first = probe
        .subscribe(session, &key("hand"), End::First, raw_decode)
        .await?;
    let _middle = probe
        .subscribe(session, &key("belief"), End::Middle, raw_decode)
        .await?;
    let _last = probe
        .subscribe(session, &key("cmd"), End::Last, raw_decode)
        .await?;
    let hrc = std::env::current_exe()?;
    let relay = |from: Option<&str>, to: Option<&str>, qos: &str, name: &str| {
        let mut a = vec![
            "bench".to_owned(),
            "relay".to_owned(),
            "--connect".to_owned(),
            endpoint.to_owned(),
            "--qos".to_owned(),
            qos.to_owned(),
            "--rate".to_owned(),
            args.rate.to_string(),
            "--token".to_owned(),
            key(&format!("alive/{name}")),
        ];
        if let Some(from) = from {
            a.extend(["--from".to_owned(), key(from)]);
        }
        if let Some(to) = to {
            a.extend(["--to".to_owned(), key(to)]);
        }
        let a: Vec<&str> = a.iter().map(String::as_str).collect();
        Proc::spawn(&hrc, &a)
    };
    let _b = relay(Some("belief"), Some("cmd"), "command", "b")?;
    let _a = relay(Some("hand"), Some("belief"), "latest", "a")?;
    // The router fans each hand out to the arm driver too, in the services' phase: the same here.
    let _sink = relay(Some("hand"), None, "latest", "sink")?;
    wait_for_tokens(session, &key("alive/*"), 3).await?;
    let _source = relay(None, Some("hand"), "stream", "source")?;
    probe.measure(args).await
}

/// The services: perception (synthetic hand), intent, planner, arm driver; with `recorder`
/// (the `hrc` binary and a file), `hrc record` on the same router from before perception starts.
async fn services_phase(
    session: &zenoh::Session,
    bin_dir: &Path,
    bus: &RunBus,
    args: &LatencyArgs,
    recorder: Option<(&Path, &Path)>,
) -> anyhow::Result<Phase> {
    let keys = Keys::new(&bus.cell);
    let human: HumanId = "h1".parse()?;
    let arm: ArmId = "wam".parse()?;
    let probe = Probe::new();
    let _first = probe
        .subscribe(session, &keys.hand(&human), End::First, |bytes| {
            hrc_msgs::decode::<HandSample>(bytes)
                .ok()
                .map(|e| (e.seq, e.stamp))
        })
        .await?;
    let _middle = probe
        .subscribe(session, &keys.belief(&human), End::Middle, |bytes| {
            let env = hrc_msgs::decode::<hrc_msgs::msg::BeliefMsg>(bytes).ok()?;
            Some((env.body.hand_seq, env.stamp))
        })
        .await?;
    let _last = probe
        .subscribe(session, &keys.robot_cmd(&arm), End::Last, |bytes| {
            let env = hrc_msgs::decode::<ArmCommand>(bytes).ok()?;
            env.body.hand_seq.map(|s| (s, env.stamp))
        })
        .await?;
    let svc = |name: &str, user: &str, extra: &[&str]| bus.spawn(&bin_dir.join(name), user, extra);
    let _driver = svc("hrc-arm-driver", "arm-driver", &[])?;
    let _intent = svc("hrc-intent", "intent", &[])?;
    let _planner = svc("hrc-planner", "planner", &["--algorithm", "hindsight"])?;
    let keys2 = keys.clone();
    wait_until(READY_WITHIN, || async {
        let up = alive_services(session, &keys2, Duration::from_millis(300)).await?;
        Ok(up.len() == 3)
    })
    .await?;
    let _recorder = match recorder {
        Some((hrc, file)) => Some(bus.recorder(hrc, file, &[])?),
        None => None,
    };
    let rate = args.rate.to_string();
    let _perception = svc(
        "hrc-perception",
        "perception",
        &["--source", "synthetic", "--rate", &rate],
    )?;
    let phase = probe.measure(args).await?;
    let up = alive_services(session, &keys, Duration::from_millis(300)).await?;
    anyhow::ensure!(
        up.contains(&Service::Planner) && up.contains(&Service::Intent),
        "a service died during the measurement: {up:?} are up"
    );
    Ok(phase)
}

fn raw_decode(bytes: &[u8]) -> Option<(u64, f64)> {
    let seq = u64::from_le_bytes(bytes.get(0..8)?.try_into().ok()?);
    let stamp = f64::from_le_bytes(bytes.get(8..16)?.try_into().ok()?);
    Some((seq, stamp))
}

/// The probe's record: for each seq, when it was published (from the first key), when its belief
/// arrived (on the belief key), and when the first command naming it arrived (on the last key).
#[derive(Default)]
struct Record {
    stamps: BTreeMap<u64, f64>,
    middles: BTreeMap<u64, f64>,
    arrivals: BTreeMap<u64, f64>,
}

/// Which place in the chain a subscription watches.
#[derive(Clone, Copy)]
enum End {
    First,
    /// After the first two hops: the belief (the first relay's output).
    Middle,
    Last,
}

#[derive(Clone)]
struct Probe(Arc<Mutex<Record>>);

impl Probe {
    fn new() -> Self {
        Probe(Arc::new(Mutex::new(Record::default())))
    }

    /// Record what arrives on `key`: `decode` gives (seq, stamp). On the first key the stamp is the
    /// publication time; on the last the arrival time is taken here, in zenoh's callback, before
    /// any queue.
    async fn subscribe(
        &self,
        session: &zenoh::Session,
        key: &str,
        end: End,
        decode: fn(&[u8]) -> Option<(u64, f64)>,
    ) -> anyhow::Result<zenoh::pubsub::Subscriber<()>> {
        let record = self.0.clone();
        session
            .declare_subscriber(key.to_owned())
            .callback(move |sample| {
                let now = unix_now();
                let Some((seq, stamp)) = decode(&sample.payload().to_bytes()) else {
                    return;
                };
                let mut r = record.lock().unwrap_or_else(|e| e.into_inner());
                match end {
                    End::First => {
                        r.stamps.insert(seq, stamp);
                    }
                    End::Middle => {
                        r.middles.entry(seq).or_insert(now);
                    }
                    End::Last => {
                        r.arrivals.entry(seq).or_insert(now);
                    }
                }
            })
            .await
            .map_err(|e| anyhow::anyhow!("{e}"))
    }

    /// Wait for the first sample, then measure: samples stamped within `seconds` after a warm-up.
    async fn measure(&self, args: &LatencyArgs) -> anyhow::Result<Phase> {
        let record = self.0.clone();
        wait_until(READY_WITHIN, || {
            let r = record.clone();
            async move {
                Ok(!r
                    .lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .arrivals
                    .is_empty())
            }
        })
        .await?;
        let from = unix_now() + WARMUP;
        let to = from + args.seconds;
        tokio::time::sleep(Duration::from_secs_f64(WARMUP + args.seconds + GRACE)).await;
        let r = self.0.lock().unwrap_or_else(|e| e.into_inner());
        let window: Vec<(u64, f64)> = r
            .stamps
            .iter()
            .filter(|&(_, &t)| t >= from && t < to)
            .map(|(&s, &t)| (s, t))
            .collect();
        // Seqs missing from the first key's record (dropped before the probe saw them) are lost too.
        let gaps = match (window.first(), window.last()) {
            (Some(a), Some(b)) => (b.0 - a.0 + 1) as usize - window.len(),
            _ => 0,
        };
        let mut us: Vec<f64> = window
            .iter()
            .filter_map(|(s, t)| r.arrivals.get(s).map(|a| (a - t) * 1e6))
            .collect();
        anyhow::ensure!(!us.is_empty(), "no sample went through in the window");
        us.sort_by(f64::total_cmp);
        // Each hop over the samples the probe saw at both its ends.
        let hop = |from: &dyn Fn(u64) -> Option<f64>, to: &BTreeMap<u64, f64>| {
            let mut us: Vec<f64> = window
                .iter()
                .filter_map(|&(s, _)| Some((to.get(&s)? - from(s)?) * 1e6))
                .collect();
            us.sort_by(f64::total_cmp);
            if us.is_empty() {
                f64::NAN
            } else {
                percentile(&us, 0.5)
            }
        };
        Ok(Phase {
            samples: us.len(),
            lost: window.len() - us.len() + gaps,
            p50_us: percentile(&us, 0.5),
            p99_us: percentile(&us, 0.99),
            max_us: percentile(&us, 1.0),
            to_belief_p50_us: hop(&|s| r.stamps.get(&s).copied(), &r.middles),
            belief_to_command_p50_us: hop(&|s| r.middles.get(&s).copied(), &r.arrivals),
        })
    }
}

/// `hrc bench relay`: one process of the raw chain.
pub fn relay(args: RelayArgs) -> anyhow::Result<()> {
    crate::runtime()?.block_on(async {
        let session = client(&args.connect).await?;
        let qos = match args.qos.as_str() {
            "stream" => Qos::Stream,
            "latest" => Qos::Latest,
            _ => Qos::Command,
        };
        let (cc, prio, express) = qos.zenoh();
        let publisher = match &args.to {
            Some(to) => Some(
                session
                    .declare_publisher(to.clone())
                    .congestion_control(cc)
                    .priority(prio)
                    .express(express)
                    .await
                    .map_err(|e| anyhow::anyhow!("{e}"))?,
            ),
            None => None,
        };
        let stop = hrc_node::shutdown::signal();
        tokio::pin!(stop);
        match &args.from {
            Some(from) => {
                let sub = session
                    .declare_subscriber(from.clone())
                    .await
                    .map_err(|e| anyhow::anyhow!("{e}"))?;
                let _token = token(&session, &args.token).await?;
                loop {
                    tokio::select! {
                        _ = &mut stop => break,
                        sample = sub.recv_async() => {
                            let Ok(sample) = sample else { break };
                            if let Some(publisher) = &publisher {
                                publisher.put(sample.payload().clone()).await.map_err(|e| anyhow::anyhow!("{e}"))?;
                            }
                        }
                    }
                }
            }
            None => {
                let publisher = publisher.context("a source needs --to")?;
                let _token = token(&session, &args.token).await?;
                let mut ticker = Ticker::new(unix_now(), 1.0 / args.rate);
                let mut clock = hrc_node::Clock::wall();
                for seq in 1u64.. {
                    tokio::select! {
                        _ = &mut stop => break,
                        _ = clock.sleep_until(ticker.due()) => {}
                    }
                    let mut bytes = [0u8; RAW_PAYLOAD];
                    bytes[0..8].copy_from_slice(&seq.to_le_bytes());
                    bytes[8..16].copy_from_slice(&unix_now().to_le_bytes());
                    publisher
                        .put(bytes.to_vec())
                        .await
                        .map_err(|e| anyhow::anyhow!("{e}"))?;
                    ticker.advance(unix_now());
                }
            }
        }
        Ok(())
    })
}

async fn token(
    session: &zenoh::Session,
    key: &str,
) -> anyhow::Result<zenoh::liveliness::LivelinessToken> {
    session
        .liveliness()
        .declare_token(key.to_owned())
        .await
        .map_err(|e| anyhow::anyhow!("{e}"))
}

/// A client session of the router at `endpoint`, waiting for it.
async fn client(endpoint: &str) -> anyhow::Result<zenoh::Session> {
    crate::client("bench".parse()?, endpoint, hrc_node::Credentials::default()).await
}

async fn wait_for_tokens(session: &zenoh::Session, key: &str, n: usize) -> anyhow::Result<()> {
    wait_until(READY_WITHIN, || async {
        let alive =
            hrc_node::session::alive_tokens(session, key, Duration::from_millis(300)).await?;
        Ok(alive.len() >= n)
    })
    .await
}
