//! # hrc-bench: the cell's benchmarks across processes
//!
//! - [`latency`]: hand sample to arm command through the services and a router, against raw
//!   zenoh relays of the same hops in the same run.
//! - [`soak`]: many people and many goals through the secure stack for a bounded time: dropped
//!   samples, latency percentiles, resident memory, and what a recorder, the view and a Foxglove
//!   client took.
//!
//! Each process is its own ([`hrc_harness`]); `hrc bench latency` and `hrc bench soak` run these.

pub mod latency;
pub mod soak;

use hrc_harness::RunBus;

/// The async runtime of a benchmark (zenoh needs a multi-thread runtime).
fn runtime() -> anyhow::Result<tokio::runtime::Runtime> {
    Ok(tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?)
}

/// A client of the router at `endpoint` for `cell`, with `credentials`, waiting for the router.
async fn client(
    cell: hrc_msgs::CellId,
    endpoint: &str,
    credentials: hrc_node::Credentials,
) -> anyhow::Result<zenoh::Session> {
    let common = hrc_node::CommonArgs::client(cell, endpoint, credentials);
    hrc_node::session::open_waiting(&common, None)
        .await
        .map_err(|e| anyhow::Error::from(e).context(format!("the bus at {endpoint}")))
}

/// A session of this process on a harness's bus, as the observer when it is secure; waits for the
/// router.
async fn observer(bus: &RunBus) -> anyhow::Result<zenoh::Session> {
    let mut credentials = hrc_node::Credentials::default();
    if let Some((user, file)) = bus.credentials("observer") {
        credentials.user = Some(user);
        credentials.password_file = Some(file);
    }
    client(bus.cell.clone(), &bus.endpoint, credentials).await
}
