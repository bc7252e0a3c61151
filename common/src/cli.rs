//! Small pieces every binary's command line shares.
use std::process::ExitCode;

/// The word a self-check line ends with.
pub fn verdict(ok: bool) -> &'static str {
    if ok { "ok" } else { "FAILED" }
}

/// Exit status of a check: success when it passed.
pub fn exit_status(ok: bool) -> ExitCode {
    if ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}
