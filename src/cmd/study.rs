//! `hrc study`: the paper's study on the simulated cell, with its table, files and figures.

use super::{load_scene, write_file};
use anyhow::Context as _;
use hrc_sim::study::{SeedSpread, StudyConfig, run_study};
use std::io::{IsTerminal as _, Write as _};
use std::path::PathBuf;
use std::time::Instant;

#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    pick: super::StudyPick,
    /// Scene file (TOML); the built-in gift-wrapping cell if absent.
    #[arg(long)]
    scene: Option<PathBuf>,
    /// Where summary.json, stats.json, trials.csv and the figures go.
    #[arg(long, default_value = "out/study")]
    out: PathBuf,
    /// Worker threads; results do not depend on it. Default: every core.
    #[arg(long)]
    threads: Option<usize>,
    /// Speed and separation monitoring off in the arm driver, for every algorithm (an ablation).
    #[arg(long)]
    no_ssm: bool,
    /// Repeat the study over this many seeds (SEED, SEED+1, …) and report the spread of each
    /// mean across them (seeds.json); the table and files are the first seed's.
    #[arg(long, default_value_t = 1)]
    seeds: u64,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    anyhow::ensure!(args.seeds > 0, "--seeds must be at least 1");
    let mut scene = load_scene(args.scene.as_deref())?;
    if args.no_ssm {
        scene.robot.driver.ssm.enabled = false;
    }
    let config = args.pick.config(args.threads)?;
    let threads = config.threads;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;

    eprintln!(
        "hrc study: {} participants × 3 algorithms, seed {}, {} threads, speed and separation monitoring {}",
        config.participants,
        config.seed,
        threads,
        if scene.robot.driver.ssm.enabled {
            "on"
        } else {
            "off"
        }
    );
    let tty = std::io::stderr().is_terminal();
    let started = Instant::now();
    let result = run_study(&scene, &config, |done, total| {
        let mut err = std::io::stderr().lock();
        if tty {
            let _ = write!(err, "\r  participants done: {done}/{total}");
            if done == total {
                let _ = writeln!(err);
            }
        } else if done == total || done % (total / 4).max(1) == 0 {
            let _ = writeln!(err, "  participants done: {done}/{total}");
        }
    })?;
    let wall = started.elapsed().as_secs_f64();
    let simulated: f64 = result.rows.iter().map(|r| r.sim_time).sum();

    print!("{}", result.table());
    println!(
        "Simulated {simulated:.0} s in {wall:.2} s of wall time on {threads} threads ({:.0} simulated s per wall s).",
        simulated / wall
    );

    let summary = serde_json::to_string_pretty(&result.summary())? + "\n";
    let stats = serde_json::to_string_pretty(&result.analysis())? + "\n";
    let mut written = vec![
        write_file(&args.out, "summary.json", &summary)?,
        write_file(&args.out, "stats.json", &stats)?,
        write_file(&args.out, "trials.csv", &result.trials_csv())?,
    ];
    for (name, svg) in result.figures() {
        written.push(write_file(&args.out, name, &svg)?);
    }
    if args.seeds > 1 {
        let mut results = vec![result];
        let end = config.seed.checked_add(args.seeds).ok_or_else(|| {
            anyhow::anyhow!(
                "--seed {} plus --seeds {} overflows",
                config.seed,
                args.seeds
            )
        })?;
        for seed in config.seed + 1..end {
            eprintln!("  seed {seed}");
            let config = StudyConfig {
                seed,
                ..config.clone()
            };
            results.push(run_study(&scene, &config, |_, _| {})?);
        }
        let spread = SeedSpread::of(&results);
        print!("{}", spread.table());
        let json = serde_json::to_string_pretty(&spread)? + "\n";
        written.push(write_file(&args.out, "seeds.json", &json)?);
    }
    let names: Vec<String> = written.iter().map(|p| p.display().to_string()).collect();
    println!("Wrote {}.", names.join(", "));
    Ok(())
}
