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

/// Runs a process of a distributed run (actor, replay, learner) as the supervisor starts it:
/// `serve` under the run prefix `prefix`. On success `done`'s line about the counters goes to
/// stderr and the process exits with [`Served::status`] (success unless the process says
/// otherwise); on failure (a bad prefix or `serve`'s error) `<name>: error: <error>`.
pub fn serve<C, E: std::fmt::Display>(
    name: &str,
    prefix: &str,
    serve: impl FnOnce(&crate::iox::RunPrefix) -> Result<C, E>,
    done: impl FnOnce(C) -> Served,
) -> ExitCode {
    let result = crate::iox::RunPrefix::new(prefix)
        .map_err(|e| e.to_string())
        .and_then(|p| serve(&p).map_err(|e| e.to_string()));
    match result {
        Ok(c) => {
            let served = done(c);
            eprintln!("{}", served.line);
            served.status
        }
        Err(e) => {
            eprintln!("{name}: error: {e}");
            ExitCode::FAILURE
        }
    }
}

/// How a process of a distributed run ended: its last line and its exit status.
pub struct Served {
    /// What it did, for its log.
    pub line: String,
    /// Its exit status.
    pub status: ExitCode,
}

impl From<String> for Served {
    /// An ordinary end: the line and success.
    fn from(line: String) -> Served {
        Served {
            line,
            status: ExitCode::SUCCESS,
        }
    }
}
