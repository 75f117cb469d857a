//! `hrc run`: the whole stack in one process ([`hrc_stack`]) — perception (simulated people), intent,
//! planner and the arm driver (simulated WAM), each its own service on one in-process zenoh session,
//! all following one accelerated simulation clock. One trial per algorithm, live task events, the
//! paper's metrics. `--listen tcp/127.0.0.1:7447` lets outside clients (`hrc belief`, Python) join
//! the same bus.

use anyhow::Context as _;
use hrc_core::metrics::Metric;
use hrc_core::policy::PolicyKind;
use hrc_msgs::CellId;
use hrc_scene::Scene;
use hrc_stack::{Embedded, Trial};
use std::path::{Path, PathBuf};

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
        }
    }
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

async fn run_all(args: Args, scene: Scene) -> anyhow::Result<()> {
    // The terminal shows the trial; the services' own logs only when something is wrong (or RUST_LOG).
    hrc_node::log::init_with_default("warn");
    let stack = Embedded::open(&args.cell, &args.listen).await?;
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
        let trial = Trial {
            scene: &scene,
            algorithm,
            participant: args.participant,
            seed: args.seed,
            speed: args.speed,
            stop: None,
        };
        let file = args.record.as_ref().map(|dir| {
            dir.join(format!(
                "{}-p{}-{}.mcap",
                args.cell,
                args.participant,
                algorithm.name()
            ))
        });
        let end = recorded_trial(&stack, &trial, &args.scene.name(), file.as_deref()).await?;
        println!(
            "  {} in {:.1} s of wall time",
            if end.completed {
                "completed"
            } else {
                "NOT completed before the time limit"
            },
            end.wall_s
        );
        results.push((algorithm, end.metrics));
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

/// One trial on the embedded stack, its task events printed as they come, recorded into `file` if
/// given (the recorder starts before any service and stops after every one: perception steps once
/// as it starts).
pub(crate) async fn recorded_trial(
    stack: &Embedded,
    trial: &Trial<'_>,
    scene_name: &str,
    file: Option<&Path>,
) -> anyhow::Result<hrc_stack::Ended> {
    let recorder = match file {
        Some(path) => Some(start_recorder(stack, trial, scene_name, path).await?),
        None => None,
    };
    let end = hrc_stack::trial(stack, trial, |stamp, event| {
        println!("  {stamp:7.2} s  {}", hrc_stack::describe(event));
    })
    .await?;
    if let Some(recorder) = recorder {
        let report = recorder.stop().await?;
        println!(
            "  recorded {} samples into {}",
            report.counts.total(),
            report.path.display()
        );
    }
    Ok(end)
}

/// A recorder of this trial on the stack's own session.
async fn start_recorder(
    stack: &Embedded,
    trial: &Trial<'_>,
    scene_name: &str,
    path: &Path,
) -> anyhow::Result<hrc_recorder::Recorder> {
    let cell = &stack.common.cell;
    let mut meta = hrc_record::Meta::new(cell.clone(), "hrc run", hrc_recorder::now_ns());
    meta.algorithm = Some(trial.algorithm.name().to_owned());
    meta.participant = Some(trial.participant);
    meta.seed = Some(trial.seed);
    meta.scene = Some(hrc_record::SceneFile {
        name: scene_name.to_owned(),
        text: trial.scene.to_toml(),
    });
    meta.extra.insert("speed".into(), trial.speed.to_string());
    let queue = hrc_recorder::QUEUE;
    hrc_recorder::Recorder::start(&stack.session, cell, vec![], path, &meta, queue).await
}
