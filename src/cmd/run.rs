//! `hrc run`: the whole stack in one process — perception (simulated people), intent, planner and the
//! arm driver (simulated WAM), each its own service on one in-process zenoh session, all following one
//! accelerated simulation clock. One trial per algorithm, live task events, the paper's metrics.
//! `--listen tcp/127.0.0.1:7447` lets outside clients (`hrc belief`, Python) join the same bus.

use anyhow::Context as _;
use hrc_arm::Driver;
use hrc_arm::backend::SimWam;
use hrc_core::metrics::{Metric, TrialMetrics};
use hrc_core::policy::PolicyKind;
use hrc_msgs::msg::{TaskEvent, TaskEventMsg};
use hrc_msgs::{ArmId, CellId, Keys, Service};
use hrc_node::clock::ClockSource;
use hrc_node::session::zenoh_config;
use hrc_node::wire::decode;
use hrc_node::{Clock, CommonArgs, Node, Rejects};
use hrc_scene::Scene;
use hrc_world::source::SimPeople;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

#[derive(clap::Args, Clone, Debug)]
pub struct Args {
    /// One algorithm (hindsight, predict_then_act, control); all three if absent.
    #[arg(long)]
    algorithm: Option<PolicyKind>,
    /// Which simulated participant of the study (1-based), and the study's seed.
    #[arg(long, default_value_t = 1)]
    participant: usize,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    #[command(flatten)]
    scene: crate::cmd::SceneArg,
    /// Simulated seconds per wall second.
    #[arg(long, default_value_t = 10.0)]
    speed: f64,
    /// The cell's id on the bus.
    #[arg(long, default_value = "cell1")]
    cell: CellId,
    /// Also listen on these endpoints so outside clients can join, e.g. tcp/127.0.0.1:7447.
    #[arg(long)]
    listen: Vec<String>,
    /// Run the arm driver without speed and separation monitoring (to see what it changes).
    #[arg(long)]
    no_ssm: bool,
    /// Record each trial into this directory (`<cell>-p<participant>-<algorithm>.mcap`), as
    /// `hrc record` would from outside.
    #[arg(long, value_name = "DIR")]
    record: Option<PathBuf>,
    /// The session's: record into this file rather than one named in `record`.
    #[arg(skip)]
    pub(crate) record_file: Option<PathBuf>,
    /// The session's: end the trial early when this turns true (the experimenter's stop).
    #[arg(skip)]
    pub(crate) stop: Option<tokio::sync::watch::Receiver<bool>>,
}

impl Default for Args {
    fn default() -> Self {
        Self {
            algorithm: None,
            participant: 1,
            seed: 1,
            scene: super::SceneArg::default(),
            speed: 10.0,
            cell: "cell1".parse().expect("valid id"),
            listen: vec![],
            no_ssm: false,
            record: None,
            record_file: None,
            stop: None,
        }
    }
}

impl Args {
    /// One trial of the session's: participant `number` of the simulated study at `seed`, recorded
    /// into `file`, ended early by `stop`.
    pub(crate) fn session_trial(
        base: &SessionCell,
        number: usize,
        file: PathBuf,
        stop: tokio::sync::watch::Receiver<bool>,
    ) -> Self {
        Self {
            participant: number,
            seed: base.seed,
            scene: base.scene.clone(),
            speed: base.speed,
            cell: base.cell.clone(),
            record_file: Some(file),
            stop: Some(stop),
            ..Self::default()
        }
    }
}

