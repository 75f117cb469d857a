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

mod belief;
mod bench;
mod cell;
mod data;
pub(crate) mod estop;
mod people;
mod predictor;
mod run;
mod sim;
mod task;

use anyhow::Context as _;
use clap::{Parser, Subcommand};
use hrc_scene::Scene;
use std::ffi::OsString;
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

/// The operator's commands at the top; everything else in seven groups.
#[derive(Subcommand, Debug)]
enum Command {
    /// The whole stack in one process on the simulated cell (the default): one trial per algorithm.
    Run(run::Args),
    /// Engage an arm's e-stop (latched), or reset it as the operator, and wait for the arm to confirm.
    Estop(estop::Args),
    /// The operator's go-ahead after an e-stop reset or a driver start: the arm follows the planner again.
    Resume(estop::ResumeArgs),
    /// Tell the cell a goal is done (a person tied it, or it was stamped by other means).
    #[command(subcommand)]
    Task(task::Task),
    /// The current belief over a person's goals, from the bus.
    Belief(belief::Args),
    /// The simulated cell: the paper's study, its ablation, other scenes, one trial.
    #[command(subcommand)]
    Sim(sim::Sim),
    /// The goal predictor: predict on a track, calibrate on labelled reaches, make such reaches.
    #[command(subcommand)]
    Predictor(predictor::Predictor),
    /// A cell's infrastructure: its router, clock, credentials and health.
    #[command(subcommand)]
    Cell(cell::Cell),
    /// Recordings: record the bus, replay, analyse, and the view in a browser.
    #[command(subcommand)]
    Data(data::Data),
    /// The study with people: the session's console and survey pages, the survey's analysis.
    #[command(subcommand)]
    People(people::People),
    /// The project's own benchmarks.
    #[command(subcommand)]
    Bench(bench::Bench),
}

pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Some(Command::Run(args)) => run::run(args),
        Some(Command::Estop(args)) => estop::run(args),
        Some(Command::Resume(args)) => estop::run_resume(args),
        Some(Command::Task(t)) => task::run(t),
        Some(Command::Belief(args)) => belief::run(args),
        Some(Command::Sim(c)) => sim::run(c),
        Some(Command::Predictor(c)) => predictor::run(c),
        Some(Command::Cell(c)) => cell::run(c),
        Some(Command::Data(c)) => data::run(c),
        Some(Command::People(c)) => people::run(c),
        Some(Command::Bench(c)) => bench::run(c),
        None => run::run(run::Args::default()),
    }
}

/// The commands that were top level before the groups, and their group: `hrc study` still runs
/// `hrc sim study`, so scripts and muscle memory keep working.
const MOVED: [(&str, &str); 20] = [
    ("study", "sim"),
    ("ablation", "sim"),
    ("compare", "sim"),
    ("trial", "sim"),
    ("completion", "sim"),
    ("power", "sim"),
    ("session", "people"),
    ("survey", "people"),
    ("predict", "predictor"),
    ("calibrate", "predictor"),
    ("tracks", "predictor"),
    ("router", "cell"),
    ("clock", "cell"),
    ("credentials", "cell"),
    ("health", "cell"),
    ("record", "data"),
    ("replay", "data"),
    ("analyze", "data"),
    ("view", "data"),
    ("soak", "bench"),
];

/// The command line with a command of the old flat tree put into its group.
pub fn regroup(mut args: Vec<OsString>) -> Vec<OsString> {
    if let Some(first) = args.get(1).and_then(|a| a.to_str())
        && let Some((_, group)) = MOVED.iter().find(|(old, _)| *old == first)
    {
        args.insert(1, OsString::from(group));
    }
    args
}

/// The async runtime of the commands that talk on the bus (zenoh needs a multi-thread runtime).
fn runtime() -> anyhow::Result<tokio::runtime::Runtime> {
    Ok(tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?)
}

