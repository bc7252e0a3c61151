//! The checkpoint format: one directory holding every network (safetensors, one file per store:
//! `policy.safetensors` is what actors and `actor eval` load), the agent's resolved config
//! (`agent.toml`), the training counters (`state.json`) and the run's resolved config
//! (`run.toml`, the whole [`pour_common::RunConfig`]).
//!
//! A checkpoint is written into `<dir>.tmp`; then the old `<dir>` is renamed to `<dir>.old`,
//! the new one to `<dir>`, and `<dir>.old` is removed. So a crash at any point leaves a whole
//! checkpoint at `<dir>` or, between the two renames, at `<dir>.old`, which [`resolve`] finds.
//! The learner adds its optimisers' state (`<name>.adam.safetensors`) through [`save_with`].
//!
//! This crate reads and writes the format; the learner decides which stores an agent has.
use std::fs;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use tch::nn::VarStore;

use crate::{AgentConfig, AgentError, Policy};

/// Training progress saved with the networks.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct TrainState {
    /// Updates done.
    pub updates: u64,
    /// Episodes finished.
    pub episodes: u64,
    /// Environment steps taken.
    pub env_steps: u64,
    /// Policy version published last.
    pub policy_version: u64,
    /// Best early-stopping score so far (mean training reward over the recent window).
    pub best_score: Option<f64>,
    /// Episodes since the best score improved (early stopping counts these).
    pub episodes_since_best: u64,
    /// Best greedy validation so far, (objects per episode not in the box, mean reward), when
    /// the run validates.
    pub best_validation: Option<[f64; 2]>,
    /// Validations run.
    pub validations: u64,
    /// Validations since the best one (early stopping with validation counts these too).
    pub validations_since_best: u64,
    /// The recent window of finished episodes, (outliers, reward), oldest first: a resumed run
    /// goes on with the window (and so the `metrics.csv` means and the reward-based early
    /// stopping) the stopped one had. Empty in checkpoints from before it was kept.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub recent: Vec<[f64; 2]>,
    /// Where the run's random streams stood ([`pour_common::stream`] positions) by name:
    /// `agent` (TD3's target noise), and in serial runs `explore` (the actor's exploration
    /// noise) and `sampler` (the replay's batch sampling). A resumed serial run puts them back,
    /// so it draws what the uninterrupted run would have. Empty in older checkpoints (the
    /// streams then start again).
    #[serde(skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub streams: std::collections::BTreeMap<String, u128>,
}

fn err(path: &Path, e: impl std::fmt::Display) -> AgentError {
    AgentError::Checkpoint {
        path: path.to_owned(),
        message: e.to_string(),
    }
}

/// Writes the stores (by file stem, policy first), the agent config, `state` and the run's
/// config text to the checkpoint directory `dir`, replacing it atomically.
pub fn save(
    dir: &Path,
    stores: &[(&str, &VarStore)],
    agent: &AgentConfig,
    state: &TrainState,
    run_config: &str,
) -> Result<(), AgentError> {
    save_with(dir, stores, agent, state, run_config, |_| Ok(()))
}

/// Where the checkpoint `dir` is: `dir` itself, or `<dir>.old` when a crash came between the
/// two renames of [`save_with`]; `None` when there is none.
pub fn resolve(dir: &Path) -> Option<PathBuf> {
    let old = PathBuf::from(format!("{}.old", dir.display()));
    if dir.join("state.json").exists() {
        Some(dir.to_owned())
    } else if old.join("state.json").exists() {
        Some(old)
    } else {
        None
    }
}

/// [`save`], with `extra` writing more files into the checkpoint before it replaces the old
/// one (the learner's optimiser state).
pub fn save_with(
    dir: &Path,
    stores: &[(&str, &VarStore)],
    agent: &AgentConfig,
    state: &TrainState,
    run_config: &str,
    extra: impl FnOnce(&Path) -> Result<(), AgentError>,
) -> Result<(), AgentError> {
    let tmp = PathBuf::from(format!("{}.tmp", dir.display()));
    if tmp.exists() {
        fs::remove_dir_all(&tmp).map_err(|e| err(&tmp, e))?;
    }
    fs::create_dir_all(&tmp).map_err(|e| err(&tmp, e))?;
    for (stem, vs) in stores {
        let file = tmp.join(format!("{stem}.safetensors"));
        vs.save(&file).map_err(|e| err(&file, e))?;
    }
    let config = toml::to_string(agent).map_err(|e| err(&tmp, e))?;
    fs::write(tmp.join("agent.toml"), config).map_err(|e| err(&tmp, e))?;
    let json = serde_json::to_string_pretty(state).map_err(|e| err(&tmp, e))?;
    fs::write(tmp.join("state.json"), json).map_err(|e| err(&tmp, e))?;
    fs::write(tmp.join("run.toml"), run_config).map_err(|e| err(&tmp, e))?;
    extra(&tmp)?;
    let old = PathBuf::from(format!("{}.old", dir.display()));
    if old.exists() {
        fs::remove_dir_all(&old).map_err(|e| err(&old, e))?;
    }
    if dir.exists() {
        fs::rename(dir, &old).map_err(|e| err(dir, e))?;
    }
    fs::rename(&tmp, dir).map_err(|e| err(dir, e))?;
    if old.exists() {
        fs::remove_dir_all(&old).map_err(|e| err(&old, e))?;
    }
    Ok(())
}

/// Loads each store from `<dir>/<stem>.safetensors`.
pub fn load_stores(dir: &Path, stores: Vec<(&str, &mut VarStore)>) -> Result<(), AgentError> {
    for (stem, vs) in stores {
        let file = dir.join(format!("{stem}.safetensors"));
        vs.load(&file).map_err(|e| err(&file, e))?;
    }
    Ok(())
}

/// The agent config of a checkpoint.
pub fn load_config(dir: &Path) -> Result<AgentConfig, AgentError> {
    let file = dir.join("agent.toml");
    let text = fs::read_to_string(&file).map_err(|e| err(&file, e))?;
    let config: AgentConfig = toml::from_str(&text).map_err(|e| err(&file, e))?;
    config.validate()?;
    Ok(config)
}

/// The training counters of a checkpoint.
pub fn load_state(dir: &Path) -> Result<TrainState, AgentError> {
    let file = dir.join("state.json");
    let text = fs::read_to_string(&file).map_err(|e| err(&file, e))?;
    serde_json::from_str(&text).map_err(|e| err(&file, e))
}

/// The policy of a checkpoint, for acting (`actor eval`).
pub fn load_policy(dir: &Path) -> Result<Policy, AgentError> {
    let config = load_config(dir)?;
    let state = load_state(dir)?;
    let mut policy = Policy::new(&config)?;
    policy.load_file(&dir.join("policy.safetensors"), state.policy_version)?;
    Ok(policy)
}
