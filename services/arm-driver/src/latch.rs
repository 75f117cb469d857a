//! The e-stop's latch on disk, so that it survives a restart of the driver (ISO 13850: an engaged
//! e-stop stays engaged until it is reset, whatever happens to the controller in between).
//!
//! One small JSON file, replaced whole: written to a temporary file beside it, synced, renamed over
//! it, and the directory synced, so a crash at any moment leaves the old latch or the new one,
//! never half of either. A driver that finds the file latched, or cannot read it, or finds no file
//! at all, starts latched: a missing file passes for a first start only with `--first-start`. One
//! that finds a released latch starts holding until the operator resumes.

use hrc_arm::driver::Latch;
use hrc_msgs::msg::bounded_reason;
use std::fs::File;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use thiserror::Error;

#[derive(Debug, Error)]
pub enum LatchFileError {
    #[error("cannot read the latch file {}", path.display())]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("the latch file {} holds no latch", path.display())]
    Parse {
        path: PathBuf,
        #[source]
        source: serde_json::Error,
    },
    #[error("cannot write the latch file {}", path.display())]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

/// Where a driver keeps its latch.
#[derive(Clone, Debug)]
pub struct LatchFile {
    path: PathBuf,
}

impl LatchFile {
    pub fn new(path: impl Into<PathBuf>) -> Self {
        Self { path: path.into() }
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// What the file holds; `None` when there is no file.
    pub fn load(&self) -> Result<Option<Latch>, LatchFileError> {
        let text = match std::fs::read(&self.path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(source) => {
                return Err(LatchFileError::Read {
                    path: self.path.clone(),
                    source,
                });
            }
        };
        serde_json::from_slice(&text)
            .map(Some)
            .map_err(|source| LatchFileError::Parse {
                path: self.path.clone(),
                source,
            })
    }

    /// Replace the file's latch with `latch`, durably: when this returns `Ok`, a crash or a power
    /// cut keeps it.
    pub fn store(&self, latch: &Latch) -> Result<(), LatchFileError> {
        let write = |source| LatchFileError::Write {
            path: self.path.clone(),
            source,
        };
        let dir = match self.path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d.to_owned(),
            _ => PathBuf::from("."),
        };
        let mut tmp_name = self.path.file_name().unwrap_or_default().to_owned();
        tmp_name.push(".tmp");
        let tmp = dir.join(tmp_name);
        let json = serde_json::to_vec(latch).map_err(|e| write(std::io::Error::other(e)))?;
        let mut f = File::create(&tmp).map_err(write)?;
        f.write_all(&json).map_err(write)?;
        f.write_all(b"\n").map_err(write)?;
        f.sync_all().map_err(write)?;
        drop(f);
        std::fs::rename(&tmp, &self.path).map_err(write)?;
        // The rename is durable once the directory is.
        File::open(&dir).and_then(|d| d.sync_all()).map_err(write)?;
        Ok(())
    }

