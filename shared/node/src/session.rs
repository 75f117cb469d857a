//! The zenoh session of a service: configuration from [`CommonArgs`], and [`Node`].

use crate::args::{CommonArgs, Credentials};
use hrc_msgs::{InstanceId, Keys, Service};
use thiserror::Error;
use zenoh::Config;

#[derive(Debug, Error)]
pub enum NodeError {
    #[error("zenoh configuration {what}: {reason}")]
    Config { what: String, reason: String },
    #[error("cannot open the zenoh session: {0}")]
    Open(String),
    #[error("zenoh: {0}")]
    Zenoh(String),
}

/// The zenoh configuration for these arguments: the file (or defaults), then mode, endpoints,
/// scouting and `--cfg`, in that order, so the command line wins.
pub fn zenoh_config(args: &CommonArgs) -> Result<Config, NodeError> {
    let mut c = match &args.config {
        Some(path) => Config::from_file(path).map_err(|e| NodeError::Config {
            what: path.display().to_string(),
            reason: e.to_string(),
        })?,
        None => with_hrc_defaults(Config::default())?,
    };
    let router = match &args.mode {
        Some(mode) => mode == "router",
        None => c.get_json("mode").is_ok_and(|m| m.contains("router")),
    };
    let mut set = |key: &str, value: String| {
        c.insert_json5(key, &value).map_err(|e| NodeError::Config {
            what: format!("{key} = {value}"),
            reason: e.to_string(),
        })
    };
    if let Some(mode) = &args.mode {
        set("mode", json_string(mode))?;
    }
    if !args.connect.is_empty() {
        set("connect/endpoints", json_list(&args.connect))?;
    }
    if !args.listen.is_empty() {
        set("listen/endpoints", json_list(&args.listen))?;
    }
    set("scouting/multicast/enabled", args.multicast.to_string())?;
    if let Some((user, password)) = credentials(&args.credentials)? {
        set("transport/auth/usrpwd/user", json_string(&user))?;
        set("transport/auth/usrpwd/password", json_string(&password))?;
    }
    if let Some(dir) = &args.credentials.tls_dir {
        for (key, value) in tls_settings(dir, router, args.credentials.user.as_deref())? {
            set(key, value)?;
        }
    }
    for kv in &args.cfg {
        let (key, value) = kv.split_once(':').ok_or_else(|| NodeError::Config {
            what: kv.clone(),
            reason: "expected KEY:VALUE".into(),
        })?;
        set(key, value.to_owned())?;
    }
    Ok(c)
}

/// Where hrc differs from zenoh's defaults (a configuration file replaces these: the shipped ones in
/// deploy/zenoh/ say the same). Transmit queues of 16 batches for the data priorities instead of 2:
/// perception puts every person's sample of a tick at once, express, one batch each, and with 2
/// slots a burst of 8 was dropped whenever the sending task lagged 1 ms behind (`hrc soak` lost a
/// tick or two a minute on a loaded machine).
fn with_hrc_defaults(mut c: Config) -> Result<Config, NodeError> {
    for (key, value) in [
        ("transport/link/tx/queue/size/real_time", "4"),
        ("transport/link/tx/queue/size/data_high", "16"),
        ("transport/link/tx/queue/size/data", "16"),
    ] {
        c.insert_json5(key, value).map_err(|e| NodeError::Config {
            what: format!("{key} = {value}"),
            reason: e.to_string(),
        })?;
    }
    Ok(c)
}

/// The user and the password (the first line of its file), if a user is given.
fn credentials(c: &Credentials) -> Result<Option<(String, String)>, NodeError> {
    let (Some(user), Some(file)) = (&c.user, &c.password_file) else {
        return match (&c.user, &c.password_file) {
            (None, None) => Ok(None),
            _ => Err(NodeError::Config {
                what: "credentials".into(),
                reason: "--user and --password-file go together".into(),
            }),
        };
    };
    let bad = |reason: String| NodeError::Config {
        what: format!("password file {}", file.display()),
        reason,
    };
    let text = std::fs::read_to_string(file).map_err(|e| bad(e.to_string()))?;
    let password = text.lines().next().unwrap_or("").trim_end();
    if password.is_empty() {
        return Err(bad("it is empty".into()));
    }
    if user.is_empty() || user.contains(':') {
        return Err(NodeError::Config {
            what: format!("user {user:?}"),
            reason: "a user name is not empty and has no ':'".into(),
        });
    }
    Ok(Some((user.clone(), password.to_owned())))
}

