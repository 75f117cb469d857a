//! Recording, replay and analysis, as a user runs them, checked with libraries we did not write:
//! PyPI `mcap` (CRCs validated) and `jsonschema` read our files, an `eclipse-zenoh` subscriber
//! receives what `hrc replay` puts, and a fresh intent service fed a replayed trial publishes the
//! recorded beliefs, bit for bit.

use crate::support::{HRC, hrc, ok, tmp};

use hrc_harness::{Proc, RunBus};
use hrc_record::Recording;
use serde_json::Value;
use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::OnceLock;
use std::time::Duration;

const PYTHON_PACKAGES: [&str; 6] = [
    "eclipse-zenoh==1.10.2",
    "mcap==1.6.0",
    "jsonschema==4.26.0",
    // Foxglove's well-known schemas as Foxglove publishes them, and the file's own decoded.
    "foxglove-schemas-protobuf==0.4.0",
    "mcap-protobuf-support==0.6.0",
    "protobuf==6.33.6",
];

fn python() -> PathBuf {
    crate::support::python("pyvenv-recording", &PYTHON_PACKAGES)
}

fn script() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/recording.py")
}

/// One hindsight trial of `hrc run --record`, shared by the tests: its file and what it printed. At
/// 5× real time: faster, a busy machine delivers hand samples late enough in cell time that the
/// monitor grows their reach and holds the arm, and the trial drags.
fn recorded_run() -> &'static (PathBuf, String) {
    static RUN: OnceLock<(PathBuf, String)> = OnceLock::new();
    RUN.get_or_init(|| {
        let dir = tmp("run");
        let stdout = ok(hrc(&[
            "run",
            "--algorithm",
            "hindsight",
            "--speed",
            "5",
            "--record",
            dir.to_str().unwrap(),
        ]));
        (dir.join("cell1-p1-hindsight.mcap"), stdout)
    })
}

/// The metric table `hrc run` printed: name → value.
fn printed_metrics(stdout: &str) -> BTreeMap<String, String> {
    stdout
        .lines()
        .skip_while(|l| !l.starts_with("metric "))
        .skip(1)
        .filter_map(|l| {
            let mut f = l.split_whitespace();
            Some((f.next()?.to_owned(), f.next()?.to_owned()))
        })
        .collect()
}

#[test]
fn a_recorded_run_scores_to_the_metrics_the_run_printed() {
    let (file, stdout) = recorded_run();
    assert!(stdout.contains("recorded"), "{stdout}");
    let printed = printed_metrics(stdout);
    assert_eq!(printed.len(), 14, "{stdout}");
    let json: Value =
        serde_json::from_str(&ok(hrc(&["analyze", "--json", file.to_str().unwrap()]))).unwrap();
    assert_eq!(json["scored_from"], "ground_truth");
    assert_eq!(json["completed"], true);
    assert_eq!(json["algorithm"], "hindsight");
    for (name, value) in &printed {
        let got = json["metrics"][name]
            .as_f64()
            .unwrap_or_else(|| panic!("{name}: {json}"));
        assert_eq!(&format!("{got:.3}"), value, "{name}");
    }
    // The same table, as people read it.
    let table = ok(hrc(&["analyze", file.to_str().unwrap()]));
    for (name, value) in &printed {
        assert!(
            table
                .lines()
                .any(|l| l.starts_with(name.as_str()) && l.ends_with(value.as_str())),
            "{name} {value}\n{table}"
        );
    }
    // From the tracked hands instead: the same times and boxes, distances a tracker frame apart.
    let tracked: Value = serde_json::from_str(&ok(hrc(&[
        "analyze",
        "--json",
        "--tracked",
        file.to_str().unwrap(),
    ])))
    .unwrap();
    assert_eq!(tracked["scored_from"], "tracked");
    assert_eq!(tracked["metrics"]["boxes_completed"], 4.0);
    let d = |m: &str| {
        (tracked["metrics"][m].as_f64().unwrap() - json["metrics"][m].as_f64().unwrap()).abs()
    };
    assert!(
        d("robot_time_s") < 0.05 && d("human_time_s") < 0.05,
        "{tracked}"
    );
    assert!(d("min_distance_m") < 0.03, "{tracked}");
}

