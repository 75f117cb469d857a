//! `hrc-planner`: the planner service.

use clap::Parser;
use hrc_cell::{Planner, PlannerConfig};
use hrc_core::policy::PolicyKind;
use hrc_msgs::{ArmId, Service};
use hrc_node::{CommonArgs, Node};
use hrc_planner::{Counters, run};
use hrc_scene::Scene;
use std::path::PathBuf;
use std::sync::Arc;

#[derive(Parser, Debug)]
#[command(
    name = "hrc-planner",
    version,
    about = "hrc planner: the robot policy over the bus"
)]
struct Args {
    #[command(flatten)]
    common: CommonArgs,
    /// Scene (goals, robot task and policy settings); the built-in gift-wrapping cell if absent.
    #[arg(long)]
    scene: Option<PathBuf>,
    /// hindsight, predict_then_act or control.
    #[arg(long, default_value = "hindsight")]
    algorithm: PolicyKind,
    /// Seed of the control condition's order.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    #[arg(long, default_value = "wam")]
    arm: ArmId,
    /// Control rate, Hz (scene: robot.planner.rate_hz; absent there, once a control period,
    /// 1 / sim.dt: 100 Hz).
    #[arg(long)]
    rate: Option<f64>,
    /// Hold the arm when no belief is newer than this, s (scene: robot.planner.belief_timeout, 0.5).
    #[arg(long)]
    belief_timeout: Option<f64>,
    /// Hold the arm while a person's newest belief came in older than this, s of cell time since
    /// its hand sample (the pipeline is behind) (scene: robot.planner.max_belief_age, 0.2: the
    /// time a hand reaching at 0.5 m/s takes to cross the 0.1 m occupied radius).
    #[arg(long)]
    max_belief_age: Option<f64>,
    /// Follow the cell's simulation clock instead of wall time.
    #[arg(long, env = "HRC_SIM_CLOCK")]
    sim_clock: bool,
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() -> anyhow::Result<()> {
    hrc_node::log::init();
    let args = Args::parse();
    let scene = match &args.scene {
        Some(p) => Scene::load(p)?,
        None => Scene::default(),
    };
    // The scene's timing, each flag given overriding its value.
    let mut config = PlannerConfig::of(&scene, args.algorithm, args.seed);
    if let Some(rate) = args.rate {
        anyhow::ensure!(
            rate.is_finite() && rate > 0.0,
            "--rate {rate}: must be a positive number of Hz"
        );
        config.rate_hz = rate;
    }
    let timing = &mut config.timing;
    for (value, field) in [
        (args.belief_timeout, &mut timing.belief_timeout),
        (args.max_belief_age, &mut timing.max_belief_age),
    ] {
        if let Some(v) = value {
            *field = v;
        }
    }
    timing
        .check()
        .map_err(|e| anyhow::anyhow!("{e} (a flag or the scene)"))?;
    let planner = Planner::new(&scene, config)?;
    if args.common.health {
        return Ok(hrc_node::session::check_health(&args.common, Service::Planner).await?);
    }
    let node = Node::open(&args.common, Service::Planner).await?;
    let clock = node.clock(args.sim_clock).await?;
    run(
        &node,
        &args.arm,
        planner,
        clock,
        Arc::new(Counters::default()),
        hrc_node::shutdown::signal(),
    )
    .await?;
    tracing::info!("planner stopped; arm told to hold");
    Ok(())
}
