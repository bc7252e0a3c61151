//! What `replay inspect` reports about a file: counts, actors, policy versions, outliers and
//! time span.
use std::path::Path;

use super::format::{LogError, LogMeta};
use super::reader::read;

/// What `replay inspect` reports about a file.
#[derive(Debug, Clone, Default)]
pub struct Inspection {
    /// The file's metadata.
    pub meta: LogMeta,
    /// Transitions.
    pub transitions: u64,
    /// Episode summaries.
    pub episodes: u64,
    /// Distinct actors, ascending.
    pub actors: Vec<u32>,
    /// Smallest and largest policy version of the transitions.
    pub policy_versions: Option<(u64, u64)>,
    /// Mean and standard deviation of the episodes' outliers.
    pub outliers: Option<(f64, f64)>,
    /// Terminated and truncated transitions.
    pub terminated: u64,
    /// Truncated transitions.
    pub truncated: u64,
    /// First and last log time, ns since the epoch.
    pub time_span: Option<(u64, u64)>,
    /// Whether the file was cut off.
    pub cut_off: bool,
}

/// Reads and summarises a file (cut-off files are reported, not refused).
pub fn inspect(path: &Path) -> Result<Inspection, LogError> {
    let c = read(path, true)?;
    let mut actors: Vec<u32> = c.transitions.iter().map(|t| t.actor).collect();
    actors.extend(c.episodes.iter().map(|e| e.actor));
    actors.sort_unstable();
    actors.dedup();
    let versions = c.transitions.iter().map(|t| t.policy_version);
    let policy_versions = versions.clone().min().zip(versions.max());
    let outliers = (!c.episodes.is_empty()).then(|| {
        let n = c.episodes.len() as f64;
        let mean = c.episodes.iter().map(|e| e.outliers as f64).sum::<f64>() / n;
        let var = c
            .episodes
            .iter()
            .map(|e| (e.outliers as f64 - mean).powi(2))
            .sum::<f64>()
            / n;
        (mean, var.sqrt())
    });
    Ok(Inspection {
        transitions: c.transitions.len() as u64,
        episodes: c.episodes.len() as u64,
        terminated: c.transitions.iter().filter(|t| t.terminated).count() as u64,
        truncated: c.transitions.iter().filter(|t| t.truncated).count() as u64,
        actors,
        policy_versions,
        outliers,
        time_span: c.time_span,
        cut_off: c.truncated,
        meta: c.meta,
    })
}
