//! `replay selfcheck`: an MCAP file written and read back whole.
use std::process::ExitCode;

use pour_common::cli::{exit_status, verdict};

/// `replay selfcheck`.
pub fn run() -> ExitCode {
    let path = std::env::temp_dir().join(format!("pour-selfcheck-{}.mcap", std::process::id()));
    let result = pour_replay::selfcheck::round_trip(&path, 3_000);
    std::fs::remove_file(&path).ok();
    match result {
        Ok(r) => {
            let ok =
                r.read == r.written && r.identical == r.written && r.summary_messages == r.written;
            println!(
                "mcap: {} messages in {} zstd chunks written, {} read back identical: {}",
                r.written,
                r.zstd_chunks,
                r.identical,
                verdict(ok)
            );
            exit_status(ok)
        }
        Err(e) => {
            eprintln!("mcap: FAILED: {e}");
            ExitCode::FAILURE
        }
    }
}
