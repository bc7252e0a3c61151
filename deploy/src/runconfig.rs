//! The run config: one TOML file (`deploy/pour.toml` by default, `--config FILE` otherwise),
//! resolved with the command line and written to `<run-dir>/config.toml`. Every field is
//! documented with its unit and default; unknown keys are refused.
use std::path::Path;

use anyhow::{Context, Result, bail};
use pour_actor::env::EnvConfig;
use pour_learner::AgentConfig;
use pour_replay::buffer::ReplayConfig;
use serde::{Deserialize, Serialize};

/// Training loop settings (thesis Algorithm 3.1, Table 3.1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    /// Most episodes in all ("epoch" 1000, Table 3.1).
    pub max_episodes: u64,
    /// Early stopping: stop when the score has not improved for this many episodes (200).
    pub patience: u64,
    /// Episodes averaged into the early-stopping score (mean training reward); ours: 100. (With
    /// 20 the score is so noisy that a lucky early window stops runs after 350–400 episodes.)
    pub score_window: usize,
    /// Transitions in the replay before the first update ("enough samples", Algorithm 3.1,
    /// line 11); ours: one batch, 64.
    pub learning_starts: usize,
    /// Updates per environment step once learning started (Algorithm 3.1: 1).
    pub updates_per_step: u32,
    /// Updates between weight publications to the actor(s); serial mode: 1 (the thesis's loop
    /// acts with the network it trains).
    pub weights_every: u64,
    /// Episodes between `checkpoints/latest` writes (ours: 50; also written at the end).
    pub checkpoint_every: u64,
    /// Distributed runs: updates between the learner's checkpoints (ours: 5000; also on
    /// shutdown).
    pub checkpoint_every_updates: u64,
    /// Distributed runs: batch requests the learner keeps in flight, so it never waits on one
    /// batch at a time (ours: 4).
    pub requests_in_flight: u64,
    /// Seed of the run: actors' episodes (with their id), replay sampling (Table 3.1: 0).
    pub seed: u64,
    /// libtorch intra-op threads (1: deterministic and lets runs go side by side).
    pub torch_threads: i32,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            max_episodes: 1000,
            patience: 200,
            score_window: 100,
            learning_starts: 64,
            updates_per_step: 1,
            weights_every: 1,
            checkpoint_every: 50,
            checkpoint_every_updates: 5000,
            requests_in_flight: 4,
            seed: 0,
            torch_threads: 1,
        }
    }
}

/// Which objects the actors train on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EnvSection {
    /// `training` or `testing` (thesis §3.5: training).
    pub setting: String,
    /// Shapes drawn from (one per episode): `cuboid`, `cylinder`, `sphere`.
    pub shapes: Vec<String>,
}

impl Default for EnvSection {
    fn default() -> Self {
        Self {
            setting: "training".into(),
            shapes: vec!["cuboid".into()],
        }
    }
}

/// The whole run config.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RunConfig {
    /// The agent: algorithm, observations, hyperparameters.
    pub agent: AgentConfig,
    /// The replay buffer.
    pub replay: ReplayConfig,
    /// The training loop.
    pub train: TrainConfig,
    /// The replay's rate limiter (distributed runs).
    pub limiter: pour_replay::limiter::LimiterConfig,
    /// The replay's transition log, dumps and prefill (distributed runs).
    pub log: pour_replay::logger::LogConfig,
    /// The environment's object set (every other environment number is the thesis's, see
    /// `actor/README.md`).
    pub env: EnvSection,
}

impl RunConfig {
    /// Reads a config file.
    pub fn load(path: &Path) -> Result<RunConfig> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("reading the config {}", path.display()))?;
        let c: RunConfig = toml::from_str(&text)
            .with_context(|| format!("parsing the config {}", path.display()))?;
        c.validate()?;
        Ok(c)
    }

    /// Checks every range.
    pub fn validate(&self) -> Result<()> {
        self.agent.validate()?;
        self.replay
            .validate()
            .map_err(|e| anyhow::anyhow!("replay: {e}"))?;
        let t = &self.train;
        if t.score_window == 0 || t.weights_every == 0 || t.checkpoint_every == 0 {
            bail!("train.score_window, weights_every and checkpoint_every must be at least 1");
        }
        if t.learning_starts < self.agent.batch_size {
            bail!(
                "train.learning_starts ({}) must be at least the batch size ({})",
                t.learning_starts,
                self.agent.batch_size
            );
        }
        if t.torch_threads < 1 {
            bail!("train.torch_threads must be at least 1");
        }
        self.env_config()?;
        Ok(())
    }

    /// The environment config this run's actors use.
    pub fn env_config(&self) -> Result<EnvConfig> {
        pour_actor::process::env_config(&self.env.setting, &self.env.shapes, self.agent.obs)
            .map_err(anyhow::Error::msg)
    }

    /// As TOML (what `config.toml` and checkpoints hold).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a RunConfig always serialises")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_default_config_is_the_default_and_round_trips() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("pour.toml");
        let shipped = RunConfig::load(&path).unwrap();
        assert_eq!(shipped, RunConfig::default());
        let back: RunConfig = toml::from_str(&shipped.to_toml()).unwrap();
        assert_eq!(back, shipped);
    }

    #[test]
    fn bad_configs_get_clear_errors() {
        let err = toml::from_str::<RunConfig>("[train]\npatients = 3").unwrap_err();
        assert!(err.to_string().contains("patients"), "{err}");
        let mut c = RunConfig::default();
        c.train.learning_starts = 10;
        let err = c.validate().unwrap_err().to_string();
        assert!(err.contains("learning_starts"), "{err}");
        let mut c = RunConfig::default();
        c.env.shapes = vec!["cone".into()];
        assert!(c.validate().is_err());
    }
}
