//! The replay service process (`replay run`): takes transitions from the actors (iceoryx2,
//! lossless), holds them in the [`ReplayBuffer`], serves batches to the learner under the
//! [`RateLimiter`], applies priority updates, acknowledges each actor's stream, and publishes
//! its counters. It sleeps on one event service between bursts; SIGINT/SIGTERM stop it after
//! it has taken every transition still queued.
//!
//! Crash recovery: every transition taken is logged; once its chunk is flushed (at least every
//! `log.flush_every_s`) it is *durable* and the actor's ack says so; actors keep what is not
//! durable and send it again when they see a new replay's heartbeat. A replay started with
//! `recover` (the supervisor restarting it) first loads the run's own log files of its
//! predecessors (`log/replay-<prefix>-*.mcap`, cut-off files included), drops the records it
//! is sent again that the log already holds (counted as duplicates), and reports
//! `transitions_received` over all incarnations.
use std::collections::{BTreeMap, VecDeque};
use std::path::Path;
use std::time::{Duration, Instant};

use pour_common::config::ConfigError;
use pour_common::iox::run::{self, Ack, BatchHeader};
use pour_common::iox::{
    self, IoxError, ProcessState, ReceiveError, Role, RunPrefix, SenderId, StatsRecord,
};
use pour_common::{Batch, RunConfig, RunDir};
use rand::SeedableRng;
use rand::rngs::StdRng;

use crate::buffer::{ReplayBuffer, ReplayError};
use crate::limiter::RateLimiter;
use crate::log::{self, LogError, LogMeta};
use crate::logger::Logger;

/// Errors of the replay process.
#[derive(Debug, thiserror::Error)]
pub enum ServiceError {
    /// Shared memory (iceoryx2): joining the run, a service, a port, a send, a receive, a
    /// wait.
    #[error(transparent)]
    Iox(#[from] IoxError),
    /// The buffer.
    #[error(transparent)]
    Replay(#[from] ReplayError),
    /// The log, a dump or a prefill file.
    #[error(transparent)]
    Log(#[from] LogError),
    /// The run's config.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The run's earlier sessions' log could not refill the buffer.
    #[error("refilling the replay from the run's log: {0}")]
    Refill(#[from] Box<crate::refill::RefillError>),
    /// A prefill file holds transitions of another layout than the run's.
    #[error("prefill {path}: {message}")]
    PrefillMismatch {
        /// The file.
        path: std::path::PathBuf,
        /// What differs.
        message: String,
    },
}

pour_common::iox_error_conversions!(ServiceError, ServiceError::Iox);

/// What the replay counted.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Counters {
    /// Transitions taken from shared memory.
    pub received: u64,
    /// Of those, refused (bad record, wrong layout, NaN): counted, never stored.
    pub refused: u64,
    /// Records missing inside an actor's stream (a sequence number skipped).
    pub gaps: u64,
    /// Batches served.
    pub batches: u64,
    /// Priority updates applied.
    pub priority_updates: u64,
    /// Priority updates refused (wrong length or slots).
    pub priorities_refused: u64,
    /// Transitions loaded from prefill files.
    pub prefilled: u64,
    /// Transitions of the run's earlier sessions loaded from its log (a resumed run).
    pub refilled: u64,
    /// Transitions written to the log.
    pub logged: u64,
    /// Messages the log could not take (writer behind).
    pub log_dropped: u64,
    /// Transitions recovered from the log of earlier incarnations (part of `received`).
    pub recovered: u64,
    /// Records sent again after a restart that the replay already held (not in `received`).
    pub duplicates: u64,
    /// The dump written on exit.
    pub dump: Option<std::path::PathBuf>,
    /// The same counts per actor (over the replay's incarnations: recovered ones included),
    /// so a multi-host run reconciles each host's actors on their own.
    pub per_actor: BTreeMap<u32, ActorCounts>,
}

/// What the replay counted of one actor's transitions (every stream of it).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct ActorCounts {
    /// Transitions taken (recovered from the log included).
    pub received: u64,
    /// Of those, refused.
    pub refused: u64,
    /// Sequence numbers skipped inside its streams.
    pub gaps: u64,
    /// Records sent again that the replay already held.
    pub duplicates: u64,
}

/// Writes the per-actor counts into the run directory's [`RunDir::replay_actors`] (through a
/// temporary file; rewritten with the stats, about twice a second, and at exit):
/// `{"<actor id>": ActorCounts, …}`.
fn write_per_actor(run_dir: &Path, per_actor: &BTreeMap<u32, ActorCounts>) -> std::io::Result<()> {
    let text = serde_json::to_string(per_actor).map_err(std::io::Error::other)?;
    let path = RunDir::new(run_dir).replay_actors();
    let tmp = path.with_extension("json.tmp");
    std::fs::write(&tmp, text)?;
    std::fs::rename(tmp, path)
}

/// Reads the per-actor counts a replay wrote into `run_dir` (empty when there are none yet).
pub fn read_per_actor(run_dir: &Path) -> BTreeMap<u32, ActorCounts> {
    std::fs::read_to_string(RunDir::new(run_dir).replay_actors())
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or_default()
}

/// How often the replay sends its heartbeat (its incarnation) to the actors and the learner.
pub const HEARTBEAT: Duration = Duration::from_millis(500);

/// The log files of this run's replay incarnations (`replay-<prefix>-*.mcap` in `log_dir`),
/// oldest first.
pub fn own_log_files(log_dir: &Path, prefix: &RunPrefix) -> Vec<std::path::PathBuf> {
    let start = format!("replay-{}-", prefix.as_str());
    let mut files: Vec<_> = std::fs::read_dir(log_dir)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with(&start) && n.ends_with(".mcap"))
        })
        .collect();
    files.sort();
    files
}

