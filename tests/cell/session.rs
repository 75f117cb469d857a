//! `hrc session` in a real browser (`tests/python/session_browser.py`): an experimenter runs two
//! simulated participants through a whole session on the console, the participants answer on the
//! survey page, the server is SIGKILLed twice (a survey half answered, a trial running) and comes
//! back with nothing lost, and `hrc data analyze --session` matches statsmodels on what was entered.
//!
//! Without chromium it says so and passes, unless `HRC_REQUIRE_BROWSER=1` (as CI sets).

use crate::support::{HRC, alone, free_port, tmp};
use std::path::Path;
use std::process::Command;

const PYTHON_PACKAGES: &[&str] = &[
    "selenium==4.51.0",
    "statsmodels==0.14.5",
    "scipy==1.17.1",
    "pandas==3.1.2",
    "numpy==2.4.6",
];

#[test]
fn a_session_of_two_participants_survives_two_kills_and_analyses_as_statsmodels() {
    let missing: Vec<&str> = ["/usr/bin/chromium", "/usr/bin/chromedriver"]
        .into_iter()
        .filter(|p| !Path::new(p).exists())
        .collect();
    if !missing.is_empty() {
        assert!(
            std::env::var_os("HRC_REQUIRE_BROWSER").is_none_or(|v| v != "1"),
            "HRC_REQUIRE_BROWSER=1 but no {}",
            missing.join(", ")
        );
        eprintln!("skipped: no {}", missing.join(", "));
        return;
    }
    let _alone = alone();
    let py = crate::support::python("pyvenv-session", PYTHON_PACKAGES);
    let dir = tmp("session");
    let db = dir.join("study.sqlite");
    let shots = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .parent()
        .unwrap()
        .join("screenshots");
    let out = Command::new(py)
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/session_browser.py"))
        .args(["--hrc", HRC, "--port", &free_port().to_string()])
        .arg("--db")
        .arg(&db)
        .arg("--shots")
        .arg(&shots)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "session_browser.py: {stderr}");
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    eprintln!("session_browser.py: {report}");
    assert_eq!(report["ratings"], 6);
    assert_eq!(report["kills"].as_array().unwrap().len(), 2);
    // The schedule is the design's: participant 1 and 2 take its first two orders.
    assert_eq!(
        report["orders"]["P01"],
        serde_json::json!(["hindsight", "predict_then_act", "control"])
    );
    assert_eq!(
        report["orders"]["P02"],
        serde_json::json!(["hindsight", "control", "predict_then_act"])
    );
    // Every recording is on disk, with the checksum the database holds.
    let recordings: Vec<_> = std::fs::read_dir(dir.join("recordings"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(
        recordings.len(),
        7,
        "six trials and one interrupted attempt: {recordings:?}"
    );
}
