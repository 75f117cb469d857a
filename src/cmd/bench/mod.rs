//! `hrc bench`: the project's own benchmarks that need more than one function call.
//!
//! - `hrc bench study`: the study's speed, simulated seconds per wall second, on one thread and on
//!   every core, in the same run (so the speed-up is a ratio of two measurements taken side by side).
//! - `hrc bench latency`: hand sample to arm command through the services, against raw zenoh
//!   relays in the same run ([`hrc_bench::latency`]).
//! - `hrc bench soak`: many people and goals through the secure stack for a bounded time
//!   ([`hrc_bench::soak`]).

use hrc_bench::{latency, soak};

use hrc_experiment::study::run_study;
use std::time::Instant;

#[derive(clap::Subcommand, Debug)]
pub enum Bench {
    /// The study's speed on one thread and on every core.
    Study(StudyArgs),
    /// Hand sample to arm command through the services as processes, against raw zenoh relays.
    Latency(latency::LatencyArgs),
    /// One process of the raw relay chain (started by `hrc bench latency`).
    #[command(hide = true)]
    Relay(latency::RelayArgs),
    /// Many people and goals through the services, with access control, for a bounded time:
    /// dropped samples, latency percentiles, resident memory.
    Soak(soak::Args),
}

#[derive(clap::Args, Debug)]
pub struct StudyArgs {
    #[command(flatten)]
    pick: crate::cmd::StudyPick,
    #[command(flatten)]
    scene: crate::cmd::SceneArg,
    /// Repetitions of each measurement; the best is reported (the least disturbed by other work).
    #[arg(long, default_value_t = 3)]
    repeat: usize,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
}

pub fn run(bench: Bench) -> anyhow::Result<()> {
    match bench {
        Bench::Study(args) => study(args),
        Bench::Latency(args) => latency::latency(args),
        Bench::Relay(args) => latency::relay(args),
        Bench::Soak(args) => soak::run(args),
    }
}

fn study(args: StudyArgs) -> anyhow::Result<()> {
    anyhow::ensure!(args.repeat > 0, "--repeat must be at least 1");
    let scene = args.scene.load()?;
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let measure = |threads: usize| -> anyhow::Result<(f64, f64)> {
        let config = args.pick.config(Some(threads))?;
        let mut best = f64::INFINITY;
        let mut simulated = 0.0;
        for _ in 0..args.repeat {
            let started = Instant::now();
            let result = run_study(&scene, &config, |_, _| {})?;
            best = best.min(started.elapsed().as_secs_f64());
            simulated = result.rows.iter().map(|r| r.sim_time).sum();
        }
        Ok((simulated, best))
    };
    let (simulated, one) = measure(1)?;
    let (_, all) = measure(cores)?;
    let (rate_one, rate_all) = (simulated / one, simulated / all);
    let participants = args.pick.participants;
    if args.json {
        let report = serde_json::json!({
            "participants": participants,
            "simulated_s": simulated,
            "cores": cores,
            "wall_s_one_thread": one,
            "wall_s_all_cores": all,
            "sim_s_per_wall_s_one_thread": rate_one,
            "sim_s_per_wall_s_all_cores": rate_all,
            "speedup": rate_all / rate_one,
        });
        println!("{report}");
    } else {
        println!(
            "study of {participants} participants: {simulated:.0} simulated s (best of {})",
            args.repeat
        );
        println!("  1 thread:   {one:.3} s wall, {rate_one:>8.0} simulated s per wall s");
        println!(
            "  {cores} threads:  {all:.3} s wall, {rate_all:>8.0} simulated s per wall s ({:.2}× one thread)",
            rate_all / rate_one
        );
    }
    Ok(())
}
