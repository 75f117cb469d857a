//! The `hrc` binary as a user runs it.

use crate::support::{fails, hrc, ok, tmp};

use std::path::Path;
use std::process::Command;

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn study_is_byte_identical_for_the_same_seed_and_has_the_documented_shape() {
    let (a, b, c) = (tmp("study-a"), tmp("study-b"), tmp("study-c"));
    for (dir, seed, threads) in [(&a, "5", "1"), (&b, "5", "2"), (&c, "6", "2")] {
        let stdout = ok(hrc(&[
            "study",
            "--seeds",
            "1",
            "--participants",
            "6",
            "--seed",
            seed,
            "--threads",
            threads,
            "--out",
            dir.to_str().unwrap(),
        ]));
        assert!(
            stdout.contains("F(2,10)") && stdout.contains("Robot time, hindsight / control"),
            "{stdout}"
        );
    }
    for file in [
        "summary.json",
        "trials.csv",
        "stats.json",
        "fig5_distance.svg",
        "fig6_durations.svg",
        "fig7_idle.svg",
    ] {
        assert_eq!(
            read(&a.join(file)),
            read(&b.join(file)),
            "{file} differs between runs of the same seed"
        );
    }
    assert_ne!(read(&a.join("trials.csv")), read(&c.join("trials.csv")));

    let summary: serde_json::Value = serde_json::from_str(&read(&a.join("summary.json"))).unwrap();
    assert_eq!(summary["participants"], 6);
    assert_eq!(summary["seeds"], serde_json::json!([5]));
    let algorithms = summary["algorithms"].as_object().unwrap();
    let mut names: Vec<&str> = algorithms.keys().map(String::as_str).collect();
    names.sort_unstable();
    assert_eq!(names, ["control", "hindsight", "predict_then_act"]);
    let metrics = [
        "collision_time_pct",
        "min_distance_m",
        "arm_min_distance_m",
        "robot_time_s",
        "human_time_s",
        "total_time_s",
        "idle_time_s",
        "idle_pct",
        "boxes_completed",
        "contact_s",
        "contact_still_s",
        "contact_moving_s",
        "longest_contact_s",
        "clamp_episodes",
    ];
    // The file keeps the documented order.
    let raw = read(&a.join("summary.json"));
    let at: Vec<usize> = metrics
        .iter()
        .map(|m| raw.find(&format!("\"{m}\"")).unwrap())
        .collect();
    assert!(
        at.windows(2).all(|w| w[0] < w[1]),
        "metric order in summary.json"
    );
    for m in algorithms.values() {
        let mut keys: Vec<&str> = m.as_object().unwrap().keys().map(String::as_str).collect();
        keys.sort_unstable();
        let mut want = metrics.to_vec();
        want.sort_unstable();
        assert_eq!(keys, want);
        for v in m.as_object().unwrap().values() {
            assert!(v["mean"].is_f64() && v["sd"].is_f64(), "{v}");
        }
    }
    let csv = read(&a.join("trials.csv"));
    let mut lines = csv.lines();
    assert_eq!(
        lines.next().unwrap(),
        "seed,participant,population,algorithm,order,completed,collision_time_pct,min_distance_m,arm_min_distance_m,robot_time_s,human_time_s,total_time_s,idle_time_s,idle_pct,boxes_completed,contact_s,contact_still_s,contact_moving_s,longest_contact_s,clamp_episodes,protective_stop_s"
    );
    assert_eq!(lines.count(), 18);
}

#[test]
fn predict_writes_one_row_per_sample_and_follows_a_straight_reach() {
    let dir = tmp("predict");
    // From the person's rest straight to box3 at 30 Hz, with an extra column the reader must ignore.
    let mut track = String::from("t,x,y,z,confidence\n");
    let (from, to) = ([1.05, 0.0, -0.25], [0.60, 0.10, -0.30]);
    for k in 0..=30 {
        let s = f64::from(k) / 30.0;
        let p: Vec<f64> = (0..3).map(|i| from[i] + (to[i] - from[i]) * s).collect();
        track.push_str(&format!("{:.4},{},{},{},0.9\n", s, p[0], p[1], p[2]));
    }
    let path = dir.join("reach.csv");
    std::fs::write(&path, &track).unwrap();
    let text = ok(hrc(&[
        "predict",
        "--scene",
        "scenes/gift-wrapping.toml",
        "--track",
        path.to_str().unwrap(),
    ]));
    let mut lines = text.lines();
    assert_eq!(lines.next().unwrap(), "t,box1,box2,box3,box4");
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|f| f.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 31);
    let mut prev = 0.0;
    for r in &rows {
        assert!((r[1..].iter().sum::<f64>() - 1.0).abs() < 1e-5, "{r:?}");
        assert!(
            r[3] >= prev - 1e-6,
            "box3 must not fall on a straight reach to it: {r:?}"
        );
        prev = r[3];
    }
    assert!(prev > 0.5);

    // β overrides the scene: a larger β is more confident at the same point.
    let sharper = hrc(&["predict", "--track", path.to_str().unwrap(), "--beta", "80"]);
    let last: Vec<f64> = String::from_utf8(sharper.stdout)
        .unwrap()
        .lines()
        .last()
        .unwrap()
        .split(',')
        .map(|f| f.parse().unwrap())
        .collect();
    assert!(last[3] > prev, "{} vs {prev}", last[3]);
}

