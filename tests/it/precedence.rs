//! Task precedence in the study: `scenes/precedence.toml` runs with no violation by any algorithm,
//! and a robot told to ignore the order shows that a violation would be seen, by the study and by
//! `hrc analyze` over the study's recordings.

use std::path::{Path, PathBuf};
use std::process::Command;

fn hrc(args: &[&str], more: &[&Path]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_hrc"))
        .args(args)
        .args(more)
        .output()
        .expect("hrc runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

/// The study of 4 participants in `scene`, recorded: what it printed, and what `hrc analyze`
/// printed over its recordings.
fn study(scene: &str) -> (String, String) {
    let dir: PathBuf = std::env::temp_dir().join(format!(
        "hrc-precedence-{}-{}",
        std::process::id(),
        scene.len()
    ));
    let (out, rec) = (dir.join("out"), dir.join("rec"));
    let _ = std::fs::remove_dir_all(&dir);
    let args = [
        "study",
        "--seeds",
        "1",
        "--scene",
        scene,
        "--participants",
        "4",
        "--seed",
        "5",
    ];
    let printed = hrc(&args, &["--out".as_ref(), &out, "--record".as_ref(), &rec]);
    let analyzed = hrc(
        &["analyze", "--study"],
        &[
            &rec.join("manifest.csv"),
            "--out".as_ref(),
            &dir.join("analysis"),
        ],
    );
    (printed, analyzed)
}

fn violations(stdout: &str) -> usize {
    let line = stdout
        .lines()
        .find(|l| l.starts_with("Precedence violations:"))
        .unwrap_or_else(|| panic!("no precedence line in\n{stdout}"));
    line["Precedence violations:".len()..]
        .split_whitespace()
        .next()
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("{line}"))
}

#[test]
fn no_trial_of_any_algorithm_violates_the_order() {
    let (out, analyzed) = study("scenes/precedence.toml");
    assert_eq!(violations(&out), 0, "{out}");
    assert!(out.contains("in 12 trials"), "{out}");
    assert!(out.contains("Incomplete trials: 0."), "{out}");
    assert_eq!(violations(&analyzed), 0, "{analyzed}");
}

#[test]
fn a_robot_that_ignores_the_order_is_caught() {
    let scene = std::fs::read_to_string("scenes/precedence.toml").unwrap()
        + "\n[robot.task]\nfollow_precedence = false\n";
    let path = std::env::temp_dir().join(format!(
        "hrc-precedence-ignored-{}.toml",
        std::process::id()
    ));
    std::fs::write(&path, scene).unwrap();
    let (out, analyzed) = study(path.to_str().unwrap());
    assert!(violations(&out) > 0, "{out}");
    // Every one the robot's: the recordings' events show each.
    assert_eq!(violations(&analyzed), violations(&out), "{analyzed}\n{out}");
}
