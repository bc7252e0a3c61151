//! Writes a real MCAP file (zstd chunks, a JSON-schema channel, metadata) and reads it back.
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use mcap::records::{MessageHeader, Metadata};
use mcap::{Compression, MessageStream, Summary, WriteOptions};

/// Errors of the MCAP self-check.
#[derive(Debug, thiserror::Error)]
pub enum McapCheckError {
    /// The file could not be created, written or read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The mcap crate refused the file or a record.
    #[error("{path}: MCAP error: {source}")]
    Mcap {
        /// The file.
        path: String,
        /// What the mcap crate said.
        source: mcap::McapError,
    },
}

/// What [`round_trip`] wrote and found again.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct McapReport {
    /// Messages written.
    pub written: u64,
    /// Messages the stream reader returned.
    pub read: u64,
    /// Messages read back byte-identical, on the right topic, with the right times and sequence.
    pub identical: u64,
    /// Message count in the file's statistics record.
    pub summary_messages: u64,
    /// Chunks in the file's chunk index.
    pub chunks: usize,
    /// Chunks compressed with zstd.
    pub zstd_chunks: usize,
    /// Bytes of all chunks as stored (compressed).
    pub chunk_bytes_compressed: u64,
    /// Bytes of all chunks before compression.
    pub chunk_bytes_uncompressed: u64,
    /// Metadata records in the file.
    pub metadata_records: usize,
}

const SCHEMA: &str = r#"{"type":"object","properties":{"seq":{"type":"integer"},"value":{"type":"number"}},"required":["seq","value"]}"#;
const TOPIC: &str = "/pour/selfcheck";

fn message(seq: u64) -> Vec<u8> {
    format!(r#"{{"seq":{seq},"value":{}}}"#, seq as f64 * 0.25).into_bytes()
}

/// Writes `n` JSON messages in zstd chunks of at most 4 KiB (so a few thousand messages make
/// several chunks) with one compression thread, then reads the file back and compares.
pub fn round_trip(path: &Path, n: u64) -> Result<McapReport, McapCheckError> {
    let p = path.display().to_string();
    let mcap_err = |source| McapCheckError::Mcap {
        path: p.clone(),
        source,
    };
    let io_err = |source| McapCheckError::Io {
        path: p.clone(),
        source,
    };

    let file = File::create(path).map_err(io_err)?;
    let mut writer = WriteOptions::new()
        .compression(Some(Compression::Zstd))
        .compression_threads(1)
        .chunk_size(Some(4096))
        .profile("")
        .create(BufWriter::new(file))
        .map_err(mcap_err)?;
    let schema = writer
        .add_schema("pour.SelfCheck", "jsonschema", SCHEMA.as_bytes())
        .map_err(mcap_err)?;
    let channel = writer
        .add_channel(schema, TOPIC, "json", &BTreeMap::new())
        .map_err(mcap_err)?;
    for seq in 0..n {
        let header = MessageHeader {
            channel_id: channel,
            sequence: seq as u32,
            log_time: 1_000_000_000 + seq * 1_000,
            publish_time: 1_000_000_000 + seq * 1_000,
        };
        writer
            .write_to_known_channel(&header, &message(seq))
            .map_err(mcap_err)?;
    }
    writer
        .write_metadata(&Metadata {
            name: "pour.selfcheck".into(),
            metadata: BTreeMap::from([("messages".into(), n.to_string())]),
        })
        .map_err(mcap_err)?;
    writer.finish().map_err(mcap_err)?;
    drop(writer);

    let bytes = std::fs::read(path).map_err(io_err)?;
    let mut report = McapReport {
        written: n,
        ..McapReport::default()
    };
    for (i, msg) in MessageStream::new(&bytes).map_err(mcap_err)?.enumerate() {
        let msg = msg.map_err(mcap_err)?;
        let i = i as u64;
        report.read += 1;
        if msg.channel.topic == TOPIC
            && msg
                .channel
                .schema
                .as_ref()
                .is_some_and(|s| s.encoding == "jsonschema")
            && msg.sequence as u64 == i
            && msg.log_time == 1_000_000_000 + i * 1_000
            && msg.data.as_ref() == message(i).as_slice()
        {
            report.identical += 1;
        }
    }
    if let Some(summary) = Summary::read(&bytes).map_err(mcap_err)? {
        report.summary_messages = summary.stats.map_or(0, |s| s.message_count);
        report.chunks = summary.chunk_indexes.len();
        report.zstd_chunks = summary
            .chunk_indexes
            .iter()
            .filter(|c| c.compression == "zstd")
            .count();
        report.chunk_bytes_compressed = summary
            .chunk_indexes
            .iter()
            .map(|c| c.compressed_size)
            .sum();
        report.chunk_bytes_uncompressed = summary
            .chunk_indexes
            .iter()
            .map(|c| c.uncompressed_size)
            .sum();
        report.metadata_records = summary.metadata_indexes.len();
    }
    Ok(report)
}
