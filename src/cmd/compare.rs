//! `hrc ablation` and `hrc compare`: whole studies side by side, as markdown tables.

use super::load_scene;
use hrc_sim::compare::{Variant, ablation, compare, markdown};
use std::path::PathBuf;

/// What every comparison shares with `hrc study`.
#[derive(clap::Args, Debug)]
pub struct StudyArgs {
    #[command(flatten)]
    pick: super::StudyPick,
    /// Worker threads; results do not depend on it. Default: every core.
    #[arg(long)]
    threads: Option<usize>,
    /// The rows as JSON instead of a table.
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args, Debug)]
pub struct AblationArgs {
    /// The cell whose rules are switched off; the built-in gift-wrapping cell if absent.
    #[arg(long)]
    scene: Option<PathBuf>,
    #[command(flatten)]
    study: StudyArgs,
}

#[derive(clap::Args, Debug)]
pub struct CompareArgs {
    /// The scenes, one row each.
    #[arg(required = true)]
    scenes: Vec<PathBuf>,
    #[command(flatten)]
    study: StudyArgs,
}

pub fn run_ablation(args: AblationArgs) -> anyhow::Result<()> {
    let base = load_scene(args.scene.as_deref())?;
    print(&ablation(&base), &args.study, "rules beyond the paper")
}

pub fn run_compare(args: CompareArgs) -> anyhow::Result<()> {
    let variants = args
        .scenes
        .iter()
        .map(|path| {
            Ok(Variant {
                name: format!("`{}`", path.display()),
                scene: load_scene(Some(path))?,
            })
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    print(&variants, &args.study, "scene")
}

fn print(variants: &[Variant], args: &StudyArgs, first_column: &str) -> anyhow::Result<()> {
    let config = args.pick.config(args.threads)?;
    eprintln!(
        "{} studies of {} participants × 3 algorithms, seed {}",
        variants.len(),
        config.participants,
        config.seed
    );
    let rows = compare(variants, &config, |name| eprintln!("  {name}"))?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
    } else {
        println!(
            "{} participants, seed {}: means; H hindsight, P predict-then-act, C control",
            config.participants, config.seed
        );
        println!();
        print!("{}", markdown(first_column, &rows));
    }
    Ok(())
}
