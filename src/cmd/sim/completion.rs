//! `hrc completion`: the completion detector (a dwell at a box, then a departure, is a tie) against
//! the simulated people, whose ties are known: precision, recall and delay, for the scene's
//! `[completion]` settings at several dwell times.

use crate::cmd::load_scene;
use hrc_core::completion::CompletionConfig;
use hrc_experiment::completion::{Score, score_study};
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    pick: crate::cmd::StudyPick,
    /// Scene file (TOML); the built-in gift-wrapping cell if absent. Its `[completion]` gives the
    /// radius and departure distance.
    #[arg(long)]
    scene: Option<PathBuf>,
    /// The dwell times to score, s (the scene's is marked).
    #[arg(long, value_delimiter = ',', default_values_t = [0.5, 5.0, 20.0])]
    dwell: Vec<f64>,
    /// One JSON object per dwell instead of the table.
    #[arg(long)]
    json: bool,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    anyhow::ensure!(
        args.pick.participants > 0,
        "--participants must be at least 1"
    );
    let scene = load_scene(args.scene.as_deref())?;
    let base = CompletionConfig {
        enabled: true,
        ..scene.completion.clone()
    };
    if !args.json {
        outln!(
            "| dwell, s | ties | detected | precision | recall | false alarms | missed (cut off) | recall of ties seen ending | delay p50, s | delay p95, s | delay max, s |"
        )?;
        outln!("|---|---|---|---|---|---|---|---|---|---|---|")?;
    }
    for &dwell in &args.dwell {
        let config = CompletionConfig {
            dwell,
            ..base.clone()
        };
        config.check().map_err(anyhow::Error::msg)?;
        let s = score_study(&scene, &config, args.pick.participants, args.pick.seed)?;
        let [p50, p95, max] = delays(&s);
        if args.json {
            outln!(
                "{}",
                serde_json::json!({
                    "dwell": dwell, "radius": config.radius, "depart": config.depart,
                    "trials": s.trials, "ties": s.ties, "detected": s.detected,
                    "correct": s.correct, "false_alarms": s.false_alarms, "missed": s.missed,
                    "cut_off": s.cut_off, "recall_observable": s.recall_observable(),
                    "precision": s.precision(), "recall": s.recall(),
                    "delay_p50": p50, "delay_p95": p95, "delay_max": max,
                })
            )?;
        } else {
            let mark = if dwell == scene.completion.dwell {
                " (scene)"
            } else {
                ""
            };
            outln!(
                "| {dwell}{mark} | {} | {} | {:.3} | {:.3} | {} | {} ({}) | {:.3} | {p50:.2} | {p95:.2} | {max:.2} |",
                s.ties,
                s.detected,
                s.precision(),
                s.recall(),
                s.false_alarms,
                s.missed,
                s.cut_off,
                s.recall_observable()
            )?;
        }
    }
    Ok(())
}

fn delays(s: &Score) -> [f64; 3] {
    let mut d = s.delays.clone();
    d.sort_by(f64::total_cmp);
    [0.5, 0.95, 1.0].map(|q| hrc_harness::percentile(&d, q))
}
