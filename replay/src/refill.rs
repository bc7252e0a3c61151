//! A resumed run's replay refilled from the run's own transition log (`<run-dir>/log/*.mcap`):
//! `supervisor start --resume` continues with the buffer the stopped run had, not an empty one.
//!
//! Every log file of the run is read in name order (the names carry the session's start time,
//! so sessions come in the order they ran) and its transitions pushed in file order: a buffer
//! of the run's capacity ends up holding what the stopped run's held, in the same slots. A
//! cut-off file (a killed session) gives what it holds; what the caller's filter turns away
//! (a serial run's transitions of episodes after its checkpoint) is counted, not pushed.
use std::path::{Path, PathBuf};

use pour_common::Transition;

use crate::buffer::{ReplayBuffer, ReplayError};
use crate::log::{self, LogError, LogMeta};

/// Errors of a refill.
#[derive(Debug, thiserror::Error)]
pub enum RefillError {
    /// A log file could not be read.
    #[error(transparent)]
    Log(#[from] LogError),
    /// The buffer refused a transition.
    #[error(transparent)]
    Replay(#[from] ReplayError),
    /// A file holds transitions of another layout than the run's.
    #[error("{path}: {message}")]
    Mismatch {
        /// The file.
        path: PathBuf,
        /// What differs.
        message: String,
    },
}

/// What a refill loaded.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Refilled {
    /// Files read.
    pub files: usize,
    /// Of those, cut off (read up to the cut).
    pub cut_off: usize,
    /// Transitions pushed into the buffer.
    pub transitions: u64,
    /// Transitions the filter turned away.
    pub skipped: u64,
}

impl std::fmt::Display for Refilled {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} transitions from {} log file(s)",
            self.transitions, self.files
        )?;
        if self.cut_off > 0 {
            write!(f, ", {} cut off", self.cut_off)?;
        }
        if self.skipped > 0 {
            write!(f, "; {} past the checkpoint left out", self.skipped)?;
        }
        Ok(())
    }
}

/// The run's log files in `log_dir` (`*.mcap`), in name order, leaving out those whose name
/// starts with `except` (a live replay's own files).
pub fn log_files(log_dir: &Path, except: Option<&str>) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(log_dir)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.ends_with(".mcap") && except.is_none_or(|x| !n.starts_with(x)))
        })
        .collect();
    files.sort();
    files
}

/// The layout a run's transitions have: its observation mode, algorithm and stored action
/// width.
#[derive(Debug, Clone, Copy)]
pub struct Layout<'a> {
    /// Observation mode (`ObsMode::name`).
    pub obs_mode: &'a str,
    /// Algorithm (`Algo::name`).
    pub algo: &'a str,
    /// Stored action width.
    pub action_dim: usize,
}

impl Layout<'_> {
    /// Whether a log of `meta` holds transitions of this layout; the mismatch in words when
    /// not.
    pub fn check(&self, meta: &LogMeta) -> Result<(), String> {
        if meta.obs_mode != self.obs_mode || meta.action_dim != self.action_dim {
            return Err(format!(
                "holds {} transitions ({} actions of {}), this run is {} ({} actions of {})",
                meta.obs_mode,
                meta.algo,
                meta.action_dim,
                self.obs_mode,
                self.algo,
                self.action_dim
            ));
        }
        Ok(())
    }
}

/// Pushes the transitions of `files` that `keep` accepts into `buffer`, in order.
pub fn refill(
    buffer: &mut ReplayBuffer,
    files: &[PathBuf],
    layout: Layout<'_>,
    mut keep: impl FnMut(&Transition) -> bool,
) -> Result<Refilled, RefillError> {
    let mut r = Refilled::default();
    for path in files {
        let c = log::read(path, true)?;
        layout
            .check(&c.meta)
            .map_err(|message| RefillError::Mismatch {
                path: path.clone(),
                message,
            })?;
        r.files += 1;
        r.cut_off += usize::from(c.truncated);
        for t in &c.transitions {
            if keep(t) {
                buffer.push(t)?;
                r.transitions += 1;
            } else {
                r.skipped += 1;
            }
        }
    }
    Ok(r)
}

/// What the log holds of one actor: the number its next episode takes, and its steps.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ActorProgress {
    /// One past the highest episode number of its transitions.
    pub next_episode: u64,
    /// Its transitions (steps).
    pub steps: u64,
}

/// Per actor id, what `files` hold of it (a resumed distributed run's actors go on after it).
pub fn actor_progress(
    files: &[PathBuf],
) -> Result<std::collections::BTreeMap<u32, ActorProgress>, RefillError> {
    let mut out = std::collections::BTreeMap::<u32, ActorProgress>::new();
    for path in files {
        for t in log::read(path, true)?.transitions {
            let a = out.entry(t.actor).or_default();
            a.next_episode = a.next_episode.max(t.episode + 1);
            a.steps += 1;
        }
    }
    Ok(out)
}
