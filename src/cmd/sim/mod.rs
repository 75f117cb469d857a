//! `hrc sim`: the simulated cell.

pub mod compare;
pub mod completion;
pub mod power;
pub mod study;
pub mod trial;

#[derive(clap::Subcommand, Debug)]
pub enum Sim {
    /// The paper's within-subjects study on the simulated cell.
    Study(study::Args),
    /// The study with each rule beyond the paper switched off, one at a time, then all together.
    Ablation(compare::AblationArgs),
    /// The study on several scenes (other people, another tracker), one row each.
    Compare(compare::CompareArgs),
    /// One simulated trial: its task events and metrics, optionally a per-tick trace.
    Trial(trial::Args),
    /// Power before a study: over simulated studies of N participants, how often each hypothesis
    /// (H1 fluency, H2 efficiency, H3 ratings from a model of the paper's) comes out significant.
    Power(power::Args),
    /// The completion detector against the simulated people's true ties: precision, recall, delay.
    Completion(completion::Args),
}

pub fn run(command: Sim) -> anyhow::Result<()> {
    match command {
        Sim::Study(args) => study::run(args),
        Sim::Ablation(args) => compare::run_ablation(args),
        Sim::Compare(args) => compare::run_compare(args),
        Sim::Trial(args) => trial::run(args),
        Sim::Power(args) => power::run(args),
        Sim::Completion(args) => completion::run(args),
    }
}
