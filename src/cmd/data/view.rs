//! `hrc view`: the cell in a browser, live from the bus (`--connect`) or from a recording
//! (`--recording FILE.mcap`), served at `--listen` (127.0.0.1:8080).
//!
//! Live, it joins as whoever its credentials say (the read-only observer in the shipped access
//! control). Zenoh's callbacks only queue a sample (bounded: what does not fit is dropped and
//! counted); one task folds the queue into the model, and frames leave at the display rate. The
//! e-stop button exists only with `--allow-estop` and credentials (the operator's): the page asks
//! to confirm, the request goes out as `hrc estop` would send it, and the answer waits for the
//! arm's state to confirm it.

use anyhow::Context as _;
use hrc_msgs::Keys;
use hrc_msgs::msg::EStopMsg;
use hrc_node::wire::{Publisher, Qos};
use hrc_view::playback::{Item, Playback, Timed};
use hrc_view::server::{EStopRequest, FrameMsg, Limits, PageInfo, Server, Stats};
use hrc_view::source::{Live, RATES, Recorded, live_frames, recorded_frames};
use hrc_view::{Model, ViewConfig};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};
use tokio::sync::{mpsc, watch};
use zenoh::sample::SampleKind;

/// Samples queued between the bus and the model; past it, dropped and counted. The soak's load
/// (8 people × 256 goals at 100 Hz, about 2,500 samples a second) fills it in 6 s if the model
/// stopped.
pub const QUEUE: usize = 1 << 14;
/// How long the e-stop's answer waits for the arm's state to show it.
const CONFIRM_WITHIN: Duration = Duration::from_secs(2);

#[derive(clap::Args, Clone, Debug)]
pub struct Args {
    #[command(flatten)]
    bus: crate::cmd::ClientArgs,
    /// Where to serve the page (port 0: any free port, printed).
    #[arg(long, default_value = "127.0.0.1:8080")]
    listen: String,
    /// Play this recording instead of watching the bus.
    #[arg(long, value_name = "FILE.mcap", conflicts_with = "connect")]
    recording: Option<PathBuf>,
    /// The scene the cell runs (the arm's geometry and its separation monitoring); a recording's
    /// own scene, or the built-in cell, if absent.
    #[arg(long)]
    scene: Option<PathBuf>,
    /// Frames a second to the page (1–60).
    #[arg(long, default_value_t = 10.0)]
    rate: f64,
    /// Show an e-stop button; needs credentials that may put on the e-stop key (the operator's).
    /// Engaging is one click; a reset or a resume also needs the operator's token.
    #[arg(long)]
    allow_estop: bool,
    /// The operator's token for resets and resumes from the page, read from this file (keep it 0600: it is not checked);
    /// without it the view makes one at start and prints it.
    #[arg(long, value_name = "FILE", requires = "allow_estop")]
    operator_token_file: Option<PathBuf>,
    /// Samples queued between the bus and the model before the view drops (and counts) them.
    #[arg(long, default_value_t = QUEUE)]
    queue: usize,
    /// Also serve the cell live to Foxglove (the Foxglove WebSocket protocol, read-only) at this
    /// address, e.g. 127.0.0.1:8765 (port 0: any free port, printed). Open it in Foxglove with
    /// "Open connection", ws://ADDR.
    #[arg(long, value_name = "ADDR", conflicts_with = "recording")]
    foxglove: Option<String>,
}

/// How long, once stopping, the view waits for work still on its threads: the bus session may be
/// opening on one of its own, waiting for a router nobody runs, and is not waited for.
const STOP_WITHIN: Duration = Duration::from_millis(500);

pub fn run(args: Args) -> anyhow::Result<()> {
    let runtime = crate::cmd::runtime()?;
    let outcome = runtime.block_on(async {
        // The signal first: watched from the start, before the recording is read or the bus
        // session opened, and answered whatever they are doing.
        tokio::select! {
            biased;
            () = hrc_node::shutdown::signal() => Ok(()),
            r = view(args) => r,
        }
    });
    // Dropping a runtime waits for its blocking threads, one of which may be opening a session
    // that waits for its router forever.
    runtime.shutdown_timeout(STOP_WITHIN);
    outcome
}

