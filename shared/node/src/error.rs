//! Why a service could not join the bus, use it, or pass a health check. Each error keeps its cause.

use thiserror::Error;

/// Why a service could not join the bus or use it. Each keeps its cause.
#[derive(Debug, Error)]
pub enum NodeError {
    /// zenoh refused a configuration file or a setting.
    #[error("zenoh configuration {what}")]
    Config {
        what: String,
        #[source]
        source: zenoh::Error,
    },
    /// Arguments that cannot work together.
    #[error("{what}: {reason}")]
    Arguments { what: String, reason: &'static str },
    #[error("cannot read {what} {}", path.display())]
    Read {
        what: &'static str,
        path: std::path::PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("cannot open the zenoh session")]
    Open(#[source] zenoh::Error),
    /// A declaration, put or query on the open session failed.
    #[error("zenoh could not {action} {key}")]
    Zenoh {
        action: &'static str,
        key: String,
        #[source]
        source: zenoh::Error,
    },
    #[error(transparent)]
    Encode(#[from] hrc_msgs::codec::EncodeError),
    /// Something the code just made is not there: a bug, reported rather than panicking.
    #[error("internal: {0} is missing")]
    Missing(&'static str),
    /// A service declared what its row of the dataflow table ([`hrc_msgs::dataflow`]) does not
    /// name: a bug in the service, or a table to update (and the router's access control with it).
    #[error("{service} may not {} {key}: its row of the dataflow table does not name it", access.verb())]
    NotInTable {
        service: hrc_msgs::Service,
        access: hrc_msgs::dataflow::Access,
        key: String,
    },
}

impl NodeError {
    /// `map_err` for a zenoh call that `action`s `key`.
    pub fn zenoh(action: &'static str, key: &str) -> impl FnOnce(zenoh::Error) -> NodeError {
        let key = key.to_owned();
        move |source| NodeError::Zenoh {
            action,
            key,
            source,
        }
    }

    pub(crate) fn config(what: impl Into<String>) -> impl FnOnce(zenoh::Error) -> NodeError {
        let what = what.into();
        move |source| NodeError::Config { what, source }
    }
}

/// A health check that did not pass.
#[derive(Debug, Error)]
pub enum HealthError {
    #[error(transparent)]
    Node(#[from] NodeError),
    /// The bus answered, and the service's liveliness token is not on it.
    #[error("no liveliness token {key}: the service is not up, or not ready")]
    NotAlive { key: String },
}
