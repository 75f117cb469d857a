//! `hrc clock`: publish the cell's accelerated simulation clock, for services started with `--sim-clock`.

use hrc_msgs::{CellId, Keys};
use hrc_node::clock::ClockSource;
use std::time::Duration;

#[derive(clap::Args, Debug)]
pub struct Args {
    #[arg(long, default_value = "cell1", env = "HRC_CELL")]
    cell: CellId,
    /// Simulated seconds per wall second.
    #[arg(long, default_value_t = 10.0, env = "HRC_SPEED")]
    speed: f64,
    /// Where the bus is, e.g. tcp/127.0.0.1:7447.
    #[arg(long, short = 'e', env = "HRC_CONNECT", value_delimiter = ',')]
    connect: Vec<String>,
    /// A zenoh configuration file for this client (credentials, TLS).
    #[arg(long, value_name = "FILE", env = "HRC_ZENOH_CONFIG")]
    config: Option<std::path::PathBuf>,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    anyhow::ensure!(
        args.speed > 0.0 && args.speed.is_finite(),
        "--speed must be positive"
    );
    let runtime = super::runtime()?;
    runtime.block_on(async {
        hrc_node::log::init();
        let session =
            super::bus_client(&args.cell, &args.connect, args.config.as_deref(), None).await?;
        let source = ClockSource::new(
            &session,
            &Keys::new(&args.cell),
            args.speed,
            Duration::from_millis(1),
        )
        .await?;
        tracing::info!(speed = args.speed, "clock running");
        source.run(hrc_node::shutdown::signal()).await?;
        Ok(())
    })
}
