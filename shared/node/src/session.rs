//! The zenoh session of a service: configuration from [`CommonArgs`], and [`Node`].

use crate::args::{CommonArgs, Credentials};
use crate::clock::Clock;
use crate::error::{HealthError, NodeError};
use crate::horizon::Horizon;
use crate::wire::Bus;
use hrc_msgs::dataflow::{Access, Role, Topic};
use hrc_msgs::{InstanceId, Keys, Service};
use std::sync::Arc;
use zenoh::Config;

/// The zenoh configuration for these arguments: the file (or defaults), then mode, endpoints,
/// scouting and `--cfg`, in that order, so the command line wins.
pub fn zenoh_config(args: &CommonArgs) -> Result<Config, NodeError> {
    let mut c = match &args.config {
        Some(path) => {
            Config::from_file(path).map_err(NodeError::config(path.display().to_string()))?
        }
        None => with_hrc_defaults(Config::default())?,
    };
    let router = match &args.mode {
        Some(mode) => mode == "router",
        None => c.get_json("mode").is_ok_and(|m| m.contains("router")),
    };
    let mut set = |key: &str, value: String| {
        c.insert_json5(key, &value)
            .map_err(NodeError::config(format!("{key} = {value}")))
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
        let (key, value) = kv.split_once(':').ok_or_else(|| NodeError::Arguments {
            what: format!("--cfg {kv}"),
            reason: "expected KEY:VALUE",
        })?;
        set(key, value.to_owned())?;
    }
    hide_secrets(&c);
    Ok(c)
}

/// Every secret the configuration holds, hidden from the logs from now on: the client's password,
/// wherever it came from, and the passwords of a router's dictionary (zenoh logs its configuration
/// at debug level, and more at trace).
fn hide_secrets(c: &Config) {
    let text = |key: &str| {
        c.get_json(key)
            .ok()
            .and_then(|j| serde_json::from_str::<String>(&j).ok())
    };
    if let Some(password) = text("transport/auth/usrpwd/password") {
        crate::log::hide(&password);
    }
    if let Some(file) = text("transport/auth/usrpwd/dictionary_file")
        && let Ok(dictionary) = std::fs::read_to_string(&file)
    {
        for line in dictionary.lines() {
            if let Some((_, password)) = line.split_once(':') {
                crate::log::hide(password.trim_end());
            }
        }
    }
}

/// A client session for `common`, waiting at most `timeout_ms` for its router, or for as long as it
/// takes with `None` (a long-running tool started before its router): the tools' and the
/// benches' way onto a cell's bus.
pub async fn open_waiting(
    common: &CommonArgs,
    timeout_ms: Option<u64>,
) -> Result<zenoh::Session, NodeError> {
    let mut common = common.clone();
    let timeout = timeout_ms.map_or(-1, |ms| i64::try_from(ms).unwrap_or(i64::MAX));
    common.cfg = vec![format!("connect/timeout_ms:{timeout}")];
    zenoh::open(zenoh_config(&common)?)
        .await
        .map_err(NodeError::Open)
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
        c.insert_json5(key, value)
            .map_err(NodeError::config(format!("{key} = {value}")))?;
    }
    Ok(c)
}

