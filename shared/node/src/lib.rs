//! # hrc-node: what every service binary shares
//!
//! | module | what it holds |
//! |---|---|
//! | [`acl`] | a router's access control held to the dataflow table |
//! | [`args`] | [`CommonArgs`], flattened into every binary: config file, cell, mode, endpoints, credentials, `--cfg` |
//! | [`session`] | the zenoh configuration built from them, and [`Node`]: session, keys, liveliness token |
//! | [`error`] | why a service could not join the bus, use it, or pass a health check |
//! | [`horizon`] | the future-stamp horizon: samples stamped ahead of the cell's clock, refused and counted |
//! | [`wire`] | typed publishing ([`Publisher`], [`PerKey`]) and subscribing ([`Subscriber`]), with counted, rate-limited rejects ([`Rejects`]) |
//! | [`credentials`] | the cell's users, their passwords and the router's dictionary |
//! | [`clock`] | the cell's clock: wall time, or the shared accelerated simulation clock |
//! | [`shutdown`] | SIGINT/SIGTERM as a future |
//! | [`log`] | tracing, filtered by `RUST_LOG` |
//! | `testing` | (feature `testing`) the services' test buses: in-process, or through a router with access control |

pub mod acl;
pub mod args;
pub mod clock;
pub mod credentials;
pub mod error;
pub mod horizon;
pub mod log;
pub mod session;
pub mod shutdown;
#[cfg(feature = "testing")]
pub mod testing;
pub mod wire;

pub use args::{CommonArgs, Credentials};
pub use clock::Clock;
pub use error::{HealthError, NodeError};
pub use session::Node;

/// A number drawn at random for this instance of a service (a planner's epoch): the standard
/// library's per-process random hash keys, over the time and the process id. Not a secret; only
/// different from every other instance's.
pub fn draw_epoch() -> u64 {
    use std::hash::{BuildHasher as _, Hasher as _};
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos());
    h.write_u128(nanos);
    h.write_u32(std::process::id());
    h.finish()
}

/// A loopback TCP port the kernel just gave out, free again for a router to take.
pub fn free_port() -> std::io::Result<u16> {
    Ok(std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port())
}
pub use wire::{Bus, Depth, LatestPerKey, PerKey, Publisher, Received, Rejects, Subscriber};
