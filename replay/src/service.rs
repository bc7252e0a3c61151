//! The replay service process (`replay run`): takes transitions from the actors (iceoryx2,
//! lossless), holds them in the [`ReplayBuffer`], serves batches to the learner under the
//! [`RateLimiter`], applies priority updates, acknowledges each actor's stream, and publishes
//! its counters. It sleeps on one event service between bursts; SIGINT/SIGTERM stop it after
//! it has taken every transition still queued.
use std::collections::BTreeMap;
use std::path::Path;
use std::time::{Duration, Instant};

use pour_common::config::ConfigError;
use pour_common::iox::run::{self, Ack, BatchHeader};
use pour_common::iox::{
    self, IoxError, ProcessState, ReceiveError, Role, RunPrefix, SenderId, StatsRecord,
};
use pour_common::{Batch, RunConfig};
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
    /// Transitions written to the log.
    pub logged: u64,
    /// Messages the log could not take (writer behind).
    pub log_dropped: u64,
    /// The dump written on exit.
    pub dump: Option<std::path::PathBuf>,
}

/// Runs the replay service of `prefix` with the run directory's config until a termination
/// signal; returns its counters.
pub fn serve(run_dir: &Path, prefix: &RunPrefix) -> Result<Counters, ServiceError> {
    let side = RunConfig::load_run(run_dir)?;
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
    let mut counters = Counters::default();
    let config_text = std::fs::read_to_string(run_dir.join("config.toml")).unwrap_or_default();
    let meta = |kind: &str| LogMeta {
        kind: kind.into(),
        obs_mode: side.agent.obs.name().to_owned(),
        algo: side.agent.algo.name().to_owned(),
        obs_dim,
        action_dim,
        config: config_text.clone(),
    };
    for file in &side.log.prefill {
        let c = log::read(file, false)?;
        if c.meta.obs_mode != side.agent.obs.name() || c.meta.action_dim != action_dim {
            return Err(ServiceError::PrefillMismatch {
                path: file.clone(),
                message: format!(
                    "holds {} transitions ({} actions of {}), this run is {} ({} actions of {})",
                    c.meta.obs_mode,
                    c.meta.algo,
                    c.meta.action_dim,
                    side.agent.obs,
                    side.agent.algo,
                    action_dim
                ),
            });
        }
        for t in &c.transitions {
            buffer.push(t)?;
            counters.prefilled += 1;
        }
    }
    let started = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let mut logger = if side.log.enabled {
        Some(Logger::start(
            &run_dir.join("log"),
            &format!("replay-{started}"),
            meta("log"),
            &side.log,
        )?)
    } else {
        None
    };
    let episodes = run::episodes(&node)?.receiver()?;
    let mut limiter =
        RateLimiter::new(side.limiter.clone(), batch_size, side.train.learning_starts)
            .with_counts(counters.prefilled, 0);
    let mut rng = StdRng::seed_from_u64(side.train.seed ^ 0x5EED_0F4E_91A7);
    // One stream per actor process (a restarted actor's is new; what its predecessor left
    // queued still arrives, told apart by its sender), waiting transitions per actor.
    let mut streams: BTreeMap<SenderId, Stream> = BTreeMap::new();
    type Queue = std::collections::VecDeque<(SenderId, pour_common::Transition)>;
    let mut waiting: BTreeMap<u32, Queue> = BTreeMap::new();
    let mut next_actor = 0u32;
    let mut ack_failures = 0u64;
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
            counters.received += 1;
            let stream = streams.entry(from).or_insert(Stream {
                actor: record.actor,
                next_seq: 0,
                queued: 0,
            });
            counters.gaps += record.seq.saturating_sub(stream.next_seq);
            stream.next_seq = stream.next_seq.max(record.seq + 1);
            if !touched.contains(&from) {
                touched.push(from);
            }
            match record.decode() {
                Ok(t) => {
                    stream.queued += 1;
                    waiting
                        .entry(record.actor)
                        .or_default()
                        .push_back((from, t));
                }
                Err(e) => refuse(&mut counters, record.actor, &e.to_string()),
            }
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
            let (from, t) = waiting
                .get_mut(&actor)
                .and_then(|q| q.pop_front())
                .expect("non-empty");
            if let Some(s) = streams.get_mut(&from) {
                s.queued -= 1;
            }
            if !touched.contains(&from) {
                touched.push(from);
            }
            match buffer.push(&t) {
                Ok(_) => {
                    limiter.inserted();
                    if let Some(l) = logger.as_mut() {
                        l.transition(&t);
                    }
                }
                Err(e) => refuse(&mut counters, actor, &e.to_string()),
            }
        }
        for from in touched {
            let s = &streams[&from];
            let ack = Ack {
                stream: from.0,
                actor: s.actor,
                _pad: [0; 3],
                taken: s.next_seq,
                admitted: s.next_seq.saturating_sub(s.queued),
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
        // Episode summaries go to the log.
        episodes.drain(|e| {
            if let Some(l) = logger.as_mut() {
                l.episode(crate::logger::episode_msg(&e.report(), e.setting()));
            }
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
            let request = run_dir.join("dump-request");
            if let Ok(name) = std::fs::read_to_string(&request) {
                let path = run_dir.join("dumps").join(name.trim());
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
                ..StatsRecord::new(Role::Replay, 0, state)
            })?;
        }
        if done {
            if let Some(l) = logger.take() {
                counters.log_dropped = l.dropped;
                counters.logged = l.finish()?.transitions;
            }
            if side.log.dump_on_exit {
                let path = run_dir.join("dumps").join(format!("replay-{started}.mcap"));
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

/// What the replay knows of one actor stream.
struct Stream {
    /// The actor.
    actor: u32,
    /// The next sequence number expected (records taken so far, gaps included).
    next_seq: u64,
    /// Of its records, those waiting for the rate limiter.
    queued: u64,
}
