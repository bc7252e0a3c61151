//! `learner selfcheck`: a small network trained with Adam.
use std::process::ExitCode;

use pour_common::cli::{exit_status, verdict};

/// `learner selfcheck`.
pub fn run() -> ExitCode {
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
