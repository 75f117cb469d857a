//! `hrc health`: is the bus up, and which services are on it? For container health checks (the
//! router's image runs it against itself) and for checking a deployment from any host.

use hrc_msgs::{Keys, Service};
use hrc_node::session::alive_services;
use std::time::Duration;

#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    bus: crate::cmd::ClientArgs,
    /// A service that must be up (repeatable); with none, only the router is checked.
    #[arg(long = "service", value_name = "SERVICE")]
    services: Vec<Service>,
    /// Every one of the four services must be up.
    #[arg(long, conflicts_with = "services")]
    all: bool,
    /// How long to wait for the router and for answers, ms.
    #[arg(long, default_value_t = 2000)]
    timeout_ms: u64,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    crate::cmd::runtime()?.block_on(check(args))
}

async fn check(args: Args) -> anyhow::Result<()> {
    hrc_node::log::init_with_default("error");
    let session = crate::cmd::bus_client(&args.bus, Some(args.timeout_ms)).await?;
    let up = alive_services(
        &session,
        &Keys::new(&args.bus.cell),
        Duration::from_millis(args.timeout_ms),
    )
    .await?;
    let _ = session.close().await;
    println!("router at {}: up", args.bus.connect.join(", "));
    for s in Service::ALL
        .into_iter()
        .chain(up.contains(&Service::Ros2).then_some(Service::Ros2))
    {
        println!(
            "{:<12} {}",
            s.name(),
            if up.contains(&s) { "up" } else { "down" }
        );
    }
    let wanted: Vec<Service> = if args.all {
        Service::ALL.to_vec()
    } else {
        args.services
    };
    let missing: Vec<&str> = wanted
        .iter()
        .filter(|s| !up.contains(s))
        .map(|s| s.name())
        .collect();
    anyhow::ensure!(missing.is_empty(), "not up: {}", missing.join(", "));
    Ok(())
}
