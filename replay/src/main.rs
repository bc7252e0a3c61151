//! `replay`: the replay service (buffer, priorities, rate limiter, MCAP log) and its tools.
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use pour_common::cli::{exit_status, not_yet_implemented, verdict};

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
    Run {
        /// The run directory (config, logs).
        #[arg(long)]
        run_dir: PathBuf,
    },
    /// Print what an MCAP log or dump holds.
    Inspect {
        /// The file to inspect.
        file: PathBuf,
        /// Print one JSON object on the last line.
        #[arg(long)]
        json: bool,
    },
    /// Check that MCAP files are written and read back whole here.
    Selfcheck,
}

fn main() -> ExitCode {
    match Cli::parse().command {
        Command::Run { .. } => not_yet_implemented("replay run", 5),
        Command::Inspect { .. } => not_yet_implemented("replay inspect", 6),
        Command::Selfcheck => selfcheck(),
    }
}

fn selfcheck() -> ExitCode {
    let path = std::env::temp_dir().join(format!("pour-selfcheck-{}.mcap", std::process::id()));
    let result = pour_replay::selfcheck::round_trip(&path, 3_000);
    std::fs::remove_file(&path).ok();
    match result {
        Ok(r) => {
            let ok =
                r.read == r.written && r.identical == r.written && r.summary_messages == r.written;
            println!(
                "mcap: {} messages in {} zstd chunks written, {} read back identical: {}",
                r.written,
                r.zstd_chunks,
                r.identical,
                verdict(ok)
            );
            exit_status(ok)
        }
        Err(e) => {
            eprintln!("mcap: FAILED: {e}");
            ExitCode::FAILURE
        }
    }
}
