//! `hrc data`: recordings of the bus, and the view.

pub mod analyze;
pub mod record;
pub mod replay;
pub mod view;

#[derive(clap::Subcommand, Debug)]
pub enum Data {
    /// Everything of one cell on the bus, into an MCAP file (raw envelopes and a JSON mirror).
    Record(record::Args),
    /// A recording's samples back onto the bus, in order, at their recorded spacing, into a cell
    /// of its own (`replay-<recorded cell>`) unless `--cell` names one; never into a cell whose arm
    /// driver is alive unless named with `--into-live-cell`; never e-stops, resets or task input.
    Replay(replay::Args),
    /// The paper's metrics from recordings; with --study, the study's files from a manifest of them.
    Analyze(analyze::Args),
    /// The cell in a browser: live from the bus, or a recording played back.
    View(view::Args),
}

pub fn run(command: Data) -> anyhow::Result<()> {
    match command {
        Data::Record(args) => record::run(args),
        Data::Replay(args) => replay::run(args),
        Data::Analyze(args) => analyze::run(args),
        Data::View(args) => view::run(args),
    }
}
