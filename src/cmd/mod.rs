//! The subcommands, one module each.

/// `print!` to standard output that hands a closed pipe (`hrc study | head`) back as an error,
/// for `main` to end on quietly, where `print!` panics.
macro_rules! out {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        write!(std::io::stdout(), $($arg)*)
    }};
}

/// [`out!`] with a newline, as `println!`.
macro_rules! outln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        writeln!(std::io::stdout(), $($arg)*)
    }};
}

mod analyze;
mod belief;
mod bench;
mod calibrate;
mod clock;
mod compare;
mod completion;
mod credentials;
mod estop;
mod health;
mod latency;
mod predict;
mod record;
mod replay;
mod router;
mod run;
mod soak;
mod study;
mod task;
mod trial;
mod view;

use anyhow::Context as _;
use clap::{Parser, Subcommand};
use hrc_scene::Scene;
use std::path::{Path, PathBuf};

#[derive(Parser, Debug)]
#[command(
    name = "hrc",
    version,
    about = "Human-robot shared-workspace collaboration via hindsight optimisation"
)]
pub struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// The whole stack in one process on the simulated cell (the default): one trial per algorithm.
    Run(run::Args),
    /// The paper's within-subjects study on the simulated cell.
    Study(study::Args),
    /// The study with each rule beyond the paper switched off, one at a time, then all together.
    Ablation(compare::AblationArgs),
    /// The study on several scenes (other people, another tracker), one row each.
    Compare(compare::CompareArgs),
    /// The completion detector against the simulated people's true ties: precision, recall, delay.
    Completion(completion::Args),
    /// Goal probabilities for a recorded hand track, as CSV on stdout.
    Predict(predict::Args),
    /// Fit the predictor to labelled reaches; compare its models on reaches held out.
    Calibrate(calibrate::Args),
    /// Labelled tracks of a noisy-rational reacher with a known beta, to calibrate on.
    Tracks(calibrate::TracksArgs),
    /// One simulated trial: its task events and metrics, optionally a per-tick trace.
    Trial(trial::Args),
    /// The current belief over a person's goals, from the bus.
    Belief(belief::Args),
    /// A zenoh router for a cell whose services run as separate processes.
    Router(router::Args),
    /// Engage an arm's e-stop (latched), or reset it as the operator, and wait for the arm to confirm.
    Estop(estop::Args),
    /// The operator's go-ahead after an e-stop reset or a driver start: the arm follows the planner again.
    Resume(estop::ResumeArgs),
    /// Tell the cell a goal is done (a person tied it, or it was stamped by other means).
    #[command(subcommand)]
    Task(task::Task),
    /// Is the bus up, and which services are on it (exit 1 if a required one is not).
    Health(health::Args),
    /// Publish the cell's accelerated simulation clock.
    Clock(clock::Args),
    /// Make the cell's credentials: a password per user and the router's dictionary.
    Credentials(credentials::Args),
    /// Many people and goals through the services, with access control, for a bounded time:
    /// dropped samples, latency percentiles, resident memory.
    Soak(soak::Args),
    /// Everything of one cell on the bus, into an MCAP file (raw envelopes and a JSON mirror).
    Record(record::Args),
    /// A recording's samples back onto the bus, in order, at their recorded spacing, into a cell
    /// of its own (`replay-<recorded cell>`) unless `--cell` names one; never into a cell whose arm
    /// driver is alive unless named with `--into-live-cell`; never e-stops, resets or task input.
    Replay(replay::Args),
    /// The paper's metrics from recordings; with --study, the study's files from a manifest of them.
    Analyze(analyze::Args),
    /// The cell in a browser: live from the bus, or a recording played back.
    View(view::Args),
    /// The project's own benchmarks.
    #[command(subcommand)]
    Bench(bench::Bench),
}

pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Some(Command::Run(args)) => run::run(args),
        Some(Command::Study(args)) => study::run(args),
        Some(Command::Ablation(args)) => compare::run_ablation(args),
        Some(Command::Compare(args)) => compare::run_compare(args),
        Some(Command::Predict(args)) => predict::run(args),
        Some(Command::Calibrate(args)) => calibrate::run(args),
        Some(Command::Tracks(args)) => calibrate::run_tracks(args),
        Some(Command::Completion(args)) => completion::run(args),
        Some(Command::Trial(args)) => trial::run(args),
        Some(Command::Belief(args)) => belief::run(args),
        Some(Command::Router(args)) => router::run(args),
        Some(Command::Clock(args)) => clock::run(args),
        Some(Command::Credentials(args)) => credentials::run(args),
        Some(Command::Health(args)) => health::run(args),
        Some(Command::Estop(args)) => estop::run(args),
        Some(Command::Resume(args)) => estop::run_resume(args),
        Some(Command::Task(t)) => task::run(t),
        Some(Command::Soak(args)) => soak::run(args),
        Some(Command::Record(args)) => record::run(args),
        Some(Command::Analyze(args)) => analyze::run(args),
        Some(Command::Replay(args)) => replay::run(args),
        Some(Command::View(args)) => view::run(args),
        Some(Command::Bench(b)) => bench::run(b),
        None => run::run(run::Args::default()),
    }
}