/// Mutual TLS from a folder of certificates: the CA that signs every peer, and this node's own
/// certificate and key, the router's to listen with or the user's to connect with.
fn tls_settings(
    dir: &std::path::Path,
    router: bool,
    user: Option<&str>,
) -> Result<Vec<(&'static str, String)>, NodeError> {
    let name = match (router, user) {
        (true, _) => "router",
        (false, Some(u)) => u,
        (false, None) => {
            return Err(NodeError::Config {
                what: format!("--tls-dir {}", dir.display()),
                reason: "a client needs --user: whose certificate to present".into(),
            });
        }
    };
    let file = |f: String| -> Result<String, NodeError> {
        let path = dir.join(&f);
        if !path.is_file() {
            return Err(NodeError::Config {
                what: format!("--tls-dir {}", dir.display()),
                reason: format!("{f} is not there (deploy/tls/make-test-ca.sh makes it)"),
            });
        }
        Ok(json_string(&path.display().to_string()))
    };
    let (key, cert) = if router {
        (
            "transport/link/tls/listen_private_key",
            "transport/link/tls/listen_certificate",
        )
    } else {
        (
            "transport/link/tls/connect_private_key",
            "transport/link/tls/connect_certificate",
        )
    };
    Ok(vec![
        (
            "transport/link/tls/root_ca_certificate",
            file("ca.pem".into())?,
        ),
        ("transport/link/tls/enable_mtls", "true".into()),
        (key, file(format!("{name}.key"))?),
        (cert, file(format!("{name}.pem"))?),
    ])
}

fn json_string(s: &str) -> String {
    format!("\"{}\"", s.replace('\\', "\\\\").replace('"', "\\\""))
}

fn json_list(items: &[String]) -> String {
    format!(
        "[{}]",
        items
            .iter()
            .map(|s| json_string(s))
            .collect::<Vec<_>>()
            .join(",")
    )
}

/// A service's place on the bus: its session, the cell's keys, its name.
pub struct Node {
    pub session: zenoh::Session,
    pub keys: Keys,
    pub service: Service,
    pub instance: InstanceId,
}

impl Node {
    /// Open a session for `service`.
    pub async fn open(args: &CommonArgs, service: Service) -> Result<Self, NodeError> {
        let session = zenoh::open(zenoh_config(args)?)
            .await
            .map_err(|e| NodeError::Open(e.to_string()))?;
        Self::on(session, args, service).await
    }

    /// Join an existing session (several services in one process share one).
    pub async fn on(
        session: zenoh::Session,
        args: &CommonArgs,
        service: Service,
    ) -> Result<Self, NodeError> {
        let keys = Keys::new(&args.cell);
        let instance = match &args.instance {
            Some(i) => i.clone(),
            None => default_instance(),
        };
        Ok(Self {
            session,
            keys,
            service,
            instance,
        })
    }

    /// Declare the liveliness token `hrc/{cell}/alive/{service}/{instance}`: call it once every
    /// subscription and queryable is declared, so "alive" means "ready". The token is withdrawn when
    /// the returned handle drops (and by zenoh when the process dies).
    pub async fn announce(&self) -> Result<zenoh::liveliness::LivelinessToken, NodeError> {
        self.session
            .liveliness()
            .declare_token(self.keys.alive(self.service, &self.instance))
            .await
            .map_err(|e| NodeError::Zenoh(e.to_string()))
    }
}

/// The services of the cell whose liveliness token answers now (waiting at most `timeout`).
pub async fn alive_services(
    session: &zenoh::Session,
    keys: &Keys,
    timeout: std::time::Duration,
) -> Result<std::collections::BTreeSet<Service>, NodeError> {
    let replies = session
        .liveliness()
        .get(keys.alive_all())
        .timeout(timeout)
        .await
        .map_err(|e| NodeError::Zenoh(e.to_string()))?;
    let mut up = std::collections::BTreeSet::new();
    while let Ok(reply) = replies.recv_async().await {
        if let Ok(token) = reply.result()
            && let Some(hrc_msgs::keys::Key::Alive(service, _)) =
                keys.parse(token.key_expr().as_str())
        {
            up.insert(service);
        }
    }
    Ok(up)
}

/// How long a health check waits for the router and for the answer.
const HEALTH_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(2);

