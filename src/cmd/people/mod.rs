//! `hrc people`: the paper's study with people — the session's console and survey pages over its
//! database, and the survey's analysis on ratings from anywhere.

pub mod session;
pub mod survey;

#[derive(clap::Subcommand, Debug)]
pub enum People {
    /// The experimenter's console and the participant's survey in the browser, over a crash-safe
    /// study database, each trial run on the cell and recorded.
    Session(Box<session::Args>),
    /// The participant's questionnaire, and the paper's subjective analysis (H3) on a CSV of
    /// ratings.
    #[command(subcommand)]
    Survey(survey::Survey),
}

pub fn run(command: People) -> anyhow::Result<()> {
    match command {
        People::Session(args) => session::run(*args),
        People::Survey(c) => survey::run(c),
    }
}