/// Runs the replay service of `prefix` with the run directory's config until a termination
/// signal; returns its counters.
///
/// With `recover`, it first loads the run's own log (see the module docs); with `refill` (a
/// resumed run), before that the log of the run's earlier sessions ([`crate::refill`]).
pub fn serve(
    run_dir: &Path,
    prefix: &RunPrefix,
    recover: bool,
    refill: bool,
) -> Result<Counters, ServiceError> {
    let side = RunConfig::load_run(run_dir)?;
    let incarnation = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(1, |d| d.as_nanos() as u64)
        .max(1);
    let (obs_dim, action_dim) = (
        side.agent.obs.layout().dim(),
        side.agent.algo.stored_action_dim(side.agent.obs),
    );
    let node = iox::node(prefix, "replay")?;
    // Installs iceoryx2's signal handler now, so SIGTERM is seen by the loop below.
    let _ = node.wait(Duration::ZERO);
    let transitions = run::transitions(&node)?.receiver()?;
    let requests = run::batch_requests(&node)?.receiver()?;
    let batches = run::batches(&node)?.sender()?;
    let priorities = run::priorities(&node)?.receiver()?;
    let acks = run::acks(&node)?.sender()?;
    let mut stats = iox::stats_service(&node)?.publisher()?;

    let batch_size = side.agent.batch_size;
    let mut buffer = ReplayBuffer::new(&side.replay, obs_dim, action_dim)?;
    prefault(&mut buffer);
    let mut counters = Counters::default();
    let config_text = std::fs::read_to_string(RunDir::new(run_dir).config()).unwrap_or_default();
    let meta = |kind: &str| LogMeta {
        kind: kind.into(),
        obs_mode: side.agent.obs.name().to_owned(),
        algo: side.agent.algo.name().to_owned(),
        obs_dim,
        action_dim,
        config: config_text.clone(),
    };
    // Recovery first reads what its predecessors logged (before a new log file exists).
    let own_logs = if recover {
        own_log_files(&RunDir::new(run_dir).transition_log(), prefix)
    } else {
        Vec::new()
    };
    let layout = crate::refill::Layout {
        obs_mode: side.agent.obs.name(),
        algo: side.agent.algo.name(),
        action_dim,
    };
    for file in &side.log.prefill {
        let c = log::read(file, false)?;
        layout
            .check(&c.meta)
            .map_err(|message| ServiceError::PrefillMismatch {
                path: file.clone(),
                message,
            })?;
        for t in &c.transitions {
            buffer.push(t)?;
            counters.prefilled += 1;
        }
    }
    if refill {
        let own = format!("replay-{}-", prefix.as_str());
        let files = crate::refill::log_files(&RunDir::new(run_dir).transition_log(), Some(&own));
        let r = crate::refill::refill(&mut buffer, &files, layout, |_| true).map_err(Box::new)?;
        counters.refilled = r.transitions;
        eprintln!("replay: refilled {r} (the run's earlier sessions)");
    }
    // Per actor, the (episode, step) keys the recovered log holds: a record sent again that it
    // holds is a duplicate (an actor's keys grow with every transition, across its restarts
    // too: a restarted actor continues its episode numbers).
    let mut recovered: BTreeMap<u32, LoggedKeys> = BTreeMap::new();
    for file in &own_logs {
        let c = log::read(file, true)?;
        for t in &c.transitions {
            buffer.push(t)?;
            counters.recovered += 1;
            counters.per_actor.entry(t.actor).or_default().received += 1;
            recovered
                .entry(t.actor)
                .or_default()
                .insert((t.episode, t.step));
        }
        eprintln!(
            "replay: recovered {} transitions from {}{}",
            c.transitions.len(),
            file.display(),
            if c.truncated { " (cut off)" } else { "" }
        );
    }
    counters.received = counters.recovered;
    let mut logger = if side.log.enabled {
        Some(Logger::start(
            &RunDir::new(run_dir).transition_log(),
            &format!("replay-{}-{incarnation}", prefix.as_str()),
            meta("log"),
            &side.log,
        )?)
    } else {
        None
    };
    let started = incarnation / 1_000_000_000;
    let episodes = run::episodes(&node)?.receiver()?;
    let mut limiter =
        RateLimiter::new(side.limiter.clone(), batch_size, side.train.learning_starts).with_counts(
            counters.prefilled + counters.refilled + counters.recovered,
            0,
        );
    if recover {
        limiter = limiter.caught_up();
    }
    let mut rng = StdRng::seed_from_u64(side.train.seed ^ 0x5EED_0F4E_91A7);
    // One stream per actor process (a restarted actor's is new; what its predecessor left
    // queued still arrives, told apart by its sender), waiting transitions per actor.
    let mut streams: BTreeMap<SenderId, Stream> = BTreeMap::new();
    // Per actor, its records waiting for the limiter (`None`: refused, counted when its turn
    // comes, so each stream's records become durable in order).
    type Queue = VecDeque<(SenderId, u64, Option<pour_common::Transition>)>;
    let mut waiting: BTreeMap<u32, Queue> = BTreeMap::new();
    // Records inserted (or refused) in order, waiting to be durable: (stream, seq, logged).
    let mut undurable: VecDeque<(SenderId, u64, bool)> = VecDeque::new();
    let mut durable_seen = 0u64;
    let mut last_heartbeat = Instant::now() - HEARTBEAT;
    let mut next_actor = 0u32;
    let mut ack_failures = 0u64;
    // Episode records that do not decode (wire data is never trusted): counted and reported.
    let mut episodes_refused = pour_common::wire::Refusals::default();
    let mut pending_requests = 0u64;
    let mut batch = Batch::default();
    let mut payload = Vec::new();
    let mut last_stats = Instant::now() - Duration::from_secs(10);
    let mut stopping = false;
    let mut state = ProcessState::Running;

    loop {
        if node.wait(Duration::ZERO).is_err() {
            stopping = true;
        }
        // Every transition leaves shared memory at once (iceoryx2 hands out one publisher's
        // records before another's, so taking only what the limiter allows would starve some
        // actors); the rate limiter then admits them round-robin across actors. Actors keep at
        // most `limiter.actor_window` transitions not yet admitted (they wait on the acks).
        let mut touched: Vec<SenderId> = Vec::new();
        while let Some((from, record)) = transitions.take_from()? {
            let stream = streams
                .entry(from)
                .or_insert_with(|| Stream::new(record.actor, record.seq, recover));
            if !touched.contains(&from) {
                touched.push(from);
            }
            // Sent again (an actor resends what it holds after a restart): already taken by
            // this replay, or already in the recovered log.
            let decoded = record.decode();
            let in_log = decoded.as_ref().is_ok_and(|t| {
                recovered
                    .get(&t.actor)
                    .is_some_and(|k| k.contains((t.episode, t.step)))
            });
            let gaps_before = counters.gaps;
            let taken = stream.take(record.seq, in_log, &mut counters.gaps);
            let mine = counters.per_actor.entry(record.actor).or_default();
            // A resend can fill a hole counted before: the count goes down as well as up.
            mine.gaps = (mine.gaps + counters.gaps).saturating_sub(gaps_before);
            if !taken {
                counters.duplicates += 1;
                mine.duplicates += 1;
                continue;
            }
            counters.received += 1;
            mine.received += 1;
            stream.queued += 1;
            let t = match decoded {
                Ok(t) => Some(t),
                Err(e) => {
                    refuse(&mut counters, record.actor, &e.to_string());
                    None
                }
            };
            waiting
                .entry(record.actor)
                .or_default()
                .push_back((from, record.seq, t));
        }
        while stopping || limiter.can_insert() {
            // The next actor after the last one served that has something waiting.
            let Some(actor) = waiting
                .range(next_actor..)
                .chain(waiting.range(..next_actor))
                .find(|(_, q)| !q.is_empty())
                .map(|(a, _)| *a)
            else {
                break;
            };
            next_actor = actor + 1;
            let (from, seq, t) = waiting
                .get_mut(&actor)
                .and_then(|q| q.pop_front())
                .expect("non-empty");
            if let Some(s) = streams.get_mut(&from) {
                s.queued -= 1;
            }
            if !touched.contains(&from) {
                touched.push(from);
            }
            // Durable once logged and flushed; without a log (or a dropped log message) at
            // once: then only memory holds it.
            let mut logged = false;
            if let Some(t) = t {
                match buffer.push(&t) {
                    Ok(_) => {
                        limiter.inserted();
                        if let Some(l) = logger.as_mut() {
                            logged = l.transition(&t);
                        }
                    }
                    Err(e) => refuse(&mut counters, actor, &e.to_string()),
                }
            }
            undurable.push_back((from, seq, logged));
        }
        // What the log has flushed is durable: tell each stream how far.
        let flushed = logger.as_ref().map_or(0, |l| l.durable());
        while let Some(&(from, seq, logged)) = undurable.front() {
            if logged {
                if durable_seen >= flushed {
                    break;
                }
                durable_seen += 1;
            }
            undurable.pop_front();
            if let Some(s) = streams.get_mut(&from) {
                s.outstanding.remove(&seq);
                if !touched.contains(&from) {
                    touched.push(from);
                }
            }
        }
        for from in touched {
            let s = &streams[&from];
            let ack = Ack {
                stream: from.0,
                actor: s.actor,
                _pad: 0,
                lowest: s.lowest,
                taken: s.next_seq,
                admitted: s.next_seq.saturating_sub(s.queued),
                durable: s.durable(),
                incarnation,
            };
            // An ack is a hint the next one supersedes (an actor only waits longer without
            // it), so a failure is reported, not fatal: a killed actor's port may be broken.
            if let Err(e) = acks.send(ack) {
                ack_failures += 1;
                if ack_failures.is_power_of_two() {
                    eprintln!("replay: an ack was not sent ({e}); {ack_failures} so far");
                }
            }
        }
        if last_heartbeat.elapsed() >= HEARTBEAT {
            last_heartbeat = Instant::now();
            if let Err(e) = acks.send(Ack::heartbeat(incarnation)) {
                ack_failures += 1;
                if ack_failures.is_power_of_two() {
                    eprintln!("replay: a heartbeat was not sent ({e}); {ack_failures} so far");
                }
            }
        }
        // Episode summaries go to the log.
        episodes.drain(|e| match e.episode() {
            Ok(e) => {
                if let Some(l) = logger.as_mut() {
                    l.episode(e);
                }
            }
            Err(err) => episodes_refused.note("replay", "an episode record", &err),
        })?;
        // Requests and batches.
        pending_requests += requests.drain(|_| {})?;
        while pending_requests > 0 && !buffer.is_empty() && limiter.can_sample() && !stopping {
            buffer.sample_into(&mut batch, batch_size, &mut rng)?;
            run::encode_batch(&batch, &mut payload);
            let header = BatchHeader {
                seq: counters.batches,
                inserted: buffer.inserted(),
                size: batch.size as u32,
                obs_dim: obs_dim as u32,
                action_dim: action_dim as u32,
                _pad: 0,
            };
            if let Err(e) = batches.send_with(header, &payload) {
                // The learner is not taking batches: keep the request and retry later.
                eprintln!("replay: batch not delivered ({e}); retrying");
                break;
            }
            limiter.sampled();
            counters.batches += 1;
            pending_requests -= 1;
        }
        // Priority updates.
        let mut bad_priorities = 0;
        priorities.drain_with(|h, data| {
            let n = h.count as usize;
            if data.len() != 2 * n {
                bad_priorities += 1;
                return;
            }
            let slots: Vec<u64> = data[..n].iter().map(|x| x.to_bits() as u64).collect();
            match buffer.update_priorities(&slots, &data[n..]) {
                Ok(()) => counters.priority_updates += 1,
                Err(_) => bad_priorities += 1,
            }
        })?;
        counters.priorities_refused += bad_priorities;

        let done = stopping
            && !transitions_waiting(&transitions)?
            && waiting.values().all(|q| q.is_empty());
        if done {
            state = ProcessState::Stopped;
        }
        if done || last_stats.elapsed() >= Duration::from_millis(500) {
            last_stats = Instant::now();
            // A dump on request (`supervisor dump`): the request file names the dump to write.
            let request = RunDir::new(run_dir).dump_request();
            if let Ok(name) = std::fs::read_to_string(&request) {
                let path = RunDir::new(run_dir).dump(name.trim());
                let n = log::dump(&buffer, &path, &meta("dump"))?;
                std::fs::remove_file(&request).ok();
                eprintln!("replay: dumped {n} transitions to {}", path.display());
            }
            stats.publish(StatsRecord {
                transitions_received: counters.received,
                transitions_refused: counters.refused,
                sequence_gaps: counters.gaps,
                transitions_inserted: limiter.inserts(),
                replay_len: buffer.len() as u64,
                batches_served: counters.batches,
                priorities_refused: counters.priorities_refused,
                log_dropped: logger.as_ref().map_or(0, |l| l.dropped),
                transitions_recovered: counters.recovered,
                transitions_duplicate: counters.duplicates,
                ..StatsRecord::new(Role::Replay, 0, state)
            })?;
            if let Err(e) = write_per_actor(run_dir, &counters.per_actor) {
                eprintln!("replay: could not write its per-actor counts: {e}");
            }
        }
        if done {
            if let Some(l) = logger.take() {
                counters.log_dropped = l.dropped;
                counters.logged = l.finish()?.transitions;
            }
            if side.log.dump_on_exit {
                let path = RunDir::new(run_dir).dump(&format!("replay-{started}.mcap"));
                log::dump(&buffer, &path, &meta("dump"))?;
                counters.dump = Some(path);
            }
            return Ok(counters);
        }
        transitions.wait(Duration::from_millis(50))?;
    }
}