/// Where the bus is and who a tool is on it: the same flags and `HRC_*` variables as the services.
#[derive(clap::Args, Clone, Debug, Default)]
struct BusArgs {
    /// Where the bus is, e.g. tcp/10.0.0.1:7447 (a router, or `hrc run --listen`).
    #[arg(long, short = 'e', env = "HRC_CONNECT", value_delimiter = ',')]
    connect: Vec<String>,
    /// A zenoh configuration file for this client (TLS, or where the router is).
    #[arg(long, value_name = "FILE", env = "HRC_ZENOH_CONFIG")]
    config: Option<PathBuf>,
    #[command(flatten)]
    credentials: hrc_node::Credentials,
}

/// How a command-line tool reaches a cell: the cell's name, and the bus.
#[derive(clap::Args, Clone, Debug)]
struct ClientArgs {
    #[arg(long, default_value = "cell1", env = "HRC_CELL")]
    cell: hrc_msgs::CellId,
    #[command(flatten)]
    bus: BusArgs,
}

impl std::ops::Deref for ClientArgs {
    type Target = BusArgs;
    fn deref(&self) -> &BusArgs {
        &self.bus
    }
}

/// A tool's arguments as a service's: a client of the router, and nothing else of the network.
impl From<&ClientArgs> for hrc_node::CommonArgs {
    fn from(args: &ClientArgs) -> Self {
        Self {
            config: args.config.clone(),
            mode: Some("client".into()),
            connect: args.connect.clone(),
            credentials: args.credentials.clone(),
            ..Self::local(args.cell.clone())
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
    let common = hrc_node::CommonArgs::from(args);
    hrc_node::session::open_waiting(&common, timeout_ms)
        .await
        .map_err(|e| {
            anyhow::Error::from(e).context(format!(
                "the bus at {} does not answer or refused us",
                args.connect.join(", ")
            ))
        })
}

/// Which study: its size and its seed, as `hrc study`, `ablation`, `compare` and `bench study` take
/// them.
#[derive(clap::Args, Clone, Debug)]
struct StudyPick {
    /// Simulated participants (the paper had 28; a multiple of 6 balances the orders).
    #[arg(long, default_value_t = 30)]
    participants: usize,
    /// Seed of everything random in the study.
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

impl StudyPick {
    /// The study on `threads` worker threads (every core if `None`; results do not depend on it).
    fn config(&self, threads: Option<usize>) -> anyhow::Result<hrc_experiment::study::StudyConfig> {
        anyhow::ensure!(self.participants > 0, "--participants must be at least 1");
        Ok(hrc_experiment::study::StudyConfig {
            participants: self.participants,
            seed: self.seed,
            threads: threads
                .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())),
        })
    }
}

/// `--seeds N`: a study repeated over seeds, reported across them.
#[derive(clap::Args, Debug)]
struct SeedsArg {
    /// Run the study at this many seeds (SEED, SEED + 1, …) and report across them: each seed is
    /// a new sample of simulated people. 1 runs one study, as the paper did.
    #[arg(long, default_value_t = 10)]
    seeds: u64,
}

impl SeedsArg {
    /// The seeds from `first`.
    fn list(&self, first: u64) -> anyhow::Result<Vec<u64>> {
        anyhow::ensure!(self.seeds > 0, "--seeds must be at least 1");
        let end = first.checked_add(self.seeds).ok_or_else(|| {
            anyhow::anyhow!("--seed {first} plus --seeds {} overflows", self.seeds)
        })?;
        Ok((first..end).collect())
    }
}

/// `--scene FILE`: the cell a command simulates or predicts in.
#[derive(clap::Args, Clone, Debug, Default)]
struct SceneArg {
    /// Scene file (TOML); the built-in gift-wrapping cell if absent.
    #[arg(long = "scene", value_name = "FILE")]
    path: Option<PathBuf>,
}

impl SceneArg {
    fn load(&self) -> anyhow::Result<Scene> {
        load_scene(self.path.as_deref())
    }

    /// The file's name, for a recording's metadata.
    fn name(&self) -> String {
        self.path.as_ref().map_or_else(
            || "gift-wrapping.toml (built in)".to_owned(),
            |p| p.display().to_string(),
        )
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
