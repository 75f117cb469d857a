//! The docker-compose stack (`docker-compose.yml`): images built here with no registry
//! (`deploy/build-images.sh`), a router on two networks, the four services and the simulation
//! clock at 5×, each its own container. This test joins the bus from the host through the router's
//! published port and watches task events, robot state and hand samples. Each scenario has a fresh
//! stack of its own (a unique project name) and takes it down, volumes and all, whatever happens;
//! when a scenario fails, the stack's logs are printed first.
//!
//! - a hindsight trial to the end, its metrics from the task events, the belief queried from the
//!   host mid-trial, and an e-stop from the host: latched while the planner keeps commanding, then
//!   reset;
//! - `docker kill` intent: the arm holds; `docker start` it: the trial completes;
//! - `docker network disconnect` the planner: the arm driver's watchdog stops the arm; reconnect it
//!   with its alias: motion resumes and the trial completes;
//! - `docker restart` the router: every service reconnects and the trial completes.
//!
//! Without a Docker engine these tests say so and pass, unless `HRC_REQUIRE_DOCKER=1` (`.ci/run`
//! sets it), which makes a missing engine a failure. They run one at a time.

use hrc_core::Vec3;
use hrc_msgs::msg::{
    ArmMode, BeliefMsg, EStopAction, EStopMsg, HandSample, RobotState, TaskEvent, TaskEventMsg,
};
use hrc_msgs::{Keys, Service};
use hrc_node::CommonArgs;
use hrc_node::clock::unix_now;
use hrc_node::session::{alive_services, zenoh_config};
use hrc_node::wire::decode;
use hrc_node::wire::{Publisher, Qos};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::{Duration, Instant};

use crate::support::ROOT;
/// 2×: the 50 ms (cell) watchdog is 25 ms of wall time, which a loaded 2-core machine running seven
/// containers keeps; at 5× (10 ms) the driver stopped now and then for want of a command.
const SPEED: f64 = 2.0;
/// A trial at 2× takes about 33 s of wall time; a fault adds some.
const TRIAL_LIMIT: Duration = Duration::from_secs(150);
/// Still means still for this long: a single still state can be a momentary hold.
const HELD_FOR: Duration = Duration::from_millis(500);

/// Every service of the compose file but the clock.
const SERVICES: [&str; 5] = ["router", "arm-driver", "perception", "intent", "planner"];

// ---------------------------------------------------------------------------------------------
// The stack

/// `docker compose` (v2) if the plugin is there, else `docker-compose` (v1).
fn compose_program() -> &'static [&'static str] {
    static PROGRAM: OnceLock<&'static [&'static str]> = OnceLock::new();
    PROGRAM.get_or_init(|| {
        let v2 = Command::new("docker")
            .args(["compose", "version"])
            .output()
            .is_ok_and(|o| o.status.success());
        if v2 {
            &["docker", "compose"]
        } else {
            &["docker-compose"]
        }
    })
}