fn refuse(counters: &mut Counters, actor: u32, why: &str) {
    counters.refused += 1;
    counters.per_actor.entry(actor).or_default().refused += 1;
    if counters.refused <= 10 || counters.refused.is_power_of_two() {
        eprintln!(
            "replay: refused a transition from actor {actor} ({why}); {} refused so far",
            counters.refused
        );
    }
}

fn transitions_waiting(
    rx: &iox::Receiver<pour_common::wire::TransitionRecord>,
) -> Result<bool, ReceiveError> {
    rx.has_records()
}

/// The keys of one actor's records in a recovered log. The newest [`LoggedKeys::RECENT`] are
/// kept exactly: the log need not hold an actor's records in key order near its end (after a
/// restart, a newer record can be logged, and made durable, before the resends of older ones
/// that waited in the rate limiter; a second crash then leaves those older ones out). Only
/// "at or before the newest key" would call them logged, and they would be lost: dropped as
/// duplicates while the actor, never told they were durable, sent them again. Below the
/// window every key counts as logged (an actor resends at most its window).
#[derive(Debug, Default)]
struct LoggedKeys {
    recent: std::collections::BTreeSet<(u64, u32)>,
    /// Every key at or below this is logged (the window's keys trimmed off).
    floor: Option<(u64, u32)>,
}