async fn view(args: Args) -> anyhow::Result<()> {
    hrc_node::log::init_with_default("warn");
    anyhow::ensure!(
        RATES.contains(&args.rate),
        "--rate must be within {}–{} frames a second",
        RATES.start(),
        RATES.end()
    );
    anyhow::ensure!(args.queue > 0, "--queue must be at least 1");
    if args.allow_estop {
        anyhow::ensure!(
            args.recording.is_none(),
            "--allow-estop: a recording has no arm to stop"
        );
        anyhow::ensure!(
            args.bus.credentials.user.is_some(),
            "--allow-estop needs credentials that may put on the e-stop key: --user operator --password-file FILE"
        );
    }
    let listener = tokio::net::TcpListener::bind(&args.listen)
        .await
        .with_context(|| format!("cannot listen on {}", args.listen))?;
    let addr = listener.local_addr()?;
    // Anyone who reaches the page may press its buttons: with an e-stop, only this machine.
    anyhow::ensure!(
        !args.allow_estop || addr.ip().is_loopback(),
        "--allow-estop serves only on a loopback address (127.0.0.1, not {}): anyone who reaches the page could reset the e-stop; from another machine, forward the port (ssh -L 8080:127.0.0.1:8080 HOST)",
        addr.ip()
    );
    let (tx, rx) = watch::channel(FrameMsg::default());
    let stats = Arc::new(Stats::default());
    let cell = args.bus.cell.to_string();
    let (server, bus) = match &args.recording {
        Some(path) => {
            // Read on a thread of its own, so a signal is answered while a long recording loads.
            let (recorded, scene_name) = {
                let (args, path) = (args.clone(), path.clone());
                tokio::task::spawn_blocking(move || load_recording(&args, &path))
                    .await
                    .context("the thread that reads the recording")??
            };
            let recorded = Arc::new(recorded);
            tokio::spawn(recorded_frames(recorded.clone(), tx, args.rate));
            eprintln!(
                "hrc view: http://{addr}/ (recording {}, scene {scene_name})",
                path.display()
            );
            let info = PageInfo {
                cell,
                source: path.display().to_string(),
                recording: true,
                estop: false,
                rate: args.rate,
                version: env!("CARGO_PKG_VERSION"),
            };
            let server = Server {
                info,
                source: recorded,
                frames: rx,
                estop: None,
                operator_token: None,
                stats,
                limits: Limits::default(),
                foxglove: None,
            };
            (server, None)
        }
        None => {
            let scene = crate::cmd::load_scene(args.scene.as_deref())?;
            let live = Arc::new(Live::new(Model::new(ViewConfig::new(
                args.bus.cell.clone(),
                &scene,
            ))));
            live.with(|m, now| m.set_bus(0, now));
            tokio::spawn(live_frames(live.clone(), tx, args.rate));
            let foxglove = match &args.foxglove {
                Some(addr) => Some(foxglove_frames(addr, live.clone(), args.rate).await?),
                None => None,
            };
            let (estop_tx, estop_rx) = mpsc::channel(4);
            let operator_token = if args.allow_estop {
                Some(operator_token(args.operator_token_file.as_deref())?)
            } else {
                None
            };
            let info = PageInfo {
                cell,
                source: args.bus.connect.join(", "),
                recording: false,
                estop: args.allow_estop,
                rate: args.rate,
                version: env!("CARGO_PKG_VERSION"),
            };
            eprintln!(
                "hrc view: http://{addr}/ (live, the bus at {}{})",
                info.source,
                if args.allow_estop {
                    ", with an e-stop"
                } else {
                    ""
                }
            );
            let server = Server {
                info,
                source: live.clone(),
                frames: rx,
                estop: args.allow_estop.then_some(estop_tx),
                operator_token,
                stats,
                limits: Limits::default(),
                foxglove,
            };
            (server, Some((live, estop_rx)))
        }
    };
    let serve = hrc_view::server::serve(listener, server);
    let bus_side = async {
        match bus {
            Some((live, estop_rx)) => watch_bus(&args, live, estop_rx).await,
            None => std::future::pending().await,
        }
    };
    tokio::select! {
        r = serve => r.context("the web server stopped")?,
        r = bus_side => r?,
    }
    Ok(())
}

/// The live cell to Foxglove at `rate` frames a second, from the same model as the page; its counts
/// for `/api/stats`.
async fn foxglove_frames(
    addr: &str,
    live: Arc<Live>,
    rate: f64,
) -> anyhow::Result<hrc_view::server::StatsHook> {
    let mut fox = hrc_foxglove::live::Live::start(addr).await?;
    eprintln!("hrc view: Foxglove at ws://{} (read-only)", fox.addr());
    let counters = fox.counters();
    tokio::spawn(async move {
        let mut tick = tokio::time::interval(Duration::from_secs_f64(1.0 / rate));
        tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
        loop {
            tick.tick().await;
            // As for the page: no frame is built while nobody watches.
            if !fox.watched() {
                continue;
            }
            let frame = live.frame();
            let now = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_nanos() as u64);
            fox.draw(&frame, now);
        }
    });
    Ok(Arc::new(move || {
        serde_json::to_value(counters.read()).unwrap_or_default()
    }))
}

