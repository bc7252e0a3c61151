//! The reader: [`read`] a file whole (or up to the break of a cut-off one), and [`recover`] the
//! readable part of a cut-off file as a valid one.
use std::path::Path;

use std::collections::BTreeMap;

use mcap::records::Record;
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use pour_common::{Episode, Transition};

use super::format::{
    EPISODE_SCHEMA_NAME, EPISODES, LogError, LogMeta, MESSAGE_ENCODING, METADATA, SCHEMA_ENCODING,
    TRANSITION_SCHEMA_NAME, TRANSITIONS,
};
use super::writer::LogWriter;

/// Everything a file holds.
#[derive(Debug, Clone, Default)]
pub struct LogContents {
    /// Its metadata.
    pub meta: LogMeta,
    /// Transitions, in file order.
    pub transitions: Vec<Transition>,
    /// Episode summaries.
    pub episodes: Vec<Episode>,
    /// First and last log time, ns since the epoch.
    pub time_span: Option<(u64, u64)>,
    /// Whether the file was cut off (only with `allow_truncated`).
    pub truncated: bool,
}

/// The longest record the reader accepts (a transition message is about a kilobyte; our
/// chunks hold 1 MiB): a corrupt length field beyond it is an error, not an allocation of
/// that size (found by `make fuzz`: mcap's message stream has no such limit).
pub const MAX_RECORD_BYTES: usize = 64 << 20;

/// The records of `bytes` in file order, chunks decompressed, with every record length (inside
/// chunks too) limited to [`MAX_RECORD_BYTES`].
fn bounded_records(bytes: &[u8]) -> impl Iterator<Item = mcap::McapResult<Record<'static>>> + '_ {
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default().with_record_length_limit(MAX_RECORD_BYTES),
    );
    let mut rest = bytes;
    std::iter::from_fn(move || {
        while let Some(event) = reader.next_event() {
            match event {
                Ok(LinearReadEvent::ReadRequest(need)) => {
                    let n = need.min(rest.len());
                    reader.insert(n).copy_from_slice(&rest[..n]);
                    reader.notify_read(n);
                    rest = &rest[n..];
                }
                Ok(LinearReadEvent::Record { data, opcode }) => {
                    return Some(mcap::parse_record(opcode, data).map(|r| r.into_owned()));
                }
                Err(e) => return Some(Err(e)),
            }
        }
        None
    })
}

/// Reads a file of the format. With `allow_truncated`, a cut-off file yields what came before
/// the break (and `truncated` is set); otherwise that is an error.
pub fn read(path: &Path, allow_truncated: bool) -> Result<LogContents, LogError> {
    let bytes = std::fs::read(path).map_err(|source| LogError::Io {
        path: path.to_owned(),
        source,
    })?;
    read_bytes(&bytes, path, allow_truncated)
}

