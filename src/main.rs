//! `hrc`: human-robot shared-workspace collaboration through hindsight optimisation.
//!
//! With no subcommand it runs the main job: the study on the simulated cell.

mod cmd;

use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    let cli = cmd::Cli::parse_from(cmd::regroup(std::env::args_os().collect()));
    match cmd::run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if is_broken_pipe(&e) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("hrc: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// `hrc predict ... | head` closing the pipe early is not a failure.
fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}
