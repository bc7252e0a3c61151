//! The supervisor's subcommands, one file each, and the arguments they share.
use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;

pub mod amount_plot;
pub mod bench_learning;
pub mod bench_scaling;
pub mod bench_transport;
pub mod bridge;
pub mod curves;
pub mod dump;
pub mod join;
pub mod keys;
pub mod profiles;
pub mod resources;
pub mod selfcheck;
pub mod start;
pub mod status;
pub mod stop;

/// `--run-dir` of the subcommands that act on a running run (status, dump, stop).
#[derive(Args)]
pub struct RunDir {
    /// The run directory.
    #[arg(long)]
    run_dir: Option<PathBuf>,
}

impl RunDir {
    /// The run directory; an error when `--run-dir` is missing.
    pub fn required(self) -> Result<PathBuf> {
        self.run_dir.context("--run-dir is required")
    }
}
