//! `supervisor bridge hub|join …`: the bridge processes a multi-host run's supervisors start
//! (not for people to run by hand; see `supervisor start --listen` and `supervisor join`).
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Subcommand};
use pour_common::iox::RunPrefix;

/// Which end.
#[derive(Subcommand)]
pub enum BridgeCommand {
    /// The main host's hub.
    Hub {
        #[command(flatten)]
        common: Common,
        /// Actors on the main host (joined hosts' ids come after theirs).
        #[arg(long)]
        local_actors: u32,
    },
    /// A joined host's bridge.
    Join {
        #[command(flatten)]
        common: Common,
        /// The host's number in the run.
        #[arg(long)]
        host: u32,
    },
}

/// What both ends are given.
#[derive(Args)]
pub struct Common {
    /// The run directory on this host.
    #[arg(long)]
    run_dir: PathBuf,
    /// The run's iceoryx2 prefix on this host.
    #[arg(long)]
    prefix: String,
    /// The main host's endpoint.
    #[arg(long)]
    endpoint: String,
    /// This host's certificate folder, over tls/.
    #[arg(long)]
    tls: Option<PathBuf>,
}

impl Common {
    fn link(&self) -> anyhow::Result<pour_deploy::bridge::Link> {
        pour_deploy::bridge::Link::new(&self.endpoint, self.tls.as_deref())
    }
}

/// Runs one end until it is stopped.
pub fn run(c: BridgeCommand) -> ExitCode {
    let result = match c {
        BridgeCommand::Hub {
            common,
            local_actors,
        } => RunPrefix::new(&common.prefix)
            .map_err(anyhow::Error::from)
            .and_then(|p| {
                pour_deploy::bridge::hub::serve(&common.run_dir, &p, &common.link()?, local_actors)
            })
            .map(|()| 0),
        BridgeCommand::Join { common, host } => RunPrefix::new(&common.prefix)
            .map_err(anyhow::Error::from)
            .and_then(|p| {
                pour_deploy::bridge::join::serve(&common.run_dir, &p, &common.link()?, host)
            }),
    };
    match result {
        Ok(code) => ExitCode::from(code),
        Err(e) => {
            eprintln!("bridge: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
