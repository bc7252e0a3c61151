//! `learner`: updates the networks from replay batches (or from a dump) and publishes weights.
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand};
use pour_common::cli::{exit_status, not_yet_implemented, verdict};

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

#[derive(Args)]
struct TrainArgs {
    /// Train from these MCAP logs or dumps, with no actors and no replay process.
    #[arg(long, num_args = 1.., value_name = "FILE")]
    from_dump: Vec<PathBuf>,
    /// Updates to run.
    #[arg(long)]
    updates: Option<u64>,
    /// The run directory (config, checkpoints).
    #[arg(long)]
    run_dir: Option<PathBuf>,
    /// The config file (TOML).
    #[arg(long)]
    config: Option<PathBuf>,
}

#[derive(Subcommand)]
enum Command {
    /// Check that libtorch works here: a small network trained with Adam.
    Selfcheck,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Some(Command::Selfcheck) => selfcheck(),
        None if !cli.train.from_dump.is_empty() => not_yet_implemented("learner --from-dump", 6),
        None => not_yet_implemented("learner (the learner process)", 5),
    }
}

fn selfcheck() -> ExitCode {
    match pour_learner::selfcheck::fit_regression(0, 300) {
        Ok(r) => {
            let ok = r.first_grad_abs_sum > 0.0 && r.loss_after < r.loss_before / 10.0;
            println!(
                "libtorch: {} Adam steps took the loss from {:.4} to {:.5} ({} threads, CUDA {}): {}",
                r.steps,
                r.loss_before,
                r.loss_after,
                r.threads,
                if r.cuda_available {
                    "available"
                } else {
                    "not available"
                },
                verdict(ok)
            );
            exit_status(ok)
        }
        Err(e) => {
            eprintln!("libtorch: FAILED: {e}");
            ExitCode::FAILURE
        }
    }
}
