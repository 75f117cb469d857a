//! `hrc-perception`: hand samples from the simulated people, a recorded track, or an external tracker.

use clap::{Parser, ValueEnum};
use hrc_msgs::msg::GoalSet;
use hrc_msgs::{ArmId, HumanId, Service};
use hrc_node::{CommonArgs, Node};
use hrc_perception::{Counters, run_external, run_replay, run_sim, run_synthetic};
use hrc_scene::Scene;
use hrc_world::source::SimPeople;
use std::path::PathBuf;
use std::sync::Arc;

#[derive(Clone, Copy, Debug, ValueEnum)]
enum Source {
    Sim,
    Replay,
    External,
    Synthetic,
}

#[derive(Parser, Debug)]
#[command(
    name = "hrc-perception",
    version,
    about = "hrc perception: hand samples on the bus"
)]
struct Args {
    #[command(flatten)]
    common: CommonArgs,
    /// Where hand samples come from.
    #[arg(long, value_enum, default_value = "sim")]
    source: Source,
    /// sim, synthetic: the scene of the simulated people (or of the boxes); the built-in gift-wrapping cell if absent.
    #[arg(long)]
    scene: Option<PathBuf>,
    /// sim: which participant of the study (1-based) and the study's seed.
    #[arg(long, default_value_t = 1)]
    participant: usize,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// sim: the people tie their boxes but publish no `tied` events and no goal sets, as in a real
    /// cell (intent's completion detector, a pedal or `hrc task done` must say it).
    #[arg(long)]
    silent_ties: bool,
    /// sim: the arm the people watch.
    #[arg(long, default_value = "wam")]
    arm: ArmId,
    /// replay: the track file (CSV t,x,y,z or .jsonl).
    #[arg(long)]
    track: Option<PathBuf>,
    /// synthetic: samples per second.
    #[arg(long, default_value_t = 100.0)]
    rate: f64,
    /// replay, synthetic: whose hand it is.
    #[arg(long, default_value = "h1")]
    human: HumanId,
    /// synthetic: this many people instead, h1, h2, ... (spread along the round of boxes).
    #[arg(long, conflicts_with = "human")]
    humans: Option<usize>,
    /// replay: times recorded speed.
    #[arg(long, default_value_t = 1.0)]
    speed: f64,
    /// replay: start again at the end.
    #[arg(long = "loop")]
    looping: bool,
    /// Follow the cell's simulation clock instead of wall time.
    #[arg(long, env = "HRC_SIM_CLOCK")]
    sim_clock: bool,
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() -> anyhow::Result<()> {
    hrc_node::log::init();
    let args = Args::parse();
    if args.common.health {
        return Ok(hrc_node::session::check_health(&args.common, Service::Perception).await?);
    }
    let node = Node::open(&args.common, Service::Perception).await?;
    let clock = node.clock(args.sim_clock).await?;
    let counters = Arc::new(Counters::default());
    let stop = hrc_node::shutdown::signal();
    match args.source {
        Source::Sim => {
            anyhow::ensure!(args.participant > 0, "--participant is 1-based");
            let scene = match &args.scene {
                Some(p) => Scene::load(p)?,
                None => Scene::default(),
            };
            let people = SimPeople::new(&scene, args.seed, args.participant - 1)?;
            let rate = 1.0 / scene.sim.dt;
            let ties = !args.silent_ties;
            run_sim(&node, &args.arm, people, rate, ties, clock, counters, stop).await?;
        }
        Source::Replay => {
            let Some(track) = &args.track else {
                anyhow::bail!("--source replay needs --track FILE")
            };
            anyhow::ensure!(
                args.speed > 0.0 && args.speed.is_finite(),
                "--speed must be positive"
            );
            let samples = hrc_world::track::load(track)?;
            run_replay(
                &node,
                &args.human,
                &samples,
                args.speed,
                args.looping,
                clock,
                stop,
            )
            .await?;
        }
        Source::External => run_external(&node, clock, counters, stop).await?,
        Source::Synthetic => {
            anyhow::ensure!(
                args.rate > 0.0 && args.rate <= 10_000.0,
                "--rate must be in (0, 10000] Hz"
            );
            let scene = match &args.scene {
                Some(p) => Scene::load(p)?,
                None => Scene::default(),
            };
            let goals = GoalSet::fresh(scene.goals.iter().map(|g| (g.name.as_str(), g.position)))?;
            let humans = match args.humans {
                None => vec![args.human.clone()],
                Some(n) => {
                    anyhow::ensure!((1..=64).contains(&n), "--humans must be in 1..=64");
                    (1..=n).map(HumanId::numbered).collect()
                }
            };
            run_synthetic(&node, &humans, goals, args.rate, clock, stop).await?;
        }
    }
    tracing::info!("perception stopped");
    Ok(())
}