#[test]
fn python_mcap_reads_every_channel_schema_and_the_metadata_and_jsonschema_accepts_every_message() {
    let (file, _) = recorded_run();
    let out = Command::new(python())
        .arg(script())
        .args(["check", file.to_str().unwrap()])
        .output()
        .unwrap();
    let check: Value = serde_json::from_str(&ok(out)).unwrap();
    let rec = Recording::open(file).unwrap();
    let meta = &check["metadata"]["hrc"];
    for (k, v) in [
        ("cell", "cell1"),
        ("algorithm", "hindsight"),
        ("participant", "1"),
        ("seed", "1"),
        ("source", "hrc run"),
    ] {
        assert_eq!(meta[k], v, "{meta}");
    }
    assert!(
        meta["wall_clock_start"].as_str().unwrap().starts_with("20"),
        "{meta}"
    );
    assert_eq!(meta["hrc_version"], env!("CARGO_PKG_VERSION"));
    assert_eq!(
        check["attachments"].as_array().unwrap().len(),
        1,
        "the scene"
    );
    let recorder = &check["metadata"]["hrc.recorder"];
    assert_eq!(recorder["dropped"], "0");
    let per_key: BTreeMap<String, u64> =
        serde_json::from_str(recorder["messages_per_key"].as_str().unwrap()).unwrap();
    let channels = check["channels"].as_array().unwrap();
    let channel = |topic: &str| channels.iter().find(|c| c["topic"] == topic);
    // Every key the cell uses, raw and mirrored, as many messages as the recorder counted.
    for key in [
        "human/h1/hand",
        "belief/h1",
        "robot/wam/state",
        "robot/wam/cmd",
        "task/events",
        "scene/goals",
        "sim/truth",
        "clock",
    ] {
        let key = format!("hrc/cell1/{key}");
        let raw = channel(&key).unwrap_or_else(|| panic!("{key}: {channels:?}"));
        let json = channel(&format!("json/{key}")).unwrap();
        assert_eq!(raw["role"], "raw");
        assert!(
            raw["encoding"]
                .as_str()
                .unwrap()
                .starts_with("application/x-hrc-")
        );
        assert_eq!(json["encoding"], "json");
        assert!(json["schema"].as_str().unwrap().starts_with("hrc."));
        let n = per_key[&key];
        assert!(n > 0);
        for c in [raw, json] {
            assert_eq!(c["messages"], n, "{c}");
            assert_eq!(c["read"], n, "{c}");
        }
        assert_eq!(
            rec.messages.iter().filter(|m| m.key == key).count() as u64,
            n
        );
    }
    let alive = channel("liveliness/hrc/cell1/alive/**").unwrap();
    assert!(
        alive["messages"].as_u64().unwrap() >= 4,
        "four services came up: {alive}"
    );
    let mirrored: u64 = channels
        .iter()
        .filter(|c| c["encoding"] == "json")
        .map(|c| c["messages"].as_u64().unwrap())
        .sum();
    assert_eq!(check["validated"], mirrored);
    foxglove_parses_every_json_schema(&check);
    foxglove_draws_the_cell(&check);
}

/// The recording's Foxglove channels, as PyPI foxglove-schemas-protobuf decodes them: every box,
/// the arm's capsules and its protective separation distance, the hand with its trail; the frames;
/// the task events; and the belief, plottable.
fn foxglove_draws_the_cell(check: &Value) {
    let fox = &check["foxglove"];
    let scene = &fox["/hrc/scene"];
    assert_eq!(scene["schema"], "foxglove.SceneUpdate", "{fox}");
    assert!(scene["messages"].as_u64().unwrap() > 10, "{scene}");
    assert_eq!(scene["deletes_all"], true, "{scene}");
    assert_eq!(
        scene["entities"],
        serde_json::json!(["arm", "arm/separation", "goal", "hand"]),
        "{scene}"
    );
    let p = &scene["primitives"];
    for (kind, at_least) in [
        ("cubes", 1),
        ("cylinders", 4),
        ("spheres", 8),
        ("lines", 1),
        ("texts", 1),
    ] {
        assert!(p[kind].as_u64().unwrap_or(0) >= at_least, "{kind}: {p}");
    }
    assert!(
        scene["goal_colors"].as_array().unwrap().len() >= 2,
        "the boxes change colour as they are done: {scene}"
    );
    let tf = &fox["/hrc/tf"];
    assert_eq!(
        tf["children"],
        serde_json::json!(["h1_hand", "wam_tool"]),
        "{tf}"
    );
    let events = fox["/hrc/events"]["lines"].as_array().unwrap();
    assert!(
        events
            .iter()
            .any(|l| l.as_str().unwrap().starts_with("trial started")),
        "{events:?}"
    );
    let channels = check["channels"].as_array().unwrap();
    let belief = channels
        .iter()
        .find(|c| c["topic"] == "/hrc/belief/h1")
        .unwrap_or_else(|| panic!("no belief to plot: {channels:?}"));
    assert_eq!(belief["schema"], "hrc.BeliefPlot");
    assert!(belief["messages"].as_u64().unwrap() > 10, "{belief}");
    foxglove_layout_names_what_the_recording_holds(channels);
}

