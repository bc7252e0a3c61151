//! The replay's transition log: a writer thread that appends every accepted transition (and
//! every episode summary) to MCAP files in `<run-dir>/log/`, rotating by size, so the actors'
//! path never waits on the disk. What cannot be queued (the queue is full) is counted as
//! dropped and reported, never lost silently. At least every `log.flush_every_s` the thread
//! writes the chunk being filled to the file and, with `log.fsync` (the default), waits until
//! the disk holds it; [`Logger::durable`] then counts every transition queued before it as
//! durable: a killed replay's successor reads it back, and with `log.fsync` so does one after a
//! power cut (without it, a power cut may take what the page cache had not yet written).
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crossbeam::channel::{RecvTimeoutError, Sender, TrySendError, bounded};
pub use pour_common::config::LogConfig;
use pour_common::{Episode, Transition};

use crate::log::{LogError, LogMeta, LogWriter};

enum Item {
    Transition(Transition),
    Episode(Episode),
}

/// What the writer thread did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LoggerReport {
    /// Files written, in order.
    pub files: Vec<PathBuf>,
    /// Transitions written.
    pub transitions: u64,
    /// Episodes written.
    pub episodes: u64,
}

/// Where the log was durable last: what a power cut (with `log.fsync`) or a crash keeps.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DurablePoint {
    /// Transitions durable, in the order they were queued.
    pub transitions: u64,
    /// The file being written then (0 the first, as named `<stem>-NNNN.mcap`).
    pub file: usize,
    /// That file's length then: every durable transition of it lies within these bytes.
    pub bytes: u64,
}

/// The log writer, running on its own thread.
pub struct Logger {
    tx: Option<Sender<Item>>,
    handle: Option<JoinHandle<Result<LoggerReport, LogError>>>,
    /// Transitions written and flushed to the file (by the writer thread).
    durable: Arc<AtomicU64>,
    /// The last durable point: (transitions, file index, that file's length then).
    point: Arc<std::sync::Mutex<DurablePoint>>,
    /// Messages dropped because the queue was full.
    pub dropped: u64,
}

impl Logger {
    /// Starts writing files `<dir>/<stem>-NNNN.mcap`.
    pub fn start(
        dir: &Path,
        stem: &str,
        meta: LogMeta,
        config: &LogConfig,
    ) -> Result<Logger, LogError> {
        std::fs::create_dir_all(dir).map_err(|source| LogError::Io {
            path: dir.to_owned(),
            source,
        })?;
        let (dir_owned, stem_owned) = (dir.to_owned(), stem.to_owned());
        let name = move |i: usize| dir_owned.join(format!("{stem_owned}-{i:04}.mcap"));
        let fsync = config.fsync;
        let mut writer = LogWriter::create(&name(0), &meta, config.chunk_bytes)?.synced(fsync)?;
        let (tx, rx) = bounded::<Item>(config.queue.max(1));
        let rotate = config.rotate_bytes.max(1);
        let chunk = config.chunk_bytes;
        let flush_every = Duration::from_secs_f64(config.flush_every_s.clamp(1e-3, 60.0));
        let durable = Arc::new(AtomicU64::new(0));
        let durable_w = durable.clone();
        let point = Arc::new(std::sync::Mutex::new(DurablePoint::default()));
        let point_w = point.clone();
        let handle = std::thread::Builder::new()
            .name("mcap-log".into())
            .spawn(move || -> Result<LoggerReport, LogError> {
                let mut report = LoggerReport::default();
                let mut index = 0;
                let mut since_check = 0u32;
                let mut last_flush = Instant::now();
                loop {
                    // Flush what is written at least every `flush_every`, also when idle.
                    let due = last_flush + flush_every;
                    let item = match rx.recv_deadline(due) {
                        Ok(item) => Some(item),
                        Err(RecvTimeoutError::Timeout) => None,
                        Err(RecvTimeoutError::Disconnected) => break,
                    };
                    if Instant::now() >= due {
                        let bytes = writer.flush_durable()?;
                        last_flush = Instant::now();
                        *point_w.lock().unwrap_or_else(|e| e.into_inner()) = DurablePoint {
                            transitions: report.transitions,
                            file: index,
                            bytes,
                        };
                        durable_w.store(report.transitions, Ordering::Release);
                    }
                    let Some(item) = item else { continue };
                    match item {
                        Item::Transition(t) => {
                            writer.transition(&t)?;
                            report.transitions += 1;
                        }
                        Item::Episode(e) => {
                            writer.episode(&e)?;
                            report.episodes += 1;
                        }
                    }
                    since_check += 1;
                    if since_check >= 1000 {
                        since_check = 0;
                        if writer.bytes_on_disk() >= rotate {
                            index += 1;
                            let next =
                                LogWriter::create(&name(index), &meta, chunk)?.synced(fsync)?;
                            report
                                .files
                                .push(std::mem::replace(&mut writer, next).finish()?);
                            durable_w.store(report.transitions, Ordering::Release);
                        }
                    }
                }
                report.files.push(writer.finish()?);
                durable_w.store(report.transitions, Ordering::Release);
                Ok(report)
            })
            .map_err(|source| LogError::Io {
                path: dir.to_owned(),
                source,
            })?;
        Ok(Logger {
            tx: Some(tx),
            handle: Some(handle),
            durable,
            point,
            dropped: 0,
        })
    }

