//! `hrc-intent`: the intent service.

use clap::Parser;
use hrc_cell::Intent;
use hrc_core::predict::PredictorConfig;
use hrc_intent::{Counters, run};
use hrc_msgs::Service;
use hrc_node::{CommonArgs, Node};
use hrc_scene::Scene;
use std::path::PathBuf;
use std::sync::Arc;

#[derive(Parser, Debug)]
#[command(
    name = "hrc-intent",
    version,
    about = "hrc intent: beliefs over each person's goals"
)]
struct Args {
    #[command(flatten)]
    common: CommonArgs,
    /// Scene with the goals and the predictor's settings; goal sets on the bus replace its goals.
    #[arg(long)]
    scene: Option<PathBuf>,
    /// How much belief history to keep for ?history= queries, s.
    #[arg(long, default_value_t = 60.0)]
    history_seconds: f64,
    /// Follow the cell's simulation clock (hrc/{cell}/clock) instead of wall time: what a stamp
    /// from the future is judged against.
    #[arg(long, env = "HRC_SIM_CLOCK")]
    sim_clock: bool,
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() -> anyhow::Result<()> {
    hrc_node::log::init();
    let args = Args::parse();
    anyhow::ensure!(
        args.history_seconds >= 0.0 && args.history_seconds.is_finite(),
        "--history-seconds must be a non-negative number"
    );
    let scene = match &args.scene {
        Some(p) => Some(Scene::load(p)?),
        None => None,
    };
    // With a scene, its goals from the start; without, the first goal set on the bus.
    let intent = match &scene {
        Some(scene) => hrc_cell::intent(scene, args.history_seconds)?,
        None => Intent::new(PredictorConfig::default(), args.history_seconds),
    };
    if args.common.health {
        return Ok(hrc_node::session::check_health(&args.common, Service::Intent).await?);
    }
    let node = Node::open(&args.common, Service::Intent).await?;
    let clock = node.clock(args.sim_clock).await?;
    run(
        &node,
        intent,
        clock,
        Arc::new(Counters::default()),
        hrc_node::shutdown::signal(),
    )
    .await?;
    tracing::info!("intent stopped");
    Ok(())
}