/// docs/foxglove-layout.json: every panel of its layout is configured, and every topic a panel
/// reads is a channel of the recording.
fn foxglove_layout_names_what_the_recording_holds(channels: &[Value]) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/foxglove-layout.json");
    let layout: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let config = layout["configById"].as_object().unwrap();
    fn leaves(v: &Value, out: &mut Vec<String>) {
        match v {
            Value::String(s) => out.push(s.clone()),
            Value::Object(m) => {
                for k in ["first", "second"] {
                    leaves(&m[k], out);
                }
            }
            _ => panic!("not a layout: {v}"),
        }
    }
    let mut panels = vec![];
    leaves(&layout["layout"], &mut panels);
    assert_eq!(panels.len(), 3);
    let mut topics: Vec<String> = vec![];
    for p in &panels {
        let c = &config[p.as_str()];
        assert!(c.is_object(), "{p} has no configuration");
        if let Some(t) = c["topics"].as_object() {
            topics.extend(t.keys().cloned());
        }
        for path in c["paths"].as_array().into_iter().flatten() {
            let v = path["value"].as_str().unwrap();
            topics.push(v.split_once('.').unwrap().0.to_owned());
        }
        if let Some(t) = c["topicToRender"].as_str() {
            topics.push(t.to_owned());
        }
    }
    assert!(topics.len() >= 4, "{topics:?}");
    for t in topics {
        assert!(
            channels.iter().any(|c| c["topic"] == t.as_str()),
            "the layout reads {t}, which the recording lacks"
        );
    }
}

/// Every JSON channel's schema passes the port of Foxglove's parser rules in `recording.py`, and
/// that port refuses the shapes Foxglove refuses (so a pass could have been a failure).
fn foxglove_parses_every_json_schema(check: &Value) {
    let json_schemas: std::collections::BTreeSet<&str> = check["channels"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|c| c["encoding"] == "json")
        .map(|c| c["schema"].as_str().unwrap())
        .collect();
    let parsed: std::collections::BTreeSet<&str> = check["foxglove_parsed"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_str().unwrap())
        .collect();
    assert!(json_schemas.len() >= 8, "{json_schemas:?}");
    assert_eq!(json_schemas, parsed);
    let out = Command::new(python())
        .arg(script())
        .arg("foxglove-selftest")
        .output()
        .unwrap();
    let selftest: Value = serde_json::from_str(&ok(out)).unwrap();
    assert_eq!(
        selftest["refused"].as_array().unwrap().len(),
        5,
        "{selftest}"
    );
}

fn recorder(bus: &RunBus, out: &Path, extra: &[&str]) -> Proc {
    bus.recorder(Path::new(HRC), out, extra).unwrap()
}

