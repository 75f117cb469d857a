//! The cell's credentials: a random password per user of the shipped router configuration
//! (`deploy/zenoh/router.json5`), one file per user for that client's `--password-file`, and the
//! router's dictionary of `user:password` lines. `hrc credentials` writes them; so do the tests.

use std::io::Read as _;
use std::path::Path;

/// The users of the shipped router configuration, each with its rights there.
pub const USERS: [&str; 10] = [
    "perception",
    "tracker",
    "intent",
    "planner",
    "arm-driver",
    "clock",
    "ros2",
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

/// Write `dir/{user}.password` for every user that has none (128 random bits as hex, from the
/// system's random source), then the dictionary from them: running it again changes nothing.
/// `dir` is made readable by its owner only; the files in it are world-readable, so that a container
/// running as an unprivileged user can read the one file mounted into it.
pub fn write(dir: &Path) -> std::io::Result<()> {
    use std::os::unix::fs::PermissionsExt as _;
    std::fs::create_dir_all(dir)?;
    std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o700))?;
    let mut random = std::fs::File::open("/dev/urandom")?;
    let mut dictionary = String::new();
    for user in USERS {
        let file = password_file(dir, user);
        let existing = std::fs::read_to_string(&file).unwrap_or_default();
        let password = match existing.lines().next().map(str::trim_end) {
            Some(p) if !p.is_empty() => p.to_owned(),
            _ => {
                let mut bytes = [0u8; 16];
                random.read_exact(&mut bytes)?;
                let p: String = bytes.iter().map(|b| format!("{b:02x}")).collect();
                std::fs::write(&file, format!("{p}\n"))?;
                p
            }
        };
        std::fs::set_permissions(&file, std::fs::Permissions::from_mode(0o644))?;
        dictionary.push_str(&format!("{user}:{password}\n"));
    }
    let path = dir.join(DICTIONARY);
    let staged = dir.join(format!("{DICTIONARY}.new"));
    std::fs::write(&staged, dictionary)?;
    std::fs::set_permissions(&staged, std::fs::Permissions::from_mode(0o644))?;
    std::fs::rename(staged, path)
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
        let other = std::fs::read_to_string(password_file(&dir, "observer")).unwrap();
        assert_ne!(first, other);
        // Again: nothing changes.
        write(&dir).unwrap();
        assert_eq!(
            std::fs::read_to_string(dir.join(DICTIONARY)).unwrap(),
            dictionary
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