fn docker_available() -> bool {
    let ok = Command::new("docker")
        .args(["info", "--format", "{{.ServerVersion}}"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        assert!(
            std::env::var_os("HRC_REQUIRE_DOCKER").is_none(),
            "HRC_REQUIRE_DOCKER is set but no Docker engine answers `docker info`"
        );
        eprintln!(
            "no Docker engine: skipping the compose tests (HRC_REQUIRE_DOCKER=1 makes this a failure)"
        );
    }
    ok
}

/// Build the images once per test run (the script's cargo build is incremental), and make the
/// cell's credentials if there are none (deploy/secrets/, which the compose file mounts).
fn build_images() {
    static BUILT: OnceLock<()> = OnceLock::new();
    BUILT.get_or_init(|| {
        let out = Command::new(env!("CARGO_BIN_EXE_hrc"))
            .args(["credentials", "--dir", &format!("{ROOT}/deploy/secrets")])
            .output()
            .expect("hrc credentials runs");
        assert!(
            out.status.success(),
            "making the credentials failed:\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let started = Instant::now();
        let out = Command::new(Path::new(ROOT).join("deploy/build-images.sh"))
            .output()
            .expect("deploy/build-images.sh runs");
        assert!(
            out.status.success(),
            "building the images failed:\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
        eprintln!(
            "images built in {:.1} s:\n{}",
            started.elapsed().as_secs_f64(),
            String::from_utf8_lossy(&out.stdout)
        );
    });
}

/// The owner of deploy/secrets/ (made by [`build_images`]): uid and gid.
fn secrets_owner() -> (u32, u32) {
    use std::os::unix::fs::MetadataExt as _;
    let m = std::fs::metadata(format!("{ROOT}/deploy/secrets/credentials.txt"))
        .expect("the credentials are made before the stack starts");
    (m.uid(), m.gid())
}

fn run(program: &str, args: &[&str], env: &[(&str, String)]) -> Output {
    Command::new(program)
        .args(args)
        .envs(env.iter().map(|(k, v)| (*k, v.as_str())))
        .output()
        .unwrap_or_else(|e| panic!("{program} {args:?}: {e}"))
}

fn docker(args: &[&str]) -> String {
    let out = run("docker", args, &[]);
    assert!(
        out.status.success(),
        "docker {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).trim().to_owned()
}

struct Stack {
    project: String,
    port: u16,
}

impl Stack {
    /// A fresh stack, every container healthy, but for the simulation clock: cell time stands still
    /// at 0 until [`Stack::start_clock`]. Returns how long `up` and the wait took.
    fn up(name: &str) -> (Stack, Duration) {
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .and_then(|l| l.local_addr())
            .unwrap()
            .port();
        let stack = Stack {
            project: format!("hrc-it-{name}-{}", std::process::id()),
            port,
        };
        let started = Instant::now();
        let mut services = vec!["up", "-d"];
        services.extend(SERVICES);
        stack.compose(&services);
        stack.wait_healthy(SERVICES.len(), Duration::from_secs(90));
        (stack, started.elapsed())
    }

    fn env(&self) -> Vec<(&'static str, String)> {
        vec![
            ("HRC_SPEED", SPEED.to_string()),
            ("HRC_ROUTER_PORT", self.port.to_string()),
            ("HRC_ALGORITHM", "hindsight".into()),
            ("RUST_LOG", "info".into()),
            // The containers run as the owner of the secrets (0600), as docker-compose.yml asks.
            ("HRC_UID", secrets_owner().0.to_string()),
            ("HRC_GID", secrets_owner().1.to_string()),
        ]
    }

    /// `docker compose -p PROJECT -f docker-compose.yml ARGS`, whatever its exit status.
    fn compose_output(&self, args: &[&str]) -> Output {
        let program = compose_program();
        let mut all: Vec<&str> = program[1..].to_vec();
        let file = format!("{ROOT}/docker-compose.yml");
        all.extend(["-p", &self.project, "-f", &file]);
        all.extend(args);
        run(program[0], &all, &self.env())
    }

    /// The same, which must succeed; its standard output.
    fn compose(&self, args: &[&str]) -> String {
        let out = self.compose_output(args);
        assert!(
            out.status.success(),
            "compose {args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8_lossy(&out.stdout).trim().to_owned()
    }

    /// The recorder container (profile `record`), once it says it has subscribed.
    fn start_recorder(&self) {
        self.compose(&["up", "-d", "recorder"]);
        let id = self.container("recorder");
        let started = Instant::now();
        // The container's stderr comes out on `docker logs`'s.
        let said = || {
            let out = run("docker", &["logs", &id], &[]);
            String::from_utf8_lossy(&out.stderr).contains("hrc record:")
                || String::from_utf8_lossy(&out.stdout).contains("hrc record:")
        };
        while !said() {
            assert!(
                started.elapsed() < Duration::from_secs(30),
                "the recorder did not start"
            );
            std::thread::sleep(Duration::from_millis(200));
        }
    }

    /// Stop the recorder (SIGTERM finishes its file), copy the volume out and read it: the whole
    /// trial, scored as completed.
    fn check_recording(&self, name: &str) {
        let id = self.container("recorder");
        self.compose(&["stop", "recorder"]);
        let out = std::env::temp_dir().join(format!("hrc-compose-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&out);
        docker(&["cp", &format!("{id}:/recordings/."), out.to_str().unwrap()]);
        let files: Vec<PathBuf> = std::fs::read_dir(&out)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "mcap"))
            .collect();
        assert_eq!(files.len(), 1, "{files:?}");
        let rec = hrc_record::Recording::open(&files[0]).unwrap();
        assert_eq!(
            rec.truncated, None,
            "the recorder finished its file on SIGTERM"
        );
        assert_eq!(rec.meta("source"), Some("hrc record"));
        assert_eq!(rec.metadata["hrc.recorder"]["dropped"], "0");
        for key in [
            "human/h1/hand",
            "belief/h1",
            "robot/wam/state",
            "robot/wam/cmd",
            "sim/truth",
        ] {
            let key = format!("hrc/cell1/{key}");
            assert!(
                rec.messages.iter().any(|m| m.key == key),
                "{name}: nothing on {key}"
            );
        }
        let analyzed = run(
            env!("CARGO_BIN_EXE_hrc"),
            &["analyze", "--json", files[0].to_str().unwrap()],
            &[],
        );
        let json: serde_json::Value = serde_json::from_slice(&analyzed.stdout)
            .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&analyzed.stderr)));
        assert_eq!(json["completed"], true, "{json}");
        // The truth is a stream (dropped rather than late under congestion): a step or two lost
        // on a busy machine makes `hrc analyze` score from the tracked hands, and say so. More
        // than one in a thousand lost is the recorder failing at its job.
        if json["scored_from"] != "ground_truth" {
            let note = json["notes"][0].as_str().unwrap_or_default();
            let lost: Vec<u64> = note
                .split_whitespace()
                .filter_map(|w| w.parse().ok())
                .collect();
            assert!(
                json["scored_from"] == "tracked"
                    && note.starts_with("the ground truth lost")
                    && matches!(lost[..], [n, of] if n * 1000 <= of),
                "{json}"
            );
            eprintln!("{name}: {note}");
        }
        eprintln!(
            "{name}: the recorder container wrote {} samples; the trial scores robot time {:.1} s",
            rec.messages.len(),
            json["metrics"]["robot_time_s"]
        );
        let _ = std::fs::remove_dir_all(&out);
    }

    /// Start the clock: the trial begins.
    fn start_clock(&self) {
        self.compose(&["up", "-d", "clock"]);
    }

    /// The ids of this project's containers (of one service, if given), from the labels compose
    /// v1 and v2 both set: `docker ps` is much cheaper than starting compose (Python, in v1).
    fn containers(&self, service: Option<&str>) -> Vec<String> {
        let project = format!("label=com.docker.compose.project={}", self.project);
        let mut args = vec!["ps", "-aq", "--filter", &project];
        let svc = service.map(|s| format!("label=com.docker.compose.service={s}"));
        if let Some(svc) = &svc {
            args.extend(["--filter", svc]);
        }
        docker(&args).lines().map(str::to_owned).collect()
    }

    fn container(&self, service: &str) -> String {
        let ids = self.containers(Some(service));
        assert_eq!(ids.len(), 1, "containers of {service}: {ids:?}");
        ids[0].clone()
    }

    fn network(&self, name: &str) -> String {
        // Compose v1 and v2 both name networks {project}_{network}.
        format!("{}_{name}", self.project.replace('.', ""))
    }

    /// Until every container is running and, where it has a health check, healthy (what `up
    /// --wait` does in compose v2, done here so compose v1 works too).
    fn wait_healthy(&self, containers: usize, limit: Duration) {
        let started = Instant::now();
        loop {
            let ids = self.containers(None);
            if ids.is_empty() {
                assert!(started.elapsed() < limit, "no containers after {limit:?}");
                std::thread::sleep(Duration::from_millis(250));
                continue;
            }
            let mut args = vec![
                "inspect",
                "-f",
                "{{.Name}} {{.State.Status}} {{if .State.Health}}{{.State.Health.Status}}{{else}}none{{end}}",
            ];
            args.extend(ids.iter().map(String::as_str));
            let states = docker(&args);
            let ready = ids.len() == containers
                && states.lines().all(|l| {
                    let f: Vec<&str> = l.split_whitespace().collect();
                    f.len() == 3 && f[1] == "running" && (f[2] == "healthy" || f[2] == "none")
                });
            if ready {
                return;
            }
            assert!(
                started.elapsed() < limit,
                "the stack is not healthy after {limit:?}:\n{states}"
            );
            std::thread::sleep(Duration::from_millis(250));
        }
    }
}

impl Drop for Stack {
    /// Down, volumes and all; a failed scenario's logs are saved first and printed after, so the
    /// stack is gone even if printing fails (a closed stdout kills the process).
    fn drop(&mut self) {
        let logs = std::thread::panicking().then(|| {
            self.compose_output(&["logs", "--no-color", "--timestamps"])
                .stdout
        });
        let _ = self.compose_output(&["down", "-v", "--remove-orphans", "-t", "1"]);
        if let Some(logs) = logs {
            let logs = String::from_utf8_lossy(&logs);
            let path = std::env::temp_dir().join(format!("{}.log", self.project));
            let _ = std::fs::write(&path, logs.as_bytes());
            let tail: Vec<&str> = logs.lines().rev().take(150).collect();
            eprintln!(
                "--- the last lines of the stack's logs (all of them in {}):",
                path.display()
            );
            for line in tail.iter().rev() {
                eprintln!("{line}");
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Watching the bus from the host

#[derive(Default)]
struct Timeline {
    started: Option<f64>,
    ended: Option<(Instant, bool)>,
    stamped: Vec<(Instant, f64)>,
    tied: Vec<f64>,
    robot_done: Option<f64>,
    /// Wall time of each robot state received, and whether the arm was still then.
    states: Vec<(Instant, bool, ArmMode)>,
    tool: Option<Vec3>,
    min_hand_distance: f64,
}

impl Timeline {
    /// The first state from `t` on after which the arm stayed still for [`HELD_FOR`].
    fn still_since(&self, t: Instant) -> Option<Instant> {
        let states = &self.states;
        (0..states.len())
            .filter(|&i| states[i].0 >= t && states[i].1)
            .find(|&i| {
                let until = states[i].0 + HELD_FOR;
                states.last().is_some_and(|l| l.0 >= until)
                    && states[i..].iter().take_while(|s| s.0 <= until).all(|s| s.1)
            })
            .map(|i| states[i].0)
    }
    fn moving_since(&self, t: Instant) -> Option<Instant> {
        self.states
            .iter()
            .find(|(at, still, mode)| *at >= t && !*still && *mode == ArmMode::Moving)
            .map(|(at, _, _)| *at)
    }
}

struct Observer {
    session: zenoh::Session,
    keys: Keys,
    timeline: Arc<Mutex<Timeline>>,
    _subs: Vec<zenoh::pubsub::Subscriber<()>>,
}

impl Observer {
    /// A client of the router's published port, configured as a lab's host tools would be: the
    /// deployment's client configuration, another endpoint, the operator's credentials (it reads
    /// everything and may put the e-stop).
    async fn join(port: u16) -> Observer {
        let mut args = CommonArgs::local("cell1".parse().unwrap());
        args.config = Some(PathBuf::from(ROOT).join("deploy/zenoh/client.json5"));
        args.mode = Some("client".into());
        args.connect = vec![format!("tcp/127.0.0.1:{port}")];
        args.credentials = hrc_node::Credentials {
            user: Some("operator".into()),
            password_file: Some(PathBuf::from(ROOT).join("deploy/secrets/operator.password")),
            ..Default::default()
        };
        args.cfg.clear();
        let session = zenoh::open(zenoh_config(&args).unwrap()).await.unwrap();
        let keys = Keys::new(&args.cell);
        let timeline = Arc::new(Mutex::new(Timeline {
            min_hand_distance: f64::INFINITY,
            ..Timeline::default()
        }));
        let t = timeline.clone();
        let events = session
            .declare_subscriber(keys.task_events())
            .callback(move |s| {
                let Ok(env) = decode::<TaskEventMsg>(&s) else {
                    return;
                };
                let mut t = t.lock().unwrap();
                match env.body.event {
                    TaskEvent::TrialStarted { .. } => t.started = Some(env.stamp),
                    TaskEvent::TrialEnded { completed } => {
                        t.ended = Some((Instant::now(), completed))
                    }
                    TaskEvent::Stamped { .. } => t.stamped.push((Instant::now(), env.stamp)),
                    TaskEvent::Tied { .. } => t.tied.push(env.stamp),
                    TaskEvent::RobotDone => t.robot_done = Some(env.stamp),
                    _ => {}
                }
            })
            .await
            .unwrap();
        let t = timeline.clone();
        let states = session
            .declare_subscriber(keys.robot_state(&"wam".parse().unwrap()))
            .callback(move |s| {
                let Ok(env) = decode::<RobotState>(&s) else {
                    return;
                };
                let st = env.body;
                let still =
                    st.mode != ArmMode::Moving && Vec3::from(st.tool_velocity).norm() < 1e-6;
                let mut t = t.lock().unwrap();
                t.states.push((Instant::now(), still, st.mode));
                t.tool = Some(Vec3::from(st.tool));
            })
            .await
            .unwrap();
        let t = timeline.clone();
        let hands = session
            .declare_subscriber(keys.hands())
            .callback(move |s| {
                let Ok(env) = decode::<HandSample>(&s) else {
                    return;
                };
                let mut t = t.lock().unwrap();
                if let Some(tool) = t.tool {
                    let d = (tool - Vec3::from(env.body.position)).norm();
                    t.min_hand_distance = t.min_hand_distance.min(d);
                }
            })
            .await
            .unwrap();
        Observer {
            session,
            keys,
            timeline,
            _subs: vec![events, states, hands],
        }
    }

    /// Wait until `done` says yes (returning what it returned), at most `limit`.
    async fn until<T>(
        &self,
        limit: Duration,
        what: &str,
        done: impl Fn(&Timeline) -> Option<T>,
    ) -> T {
        let started = Instant::now();
        loop {
            if let Some(v) = done(&self.timeline.lock().unwrap()) {
                return v;
            }
            assert!(started.elapsed() < limit, "{what}: not after {limit:?}");
            tokio::time::sleep(Duration::from_millis(5)).await;
        }
    }

    /// After the first stamp, once the arm moves again: a fault then lands mid-reach.
    async fn mid_reach(&self) {
        let after = self
            .until(TRIAL_LIMIT, "the first stamp", |t| {
                t.stamped.first().map(|s| s.0)
            })
            .await;
        self.until(TRIAL_LIMIT, "moving after the stamp", |t| {
            t.moving_since(after)
        })
        .await;
    }

    /// Inject `fault`, wait for the arm to be still (and to stay still for `down`), `repair`, wait for
    /// it to move and the trial to end; print and bound what that took.
    async fn fault_and_repair(
        &self,
        name: &str,
        fault: impl FnOnce(),
        down: Duration,
        repair: impl FnOnce(),
    ) {
        self.mid_reach().await;
        let faulted = Instant::now();
        fault();
        let stopped = self
            .until(
                Duration::from_secs(10),
                "the arm still after the fault",
                |t| t.still_since(faulted),
            )
            .await;
        tokio::time::sleep(down).await;
        {
            let t = self.timeline.lock().unwrap();
            assert!(
                t.states
                    .iter()
                    .all(|(at, still, _)| *at < stopped || *still),
                "the arm moved before the repair"
            );
        }
        let repaired = Instant::now();
        repair();
        let moving = self
            .until(Duration::from_secs(60), "moving after the repair", |t| {
                t.moving_since(repaired)
            })
            .await;
        let ended = self
            .until(TRIAL_LIMIT, "the trial's end", |t| t.ended.map(|e| e.0))
            .await;
        eprintln!(
            "{name}: arm still {:.0} ms after the fault; after the repair it moved in {:.0} ms and the trial completed in {:.1} s",
            ms(stopped - faulted),
            ms(moving - repaired),
            (ended - repaired).as_secs_f64()
        );
        assert!(stopped - faulted < Duration::from_secs(3));
        self.check_trial(name);
    }

    async fn alive(&self) -> std::collections::BTreeSet<Service> {
        alive_services(&self.session, &self.keys, Duration::from_millis(500))
            .await
            .unwrap_or_default()
    }

    /// The trial ended, completed, with every box stamped and tied and no hand sample within 8 cm
    /// of the tool. Prints the metrics the task events give.
    fn check_trial(&self, name: &str) {
        let t = self.timeline.lock().unwrap();
        let (_, completed) = t.ended.expect("the trial ended");
        assert!(completed, "the trial ended without completing");
        assert_eq!(t.stamped.len(), 4, "boxes stamped");
        assert_eq!(t.tied.len(), 4, "boxes tied");
        let start = t.started.expect("a trial-started event");
        let robot = t.robot_done.expect("robot done") - start;
        let human = t.tied.iter().copied().fold(f64::MIN, f64::max) - start;
        eprintln!(
            "{name}: robot time {robot:.1} s, human time {human:.1} s (cell), closest hand sample {:.3} m",
            t.min_hand_distance
        );
        assert!((20.0..120.0).contains(&robot), "robot time {robot}");
        assert!(
            t.min_hand_distance > 0.08,
            "a hand sample came within {:.3} m of the tool",
            t.min_hand_distance
        );
    }
}

fn in_runtime(f: impl std::future::Future<Output = ()>) {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap()
        .block_on(f)
}

/// Prepare a scenario: one at a time, images built, a fresh stack, the host on its bus.
/// With `record`, the recorder container records the scenario from before the clock starts, and
/// its file is checked afterwards.
fn scenario(name: &str, record: bool, body: impl AsyncFnOnce(&Stack, &Observer)) {
    let _one = crate::support::alone();
    if !docker_available() {
        return;
    }
    build_images();
    let (stack, up) = Stack::up(name);
    eprintln!("{name}: stack up and healthy in {:.1} s", up.as_secs_f64());
    in_runtime(async {
        let obs = Observer::join(stack.port).await;
        let up = obs.alive().await;
        assert_eq!(up.len(), 4, "services on the bus: {up:?}");
        if record {
            stack.start_recorder();
        }
        stack.start_clock();
        body(&stack, &obs).await;
    });
    if record {
        stack.check_recording(name);
    }
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

// ---------------------------------------------------------------------------------------------
// The scenarios

#[test]
fn a_trial_completes_the_host_reads_the_belief_and_an_estop_latches_across_a_driver_restart() {
    scenario("trial", true, async |stack, obs| {
        obs.until(TRIAL_LIMIT, "the first stamp", |t| {
            (!t.stamped.is_empty()).then_some(())
        })
        .await;
        let replies = obs
            .session
            .get(obs.keys.belief(&"h1".parse().unwrap()))
            .timeout(Duration::from_secs(2))
            .await
            .unwrap();
        let reply = replies.recv_async().await.expect("intent answers");
        let b = hrc_msgs::decode::<BeliefMsg>(&reply.result().unwrap().payload().to_bytes())
            .unwrap()
            .body;
        let total: f64 = b.goals.iter().map(|g| g.p).sum();
        assert!((total - 1.0).abs() < 1e-9 && !b.goals.is_empty(), "{b:?}");
        // An e-stop from the host, across the router into the cell network, once the arm moves.
        let after = Instant::now();
        obs.until(TRIAL_LIMIT, "moving", |t| t.moving_since(after))
            .await;
        let mut estop: Publisher<EStopMsg> = Publisher::declare(
            &obs.session,
            obs.keys.estop(&"wam".parse().unwrap()),
            Qos::Safety,
        )
        .await
        .unwrap();
        let engaged = Instant::now();
        let put = |action| EStopMsg {
            action,
            reason: "compose test".into(),
        };
        estop
            .put(unix_now(), put(EStopAction::Engage))
            .await
            .unwrap();
        let latched = obs
            .until(Duration::from_secs(5), "the e-stop latched", |t| {
                t.states
                    .iter()
                    .find(|s| s.0 >= engaged && s.2 == ArmMode::EStop)
                    .map(|s| s.0)
            })
            .await;
        // Latched while the planner keeps commanding.
        tokio::time::sleep(Duration::from_secs(2)).await;
        {
            let t = obs.timeline.lock().unwrap();
            assert!(
                t.states
                    .iter()
                    .filter(|s| s.0 >= latched)
                    .all(|s| s.1 && s.2 == ArmMode::EStop),
                "the arm left the e-stop before the reset"
            );
        }
        // The driver's container restarts: the latch is in its volume, and it comes back latched.
        let driver = stack.container("arm-driver");
        docker(&["restart", "-t", "1", &driver]);
        let restarted = Instant::now();
        let back = obs
            .until(Duration::from_secs(30), "the driver back, latched", |t| {
                t.states
                    .iter()
                    .find(|s| s.0 >= restarted)
                    .map(|s| (s.0, s.2))
            })
            .await;
        assert_eq!(back.1, ArmMode::EStop, "a restarted driver starts latched");
        // The operator's reset, on the operator's key: the arm holds and moves not, while the
        // planner keeps commanding, until the operator resumes.
        let mut operator: Publisher<EStopMsg> = Publisher::declare(
            &obs.session,
            obs.keys.operator(&"wam".parse().unwrap()),
            Qos::Safety,
        )
        .await
        .unwrap();
        // A reset on the e-stop key is refused by the router (the operator may engage there, not
        // reset) or by the driver: the arm stays latched.
        estop
            .put(unix_now(), put(EStopAction::Reset))
            .await
            .unwrap();
        let reset = Instant::now();
        operator
            .put(unix_now(), put(EStopAction::Reset))
            .await
            .unwrap();
        obs.until(
            Duration::from_secs(5),
            "reset, waiting for the resume",
            |t| {
                t.states
                    .iter()
                    .find(|s| s.0 >= reset && s.2 == ArmMode::AwaitingResume)
                    .map(|_| ())
            },
        )
        .await;
        tokio::time::sleep(Duration::from_secs(1)).await;
        assert!(
            obs.timeline.lock().unwrap().moving_since(reset).is_none(),
            "the arm moved after the reset, before the resume"
        );
        let resumed = Instant::now();
        operator
            .put(unix_now(), put(EStopAction::Resume))
            .await
            .unwrap();
        let moving = obs
            .until(Duration::from_secs(10), "moving after the resume", |t| {
                t.moving_since(resumed)
            })
            .await;
        eprintln!(
            "trial: e-stop from the host latched in {:.0} ms (first state showing it); the restarted driver reported latched {:.0} ms after `docker restart`; moving {:.0} ms after the resume",
            ms(latched - engaged),
            ms(back.0 - restarted),
            ms(moving - resumed)
        );
        let started = Instant::now();
        obs.until(TRIAL_LIMIT, "the trial's end", |t| t.ended.map(|_| ()))
            .await;
        eprintln!(
            "trial: ended {:.1} s after the e-stop's reset",
            started.elapsed().as_secs_f64()
        );
        obs.check_trial("trial");
        // The ROS 2 bridge (profile ros2) joins the running stack as the `ros2` user: healthy
        // (its own health check, on the bus through the router) and alive to the host.
        let ros2 = Instant::now();
        stack.compose(&["up", "-d", "ros2"]);
        // The five services, the clock, the recorder and the bridge.
        stack.wait_healthy(SERVICES.len() + 3, Duration::from_secs(90));
        let alive = obs.alive().await;
        assert!(alive.contains(&Service::Ros2), "{alive:?}");
        eprintln!(
            "trial: the ros2 profile's bridge healthy and on the bus in {:.1} s",
            ros2.elapsed().as_secs_f64()
        );
    });
}

#[test]
fn killing_intent_holds_the_arm_and_the_trial_completes_after_it_restarts() {
    scenario("kill-intent", false, async |stack, obs| {
        let intent = stack.container("intent");
        obs.fault_and_repair(
            "kill-intent",
            || {
                docker(&["kill", &intent]);
            },
            Duration::from_secs(2),
            || {
                docker(&["start", &intent]);
            },
        )
        .await;
    });
}

#[test]
fn cutting_the_planner_off_lets_the_watchdog_stop_the_arm_and_reconnecting_resumes() {
    scenario("partition", false, async |stack, obs| {
        let planner = stack.container("planner");
        let compute = stack.network("compute");
        obs.fault_and_repair(
            "partition",
            || {
                docker(&["network", "disconnect", &compute, &planner]);
            },
            // Longer than the 2 s lease: both ends give the link up.
            Duration::from_secs(3),
            || {
                docker(&[
                    "network", "connect", "--alias", "planner", &compute, &planner,
                ]);
            },
        )
        .await;
    });
}

#[test]
fn restarting_the_router_reconnects_every_service_and_the_trial_completes() {
    scenario("router", false, async |stack, obs| {
        obs.mid_reach().await;
        let router = stack.container("router");
        let fault = Instant::now();
        docker(&["restart", "-t", "1", &router]);
        let restarted = Instant::now();
        // Every service back on the bus, as the host sees it.
        let limit = Instant::now() + Duration::from_secs(30);
        while obs.alive().await.len() < 4 {
            assert!(
                Instant::now() < limit,
                "services not back: {:?}",
                obs.alive().await
            );
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
        let all_back = Instant::now();
        // While the router was down nothing reached the host, and the arm driver, cut off from the
        // simulation clock, had no time pass: the arm could not move. Its first state after:
        let moving = obs
            .until(
                Duration::from_secs(60),
                "moving after the router restarted",
                |t| t.moving_since(restarted),
            )
            .await;
        let ended = obs
            .until(TRIAL_LIMIT, "the trial's end", |t| t.ended.map(|e| e.0))
            .await;
        let (gap, first_mode) = {
            let t = obs.timeline.lock().unwrap();
            let before = t.states.iter().rev().find(|s| s.0 < fault).map(|s| s.0);
            let after = t.states.iter().find(|s| s.0 > restarted);
            (before.zip(after).map(|(b, a)| a.0 - b), after.map(|a| a.2))
        };
        eprintln!(
            "router: docker restart took {:.0} ms; every service back {:.0} ms after it returned; robot state gap {:.0} ms, then {:?}; moving again after {:.0} ms; trial completed {:.1} s after",
            ms(restarted - fault),
            ms(all_back - restarted),
            gap.map_or(f64::NAN, ms),
            first_mode,
            ms(moving - restarted),
            (ended - restarted).as_secs_f64()
        );
        obs.check_trial("router");
    });
}
