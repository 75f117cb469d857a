//! `hrc view --foxglove` over a live trial, to a Foxglove WebSocket client we did not write (PyPI
//! websockets, offering `foxglove.websocket.v1` as Lichtblick does; the scene decoded with PyPI
//! foxglove-schemas-protobuf): it sees the cell drawn and the beliefs as numbers, while a client
//! that sends garbage and one that stops reading are dropped, and counted, without slowing it.

use hrc_harness::Proc;
use std::path::Path;
use std::process::{Command, Stdio};

use crate::support::{HRC, free_port};

const PYTHON_PACKAGES: [&str; 3] = [
    "websockets==17.4",
    "foxglove-schemas-protobuf==0.4.0",
    "protobuf==6.33.6",
];

#[test]
fn a_foxglove_client_sees_the_live_cell_and_bad_clients_are_dropped_and_counted() {
    let _one = crate::support::alone();
    let py = crate::support::python("pyvenv-foxglove", &PYTHON_PACKAGES);
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/gift-wrapping.toml");
    let _cell = crate::view::live_trial(&ep, "2", &scene);
    let (page, fox) = (free_port(), free_port());
    let mut view = Proc::start(
        Command::new(HRC)
            .args(["view", "--connect", &ep])
            .args(["--listen", &format!("127.0.0.1:{page}")])
            .args(["--foxglove", &format!("127.0.0.1:{fox}"), "--rate", "30"])
            .env("RUST_LOG", "warn")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped()),
    )
    .unwrap();
    view.wait_for_stderr("hrc view: http://").unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/foxglove_client.py");
    let out = Command::new(&py)
        .arg(script)
        .args(["watch", &format!("ws://127.0.0.1:{fox}"), "--seconds", "14"])
        .args(["--stats", &format!("http://127.0.0.1:{page}/api/stats")])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let w: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    eprintln!("foxglove_client.py: {w}");
    assert_eq!(w["subprotocol"], "foxglove.websocket.v1", "{w}");
    assert_eq!(w["server"]["op"], "serverInfo");
    assert_eq!(
        w["server"]["capabilities"],
        serde_json::json!([]),
        "read-only: no publishing, services or parameters"
    );
    let ch = &w["channels"];
    assert_eq!(
        ch["/hrc/scene"]["schemaName"], "foxglove.SceneUpdate",
        "{ch}"
    );
    assert_eq!(ch["/hrc/scene"]["encoding"], "protobuf");
    assert_eq!(ch["/hrc/belief/h1"]["schemaName"], "hrc.BeliefPlot");
    let scene = &w["scene"];
    assert!(
        scene["rate"].as_f64().unwrap() > 15.0,
        "30 scenes a second asked: {scene}"
    );
    for kind in ["goal", "arm", "hand"] {
        assert!(
            scene["entities"][kind].as_u64().unwrap_or(0) > 0,
            "{kind}: {scene}"
        );
    }
    assert_eq!(w["tf"], serde_json::json!(["h1_hand", "wam_tool"]));
    let belief = &w["beliefs"]["/hrc/belief/h1"];
    assert!(belief["messages"].as_u64().unwrap() > 10, "{belief}");
    let p: f64 = belief["last"]["p"]
        .as_object()
        .unwrap()
        .values()
        .map(|v| v.as_f64().unwrap())
        .sum();
    assert!((p - 1.0).abs() < 1e-3, "{belief}");
    // The bad clients: both dropped, both counted, and the good one kept its rate meanwhile.
    assert_eq!(w["garbage_dropped"], true, "{w}");
    assert_eq!(w["stalled_dropped"], true, "{w}");
    let stats = &w["stats"]["foxglove"];
    assert_eq!(stats["dropped_garbage"], 1, "{stats}");
    assert_eq!(stats["dropped_slow"], 1, "{stats}");
    assert!(stats["accepted"].as_u64().unwrap() >= 3, "{stats}");
    assert!(
        scene["rate_while_bad_clients"].as_f64().unwrap() > 15.0,
        "the good client slowed: {scene}"
    );
    view.interrupt(std::time::Duration::from_secs(5)).unwrap();
}
