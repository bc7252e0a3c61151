//! `learner --run-dir DIR --prefix P`: the learner process of a distributed run.
use std::path::Path;
use std::process::ExitCode;

/// `learner --run-dir DIR --prefix P`: serves until the supervisor stops the run.
pub fn run(run_dir: &Path, prefix: &str) -> ExitCode {
    pour_common::cli::serve(
        "learner",
        prefix,
        |p| pour_learner::service::serve(run_dir, p),
        |c| pour_common::cli::Served {
            line: format!(
                "learner: stopped{} after {} updates, policy version {}, {} batches refused; checkpoint written",
                if c.early_stopped {
                    " early (no improvement for train.patience episodes)"
                } else {
                    ""
                },
                c.updates,
                c.policy_version,
                c.refused
            ),
            status: if c.early_stopped {
                ExitCode::from(pour_learner::service::EXIT_EARLY_STOPPING)
            } else {
                ExitCode::SUCCESS
            },
        },
    )
}
