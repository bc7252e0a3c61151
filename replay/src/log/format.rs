//! The format's vocabulary: the format tag, topics, schema names and their JSON Schemas, the
//! message types as they are encoded (JSON), the `pour` metadata record ([`LogMeta`]) and the
//! one error type of reading and writing ([`LogError`]).
use std::collections::BTreeMap;
use std::path::PathBuf;

use pour_common::Transition;
use serde::{Deserialize, Serialize};

/// The format tag in the metadata.
pub const FORMAT: &str = "pour.log.v1";
/// Topic of transitions.
pub const TRANSITIONS: &str = "/pour/transitions";
/// Topic of episode summaries.
pub const EPISODES: &str = "/pour/episodes";
/// Name of the metadata record that describes the file ([`LogMeta`]).
pub const METADATA: &str = "pour";
/// Schema name of the transitions topic (the `title` of [`TRANSITION_SCHEMA`]).
pub const TRANSITION_SCHEMA_NAME: &str = "pour.Transition";
/// Schema name of the episodes topic (the `title` of [`EPISODE_SCHEMA`]).
pub const EPISODE_SCHEMA_NAME: &str = "pour.Episode";
/// Encoding of both schemas.
pub const SCHEMA_ENCODING: &str = "jsonschema";
/// Encoding of every message.
pub const MESSAGE_ENCODING: &str = "json";

/// JSON Schema of a transition message.
pub const TRANSITION_SCHEMA: &str = r#"{
  "title": "pour.Transition",
  "description": "One environment step as the replay stored it.",
  "type": "object",
  "properties": {
    "actor": {"type": "integer", "description": "actor id"},
    "episode": {"type": "integer", "description": "the actor's episode counter"},
    "step": {"type": "integer", "description": "step within the episode, from 0"},
    "policy_version": {"type": "integer", "description": "weights version that chose the action"},
    "obs": {"type": "array", "items": {"type": "number"}, "description": "observation before the step (layout of obs_mode)"},
    "action": {"type": "array", "items": {"type": "number"}, "description": "dy, dz in m (and domega in rad/s), or the discrete index"},
    "reward": {"type": "number"},
    "next_obs": {"type": "array", "items": {"type": "number"}},
    "terminated": {"type": "boolean", "description": "ended by itself: bootstrap cut"},
    "truncated": {"type": "boolean", "description": "cut off by the step limit"}
  },
  "required": ["actor", "episode", "step", "policy_version", "obs", "action", "reward", "next_obs", "terminated", "truncated"]
}"#;

/// JSON Schema of an episode summary.
pub const EPISODE_SCHEMA: &str = r#"{
  "title": "pour.Episode",
  "description": "One finished episode, as its actor saw it.",
  "type": "object",
  "properties": {
    "actor": {"type": "integer"},
    "episode": {"type": "integer"},
    "seed": {"type": "integer", "description": "the episode's reset seed"},
    "setting": {"type": "string", "description": "training or testing"},
    "objects": {"type": "integer"},
    "side": {"type": "number", "description": "object size, m"},
    "in_box": {"type": "integer"},
    "in_cup": {"type": "integer"},
    "outliers": {"type": "integer"},
    "return": {"type": "number", "description": "sum of rewards"},
    "steps": {"type": "integer"},
    "policy_version": {"type": "integer"}
  },
  "required": ["actor", "episode", "seed", "objects", "outliers", "return", "steps", "policy_version"]
}"#;

/// A transition message.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TransitionMsg {
    /// Actor id.
    pub actor: u32,
    /// Episode counter.
    pub episode: u64,
    /// Step.
    pub step: u32,
    /// Policy version.
    pub policy_version: u64,
    /// Observation.
    pub obs: Vec<f32>,
    /// Action.
    pub action: Vec<f32>,
    /// Reward.
    pub reward: f32,
    /// Next observation.
    pub next_obs: Vec<f32>,
    /// Terminated.
    pub terminated: bool,
    /// Truncated.
    pub truncated: bool,
}

impl From<&Transition> for TransitionMsg {
    fn from(t: &Transition) -> Self {
        TransitionMsg {
            actor: t.actor,
            episode: t.episode,
            step: t.step,
            policy_version: t.policy_version,
            obs: t.obs.clone(),
            action: t.action.clone(),
            reward: t.reward,
            next_obs: t.next_obs.clone(),
            terminated: t.terminated,
            truncated: t.truncated,
        }
    }
}

impl From<TransitionMsg> for Transition {
    fn from(m: TransitionMsg) -> Self {
        Transition {
            obs: m.obs,
            action: m.action,
            reward: m.reward,
            next_obs: m.next_obs,
            terminated: m.terminated,
            truncated: m.truncated,
            actor: m.actor,
            episode: m.episode,
            step: m.step,
            policy_version: m.policy_version,
        }
    }
}

