//! `hrc-arm-driver`: the arm driver service.

use anyhow::Context as _;
use clap::Parser;
use hrc_arm::Driver;
use hrc_arm::backend::{ArmBackend as _, SimWam};
use hrc_arm_driver::latch::LatchFile;
use hrc_arm_driver::{Counters, run};
use hrc_core::Vec3;
use hrc_msgs::{ArmId, Service};
use hrc_node::{CommonArgs, Node};
use hrc_scene::Scene;
use std::path::PathBuf;
use std::sync::Arc;

#[derive(Parser, Debug)]
#[command(
    name = "hrc-arm-driver",
    version,
    about = "hrc arm driver: a simulated WAM, or a ros2_control arm through ROS 2"
)]
struct Args {
    #[command(flatten)]
    common: CommonArgs,
    /// Which arm.
    #[arg(long, default_value = "wam")]
    arm: ArmId,
    /// Scene with the arm (`[robot.arm]`), the driver and its monitor (`[robot.driver]`) and home
    /// (`[robot.task]`); the built-in gift-wrapping cell if absent. The flags below override it.
    #[arg(long)]
    scene: Option<PathBuf>,
    /// Control loop rate, Hz (scene: robot.driver.rate_hz, 500).
    #[arg(long)]
    rate: Option<f64>,
    /// Stop the arm when no fresh command arrived for this long, ms (scene: robot.driver.watchdog, 50 ms).
    #[arg(long)]
    watchdog_ms: Option<f64>,
    /// Where the simulated arm starts, tool position x,y,z in metres (scene: robot.task.home).
    #[arg(long, value_delimiter = ',')]
    home: Option<Vec<f64>>,
    /// Speed and separation monitoring: the speed of a hand toward the arm, m/s
    /// (scene: robot.driver.ssm.human_speed, 0.5).
    #[arg(long)]
    human_speed: Option<f64>,
    /// Speed and separation monitoring: reaction time (tracker, perception, bus), ms
    /// (scene: robot.driver.ssm.reaction_time, 100 ms).
    #[arg(long)]
    reaction_ms: Option<f64>,
    /// No speed and separation monitoring: only where a safety-rated monitor outside this software
    /// does the job.
    #[arg(long)]
    no_ssm: bool,
    /// Follow the cell's simulation clock (hrc/{cell}/clock) instead of wall time.
    #[arg(long, env = "HRC_SIM_CLOCK")]
    sim_clock: bool,
    /// The arm: the simulated WAM, or a ros2_control arm on ROS 2 (through rmw_zenoh, on this
    /// service's own session).
    #[arg(long, value_enum, default_value = "sim")]
    backend: Backend,
    /// ros2: names on the ROS 2 side (`[arm]`: joint states, command topic, joint names, staleness);
    /// the defaults if absent.
    #[arg(long)]
    ros2_config: Option<PathBuf>,
    /// Where the e-stop's latch is kept across restarts (written and synced on every change). The
    /// default is `latch-{cell}-{arm}.json` in the driver's state folder: `$STATE_DIRECTORY`
    /// (systemd's), else `$XDG_STATE_HOME/hrc`, else `~/.local/state/hrc`, else `/var/lib/hrc`. A
    /// relative path is made absolute against the working directory at start, and logged.
    #[arg(long, env = "HRC_LATCH_FILE")]
    latch_file: Option<PathBuf>,
    /// This is the driver's first start here: with no latch file, start holding for the operator's
    /// resume (or released, with --start-resumed) and write one. Without it a missing file starts
    /// latched: a lost file must never pass for a first start. Ignored when the file exists.
    #[arg(long, env = "HRC_FIRST_START")]
    first_start: bool,
    /// Start released rather than waiting for the operator's resume, unless the latch file says the
    /// e-stop is engaged or was reset and not resumed. The simulated arm only: a real arm always
    /// waits for the operator after a start.
    #[arg(long, env = "HRC_START_RESUMED")]
    start_resumed: bool,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum Backend {
    Sim,
    Ros2,
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() -> anyhow::Result<()> {
    hrc_node::log::init();
    let args = Args::parse();
    let scene = match &args.scene {
        Some(p) => Scene::load(p)?,
        None => Scene::default(),
    };
    let mut config = scene.robot.driver.clone();
    if let Some(rate) = args.rate {
        config.rate_hz = rate;
    }
    if let Some(ms) = args.watchdog_ms {
        config.watchdog = ms / 1000.0;
    }
    if let Some(v) = args.human_speed {
        config.ssm.human_speed = v;
    }
    if let Some(ms) = args.reaction_ms {
        config.ssm.reaction_time = ms / 1000.0;
    }
    if args.no_ssm {
        config.ssm.enabled = false;
    }
    config.check().context("the driver's settings")?;
    if !config.ssm.enabled {
        tracing::warn!("speed and separation monitoring is off");
    }
    let home = match args.home.as_deref() {
        None => scene.robot.task.home(),
        Some(&[x, y, z]) => Vec3::new(x, y, z),
        Some(_) => anyhow::bail!("--home takes three numbers, x,y,z"),
    };
    let ros2 = match &args.ros2_config {
        Some(p) => hrc_rmw::Ros2Config::load(p)?,
        None => hrc_rmw::Ros2Config::default(),
    };
    let sim = match args.backend {
        Backend::Sim => Some(
            SimWam::at_home(&scene.robot.arm, home).context("cannot place the simulated arm")?,
        ),
        Backend::Ros2 => None,
    };

    if args.common.health {
        return Ok(hrc_node::session::check_health(&args.common, Service::ArmDriver).await?);
    }
    anyhow::ensure!(
        !(args.start_resumed && args.backend == Backend::Ros2),
        "--start-resumed is for the simulated arm only: a real arm waits for the operator's resume"
    );
    let name = format!("latch-{}-{}.json", args.common.cell, args.arm);
    let path = match args.latch_file.clone() {
        Some(p) => p,
        None => hrc_arm_driver::latch::state_folder().join(name),
    };
    let path = std::path::absolute(&path).with_context(|| {
        format!(
            "cannot make the latch file's path {} absolute",
            path.display()
        )
    })?;
    if let Some(folder) = path.parent() {
        std::fs::create_dir_all(folder)
            .with_context(|| format!("cannot make the latch file's folder {}", folder.display()))?;
    }
    let latch = LatchFile::new(path);
    let (start, said) = latch.starting_latch(args.start_resumed, args.first_start);
    // The file is written once at start, so a driver that cannot keep its latch says so now.
    latch
        .store(&start)
        .context("the e-stop's latch must be kept across restarts (--latch-file)")?;
    if start.is_engaged() {
        tracing::error!(file = %latch.path().display(), "{said}");
    } else {
        tracing::info!(file = %latch.path().display(), "{said}");
    }
    let node = Node::open(&args.common, Service::ArmDriver).await?;
    let counters = Arc::new(Counters::default());
    let clock = node.clock(args.sim_clock).await?;
    let stop = hrc_node::shutdown::signal();
    match sim {
        Some(backend) => {
            let driver = Driver::new(backend, scene.robot.arm.clone(), config).with_latch(start);
            run(&node, &args.arm, driver, clock, counters, Some(latch), stop).await?;
        }
        None => {
            let arm_counters = Arc::new(hrc_arm_driver::ros2::ArmCounters::default());
            let (backend, _link) =
                hrc_arm_driver::ros2::connect(&node.session, &ros2, arm_counters)
                    .await
                    .context("the ROS 2 arm")?;
            tracing::info!(backend = backend.name(), "arm connected");
            let driver = Driver::new(backend, scene.robot.arm.clone(), config).with_latch(start);
            run(&node, &args.arm, driver, clock, counters, Some(latch), stop).await?;
        }
    }
    tracing::info!("arm driver stopped; arm held");
    Ok(())
}
