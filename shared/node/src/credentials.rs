//! The cell's credentials: a random password per user of the shipped router configuration
//! (`deploy/zenoh/router.json5`), one file per user for that client's `--password-file`, and the
//! router's dictionary of `user:password` lines. `hrc credentials` writes them; so do the tests.

use std::io::{Read as _, Write as _};
use std::os::unix::fs::{OpenOptionsExt as _, PermissionsExt as _};
use std::path::Path;

/// The users of the shipped router configuration, each with its rights there.
pub const USERS: [&str; 11] = [
    "perception",
    "tracker",
    "intent",
    "planner",
    "arm-driver",
    "clock",
    "ros2",
    "ros2-control",
    "console",
    "operator",
    "observer",
];

/// The router's dictionary in `dir`.
pub const DICTIONARY: &str = "credentials.txt";

/// A user's password file in `dir`.
pub fn password_file(dir: &Path, user: &str) -> std::path::PathBuf {
    dir.join(format!("{user}.password"))
}

/// The mode of every file written here: its owner's only. A password or the dictionary read by
/// anyone else on the host is a way onto the bus as that user (as the arm driver: the arm).
pub const SECRET_MODE: u32 = 0o600;

/// Write `dir/{user}.password` for every user that has none (128 random bits as hex, from the
/// system's random source), then the dictionary from them: running it again changes nothing.
/// `dir` and every file in it are readable by their owner only ([`SECRET_MODE`]): each file is
/// created with that mode, so it is never readable by others, not even for an instant; a file left
/// by an older hrc with a wider mode is narrowed. A container that runs as another uid reads its
/// file only if it runs as the owner (docker-compose.yml: `HRC_UID`).
pub fn write(dir: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(dir)?;
    std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o700))?;
    let mut random = std::fs::File::open("/dev/urandom")?;
    let mut dictionary = String::new();
    for user in USERS {
        let file = password_file(dir, user);
        let existing = std::fs::read_to_string(&file).unwrap_or_default();
        let password = match existing.lines().next().map(str::trim_end) {
            Some(p) if !p.is_empty() => {
                std::fs::set_permissions(&file, std::fs::Permissions::from_mode(SECRET_MODE))?;
                p.to_owned()
            }
            _ => {
                let mut bytes = [0u8; 16];
                random.read_exact(&mut bytes)?;
                let p: String = bytes.iter().map(|b| format!("{b:02x}")).collect();
                write_secret(&file, &format!("{p}\n"))?;
                p
            }
        };
        dictionary.push_str(&format!("{user}:{password}\n"));
    }
    let path = dir.join(DICTIONARY);
    let staged = dir.join(format!("{DICTIONARY}.new"));
    write_secret(&staged, &dictionary)?;
    std::fs::rename(staged, path)
}

/// Write `text` to a fresh file at `path` created with [`SECRET_MODE`] (one there is replaced: an
/// existing file would keep its own mode).
fn write_secret(path: &Path, text: &str) -> std::io::Result<()> {
    match std::fs::remove_file(path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(e),
        _ => {}
    }
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(SECRET_MODE)
        .open(path)?;
    f.write_all(text.as_bytes())?;
    f.sync_all()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_user_gets_a_password_once_and_the_dictionary_has_them_all() {
        let dir = std::env::temp_dir().join(format!("hrc-credentials-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        write(&dir).unwrap();
        let dictionary = std::fs::read_to_string(dir.join(DICTIONARY)).unwrap();
        let first = std::fs::read_to_string(password_file(&dir, "planner")).unwrap();
        assert_eq!(first.trim().len(), 32);
        assert_eq!(dictionary.lines().count(), USERS.len());
        assert!(dictionary.contains(&format!("planner:{}", first.trim())));
        assert!(dictionary.contains("ros2-control:"));
        let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode(&dir), 0o700);
        for user in USERS {
            assert_eq!(mode(&password_file(&dir, user)), SECRET_MODE, "{user}");
        }
        assert_eq!(mode(&dir.join(DICTIONARY)), SECRET_MODE);
        let other = std::fs::read_to_string(password_file(&dir, "observer")).unwrap();
        assert_ne!(first, other);
        // Again: nothing changes, but a file an older hrc left world-readable is narrowed (the bad
        // outcome, a 0644 file, is what the first line makes).
        let old = password_file(&dir, "observer");
        std::fs::set_permissions(&old, std::fs::Permissions::from_mode(0o644)).unwrap();
        assert_eq!(mode(&old), 0o644);
        write(&dir).unwrap();
        assert_eq!(
            std::fs::read_to_string(dir.join(DICTIONARY)).unwrap(),
            dictionary
        );
        assert_eq!(mode(&old), SECRET_MODE);
        assert_eq!(mode(&dir.join(DICTIONARY)), SECRET_MODE);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
