//! The replay's sections of the run config: the buffer (`[replay]`), the rate limiter
//! (`[limiter]`, distributed runs) and the transition log, dumps and prefill (`[log]`).
use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use super::ConfigError;

/// How the replay buffer stores and samples (TOML table `[replay]` of a run config).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ReplayConfig {
    /// Transitions held (count); default 1 000 000, the thesis's replay size (Table 3.1). Once
    /// full, the oldest transition is overwritten. All memory is allocated for this many at
    /// start-up.
    pub capacity: usize,
    /// Sample by proportional prioritized replay instead of uniformly; default false (the
    /// thesis samples uniformly). Priorities come from the learner's TD errors.
    pub prioritized: bool,
    /// Priority exponent α in `P(i) = p_i^α / Σ_k p_k^α` (dimensionless, 0 ≤ α ≤ 1); default
    /// 0.6, the value Schaul et al. found best for proportional replay. 0 is uniform, 1 fully
    /// proportional. Only read when `prioritized`.
    pub alpha: f64,
    /// Importance-sampling exponent β at the start of training (dimensionless, 0 ≤ β₀ ≤ 1);
    /// default 0.4 (Schaul et al., proportional variant). β anneals linearly to 1 so the bias
    /// of prioritized sampling is fully corrected by the end. Only read when `prioritized`.
    pub beta0: f64,
    /// Sampled batches (learner updates) over which β anneals from `beta0` to 1 (count);
    /// default 100 000. 0 means β = 1 from the first batch. Only read when `prioritized`.
    pub beta_updates: u64,
    /// Added to `|δ|` to make a priority, `p = |δ| + ε` (same unit as the TD error, > 0);
    /// default 1e-6, so a transition with zero TD error can still be drawn.
    pub epsilon: f64,
    /// Whether a timeout's last transition is served as the episode's end (bootstrap cut), as
    /// the thesis's "done" includes the timeout. Default true. The environment pays the
    /// settlement (the counts, −200) at a timeout and the episode is over, so bootstrapping
    /// from its next state would add a second settlement that never comes; and the time left
    /// is not in the observation, so no state can tell a timeout is near. The stored
    /// transition keeps `terminated` false and `truncated` true (logs, dumps); only the
    /// batches differ.
    pub timeouts_terminal: bool,
}

impl Default for ReplayConfig {
    fn default() -> Self {
        ReplayConfig {
            capacity: 1_000_000,
            prioritized: false,
            alpha: 0.6,
            beta0: 0.4,
            beta_updates: 100_000,
            epsilon: 1e-6,
            timeouts_terminal: true,
        }
    }
}

impl ReplayConfig {
    /// Checks the ranges documented on each field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let bad = |msg: String| Err(ConfigError::invalid("replay", msg));
        if self.capacity == 0 {
            return bad("replay capacity must be at least 1".into());
        }
        if !(0.0..=1.0).contains(&self.alpha) {
            return bad(format!(
                "replay alpha must be in [0, 1], got {}",
                self.alpha
            ));
        }
        if !(0.0..=1.0).contains(&self.beta0) {
            return bad(format!(
                "replay beta0 must be in [0, 1], got {}",
                self.beta0
            ));
        }
        if !(self.epsilon.is_finite() && self.epsilon > 0.0) {
            return bad(format!(
                "replay epsilon must be finite and > 0, got {}",
                self.epsilon
            ));
        }
        Ok(())
    }
}

impl LimiterConfig {
    /// Checks the values.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.actor_retain < self.actor_window.max(1) {
            return Err(ConfigError::invalid(
                "limiter",
                format!(
                    "limiter actor_retain ({}) must be at least actor_window ({})",
                    self.actor_retain, self.actor_window
                ),
            ));
        }
        Ok(())
    }
}

impl LogConfig {
    /// Checks the values.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if !(self.flush_every_s.is_finite()
            && self.flush_every_s > 0.0
            && self.flush_every_s <= 60.0)
        {
            return Err(ConfigError::invalid(
                "log",
                format!(
                    "log flush_every_s must be in (0, 60] s, got {}",
                    self.flush_every_s
                ),
            ));
        }
        Ok(())
    }
}

/// Rate limiter settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LimiterConfig {
    /// Whether the ratio is enforced (default true; off measures actor-side scaling).
    pub enabled: bool,
    /// Transitions sampled per transition inserted (default 64: one batch of 64 per step).
    pub samples_per_insert: f64,
    /// Slack, in batches, either way before sampling or inserting waits (default 8).
    pub tolerance_batches: f64,
    /// Transitions an actor may have sent that the limiter has not admitted yet; beyond this it
    /// waits (default 64: the lag of a throttled actor's data stays small).
    pub actor_window: u64,
    /// Transitions an actor keeps until the replay has made them durable (written to its log
    /// and flushed), to send them again if the replay restarts (default 16 384). At the bound
    /// the actor waits for the replay, as it does for the window. With the log off, admitted
    /// transitions count as kept: a crashed replay's memory is then lost (and counted).
    pub actor_retain: u64,
}

impl Default for LimiterConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            samples_per_insert: 64.0,
            tolerance_batches: 8.0,
            actor_window: 64,
            actor_retain: 16_384,
        }
    }
}

/// Log, dump and prefill settings (`[log]` of a run config).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LogConfig {
    /// Write the transition log (default true).
    pub enabled: bool,
    /// Start a new file once one holds this many bytes (default 256 MiB).
    pub rotate_bytes: u64,
    /// Uncompressed bytes per zstd chunk (default 1 MiB): a crash loses at most the chunk
    /// being filled.
    pub chunk_bytes: u64,
    /// Messages queued for the writer thread before new ones are dropped and counted
    /// (default 65 536).
    pub queue: usize,
    /// Write the buffer's contents to `<run-dir>/dumps/` when the replay stops (default true).
    pub dump_on_exit: bool,
    /// Logs or dumps whose transitions the replay loads before serving (default none).
    pub prefill: Vec<PathBuf>,
    /// Longest time a logged transition waits before its chunk is written to the file
    /// (default 1 s). Only then does it count as durable: the replay acknowledges it, and
    /// the actors forget it (they send what is not durable again after a replay restart).
    pub flush_every_s: f64,
    /// fsync each flushed chunk (and each new file's folder entry) before it counts as
    /// durable (default true): an acknowledged transition then survives a power cut, not
    /// only a process crash. Off, a chunk is durable once write(2) returns (the page cache
    /// holds it): faster on slow disks, lost with the machine's power.
    pub fsync: bool,
}

impl Default for LogConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            rotate_bytes: 256 << 20,
            chunk_bytes: 1 << 20,
            queue: 65_536,
            dump_on_exit: true,
            prefill: Vec::new(),
            flush_every_s: 1.0,
            fsync: true,
        }
    }
}