impl LoggedKeys {
    /// Keys kept exactly, per actor (far more than an actor holds unacknowledged).
    const RECENT: usize = 4096;

    fn insert(&mut self, key: (u64, u32)) {
        if self.floor.is_some_and(|f| key <= f) {
            return;
        }
        self.recent.insert(key);
        if self.recent.len() > Self::RECENT {
            self.floor = self.recent.pop_first().max(self.floor);
        }
    }

    fn contains(&self, key: (u64, u32)) -> bool {
        self.floor.is_some_and(|f| key <= f) || self.recent.contains(&key)
    }
}

/// The memory the system says it can still give (`MemAvailable`), in bytes.
fn memory_available() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// Makes the buffer's storage resident at start ([`ReplayBuffer::prefault`]) when it takes at
/// most half the memory available, so the replay's footprint is flat from its first second;
/// says which.
fn prefault(buffer: &mut ReplayBuffer) {
    let bytes = buffer.bytes() as u64;
    let mib = bytes as f64 / f64::from(1 << 20);
    match memory_available() {
        Some(free) if bytes <= free / 2 => {
            buffer.prefault();
            eprintln!(
                "replay: buffer of {} transitions, {mib:.0} MiB, resident from the start",
                buffer.capacity()
            );
        }
        free => eprintln!(
            "replay: buffer of {} transitions, {mib:.0} MiB, more than half the memory available \
             ({}): left to grow as it fills",
            buffer.capacity(),
            free.map_or("unknown".into(), |f| format!(
                "{:.0} MiB",
                f as f64 / f64::from(1 << 20)
            ))
        ),
    }
}

