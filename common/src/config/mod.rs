//! The one run config: a TOML file (`deploy/pour.toml` by default), resolved with the command
//! line, written to `<run-dir>/config.toml` and read whole by every process of the run (actors,
//! replay, learner, supervisor) and recorded in every checkpoint. Every section refuses unknown
//! keys; every field's doc gives its unit, default and source (the thesis, its code, or "ours").
//!
//! | section | what | read by |
//! |---|---|---|
//! | `[agent]` | algorithm, observations, networks, learning numbers | actors (policy), learner, replay (layout) |
//! | `[explore]` | exploration noise, ε, warm-up | actors |
//! | `[replay]` | buffer capacity, prioritized replay | replay, serial and offline training |
//! | `[limiter]` | the replay's rate limiter | replay, actors (their window) |
//! | `[train]` | episodes, early stopping, checkpoints, seeds | everyone |
//! | `[log]` | the MCAP transition log, dumps, prefill | replay, serial training |
//! | `[env]` | scene, arm, rewards, sensors, the objects episodes draw from | actors |
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

mod agent;
mod env;
mod explore;
mod replay;
mod train;

pub use agent::{AgentConfig, DdpgConfig, DdqnConfig, NetConfig, Td3Config};
pub use env::{
    AmountConfig, AmountCredit, ArmParams, Cam1Config, Cam2Config, Cam2Exposure,
    DEFAULT_TOOL_LENGTH, EnvConfig, ObjectsConfig, RewardConfig, SceneConfig, Setting, Shape,
    TESTING_AMOUNTS, TESTING_SIDES, THESIS_DELTA_OMEGA_MAX, TRAINING_AMOUNTS, TRAINING_SIDES,
};
pub use explore::{EpsilonDecay, ExploreConfig, NoiseConfig};
pub use replay::{LimiterConfig, LogConfig, ReplayConfig};
pub use train::{TrainConfig, ValidationPiles};

/// Why a config could not be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("reading the config {path}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// The text is not a valid run config (syntax, an unknown key, a wrong type).
    #[error("parsing the config {path}")]
    Parse {
        /// The file (or `<text>`).
        path: PathBuf,
        /// The cause.
        #[source]
        source: toml::de::Error,
    },
    /// A value is out of its documented range.
    #[error("invalid config [{section}]: {reason}")]
    Invalid {
        /// The section (`agent`, `train`, …).
        section: &'static str,
        /// What is wrong.
        reason: String,
    },
}

impl ConfigError {
    /// An out-of-range value in `section`.
    pub fn invalid(section: &'static str, reason: impl Into<String>) -> ConfigError {
        ConfigError::Invalid {
            section,
            reason: reason.into(),
        }
    }
}

/// The whole run config.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RunConfig {
    /// The agent: algorithm, observations, hyperparameters.
    pub agent: AgentConfig,
    /// How actors explore.
    pub explore: ExploreConfig,
    /// The replay buffer.
    pub replay: ReplayConfig,
    /// The training loop.
    pub train: TrainConfig,
    /// The replay's rate limiter (distributed runs).
    pub limiter: LimiterConfig,
    /// The transition log, dumps and prefill.
    pub log: LogConfig,
    /// The environment: scene, arm, rewards, sensors, objects (its `obs` is the agent's; see
    /// [`RunConfig::env_config`]).
    pub env: EnvConfig,
}

