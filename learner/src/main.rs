//! `learner`: updates the networks from replay batches (or from a dump) and publishes weights.
use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod cli;
use cli::{TrainArgs, bench, from_dump, selfcheck, serve};

/// Trains TD3, DDPG or Double-DQN with libtorch: from the replay service in a distributed run,
/// or from MCAP logs and dumps alone (`--from-dump`), and publishes versioned weights.
#[derive(Parser)]
#[command(name = "learner", version, args_conflicts_with_subcommands = true)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    #[command(flatten)]
    train: TrainArgs,
}

#[derive(Subcommand)]
enum Command {
    /// Check that libtorch works here: a small network trained with Adam.
    Selfcheck,
    /// Updates per second of the real update code on synthetic batches of the right shapes.
    Bench(bench::BenchArgs),
}

fn main() -> ExitCode {
    pour_learner::keep_freed_memory();
    let cli = Cli::parse();
    match cli.command {
        Some(Command::Selfcheck) => selfcheck::run(),
        Some(Command::Bench(a)) => bench::run(&a),
        None if !cli.train.from_dump.is_empty() => from_dump::run(&cli.train),
        None => match (&cli.train.run_dir, &cli.train.prefix) {
            (Some(dir), Some(prefix)) => serve::run(dir, prefix),
            _ => {
                eprintln!(
                    "error: the learner process needs --run-dir and --prefix (the supervisor starts it: `supervisor start`); --from-dump trains offline"
                );
                ExitCode::from(2)
            }
        },
    }
}
