//! The format's vocabulary: the format tag, topics, schema names and their JSON Schemas, the
//! `pour` metadata record ([`LogMeta`]) and the one error type of reading and writing
//! ([`LogError`]). The messages are the serde forms of the project's own types,
//! [`pour_common::Transition`] and [`pour_common::Episode`]: there is no message type of the
//! log's own to keep in step with them.
use std::collections::BTreeMap;
use std::path::PathBuf;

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
    "truncated": {"type": "boolean", "description": "ended by timeout (absent in logs written before it was added: false)"},
    "policy_version": {"type": "integer"},
    "end": {"type": "array", "items": {"type": ["number", "null"]}, "description": "where the cup centre ended (y, z) relative to the box's top centre, m (absent in older logs)"},
    "end_omega": {"type": ["number", "null"], "description": "the cup's angular velocity at the end, rad/s (absent in older logs)"}
  },
  "required": ["actor", "episode", "seed", "objects", "outliers", "return", "steps", "policy_version"]
}"#;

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
