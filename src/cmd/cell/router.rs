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
        let session = zenoh::open(zenoh_config(&common)?)
            .await
            .map_err(|e| anyhow::anyhow!("cannot start the router: {e}"))?;
        tracing::info!(listen = ?common.listen, config = ?common.config, zid = %session.zid(), "router up");
        hrc_node::shutdown::signal().await;
        tracing::info!("router stopping");
        session.close().await.map_err(|e| anyhow::anyhow!("{e}"))?;
        Ok(())
    })
}
