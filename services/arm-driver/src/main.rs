//! `hrc-arm-driver`: the arm driver service.

use anyhow::Context as _;
use clap::Parser;
use hrc_arm_driver::backend::SimWam;
use hrc_arm_driver::driver::{Driver, DriverConfig};
use hrc_arm_driver::ssm::SsmConfig;
use hrc_arm_driver::{Counters, run};
use hrc_core::Vec3;
use hrc_msgs::{ArmId, Service};
use hrc_node::{Clock, CommonArgs, Node};
use hrc_sim::arm::{ArmConfig, SimArm};
use std::sync::Arc;

#[derive(Parser, Debug)]
#[command(
    name = "hrc-arm-driver",
    version,
    about = "hrc arm driver (simulated WAM backend)"
)]
struct Args {
    #[command(flatten)]
    common: CommonArgs,
    /// Which arm.
    #[arg(long, default_value = "wam")]
    arm: ArmId,
    /// Control loop rate, Hz.
    #[arg(long, default_value_t = 500.0)]
    rate: f64,
    /// Stop the arm when no fresh command arrived for this long, ms.
    #[arg(long, default_value_t = 50.0)]
    watchdog_ms: f64,
    /// Where the simulated arm starts (tool position x,y,z in metres).
    #[arg(long, value_delimiter = ',', default_value = "0.3,0.0,0.05")]
    home: Vec<f64>,
    /// Speed and separation monitoring: the speed of a hand toward the arm, m/s.
    #[arg(long, default_value_t = SsmConfig::default().human_speed)]
    human_speed: f64,
    /// Speed and separation monitoring: reaction time (tracker, perception, bus), ms.
    #[arg(long, default_value_t = SsmConfig::default().reaction_time * 1000.0)]
    reaction_ms: f64,
    /// No speed and separation monitoring: only where a safety-rated monitor outside this software
    /// does the job.
    #[arg(long)]
    no_ssm: bool,
    /// Follow the cell's simulation clock (hrc/{cell}/clock) instead of wall time.
    #[arg(long, env = "HRC_SIM_CLOCK")]
    sim_clock: bool,
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() -> anyhow::Result<()> {
    hrc_node::log::init();
    let args = Args::parse();
    anyhow::ensure!(
        args.rate > 0.0 && args.rate.is_finite(),
        "--rate must be positive"
    );
    anyhow::ensure!(
        args.watchdog_ms > 0.0 && args.watchdog_ms.is_finite(),
        "--watchdog-ms must be positive"
    );
    let [x, y, z] = args.home[..] else {
        anyhow::bail!("--home takes three numbers, x,y,z")
    };
    let arm = SimArm::at(ArmConfig::default(), Vec3::new(x, y, z))
        .context("cannot place the simulated arm")?;
    let ssm = SsmConfig {
        human_speed: args.human_speed,
        reaction_time: args.reaction_ms / 1000.0,
        ..SsmConfig::default()
    };
    ssm.check().map_err(|e| anyhow::anyhow!(e))?;
    if args.no_ssm {
        tracing::warn!("speed and separation monitoring is off (--no-ssm)");
    }
    let config = DriverConfig {
        rate_hz: args.rate,
        watchdog: args.watchdog_ms / 1000.0,
        ssm: (!args.no_ssm).then_some(ssm),
        ..DriverConfig::default()
    };
    let driver = Driver::new(SimWam::at(*arm.joints()), config);

    if args.common.health {
        return Ok(hrc_node::session::check_health(&args.common, Service::ArmDriver).await?);
    }
    let node = Node::open(&args.common, Service::ArmDriver).await?;
    let counters = Arc::new(Counters::default());
    let clock = Clock::for_node(&node, args.sim_clock).await?;
    run(
        &node,
        &args.arm,
        driver,
        clock,
        counters,
        hrc_node::shutdown::signal(),
    )
    .await?;
    tracing::info!("arm driver stopped; arm held");
    Ok(())
}