/// A recording's samples and liveliness, on the recording's clock, and the scene to draw with.
fn load_recording(args: &Args, path: &std::path::Path) -> anyhow::Result<(Recorded, String)> {
    let rec = hrc_record::Recording::open(path)?;
    if let Some(why) = &rec.truncated {
        eprintln!(
            "hrc view: {} ends early ({why}); showing what it holds",
            path.display()
        );
    }
    let (scene, name) = match (&args.scene, rec.scene()) {
        (Some(p), _) => (hrc_scene::Scene::load(p)?, p.display().to_string()),
        (None, Some((name, text))) => (
            hrc_scene::Scene::from_toml(text, name)
                .with_context(|| format!("the scene attached to {}", path.display()))?,
            format!("{name} (attached)"),
        ),
        (None, None) => (hrc_scene::Scene::default(), "built-in".to_owned()),
    };
    let cell = match rec.meta("cell") {
        Some(c) => c
            .parse()
            .with_context(|| format!("the cell named in {}", path.display()))?,
        None => args.bus.cell.clone(),
    };
    let t0 = rec
        .messages
        .iter()
        .map(|m| m.log_time)
        .chain(rec.liveliness.iter().map(|l| l.log_time))
        .min()
        .unwrap_or(0);
    let secs = |ns: u64| ns.saturating_sub(t0) as f64 / 1e9;
    let mut items: Vec<Timed> = rec
        .messages
        .into_iter()
        .map(|m| Timed {
            t: secs(m.log_time),
            item: Item::Sample {
                key: m.key,
                data: m.data,
            },
        })
        .collect();
    items.extend(rec.liveliness.into_iter().map(|l| Timed {
        t: secs(l.log_time),
        item: Item::Liveliness {
            key: l.key,
            alive: l.alive,
        },
    }));
    anyhow::ensure!(!items.is_empty(), "{} holds no samples", path.display());
    let playback = Playback::new(ViewConfig::new(cell, &scene), items);
    Ok((Recorded::new(playback), name))
}

/// The operator's token: the file's first line, or 128 random bits made now and printed (only the
/// person who started the view sees it).
fn operator_token(file: Option<&std::path::Path>) -> anyhow::Result<String> {
    if let Some(file) = file {
        let text = std::fs::read_to_string(file)
            .with_context(|| format!("cannot read the operator token {}", file.display()))?;
        let token = text.lines().next().unwrap_or_default().trim().to_owned();
        anyhow::ensure!(
            token.len() >= 16,
            "the operator token in {} is shorter than 16 characters",
            file.display()
        );
        return Ok(token);
    }
    let mut bytes = [0u8; 16];
    std::io::Read::read_exact(&mut std::fs::File::open("/dev/urandom")?, &mut bytes)
        .context("cannot draw the operator token from /dev/urandom")?;
    let token: String = bytes.iter().map(|b| format!("{b:02x}")).collect();
    eprintln!("hrc view: the operator's token for a reset or a resume from the page: {token}");
    Ok(token)
}

/// The live bus into the model until the session fails: samples, liveliness, whether the bus is
/// reachable; and the page's e-stop requests out, answered at once while there is no bus yet.
async fn watch_bus(
    args: &Args,
    live: Arc<Live>,
    mut estops: mpsc::Receiver<EStopRequest>,
) -> anyhow::Result<()> {
    let keys = Keys::new(&args.bus.cell);
    let opened = tokio::sync::OnceCell::<zenoh::Session>::new();
    let estop = async {
        let mut publishers: BTreeMap<String, Publisher<EStopMsg>> = BTreeMap::new();
        let who = args.bus.credentials.user.clone().unwrap_or_default();
        while let Some(req) = estops.recv().await {
            let answer = match opened.get() {
                Some(session) => {
                    send_estop(session, &keys, &mut publishers, &who, &req, &live).await
                }
                None => Err(anyhow::anyhow!(
                    "not on the bus yet: the router at {} has not admitted this view",
                    args.bus.connect.join(", ")
                )),
            };
            let _ = req.reply.send(answer.map_err(|e| format!("{e:#}")));
        }
        // No e-stop on this page (its sender was never kept): nothing more to do here.
        std::future::pending::<()>().await;
    };
    let bus = async {
        // The page is up already; it says "lost" until the bus answers. Opening a session that
        // waits for its router holds the thread it runs on, so it runs on one of its own.
        let (client, handle) = (args.bus.clone(), tokio::runtime::Handle::current());
        let session = tokio::task::spawn_blocking(move || {
            handle.block_on(crate::cmd::bus_client(&client, None))
        })
        .await
        .context("the bus session's thread")??;
        let session = opened.get_or_init(|| async { session }).await;
        follow(session, &keys, args.queue, &live).await
    };
    tokio::select! {
        r = bus => r,
        () = estop => Ok(()),
    }
}

