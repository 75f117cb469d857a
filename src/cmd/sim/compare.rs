//! `hrc ablation` and `hrc compare`: whole studies side by side, as markdown tables.

use crate::cmd::load_scene;
use hrc_core::predict::PredictorModel;
use hrc_experiment::compare::{
    LONG_CONTACT_S, Variant, ablation, compare, contact_markdown, markdown,
};
use std::path::PathBuf;

/// What every comparison shares with `hrc study`.
#[derive(clap::Args, Debug)]
pub struct StudyArgs {
    #[command(flatten)]
    pick: crate::cmd::StudyPick,
    #[command(flatten)]
    seeds: crate::cmd::SeedsArg,
    /// Worker threads; results do not depend on it. Default: every core.
    #[arg(long)]
    threads: Option<usize>,
    /// The rows as JSON instead of the tables.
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

/// The two tables of the same studies: the paper's measures, then contacts and clamps.
fn print(variants: &[Variant], args: &StudyArgs, first_column: &str) -> anyhow::Result<()> {
    let config = args.pick.config(args.threads)?;
    let seeds = args.seeds.list(config.seed)?;
    let (first, last) = (seeds[0], seeds[seeds.len() - 1]);
    eprintln!(
        "{} variants × {} seeds × {} participants × 3 algorithms",
        variants.len(),
        seeds.len(),
        config.participants
    );
    let rows = compare(variants, &config, &seeds, |name, seed| {
        eprintln!("  {name}, seed {seed}")
    })?;
    let (rows, contacts): (Vec<_>, Vec<_>) = rows.into_iter().unzip();
    if args.json {
        let json = serde_json::json!({ "rows": rows, "contacts": contacts });
        outln!("{}", serde_json::to_string_pretty(&json)?)?;
        return Ok(());
    }
    let which = if first == last {
        format!("seed {first}")
    } else {
        format!("seeds {first}–{last}")
    };
    outln!(
        "{} participants × {which}: the mean over seeds of each seed's mean ± its 95 % interval across seeds; in how many seeds hindsight was strictly best (a tie is not a win), and the test across the algorithms reached p < 0.05 (Friedman on collision and idle time, RM-ANOVA with the Greenhouse–Geisser correction on robot time); H hindsight, P predict-then-act, C control",
        config.participants
    )?;
    outln!()?;
    out!("{}", markdown(first_column, &rows))?;
    outln!()?;
    outln!(
        "The same studies: clamps and long contacts (> {LONG_CONTACT_S:.0} s) counted over every trial; seconds are the mean over seeds of each seed's mean per trial, ± the 95 % interval across seeds"
    )?;
    outln!()?;
    out!("{}", contact_markdown(first_column, &contacts))?;
    Ok(())
}
