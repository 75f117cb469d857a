//! One set of arguments for every service (after the zenoh examples' `CommonArgs`). Each can also come
//! from the environment (`HRC_CELL`, `HRC_CONNECT`, ...), which is how containers configure them.

use hrc_msgs::{CellId, InstanceId};

#[derive(clap::Args, Clone, Debug, PartialEq)]
pub struct CommonArgs {
    /// A zenoh configuration file (JSON5); the flags below override it.
    #[arg(long, value_name = "FILE", env = "HRC_ZENOH_CONFIG")]
    pub config: Option<std::path::PathBuf>,
    /// The work cell: all keys live under hrc/{cell}/.
    #[arg(long, default_value = "cell1", env = "HRC_CELL")]
    pub cell: CellId,
    /// This instance's name in liveliness tokens (default: the host name, or the process id).
    #[arg(long, env = "HRC_INSTANCE")]
    pub instance: Option<InstanceId>,
    /// zenoh mode: peer, client or router.
    #[arg(long, value_parser = ["peer", "client", "router"], env = "HRC_MODE")]
    pub mode: Option<String>,
    /// Endpoint to connect to, e.g. tcp/10.0.0.5:7447 (repeatable).
    #[arg(
        long,
        short = 'e',
        value_name = "ENDPOINT",
        env = "HRC_CONNECT",
        value_delimiter = ','
    )]
    pub connect: Vec<String>,
    /// Endpoint to listen on, e.g. tcp/127.0.0.1:7447 (repeatable).
    #[arg(
        long,
        short = 'l',
        value_name = "ENDPOINT",
        env = "HRC_LISTEN",
        value_delimiter = ','
    )]
    pub listen: Vec<String>,
    #[command(flatten)]
    pub credentials: Credentials,
    /// Any zenoh setting as KEY:VALUE, the value in JSON5, e.g. transport/link/tx/lease:3000 (repeatable).
    #[arg(long = "cfg", value_name = "KEY:VALUE")]
    pub cfg: Vec<String>,
    /// Turn multicast scouting on (off by default: unreliable in containers and CI).
    #[arg(long)]
    pub multicast: bool,
    /// Do not run: check that this service is up (its liveliness token is on the bus) and exit 0, or
    /// say why not and exit 1. For container health checks and deployment scripts.
    #[arg(long)]
    pub health: bool,
    /// Refuse samples stamped more than this far ahead of the cell's clock, ms of wall time (scaled
    /// by the simulation clock's rate): a stamp from the future would pass every "newer than" and
    /// "fresh" check, and blind the cell to what follows it.
    #[arg(
        long,
        value_name = "MS",
        default_value_t = 50.0,
        env = "HRC_FUTURE_TOLERANCE_MS"
    )]
    pub future_tolerance_ms: f64,
}

impl CommonArgs {
    /// Arguments for an in-process session with no network at all (tests, the embedded stack): a
    /// peer that listens nowhere, connects nowhere and does not scout.
    /// A client of the router at `endpoint`, nothing else of the network, with `credentials`.
    pub fn client(cell: CellId, endpoint: &str, credentials: Credentials) -> Self {
        Self {
            mode: Some("client".into()),
            connect: vec![endpoint.to_owned()],
            credentials,
            cfg: vec![],
            ..Self::local(cell)
        }
    }

    pub fn local(cell: CellId) -> Self {
        Self {
            config: None,
            cell,
            instance: None,
            mode: Some("peer".into()),
            connect: vec![],
            listen: vec![],
            credentials: Credentials::default(),
            cfg: vec!["listen/endpoints:[]".into()],
            multicast: false,
            health: false,
            future_tolerance_ms: 50.0,
        }
    }
}

/// Who this client is to a router that authenticates (zenoh's user/password): the user names the
/// client's rights in the router's access control (`deploy/zenoh/router.json5`). The password is read
/// from a file, never from the command line or the environment, where `ps` and `docker inspect` show
/// it.
#[derive(clap::Args, Clone, Debug, Default, PartialEq)]
pub struct Credentials {
    /// The user name to authenticate as (perception, intent, planner, arm-driver, clock, tracker,
    /// operator, observer in the shipped router configuration).
    #[arg(
        long,
        value_name = "NAME",
        env = "HRC_USER",
        requires = "password_file"
    )]
    pub user: Option<String>,
    /// A file holding the user's password (its first line), e.g. a container secret.
    #[arg(
        long,
        value_name = "FILE",
        env = "HRC_PASSWORD_FILE",
        requires = "user"
    )]
    pub password_file: Option<std::path::PathBuf>,
    /// A folder of TLS certificates (`deploy/tls/make-test-ca.sh` makes one): `ca.pem`, and
    /// `router.pem`/`router.key` for a router or `{user}.pem`/`{user}.key` for a client. Links are
    /// then TLS with mutual certificates: use tls/HOST:PORT endpoints.
    #[arg(long, value_name = "DIR", env = "HRC_TLS_DIR")]
    pub tls_dir: Option<std::path::PathBuf>,
}