/// [`read`] on a file's bytes already in memory (`path` names it in errors).
pub fn read_bytes(
    bytes: &[u8],
    path: &Path,
    allow_truncated: bool,
) -> Result<LogContents, LogError> {
    let p = || path.to_owned();
    if !bytes.starts_with(mcap::MAGIC) {
        return Err(LogError::NotMcap {
            path: p(),
            detail: "it does not start with the MCAP magic bytes".into(),
        });
    }
    // The metadata record comes first; find it with the linear reader (works on cut-off files).
    let records = mcap::read::LinearReader::new(bytes).map_err(|e| LogError::NotMcap {
        path: p(),
        detail: e.to_string(),
    })?;
    let mut meta = None;
    for r in records {
        match r {
            Ok(Record::Metadata(m)) if m.name == METADATA => {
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
    // Channels and schemas as they come, then each message through its channel.
    let mut schemas: BTreeMap<u16, (String, String)> = BTreeMap::new();
    let mut channels: BTreeMap<u16, mcap::records::Channel> = BTreeMap::new();
    let mut index = 0usize;
    for record in bounded_records(bytes) {
        let record = match record {
            Ok(r) => r,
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
        let (header, data) = match record {
            Record::Schema { header, .. } => {
                schemas.insert(header.id, (header.name, header.encoding));
                continue;
            }
            Record::Channel(c) => {
                channels.insert(c.id, c);
                continue;
            }
            Record::Message { header, data } => (header, data),
            _ => continue,
        };
        let msg_index = index;
        index += 1;
        let Some(channel) = channels.get(&header.channel_id) else {
            return Err(LogError::BadMessage {
                path: p(),
                index: msg_index as u64,
                topic: String::new(),
                detail: format!(
                    "message on channel {} before its channel",
                    header.channel_id
                ),
            });
        };
        let msg = Msg {
            topic: &channel.topic,
            schema: schemas.get(&channel.schema_id),
            message_encoding: &channel.message_encoding,
            log_time: header.log_time,
            data: &data,
        };
        let index = msg_index;
        let topic = msg.topic.to_owned();
        let expected = match topic.as_str() {
            TRANSITIONS => TRANSITION_SCHEMA_NAME,
            EPISODES => EPISODE_SCHEMA_NAME,
            _ => continue,
        };
        match msg.schema {
            Some((name, encoding)) if name == expected && encoding == SCHEMA_ENCODING => {}
            other => {
                return Err(LogError::WrongSchema {
                    path: p(),
                    topic,
                    schema: other.map_or("none".into(), |s| s.0.clone()),
                    encoding: other.map_or("none".into(), |s| s.1.clone()),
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
        if msg.message_encoding != MESSAGE_ENCODING {
            return Err(bad(format!(
                "encoding {:?}, expected json",
                msg.message_encoding
            )));
        }
        out.time_span = Some(match out.time_span {
            None => (msg.log_time, msg.log_time),
            Some((a, b)) => (a.min(msg.log_time), b.max(msg.log_time)),
        });
        if topic == TRANSITIONS {
            let m: Transition = serde_json::from_slice(msg.data).map_err(|e| bad(e.to_string()))?;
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
            out.transitions.push(m);
        } else {
            out.episodes
                .push(serde_json::from_slice(msg.data).map_err(|e| bad(e.to_string()))?);
        }
    }
    Ok(out)
}

/// One message with what its channel says.
struct Msg<'a> {
    topic: &'a str,
    schema: Option<&'a (String, String)>,
    message_encoding: &'a str,
    log_time: u64,
    data: &'a [u8],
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

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;
    use std::fs::File;

    use mcap::WriteOptions;
    use mcap::records::{MessageHeader, Metadata};

    use super::super::format::TRANSITION_SCHEMA;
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
        w.episode(&Episode {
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
                name: METADATA.into(),
                metadata: meta().to_map(),
            })
            .unwrap();
            let s = w.add_schema(schema, SCHEMA_ENCODING, schema_text).unwrap();
            let c = w
                .add_channel(s, TRANSITIONS, MESSAGE_ENCODING, &BTreeMap::new())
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
            TRANSITION_SCHEMA_NAME,
            TRANSITION_SCHEMA.as_bytes(),
            br#"{"actor": "x"}"#,
        );
        let err = read(&garbage, false).unwrap_err();
        assert!(matches!(err, LogError::BadMessage { .. }), "{err}");

        // Regression (found by `make fuzz`): a message record whose length field says ~2^64
        // bytes made mcap's message stream try to allocate them and abort the process. Now
        // it is a cut-off file (an error, or the part before it with `allow_truncated`).
        let huge = dir.path().join("huge.mcap");
        let payload = br#"{"marker": "HUGELENGTH"}"#;
        let file = File::create(&huge).unwrap();
        let mut w = WriteOptions::new().compression(None).create(file).unwrap();
        w.write_metadata(&Metadata {
            name: METADATA.into(),
            metadata: meta().to_map(),
        })
        .unwrap();
        let sc = w
            .add_schema(
                TRANSITION_SCHEMA_NAME,
                SCHEMA_ENCODING,
                TRANSITION_SCHEMA.as_bytes(),
            )
            .unwrap();
        let c = w
            .add_channel(sc, TRANSITIONS, MESSAGE_ENCODING, &BTreeMap::new())
            .unwrap();
        let header = MessageHeader {
            channel_id: c,
            sequence: 0,
            log_time: 1,
            publish_time: 1,
        };
        w.write_to_known_channel(&header, payload).unwrap();
        w.finish().unwrap();
        let mut bytes = std::fs::read(&huge).unwrap();
        let at = bytes
            .windows(payload.len())
            .position(|w| w == payload)
            .expect("the message is stored uncompressed");
        // opcode, u64 length, then channel (2), sequence (4), log and publish time (8 + 8).
        let len_at = at - (2 + 4 + 8 + 8) - 8;
        assert_eq!(bytes[len_at - 1], 0x05, "a message record's opcode");
        bytes[len_at..len_at + 8].copy_from_slice(&(u64::MAX - 7).to_le_bytes());
        let err = read_bytes(&bytes, &huge, false).unwrap_err();
        assert!(matches!(err, LogError::Truncated { .. }), "{err}");
        let c = read_bytes(&bytes, &huge, true).unwrap();
        assert!(c.truncated && c.transitions.is_empty());
    }
}
