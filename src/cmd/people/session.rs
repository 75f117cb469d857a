//! `hrc session`: the experimenter's console and the participant's survey page over a study
//! database, running each trial on the cell.
//!
//! **How a trial gets its algorithm.** The session starts a fresh planner (and fresh intent, arm
//! driver and perception) for every trial, with the trial's algorithm, on its embedded cell: the
//! way `hrc run` runs one. A planner never changes algorithm mid-run, and none carries a belief, a
//! commitment or a counter from one participant's trial into the next. No key of the bus can
//! switch a running planner, so the ACL has nothing new to guard.

use anyhow::Context as _;
use hrc_msgs::CellId;
use hrc_scene::Scene;
use hrc_session::db::{Db, Start, Study};
use hrc_session::server::{Cell, Ran, Running, Session};
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use tokio::sync::watch;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The study database (SQLite), created and set up on first use.
    #[arg(long, default_value = "out/session/study.sqlite")]
    db: PathBuf,
    #[command(flatten)]
    scene: crate::cmd::SceneArg,
    /// The questionnaire (TOML) for a new study; the paper's eight items if absent.
    #[arg(long, value_name = "Q.toml")]
    questionnaire: Option<PathBuf>,
    /// A new study's name.
    #[arg(long, default_value = "hrc study")]
    name: String,
    /// Where the console (/) and the survey page (/survey) are served.
    #[arg(long, default_value = "127.0.0.1:8095")]
    listen: SocketAddr,
    /// Also serve the survey page alone here (e.g. 0.0.0.0:8096 for a tablet on the lab's
    /// network): it reaches the questionnaire and nothing else, and the console stays on --listen.
    #[arg(long, value_name = "ADDR")]
    survey_listen: Option<SocketAddr>,
    /// Where recordings go; `recordings/` beside the database if absent.
    #[arg(long, value_name = "DIR")]
    recordings: Option<PathBuf>,
    /// The simulated people's study seed (participant n of the session is the study's n).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Simulated seconds per wall second on the embedded cell.
    #[arg(long, default_value_t = 1.0)]
    speed: f64,
    /// The cell's id on the bus.
    #[arg(long, default_value = "cell1")]
    cell: CellId,
    /// The embedded cell also listens here (e.g. tcp/127.0.0.1:7447), for `hrc data view` and
    /// other clients.
    #[arg(long, value_name = "ENDPOINT")]
    bus_listen: Vec<String>,
    /// Also serve the live view here (`hrc data view` on the cell, as a child process); needs
    /// --bus-listen. The console links to it.
    #[arg(long, value_name = "ADDR", requires = "bus_listen")]
    view: Option<SocketAddr>,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    anyhow::ensure!(
        args.speed > 0.0 && args.speed.is_finite(),
        "--speed must be positive"
    );
    if let Some(dir) = args.db.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    let db = Db::open(&args.db)?;
    // A study keeps its scene and questionnaire: given again they must be the same; absent, the
    // stored ones are used.
    let stored = db.study()?;
    let scene_toml = match (&args.scene.path, &stored) {
        (None, Some(s)) => s.scene_toml.clone(),
        _ => args.scene.load()?.to_toml(),
    };
    let questionnaire_toml = match (&args.questionnaire, &stored) {
        (None, Some(s)) => s.questionnaire_toml.clone(),
        (None, None) => hrc_survey::Questionnaire::paper_toml().to_owned(),
        (Some(p), _) => {
            let text = std::fs::read_to_string(p)
                .with_context(|| format!("cannot read {}", p.display()))?;
            hrc_survey::Questionnaire::from_toml(&text)
                .with_context(|| format!("{}", p.display()))?;
            text
        }
    };
    let study = db.set_up(&Study {
        name: stored
            .as_ref()
            .map_or(args.name.clone(), |s| s.name.clone()),
        scene_name: stored
            .as_ref()
            .map_or_else(|| args.scene.name(), |s| s.scene_name.clone()),
        scene_toml,
        questionnaire_toml,
        design: "every order of the 3 algorithms, one per participant in turn (hrc_core::design)"
            .into(),
    })?;
    let scene = Scene::from_toml(&study.scene_toml, &study.scene_name)
        .with_context(|| format!("{}: the study's scene", args.db.display()))?;
    let recordings = args.recordings.clone().unwrap_or_else(|| {
        args.db
            .parent()
            .unwrap_or(std::path::Path::new("."))
            .join("recordings")
    });
    std::fs::create_dir_all(&recordings)
        .with_context(|| format!("cannot create {}", recordings.display()))?;
    let runtime = crate::cmd::runtime()?;
    runtime.block_on(async move {
        hrc_node::log::init_with_default("warn");
        let stack = hrc_stack::Embedded::open(&args.cell, &args.bus_listen).await?;
        let _view = match args.view {
            Some(addr) => Some(spawn_view(&args.bus_listen[0], &args.cell, addr)?),
            None => None,
        };
        let cell = EmbeddedCell {
            stack: Arc::new(stack),
            scene: Arc::new(scene),
            scene_name: args.scene.name(),
            seed: args.seed,
            speed: args.speed,
        };
        let listener = tokio::net::TcpListener::bind(args.listen)
            .await
            .with_context(|| format!("cannot listen on {}", args.listen))?;
        let at = listener.local_addr()?;
        let survey = match args.survey_listen {
            Some(addr) => Some(
                tokio::net::TcpListener::bind(addr)
                    .await
                    .with_context(|| format!("cannot listen on {addr}"))?,
            ),
            None => None,
        };
        eprintln!(
            "hrc session: study {:?} in {}, the console on http://{at}/ and the survey on http://{at}/survey",
            study.name,
            args.db.display()
        );
        let serving = hrc_session::server::serve(
            listener,
            Session {
                survey,
                db,
                cell: Arc::new(cell),
                recordings,
                view_url: args.view.map(|a| format!("http://{a}/")),
                limits: hrc_view::server::Limits::default(),
            },
        );
        tokio::select! {
            r = serving => r.context("the session's server"),
            () = hrc_node::shutdown::signal() => Ok(()),
        }
    })
}