/// What the replay knows of one actor stream.
struct Stream {
    /// The actor.
    actor: u32,
    /// The next sequence number expected (one past the highest taken).
    next_seq: u64,
    /// Of its records, those waiting for the rate limiter.
    queued: u64,
    /// Records taken and not yet durable.
    outstanding: std::collections::BTreeSet<u64>,
    /// After a restart: the stream's first record here, and the records taken (the recent
    /// ones), since resent records may come after newer ones.
    recovering: Option<(u64, std::collections::BTreeSet<u64>)>,
    /// The lowest record received (taken or a duplicate); 0 for a stream seen from its start.
    /// Acks carry it: a restarted replay's first record of a stream may be one its actor sent
    /// before it noticed the restart, not the first it sends again, and `durable` (which
    /// counts everything below the stream's first record as logged) holds only once the
    /// resends have begun to come ([`Ack::lowest`]).
    lowest: u64,
}

/// Records a recovering stream remembers having taken (beyond what an actor resends).
const RECOVERY_MEMORY: u64 = 1 << 16;

impl Stream {
    /// A stream whose first record here is `first`; `recover`: this replay restarted.
    fn new(actor: u32, first: u64, recover: bool) -> Stream {
        Stream {
            actor,
            // After a restart a stream goes on where its actor's durable records ended (the
            // log holds what came before); a new run's streams start at 0.
            next_seq: if recover { first } else { 0 },
            queued: 0,
            outstanding: Default::default(),
            recovering: recover.then(|| (first, Default::default())),
            lowest: if recover { first } else { 0 },
        }
    }

