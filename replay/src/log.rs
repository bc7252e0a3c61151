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
//! round trip is bit-identical.
use std::collections::BTreeMap;
use std::fs::File;
use std::path::{Path, PathBuf};

use mcap::records::{MessageHeader, Metadata, Record};
use mcap::{Compression, MessageStream, WriteOptions};
use pour_common::Transition;
use serde::{Deserialize, Serialize};

/// The format tag in the metadata.
pub const FORMAT: &str = "pour.log.v1";
/// Topic of transitions.
pub const TRANSITIONS: &str = "/pour/transitions";
/// Topic of episode summaries.
pub const EPISODES: &str = "/pour/episodes";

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
    fn to_map(&self) -> BTreeMap<String, String> {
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

    fn from_map(m: &BTreeMap<String, String>) -> Result<LogMeta, String> {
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

/// Writes one MCAP file of the format; rotate by starting a new one.
pub struct LogWriter {
    path: PathBuf,
    writer: mcap::Writer<File>,
    transitions: u16,
    episodes: u16,
    seq: u32,
    /// Transitions written.
    pub transitions_written: u64,
    /// Episodes written.
    pub episodes_written: u64,
}

fn now_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

impl LogWriter {
    /// Creates `path` with the `pour` metadata and both channels. `chunk_bytes` bounds what a
    /// crash can lose (the chunk being filled).
    pub fn create(path: &Path, meta: &LogMeta, chunk_bytes: u64) -> Result<LogWriter, LogError> {
        let werr = |e: mcap::McapError| LogError::Write {
            path: path.to_owned(),
            detail: e.to_string(),
        };
        // Unbuffered: each finished chunk goes to the file in one write, so a killed process
        // leaves every finished chunk readable.
        let file = File::create(path).map_err(|source| LogError::Io {
            path: path.to_owned(),
            source,
        })?;
        let mut writer = WriteOptions::new()
            .compression(Some(Compression::Zstd))
            .compression_threads(1)
            .chunk_size(Some(chunk_bytes))
            .profile("")
            .library("pour")
            .create(file)
            .map_err(werr)?;
        writer
            .write_metadata(&Metadata {
                name: "pour".into(),
                metadata: meta.to_map(),
            })
            .map_err(werr)?;
        let ts = writer
            .add_schema(
                "pour.Transition",
                "jsonschema",
                TRANSITION_SCHEMA.as_bytes(),
            )
            .map_err(werr)?;
        let es = writer
            .add_schema("pour.Episode", "jsonschema", EPISODE_SCHEMA.as_bytes())
            .map_err(werr)?;
        let transitions = writer
            .add_channel(ts, TRANSITIONS, "json", &BTreeMap::new())
            .map_err(werr)?;
        let episodes = writer
            .add_channel(es, EPISODES, "json", &BTreeMap::new())
            .map_err(werr)?;
        Ok(LogWriter {
            path: path.to_owned(),
            writer,
            transitions,
            episodes,
            seq: 0,
            transitions_written: 0,
            episodes_written: 0,
        })
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn write(&mut self, channel: u16, data: &[u8]) -> Result<(), LogError> {
        let t = now_ns();
        self.writer
            .write_to_known_channel(
                &MessageHeader {
                    channel_id: channel,
                    sequence: self.seq,
                    log_time: t,
                    publish_time: t,
                },
                data,
            )
            .map_err(|e| LogError::Write {
                path: self.path.clone(),
                detail: e.to_string(),
            })?;
        self.seq = self.seq.wrapping_add(1);
        Ok(())
    }

    /// Appends a transition.
    pub fn transition(&mut self, t: &Transition) -> Result<(), LogError> {
        let json = serde_json::to_vec(&TransitionMsg::from(t)).expect("plain data serialises");
        self.write(self.transitions, &json)?;
        self.transitions_written += 1;
        Ok(())
    }

    /// Appends an episode summary.
    pub fn episode(&mut self, e: &EpisodeMsg) -> Result<(), LogError> {
        let json = serde_json::to_vec(e).expect("plain data serialises");
        self.write(self.episodes, &json)?;
        self.episodes_written += 1;
        Ok(())
    }

    /// Bytes on disk so far (finished chunks).
    pub fn bytes_on_disk(&self) -> u64 {
        std::fs::metadata(&self.path).map_or(0, |m| m.len())
    }

    /// Writes the summary and footer.
    pub fn finish(mut self) -> Result<PathBuf, LogError> {
        self.writer.finish().map_err(|e| LogError::Write {
            path: self.path.clone(),
            detail: e.to_string(),
        })?;
        Ok(self.path)
    }
}

/// Everything a file holds.
#[derive(Debug, Clone, Default)]
pub struct LogContents {
    /// Its metadata.
    pub meta: LogMeta,
    /// Transitions, in file order.
    pub transitions: Vec<Transition>,
    /// Episode summaries.
    pub episodes: Vec<EpisodeMsg>,
    /// First and last log time, ns since the epoch.
    pub time_span: Option<(u64, u64)>,
    /// Whether the file was cut off (only with `allow_truncated`).
    pub truncated: bool,
}

/// Reads a file of the format. With `allow_truncated`, a cut-off file yields what came before
/// the break (and `truncated` is set); otherwise that is an error.
pub fn read(path: &Path, allow_truncated: bool) -> Result<LogContents, LogError> {
    let bytes = std::fs::read(path).map_err(|source| LogError::Io {
        path: path.to_owned(),
        source,
    })?;
    let p = || path.to_owned();
    if !bytes.starts_with(mcap::MAGIC) {
        return Err(LogError::NotMcap {
            path: p(),
            detail: "it does not start with the MCAP magic bytes".into(),
        });
    }
    // The metadata record comes first; find it with the linear reader (works on cut-off files).
    let records = mcap::read::LinearReader::new(&bytes).map_err(|e| LogError::NotMcap {
        path: p(),
        detail: e.to_string(),
    })?;
    let mut meta = None;
    for r in records {
        match r {
            Ok(Record::Metadata(m)) if m.name == "pour" => {
                meta = Some(
                    LogMeta::from_map(&m.metadata).map_err(|d| LogError::Foreign {
                        path: p(),
                        detail: d,
                    })?,
                );
                break;
            }
            Ok(_) => {}
            Err(_) => break,
        }
    }
    let meta = meta.ok_or_else(|| LogError::Foreign {
        path: p(),
        detail: "it has no `pour` metadata record".into(),
    })?;
    let mut out = LogContents {
        meta,
        ..Default::default()
    };
    let stream = MessageStream::new(&bytes).map_err(|e| LogError::NotMcap {
        path: p(),
        detail: e.to_string(),
    })?;
    for (index, msg) in stream.enumerate() {
        let msg = match msg {
            Ok(m) => m,
            Err(e) => {
                let complete = (out.transitions.len() + out.episodes.len()) as u64;
                if allow_truncated {
                    out.truncated = true;
                    break;
                }
                return Err(LogError::Truncated {
                    path: p(),
                    complete,
                    detail: e.to_string(),
                });
            }
        };
        let topic = msg.channel.topic.clone();
        let expected = match topic.as_str() {
            TRANSITIONS => "pour.Transition",
            EPISODES => "pour.Episode",
            _ => continue,
        };
        match msg.channel.schema.as_ref() {
            Some(s) if s.name == expected && s.encoding == "jsonschema" => {}
            other => {
                return Err(LogError::WrongSchema {
                    path: p(),
                    topic,
                    schema: other.map_or("none".into(), |s| s.name.clone()),
                    encoding: other.map_or("none".into(), |s| s.encoding.clone()),
                    expected: expected.into(),
                });
            }
        }
        let bad = |detail: String| LogError::BadMessage {
            path: p(),
            index: index as u64,
            topic: topic.clone(),
            detail,
        };
        if msg.channel.message_encoding != "json" {
            return Err(bad(format!(
                "encoding {:?}, expected json",
                msg.channel.message_encoding
            )));
        }
        out.time_span = Some(match out.time_span {
            None => (msg.log_time, msg.log_time),
            Some((a, b)) => (a.min(msg.log_time), b.max(msg.log_time)),
        });
        if topic == TRANSITIONS {
            let m: TransitionMsg =
                serde_json::from_slice(&msg.data).map_err(|e| bad(e.to_string()))?;
            if m.obs.len() != out.meta.obs_dim
                || m.next_obs.len() != out.meta.obs_dim
                || m.action.len() != out.meta.action_dim
            {
                return Err(bad(format!(
                    "obs {} / action {} values, the file's layout is {} / {}",
                    m.obs.len(),
                    m.action.len(),
                    out.meta.obs_dim,
                    out.meta.action_dim
                )));
            }
            out.transitions.push(m.into());
        } else {
            out.episodes
                .push(serde_json::from_slice(&msg.data).map_err(|e| bad(e.to_string()))?);
        }
    }
    Ok(out)
}

/// Rewrites the readable part of a (cut-off) file as a valid, finished file; returns the
/// messages kept.
pub fn recover(src: &Path, dst: &Path) -> Result<(u64, u64), LogError> {
    let c = read(src, true)?;
    let mut w = LogWriter::create(dst, &c.meta, 1 << 20)?;
    for t in &c.transitions {
        w.transition(t)?;
    }
    for e in &c.episodes {
        w.episode(e)?;
    }
    let counts = (w.transitions_written, w.episodes_written);
    w.finish()?;
    Ok(counts)
}

/// Writes every transition the buffer holds (oldest slot first) to `path` as a dump.
pub fn dump(
    buffer: &crate::buffer::ReplayBuffer,
    path: &Path,
    meta: &LogMeta,
) -> Result<u64, LogError> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|source| LogError::Io {
            path: dir.to_owned(),
            source,
        })?;
    }
    let tmp = path.with_extension("mcap.tmp");
    let mut w = LogWriter::create(&tmp, meta, 1 << 20)?;
    for slot in 0..buffer.len() as u64 {
        if let Some(t) = buffer.get(slot) {
            w.transition(&t)?;
        }
    }
    let n = w.transitions_written;
    w.finish()?;
    std::fs::rename(&tmp, path).map_err(|source| LogError::Io {
        path: path.to_owned(),
        source,
    })?;
    Ok(n)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn meta() -> LogMeta {
        LogMeta {
            kind: "log".into(),
            obs_mode: "nonvisual-kappa".into(),
            algo: "td3".into(),
            obs_dim: 6,
            action_dim: 2,
            config: "seed = 0\n".into(),
        }
    }

    fn transition(i: u32) -> Transition {
        // Awkward floats on purpose: they must come back bit for bit.
        let f = |k: u32| (i as f32 * 0.1 + k as f32 / 3.0).sin() * 1e-3 + f32::EPSILON * k as f32;
        Transition {
            obs: (0..6).map(f).collect(),
            action: vec![f(7), -f(8)],
            reward: -f(9) * 1e5,
            next_obs: (10..16).map(f).collect(),
            terminated: i.is_multiple_of(7),
            truncated: i.is_multiple_of(11),
            actor: i % 3,
            episode: i as u64 / 30,
            step: i % 30,
            policy_version: i as u64 * 2,
        }
    }

    fn bits(t: &Transition) -> Vec<u32> {
        t.obs
            .iter()
            .chain(&t.action)
            .chain(&t.next_obs)
            .chain(std::iter::once(&t.reward))
            .map(|x| x.to_bits())
            .collect()
    }

    #[test]
    fn transitions_read_back_bit_identical() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.mcap");
        let mut w = LogWriter::create(&path, &meta(), 4096).unwrap();
        let ts: Vec<Transition> = (0..500).map(transition).collect();
        for t in &ts {
            w.transition(t).unwrap();
        }
        w.episode(&EpisodeMsg {
            actor: 1,
            outliers: 3,
            objects: 40,
            ..Default::default()
        })
        .unwrap();
        w.finish().unwrap();
        let c = read(&path, false).unwrap();
        assert_eq!(c.meta, meta());
        assert_eq!(c.transitions.len(), 500);
        for (a, b) in ts.iter().zip(&c.transitions) {
            assert_eq!(bits(a), bits(b));
            assert_eq!(a, b);
        }
        assert_eq!(c.episodes[0].outliers, 3);
        assert!(!c.truncated);
    }

    #[test]
    fn a_cut_off_file_reads_to_its_last_chunk_and_recovers() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("cut.mcap");
        let mut w = LogWriter::create(&path, &meta(), 2048).unwrap();
        for i in 0..400 {
            w.transition(&transition(i)).unwrap();
        }
        w.finish().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let cut = dir.path().join("cut-short.mcap");
        std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
        let err = read(&cut, false).unwrap_err();
        assert!(matches!(err, LogError::Truncated { .. }), "{err}");
        let partial = read(&cut, true).unwrap();
        assert!(
            partial.truncated && partial.transitions.len() > 100,
            "{}",
            partial.transitions.len()
        );
        let fixed = dir.path().join("fixed.mcap");
        let (n, _) = recover(&cut, &fixed).unwrap();
        assert_eq!(n as usize, partial.transitions.len());
        let again = read(&fixed, false).unwrap();
        assert_eq!(again.transitions, partial.transitions);
    }

    #[test]
    fn foreign_corrupt_and_wrong_schema_files_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let junk = dir.path().join("junk.mcap");
        std::fs::write(&junk, b"definitely not mcap").unwrap();
        assert!(matches!(read(&junk, false), Err(LogError::NotMcap { .. })));
        let empty = dir.path().join("empty.mcap");
        std::fs::write(&empty, b"").unwrap();
        assert!(read(&empty, false).is_err());
        assert!(matches!(
            read(&dir.path().join("missing.mcap"), false),
            Err(LogError::Io { .. })
        ));

        // A valid MCAP file of someone else's.
        let foreign = dir.path().join("foreign.mcap");
        crate::selfcheck::round_trip(&foreign, 10).unwrap();
        let err = read(&foreign, false).unwrap_err();
        assert!(matches!(err, LogError::Foreign { .. }), "{err}");

        // Our metadata and one message on the transitions channel, of the given schema.
        let one_message = |path: &Path, schema: &str, schema_text: &[u8], message: &[u8]| {
            let file = File::create(path).unwrap();
            let mut w = WriteOptions::new().create(file).unwrap();
            w.write_metadata(&Metadata {
                name: "pour".into(),
                metadata: meta().to_map(),
            })
            .unwrap();
            let s = w.add_schema(schema, "jsonschema", schema_text).unwrap();
            let c = w
                .add_channel(s, TRANSITIONS, "json", &BTreeMap::new())
                .unwrap();
            w.write_to_known_channel(
                &MessageHeader {
                    channel_id: c,
                    sequence: 0,
                    log_time: 1,
                    publish_time: 1,
                },
                message,
            )
            .unwrap();
            w.finish().unwrap();
        };

        // A transitions channel with another schema.
        let wrong = dir.path().join("wrong.mcap");
        one_message(&wrong, "other.Thing", b"{}", b"{}");
        let err = read(&wrong, false).unwrap_err();
        assert!(matches!(err, LogError::WrongSchema { .. }), "{err}");

        // Right schema, garbage message.
        let garbage = dir.path().join("garbage.mcap");
        one_message(
            &garbage,
            "pour.Transition",
            TRANSITION_SCHEMA.as_bytes(),
            br#"{"actor": "x"}"#,
        );
        let err = read(&garbage, false).unwrap_err();
        assert!(matches!(err, LogError::BadMessage { .. }), "{err}");
    }
}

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
