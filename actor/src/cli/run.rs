//! `actor run`: an actor process of a distributed run.
use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;

/// What `run` is given.
#[derive(Args)]
pub struct RunArgs {
    /// The run directory (config, logs, checkpoints).
    #[arg(long)]
    run_dir: PathBuf,
    /// This actor's id within the run (its seed is the run seed + id).
    #[arg(long)]
    id: u32,
    /// The run's iceoryx2 prefix (the supervisor's).
    #[arg(long)]
    prefix: String,
    /// Actors in the run (for the per-actor exploration scale, `explore.actor_alpha`).
    #[arg(long, default_value_t = 1)]
    actors: u32,
}

/// `actor run`: serves until the supervisor stops the run.
pub fn run(a: RunArgs) -> ExitCode {
    let RunArgs {
        run_dir,
        id,
        prefix,
        actors,
    } = a;
    pour_common::cli::serve(
        &format!("actor {id}"),
        &prefix,
        |p| pour_actor::process::serve(&run_dir, id, actors, p),
        |c| {
            format!(
                "actor {id}: stopped after {} episodes, {} steps; {} transitions published, {} taken by the replay; policy version {}",
                c.episodes, c.steps, c.published, c.acknowledged, c.policy_version
            )
            .into()
        },
    )
}
