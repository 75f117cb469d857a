//! `hrc ablation` and `hrc compare`: whole studies side by side, as markdown tables.

use crate::cmd::load_scene;
use hrc_core::predict::PredictorModel;
use hrc_sim::compare::{
    LONG_CONTACT_S, Variant, ablation, compare, compare_seeds, contact_markdown, markdown,
};
use std::path::PathBuf;

/// What every comparison shares with `hrc study`.
#[derive(clap::Args, Debug)]
pub struct StudyArgs {
    #[command(flatten)]
    pick: crate::cmd::StudyPick,
    /// Worker threads; results do not depend on it. Default: every core.
    #[arg(long)]
    threads: Option<usize>,
    /// The rows as JSON instead of a table.
    #[arg(long)]
    json: bool,
    /// The contact table instead: each row over this many seeds (SEED, SEED+1, …), with clamp
    /// episodes, long contacts and contact seconds, and 95 % intervals across the seeds.
    #[arg(long)]
    contact_seeds: Option<u64>,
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
    /// One row per scene and predictor model (`paper`, `heading`), the scene's other settings
    /// as they are; absent, each scene's own model.
    #[arg(long, value_delimiter = ',')]
    predictors: Vec<String>,
    #[command(flatten)]
    study: StudyArgs,
}

pub fn run_ablation(args: AblationArgs) -> anyhow::Result<()> {
    let base = load_scene(args.scene.as_deref())?;
    print(&ablation(&base), &args.study, "rules beyond the paper")
}

pub fn run_compare(args: CompareArgs) -> anyhow::Result<()> {
    let models = args
        .predictors
        .iter()
        .map(|name| {
            PredictorModel::ALL
                .into_iter()
                .find(|m| m.name() == name)
                .ok_or_else(|| anyhow::anyhow!("--predictors: {name:?} is not paper or heading"))
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    let mut variants = vec![];
    for path in &args.scenes {
        let scene = load_scene(Some(path))?;
        if models.is_empty() {
            variants.push(Variant {
                name: format!("`{}`", path.display()),
                scene,
            });
            continue;
        }
        for &model in &models {
            let mut scene = scene.clone();
            scene.predictor.model = model;
            variants.push(Variant {
                name: format!("`{}`, {} predictor", path.display(), model.name()),
                scene,
            });
        }
    }
    print(&variants, &args.study, "scene")
}

fn print(variants: &[Variant], args: &StudyArgs, first_column: &str) -> anyhow::Result<()> {
    let config = args.pick.config(args.threads)?;
    if let Some(n) = args.contact_seeds {
        anyhow::ensure!(n > 0, "--contact-seeds must be at least 1");
        let end = config.seed.checked_add(n).ok_or_else(|| {
            anyhow::anyhow!("--seed {} plus --contact-seeds {n} overflows", config.seed)
        })?;
        let seeds: Vec<u64> = (config.seed..end).collect();
        eprintln!(
            "{} variants × {n} seeds × {} participants × 3 algorithms",
            variants.len(),
            config.participants
        );
        let rows = compare_seeds(variants, &config, &seeds, |name, seed| {
            eprintln!("  {name}, seed {seed}")
        })?;
        if args.json {
            outln!("{}", serde_json::to_string_pretty(&rows)?)?;
        } else {
            outln!(
                "{} participants × seeds {}–{}: clamps and long contacts (> {LONG_CONTACT_S:.0} s) counted over every trial; seconds are the mean over seeds of each seed's mean per trial, ± the 95 % interval across seeds; H hindsight, P predict-then-act, C control",
                config.participants,
                config.seed,
                end - 1
            )?;
            outln!()?;
            out!("{}", contact_markdown(first_column, &rows))?;
        }
        return Ok(());
    }
    eprintln!(
        "{} studies of {} participants × 3 algorithms, seed {}",
        variants.len(),
        config.participants,
        config.seed
    );
    let rows = compare(variants, &config, |name| eprintln!("  {name}"))?;
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&rows)?)?;
    } else {
        outln!(
            "{} participants, seed {}: means; H hindsight, P predict-then-act, C control",
            config.participants,
            config.seed
        )?;
        outln!()?;
        out!("{}", markdown(first_column, &rows))?;
    }
    Ok(())
}
