//! `hrc-ros2`: the ROS 2 bridge service.

use clap::Parser;
use hrc_msgs::Service;
use hrc_node::{CommonArgs, Node};
use hrc_ros2::Ros2Config;
use hrc_ros2::bridge::{Counters, run};
use std::path::PathBuf;
use std::sync::Arc;

#[derive(Parser, Debug)]
#[command(
    name = "hrc-ros2",
    version,
    about = "hrc ROS 2 bridge: the cell on rmw_zenoh's keys, and hands in from a ROS 2 tracker"
)]
struct Args {
    #[command(flatten)]
    common: CommonArgs,
    /// Names on the ROS 2 side (domain, namespace, node, frame, topics); the defaults if absent.
    #[arg(long)]
    ros2_config: Option<PathBuf>,
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() -> anyhow::Result<()> {
    hrc_node::log::init();
    let args = Args::parse();
    let config = match &args.ros2_config {
        Some(p) => Ros2Config::load(p)?,
        None => Ros2Config::default(),
    };
    if args.common.health {
        return Ok(hrc_node::session::check_health(&args.common, Service::Ros2).await?);
    }
    let node = Node::open(&args.common, Service::Ros2).await?;
    let counters = Arc::new(Counters::default());
    let stats = run(&node, &config, counters, hrc_node::shutdown::signal()).await?;
    // What went through, for whoever started it (tests read it).
    println!("{}", serde_json::to_string(&stats)?);
    tracing::info!("ROS 2 bridge stopped");
    Ok(())
}