/// The check behind `--health`: a session of its own (which declares nothing) asks the bus for the
/// liveliness token of `service`, instance as in `args`. Ok once the token answers: the service is
/// connected and every subscription of it is declared.
pub async fn check_health(args: &CommonArgs, service: Service) -> Result<(), NodeError> {
    let instance = args.instance.clone().unwrap_or_else(default_instance);
    let keys = Keys::new(&args.cell);
    let mut config = zenoh_config(args)?;
    // However the service waits for its router, a health check must answer in time.
    config
        .insert_json5(
            "connect/timeout_ms",
            &HEALTH_TIMEOUT.as_millis().to_string(),
        )
        .and_then(|_| config.insert_json5("listen/endpoints", "[]"))
        .map_err(|e| NodeError::Config {
            what: "health check".into(),
            reason: e.to_string(),
        })?;
    let session = zenoh::open(config)
        .await
        .map_err(|e| NodeError::Open(e.to_string()))?;
    let key = keys.alive(service, &instance);
    let replies = session
        .liveliness()
        .get(&key)
        .timeout(HEALTH_TIMEOUT)
        .await
        .map_err(|e| NodeError::Zenoh(e.to_string()))?;
    let alive = replies
        .recv_async()
        .await
        .is_ok_and(|reply| reply.result().is_ok());
    let _ = session.close().await;
    if alive {
        Ok(())
    } else {
        Err(NodeError::Zenoh(format!("no liveliness token {key}")))
    }
}

/// The host name when it is a valid id, else `pid-<pid>`.
fn default_instance() -> InstanceId {
    let host = std::fs::read_to_string("/etc/hostname")
        .unwrap_or_default()
        .trim()
        .to_lowercase();
    host.parse()
        .or_else(|_| InstanceId::new(format!("pid-{}", std::process::id())))
        .expect("pid-<digits> is a valid id")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args() -> CommonArgs {
        CommonArgs::local("c".parse().unwrap())
    }

    #[test]
    fn flags_reach_the_config() {
        let mut a = args();
        a.mode = Some("client".into());
        a.connect = vec!["tcp/127.0.0.1:7447".into()];
        a.cfg = vec!["transport/link/tx/lease:3000".into()];
        let c = zenoh_config(&a).unwrap();
        let json = format!("{c}");
        assert!(
            json.contains("client") && json.contains("tcp/127.0.0.1:7447"),
            "{json}"
        );
        assert!(json.contains("3000"), "{json}");
    }

    #[test]
    fn credentials_come_from_the_password_file() {
        let dir = std::env::temp_dir().join(format!("hrc-creds-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("planner.password");
        std::fs::write(&file, "s3cret\"pw\nsecond line\n").unwrap();
        let mut a = args();
        a.credentials = Credentials {
            user: Some("planner".into()),
            password_file: Some(file.clone()),
            ..Default::default()
        };
        let json = format!("{}", zenoh_config(&a).unwrap());
        assert!(
            json.contains("planner") && json.contains("s3cret"),
            "{json}"
        );
        assert!(!json.contains("second line"), "{json}");

        std::fs::write(&file, "\n").unwrap();
        let e = zenoh_config(&a).unwrap_err().to_string();
        assert!(e.contains("planner.password") && e.contains("empty"), "{e}");
        a.credentials.password_file = Some(dir.join("missing"));
        assert!(
            zenoh_config(&a)
                .unwrap_err()
                .to_string()
                .contains("missing")
        );
        a.credentials.password_file = None;
        assert!(
            zenoh_config(&a)
                .unwrap_err()
                .to_string()
                .contains("go together")
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn tls_needs_whose_certificate_and_says_which_file_is_missing() {
        let mut a = args();
        a.credentials.tls_dir = Some("/nonexistent/tls".into());
        let e = zenoh_config(&a).unwrap_err().to_string();
        assert!(e.contains("--user"), "{e}");
        a.mode = Some("router".into());
        let e = zenoh_config(&a).unwrap_err().to_string();
        assert!(
            e.contains("ca.pem") && e.contains("/nonexistent/tls"),
            "{e}"
        );
    }

    #[test]
    fn bad_settings_say_what_is_wrong() {
        let mut a = args();
        a.cfg = vec!["no-colon".into()];
        assert!(
            zenoh_config(&a)
                .unwrap_err()
                .to_string()
                .contains("KEY:VALUE")
        );
        a.cfg = vec!["transport/link/tx/lease:\"soon\"".into()];
        assert!(
            zenoh_config(&a)
                .unwrap_err()
                .to_string()
                .contains("transport/link/tx/lease")
        );
        a.cfg = vec![];
        a.config = Some("/nonexistent/zenoh.json5".into());
        assert!(
            zenoh_config(&a)
                .unwrap_err()
                .to_string()
                .contains("/nonexistent/zenoh.json5")
        );
    }
}