    /// Takes record `seq` (`in_log`: the recovered log holds it). Returns false for a
    /// duplicate; counts skipped sequence numbers in `gaps` (and takes back those a resend
    /// fills in).
    fn take(&mut self, seq: u64, in_log: bool, gaps: &mut u64) -> bool {
        self.lowest = self.lowest.min(seq);
        let Some((first, seen)) = self.recovering.as_mut() else {
            if seq < self.next_seq {
                return false;
            }
            *gaps += seq - self.next_seq;
            self.next_seq = seq + 1;
            self.outstanding.insert(seq);
            return true;
        };
        if in_log || seen.contains(&seq) {
            // A record the log holds is no hole, nor is any before it (the log holds each
            // actor's records in order): the stream goes on past it. Otherwise, when a resend
            // of logged records came first after the restart, the first new record counted
            // every one of them as skipped (a chaos run once reported 209 such "gaps", each
            // also a duplicate).
            if in_log && seq >= self.next_seq {
                self.next_seq = seq + 1;
            }
            return false;
        }
        if seq >= self.next_seq {
            *gaps += seq - self.next_seq;
            self.next_seq = seq + 1;
        } else if seq >= *first {
            *gaps = gaps.saturating_sub(1); // a hole counted above, filled
        }
        seen.insert(seq);
        if seen.len() as u64 > RECOVERY_MEMORY {
            let keep = seen.split_off(&(self.next_seq.saturating_sub(RECOVERY_MEMORY / 2)));
            *seen = keep;
        }
        self.outstanding.insert(seq);
        true
    }

