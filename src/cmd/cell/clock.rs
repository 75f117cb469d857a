//! `hrc clock`: publish the cell's accelerated simulation clock, for services started with `--sim-clock`.

use hrc_msgs::Keys;
use hrc_node::clock::ClockSource;
use std::time::Duration;

#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    bus: crate::cmd::ClientArgs,
    /// Simulated seconds per wall second.
    #[arg(long, default_value_t = 10.0, env = "HRC_SPEED")]
    speed: f64,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    anyhow::ensure!(
        args.speed > 0.0 && args.speed.is_finite(),
        "--speed must be positive"
    );
    let runtime = crate::cmd::runtime()?;
    runtime.block_on(async {
        hrc_node::log::init();
        let session = crate::cmd::bus_client(&args.bus, None).await?;
        let source = ClockSource::new(
            &session,
            &Keys::new(&args.bus.cell),
            args.speed,
            Duration::from_millis(1),
        )
        .await?;
        tracing::info!(speed = args.speed, "clock running");
        source.run(hrc_node::shutdown::signal()).await?;
        Ok(())
    })
}
