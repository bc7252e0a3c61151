//! `replay recover`: the readable part of a cut-off log as a valid file.
use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;

/// What `recover` is given.
#[derive(Args)]
pub struct RecoverArgs {
    /// The cut-off file.
    src: PathBuf,
    /// The file to write.
    dst: PathBuf,
}

/// `replay recover`.
pub fn run(a: RecoverArgs) -> ExitCode {
    let RecoverArgs { src, dst } = a;
    match pour_replay::log::recover(&src, &dst) {
        Ok((t, e)) => {
            println!(
                "{}: {t} transitions and {e} episodes recovered into {}",
                src.display(),
                dst.display()
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
