//! The writer: one MCAP file of the format ([`LogWriter`]), and [`dump`] of a buffer's contents.
use std::collections::BTreeMap;
use std::fs::File;
use std::path::{Path, PathBuf};

use mcap::records::{MessageHeader, Metadata};
use mcap::{Compression, WriteOptions};
use pour_common::{Episode, Transition};

use super::format::{
    EPISODE_SCHEMA, EPISODE_SCHEMA_NAME, EPISODES, LogError, LogMeta, MESSAGE_ENCODING, METADATA,
    SCHEMA_ENCODING, TRANSITION_SCHEMA, TRANSITION_SCHEMA_NAME, TRANSITIONS,
};

/// Writes one MCAP file of the format; rotate by starting a new one.
pub struct LogWriter {
    path: PathBuf,
    writer: mcap::Writer<File>,
    /// The same file, for fsync (the mcap writer owns the other handle).
    sync_file: File,
    /// Whether [`LogWriter::flush_durable`] and [`LogWriter::finish`] fsync.
    fsync: bool,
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
        let io = |source| LogError::Io {
            path: path.to_owned(),
            source,
        };
        let file = File::create(path).map_err(io)?;
        let sync_file = file.try_clone().map_err(io)?;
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
                name: METADATA.into(),
                metadata: meta.to_map(),
            })
            .map_err(werr)?;
        let ts = writer
            .add_schema(
                TRANSITION_SCHEMA_NAME,
                SCHEMA_ENCODING,
                TRANSITION_SCHEMA.as_bytes(),
            )
            .map_err(werr)?;
        let es = writer
            .add_schema(
                EPISODE_SCHEMA_NAME,
                SCHEMA_ENCODING,
                EPISODE_SCHEMA.as_bytes(),
            )
            .map_err(werr)?;
        let transitions = writer
            .add_channel(ts, TRANSITIONS, MESSAGE_ENCODING, &BTreeMap::new())
            .map_err(werr)?;
        let episodes = writer
            .add_channel(es, EPISODES, MESSAGE_ENCODING, &BTreeMap::new())
            .map_err(werr)?;
        Ok(LogWriter {
            path: path.to_owned(),
            writer,
            sync_file,
            fsync: false,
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
        let json = serde_json::to_vec(t).expect("plain data serialises");
        self.write(self.transitions, &json)?;
        self.transitions_written += 1;
        Ok(())
    }

    /// Appends an episode summary.
    pub fn episode(&mut self, e: &Episode) -> Result<(), LogError> {
        let json = serde_json::to_vec(e).expect("plain data serialises");
        self.write(self.episodes, &json)?;
        self.episodes_written += 1;
        Ok(())
    }

    /// Writes the chunk being filled to the file (a later crash keeps it).
    pub fn flush(&mut self) -> Result<(), LogError> {
        self.writer.flush().map_err(|e| LogError::Write {
            path: self.path.clone(),
            detail: e.to_string(),
        })
    }

    /// The same writer, fsyncing (`on`) what [`LogWriter::flush_durable`] and
    /// [`LogWriter::finish`] write, and the folder entry of the new file now (`log.fsync`).
    pub fn synced(self, on: bool) -> Result<LogWriter, LogError> {
        if on {
            sync_dir(&self.path)?;
        }
        Ok(LogWriter { fsync: on, ..self })
    }

    /// Writes the chunk being filled to the file and, when fsyncing, waits until the disk
    /// holds it; returns the file's length then (what a power cut keeps, when fsyncing).
    pub fn flush_durable(&mut self) -> Result<u64, LogError> {
        self.flush()?;
        self.sync()?;
        Ok(self.bytes_on_disk())
    }

    fn sync(&self) -> Result<(), LogError> {
        if self.fsync {
            self.sync_file.sync_data().map_err(|source| LogError::Io {
                path: self.path.clone(),
                source,
            })?;
        }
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
        self.sync()?;
        Ok(self.path)
    }
}

/// fsyncs the folder holding `file`, so that the file's entry survives a power cut.
fn sync_dir(file: &Path) -> Result<(), LogError> {
    let dir = match file.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    File::open(dir)
        .and_then(|d| d.sync_all())
        .map_err(|source| LogError::Io {
            path: dir.to_owned(),
            source,
        })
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