enum Seen {
    Sample(String, Vec<u8>),
    Liveliness(String, bool),
}

/// Everything of the cell into the model, for as long as the session lives.
async fn follow(
    session: &zenoh::Session,
    keys: &Keys,
    queue: usize,
    live: &Live,
) -> anyhow::Result<()> {
    let (tx, rx) = flume::bounded::<Seen>(queue);
    let dropped = Arc::new(AtomicU64::new(0));
    let offer = {
        let dropped = dropped.clone();
        move |tx: &flume::Sender<Seen>, item: Seen| {
            if tx.try_send(item).is_err() {
                dropped.fetch_add(1, Ordering::Relaxed);
            }
        }
    };
    let (q, give) = (tx.clone(), offer.clone());
    let _samples = session
        .declare_subscriber(keys.all())
        .callback(move |s: zenoh::sample::Sample| {
            let key = s.key_expr().as_str().to_owned();
            give(&q, Seen::Sample(key, s.payload().to_bytes().into_owned()));
        })
        .await
        .map_err(|e| anyhow::anyhow!("cannot subscribe to {}: {e}", keys.all()))?;
    let _alive = session
        .liveliness()
        .declare_subscriber(keys.alive_all())
        .history(true)
        .callback(move |s: zenoh::sample::Sample| {
            let key = s.key_expr().as_str().to_owned();
            offer(&tx, Seen::Liveliness(key, s.kind() == SampleKind::Put));
        })
        .await
        .map_err(|e| anyhow::anyhow!("cannot watch {}: {e}", keys.alive_all()))?;
    let fold = async {
        let mut batch = Vec::new();
        while let Ok(first) = rx.recv_async().await {
            batch.push(first);
            batch.extend(rx.drain());
            live.with(|m, now| {
                for item in batch.drain(..) {
                    match item {
                        // Refused samples are counted in the model and shown on the page.
                        Seen::Sample(key, data) => {
                            let _ = m.ingest(&key, &data, now);
                        }
                        Seen::Liveliness(key, alive) => m.liveliness(&key, alive, now),
                    }
                }
                m.set_dropped(dropped.load(Ordering::Relaxed));
            });
        }
    };
    let reachable = async {
        let mut tick = tokio::time::interval(Duration::from_millis(250));
        loop {
            tick.tick().await;
            let info = session.info();
            let peers = info.routers_zid().await.count() + info.peers_zid().await.count();
            live.with(|m, now| m.set_bus(peers, now));
        }
    };
    tokio::select! {
        () = fold => {}
        () = reachable => {}
    }
    Ok(())
}

/// One e-stop request onto the bus, then the arm's state confirming it.
async fn send_estop(
    session: &zenoh::Session,
    keys: &Keys,
    publishers: &mut BTreeMap<String, Publisher<EStopMsg>>,
    who: &str,
    req: &EStopRequest,
    live: &Live,
) -> anyhow::Result<()> {
    // Only an arm whose state the view has seen: an e-stop key of no arm is a typo, not a stop.
    anyhow::ensure!(
        live.with(|m, _| m.arm_mode(&req.arm).is_some()),
        "no arm {} on this bus has sent its state",
        req.arm
    );
    // An engage on the e-stop key; the operator's reset and resume on the operator's key.
    let key = crate::cmd::estop::key_of(keys, &req.arm, req.action);
    let publisher = match publishers.entry(key.clone()) {
        std::collections::btree_map::Entry::Occupied(p) => p.into_mut(),
        std::collections::btree_map::Entry::Vacant(v) => {
            let p = Publisher::declare(session, key.clone(), Qos::Safety).await?;
            v.insert(p)
        }
    };
    // A clear from the page is for everyone lost (its reason names no one); every other reason is
    // cut to fit, so no user name can make an engage too long to send.
    let reason = match req.action {
        hrc_msgs::msg::EStopAction::Clear => String::new(),
        _ => format!("hrc view ({who})"),
    };
    tracing::warn!(arm = %req.arm, action = ?req.action, "e-stop from the page");
    publisher
        .put(
            hrc_node::clock::unix_now(),
            EStopMsg::new(req.action, &reason),
        )
        .await?;
    let done = |mode| crate::cmd::estop::shown_by(req.action, mode);
    let sent = Instant::now();
    while sent.elapsed() < CONFIRM_WITHIN {
        if live.with(|m, _| m.arm_mode(&req.arm).is_some_and(done)) {
            return Ok(());
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    anyhow::bail!(
        "sent, but {}'s state did not confirm it within {} ms: is its driver running, and may {who} put on {key}?",
        req.arm,
        CONFIRM_WITHIN.as_millis(),
    )
}
