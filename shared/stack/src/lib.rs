//! # hrc-stack: the whole cell in one process
//!
//! Perception (the simulated people), intent, the planner and the arm driver (the simulated WAM),
//! each its own service with its own [`Node`] on one zenoh session, all following one accelerated
//! simulation clock: the services' own `run()`s, as their binaries start them. `hrc run` runs one
//! trial per algorithm on it, `hrc people session` one per participant's trial, and tests and
//! benches what they need. Outside clients (`hrc belief`, a recorder, Python) join the same bus
//! when it listens.

use anyhow::Context as _;
use hrc_arm::Driver;
use hrc_arm::backend::SimWam;
use hrc_core::metrics::TrialMetrics;
use hrc_core::policy::PolicyKind;
use hrc_msgs::msg::{TaskEvent, TaskEventMsg};
use hrc_msgs::{ArmId, CellId, Keys, Service};
use hrc_node::clock::ClockSource;
use hrc_node::session::zenoh_config;
use hrc_node::wire::decode;
use hrc_node::{Clock, CommonArgs, Node, Rejects};
use hrc_scene::Scene;
use hrc_world::source::SimPeople;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// The embedded stack's one zenoh session, and the services' arguments on it.
pub struct Embedded {
    pub session: zenoh::Session,
    pub common: CommonArgs,
}

impl Embedded {
    /// One session for `cell`, also listening on `listen` if any (for outside clients).
    pub async fn open(cell: &CellId, listen: &[String]) -> anyhow::Result<Self> {
        let mut common = CommonArgs::local(cell.clone());
        if !listen.is_empty() {
            common.listen = listen.to_vec();
            common.cfg.clear();
        }
        let session = zenoh::open(zenoh_config(&common)?)
            .await
            .map_err(|e| anyhow::anyhow!("cannot open the zenoh session: {e}"))?;
        Ok(Self { session, common })
    }

    pub fn keys(&self) -> Keys {
        Keys::new(&self.common.cell)
    }
}

/// One trial on the embedded stack.
#[derive(Clone, Debug)]
pub struct Trial<'a> {
    pub scene: &'a Scene,
    pub algorithm: PolicyKind,
    /// Which simulated participant of the study (1-based), and the study's seed.
    pub participant: usize,
    pub seed: u64,
    /// Simulated seconds per wall second.
    pub speed: f64,
    /// Ends the trial early when it turns true (an experimenter's stop).
    pub stop: Option<tokio::sync::watch::Receiver<bool>>,
}

/// How a trial ended.
#[derive(Clone, Debug)]
pub struct Ended {
    /// As of perception's last step: what a recording of the trial scores to.
    pub metrics: TrialMetrics,
    /// Every box stamped and tied before the time limit.
    pub completed: bool,
    /// Wall seconds from the clock's start to the end.
    pub wall_s: f64,
}

/// What a task event says, for people: `robot heads for box1`, `h1 tied box2`.
pub fn describe(event: &TaskEvent) -> String {
    match event {
        TaskEvent::Committed { goal } => format!("robot heads for {goal}"),
        TaskEvent::StampStarted { goal } => format!("robot stamps {goal}"),
        TaskEvent::Stamped { goal } => format!("{goal} stamped"),
        TaskEvent::Abandoned { goal } => format!("robot gives {goal} up for now"),
        TaskEvent::RobotDone => "robot done".to_owned(),
        TaskEvent::Tied { human, goal } => format!("{human} tied {goal}"),
        TaskEvent::TrialStarted { algorithm } => format!("trial started ({algorithm})"),
        TaskEvent::TrialEnded { completed } => format!(
            "trial ended{}",
            if *completed { "" } else { " (incomplete)" }
        ),
    }
}

/// One trial: fresh services on the shared session, a fresh clock from 0, until every box is
/// stamped and tied, the scene's time limit, or the stop. Each task event goes to `on_event` with
/// its stamp as it comes. A recorder that should see the whole trial starts before this and stops
/// after it: perception steps once as it starts.
pub async fn trial(
    stack: &Embedded,
    t: &Trial<'_>,
    mut on_event: impl FnMut(f64, &TaskEvent),
) -> anyhow::Result<Ended> {
    anyhow::ensure!(t.participant > 0, "the participant is 1-based");
    anyhow::ensure!(
        t.speed > 0.0 && t.speed.is_finite(),
        "the speed must be positive"
    );
    let (session, common, scene) = (&stack.session, &stack.common, t.scene);
    let keys = stack.keys();
    let arm: ArmId = "wam".parse()?;
    let (stop_tx, stop_rx) = tokio::sync::watch::channel(false);
    let stopped = |mut rx: tokio::sync::watch::Receiver<bool>| async move {
        let _ = rx.wait_for(|s| *s).await;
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
    let planner = hrc_cell::planner(scene, t.algorithm, t.seed)?;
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
    let people = SimPeople::new(scene, t.seed, t.participant - 1)?;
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
    let source = ClockSource::new(session, &keys, t.speed, Duration::from_millis(1)).await?;
    let clock_task = tokio::spawn(source.run(stopped(stop_rx.clone())));
    let started = Instant::now();

    let goals = scene.goals.len();
    let (mut tied, mut robot_done) = (0, false);
    let limit = scene.sim.max_trial_time;
    let stop_asked = || t.stop.as_ref().is_some_and(|s| *s.borrow());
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
        match &env.body.event {
            TaskEvent::RobotDone => robot_done = true,
            TaskEvent::Tied { .. } => tied += 1,
            _ => {}
        }
        on_event(env.stamp, &env.body.event);
    }
    let wall_s = started.elapsed().as_secs_f64();
    stop_tx.send(true)?;
    let people = perception_task.await??;
    planner_task.await??;
    intent_task.await??;
    driver_task.await??;
    clock_task.await??;
    Ok(Ended {
        metrics: people.metrics_at_last_step(),
        completed: robot_done && tied >= goals,
        wall_s,
    })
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
