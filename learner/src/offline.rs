//! Learner-only training (`learner --from-dump FILE…`): trains any of the three algorithms on
//! the transitions of one or more logs or dumps (the MCAP format of `pour_replay::log`), with
//! no actors and no replay process, then writes a checkpoint that `actor eval` reads.
use std::path::{Path, PathBuf};
use std::time::Instant;

use pour_replay::buffer::{ReplayBuffer, ReplayConfig};
use pour_replay::log::{self, LogError};
use rand::SeedableRng;
use rand::rngs::StdRng;
use serde::Deserialize;
use tch::Device;

use crate::checkpoint::{self, TrainState};
use crate::{AgentConfig, LearnerError, algo};

/// Errors of offline training.
#[derive(Debug, thiserror::Error)]
pub enum OfflineError {
    /// A file does not read.
    #[error(transparent)]
    Log(#[from] LogError),
    /// Learning.
    #[error(transparent)]
    Learner(#[from] LearnerError),
    /// The data does not fit the agent (or the files each other).
    #[error("{0}")]
    Mismatch(String),
}

/// What an offline run did.
#[derive(Debug, Clone)]
pub struct OfflineSummary {
    /// Transitions loaded.
    pub transitions: u64,
    /// Updates done.
    pub updates: u64,
    /// The checkpoint written.
    pub checkpoint: PathBuf,
    /// Mean critic loss over the last 1000 updates.
    pub critic_loss_recent: f64,
    /// Wall time, s.
    pub wall_s: f64,
}

#[derive(Deserialize)]
struct AgentOnly {
    agent: AgentConfig,
}

/// The `[agent]` table of a run config's text.
pub fn agent_of(config_toml: &str) -> Result<AgentConfig, String> {
    toml::from_str::<AgentOnly>(config_toml)
        .map(|a| a.agent)
        .map_err(|e| e.to_string())
}

/// Trains `updates` updates on the files' transitions and writes `<run_dir>/checkpoints/latest`.
/// `config` is the agent to train; without one, the agent of the first file's recorded config.
pub fn train(
    files: &[PathBuf],
    config: Option<AgentConfig>,
    updates: u64,
    run_dir: &Path,
    mut progress: impl FnMut(u64, f64),
) -> Result<OfflineSummary, OfflineError> {
    let start = Instant::now();
    if files.is_empty() {
        return Err(OfflineError::Mismatch("no file given".into()));
    }
    let contents: Vec<log::LogContents> = files
        .iter()
        .map(|f| log::read(f, false))
        .collect::<Result<_, _>>()?;
    let first = &contents[0].meta;
    for (c, f) in contents.iter().zip(files).skip(1) {
        if c.meta.obs_mode != first.obs_mode || c.meta.action_dim != first.action_dim {
            return Err(OfflineError::Mismatch(format!(
                "{} holds {} transitions with actions of width {}, {} holds {} / {}",
                f.display(),
                c.meta.obs_mode,
                c.meta.action_dim,
                files[0].display(),
                first.obs_mode,
                first.action_dim
            )));
        }
    }
    let config = match config {
        Some(c) => c,
        None => agent_of(&first.config).map_err(|e| {
            OfflineError::Mismatch(format!(
                "{} records no usable agent config ({e}); pass --config",
                files[0].display()
            ))
        })?,
    };
    config.validate().map_err(LearnerError::from)?;
    if config.obs.name() != first.obs_mode {
        return Err(OfflineError::Mismatch(format!(
            "{} was recorded with observation mode {}, the config asks for {}: an agent can only learn from transitions of its own observation mode",
            files[0].display(),
            first.obs_mode,
            config.obs
        )));
    }
    let action_dim = config.algo.stored_action_dim(config.obs);
    if action_dim != first.action_dim || (config.algo.discrete() != (first.algo == "ddqn")) {
        return Err(OfflineError::Mismatch(format!(
            "{} holds {} actions (width {}), a {} agent needs {} actions (width {action_dim})",
            files[0].display(),
            first.algo,
            first.action_dim,
            config.algo,
            if config.algo.discrete() {
                "discrete"
            } else {
                "continuous"
            }
        )));
    }
    let total: usize = contents.iter().map(|c| c.transitions.len()).sum();
    if total < config.batch_size {
        return Err(OfflineError::Mismatch(format!(
            "{total} transitions, fewer than one batch of {}",
            config.batch_size
        )));
    }
    let mut buffer = ReplayBuffer::new(
        &ReplayConfig {
            capacity: total,
            ..Default::default()
        },
        config.obs.layout().dim(),
        action_dim,
    )
    .map_err(|e| OfflineError::Mismatch(e.to_string()))?;
    for c in &contents {
        for t in &c.transitions {
            buffer
                .push(t)
                .map_err(|e| OfflineError::Mismatch(e.to_string()))?;
        }
    }
    tch::set_num_threads(1);
    let mut agent = algo::build(&config, Device::Cpu)?;
    let mut rng = StdRng::seed_from_u64(config.seed);
    let mut batch = pour_common::Batch::default();
    let mut recent = std::collections::VecDeque::with_capacity(1000);
    for u in 1..=updates {
        buffer
            .sample_into(&mut batch, config.batch_size, &mut rng)
            .map_err(|e| OfflineError::Mismatch(e.to_string()))?;
        let l = agent.update(&batch)?;
        if recent.len() == 1000 {
            recent.pop_front();
        }
        recent.push_back(l.critic as f64);
        if u % 1000 == 0 || u == updates {
            progress(u, recent.iter().sum::<f64>() / recent.len() as f64);
        }
    }
    let checkpoint_dir = run_dir.join("checkpoints/latest");
    std::fs::create_dir_all(run_dir.join("checkpoints"))
        .map_err(|e| OfflineError::Mismatch(format!("creating {}: {e}", run_dir.display())))?;
    let state = TrainState {
        updates: agent.updates(),
        policy_version: agent.updates(),
        ..Default::default()
    };
    let run_toml = toml::to_string(&AgentOnlyOut { agent: &config }).unwrap_or_default();
    checkpoint::save(&checkpoint_dir, agent.as_ref(), &state, Some(&run_toml))?;
    Ok(OfflineSummary {
        transitions: total as u64,
        updates: agent.updates(),
        checkpoint: checkpoint_dir,
        critic_loss_recent: recent.iter().sum::<f64>() / recent.len().max(1) as f64,
        wall_s: start.elapsed().as_secs_f64(),
    })
}

#[derive(serde::Serialize)]
struct AgentOnlyOut<'a> {
    agent: &'a AgentConfig,
}
