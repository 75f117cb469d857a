//! `hrc cell`: a cell's infrastructure, for the services that run as separate processes.

pub mod clock;
pub mod credentials;
pub mod health;
pub mod router;

#[derive(clap::Subcommand, Debug)]
pub enum Cell {
    /// A zenoh router for a cell whose services run as separate processes.
    Router(router::Args),
    /// Publish the cell's accelerated simulation clock.
    Clock(clock::Args),
    /// Make the cell's credentials: a password per user and the router's dictionary.
    Credentials(credentials::Args),
    /// Is the bus up, and which services are on it (exit 1 if a required one is not).
    Health(health::Args),
    /// The operator's word that a person the arm's monitor lost is not at the cell: it stops holding for them.
    Clear(super::estop::ClearArgs),
}

pub fn run(command: Cell) -> anyhow::Result<()> {
    match command {
        Cell::Router(args) => router::run(args),
        Cell::Clock(args) => clock::run(args),
        Cell::Credentials(args) => credentials::run(args),
        Cell::Health(args) => health::run(args),
        Cell::Clear(args) => super::estop::run_clear(args),
    }
}
