//! `hrc sim power`: how often each hypothesis comes out significant over simulated studies of a
//! given size, so that a lab can choose its number of participants.

use anyhow::Context as _;
use hrc_experiment::power::{RatingModel, power, table};
use hrc_experiment::study::{StudyConfig, run_study};

#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    scene: crate::cmd::SceneArg,
    /// Participants per study (a multiple of 6 balances the orders).
    #[arg(long, default_value_t = 24)]
    participants: usize,
    /// Simulated studies, at seeds SEED, SEED+1, …
    #[arg(long, default_value_t = 20)]
    seeds: u64,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Worker threads; results do not depend on it. Default: every core.
    #[arg(long)]
    threads: Option<usize>,
    /// The result as JSON, instead of the table.
    #[arg(long)]
    json: bool,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    anyhow::ensure!(args.participants > 0, "--participants must be at least 1");
    anyhow::ensure!(args.seeds > 0, "--seeds must be at least 1");
    let scene = args.scene.load()?;
    let threads = args
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let end = args
        .seed
        .checked_add(args.seeds)
        .context("--seed plus --seeds overflows")?;
    let mut studies = vec![];
    for seed in args.seed..end {
        let config = StudyConfig {
            participants: args.participants,
            seed,
            threads,
        };
        studies.push(run_study(&scene, &config, |_, _| {})?);
    }
    let p = power(&studies, &RatingModel::default(), args.seed);
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&p)?)?;
    } else {
        out!("{}", table(&p))?;
    }
    Ok(())
}