#[test]
fn replay_puts_the_recorded_bytes_in_order_and_a_fresh_intent_publishes_the_recorded_beliefs() {
    let (file, _) = recorded_run();
    let original = Recording::open(file).unwrap();
    let dir = tmp("replay");
    let mut bus = RunBus::open(Path::new(HRC), "cell1".parse().unwrap()).unwrap();
    let bin = hrc_harness::built_beside(Path::new(HRC), &["hrc-intent"], &["hrc-intent"]).unwrap();

    // A fresh intent service on the router, and a recorder of what it believes.
    let mut args: Vec<String> = bus.service_args("intent");
    args.extend(["--scene".into(), "scenes/gift-wrapping.toml".into()]);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let mut intent = Proc::spawn(&bin.join("hrc-intent"), &args).unwrap();
    let beliefs = dir.join("beliefs.mcap");
    let mut rec = recorder(&bus, &beliefs, &["--keys", "hrc/cell1/belief/**"]);
    // Python, subscribed to what is replayed.
    let heard = dir.join("heard.jsonl");
    let mut py = Command::new(python());
    py.arg(script())
        .args([
            "subscribe",
            &bus.endpoint,
            "hrc/cell1/**",
            "3",
            heard.to_str().unwrap(),
        ])
        .stdout(Stdio::piped());
    let mut py = py.spawn().unwrap();
    let mut ready = String::new();
    BufReader::new(py.stdout.take().unwrap())
        .read_line(&mut ready)
        .unwrap();
    assert_eq!(ready.trim(), "ready");
    // Intent is up when `hrc health` finds its liveliness token.
    let started = std::time::Instant::now();
    while !hrc(&["health", "--connect", &bus.endpoint, "--service", "intent"])
        .status
        .success()
    {
        assert!(
            started.elapsed() < hrc_harness::READY_WITHIN,
            "intent did not come up"
        );
        std::thread::sleep(Duration::from_millis(100));
    }

    let replayed = [
        "hrc/cell1/human/**",
        "hrc/cell1/scene/goals",
        "hrc/cell1/task/events",
    ];
    let mut replay = vec![
        "replay",
        file.to_str().unwrap(),
        "--connect",
        &bus.endpoint,
        "--cell",
        "cell1",
        "--speed",
        "10",
        "--keys",
    ];
    replay.extend(replayed);
    let said = ok(hrc(&replay));
    assert!(said.contains("replayed"), "{said}");
    assert!(py.wait().unwrap().success());
    assert!(rec.interrupt(Duration::from_secs(20)).unwrap().success());
    assert!(intent.running(), "intent survived the replay");
    assert!(bus.router().running());

    // Python heard the recorded bytes of the replayed keys, in the recorded order.
    let want: Vec<(&str, String)> = original
        .messages
        .iter()
        .filter(|m| {
            ["/human/", "/scene/goals", "/task/events"]
                .iter()
                .any(|k| m.key.contains(k))
        })
        .map(|m| {
            (
                m.key.as_str(),
                m.data.iter().map(|b| format!("{b:02x}")).collect(),
            )
        })
        .collect();
    let text = std::fs::read_to_string(&heard).unwrap();
    let got: Vec<Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let got_replayed: Vec<(&str, String)> = got
        .iter()
        .filter(|g| !g["key"].as_str().unwrap().contains("/belief/"))
        .map(|g| {
            (
                g["key"].as_str().unwrap(),
                g["payload"].as_str().unwrap().to_owned(),
            )
        })
        .collect();
    assert_eq!(got_replayed.len(), want.len());
    assert!(
        got_replayed == want,
        "the replayed samples differ from the recorded ones, or their order does"
    );
    assert!(
        got.iter()
            .any(|g| g["encoding"] == "application/x-hrc-hand;v6"),
        "the recorded encoding"
    );

    // The fresh intent believed what the trial's intent believed, bit for bit.
    let fresh = Recording::open(&beliefs).unwrap();
    let of = |r: &Recording| -> Vec<Vec<u8>> {
        r.messages
            .iter()
            .filter(|m| m.key == "hrc/cell1/belief/h1")
            .map(|m| m.data.clone())
            .collect()
    };
    let (a, b) = (of(&original), of(&fresh));
    assert!(a.len() > 1000, "{}", a.len());
    // The trial's intent may stop before the last hand sample of the trial reaches it; the fresh
    // one has the whole recording.
    assert!(
        b.len() == a.len() || b.len() == a.len() + 1,
        "{} beliefs for {}",
        b.len(),
        a.len()
    );
    // Bit for bit, except where a box was tied: the trial's intent and the recorder are two
    // subscribers, and on a loaded machine a tie and the hand sample beside it can reach them in
    // different orders, so one belief at that boundary may have the goal one sample earlier or
    // later. Every other belief is the same bytes.
    let open = |bytes: &[u8]| {
        let env = hrc_msgs::decode::<hrc_msgs::msg::BeliefMsg>(bytes).unwrap();
        env.body.goals.iter().filter(|g| g.p > 0.0).count()
    };
    let differ: Vec<usize> = (0..a.len()).filter(|&i| a[i] != b[i]).collect();
    assert!(
        differ.len() <= 4 && differ.iter().all(|&i| open(&a[i]) != open(&b[i])),
        "the beliefs differ, and not only where a box was tied: at {differ:?}"
    );

    // A recording with no robot state says what it cannot compute.
    let said = ok(hrc(&["analyze", beliefs.to_str().unwrap()]));
    assert!(
        said.contains("cannot compute") && said.contains("no robot state"),
        "{said}"
    );
}