impl RunConfig {
    /// Reads and checks a config file.
    pub fn load(path: &Path) -> Result<RunConfig, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            path: path.to_owned(),
            source,
        })?;
        RunConfig::parse(&text, path)
    }

    /// Parses and checks a config's text (`origin` names it in errors).
    pub fn parse(text: &str, origin: &Path) -> Result<RunConfig, ConfigError> {
        let c: RunConfig = toml::from_str(text).map_err(|source| ConfigError::Parse {
            path: origin.to_owned(),
            source,
        })?;
        c.validate()?;
        Ok(c)
    }

    /// The run directory's resolved config ([`crate::RunDir::config`]; its one writer is
    /// [`crate::RunDir::write_config`]).
    pub fn load_run(run_dir: &Path) -> Result<RunConfig, ConfigError> {
        RunConfig::load(&crate::RunDir::new(run_dir).config())
    }

    /// The thesis's numbers as they stand (`deploy/thesis.toml`): its tables' learning numbers
    /// with no reward scaling, OU exploration from a zero state every episode, no warm-up, no
    /// exploring starts, the output layers initialised like the others, Double-DQN's target
    /// copied every 2 updates with no bias for the still action, and `checkpoints/best`
    /// and early stopping on the training reward (no validation, from the first episode). The environment is the
    /// task's (`[env]` defaults, the same for every preset).
    pub fn thesis() -> RunConfig {
        let ours = AgentConfig::default();
        let mut c = RunConfig {
            agent: AgentConfig {
                reward_scale: 1.0,
                action_l2: 0.0,
                // Table 3.4's Double-DQN numbers, kept in one place.
                ..AgentConfig::thesis(ours.algo, ours.obs)
            },
            explore: ExploreConfig::thesis(),
            ..RunConfig::default()
        };
        c.agent.net.output_init = 0.0;
        c.replay.timeouts_terminal = true;
        c.train.validate_every = 0;
        c.train.validate_every_s = 0.0;
        // The thesis's early stopping may end a run at any episode.
        c.train.min_episodes = 0;
        c
    }

    /// The requested-amount task's preset (`deploy/amount.toml`, issue 35): the defaults with
    /// the agent on the observation mode `amount`, steering Δω up to the task's
    /// `delta_omega_max`, and objects of friction 0.3 (**deviation**, this task only: ice's
    /// 0.06 pile leaves the cup as one avalanche past ~90°, 16 of 30 objects within one step,
    /// which no request can stop; at 0.3 it trickles out 1–4 objects a step).
    pub fn amount() -> RunConfig {
        let mut c = RunConfig::default();
        c.agent.obs = crate::ObsMode::Amount;
        c.agent.omega_bound = c.env.amount.delta_omega_max;
        c.env.scene.object_friction = 0.3;
        c
    }

    /// The thesis's public code's values where they differ from its text (REFERENCE.md §2).
    pub fn thesis_code(algo: crate::Algo, obs: crate::ObsMode) -> RunConfig {
        let agent = AgentConfig::thesis_code(algo, obs);
        RunConfig {
            explore: ExploreConfig::thesis_code(agent.action_bound),
            agent,
            ..RunConfig::default()
        }
    }

    /// Checks every range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.agent.validate()?;
        self.explore.validate()?;
        self.replay.validate()?;
        self.limiter.validate()?;
        self.log.validate()?;
        self.train.validate(self.agent.batch_size)?;
        self.env.validate()?;
        let amount = self.env.amount.delta_omega_max;
        if self.agent.obs == crate::ObsMode::Amount && self.agent.omega_bound != amount {
            return Err(ConfigError::invalid(
                "agent",
                format!(
                    "the amount task's agent steers Δω as far as the task allows: set [agent] \
                     omega_bound = {amount} (= [env.amount] delta_omega_max; it is {}), or start \
                     from deploy/amount.toml",
                    self.agent.omega_bound
                ),
            ));
        }
        Ok(())
    }

    /// The environment of this run's actors: `[env]`, observing the agent's mode.
    pub fn env_config(&self) -> EnvConfig {
        EnvConfig {
            obs: self.agent.obs,
            ..self.env.clone()
        }
    }

    /// As TOML (what `config.toml` and checkpoints hold).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a RunConfig always serialises")
    }
}

