//! `replay run`: the replay service of a distributed run.
use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;

/// What `run` is given.
#[derive(Args)]
pub struct RunArgs {
    /// The run directory (config, logs).
    #[arg(long)]
    run_dir: PathBuf,
    /// The run's iceoryx2 prefix (the supervisor's).
    #[arg(long)]
    prefix: String,
    /// A restart after a crash: first load what this run's earlier replay processes logged
    /// (the supervisor passes it when it restarts the replay).
    #[arg(long)]
    recover: bool,
    /// A resumed run (`supervisor start --resume`): first refill the buffer from the log of
    /// the run's earlier sessions.
    #[arg(long)]
    refill: bool,
}

/// `replay run`: serves until the supervisor stops the run.
pub fn run(a: RunArgs) -> ExitCode {
    pour_common::cli::serve(
        "replay",
        &a.prefix,
        |p| pour_replay::service::serve(&a.run_dir, p, a.recover, a.refill),
        |c| {
            format!(
                "replay: stopped; {} transitions received ({} recovered from the log, {} refused, {} missing from actor streams; {} duplicates sent again not counted), {} prefilled, {} refilled from earlier sessions, {} batches served, {} priority updates ({} refused); {} logged ({} not logged); dump {}",
                c.received,
                c.recovered,
                c.refused,
                c.gaps,
                c.duplicates,
                c.prefilled,
                c.refilled,
                c.batches,
                c.priority_updates,
                c.priorities_refused,
                c.logged,
                c.log_dropped,
                c.dump
                    .as_ref()
                    .map_or("none".into(), |p| p.display().to_string())
            )
            .into()
        },
    )
}
