//! Tracing to stderr, filtered by `RUST_LOG` (default: `info` for hrc, `warn` for zenoh), with every
//! secret the process knows hidden: at any level, from any crate (zenoh prints its whole
//! configuration, passwords included, at debug level), a password never reaches the log.

use std::io::Write as _;
use std::sync::RwLock;

/// The secrets to hide, longest first (so one that contains another is hidden whole).
static SECRETS: RwLock<Vec<String>> = RwLock::new(Vec::new());

/// What a hidden secret reads as.
pub const HIDDEN: &str = "[hidden]";

/// Hide `secret` from every log line from now on (empty strings and one-character strings are not
/// secrets worth hiding: every log line would be mangled).
pub fn hide(secret: &str) {
    if secret.chars().count() < 2 {
        return;
    }
    let mut all = SECRETS.write().unwrap_or_else(|e| e.into_inner());
    if !all.iter().any(|s| s == secret) {
        all.push(secret.to_owned());
        all.sort_by_key(|s| std::cmp::Reverse(s.len()));
    }
}

/// `line` with every known secret replaced by [`HIDDEN`].
pub fn redact(line: &str) -> String {
    let all = SECRETS.read().unwrap_or_else(|e| e.into_inner());
    let mut out = line.to_owned();
    for s in all.iter() {
        if out.contains(s.as_str()) {
            out = out.replace(s.as_str(), HIDDEN);
        }
    }
    out
}

/// One log event, held until it is complete, then written to stderr with the secrets hidden.
pub struct Redacting(Vec<u8>);

impl std::io::Write for Redacting {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.extend_from_slice(buf);
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl Drop for Redacting {
    fn drop(&mut self) {
        let line = redact(&String::from_utf8_lossy(&self.0));
        let _ = std::io::stderr().lock().write_all(line.as_bytes());
    }
}

fn redacting() -> Redacting {
    Redacting(Vec::with_capacity(256))
}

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
        .with_writer(redacting)
        .try_init();
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_hidden_secret_never_reaches_a_line_and_the_rest_does() {
        hide("s3cret-pa55");
        hide("s3cret-pa55-longer");
        hide("x");
        assert_eq!(
            redact("password: \"s3cret-pa55-longer\", again s3cret-pa55; x"),
            "password: \"[hidden]\", again [hidden]; x"
        );
        assert_eq!(redact("nothing to hide"), "nothing to hide");
    }
}
