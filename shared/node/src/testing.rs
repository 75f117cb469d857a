//! Buses for the services' tests (feature `testing`): the same scenario runs on one in-process
//! session, and across a router that authenticates every client and enforces the cell's access
//! control (`deploy/zenoh/router.json5`, the file the compose stack uses), each role its own client
//! session over loopback TCP.

use crate::args::{CommonArgs, Credentials};
use crate::session::zenoh_config;
use hrc_msgs::CellId;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Mutex;

/// The shipped router configuration.
pub const ROUTER_CONFIG: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../deploy/zenoh/router.json5"
);

/// Where a test's sessions come from.
pub enum TestBus {
    /// One in-process peer session for every role: nothing crosses a network.
    Local(zenoh::Session, CellId),
    /// A router with the cell's access control on a loopback port, and a client per user.
    Secure(Box<Secure>),
}

pub struct Secure {
    pub router: zenoh::Session,
    pub endpoint: String,
    /// The credentials: `{user}.password` files and the router's `credentials.txt`.
    pub dir: PathBuf,
    cell: CellId,
    clients: Mutex<BTreeMap<String, zenoh::Session>>,
}

impl TestBus {
    pub async fn local(cell: &CellId) -> Self {
        let args = CommonArgs::local(cell.clone());
        let config = zenoh_config(&args).expect("a local configuration");
        Self::Local(
            zenoh::open(config).await.expect("a local session"),
            cell.clone(),
        )
    }

    /// A router on `127.0.0.1:{port}` (port 0: any free one) with [`ROUTER_CONFIG`]'s
    /// authentication and access control, and fresh random passwords for every user.
    pub async fn secure(cell: &CellId) -> Self {
        // The router's access-control decisions are in its log: RUST_LOG=zenoh=debug shows them.
        let filter = tracing_subscriber::EnvFilter::try_from_default_env()
            .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn"));
        let _ = tracing_subscriber::fmt()
            .with_env_filter(filter)
            .with_test_writer()
            .try_init();
        let dir = std::env::temp_dir().join(format!(
            "hrc-secure-{}-{}",
            std::process::id(),
            cell.as_str()
        ));
        crate::credentials::write(&dir).expect("credentials written");
        let port = crate::free_port().expect("a free loopback port");
        let endpoint = format!("tcp/127.0.0.1:{port}");
        let mut args = CommonArgs::local(cell.clone());
        args.config = Some(ROUTER_CONFIG.into());
        args.mode = Some("router".into());
        args.listen = vec![endpoint.clone()];
        args.cfg = vec![format!(
            "transport/auth/usrpwd/dictionary_file:{:?}",
            dir.join(crate::credentials::DICTIONARY)
                .display()
                .to_string()
        )];
        let router = zenoh::open(zenoh_config(&args).expect("the router's configuration"))
            .await
            .expect("the router starts");
        Self::Secure(Box::new(Secure {
            router,
            endpoint,
            dir,
            cell: cell.clone(),
            clients: Mutex::new(BTreeMap::new()),
        }))
    }

    /// The session `user` acts through: the one session when local; when secure, that user's own
    /// authenticated client of the router (one per user, opened on first use).
    pub async fn session(&self, user: &str) -> zenoh::Session {
        match self {
            Self::Local(s, _) => s.clone(),
            Self::Secure(sec) => {
                if let Some(s) = sec.clients.lock().unwrap().get(user) {
                    return s.clone();
                }
                let s = zenoh::open(sec.client_config(user))
                    .await
                    .unwrap_or_else(|e| panic!("{user} cannot connect: {e}"));
                sec.clients
                    .lock()
                    .unwrap()
                    .insert(user.to_owned(), s.clone());
                s
            }
        }
    }

    pub fn is_secure(&self) -> bool {
        matches!(self, Self::Secure(_))
    }

    /// Arguments for a service's [`Node`](crate::Node) on this bus's cell.
    pub fn args(&self) -> CommonArgs {
        let cell = match self {
            Self::Local(_, cell) => cell,
            Self::Secure(sec) => &sec.cell,
        };
        CommonArgs::local(cell.clone())
    }
}

impl Secure {
    /// A client configuration for `user` with its password file.
    pub fn client_config(&self, user: &str) -> zenoh::Config {
        let mut args = CommonArgs::local(self.cell.clone());
        args.mode = Some("client".into());
        args.connect = vec![self.endpoint.clone()];
        args.cfg = vec!["connect/timeout_ms:3000".into()];
        args.credentials = Credentials {
            user: Some(user.into()),
            password_file: Some(crate::credentials::password_file(&self.dir, user)),
            ..Default::default()
        };
        zenoh_config(&args).expect("a client configuration")
    }
}

impl Drop for Secure {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}