/// `hrc data view` on the cell's bus, as a child that dies with the session.
fn spawn_view(endpoint: &str, cell: &CellId, addr: SocketAddr) -> anyhow::Result<ChildGuard> {
    let exe = std::env::current_exe().context("finding the hrc binary")?;
    let connect = endpoint.replace("/0.0.0.0:", "/127.0.0.1:");
    let child = std::process::Command::new(exe)
        .args([
            "data",
            "view",
            "--connect",
            &connect,
            "--cell",
            cell.as_str(),
        ])
        .args(["--listen", &addr.to_string()])
        .spawn()
        .context("starting the live view")?;
    Ok(ChildGuard(child))
}

struct ChildGuard(std::process::Child);

impl Drop for ChildGuard {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// The embedded cell: simulated people, and the services as `hrc run` starts them.
struct EmbeddedCell {
    stack: Arc<hrc_stack::Embedded>,
    scene: Arc<Scene>,
    scene_name: String,
    seed: u64,
    speed: f64,
}

impl Cell for EmbeddedCell {
    fn run(&self, start: Start, recording: PathBuf, stop: watch::Receiver<bool>) -> Running {
        let (stack, scene) = (self.stack.clone(), self.scene.clone());
        let (scene_name, seed, speed) = (self.scene_name.clone(), self.seed, self.speed);
        Box::pin(async move {
            let trial = hrc_stack::Trial {
                scene: &scene,
                algorithm: start.algorithm,
                participant: start.number,
                seed,
                speed,
                stop: Some(stop.clone()),
            };
            let end =
                crate::cmd::run::recorded_trial(&stack, &trial, &scene_name, Some(&recording))
                    .await
                    .map_err(|e| format!("{e:#}"))?;
            let tracking = hrc_record::Recording::open(&recording)
                .map(|rec| hrc_record::quality::tracking(&rec, &stack.common.cell))
                .map_err(|e| format!("reading the trial's recording: {e}"))?;
            Ok(Ran {
                completed: end.completed,
                stopped: *stop.borrow(),
                metrics: serde_json::to_value(end.metrics).ok(),
                tracking: serde_json::to_value(tracking).ok(),
            })
        })
    }
}
