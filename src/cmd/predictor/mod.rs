//! `hrc predictor`: the goal predictor on recorded and labelled reaches.

pub mod calibrate;
pub mod predict;

#[derive(clap::Subcommand, Debug)]
pub enum Predictor {
    /// Goal probabilities for a recorded hand track, as CSV on stdout.
    Predict(predict::Args),
    /// Fit the predictor to labelled reaches; compare its models on reaches held out.
    Calibrate(calibrate::Args),
    /// Labelled tracks of a noisy-rational reacher with a known beta, to calibrate on.
    Tracks(calibrate::TracksArgs),
}

pub fn run(command: Predictor) -> anyhow::Result<()> {
    match command {
        Predictor::Predict(args) => predict::run(args),
        Predictor::Calibrate(args) => calibrate::run(args),
        Predictor::Tracks(args) => calibrate::run_tracks(args),
    }
}
