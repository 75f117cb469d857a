//! Task precedence in the study: `scenes/precedence.toml` runs with no violation by any algorithm,
//! and a robot told to ignore the order shows that a violation would be seen.

use std::process::Command;

fn study(scene: &str) -> String {
    let dir = std::env::temp_dir().join(format!(
        "hrc-precedence-{}-{}",
        std::process::id(),
        scene.len()
    ));
    let out = Command::new(env!("CARGO_BIN_EXE_hrc"))
        .args([
            "study",
            "--scene",
            scene,
            "--participants",
            "4",
            "--seed",
            "5",
            "--out",
        ])
        .arg(&dir)
        .output()
        .expect("hrc runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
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
    let out = study("scenes/precedence.toml");
    assert_eq!(violations(&out), 0, "{out}");
    assert!(out.contains("in 12 trials"), "{out}");
    assert!(out.contains("Incomplete trials: 0."), "{out}");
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
    let out = study(path.to_str().unwrap());
    assert!(violations(&out) > 0, "{out}");
}