    /// Records the actor may forget: everything before the oldest one not yet durable.
    fn durable(&self) -> u64 {
        self.outstanding.first().copied().unwrap_or(self.next_seq)
    }
}

#[cfg(test)]
mod tests {
    /// A restarted replay's first record of a stream can be one its actor sent before it
    /// noticed the restart (93), before the resends (58…): until they come, its acks must not
    /// pass for "everything below 93 is logged" (`lowest` says how far down it has received).
    #[test]
    fn a_restarted_replay_says_how_far_down_it_has_received_a_stream() {
        use super::Stream;
        let mut gaps = 0;
        let mut s = Stream::new(0, 93, true);
        assert!(s.take(93, false, &mut gaps) && s.take(94, false, &mut gaps));
        assert_eq!((s.lowest, s.durable()), (93, 93));
        for seq in 58..93 {
            assert!(s.take(seq, false, &mut gaps), "{seq}");
        }
        assert_eq!((s.lowest, s.durable(), gaps), (58, 58, 0));
        // A resend the log holds already (a duplicate) counts as received too.
        let mut s = Stream::new(0, 70, true);
        assert!(!s.take(57, true, &mut gaps));
        assert_eq!(s.lowest, 57);
        // A stream seen from its start.
        let mut s = Stream::new(0, 0, false);
        assert!(s.take(0, false, &mut gaps) && s.take(1, false, &mut gaps));
        assert_eq!(s.lowest, 0);
    }

    #[test]
    fn a_logged_key_is_known_exactly_near_the_end_of_the_log() {
        use super::LoggedKeys;
        let mut k = LoggedKeys::default();
        // Logged after a restart: records 0..5000, then 5007 before the resends 5001..5006
        // (they waited in the rate limiter), which a second crash left out.
        for step in (0..=5000).chain([5007]) {
            k.insert((1, step));
        }
        for step in 5001..=5006 {
            assert!(!k.contains((1, step)), "{step} is not in the log");
        }
        assert!(k.contains((1, 5007)) && k.contains((1, 5000)));
        // Far below the newest, every key counts as logged (no resend reaches back there).
        assert!(k.contains((1, 10)) && k.contains((0, 99)));
        assert!(!k.contains((2, 0)), "a newer episode");
        assert_eq!(k.recent.len(), LoggedKeys::RECENT);
    }

    use super::*;

    /// After a restart the first records here may be resends of what the log holds: they are
    /// duplicates, and the new records after them are no gap.
    #[test]
    fn logged_resends_before_new_records_are_duplicates_not_gaps() {
        let mut gaps = 0;
        let mut s = Stream::new(0, 10, true);
        for seq in 10..15 {
            assert!(!s.take(seq, true, &mut gaps), "{seq} is in the log");
        }
        for seq in 15..20 {
            assert!(s.take(seq, false, &mut gaps), "{seq} is new");
        }
        assert_eq!(gaps, 0);
        // A real hole still counts, and a late resend fills it.
        assert!(s.take(22, false, &mut gaps));
        assert_eq!(gaps, 2);
        assert!(s.take(20, false, &mut gaps));
        assert_eq!(gaps, 1);
        assert!(!s.take(20, false, &mut gaps), "taken twice");
        assert_eq!(s.next_seq, 23);
    }

    /// The order the supervisor's restart usually gives: the actor's blocked new record first,
    /// then its resends (in the log, or not).
    #[test]
    fn a_new_record_before_the_resends_counts_no_gap() {
        let mut gaps = 0;
        let mut s = Stream::new(0, 30, true);
        assert!(s.take(30, false, &mut gaps));
        assert!(!s.take(25, true, &mut gaps));
        assert!(s.take(28, false, &mut gaps));
        assert!(s.take(31, false, &mut gaps));
        assert_eq!((gaps, s.next_seq), (0, 32));
    }
}