/// The keys whose values differ between two configs (any serialisable config: a whole
/// [`RunConfig`], an [`AgentConfig`]), as `key: a's vs b's` with dotted paths for nested tables,
/// in key order; empty when they are the same. Compared through their written TOML, so an f32
/// reads as a config file writes it (0.01, not 0.009999999776482582).
pub fn differences<T: Serialize>(a: &T, b: &T) -> Vec<String> {
    fn walk(prefix: &str, a: &toml::Value, b: &toml::Value, out: &mut Vec<String>) {
        match (a, b) {
            (toml::Value::Table(x), toml::Value::Table(y)) => {
                let mut keys: Vec<&String> = x.keys().chain(y.keys()).collect();
                keys.sort();
                keys.dedup();
                for k in keys {
                    let key = if prefix.is_empty() {
                        k.clone()
                    } else {
                        format!("{prefix}.{k}")
                    };
                    match (x.get(k), y.get(k)) {
                        (Some(a), Some(b)) => walk(&key, a, b, out),
                        (a, b) => out.push(format!(
                            "{key}: {} vs {}",
                            a.map_or("absent".into(), ToString::to_string),
                            b.map_or("absent".into(), ToString::to_string)
                        )),
                    }
                }
            }
            (a, b) if a != b => out.push(format!("{prefix}: {a} vs {b}")),
            _ => {}
        }
    }
    let value = |c: &T| {
        toml::to_string(c)
            .ok()
            .and_then(|t| toml::from_str::<toml::Value>(&t).ok())
    };
    let mut out = Vec::new();
    if let (Some(a), Some(b)) = (value(a), value(b)) {
        walk("", &a, &b, &mut out);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_default_config_is_the_default_and_round_trips() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/pour.toml");
        let shipped = RunConfig::load(&path).unwrap();
        assert_eq!(shipped, RunConfig::default());
        let back: RunConfig = toml::from_str(&shipped.to_toml()).unwrap();
        assert_eq!(back, shipped);
    }

    #[test]
    fn the_shipped_amount_config_is_the_default_on_the_amount_task() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/amount.toml");
        let shipped = RunConfig::load(&path).unwrap();
        let want = RunConfig::amount();
        assert_eq!(shipped, want);
        assert_eq!(want.env.scene.object_friction, 0.3);
        // The default agent's Δω bound on the amount task is refused, with what to do.
        let mut slow = want.clone();
        slow.agent.omega_bound = 0.1;
        let err = slow.validate().unwrap_err().to_string();
        assert!(
            err.contains("omega_bound = 1") && err.contains("amount.toml"),
            "{err}"
        );
    }

    #[test]
    fn the_shipped_thesis_preset_is_the_thesis_numbers() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/thesis.toml");
        let shipped = RunConfig::load(&path).unwrap();
        assert_eq!(shipped, RunConfig::thesis());
        let t = RunConfig::thesis();
        assert_eq!(t.agent.reward_scale, 1.0);
        assert_eq!((t.agent.td3.actor_lr, t.agent.td3.tau), (2.5e-5, 0.01));
        assert_eq!((t.explore.warmup_steps, t.explore.random_starts), (0, 0.0));
        assert_eq!((t.train.validate_every, t.train.min_episodes), (0, 0));
        assert_eq!(
            (t.agent.ddqn.target_update_every, t.agent.ddqn.still_bias),
            (2, 0.0)
        );
    }

    #[test]
    fn bad_configs_get_clear_errors() {
        let origin = Path::new("<test>");
        let err = RunConfig::parse("[train]\npatients = 3", origin).unwrap_err();
        let chain = format!("{err}: {}", std::error::Error::source(&err).unwrap());
        assert!(chain.contains("patients"), "{chain}");
        let mut c = RunConfig::default();
        c.train.learning_starts = 10;
        let err = c.validate().unwrap_err().to_string();
        assert!(err.contains("learning_starts"), "{err}");
        let err = RunConfig::parse("[env]\nshapes = [\"cone\"]", origin).unwrap_err();
        let chain = format!("{err}: {}", std::error::Error::source(&err).unwrap());
        assert!(chain.contains("cone"), "{chain}");
        let err = RunConfig::parse("[env]\nshapes = []", origin).unwrap_err();
        assert!(err.to_string().contains("shapes"), "{err}");
    }

    #[test]
    fn the_thesis_code_preset_differs_where_reference_says() {
        let c = RunConfig::thesis_code(crate::Algo::Td3, crate::ObsMode::NonvisualKappa);
        assert_eq!((c.agent.td3.tau, c.explore.warmup_steps), (0.001, 1000));
        c.validate().unwrap();
    }

    #[test]
    fn differences_name_each_key_with_both_values() {
        let a = RunConfig::default();
        assert!(differences(&a, &a).is_empty());
        let mut b = a.clone();
        b.train.seed = 3;
        b.agent.td3.tau = 0.02;
        assert_eq!(
            differences(&a, &b),
            vec!["agent.td3.tau: 0.01 vs 0.02", "train.seed: 0 vs 3"]
        );
    }
}
