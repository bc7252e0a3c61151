//! `learner`: updates the networks from replay batches (or from a dump) and publishes weights.
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand};
use pour_common::cli::{exit_status, verdict};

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
    /// The run's iceoryx2 prefix (given by the supervisor in a distributed run).
    #[arg(long)]
    prefix: Option<String>,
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
        None if !cli.train.from_dump.is_empty() => from_dump(&cli.train),
        None => match (&cli.train.run_dir, &cli.train.prefix) {
            (Some(dir), Some(prefix)) => serve(dir, prefix),
            _ => {
                eprintln!(
                    "error: the learner process needs --run-dir and --prefix (the supervisor starts it: `supervisor start`); --from-dump trains offline"
                );
                ExitCode::from(2)
            }
        },
    }
}

fn from_dump(a: &TrainArgs) -> ExitCode {
    let run = || -> anyhow::Result<pour_learner::offline::OfflineSummary> {
        let config = match &a.config {
            Some(path) => Some(pour_common::RunConfig::load(path)?),
            None => None,
        };
        let updates = a.updates.unwrap_or(10_000);
        if updates == 0 {
            anyhow::bail!("--updates must be at least 1");
        }
        let run_dir = a
            .run_dir
            .clone()
            .unwrap_or_else(|| PathBuf::from("runs/offline"));
        let start = std::time::Instant::now();
        Ok(pour_learner::offline::train(
            &a.from_dump,
            config,
            updates,
            &run_dir,
            |u, loss| {
                eprintln!(
                    "update {u:>7}/{updates}: critic loss {loss:.4} (mean of the last 1000), {:.0} updates/s",
                    u as f64 / start.elapsed().as_secs_f64()
                );
            },
        )?)
    };
    match run() {
        Ok(s) => {
            println!(
                "{}",
                serde_json::json!({
                    "transitions": s.transitions, "updates": s.updates,
                    "checkpoint": s.checkpoint.display().to_string(),
                    "critic_loss_recent": s.critic_loss_recent, "wall_s": s.wall_s,
                })
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn serve(run_dir: &std::path::Path, prefix: &str) -> ExitCode {
    let result = pour_common::iox::RunPrefix::new(prefix)
        .map_err(|e| e.to_string())
        .and_then(|p| pour_learner::service::serve(run_dir, &p).map_err(|e| e.to_string()));
    match result {
        Ok(c) => {
            eprintln!(
                "learner: stopped{} after {} updates, policy version {}, {} batches refused; checkpoint written",
                if c.early_stopped {
                    " early (no improvement for train.patience episodes)"
                } else {
                    ""
                },
                c.updates,
                c.policy_version,
                c.refused
            );
            if c.early_stopped {
                ExitCode::from(pour_learner::service::EXIT_EARLY_STOPPING)
            } else {
                ExitCode::SUCCESS
            }
        }
        Err(e) => {
            eprintln!("learner: error: {e}");
            ExitCode::FAILURE
        }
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