/// The async runtime of the commands that talk on the bus (zenoh needs a multi-thread runtime).
fn runtime() -> anyhow::Result<tokio::runtime::Runtime> {
    Ok(tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?)
}

/// How a command-line tool reaches the bus: the same flags and `HRC_*` variables as the services.
#[derive(clap::Args, Clone, Debug)]
struct ClientArgs {
    #[arg(long, default_value = "cell1", env = "HRC_CELL")]
    cell: hrc_msgs::CellId,
    /// Where the bus is, e.g. tcp/10.0.0.1:7447 (a router, or `hrc run --listen`).
    #[arg(long, short = 'e', env = "HRC_CONNECT", value_delimiter = ',')]
    connect: Vec<String>,
    /// A zenoh configuration file for this client (TLS, or where the router is).
    #[arg(long, value_name = "FILE", env = "HRC_ZENOH_CONFIG")]
    config: Option<PathBuf>,
    #[command(flatten)]
    credentials: hrc_node::Credentials,
}

impl ClientArgs {
    /// A client of the router at `endpoint`, with no file and no credentials.
    fn at(cell: hrc_msgs::CellId, endpoint: &str) -> Self {
        Self {
            cell,
            connect: vec![endpoint.to_owned()],
            config: None,
            credentials: hrc_node::Credentials::default(),
        }
    }
}

/// A command-line tool's session on the bus: a client of the router at `connect`, with the zenoh
/// configuration file and the credentials if given, waiting at most `timeout_ms` for it, or for as
/// long as it takes with `None` (a long-running tool started before its router).
async fn bus_client(args: &ClientArgs, timeout_ms: Option<u64>) -> anyhow::Result<zenoh::Session> {
    // The configuration file may say where the router is (the compose stack's clock does).
    anyhow::ensure!(
        !args.connect.is_empty() || args.config.is_some(),
        "--connect ENDPOINT: where the bus is (e.g. tcp/127.0.0.1:7447)"
    );
    let mut common = hrc_node::CommonArgs::local(args.cell.clone());
    common.config.clone_from(&args.config);
    common.mode = Some("client".into());
    common.connect.clone_from(&args.connect);
    common.credentials = args.credentials.clone();
    let timeout = timeout_ms.map_or(-1, |ms| i64::try_from(ms).unwrap_or(i64::MAX));
    common.cfg = vec![format!("connect/timeout_ms:{timeout}")];
    zenoh::open(hrc_node::session::zenoh_config(&common)?)
        .await
        .map_err(|e| {
            anyhow::anyhow!(
                "the bus at {} does not answer or refused us: {e}",
                args.connect.join(", ")
            )
        })
}

/// A session of this process on a harness's bus, as the observer when it is secure; waits for the
/// router.
async fn observer(bus: &hrc_harness::RunBus) -> anyhow::Result<zenoh::Session> {
    let mut me = ClientArgs::at(bus.cell.clone(), &bus.endpoint);
    if let Some((user, file)) = bus.credentials("observer") {
        me.credentials.user = Some(user);
        me.credentials.password_file = Some(file);
    }
    bus_client(&me, None).await
}

/// Which study: its size and its seed, as `hrc study`, `ablation`, `compare` and `bench study` take
/// them.
#[derive(clap::Args, Clone, Debug)]
struct StudyPick {
    /// Simulated participants (the paper had 28).
    #[arg(long, default_value_t = 28)]
    participants: usize,
    /// Seed of everything random in the study.
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

impl StudyPick {
    /// The study on `threads` worker threads (every core if `None`; results do not depend on it).
    fn config(&self, threads: Option<usize>) -> anyhow::Result<hrc_sim::study::StudyConfig> {
        anyhow::ensure!(self.participants > 0, "--participants must be at least 1");
        Ok(hrc_sim::study::StudyConfig {
            participants: self.participants,
            seed: self.seed,
            threads: threads
                .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())),
        })
    }
}

/// The scene from `path`, or the built-in gift-wrapping cell.
fn load_scene(path: Option<&Path>) -> anyhow::Result<Scene> {
    match path {
        Some(p) => Ok(Scene::load(p)?),
        None => Ok(Scene::default()),
    }
}

fn write_file(dir: &Path, name: &str, contents: &str) -> anyhow::Result<PathBuf> {
    let path = dir.join(name);
    std::fs::write(&path, contents).with_context(|| format!("cannot write {}", path.display()))?;
    Ok(path)
}
