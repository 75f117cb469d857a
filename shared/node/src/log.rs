//! Tracing to stderr, filtered by `RUST_LOG` (default: `info` for hrc, `warn` for zenoh).

pub fn init() {
    init_with_default("info,zenoh=warn,zenoh_transport=warn");
}

/// Like [`init`], with another filter when `RUST_LOG` is unset.
pub fn init_with_default(default: &str) {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(default));
    // A second init (tests, the embedded stack) keeps the first subscriber.
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .try_init();
}
