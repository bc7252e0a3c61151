//! The project's one data format, for transition logs, replay dumps and offline datasets: MCAP
//! with zstd chunks, JSON messages described by JSON Schema (`jsonschema` + `json`), which
//! Foxglove and the Python `mcap` reader decode without code of ours.
//!
//! | topic | schema | one message per |
//! |---|---|---|
//! | `/pour/transitions` | `pour.Transition` | transition the replay accepted |
//! | `/pour/episodes` | `pour.Episode` | episode an actor finished |
//!
//! and one metadata record `pour` (written first, so a cut-off file still has it): `format`
//! (`pour.log.v1`), `kind` (`log` or `dump`), `obs_mode`, `algo`, `obs_dim`, `action_dim` and
//! `config` (the run's resolved TOML). Field names and units: [`TRANSITION_SCHEMA`],
//! [`EPISODE_SCHEMA`] and `docs/data-format.md`.
//!
//! Floats are written with the shortest representation that reads back as the same f32, so a
//!
//! Inside, one file each: `format` (names, schemas, message types, the metadata record and
//! [`LogError`]), `writer` ([`LogWriter`], [`dump`]), `reader` ([`read`], [`recover`]) and
//! `inspect` ([`inspect`]). Callers use the items re-exported here.
mod format;
mod inspect;
mod reader;
mod writer;

pub use format::{
    EPISODE_SCHEMA, EPISODE_SCHEMA_NAME, EPISODES, FORMAT, LogError, LogMeta, MESSAGE_ENCODING,
    METADATA, SCHEMA_ENCODING, TRANSITION_SCHEMA, TRANSITION_SCHEMA_NAME, TRANSITIONS,
};
pub use inspect::{Inspection, inspect};
pub use reader::{LogContents, read, read_bytes, recover};
pub use writer::{LogWriter, dump};