/// An episode summary message.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct EpisodeMsg {
    /// Actor id.
    pub actor: u32,
    /// Episode counter.
    pub episode: u64,
    /// Reset seed.
    pub seed: u64,
    /// training or testing.
    #[serde(default)]
    pub setting: String,
    /// Objects.
    pub objects: u32,
    /// Object size, m.
    #[serde(default)]
    pub side: f32,
    /// In the box.
    #[serde(default)]
    pub in_box: u32,
    /// Left in the cup.
    #[serde(default)]
    pub in_cup: u32,
    /// Outliers.
    pub outliers: u32,
    /// Sum of rewards.
    #[serde(rename = "return")]
    pub return_: f32,
    /// Steps.
    pub steps: u32,
    /// Policy version at the episode's end.
    pub policy_version: u64,
}

/// What a file is about (its `pour` metadata record).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LogMeta {
    /// `log` or `dump`.
    pub kind: String,
    /// Observation mode name.
    pub obs_mode: String,
    /// Algorithm name.
    pub algo: String,
    /// Observation width.
    pub obs_dim: usize,
    /// Stored action width.
    pub action_dim: usize,
    /// The run's resolved config (TOML).
    pub config: String,
}

impl LogMeta {
    /// The metadata record's entries, `format` included.
    pub(super) fn to_map(&self) -> BTreeMap<String, String> {
        BTreeMap::from([
            ("format".into(), FORMAT.into()),
            ("kind".into(), self.kind.clone()),
            ("obs_mode".into(), self.obs_mode.clone()),
            ("algo".into(), self.algo.clone()),
            ("obs_dim".into(), self.obs_dim.to_string()),
            ("action_dim".into(), self.action_dim.to_string()),
            ("config".into(), self.config.clone()),
        ])
    }

    /// Reads the metadata record's entries; refuses another `format`.
    pub(super) fn from_map(m: &BTreeMap<String, String>) -> Result<LogMeta, String> {
        let get = |k: &str| {
            m.get(k)
                .cloned()
                .ok_or_else(|| format!("metadata lacks {k:?}"))
        };
        if get("format")? != FORMAT {
            return Err(format!(
                "format {:?}, this reader knows {FORMAT:?}",
                get("format")?
            ));
        }
        let num = |k: &str| -> Result<usize, String> {
            get(k)?
                .parse()
                .map_err(|_| format!("metadata {k:?} is not a number"))
        };
        Ok(LogMeta {
            kind: get("kind")?,
            obs_mode: get("obs_mode")?,
            algo: get("algo")?,
            obs_dim: num("obs_dim")?,
            action_dim: num("action_dim")?,
            config: m.get("config").cloned().unwrap_or_default(),
        })
    }
}

/// Errors reading or writing the format; every bad file gets one of these, never a panic.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    /// I/O.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// Not an MCAP file at all.
    #[error("{path}: not an MCAP file ({detail})")]
    NotMcap {
        /// The file.
        path: PathBuf,
        /// What the reader said.
        detail: String,
    },
    /// An MCAP file, but not one of ours (no `pour` metadata, or another format).
    #[error("{path}: not a pour log or dump: {detail}")]
    Foreign {
        /// The file.
        path: PathBuf,
        /// Why.
        detail: String,
    },
    /// A channel of ours with another schema than this reader knows.
    #[error(
        "{path}: topic {topic} has schema {schema:?} ({encoding}), expected {expected:?} (jsonschema)"
    )]
    WrongSchema {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// Its schema name.
        schema: String,
        /// Its encoding.
        encoding: String,
        /// The schema this reader knows.
        expected: String,
    },
    /// A message that does not decode.
    #[error("{path}: message {index} on {topic} does not decode: {detail}")]
    BadMessage {
        /// The file.
        path: PathBuf,
        /// Message index in the file.
        index: u64,
        /// Topic.
        topic: String,
        /// Why.
        detail: String,
    },
    /// The file ends early (a crashed writer); `complete` messages came before the break.
    #[error(
        "{path}: cut off after {complete} complete messages ({detail}); `replay recover` makes a valid file of them"
    )]
    Truncated {
        /// The file.
        path: PathBuf,
        /// Messages readable before the break.
        complete: u64,
        /// What the reader said.
        detail: String,
    },
    /// The writer failed.
    #[error("{path}: writing MCAP: {detail}")]
    Write {
        /// The file.
        path: PathBuf,
        /// Why.
        detail: String,
    },
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_schema_names_are_the_schemas_titles() {
        for (name, schema) in [
            (TRANSITION_SCHEMA_NAME, TRANSITION_SCHEMA),
            (EPISODE_SCHEMA_NAME, EPISODE_SCHEMA),
        ] {
            let v: serde_json::Value = serde_json::from_str(schema).unwrap();
            assert_eq!(v["title"], name);
        }
    }
}
