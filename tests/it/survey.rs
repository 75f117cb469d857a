//! `hrc survey analyze` as a lab uses it: against statsmodels (PyPI) on data generated there, and
//! every bad input refused with its line and field, nothing printed.

use crate::support::{HRC, ROOT, fails, hrc, ok, python, tmp};
use std::process::Command;

/// PyPI's statsmodels, and what it needs, pinned.
const PACKAGES: &[&str] = &[
    "statsmodels==0.14.5",
    "scipy==1.17.1",
    "pandas==3.1.2",
    "numpy==2.4.6",
];

#[test]
fn alpha_and_the_mixed_model_match_statsmodels() {
    let py = python("venv-statsmodels", PACKAGES);
    let dir = tmp("survey-statsmodels");
    let out = Command::new(py)
        .arg(format!("{ROOT}/tests/it/survey_check.py"))
        .arg(HRC)
        .arg(&dir)
        .output()
        .unwrap();
    let text = ok(out);
    print!("{text}");
    assert_eq!(text.lines().count(), 3, "{text}");
}

#[test]
fn bad_ratings_are_refused_with_their_line_and_field() {
    let dir = tmp("survey-bad");
    let head = "participant,algorithm,collision,q1,q2,q3,q4,q5,q6,q7,q8\n";
    let good = "p1,control,false,4,4,4,4,4,4,4,4\n";
    for (rows, says) in [
        (
            "p1,control,false,4,4,4,4,4,4,4,8\n",
            "line 3, field q8: 8 is outside the scale [1, 7]",
        ),
        (
            "p2,pomdp,false,4,4,4,4,4,4,4,4\n",
            "line 3, field algorithm: unknown algorithm",
        ),
        (
            "p1,control,true,4,4,4,4,4,4,4,4\n",
            "line 3: participant \"p1\" already rated control on line 2",
        ),
    ] {
        let f = dir.join("r.csv");
        std::fs::write(&f, format!("{head}{good}{rows}")).unwrap();
        let out = hrc(&[
            "survey",
            "analyze",
            "--ratings",
            f.to_str().unwrap(),
            "--json",
        ]);
        assert!(out.stdout.is_empty(), "printed something for a bad file");
        let err = fails(out);
        assert!(err.contains(says), "{err}");
    }
    let f = dir.join("no-q5.csv");
    std::fs::write(&f, "participant,algorithm,collision,q1,q2,q3,q4\n").unwrap();
    let err = fails(hrc(&[
        "survey",
        "analyze",
        "--ratings",
        f.to_str().unwrap(),
    ]));
    assert!(err.contains("no column \"q5\""), "{err}");
    // The default questionnaire prints, and reads back.
    let q = ok(hrc(&["people", "survey", "questionnaire"]));
    assert!(q.contains("I'm dissatisfied with how HERB and I worked together"));
    let (qf, rf) = (dir.join("q.toml"), dir.join("good.csv"));
    std::fs::write(&qf, q).unwrap();
    std::fs::write(&rf, format!("{head}{good}")).unwrap();
    let report = ok(hrc(&[
        "survey",
        "analyze",
        "--ratings",
        rf.to_str().unwrap(),
        "--questionnaire",
        qf.to_str().unwrap(),
        "--json",
    ]));
    let report: serde_json::Value = serde_json::from_str(&report).unwrap();
    assert_eq!(
        report["reverse_coded"],
        serde_json::json!(["q2", "q4", "q6", "q8"])
    );
    assert_eq!(report["n_ratings"], 1);
}
