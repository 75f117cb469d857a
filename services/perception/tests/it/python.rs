//! Across processes and languages: a Python `eclipse-zenoh` client (from PyPI, in a virtual
//! environment this test makes) plays an external tracker; `hrc-perception --source external` runs as
//! its own process; this test process is the router and runs intent. Python then queries the belief
//! it caused, as JSON.

use hrc_cell::Intent;
use hrc_msgs::Service;
use hrc_node::session::zenoh_config;
use hrc_node::{CommonArgs, Node};
use hrc_scene::Scene;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::Arc;
use std::time::Duration;

const ZENOH_PY: &str = "eclipse-zenoh==1.10.2";

/// A virtual environment with eclipse-zenoh, made once per target directory.
fn python() -> PathBuf {
    let venv = Path::new(env!("CARGO_TARGET_TMPDIR")).join("pyvenv-eclipse-zenoh-1.10.2");
    hrc_harness::python_venv(&venv, &[ZENOH_PY]).unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_python_tracker_feeds_perception_and_reads_the_belief_back() {
    let py = python();
    let port = 40_000 + std::process::id() % 20_000;
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let cell = "pytest";

    // This process: a router, and intent on it.
    let mut router = CommonArgs::local(cell.parse().unwrap());
    router.mode = Some("router".into());
    router.listen = vec![endpoint.clone()];
    router.cfg.clear();
    let session = zenoh::open(zenoh_config(&router).unwrap()).await.unwrap();
    let scene = Scene::default();
    let mut intent = Intent::new(scene.predictor.clone(), 60.0);
    intent
        .set_goals(&hrc_cell::goal_set(&scene).unwrap())
        .unwrap();
    let node = Node::on(session.clone(), &router, Service::Intent)
        .await
        .unwrap();
    let (stop_tx, mut stop_rx) = tokio::sync::watch::channel(false);
    let intent_task = tokio::spawn(async move {
        hrc_intent::run(
            &node,
            intent,
            hrc_node::Clock::wall(),
            Arc::new(hrc_intent::Counters::default()),
            async move {
                let _ = stop_rx.wait_for(|s| *s).await;
            },
        )
        .await
    });

    // Perception, its own process, a client of the router.
    let mut perception = Command::new(env!("CARGO_BIN_EXE_hrc-perception"))
        .args([
            "--source",
            "external",
            "--mode",
            "client",
            "--connect",
            &endpoint,
            "--cell",
            cell,
            "--cfg",
            "connect/timeout_ms:-1",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    let keys = hrc_msgs::Keys::new(&cell.parse().unwrap());
    let up = session
        .liveliness()
        .declare_subscriber(keys.alive_service(Service::Perception))
        .history(true)
        .await
        .unwrap();
    tokio::time::timeout(Duration::from_secs(20), up.recv_async())
        .await
        .expect("perception joins the router")
        .unwrap();

    // Python.
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/python/tracker_client.py");
    let out = tokio::task::spawn_blocking(move || {
        Command::new(py)
            .arg(script)
            .args([&endpoint, cell])
            .output()
            .unwrap()
    })
    .await
    .unwrap();
    let _ = perception.kill();
    let _ = perception.wait();
    stop_tx.send(true).unwrap();
    intent_task.await.unwrap().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "python client failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("python client: ok"), "{stdout}");
    eprintln!("{stdout}");
}