/// What every trial of a session on the embedded cell shares.
#[derive(Clone, Debug)]
pub(crate) struct SessionCell {
    pub seed: u64,
    pub scene: crate::cmd::SceneArg,
    pub speed: f64,
    pub cell: CellId,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    anyhow::ensure!(args.participant > 0, "--participant is 1-based");
    anyhow::ensure!(
        args.speed > 0.0 && args.speed.is_finite(),
        "--speed must be positive"
    );
    let mut scene = args.scene.load()?;
    scene.robot.driver.ssm.enabled &= !args.no_ssm;
    if let Some(dir) = &args.record {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    let runtime = super::runtime()?;
    runtime.block_on(run_all(args, scene))
}

/// The embedded stack's one zenoh session for `cell`, also listening on `listen` if any (for
/// outside clients), and the services' arguments on it: for `hrc run` and `hrc people session`.
pub(crate) async fn embedded_bus(
    cell: &CellId,
    listen: &[String],
) -> anyhow::Result<(zenoh::Session, CommonArgs)> {
    let mut common = CommonArgs::local(cell.clone());
    if !listen.is_empty() {
        common.listen = listen.to_vec();
        common.cfg.clear();
    }
    let session = zenoh::open(zenoh_config(&common)?)
        .await
        .map_err(|e| anyhow::anyhow!("cannot open the zenoh session: {e}"))?;
    Ok((session, common))
}

async fn run_all(args: Args, scene: Scene) -> anyhow::Result<()> {
    // The terminal shows the trial; the services' own logs only when something is wrong (or RUST_LOG).
    hrc_node::log::init_with_default("warn");
    let (session, common) = embedded_bus(&args.cell, &args.listen).await?;
    let algorithms = args.algorithm.map_or(PolicyKind::ALL.to_vec(), |a| vec![a]);
    println!(
        "hrc run: perception, intent, planner and arm driver on one zenoh session, cell {}, participant {} (seed {}), {}× real time{}",
        args.cell,
        args.participant,
        args.seed,
        args.speed,
        if args.listen.is_empty() {
            String::new()
        } else {
            format!(", listening on {}", args.listen.join(", "))
        }
    );
    let mut results = vec![];
    for algorithm in algorithms {
        println!("\n{algorithm}:");
        let (metrics, completed, wall) = trial(&session, &common, &scene, &args, algorithm).await?;
        println!(
            "  {} in {wall:.1} s of wall time",
            if completed {
                "completed"
            } else {
                "NOT completed before the time limit"
            }
        );
        results.push((algorithm, metrics));
    }
    println!(
        "\n{:<20} {}",
        "metric",
        results
            .iter()
            .map(|(a, _)| format!("{:>17}", a.name()))
            .collect::<String>()
    );
    for name in Metric::ALL {
        println!(
            "{name:<20} {}",
            results
                .iter()
                .map(|(_, m)| format!("{:>17.3}", m.get(name)))
                .collect::<String>()
        );
    }
    Ok(())
}

/// One trial: fresh services on the shared session, a fresh clock from 0.
pub(crate) async fn trial(
    session: &zenoh::Session,
    common: &CommonArgs,
    scene: &Scene,
    args: &Args,
    algorithm: PolicyKind,
) -> anyhow::Result<(TrialMetrics, bool, f64)> {
    let keys = Keys::new(&common.cell);
    let arm: ArmId = "wam".parse()?;
    let (stop_tx, stop_rx) = tokio::sync::watch::channel(false);
    let stopped = |mut rx: tokio::sync::watch::Receiver<bool>| async move {
        let _ = rx.wait_for(|s| *s).await;
    };
    // Before any service: perception steps once as it starts.
    let recorder = match (&args.record_file, &args.record) {
        (Some(file), _) => Some(start_recorder(session, scene, args, algorithm, file).await?),
        (None, Some(dir)) => {
            let file = dir.join(format!(
                "{}-p{}-{}.mcap",
                args.cell,
                args.participant,
                algorithm.name()
            ));
            Some(start_recorder(session, scene, args, algorithm, &file).await?)
        }
        (None, None) => None,
    };
    let clock_rejects = Arc::new(Rejects::new("clock tick"));
    let follow = || Clock::follow(session, &keys, clock_rejects.clone());

    // The arm driver.
    let backend = SimWam::at_home(&scene.robot.arm, scene.robot.task.home())
        .context("placing the simulated arm")?;
    let driver = Driver::new(backend, scene.robot.arm.clone(), scene.robot.driver.clone());
    let node = Node::on(session.clone(), common, Service::ArmDriver).await?;
    let (a, clock, stop) = (arm.clone(), follow().await?, stopped(stop_rx.clone()));
    let driver_task = tokio::spawn(async move {
        hrc_arm_driver::run(
            &node,
            &a,
            driver,
            clock,
            Arc::new(hrc_arm_driver::Counters::default()),
            None,
            stop,
        )
        .await
    });

    // Intent.
    let intent = hrc_cell::intent(scene, 60.0)?;
    let node = Node::on(session.clone(), common, Service::Intent).await?;
    let (clock, stop) = (follow().await?, stopped(stop_rx.clone()));
    let intent_task = tokio::spawn(async move {
        hrc_intent::run(
            &node,
            intent,
            clock,
            Arc::new(hrc_intent::Counters::default()),
            stop,
        )
        .await
    });

    // The planner.
    let planner = hrc_cell::planner(scene, algorithm, args.seed)?;
    let node = Node::on(session.clone(), common, Service::Planner).await?;
    let (a, clock, stop) = (arm.clone(), follow().await?, stopped(stop_rx.clone()));
    let planner_task = tokio::spawn(async move {
        hrc_planner::run(
            &node,
            &a,
            planner,
            clock,
            Arc::new(hrc_planner::Counters::default()),
            stop,
        )
        .await
    });

    // Perception steps once as it starts: everything that hears hands must be ready (its token
    // comes after its subscriptions), or intent may miss the trial's first sample and believe from
    // the second one on.
    await_services(
        session,
        &keys,
        &[Service::ArmDriver, Service::Intent, Service::Planner],
    )
    .await?;

    // Perception: the simulated people.
    let people = SimPeople::new(scene, args.seed, args.participant - 1)?;
    let node = Node::on(session.clone(), common, Service::Perception).await?;
    let (a, clock, stop, rate) = (
        arm.clone(),
        follow().await?,
        stopped(stop_rx.clone()),
        1.0 / scene.sim.dt,
    );
    let perception_task = tokio::spawn(async move {
        hrc_perception::run_sim(
            &node,
            &a,
            people,
            rate,
            true,
            clock,
            Arc::new(hrc_perception::Counters::default()),
            stop,
        )
        .await
    });

    // Wait until every service is up, then start the clock.
    await_services(session, &keys, &Service::ALL).await?;
    let events = session
        .declare_subscriber(keys.task_events())
        .await
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let now = follow().await?;
    let source = ClockSource::new(session, &keys, args.speed, Duration::from_millis(1)).await?;
    let clock_task = tokio::spawn(source.run(stopped(stop_rx.clone())));
    let started = Instant::now();

    let goals = scene.goals.len();
    let (mut tied, mut robot_done) = (0, false);
    let limit = scene.sim.max_trial_time;
    let stop_asked = || args.stop.as_ref().is_some_and(|s| *s.borrow());
    while !(robot_done && tied >= goals) && now.now() < limit && !stop_asked() {
        let Ok(sample) =
            tokio::time::timeout(Duration::from_millis(200), events.recv_async()).await
        else {
            continue;
        };
        let Ok(sample) = sample else { break };
        let Ok(env) = decode::<TaskEventMsg>(&sample) else {
            continue;
        };
        let line = match &env.body.event {
            TaskEvent::Committed { goal } => format!("robot heads for {goal}"),
            TaskEvent::StampStarted { goal } => format!("robot stamps {goal}"),
            TaskEvent::Stamped { goal } => format!("{goal} stamped"),
            TaskEvent::Abandoned { goal } => format!("robot gives {goal} up for now"),
            TaskEvent::RobotDone => {
                robot_done = true;
                "robot done".to_owned()
            }
            TaskEvent::Tied { human, goal } => {
                tied += 1;
                format!("{human} tied {goal}")
            }
            TaskEvent::TrialStarted { algorithm } => format!("trial started ({algorithm})"),
            TaskEvent::TrialEnded { completed } => format!(
                "trial ended{}",
                if *completed { "" } else { " (incomplete)" }
            ),
        };
        println!("  {:7.2} s  {line}", env.stamp);
    }
    let wall = started.elapsed().as_secs_f64();
    stop_tx.send(true)?;
    let people = perception_task.await??;
    planner_task.await??;
    intent_task.await??;
    driver_task.await??;
    clock_task.await??;
    if let Some(recorder) = recorder {
        let report = recorder.stop().await?;
        println!(
            "  recorded {} samples into {}",
            report.counts.total(),
            report.path.display()
        );
    }
    // As of perception's last step: what a recording of the trial scores to.
    Ok((
        people.metrics_at_last_step(),
        robot_done && tied >= goals,
        wall,
    ))
}

/// Wait until each of `services` is up: its liveliness token answers, which it declares once its
/// subscriptions are.
async fn await_services(
    session: &zenoh::Session,
    keys: &Keys,
    services: &[Service],
) -> anyhow::Result<()> {
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        let up =
            hrc_node::session::alive_services(session, keys, Duration::from_millis(500)).await?;
        if services.iter().all(|s| up.contains(s)) {
            return Ok(());
        }
        anyhow::ensure!(
            Instant::now() < deadline,
            "services did not come up: only {up:?}"
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

/// A recorder of this trial on the stack's own session.
async fn start_recorder(
    session: &zenoh::Session,
    scene: &Scene,
    args: &Args,
    algorithm: PolicyKind,
    path: &std::path::Path,
) -> anyhow::Result<super::data::record::LiveRecorder> {
    let mut meta =
        hrc_record::Meta::new(args.cell.clone(), "hrc run", super::data::record::now_ns());
    meta.algorithm = Some(algorithm.name().to_owned());
    meta.participant = Some(args.participant);
    meta.seed = Some(args.seed);
    meta.scene = Some(hrc_record::SceneFile {
        name: args.scene.name(),
        text: scene.to_toml(),
    });
    meta.extra.insert("speed".into(), args.speed.to_string());
    let queue = super::data::record::QUEUE;
    super::data::record::LiveRecorder::start(session, &args.cell, vec![], path, &meta, queue).await
}
