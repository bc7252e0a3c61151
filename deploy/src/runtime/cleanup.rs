//! Run prefixes and the leftovers of dead runs: the shared memory of runs whose supervisor is
//! gone, and whether a process is still alive.
use std::fs;

use anyhow::{Context, Result};
use iceoryx2::prelude::*;
use pour_common::iox::RunPrefix;

/// A prefix for a new run: `run<supervisor pid>t<time>`, letters and digits only, so stale
/// ones can be recognised and their owner's liveness checked.
pub(super) fn new_prefix() -> Result<RunPrefix> {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() % 1_000_000_000_000)
        .unwrap_or(0);
    Ok(RunPrefix::new(&format!(
        "run{}t{nanos}",
        std::process::id()
    ))?)
}

/// Removes the shared-memory leftovers of runs whose supervisor is dead. Returns how many runs
/// were cleaned.
pub fn clean_stale_runs() -> Result<usize> {
    let mut prefixes: Vec<(String, u32)> = Vec::new();
    for entry in fs::read_dir("/dev/shm").context("listing /dev/shm")? {
        let name = entry?.file_name().to_string_lossy().to_string();
        let Some(rest) = name.strip_prefix("pour_run") else {
            continue;
        };
        let Some((tag, _)) = rest.split_once('_') else {
            continue;
        };
        let Some((pid, _)) = tag.split_once('t') else {
            continue;
        };
        let Ok(pid) = pid.parse::<u32>() else {
            continue;
        };
        let run = format!("run{tag}");
        if !prefixes.iter().any(|(p, _)| *p == run) {
            prefixes.push((run, pid));
        }
    }
    let mut cleaned = 0;
    for (run, pid) in prefixes {
        if pid_alive(pid) {
            continue;
        }
        let prefix = RunPrefix::new(&run)?;
        let config = prefix.config()?;
        let mut alive = false;
        let _ = Node::<ipc::Service>::list(&config, |state| {
            match state {
                NodeState::Alive(_) => alive = true,
                NodeState::Dead(view) => {
                    let _ = view.try_remove_stale_resources();
                }
                _ => {}
            }
            CallbackProgression::Continue
        });
        if !alive {
            prefix
                .remove_leftovers()
                .with_context(|| format!("removing the shared memory of dead run {run}"))?;
            cleaned += 1;
        }
    }
    Ok(cleaned)
}

/// Whether process `pid` is running (a zombie, exited but not yet reaped by its parent, is not).
pub fn pid_alive(pid: u32) -> bool {
    let Ok(stat) = fs::read_to_string(format!("/proc/{pid}/stat")) else {
        return false;
    };
    // The state follows the command name, which is in parentheses and may hold spaces.
    let state = stat
        .rsplit_once(')')
        .and_then(|(_, rest)| rest.trim_start().chars().next());
    !matches!(state, Some('Z' | 'X') | None)
}
