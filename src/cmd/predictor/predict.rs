//! `hrc predict`: run the goal predictor over a recorded hand track.

use anyhow::Context as _;
use hrc_core::predict::{GoalPredictor, PredictorConfig};
use hrc_world::track;
use std::io::{BufWriter, Write as _};
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    scene: crate::cmd::SceneArg,
    /// Hand track: CSV with a `t,x,y,z` header (seconds, metres), or JSON Lines (.jsonl).
    #[arg(long)]
    track: PathBuf,
    /// Rationality β (1/m), overriding the scene's.
    #[arg(long)]
    beta: Option<f64>,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let scene = args.scene.load()?;
    let samples = track::load(&args.track)?;
    let config = PredictorConfig {
        beta: args.beta.unwrap_or(scene.predictor.beta),
        ..scene.predictor.clone()
    };
    let mut predictor =
        GoalPredictor::new(config, scene.goal_positions()).context("invalid predictor settings")?;

    let mut out = BufWriter::new(std::io::stdout().lock());
    write!(out, "t")?;
    for g in &scene.goals {
        write!(out, ",{}", g.name)?;
    }
    writeln!(out)?;
    for s in samples {
        let belief = predictor
            .observe(s.sample)
            .with_context(|| format!("{}:{}: sample rejected", args.track.display(), s.line))?;
        write!(out, "{}", s.sample.t)?;
        for p in belief.probs() {
            write!(out, ",{p:.6}")?;
        }
        writeln!(out)?;
    }
    out.flush()?;
    Ok(())
}