    /// Transitions written to the file and flushed so far, in the order they were queued
    /// (dropped ones not counted).
    pub fn durable(&self) -> u64 {
        self.durable.load(Ordering::Acquire)
    }

    /// The last durable point of the current file ([`DurablePoint`]; rotation's points, where
    /// a finished file is durable whole, are counted in [`Logger::durable`] only).
    pub fn durable_point(&self) -> DurablePoint {
        *self.point.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn send(&mut self, item: Item) {
        let Some(tx) = &self.tx else { return };
        match tx.try_send(item) {
            Ok(()) => {}
            Err(TrySendError::Full(_)) | Err(TrySendError::Disconnected(_)) => {
                self.dropped += 1;
                if self.dropped.is_power_of_two() {
                    eprintln!(
                        "replay: the log writer is behind; {} messages not logged so far",
                        self.dropped
                    );
                }
            }
        }
    }

    /// Queues a transition; false when it was dropped (the queue was full).
    pub fn transition(&mut self, t: &Transition) -> bool {
        let before = self.dropped;
        self.send(Item::Transition(t.clone()));
        self.dropped == before
    }

    /// Queues an episode summary.
    pub fn episode(&mut self, e: Episode) {
        self.send(Item::Episode(e));
    }

    /// Writes what is queued, finishes the files and returns what was written.
    pub fn finish(mut self) -> Result<LoggerReport, LogError> {
        self.tx = None;
        match self.handle.take().map(|h| h.join()) {
            Some(Ok(r)) => r,
            Some(Err(_)) => Err(LogError::Write {
                path: PathBuf::from("log"),
                detail: "the log writer thread panicked".into(),
            }),
            None => Ok(LoggerReport::default()),
        }
    }
}

/// The transition log of a run that writes one (serial training; the replay service has its
/// own [`Logger`] beside its buffer): `<run-dir>/log/<stem>-NNNN.mcap` when `log.enabled`,
/// nothing otherwise.
pub struct TransitionLog {
    logger: Option<Logger>,
}

impl TransitionLog {
    /// Starts the log of `config`'s run in `run_dir` (files `serial-<unix time in ns>-NNNN.mcap`:
    /// a session's files sort after the earlier sessions', as a resumed run's refill reads
    /// them).
    pub fn start(
        config: &pour_common::RunConfig,
        run_dir: &Path,
    ) -> Result<TransitionLog, LogError> {
        if !config.log.enabled {
            return Ok(TransitionLog { logger: None });
        }
        let agent = &config.agent;
        let meta = LogMeta {
            kind: "log".into(),
            obs_mode: agent.obs.name().into(),
            algo: agent.algo.name().into(),
            obs_dim: agent.obs.layout().dim(),
            action_dim: agent.algo.stored_action_dim(agent.obs),
            config: config.to_toml(),
        };
        let started = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos());
        let logger = Logger::start(
            &pour_common::RunDir::new(run_dir).transition_log(),
            &format!("serial-{started}"),
            meta,
            &config.log,
        )?;
        Ok(TransitionLog {
            logger: Some(logger),
        })
    }

    /// Queues an accepted transition.
    pub fn transition(&mut self, t: &Transition) {
        if let Some(l) = self.logger.as_mut() {
            l.transition(t);
        }
    }

    /// Queues a finished episode.
    pub fn episode(&mut self, e: &Episode) {
        if let Some(l) = self.logger.as_mut() {
            l.episode(*e);
        }
    }

    /// Finishes the files; returns the messages the writer could not keep up with (counted,
    /// never silently lost).
    pub fn finish(self) -> Result<u64, LogError> {
        match self.logger {
            Some(l) => {
                let dropped = l.dropped;
                l.finish()?;
                Ok(dropped)
            }
            None => Ok(0),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_logger_writes_everything_and_rotates() {
        let dir = tempfile::tempdir().unwrap();
        let meta = LogMeta {
            kind: "log".into(),
            obs_mode: "nonvisual".into(),
            algo: "td3".into(),
            obs_dim: 5,
            action_dim: 2,
            config: String::new(),
        };
        let config = LogConfig {
            rotate_bytes: 20_000,
            chunk_bytes: 4096,
            ..Default::default()
        };
        let mut logger = Logger::start(dir.path(), "t", meta, &config).unwrap();
        for i in 0..5000u32 {
            logger.transition(&Transition {
                obs: vec![i as f32; 5],
                next_obs: vec![0.5; 5],
                action: vec![0.1, 0.2],
                step: i,
                ..Default::default()
            });
        }
        let report = logger.finish().unwrap();
        assert_eq!(report.transitions, 5000);
        assert!(report.files.len() > 1, "rotated: {:?}", report.files);
        let total: usize = report
            .files
            .iter()
            .map(|f| crate::log::read(f, false).unwrap().transitions.len())
            .sum();
        assert_eq!(total, 5000);
    }
}
