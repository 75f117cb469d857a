//! `hrc record`: everything of one cell on the bus, and its liveliness, into an MCAP file, as a
//! client of the cell's router: [`hrc_recorder`], with the file's name and metadata from the flags.

use hrc_msgs::Keys;
use hrc_record::{Meta, SceneFile};
use hrc_recorder::{QUEUE, now_ns, parse_filters};
use std::path::PathBuf;
use std::time::Duration;

#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    bus: crate::cmd::ClientArgs,
    /// The file to write, or a directory to write `hrc-<cell>-<UTC time>.mcap` into; that name
    /// in the working directory if absent.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Stop after this many seconds (otherwise at Ctrl-C or SIGTERM).
    #[arg(long)]
    seconds: Option<f64>,
    /// Record only keys matching these key expressions (e.g. 'hrc/cell1/human/**'); all of the
    /// cell's if absent.
    #[arg(long, num_args = 1..)]
    keys: Vec<String>,
    /// The scene the cell runs, attached to the recording (what `hrc analyze` scores with).
    #[arg(long)]
    scene: Option<PathBuf>,
    /// What the run is, for the recording's metadata.
    #[arg(long)]
    algorithm: Option<String>,
    #[arg(long)]
    participant: Option<usize>,
    #[arg(long)]
    seed: Option<u64>,
    /// Samples held for the writer before the recorder drops (and counts) what does not fit.
    #[arg(long, default_value_t = QUEUE)]
    queue: usize,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let runtime = crate::cmd::runtime()?;
    runtime.block_on(record(args))
}

async fn record(args: Args) -> anyhow::Result<()> {
    hrc_node::log::init_with_default("warn");
    if let Some(s) = args.seconds {
        anyhow::ensure!(s > 0.0 && s.is_finite(), "--seconds must be positive");
    }
    let cell = args.bus.cell.clone();
    let start = now_ns();
    let stamp: String = hrc_record::rfc3339(start)
        .chars()
        .filter(|c| c.is_ascii_alphanumeric())
        .take(15)
        .collect();
    let name = format!("hrc-{cell}-{stamp}.mcap");
    let out = match &args.out {
        Some(dir) if dir.is_dir() => dir.join(name),
        Some(file) => file.clone(),
        None => PathBuf::from(name),
    };
    let mut meta = Meta::new(cell.clone(), "hrc record", start);
    meta.algorithm.clone_from(&args.algorithm);
    meta.participant = args.participant;
    meta.seed = args.seed;
    if let Some(path) = &args.scene {
        let scene = hrc_scene::Scene::load(path)?;
        meta.scene = Some(SceneFile {
            name: path.display().to_string(),
            text: scene.to_toml(),
        });
    }
    let filters = parse_filters(&args.keys)?;
    anyhow::ensure!(args.queue > 0, "--queue must be at least 1");
    let session = crate::cmd::bus_client(&args.bus, None).await?;
    let ready = || {
        eprintln!(
            "hrc record: {} into {} ({}; Ctrl-C to stop)",
            Keys::new(&cell).all(),
            out.display(),
            args.seconds
                .map_or("until stopped".to_owned(), |s| format!("for {s} s"))
        );
    };
    let stop = async {
        let until = async {
            match args.seconds {
                Some(s) => tokio::time::sleep(Duration::from_secs_f64(s)).await,
                None => std::future::pending().await,
            }
        };
        tokio::select! {
            () = until => {}
            () = hrc_node::shutdown::signal() => {}
        }
    };
    let report = hrc_recorder::run(
        &session, &cell, filters, &out, &meta, args.queue, ready, stop,
    )
    .await?;
    println!("{report}");
    let _ = session.close().await;
    Ok(())
}
