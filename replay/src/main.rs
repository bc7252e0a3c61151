//! `replay`: the replay service (buffer, priorities, rate limiter, MCAP log) and its tools.
use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod cli;
use cli::{bench, inspect, recover, run, selfcheck};

/// Holds the replay buffer (uniform or prioritized, with a rate limiter), logs every transition
/// to MCAP, serves batches to the learner; inspects logs and dumps.
#[derive(Parser)]
#[command(name = "replay", version)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run as the replay service of a distributed run (started by the supervisor).
    Run(run::RunArgs),
    /// Print what an MCAP log or dump holds.
    Inspect(inspect::InspectArgs),
    /// Rewrite the readable part of a cut-off log (a crashed writer) as a valid file.
    Recover(recover::RecoverArgs),
    /// Measure insert and sample rates at full capacity (uniform and prioritized).
    Bench(bench::BenchArgs),
    /// Check that MCAP files are written and read back whole here.
    Selfcheck,
}

fn main() -> ExitCode {
    match Cli::parse().command {
        Command::Run(a) => run::run(a),
        Command::Inspect(a) => inspect::run(a),
        Command::Recover(a) => recover::run(a),
        Command::Bench(a) => bench::run(a),
        Command::Selfcheck => selfcheck::run(),
    }
}
