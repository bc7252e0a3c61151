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
    /// This actor's id within the run (its episodes' seeds hash the run seed, this id and the
    /// episode number).
    #[arg(long)]
    id: u32,
    /// The run's iceoryx2 prefix (the supervisor's).
    #[arg(long)]
    prefix: String,
    /// Actors in the run (for the per-actor exploration scale, `explore.actor_alpha`).
    #[arg(long, default_value_t = 1)]
    actors: u32,
    /// A restart: the episodes its predecessors used (numbers, seeds and ε carry on).
    #[arg(long, default_value_t = 0)]
    resume_episodes: u64,
    /// A restart: the steps its predecessors took.
    #[arg(long, default_value_t = 0)]
    resume_steps: u64,
}

/// `actor run`: serves until the supervisor stops the run.
pub fn run(a: RunArgs) -> ExitCode {
    let RunArgs {
        run_dir,
        id,
        prefix,
        actors,
        resume_episodes,
        resume_steps,
    } = a;
    let resume = pour_actor::process::Resume {
        episodes: resume_episodes,
        steps: resume_steps,
    };
    pour_common::cli::serve(
        &format!("actor {id}"),
        &prefix,
        |p| pour_actor::process::serve(&run_dir, id, actors, resume, p),
        |c| {
            format!(
                "actor {id}: stopped after {} episodes, {} steps; {} transitions published, {} taken by the replay; policy version {}; {} replay restarts, {} transitions sent again",
                c.episodes, c.steps, c.published, c.acknowledged, c.policy_version, c.replay_restarts, c.resent
            )
            .into()
        },
    )
}