/// The user and the password (the first line of its file), if a user is given.
fn credentials(c: &Credentials) -> Result<Option<(String, String)>, NodeError> {
    let (Some(user), Some(file)) = (&c.user, &c.password_file) else {
        return match (&c.user, &c.password_file) {
            (None, None) => Ok(None),
            _ => Err(NodeError::Arguments {
                what: "credentials".into(),
                reason: "--user and --password-file go together",
            }),
        };
    };
    let text = std::fs::read_to_string(file).map_err(|source| NodeError::Read {
        what: "password file",
        path: file.clone(),
        source,
    })?;
    let password = text.lines().next().unwrap_or("").trim_end();
    crate::log::hide(password);
    if password.is_empty() {
        return Err(NodeError::Arguments {
            what: format!("password file {}", file.display()),
            reason: "it is empty",
        });
    }
    if user.is_empty() || user.contains(':') {
        return Err(NodeError::Arguments {
            what: format!("user {user:?}"),
            reason: "a user name is not empty and has no ':'",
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
            return Err(NodeError::Arguments {
                what: format!("--tls-dir {}", dir.display()),
                reason: "a client needs --user: whose certificate to present",
            });
        }
    };
    let file = |f: String| -> Result<String, NodeError> {
        let path = dir.join(&f);
        if !path.is_file() {
            return Err(NodeError::Arguments {
                what: format!("--tls-dir {}: {f}", dir.display()),
                reason: "it is not there (deploy/tls/make-test-ca.sh makes it)",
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
    /// What this service refuses as stamped in the future, and how many it did.
    pub horizon: Arc<Horizon>,
}

impl Node {
    /// Open a session for `service`.
    pub async fn open(args: &CommonArgs, service: Service) -> Result<Self, NodeError> {
        let session = zenoh::open(zenoh_config(args)?)
            .await
            .map_err(NodeError::Open)?;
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
        let tolerance = args.future_tolerance_ms / 1e3;
        if !(tolerance.is_finite() && tolerance >= 0.0) {
            return Err(NodeError::Arguments {
                what: format!("--future-tolerance-ms {}", args.future_tolerance_ms),
                reason: "must be a number of ms, 0 or more",
            });
        }
        Ok(Self {
            session,
            keys,
            service,
            instance,
            horizon: Arc::new(Horizon::new(tolerance)),
        })
    }

    /// A queryable on `key`, which this service's row of the dataflow table must say it answers.
    pub async fn queryable(
        &self,
        key: &str,
    ) -> Result<
        zenoh::query::Queryable<zenoh::handlers::FifoChannelHandler<zenoh::query::Query>>,
        NodeError,
    > {
        self.may(Access::Answer, key)?;
        self.session
            .declare_queryable(key)
            .await
            .map_err(NodeError::zenoh("declare the queryable", key))
    }

    /// The clock this service runs on: the cell's simulation clock with `--sim-clock`, else wall
    /// time. Ticks that fail to decode are counted and logged.
    pub async fn clock(&self, sim_clock: bool) -> Result<Clock, NodeError> {
        if sim_clock {
            let rejects = Arc::new(crate::wire::Rejects::new("clock tick"));
            Clock::follow(&self.session, &self.keys, rejects).await
        } else {
            Ok(Clock::wall())
        }
    }

    /// Declare the liveliness token `hrc/{cell}/alive/{service}/{instance}`: call it once every
    /// subscription and queryable is declared, so "alive" means "ready". The token is withdrawn when
    /// the returned handle drops (and by zenoh when the process dies).
    pub async fn announce(&self) -> Result<zenoh::liveliness::LivelinessToken, NodeError> {
        let key = self.keys.alive(self.service, &self.instance);
        self.session
            .liveliness()
            .declare_token(&key)
            .await
            .map_err(NodeError::zenoh("declare the liveliness token", &key))
    }
}

/// A service declares only what its row of the dataflow table names: a key of another cell, or a
/// topic the row leaves out, is refused before zenoh sees it.
impl Bus for Node {
    fn session(&self) -> &zenoh::Session {
        &self.session
    }

    fn may(&self, access: Access, key: &str) -> Result<(), NodeError> {
        let ours = key
            .strip_prefix(self.keys.prefix())
            .is_some_and(|rest| rest.starts_with('/'));
        let topic = Topic::of_expr(key).filter(|_| ours);
        if topic.is_some_and(|t| Role::from(self.service).flow().allows(access, t)) {
            return Ok(());
        }
        Err(NodeError::NotInTable {
            service: self.service,
            access,
            key: key.to_owned(),
        })
    }
}

/// The liveliness tokens matching `key` that answer now (waiting at most `timeout`): the one
/// liveliness query, for health checks, the replay's guard and the benches alike.
pub async fn alive_tokens(
    session: &zenoh::Session,
    key: &str,
    timeout: std::time::Duration,
) -> Result<std::collections::BTreeSet<String>, NodeError> {
    let replies = session
        .liveliness()
        .get(key)
        .timeout(timeout)
        .await
        .map_err(NodeError::zenoh("query the liveliness of", key))?;
    let mut alive = std::collections::BTreeSet::new();
    while let Ok(reply) = replies.recv_async().await {
        if let Ok(token) = reply.result() {
            alive.insert(token.key_expr().as_str().to_owned());
        }
    }
    Ok(alive)
}

/// The services of the cell whose liveliness token answers now (waiting at most `timeout`).
pub async fn alive_services(
    session: &zenoh::Session,
    keys: &Keys,
    timeout: std::time::Duration,
) -> Result<std::collections::BTreeSet<Service>, NodeError> {
    let tokens = alive_tokens(session, &keys.alive_all(), timeout).await?;
    Ok(tokens
        .iter()
        .filter_map(|t| match keys.parse(t) {
            Some(hrc_msgs::keys::Key::Alive(service, _)) => Some(service),
            _ => None,
        })
        .collect())
}

/// How long a health check waits for the router and for the answer.
const HEALTH_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(2);

/// The check behind `--health`: a session of its own (which declares nothing) asks the bus for the
/// liveliness token of `service`, instance as in `args`. Ok once the token answers: the service is
/// connected and every subscription of it is declared.
pub async fn check_health(args: &CommonArgs, service: Service) -> Result<(), HealthError> {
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
        .map_err(NodeError::config("of the health check"))?;
    let session = zenoh::open(config).await.map_err(NodeError::Open)?;
    let key = keys.alive(service, &instance);
    let replies = session
        .liveliness()
        .get(&key)
        .timeout(HEALTH_TIMEOUT)
        .await
        .map_err(NodeError::zenoh("query the liveliness of", &key))?;
    let alive = replies
        .recv_async()
        .await
        .is_ok_and(|reply| reply.result().is_ok());
    let _ = session.close().await;
    if alive {
        Ok(())
    } else {
        Err(HealthError::NotAlive { key })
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
    use crate::wire::{Depth, Publisher, Qos, Subscriber};
    use hrc_msgs::Envelope;
    use hrc_msgs::msg::{ArmCommand, HandSample};

    fn args() -> CommonArgs {
        CommonArgs::local("c".parse().unwrap())
    }

    /// A service declares only what its row of the dataflow table names; the planner may command
    /// the arm, not put hands, take a tracker's JSON or answer for beliefs, nor reach another cell.
    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn a_service_declares_only_what_its_row_names() {
        let session = zenoh::open(zenoh_config(&args()).unwrap()).await.unwrap();
        let node = Node::on(session, &args(), Service::Planner).await.unwrap();
        let arm: hrc_msgs::ArmId = "wam".parse().unwrap();
        let h: hrc_msgs::HumanId = "h1".parse().unwrap();
        let cmd = Publisher::<ArmCommand>::declare(&node, node.keys.robot_cmd(&arm), Qos::Command);
        assert!(cmd.await.is_ok());
        let hand = Publisher::<HandSample>::declare(&node, node.keys.hand(&h), Qos::Stream).await;
        let refused = |r: Result<(), NodeError>, what: &str| match r {
            Err(NodeError::NotInTable { service, .. }) => assert_eq!(service, Service::Planner),
            other => panic!("{what}: {other:?}"),
        };
        refused(hand.map(drop), "a planner's hand");
        let tracker: Result<Subscriber<Envelope<HandSample>>, _> =
            Subscriber::declare(&node, node.keys.trackers(), Depth::All).await;
        refused(tracker.map(drop), "a planner taking a tracker's JSON");
        refused(
            node.queryable(&node.keys.beliefs()).await.map(drop),
            "a planner answering for beliefs",
        );
        let other = hrc_msgs::Keys::new(&"other".parse().unwrap());
        let elsewhere =
            Publisher::<ArmCommand>::declare(&node, other.robot_cmd(&arm), Qos::Command).await;
        refused(elsewhere.map(drop), "another cell's arm");
        // The message says who and what.
        let e = Publisher::<HandSample>::declare(&node, node.keys.hand(&h), Qos::Stream)
            .await
            .err()
            .unwrap();
        assert_eq!(
            e.to_string(),
            "planner may not put hrc/c/human/h1/hand: its row of the dataflow table does not name it"
        );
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
