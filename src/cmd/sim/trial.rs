//! `hrc trial`: one trial of the study (the same participant, position and seed as in `hrc study`),
//! its task events and metrics, and optionally a per-tick trace.

use anyhow::Context as _;
use hrc_core::metrics::Metric;
use hrc_core::policy::PolicyKind;
use hrc_experiment::trial::run_trial_traced;
use hrc_world::cast::trial_setup;
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// hindsight, predict_then_act or control.
    #[arg(long, default_value = "hindsight")]
    algorithm: PolicyKind,
    /// Which simulated participant of the study (1-based).
    #[arg(long, default_value_t = 1)]
    participant: usize,
    /// The study's seed (the same participant as in `hrc study --seed`).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    #[command(flatten)]
    scene: crate::cmd::SceneArg,
    /// Write a CSV trace, one row per control tick: t, tool x/y/z, each hand's x/y/z, each belief, phase.
    #[arg(long)]
    trace: Option<PathBuf>,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    anyhow::ensure!(args.participant > 0, "--participant is 1-based");
    let scene = args.scene.load()?;
    let setup = trial_setup(&scene, args.seed, args.participant - 1, args.algorithm);

    let mut trace = String::new();
    if args.trace.is_some() {
        trace.push_str("t,tool_x,tool_y,tool_z");
        for h in 0..setup.participants.len() {
            let _ = write!(trace, ",hand{h}_x,hand{h}_y,hand{h}_z");
            for g in &scene.goals {
                let _ = write!(trace, ",p{h}_{}", g.name);
            }
        }
        trace.push_str(",phase,mode,arm_distance\n");
    }
    let outcome = run_trial_traced(&scene, &setup, |tick| {
        if args.trace.is_none() {
            return;
        }
        let _ = write!(
            trace,
            "{:.2},{:.5},{:.5},{:.5}",
            tick.t, tick.tool.x, tick.tool.y, tick.tool.z
        );
        for (hand, belief) in tick.hands.iter().zip(tick.beliefs) {
            let _ = write!(trace, ",{:.5},{:.5},{:.5}", hand.x, hand.y, hand.z);
            for p in belief.probs() {
                let _ = write!(trace, ",{p:.6}");
            }
        }
        let _ = writeln!(
            trace,
            ",{:?},{:?},{:.5}",
            tick.phase, tick.mode, tick.arm_distance
        );
    })?;

    let mut out = std::io::stdout().lock();
    writeln!(
        out,
        "{} with participant {} (seed {}):",
        args.algorithm, args.participant, args.seed
    )?;
    for e in &outcome.events {
        writeln!(out, "  {:7.2} s  {}", e.t, serde_json::to_string(&e.event)?)?;
    }
    writeln!(
        out,
        "{}",
        if outcome.completed {
            "completed"
        } else {
            "NOT completed before the time limit"
        }
    )?;
    for (name, v) in Metric::ALL.iter().zip(outcome.metrics.into_array()) {
        writeln!(out, "  {name:<20} {v:.3}")?;
    }
    if let Some(path) = &args.trace {
        std::fs::write(path, trace).with_context(|| format!("cannot write {}", path.display()))?;
        writeln!(out, "Wrote {}.", path.display())?;
    }
    Ok(())
}
