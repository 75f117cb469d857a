//! `hrc survey`: the participant's questionnaire, and the paper's subjective analysis (H3) on
//! ratings from anywhere.

use anyhow::Context as _;
use hrc_survey::Questionnaire;
use std::path::{Path, PathBuf};

#[derive(clap::Subcommand, Debug)]
pub enum Survey {
    /// Cronbach's α, the mixed model `rating ~ algorithm * collision` (REML, a random intercept
    /// per participant) and Table I, from a CSV of ratings.
    Analyze(AnalyzeArgs),
    /// Print the default questionnaire (the paper's eight items) as TOML, for a lab to word.
    Questionnaire,
}

#[derive(clap::Args, Debug)]
pub struct AnalyzeArgs {
    /// Columns participant, algorithm, collision and one per item (q1 … q8 by default): raw
    /// answers, before reverse coding; collision is true or false.
    #[arg(long, value_name = "FILE.csv")]
    ratings: PathBuf,
    /// The questionnaire (TOML); the paper's eight items if absent.
    #[arg(long, value_name = "Q.toml")]
    questionnaire: Option<PathBuf>,
    /// The report as JSON, instead of the table.
    #[arg(long)]
    json: bool,
}

pub fn run(cmd: Survey) -> anyhow::Result<()> {
    match cmd {
        Survey::Analyze(args) => analyze(args),
        Survey::Questionnaire => {
            outln!("{}", Questionnaire::paper_toml().trim_end())?;
            Ok(())
        }
    }
}

/// The questionnaire at `path`, or the paper's.
pub fn load_questionnaire(path: Option<&Path>) -> anyhow::Result<Questionnaire> {
    let Some(path) = path else {
        return Ok(Questionnaire::paper());
    };
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    Questionnaire::from_toml(&text).with_context(|| format!("{}", path.display()))
}

fn analyze(args: AnalyzeArgs) -> anyhow::Result<()> {
    let q = load_questionnaire(args.questionnaire.as_deref())?;
    let text = std::fs::read_to_string(&args.ratings)
        .with_context(|| format!("cannot read {}", args.ratings.display()))?;
    let ratings =
        hrc_survey::parse_csv(&text, &q).with_context(|| format!("{}", args.ratings.display()))?;
    let report = hrc_survey::analyze(&ratings, &q);
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&report)?)?;
    } else {
        out!("{}", hrc_survey::analysis::text(&report))?;
    }
    Ok(())
}