#[test]
fn predict_names_the_line_of_a_bad_row() {
    let dir = tmp("predict-bad");
    let path = dir.join("bad.csv");
    std::fs::write(&path, "t,x,y,z\n0.0,1,0,0\n0.1,1,zero,0\n").unwrap();
    let out = hrc(&["predict", "--track", path.to_str().unwrap()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bad.csv:3") && err.contains("zero"), "{err}");

    std::fs::write(&path, "t,x,y,z\n0.5,1,0,0\n0.1,1,0,0\n").unwrap();
    let err = String::from_utf8_lossy(&hrc(&["predict", "--track", path.to_str().unwrap()]).stderr)
        .into_owned();
    assert!(
        err.contains("bad.csv:3") && err.contains("not newer"),
        "{err}"
    );
}

#[test]
fn a_bad_scene_is_reported_with_file_and_line() {
    let dir = tmp("scene");
    let path = dir.join("typo.toml");
    std::fs::write(
        &path,
        "[[goals]]\nname = \"a\"\nposition = [0.6, 0, -0.3]\n\n[robot.task]\nmax_sped = 0.2\n",
    )
    .unwrap();
    let out = hrc(&["trial", "--scene", path.to_str().unwrap()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("typo.toml") && err.contains("line 6") && err.contains("max_sped"),
        "{err}"
    );
}

#[test]
fn a_trial_prints_its_events_and_can_trace() {
    let dir = tmp("trial");
    let trace = dir.join("trace.csv");
    let stdout = ok(hrc(&[
        "trial",
        "--algorithm",
        "control",
        "--participant",
        "2",
        "--trace",
        trace.to_str().unwrap(),
    ]));
    assert!(
        stdout.contains("\"robot_done\"") && stdout.contains("completed"),
        "{stdout}"
    );
    let text = read(&trace);
    assert!(text.starts_with("t,tool_x,tool_y,tool_z,hand0_x,hand0_y,hand0_z,p0_box1,"));
    assert!(text.lines().count() > 3000);
}

/// A metric of `hrc run`'s table (the first algorithm's column).
fn run_metric(stdout: &str, name: &str) -> f64 {
    let line = stdout
        .lines()
        .find(|l| l.starts_with(name))
        .unwrap_or_else(|| panic!("no {name} in {stdout}"));
    line.split_whitespace().nth(1).unwrap().parse().unwrap()
}

/// Hindsight keeps clear of the person on the embedded stack; control with the monitor off, the same
/// person and seed, does not, so a collision would show.
#[test]
fn the_embedded_stack_runs_a_hindsight_trial_over_the_bus() {
    let stdout = ok(hrc(&["run", "--algorithm", "hindsight", "--speed", "10"]));
    assert!(stdout.contains("completed in"), "{stdout}");
    assert_eq!(run_metric(&stdout, "boxes_completed"), 4.0);
    assert_eq!(run_metric(&stdout, "collision_time_pct"), 0.0);
    assert!(
        stdout.contains("robot done") && stdout.contains("h1 tied"),
        "{stdout}"
    );
    // The bad outcome must be visible: control with the paper's models (no monitor, and a task that
    // never gives up a box a hand comes to, which keeps control clear of this person by itself)
    // collides with this person. The stack runs in real time, and on a machine busy with the other
    // tests its timing shifts enough to miss the contact now and then, so it gets three tries at
    // half the speed.
    let mut runs = vec![];
    while runs.len() < 3 {
        let control = ok(hrc(&[
            "run",
            "--algorithm",
            "control",
            "--speed",
            "5",
            "--scene",
            "scenes/paper-exact.toml",
        ]));
        let collided = run_metric(&control, "collision_time_pct") > 0.0;
        runs.push(control);
        if collided {
            return;
        }
    }
    panic!("control never collided:\n{}", runs.join("\n"));
}

/// `hrc ablation` and `hrc compare` print one row per variant in each of their two tables, over
/// their seeds, and reject what they cannot run.
#[test]
fn ablation_and_compare_print_a_row_per_variant() {
    let stdout = ok(hrc(&[
        "ablation",
        "--participants",
        "2",
        "--seed",
        "3",
        "--seeds",
        "1",
    ]));
    let rows: Vec<&str> = stdout.lines().filter(|l| l.starts_with("| ")).collect();
    // Twice: the header, the default, fourteen rules, all off.
    assert_eq!(rows.len(), 2 * (1 + 1 + 14 + 1), "{stdout}");
    assert!(rows[16].contains("paper-exact"), "{stdout}");
    assert!(stdout.contains("seed 3:"), "{stdout}");
    let json = ok(hrc(&[
        "compare",
        "--participants",
        "2",
        "--seeds",
        "2",
        "--json",
        "scenes/gift-wrapping.toml",
        "scenes/careless.toml",
    ]));
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    let rows = v["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 2);
    assert_eq!(v["contacts"].as_array().unwrap().len(), 2);
    assert_eq!(rows[1]["seeds"], serde_json::json!([1, 2]));
    let control = &rows[1]["collision_time_pct"]["control"];
    assert!(
        control["mean"].is_f64() && control["half_width"].is_f64(),
        "{json}"
    );
    let clearest = &rows[0]["hindsight_clearest"];
    let decided = clearest["wins"].as_u64().unwrap() + clearest["ties"].as_u64().unwrap();
    assert!(decided <= 2, "{json}");
    let missing = hrc(&["compare", "scenes/no-such.toml"]);
    assert!(!missing.status.success());
    assert!(String::from_utf8_lossy(&missing.stderr).contains("no-such.toml"));
}

/// `hrc run --listen` in one process; `hrc belief`, `hrc health` and `hrc estop` from others, over
/// loopback TCP.
#[test]
fn the_belief_can_be_queried_from_another_process_mid_trial() {
    let port = 20_000 + std::process::id() % 20_000;
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let mut stack = Command::new(env!("CARGO_BIN_EXE_hrc"))
        .args([
            "run",
            "--algorithm",
            "hindsight",
            "--speed",
            "2",
            "--listen",
            &endpoint,
        ])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(20);
    let answer = loop {
        let out = hrc(&[
            "belief",
            "--connect",
            &endpoint,
            "--human",
            "h1",
            "--json",
            "--timeout-ms",
            "500",
        ]);
        if out.status.success() {
            break String::from_utf8(out.stdout).unwrap();
        }
        assert!(
            std::time::Instant::now() < deadline,
            "no belief within 20 s: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        std::thread::sleep(std::time::Duration::from_millis(200));
    };
    // The same process is healthy, and its arm takes an e-stop and a reset from here.
    let health = ok(hrc(&["health", "--connect", &endpoint, "--all"]));
    assert!(health.contains("planner      up"), "{health}");
    let engaged = ok(hrc(&[
        "estop",
        "--connect",
        &endpoint,
        "--reason",
        "cli test",
    ]));
    assert!(
        engaged.contains("E-STOP ENGAGED") && engaged.contains("e-stop: cli test"),
        "{engaged}"
    );
    let reset = ok(hrc(&["estop", "--reset", "--connect", &endpoint]));
    assert!(reset.contains("holds until `hrc resume`"), "{reset}");
    assert!(reset.contains("AwaitingResume"), "{reset}");
    let resumed = ok(hrc(&["resume", "--connect", &endpoint]));
    assert!(resumed.contains("resumed"), "{resumed}");
    // An operator's e-stop is never lost for its wording: 300 bytes, or 150 characters of 3
    // bytes each, engage and are confirmed (on main both were refused as malformed, and the arm
    // kept moving).
    for reason in ["x".repeat(300), "停".repeat(150)] {
        let engaged = ok(hrc(&["estop", "--connect", &endpoint, "--reason", &reason]));
        assert!(engaged.contains("E-STOP ENGAGED"), "{engaged}");
        ok(hrc(&["estop", "--reset", "--connect", &endpoint]));
        ok(hrc(&["resume", "--connect", &endpoint]));
    }
    let _ = stack.kill();
    let _ = stack.wait();
    let v: serde_json::Value = serde_json::from_str(answer.lines().next().unwrap()).unwrap();
    assert_eq!(v["body"]["human"], "h1");
    let goals = v["body"]["goals"].as_array().unwrap();
    assert!(!goals.is_empty() && goals.len() <= 4);
    let total: f64 = goals.iter().map(|g| g["p"].as_f64().unwrap()).sum();
    assert!((total - 1.0).abs() < 1e-9, "{answer}");
    assert!(
        goals
            .iter()
            .all(|g| (0.0..=1.0).contains(&g["p"].as_f64().unwrap()))
    );
}

#[test]
fn bench_study_reports_its_speed_as_json() {
    let stdout = ok(hrc(&[
        "bench",
        "study",
        "--participants",
        "2",
        "--repeat",
        "1",
        "--json",
    ]));
    let v: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    assert_eq!(v["participants"], 2);
    for key in [
        "simulated_s",
        "sim_s_per_wall_s_one_thread",
        "sim_s_per_wall_s_all_cores",
        "speedup",
    ] {
        assert!(
            v[key].as_f64().is_some_and(|x| x > 0.0),
            "{key} in {stdout}"
        );
    }
}

/// `--seeds K` reports every mean across K studies with its interval and the range of the seeds'
/// means, `stats.json` holds each seed's tests (effect sizes with intervals adjusted to their
/// Bonferroni p) and counts the seeds where each is significant, and `--no-ssm` says it turned
/// the monitor off.
#[test]
fn study_over_seeds_with_effect_sizes() {
    let dir = tmp("seeds");
    let out = hrc(&[
        "study",
        "--participants",
        "6",
        "--seeds",
        "2",
        "--no-ssm",
        "--out",
        dir.to_str().unwrap(),
    ]);
    let stdout = ok(out.clone());
    assert!(String::from_utf8_lossy(&out.stderr).contains("monitoring off"));
    assert!(
        stdout.contains("6 participants × 2 seeds (1–2)"),
        "{stdout}"
    );
    assert!(stdout.contains("Seeds (of 2) where each test"), "{stdout}");
    assert!(!stdout.contains("not balanced"), "{stdout}");
    let summary: serde_json::Value =
        serde_json::from_str(&read(&dir.join("summary.json"))).unwrap();
    assert_eq!(summary["seeds"], serde_json::json!([1, 2]));
    let robot = &summary["algorithms"]["hindsight"]["robot_time_s"];
    let (min, mean, max, half) = (
        robot["min"].as_f64().unwrap(),
        robot["mean"].as_f64().unwrap(),
        robot["max"].as_f64().unwrap(),
        robot["half_width"].as_f64().unwrap(),
    );
    assert!(
        min <= mean && mean <= max && min < max && half > 0.0,
        "{robot}"
    );
    let csv = read(&dir.join("trials.csv"));
    assert_eq!(csv.lines().count(), 1 + 2 * 6 * 3);
    let stats: serde_json::Value = serde_json::from_str(&read(&dir.join("stats.json"))).unwrap();
    assert_eq!(stats["per_seed"].as_array().unwrap().len(), 2);
    let robot = stats["per_seed"][0]["metrics"]
        .as_array()
        .unwrap()
        .iter()
        .find(|m| m["metric"] == "robot_time_s")
        .unwrap();
    assert_eq!(robot["primary"], "rm_anova");
    let eps = robot["anova"]["epsilon_gg"].as_f64().unwrap();
    assert!((0.5..=1.0).contains(&eps), "{robot}");
    for pair in robot["pairwise"].as_array().unwrap() {
        let t = &pair["test"];
        let (d, [lo, hi]) = (
            t["d_z"].as_f64().unwrap(),
            [
                t["d_z_ci"][0].as_f64().unwrap(),
                t["d_z_ci"][1].as_f64().unwrap(),
            ],
        );
        assert!(lo < d && d < hi, "{t}");
        assert!((t["confidence"].as_f64().unwrap() - (1.0 - 0.05 / 3.0)).abs() < 1e-12);
    }
    let significance = stats["significance"].as_array().unwrap();
    let collision = significance
        .iter()
        .find(|m| m["metric"] == "collision_time_pct")
        .unwrap();
    assert_eq!(collision["primary"], "friedman");
    // --record writes one study.
    let err = fails(hrc(&["study", "--record", dir.to_str().unwrap()]));
    assert!(err.contains("--seeds 1"), "{err}");
}

/// `hrc --help` is a dozen entries at most: the operator's commands and five groups. A command of
/// the old flat tree still runs, as its group's.
#[test]
fn the_help_lists_a_dozen_commands_and_the_old_names_still_run() {
    let help = ok(hrc(&["--help"]));
    let commands: Vec<&str> = help
        .lines()
        .skip_while(|l| !l.starts_with("Commands:"))
        .skip(1)
        .take_while(|l| l.starts_with("  "))
        // A long description wraps onto lines indented further.
        .filter(|l| !l.starts_with("   "))
        .filter_map(|l| l.split_whitespace().next())
        .collect();
    assert!(commands.len() <= 12, "{commands:?}");
    for group in ["sim", "predictor", "cell", "data", "bench"] {
        assert!(commands.contains(&group), "{group} in {commands:?}");
    }
    let grouped = ok(hrc(&["sim", "trial", "--participant", "1"]));
    assert_eq!(ok(hrc(&["trial", "--participant", "1"])), grouped);
    assert!(fails(hrc(&["stduy"])).contains("unrecognized subcommand"));
}
