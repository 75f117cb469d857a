//! `hrc calibrate` and `hrc tracks` as a user runs them: a known β recovered from tracks simulated
//! with it, and bad tracks named by file and line.

use crate::support::{fails, hrc, ok, tmp};

use std::path::{Path, PathBuf};
use std::process::Command;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The paper's cell without the dwell cost, which the walker knows nothing of: the predictor's
/// model is then exactly the walker's, to first order.
fn walker_scene(dir: &Path) -> PathBuf {
    let scene = std::fs::read_to_string("scenes/gift-wrapping.toml")
        .unwrap()
        .replace("dwell_cost = 0.2", "dwell_cost = 0.0");
    let path = dir.join("scene.toml");
    std::fs::write(&path, scene).unwrap();
    path
}

fn paper_beta(json: &serde_json::Value) -> f64 {
    json["rows"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["model"] == "paper" && r["fitted"] == true)
        .expect("a fitted paper row")["beta"]
        .as_f64()
        .unwrap()
}

#[test]
fn a_known_beta_is_recovered_within_ten_percent() {
    let dir = tmp("beta");
    let scene = walker_scene(&dir);
    // Three values far enough apart that recovering each is not an accident of the start (25).
    // One reach per file: each starts a segment where the walker starts.
    for beta in [25.0, 50.0, 100.0] {
        let tracks = dir.join(format!("tracks-{beta}"));
        let b = beta.to_string();
        ok(hrc(&[
            "tracks",
            "--scene",
            s(&scene),
            "--beta",
            &b,
            "--out",
            s(&tracks),
            "--files",
            "300",
            "--reaches",
            "1",
            "--seed",
            "7",
        ]));
        let out = dir.join(format!("calibrated-{beta}.toml"));
        let json: serde_json::Value = serde_json::from_str(&ok(hrc(&[
            "calibrate",
            "--scene",
            s(&scene),
            "--tracks",
            s(&tracks),
            "--folds",
            "3",
            "--json",
            "--out",
            s(&out),
        ])))
        .unwrap();
        let fitted = paper_beta(&json);
        assert!(
            (fitted - beta).abs() <= 0.1 * beta,
            "beta {beta}: fitted {fitted}\n{json:#}"
        );
        // The file written is a scene that loads, with the values fitted.
        let written = std::fs::read_to_string(&out).unwrap();
        assert!(written.contains("[predictor]"), "{written}");
        ok(hrc(&[
            "predict",
            "--scene",
            s(&out),
            "--track",
            s(&tracks.join("rational-000.csv")),
        ]));
    }
}

#[test]
fn bad_tracks_are_named_by_file_and_line() {
    let scene = "scenes/gift-wrapping.toml";
    let write = |name: &str, text: &str| {
        let dir = tmp(name);
        std::fs::write(dir.join("a.csv"), text).unwrap();
        dir
    };
    let reach = |goal: &str| -> String {
        (0..20)
            .map(|k| {
                let s = f64::from(k) / 19.0;
                format!(
                    "{},{},{},-0.28,{goal}\n",
                    f64::from(k) * 0.05,
                    1.05 - 0.45 * s,
                    0.3 * s
                )
            })
            .collect()
    };

    let dir = write("unlabelled", "t,x,y,z\n0,1,0,0\n0.1,0.9,0,0\n");
    let err = fails(hrc(&["calibrate", "--scene", scene, "--tracks", s(&dir)]));
    assert!(
        err.contains("a.csv") && err.contains("no labelled sample"),
        "{err}"
    );

    let dir = write("unknown", &format!("t,x,y,z,goal\n{}", reach("box9")));
    let err = fails(hrc(&["calibrate", "--scene", scene, "--tracks", s(&dir)]));
    assert!(
        err.contains("a.csv:2:") && err.contains("\"box9\""),
        "{err}"
    );

    // Three samples for box1, then a reach for box4.
    let mut text = "t,x,y,z,goal\n".to_owned();
    for k in 0..3 {
        text.push_str(&format!(
            "{},1.0,-0.1,-0.28,box1\n",
            -0.3 + 0.1 * f64::from(k)
        ));
    }
    text.push_str(&reach("box4"));
    let dir = write("short", &text);
    let err = fails(hrc(&["calibrate", "--scene", scene, "--tracks", s(&dir)]));
    assert!(
        err.contains("a.csv:2:") && err.contains("at least 4"),
        "{err}"
    );

    let empty = tmp("empty");
    let err = fails(hrc(&["calibrate", "--scene", scene, "--tracks", s(&empty)]));
    assert!(err.contains("no tracks"), "{err}");
}

#[test]
fn a_reader_that_stops_early_ends_the_table_quietly() {
    // `hrc calibrate ... | head -1`: standard output closed before the table is written.
    let dir = tmp("pipe");
    let tracks = dir.join("tracks");
    ok(hrc(&[
        "tracks",
        "--beta",
        "25",
        "--out",
        s(&tracks),
        "--files",
        "8",
    ]));
    let mut child = Command::new(env!("CARGO_BIN_EXE_hrc"))
        .args(["calibrate", "--scene", "scenes/gift-wrapping.toml"])
        .args(["--tracks", s(&tracks), "--folds", "2"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success() && !stderr.contains("panicked"),
        "{stderr}"
    );
}
