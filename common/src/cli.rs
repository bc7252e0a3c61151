//! Small pieces every binary's command line shares.
use std::process::ExitCode;

/// Exit status of a command that a later issue implements.
pub const NOT_IMPLEMENTED: u8 = 3;

/// Says plainly that `command` does not exist yet (and which issue brings it) and returns a
/// non-zero exit status, so nothing pretends to work.
pub fn not_yet_implemented(command: &str, issue: u32) -> ExitCode {
    eprintln!("error: `{command}` is not yet implemented (it arrives with issue #{issue})");
    ExitCode::from(NOT_IMPLEMENTED)
}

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
