//! The study's statistics against libraries we did not write (PyPI pingouin, SciPy, statsmodels),
//! on a study of careless people, whose collision times are mostly zero with a long tail: the data
//! where the Friedman test, Wilcoxon's test and the Greenhouse–Geisser correction give other
//! answers than the ANOVA and t-tests would.

use crate::support::{ROOT, hrc, ok, python, tmp};
use std::process::Command;

/// pingouin for the Greenhouse–Geisser ε, and what it needs, pinned.
const PACKAGES: &[&str] = &[
    "pingouin==0.7.0",
    "statsmodels==0.14.5",
    "scipy==1.17.1",
    "pandas==3.1.2",
    "numpy==2.4.6",
];

#[test]
fn the_studys_tests_match_pingouin_scipy_and_statsmodels() {
    let py = python("venv-pingouin", PACKAGES);
    let dir = tmp("study-stats");
    ok(hrc(&[
        "study",
        "--seeds",
        "1",
        "--participants",
        "18",
        "--scene",
        "scenes/careless.toml",
        "--out",
        dir.to_str().unwrap(),
    ]));
    let out = Command::new(py)
        .arg(format!("{ROOT}/tests/python/study_stats.py"))
        .arg(&dir)
        .output()
        .unwrap();
    let text = ok(out);
    print!("{text}");
    let report: serde_json::Value = serde_json::from_str(text.trim()).unwrap();
    // Every algorithm 6 times in each position; most measures tested; Wilcoxon on several pairs.
    assert_eq!(report["positions"], serde_json::json!([6]), "{text}");
    assert!(report["metrics"].as_u64().unwrap() >= 8, "{text}");
    assert!(report["wilcoxon"].as_u64().unwrap() >= 6, "{text}");
}