#[test]
fn the_study_from_its_recordings_is_the_study() {
    let (rec, study, analysis) = (tmp("study-rec"), tmp("study-out"), tmp("study-analysis"));
    ok(hrc(&[
        "study",
        "--seeds",
        "1",
        "--participants",
        "3",
        "--scene",
        "scenes/careless.toml",
        "--record",
        rec.to_str().unwrap(),
        "--out",
        study.to_str().unwrap(),
    ]));
    let manifest = rec.join("manifest.csv");
    let text = std::fs::read_to_string(&manifest).unwrap();
    assert_eq!(text.lines().count(), 1 + 9, "{text}");
    ok(hrc(&[
        "analyze",
        "--study",
        manifest.to_str().unwrap(),
        "--out",
        analysis.to_str().unwrap(),
    ]));
    for file in ["summary.json", "stats.json"] {
        let a = std::fs::read_to_string(study.join(file)).unwrap();
        let b = std::fs::read_to_string(analysis.join(file)).unwrap();
        assert_eq!(a, b, "{file}: hrc study and hrc analyze --study differ");
    }
    // trials.csv too, but for the protective-stop seconds: the study counts the driver's 500 Hz
    // ticks, a recording has robot state at 100 Hz, so each stop's start and end may each be off by
    // a state's 10 ms (the release makes stops shorter and more of them: a few per trial).
    let rows = |dir: &Path| -> Vec<Vec<String>> {
        std::fs::read_to_string(dir.join("trials.csv"))
            .unwrap()
            .lines()
            .map(|l| l.split(',').map(str::to_owned).collect())
            .collect()
    };
    let (a, b) = (rows(&study), rows(&analysis));
    assert_eq!(a.len(), b.len());
    let mut stopped = 0;
    for (x, y) in a.iter().zip(&b).skip(1) {
        let n = x.len() - 1;
        assert_eq!(x[..n], y[..n], "a trial's metrics differ");
        let (p, q): (f64, f64) = (x[n].parse().unwrap(), y[n].parse().unwrap());
        assert!(
            (p - q).abs() <= 0.05,
            "protective stop {p} s in the study, {q} s recorded"
        );
        stopped += usize::from(p > 0.0);
    }
    assert!(
        stopped > 0,
        "careless people put the arm in a protective stop in some trial"
    );
    // A study recording is what a live one is, to Python too.
    let first = text.lines().nth(1).unwrap().rsplit(',').next().unwrap();
    let out = Command::new(python())
        .arg(script())
        .args(["check", rec.join(first).to_str().unwrap()])
        .output()
        .unwrap();
    let check: Value = serde_json::from_str(&ok(out)).unwrap();
    assert_eq!(check["metadata"]["hrc"]["source"], "hrc study");
    assert!(
        check["validated"].as_u64().unwrap() > 1000,
        "{}",
        check["validated"]
    );
    foxglove_parses_every_json_schema(&check);
    foxglove_draws_the_cell(&check);

    // A manifest that misses a trial is refused, naming the participant.
    let short: String = text.lines().take(3).map(|l| format!("{l}\n")).collect();
    std::fs::write(rec.join("short.csv"), short).unwrap();
    let out = hrc(&[
        "analyze",
        "--study",
        rec.join("short.csv").to_str().unwrap(),
        "--out",
        analysis.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("participant 1 has 0"), "{err}");
}

#[test]
fn the_recorder_joins_the_secure_bus_as_the_observer_and_says_when_it_cannot_write() {
    let (file, _) = recorded_run();
    let original = Recording::open(file).unwrap();
    let dir = tmp("secure");
    let bus = RunBus::secure(Path::new(HRC), "cell1".parse().unwrap()).unwrap();
    let as_user = |user: &str| -> Vec<String> {
        let (user, password) = bus.credentials(user).unwrap();
        [
            "--connect".into(),
            bus.endpoint.clone(),
            "--user".into(),
            user,
            "--password-file".into(),
            password.display().to_string(),
        ]
        .into()
    };
    let out = dir.join("observed.mcap");
    let observer = as_user("observer");
    let observer: Vec<&str> = observer.iter().map(String::as_str).collect();
    let mut rec = recorder(&bus, &out, &[]);
    // Perception's keys, put by perception's user.
    let perception = as_user("perception");
    let mut replay = vec![
        "replay",
        file.to_str().unwrap(),
        "--cell",
        "cell1",
        "--speed",
        "20",
        "--keys",
        "hrc/cell1/human/**",
        "hrc/cell1/task/events",
    ];
    replay.extend(perception.iter().map(String::as_str));
    ok(hrc(&replay));
    assert!(rec.interrupt(Duration::from_secs(20)).unwrap().success());
    let observed = Recording::open(&out).unwrap();
    let count = |r: &Recording, k: &str| r.messages.iter().filter(|m| m.key == k).count();
    for key in ["hrc/cell1/human/h1/hand", "hrc/cell1/task/events"] {
        assert_eq!(count(&observed, key), count(&original, key), "{key}");
    }
    assert_eq!(observed.metadata["hrc.recorder"]["dropped"], "0");

    // A full disk, and a directory that is not there: clear errors.
    for (path, says) in [
        ("/dev/full", "No space left on device"),
        (
            "/nonexistent-hrc/x.mcap",
            "cannot create /nonexistent-hrc/x.mcap",
        ),
    ] {
        let mut args = vec!["record", "--out", path, "--seconds", "1"];
        args.extend(observer.iter().copied());
        let out = hrc(&args);
        assert!(!out.status.success(), "{path}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(says), "{path}: {err}");
    }
}

#[test]
fn a_killed_recorder_leaves_a_file_readable_to_its_last_flush() {
    let (file, _) = recorded_run();
    let dir = tmp("killed");
    let bus = RunBus::open(Path::new(HRC), "cell1".parse().unwrap()).unwrap();
    let out = dir.join("killed.mcap");
    let rec = recorder(&bus, &out, &[]);
    // At the recorded pace, over and over: still playing when the recorder dies.
    let replay = [
        "replay",
        file.to_str().unwrap(),
        "--connect",
        &bus.endpoint,
        "--cell",
        "cell1",
        "--loop",
    ];
    let mut replay = Proc::spawn(Path::new(HRC), &replay).unwrap();
    // Three flushes' worth, then SIGKILL: no chance to finish the file.
    std::thread::sleep(Duration::from_millis(3500));
    drop(rec);
    assert!(replay.running(), "the replay outlives the recorder");
    let cut = Recording::open(&out).unwrap();
    assert!(
        cut.truncated.is_some(),
        "a killed recorder's file has no end"
    );
    assert!(
        cut.messages.len() > 1000,
        "{} messages survived",
        cut.messages.len()
    );
    assert!(cut.metadata.contains_key("hrc") && !cut.metadata.contains_key("hrc.recorder"));
    // What survived is the start of what was replayed (every key but the arm's and the clock's).
    let original = Recording::open(file).unwrap();
    let sent = original
        .messages
        .iter()
        .filter(|m| !m.key.contains("/robot/") && !m.key.ends_with("/clock"))
        .cycle()
        .map(|m| (m.key.as_str(), m.data.as_slice()));
    let kept = cut
        .messages
        .iter()
        .map(|m| (m.key.as_str(), m.data.as_slice()));
    assert!(
        kept.zip(sent).all(|(k, s)| k == s),
        "the file is not the start of the replay"
    );
    let said = ok(hrc(&["analyze", out.to_str().unwrap()]));
    assert!(said.contains("the file ends early"), "{said}");
}

/// The case where the recorder cannot keep up: with a queue of one sample and a replay far faster
/// than the recording, it drops, counts every drop in the file, and what it wrote plus what it
/// dropped is what was sent.
#[test]
fn a_recorder_that_cannot_keep_up_counts_every_drop() {
    let (file, _) = recorded_run();
    let original = Recording::open(file).unwrap();
    let dir = tmp("drops");
    let bus = RunBus::open(Path::new(HRC), "cell1".parse().unwrap()).unwrap();
    let out = dir.join("drops.mcap");
    let keys = "hrc/cell1/belief/**";
    let mut rec = recorder(&bus, &out, &["--queue", "1", "--keys", keys]);
    let said = ok(hrc(&[
        "replay",
        file.to_str().unwrap(),
        "--connect",
        &bus.endpoint,
        "--cell",
        "cell1",
        "--speed",
        "1000",
        "--keys",
        keys,
    ]));
    assert!(said.contains("replayed"), "{said}");
    // The router may still be delivering what the replay flushed as it closed.
    std::thread::sleep(Duration::from_secs(1));
    assert!(rec.interrupt(Duration::from_secs(20)).unwrap().success());
    let got = Recording::open(&out).unwrap();
    let counts = &got.metadata["hrc.recorder"];
    let dropped: usize = counts["dropped"].parse().unwrap();
    let sent = original
        .messages
        .iter()
        .filter(|m| m.key.contains("/belief/"))
        .count();
    assert!(dropped > 0, "a one-sample queue at 1000× dropped nothing");
    assert_eq!(
        got.messages.len() + dropped,
        sent,
        "every sample written or counted"
    );
}

/// A zenoh client of `endpoint`, for a test to watch and act on a bus.
fn client(endpoint: &str) -> zenoh::Session {
    use zenoh::Wait as _;
    let mut args = hrc_node::CommonArgs::local("cell1".parse().unwrap());
    args.mode = Some("client".into());
    args.connect = vec![endpoint.into()];
    args.cfg = vec!["connect/timeout_ms:5000".into()];
    zenoh::open(hrc_node::session::zenoh_config(&args).unwrap())
        .wait()
        .unwrap()
}

type Heard = zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>;

fn subscribe(s: &zenoh::Session, key: &str) -> Heard {
    use zenoh::Wait as _;
    s.declare_subscriber(key).wait().unwrap()
}

/// The next `n` samples on `sub` as (key, payload), waiting at most 10 s for each.
fn next(sub: &Heard, n: usize) -> Vec<(String, Vec<u8>)> {
    (0..n)
        .map(|i| {
            let s = sub
                .recv_timeout(Duration::from_secs(10))
                .unwrap()
                .unwrap_or_else(|| panic!("sample {i} of {n} did not arrive"));
            (
                s.key_expr().to_string(),
                s.payload().to_bytes().into_owned(),
            )
        })
        .collect()
}

/// Declare an arm driver's liveliness token in `cell` and wait until the bus knows it.
fn arm_driver_alive(
    s: &zenoh::Session,
    watcher: &zenoh::Session,
    cell: &str,
) -> zenoh::liveliness::LivelinessToken {
    use zenoh::Wait as _;
    let key = format!("hrc/{cell}/alive/arm-driver/x");
    let token = s.liveliness().declare_token(&key).wait().unwrap();
    let started = std::time::Instant::now();
    loop {
        let replies = watcher.liveliness().get(&key).wait().unwrap();
        if replies.recv().is_ok_and(|r| r.result().is_ok()) {
            return token;
        }
        assert!(
            started.elapsed() < hrc_harness::READY_WITHIN,
            "{key} not seen"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// A recording of cell1 made with hrc-record's writer: between hands and a goal set, what a replay
/// must never send (e-stop, e-stop reset, task input, an operator's action) and the arm's command
/// and state. Returns the samples in order.
fn crafted(path: &Path) -> Vec<(String, Vec<u8>)> {
    use hrc_msgs::msg::{EStopAction, EStopMsg, HandSample, Message};
    fn env<M: Message>(body: M) -> (Vec<u8>, &'static str) {
        let bytes = hrc_msgs::encode(&hrc_msgs::Envelope {
            seq: 1,
            stamp: 0.0,
            body,
        })
        .unwrap();
        (bytes, M::ENCODING)
    }
    let hand = || {
        env(HandSample {
            position: [0.1, 0.2, 0.3],
            confidence: 1.0,
        })
    };
    let estop = |action| {
        env(EStopMsg {
            action,
            reason: "recorded".into(),
        })
    };
    let other = |b: &[u8]| (b.to_vec(), "application/octet-stream");
    let samples: Vec<(&str, (Vec<u8>, &str))> = vec![
        ("hrc/cell1/human/h1/hand", hand()),
        ("hrc/cell1/scene/goals", other(b"goals")),
        ("hrc/cell1/robot/wam/estop", estop(EStopAction::Engage)),
        ("hrc/cell1/task/input", other(br#"{"goal":"box1"}"#)),
        ("hrc/cell1/robot/wam/operator", other(b"resume")),
        ("hrc/cell1/robot/wam/estop", estop(EStopAction::Reset)),
        ("hrc/cell1/robot/wam/cmd", other(b"cmd")),
        ("hrc/cell1/robot/wam/state", other(b"state")),
        ("hrc/cell1/human/h1/hand", hand()),
    ];
    let meta = hrc_record::Meta::new("cell1".parse().unwrap(), "test", 0);
    let file = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let mut w = hrc_record::RecordWriter::new(file, &meta).unwrap();
    for (i, (key, (payload, encoding))) in samples.iter().enumerate() {
        w.write(&hrc_record::Sample {
            key,
            encoding,
            payload,
            log_time: i as u64 * 1_000_000,
        })
        .unwrap();
    }
    w.finish(&BTreeMap::new()).unwrap();
    samples
        .into_iter()
        .map(|(k, (p, _))| (k.to_owned(), p))
        .collect()
}

/// `recorded` as a replay into `cell` sends it: the default's keys only, moved to `cell`.
fn as_replayed(recorded: &[(String, Vec<u8>)], cell: &str, arm: bool) -> Vec<(String, Vec<u8>)> {
    recorded
        .iter()
        .filter(|(k, _)| {
            k.ends_with("/hand")
                || k.ends_with("/goals")
                || (arm && (k.ends_with("/cmd") || k.ends_with("/state")))
        })
        .map(|(k, p)| {
            (
                k.replacen("hrc/cell1/", &format!("hrc/{cell}/"), 1),
                p.clone(),
            )
        })
        .collect()
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn a_default_replay_lands_in_a_cell_of_its_own_and_the_recorded_cell_hears_nothing() {
    let dir = tmp("default-cell");
    let file = dir.join("crafted.mcap");
    let recorded = crafted(&file);
    let bus = RunBus::open(Path::new(HRC), "cell1".parse().unwrap()).unwrap();
    let s = client(&bus.endpoint);
    let (live, own) = (
        subscribe(&s, "hrc/cell1/**"),
        subscribe(&s, "hrc/replay-cell1/**"),
    );
    let file = file.to_str().unwrap();
    let out = hrc(&["replay", file, "--connect", &bus.endpoint, "--speed", "10"]);
    let err = stderr(&out);
    assert!(ok(out).contains("replayed 3 samples"), "{err}");
    assert!(err.contains("into cell replay-cell1"), "{err}");
    let want = as_replayed(&recorded, "replay-cell1", false);
    assert_eq!(next(&own, want.len()), want);
    // Everything replayed has arrived, in order on one session: the recorded cell got nothing.
    assert!(
        live.try_recv().unwrap().is_none(),
        "the live cell heard the replay"
    );

    // The case where it would: named with --cell, the same samples land in cell1.
    let out = hrc(&[
        "replay",
        file,
        "--connect",
        &bus.endpoint,
        "--speed",
        "10",
        "--cell",
        "cell1",
    ]);
    ok(out);
    assert_eq!(
        next(&live, want.len()),
        as_replayed(&recorded, "cell1", false)
    );
    assert!(own.try_recv().unwrap().is_none());
}

#[test]
fn a_replay_refuses_a_cell_whose_arm_driver_is_alive_unless_named_and_told() {
    let dir = tmp("live-cell");
    let file = dir.join("crafted.mcap");
    let recorded = crafted(&file);
    let file = file.to_str().unwrap();
    let bus = RunBus::open(Path::new(HRC), "cell1".parse().unwrap()).unwrap();
    let (s, watcher) = (client(&bus.endpoint), client(&bus.endpoint));
    let (live, own) = (
        subscribe(&watcher, "hrc/cell1/**"),
        subscribe(&watcher, "hrc/replay-cell1/**"),
    );
    let replay = |extra: &[&str]| {
        let mut a = vec!["replay", file, "--connect", &bus.endpoint, "--speed", "10"];
        a.extend(extra);
        hrc(&a)
    };
    let refused = |out: Output, cell: &str| {
        assert!(!out.status.success(), "replayed into the live {cell}");
        let err = stderr(&out);
        for says in [
            format!("refusing to replay into cell {cell}"),
            format!("hrc/{cell}/alive/arm-driver/x"),
            format!("--cell {cell} --into-live-cell"),
        ] {
            assert!(err.contains(&says), "{says}: {err}");
        }
    };

    // Even the replay's own cell, when an arm driver runs there, and the override needs the name.
    let token = arm_driver_alive(&s, &watcher, "replay-cell1");
    refused(replay(&[]), "replay-cell1");
    let out = replay(&["--into-live-cell"]);
    assert!(!out.status.success());
    assert!(stderr(&out).contains("--cell"), "{}", stderr(&out));
    drop(token);

    // The live cell, named but not told.
    let token = arm_driver_alive(&s, &watcher, "cell1");
    refused(replay(&["--cell", "cell1", "--arm"]), "cell1");
    assert!(
        live.try_recv().unwrap().is_none(),
        "a refused replay sent something"
    );
    assert!(
        own.try_recv().unwrap().is_none(),
        "a refused replay sent something"
    );
    // Named and told: it goes, and the live cell hears it (what the refusals kept out).
    let out = replay(&["--cell", "cell1", "--into-live-cell"]);
    ok(out);
    let want = as_replayed(&recorded, "cell1", false);
    assert_eq!(next(&live, want.len()), want);
    drop(token);

    // An arm driver that comes up mid-replay stops it.
    let mut cmd = Command::new(HRC);
    cmd.args([
        "replay",
        file,
        "--connect",
        &bus.endpoint,
        "--loop",
        "--speed",
        "0.1",
    ])
    .stdin(Stdio::null())
    .stdout(Stdio::null())
    .stderr(Stdio::piped());
    let mut looping = Proc::start(&mut cmd).unwrap();
    next(&own, 1);
    let _token = arm_driver_alive(&s, &watcher, "replay-cell1");
    looping
        .wait_for_stderr("an arm driver came up in cell replay-cell1")
        .unwrap();
    let status = looping.wait(Duration::from_secs(10)).unwrap();
    assert_eq!(status.code(), Some(1), "{status}");
}

#[test]
fn a_replay_never_sends_estops_resets_task_input_or_operator_actions_whatever_the_flags() {
    let dir = tmp("never");
    let file = dir.join("crafted.mcap");
    let recorded = crafted(&file);
    let bus = RunBus::open(Path::new(HRC), "cell1".parse().unwrap()).unwrap();
    let s = client(&bus.endpoint);
    let all = subscribe(&s, "hrc/**");
    let out = hrc(&[
        "replay",
        file.to_str().unwrap(),
        "--connect",
        &bus.endpoint,
        "--speed",
        "10",
        "--cell",
        "cell1",
        "--into-live-cell",
        "--arm",
        "--keys",
        "hrc/**",
    ]);
    let err = stderr(&out);
    assert!(ok(out).contains("replayed 5 samples"), "{err}");
    // The arm's command and state arrive (--arm), so keys under robot/wam/ are seen when sent.
    let want = as_replayed(&recorded, "cell1", true);
    assert_eq!(want.len(), 5);
    assert_eq!(next(&all, want.len()), want);
    assert!(all.try_recv().unwrap().is_none(), "more than was allowed");
    for says in [
        "left out 4 samples",
        "3 e-stop, reset or resume (never replayed)",
        "1 task input (never replayed)",
    ] {
        assert!(err.contains(says), "{says}: {err}");
    }
}
