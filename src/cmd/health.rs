//! `hrc health`: is the bus up, and which services are on it? For container health checks (the
//! router's image runs it against itself) and for checking a deployment from any host.

use hrc_msgs::{CellId, Keys, Service};
use hrc_node::session::alive_services;
use std::time::Duration;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Where the bus is, e.g. tcp/10.0.0.1:7447.
    #[arg(
        long,
        short = 'e',
        required = true,
        env = "HRC_CONNECT",
        value_delimiter = ','
    )]
    connect: Vec<String>,
    #[arg(long, default_value = "cell1", env = "HRC_CELL")]
    cell: CellId,
    /// A service that must be up (repeatable); with none, only the router is checked.
    #[arg(long = "service", value_name = "SERVICE")]
    services: Vec<Service>,
    /// Every one of the four services must be up.
    #[arg(long, conflicts_with = "services")]
    all: bool,
    /// A zenoh configuration file for this client (credentials, TLS).
    #[arg(long, value_name = "FILE", env = "HRC_ZENOH_CONFIG")]
    config: Option<std::path::PathBuf>,
    /// How long to wait for the router and for answers, ms.
    #[arg(long, default_value_t = 2000)]
    timeout_ms: u64,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    super::runtime()?.block_on(check(args))
}

async fn check(args: Args) -> anyhow::Result<()> {
    hrc_node::log::init_with_default("error");
    let session = super::bus_client(
        &args.cell,
        &args.connect,
        args.config.as_deref(),
        Some(args.timeout_ms),
    )
    .await?;
    let up = alive_services(
        &session,
        &Keys::new(&args.cell),
        Duration::from_millis(args.timeout_ms),
    )
    .await?;
    let _ = session.close().await;
    println!("router at {}: up", args.connect.join(", "));
    for s in Service::ALL {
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
