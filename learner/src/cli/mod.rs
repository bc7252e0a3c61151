//! The `learner`'s commands, one file each, and the training arguments they share.
use std::path::PathBuf;

use clap::Args;

pub mod bench;
pub mod from_dump;
pub mod selfcheck;
pub mod serve;

/// The arguments of the learner's two ways to train: from the replay service in a distributed
/// run, or from dumps alone.
#[derive(Args)]
pub struct TrainArgs {
    /// Train from these MCAP logs or dumps, with no actors and no replay process.
    #[arg(long, num_args = 1.., value_name = "FILE")]
    pub from_dump: Vec<PathBuf>,
    /// Updates to run.
    #[arg(long)]
    pub updates: Option<u64>,
    /// The run directory (config, checkpoints).
    #[arg(long)]
    pub run_dir: Option<PathBuf>,
    /// The config file (TOML).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// The run's iceoryx2 prefix (given by the supervisor in a distributed run).
    #[arg(long)]
    pub prefix: Option<String>,
}
