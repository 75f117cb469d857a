//! `hrc router`: a zenoh router, for a cell whose services run as separate processes or hosts.
//! Ours rather than `zenohd`: the same zenoh build as the services, no plugins to load, nothing more
//! to install.

use hrc_node::CommonArgs;
use hrc_node::session::zenoh_config;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// A zenoh configuration file (JSON5) for the router; the flags below override it.
    #[arg(long, value_name = "FILE", env = "HRC_ZENOH_CONFIG")]
    config: Option<std::path::PathBuf>,
    /// Where to listen, e.g. tcp/0.0.0.0:7447 (repeatable); tcp/127.0.0.1:7447 if neither this nor
    /// the configuration file says.
    #[arg(long, short = 'l')]
    listen: Vec<String>,
    /// Any zenoh setting as KEY:VALUE (repeatable).
    #[arg(long = "cfg", value_name = "KEY:VALUE")]
    cfg: Vec<String>,
    /// The `user:password` dictionary clients authenticate against (`hrc credentials` writes
    /// `deploy/secrets/credentials.txt`); overrides the configuration file's.
    #[arg(long, value_name = "FILE", env = "HRC_CREDENTIALS")]
    credentials: Option<std::path::PathBuf>,
    /// Mutual TLS from this folder (`deploy/tls/make-test-ca.sh`): ca.pem, router.pem, router.key.
    /// Listen on tls/HOST:PORT endpoints then.
    #[arg(long, value_name = "DIR", env = "HRC_TLS_DIR")]
    tls_dir: Option<std::path::PathBuf>,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let runtime = crate::cmd::runtime()?;
    runtime.block_on(async {
        hrc_node::log::init();
        let mut common = CommonArgs::local("router".parse()?);
        common.mode = Some("router".into());
        common.config = args.config.clone();
        common.listen = args.listen.clone();
        if common.listen.is_empty() && common.config.is_none() {
            common.listen = vec!["tcp/127.0.0.1:7447".into()];
        }
        common.cfg = args.cfg.clone();
        if let Some(file) = &args.credentials {
            anyhow::ensure!(
                file.is_file(),
                "--credentials {}: no such file (hrc credentials makes one)",
                file.display()
            );
            common.cfg.push(format!(
                "transport/auth/usrpwd/dictionary_file:{}",
                serde_json::to_string(&file.display().to_string())?
            ));
        }
        common.credentials.tls_dir = args.tls_dir.clone();
        let config = zenoh_config(&common)?;
        if common.config.is_none() && args.credentials.is_none() && args.tls_dir.is_none() {
            // Where it will listen once every flag, --cfg included, has had its say: a list, or
            // one list per mode.
            let listen = config
                .get_json("listen/endpoints")
                .map_err(|e| anyhow::anyhow!("cannot read the router's listen endpoints: {e}"))?;
            let listen: serde_json::Value = serde_json::from_str(&listen)?;
            let mut endpoints = vec![];
            strings(&listen, &mut endpoints);
            if let Some(open) = endpoints.iter().find(|e| !loopback_endpoint(e)) {
                anyhow::bail!(
                    "listening on {open}: a router with no configuration, credentials or TLS \
                     admits anyone who reaches it, e-stop resets and resumes included; it listens on \
                     loopback only. Give --config deploy/zenoh/router.json5 (access control) with \
                     --credentials, or --tls-dir"
                );
            }
        }
        let session = zenoh::open(config)
            .await
            .map_err(|e| anyhow::anyhow!("cannot start the router: {e}"))?;
        tracing::info!(listen = ?common.listen, config = ?common.config, zid = %session.zid(), "router up");
        hrc_node::shutdown::signal().await;
        tracing::info!("router stopping");
        session.close().await.map_err(|e| anyhow::anyhow!("{e}"))?;
        Ok(())
    })
}

/// Every string in `v`, however nested.
fn strings(v: &serde_json::Value, out: &mut Vec<String>) {
    match v {
        serde_json::Value::String(s) => out.push(s.clone()),
        serde_json::Value::Array(a) => a.iter().for_each(|v| strings(v, out)),
        serde_json::Value::Object(o) => o.values().for_each(|v| strings(v, out)),
        _ => {}
    }
}

/// Whether a zenoh endpoint (`tcp/127.0.0.1:7447`, `udp/[::1]:7447`, `unixsock-stream/…`) is
/// reachable only from this host.
fn loopback_endpoint(endpoint: &str) -> bool {
    let Some((proto, rest)) = endpoint.split_once('/') else {
        return false;
    };
    if proto.starts_with("unixsock") {
        return true;
    }
    let addr = rest.split('#').next().unwrap_or(rest);
    let host = addr.rsplit_once(':').map_or(addr, |(h, _)| h);
    let host = host.trim_start_matches('[').trim_end_matches(']');
    host == "localhost"
        || host
            .parse::<std::net::IpAddr>()
            .is_ok_and(|ip| ip.is_loopback())
}

#[cfg(test)]
mod tests {
    use super::loopback_endpoint;

    #[test]
    fn only_loopback_endpoints_are_open_without_a_configuration() {
        for e in [
            "tcp/127.0.0.1:7447",
            "tcp/127.0.0.9:1",
            "udp/[::1]:7447",
            "tcp/localhost:7447",
            "unixsock-stream//tmp/s",
        ] {
            assert!(loopback_endpoint(e), "{e}");
        }
        for e in [
            "tcp/0.0.0.0:7447",
            "tcp/[::]:7447",
            "tcp/192.0.2.1:7447",
            "tcp/lab-host:7447",
            "nonsense",
        ] {
            assert!(!loopback_endpoint(e), "{e}");
        }
    }
}
