//! `learner --run-dir DIR --prefix P`: the learner process of a distributed run.
use std::path::Path;
use std::process::ExitCode;

/// `learner --run-dir DIR --prefix P`: serves until the supervisor stops the run.
pub fn run(run_dir: &Path, prefix: &str) -> ExitCode {
    pour_common::cli::serve(
        "learner",
        prefix,
        |p| pour_learner::service::serve(run_dir, p),
        |c| {
            format!(
                "learner: stopped after {} updates, policy version {}, {} batches refused; checkpoint written",
                c.updates, c.policy_version, c.refused
            )
        },
    )
}