    /// The latch a driver starts with, and a sentence for its log. Latched if the file says so,
    /// cannot be read, or is missing without `first_start`; otherwise waiting for the operator's
    /// resume, or released when `start_resumed` (a simulated arm only) and nobody had reset an
    /// e-stop without resuming.
    pub fn starting_latch(&self, start_resumed: bool, first_start: bool) -> (Latch, String) {
        match self.load() {
            Err(e) => {
                let why = chain(&e);
                (
                    Latch::Engaged {
                        reason: bounded_reason(&format!("the latch file cannot be read: {why}"))
                            .to_owned(),
                    },
                    format!("starting latched: {why}"),
                )
            }
            Ok(None) if !first_start => {
                let why = format!(
                    "no latch file at {}: it was lost, or this is a first start (--first-start)",
                    self.path.display()
                );
                (
                    Latch::Engaged {
                        reason: bounded_reason(&why).to_owned(),
                    },
                    format!("starting latched: {why}"),
                )
            }
            Ok(None) if start_resumed => (
                Latch::Released,
                format!("first start ({} is new); released", self.path.display()),
            ),
            Ok(None) => (
                Latch::AwaitingResume {
                    why: "the driver started".into(),
                },
                format!(
                    "first start ({} is new); holding until the operator resumes",
                    self.path.display()
                ),
            ),
            Ok(Some(Latch::Released)) if start_resumed => {
                (Latch::Released, "released, as it was".to_owned())
            }
            Ok(Some(kept)) => {
                let latch = Latch::on_start(kept);
                let said = match &latch {
                    Latch::Engaged { .. } => "the e-stop was engaged: starting latched",
                    _ => "holding until the operator resumes",
                };
                (latch, said.to_owned())
            }
        }
    }
}

/// The driver's state folder: `$STATE_DIRECTORY` (systemd's `StateDirectory=`), else
/// `$XDG_STATE_HOME/hrc`, else `$HOME/.local/state/hrc`, else `/var/lib/hrc`.
pub fn state_folder() -> PathBuf {
    let var = |name| {
        std::env::var_os(name)
            .filter(|v| !v.is_empty())
            .map(PathBuf::from)
    };
    if let Some(d) = var("STATE_DIRECTORY") {
        // systemd may list several, separated by colons: the first is ours.
        let first = d
            .to_string_lossy()
            .split(':')
            .next()
            .unwrap_or_default()
            .to_owned();
        return PathBuf::from(first);
    }
    if let Some(d) = var("XDG_STATE_HOME") {
        return d.join("hrc");
    }
    if let Some(home) = var("HOME") {
        return home.join(".local/state/hrc");
    }
    PathBuf::from("/var/lib/hrc")
}

/// An error and its causes, in one line.
pub fn chain(e: &dyn std::error::Error) -> String {
    let mut s = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        s.push_str(": ");
        s.push_str(&c.to_string());
        cause = c.source();
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("hrc-latch-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn a_latch_survives_and_an_unreadable_file_starts_latched() {
        let d = dir("survives");
        let f = LatchFile::new(d.join("latch.json"));
        // No file and no word that this is a first start: latched (main took a lost file for a
        // first start, and the arm moved after a resume alone).
        for start_resumed in [false, true] {
            let (l, said) = f.starting_latch(start_resumed, false);
            assert!(l.is_engaged(), "{l:?}");
            assert!(said.contains("--first-start"), "{said}");
        }
        // First start: holding, not moving (unless a simulated arm asks to start released).
        let (l, _) = f.starting_latch(false, true);
        assert!(matches!(l, Latch::AwaitingResume { .. }), "{l:?}");
        assert_eq!(f.starting_latch(true, true).0, Latch::Released);
        // Engaged, then "restarted": latched, whatever the flag.
        f.store(&Latch::Engaged {
            reason: "operator".into(),
        })
        .unwrap();
        for start_resumed in [false, true] {
            let (l, said) = f.starting_latch(start_resumed, true);
            assert!(l.is_engaged(), "{l:?}");
            assert!(said.contains("latched"), "{said}");
        }
        // Reset but not resumed: still waiting, whatever the flag.
        f.store(&Latch::AwaitingResume {
            why: "e-stop reset".into(),
        })
        .unwrap();
        assert!(matches!(
            f.starting_latch(true, true).0,
            Latch::AwaitingResume { .. }
        ));
        // Released: a restart waits for the operator again.
        f.store(&Latch::Released).unwrap();
        assert!(matches!(
            f.starting_latch(false, true).0,
            Latch::AwaitingResume { .. }
        ));
        // Garbage, or a directory where the file should be: latched.
        std::fs::write(f.path(), b"{\"latch\": \"whatever\"}").unwrap();
        assert!(f.starting_latch(true, true).0.is_engaged());
        let g = LatchFile::new(&d);
        assert!(g.starting_latch(true, true).0.is_engaged());
        assert!(g.store(&Latch::Released).is_err());
        let _ = std::fs::remove_dir_all(&d);
    }
}
