//! The actor process of a distributed run (`actor run --run-dir D --id N --prefix P`): steps its
//! environment with the latest weights from the learner and its own exploration and seeds
//! (episode `e` is reset with a splitmix64 hash of the run seed, the id and `e`, and the
//! exploration stream is seeded by the same hash with episode `u64::MAX`:
//! [`crate::worker::episode_seed`]), publishes every transition to the replay (lossless: a full
//! replay makes it wait and report, never drop), and publishes its counters. On SIGTERM it finishes the step, waits
//! until the replay has taken everything it sent, and exits.
//!
//! It keeps every transition it sent until the replay's ack says it is durable (logged and
//! flushed), up to `limiter.actor_retain`; when a new replay's heartbeat shows the replay was
//! restarted, it sends them all again, in order, before anything new (the replay drops those
//! its log already holds). A restarted actor continues its predecessor's episode numbers
//! (`--resume-episodes`), so (actor, episode, step) names one transition in the whole run.
use std::collections::VecDeque;
use std::path::Path;
use std::time::{Duration, Instant};

use pour_common::RunConfig;
use pour_common::config::ConfigError;
use pour_common::iox::run::{self, Ack};
use pour_common::iox::{
    self, IoxError, ProcessState, Receiver, Role, RunPrefix, Sender, StatsPublisher, StatsRecord,
    qos,
};
use pour_common::wire::{EpisodeRecord, TransitionRecord};
use pour_common::{SinkError, Transition, TransitionSink};

use crate::worker::{ActorWorker, WorkerError};

/// Errors of the actor process.
#[derive(Debug, thiserror::Error)]
pub enum ProcessError {
    /// Shared memory (iceoryx2): joining the run, a service, a port, a send, a receive, a
    /// wait.
    #[error(transparent)]
    Iox(#[from] IoxError),
    /// The environment or policy.
    #[error(transparent)]
    Worker(#[from] WorkerError),
    /// The run's config.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The learner sent no weights in time.
    #[error("no weights from the learner after {0:?}")]
    NoWeights(Duration),
}

pour_common::iox_error_conversions!(ProcessError, ProcessError::Iox);

/// Hands transitions to the replay over iceoryx2; a full replay makes it wait (reporting every
/// few seconds), so nothing is lost while both live. Before each hand-over it publishes the
/// actor's counters with the transition counted, so the supervisor's count of what the actor
/// published stays exact even if the actor is killed: a transition is either received by the
/// replay or, killed in between, counted as lost.
struct IoxSink<'a> {
    sender: &'a Sender<TransitionRecord>,
    acks: &'a Receiver<Ack>,
    stats: &'a mut StatsPublisher,
    /// The actor's latest counters; the loop keeps them current between steps.
    snapshot: StatsRecord,
    node: &'a iceoryx2::prelude::Node<iox::Ipc>,
    id: u32,
    seq: u64,
    /// Records the replay has taken out of this process's shared memory.
    taken: u64,
    /// Records the replay's rate limiter has admitted.
    admitted: u64,
    /// Records the replay has made durable: the actor no longer keeps them.
    durable: u64,
    /// Records sent and not yet durable (oldest first), to send again after a replay restart.
    retained: VecDeque<TransitionRecord>,
    /// Most records kept.
    retain: u64,
    /// The replay process the acks come from (0 before the first).
    incarnation: u64,
    /// Where the resends to that replay began (0 for the first replay): its `durable` counts
    /// only once it has received this far down ([`durable_claim`]).
    resent_from: u64,
    /// The replay process the records were last sent again to (0: none).
    resent_to: u64,
    /// Times the replay restarted (seen by its heartbeat).
    replay_restarts: u64,
    /// Records sent again after replay restarts.
    resent: u64,
    /// Counters of the previous incarnations of this actor (subtracted from what it reports,
    /// the supervisor adds them up).
    resumed: (u64, u64),
    window: u64,
    waits: u64,
    stopping: bool,
}

impl IoxSink<'_> {
    /// The actor's counters now.
    fn counters(
        &self,
        worker: &ActorWorker,
        recent: &VecDeque<u32>,
        rate: f64,
        state: ProcessState,
    ) -> StatsRecord {
        StatsRecord {
            episodes: worker.episodes() - self.resumed.0,
            env_steps: worker.steps() - self.resumed.1,
            transitions_published: self.seq,
            sink_waits: self.waits,
            policy_applied: worker.policy_version(),
            recent_outliers: recent.iter().map(|o| *o as u64).sum(),
            recent_episodes: recent.len() as u64,
            env_steps_per_s: rate,
            ..StatsRecord::new(Role::Actor, self.id, state)
        }
    }

    /// Takes the replay's acks; when they come from a new replay process (restarted), first
    /// sends it again every record not yet durable.
    fn take_acks(&mut self) -> Result<(), SinkError> {
        let stream = self.sender.id().0;
        let mut acks = Vec::new();
        let id = self.id;
        self.acks
            .drain(|a| {
                if a.is_heartbeat() || (a.actor == id && a.stream == stream) {
                    acks.push(*a);
                }
            })
            .map_err(|_| SinkError::Disconnected)?;
        for a in acks {
            // Incarnations are start times: a newer one is a restarted replay.
            if a.incarnation > self.incarnation {
                let first = self.incarnation == 0;
                self.incarnation = a.incarnation;
                if !first {
                    self.replay_restarts += 1;
                    self.resend("the replay (or the bridge to it) restarted")?;
                }
            }
            // Only the replay process sent to now counts: a dead one's acks can still arrive
            // after its successor's first, and say nothing of what the successor holds.
            if a.is_heartbeat() || a.incarnation != self.incarnation {
                continue;
            }
            self.taken = self.taken.max(a.taken);
            self.admitted = self.admitted.max(a.admitted);
            match durable_claim(&a, self.incarnation, self.resent_from) {
                Some(d) => self.durable = self.durable.max(d),
                // The first replay this actor sees has not received the stream's start, and
                // nothing was sent again that could still come: what the actor sent before
                // that replay was there (started while the replay was down) went nowhere.
                None if self.resent_to != self.incarnation => {
                    self.resend("the replay has not received this stream's first records")?;
                }
                // The resends are on their way.
                None => {}
            }
        }
        let forget = self
            .durable
            .saturating_sub(self.seq - self.retained.len() as u64);
        self.retained
            .drain(..(forget as usize).min(self.retained.len()));
        Ok(())
    }

    /// Sends every record not yet durable again, oldest first, to the replay process the
    /// actor sends to now (a new one: what it has taken and admitted starts at what was
    /// durable).
    fn resend(&mut self, why: &str) -> Result<(), SinkError> {
        let base = self.seq - self.retained.len() as u64;
        self.taken = base;
        self.admitted = base;
        self.durable = base;
        self.resent_from = base;
        self.resent_to = self.incarnation;
        eprintln!(
            "actor {}: {why}; sending again the {} transitions it had not made durable (from {})",
            self.id,
            self.retained.len(),
            base
        );
        for record in &self.retained {
            send(
                self.node,
                self.sender,
                record,
                self.id,
                &mut self.waits,
                &mut self.stopping,
            )?;
            self.resent += 1;
        }
        Ok(())
    }
}

/// What an ack lets an actor forget: `Some(durable)` when it comes from the replay process
/// the actor sends to now (`incarnation`) and that replay has received the stream down to
/// where the resends began (`resent_from`); `None` otherwise.
///
/// A restarted replay counts everything below a stream's first record as in its recovered
/// log. That first record is where the actor's resends begin, unless records the actor sent
/// before it noticed the restart arrived first: then the replay's early acks called records
/// durable that only the dead replay had received, and the actor forgot them (a chaos run
/// under load lost 34 that way, the second replay crash right after the first). Acks of an
/// earlier replay process say nothing about what the current one holds.
fn durable_claim(a: &Ack, incarnation: u64, resent_from: u64) -> Option<u64> {
    (!a.is_heartbeat() && a.incarnation == incarnation && a.lowest <= resent_from)
        .then_some(a.durable)
}

/// How long a stopping actor keeps trying to hand over a transition: as long as it waits at
/// the end for the replay to take what it sent.
const STOP_HANDOVER: Duration = Duration::from_secs(30);

/// Sends `record`, waiting (and reporting) while the replay does not take it. Once the actor
/// is told to stop (`stopping`, which this sets when the signal comes while it waits: iceoryx2
/// reports a termination request once) it gives up after [`STOP_HANDOVER`]: a replay that
/// takes nothing for that long while the run stops is gone (the supervisor died and every
/// process got SIGTERM), and an actor blocked on it forever would outlive the run.
fn send(
    node: &iceoryx2::prelude::Node<iox::Ipc>,
    sender: &Sender<TransitionRecord>,
    record: &TransitionRecord,
    id: u32,
    waits: &mut u64,
    stopping: &mut bool,
) -> Result<(), SinkError> {
    let mut stopping_since: Option<Instant> = None;
    loop {
        match sender.send(*record) {
            Ok(()) => return Ok(()),
            Err(e) => {
                if !*stopping && node.wait(Duration::ZERO).is_err() {
                    *stopping = true;
                }
                if *stopping {
                    let since = *stopping_since.get_or_insert_with(Instant::now);
                    if since.elapsed() >= STOP_HANDOVER {
                        eprintln!(
                            "actor {id}: stopping, and the replay has taken nothing for {STOP_HANDOVER:?}: giving up transition {} and what follows",
                            record.seq
                        );
                        return Err(SinkError::Timeout);
                    }
                }
                *waits += 1;
                eprintln!(
                    "actor {id}: the replay has not taken transition {} for {:?} ({e}); still waiting",
                    record.seq,
                    qos::BACKPRESSURE_REPORT
                );
            }
        }
    }
}

impl TransitionSink for IoxSink<'_> {
    fn add(&mut self, t: Transition) -> Result<(), SinkError> {
        let record = TransitionRecord::encode(&t, self.seq).map_err(|_| SinkError::Timeout)?;
        // Keep at most `window` transitions beyond what the rate limiter has admitted, so a
        // throttled run's data stays fresh and every actor gets its share.
        let since = Instant::now();
        let mut reported = false;
        loop {
            self.take_acks()?;
            let kept = (self.retained.len() as u64) < self.retain;
            if (self.seq < self.admitted + self.window && kept) || self.stopping {
                break;
            }
            if self.node.wait(Duration::from_millis(1)).is_err() {
                self.stopping = true;
            }
            if !reported && since.elapsed() > qos::BACKPRESSURE_REPORT {
                reported = true;
                self.waits += 1;
                eprintln!(
                    "actor {}: the replay has admitted only {} and made durable {} of {} transitions for {:?}; waiting",
                    self.id,
                    self.admitted,
                    self.durable,
                    self.seq,
                    qos::BACKPRESSURE_REPORT
                );
            }
        }
        self.snapshot.transitions_published = self.seq + 1;
        self.snapshot.sink_waits = self.waits;
        self.stats
            .publish(self.snapshot)
            .map_err(|_| SinkError::Disconnected)?;
        send(
            self.node,
            self.sender,
            &record,
            t.actor,
            &mut self.waits,
            &mut self.stopping,
        )?;
        self.seq += 1;
        self.retained.push_back(record);
        Ok(())
    }
}

/// What an actor did.
#[derive(Debug, Clone, Copy, Default)]
pub struct Counters {
    /// Episodes finished.
    pub episodes: u64,
    /// Steps taken.
    pub steps: u64,
    /// Transitions published.
    pub published: u64,
    /// Transitions the replay acknowledged taking.
    pub acknowledged: u64,
    /// Latest weights version applied.
    pub policy_version: u64,
    /// Replay restarts seen, and the transitions sent again after them.
    pub replay_restarts: u64,
    /// Transitions sent again after replay restarts.
    pub resent: u64,
}

/// Where a restarted actor's predecessors left off: episodes and steps (the supervisor's
/// counts), so episode numbers, seeds and ε carry on.
#[derive(Debug, Clone, Copy, Default)]
pub struct Resume {
    /// Episode numbers used before (the next episode gets this number).
    pub episodes: u64,
    /// Steps taken before.
    pub steps: u64,
}

/// How long an actor waits for the learner's first weights.
pub const FIRST_WEIGHTS_TIMEOUT: Duration = Duration::from_secs(120);

/// Heap an actor makes resident at start and keeps: room for the largest episode's physics.
///
/// Each episode builds its rapier world anew, and the reset's fill (the pile dropped into the
/// cup, every object against every neighbour) is its busiest part: the solver's and the narrow
/// phase's buffers reach ~7 MiB there (heaptrack of `actor bench --objects 44`; a one-hour soak
/// saw single samples 7–16 MiB above an actor's median). glibc gave that memory back to the
/// system when the world was dropped and took it again at the next fill, so an actor's resident
/// set rose and fell with its episodes. With the heap kept (no trimming, nothing above
/// [`MMAP_ABOVE`] mapped apart) and this much of it resident from the start, the episodes
/// reuse the same memory and the resident set stays flat (issue 37's soak).
pub const HEAP_RESERVE: usize = 28 << 20;

/// Allocations at least this large get a mapping of their own, returned to the system on free
/// (glibc's largest setting; its default starts at 128 KiB and moves up on its own). Above
/// [`HEAP_RESERVE`], or the reserve itself would be such a mapping.
pub const MMAP_ABOVE: usize = 32 << 20;
const _: () = assert!(HEAP_RESERVE < MMAP_ABOVE);

/// Keeps freed memory in the actor's heap instead of returning it to the system, and makes
/// [`HEAP_RESERVE`] of it resident now (see there). Only the actor process does this: its
/// working set rises and falls every episode, the other processes' do not.
#[cfg(all(target_os = "linux", target_env = "gnu"))]
pub fn keep_heap() {
    // SAFETY: mallopt(3) only changes glibc's allocator settings; both values are in range.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, MMAP_ABOVE as i32);
        libc::mallopt(libc::M_TRIM_THRESHOLD, (4 * HEAP_RESERVE) as i32);
    }
    // Written page by page: memory fresh from the system is known to be zero, so a zeroed
    // allocation alone would leave it untouched (not resident). Freed, it stays in the heap.
    let mut block = vec![0u8; HEAP_RESERVE];
    for page in block.chunks_mut(4096) {
        page[0] = 1;
    }
    std::hint::black_box(&block);
}

/// Other systems' allocators keep their own policy.
#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
pub fn keep_heap() {}

/// Runs actor `id` of `prefix` until a termination signal.
pub fn serve(
    run_dir: &Path,
    id: u32,
    actors: u32,
    resume: Resume,
    prefix: &RunPrefix,
) -> Result<Counters, ProcessError> {
    let config = RunConfig::load_run(run_dir)?;
    tch::set_num_threads(1);
    keep_heap();
    let mut worker = ActorWorker::of(id, actors, &config)?;
    if resume.episodes > 0 || resume.steps > 0 {
        worker.resume_at(resume.episodes, resume.steps);
        eprintln!(
            "actor {id}: restarted; episodes continue at {}, steps at {}",
            resume.episodes, resume.steps
        );
    }
    let scale = config.explore.actor_scale(id, actors);
    if scale != 1.0 {
        eprintln!("actor {id} of {actors}: exploring at {scale:.4} of the config's scale (Ape-X)");
    }

    let node = iox::node(prefix, &format!("actor-{id}"))?;
    let _ = node.wait(Duration::ZERO);
    let sender = run::transitions(&node)?.sender()?;
    let episodes = run::episodes(&node)?.sender()?;
    let policy_len = worker.policy_len();
    let mut weights = iox::weights_service(&node, policy_len)?.subscriber()?;
    let acks = run::acks(&node)?.receiver()?;
    let mut stats = iox::stats_service(&node)?.publisher()?;
    let mut sink = IoxSink {
        sender: &sender,
        acks: &acks,
        stats: &mut stats,
        snapshot: StatsRecord::new(Role::Actor, id, ProcessState::Running),
        node: &node,
        id,
        seq: 0,
        taken: 0,
        admitted: 0,
        durable: 0,
        retained: VecDeque::new(),
        retain: config.limiter.actor_retain.max(1),
        incarnation: 0,
        resent_from: 0,
        resent_to: 0,
        replay_restarts: 0,
        resent: 0,
        resumed: (resume.episodes, resume.steps),
        window: config.limiter.actor_window.max(1),
        waits: 0,
        stopping: false,
    };

    // The first weights come from the learner; act only with them.
    let start = Instant::now();
    while !worker.sync(&mut weights)? {
        if node.wait(Duration::from_millis(20)).is_err() {
            return Ok(Counters::default());
        }
        if start.elapsed() > FIRST_WEIGHTS_TIMEOUT {
            return Err(ProcessError::NoWeights(FIRST_WEIGHTS_TIMEOUT));
        }
    }

    let mut recent: VecDeque<u32> = VecDeque::new();
    let mut last_stats = Instant::now() - Duration::from_secs(10);
    let mut window = (Instant::now(), 0u64);
    let mut rate = 0.0;
    loop {
        let stopping = node.wait(Duration::ZERO).is_err();
        sink.snapshot = sink.counters(&worker, &recent, rate, ProcessState::Running);
        if !stopping {
            worker.sync(&mut weights)?;
            if let Some(r) = worker.step(&mut sink)? {
                episodes.send(EpisodeRecord::new(&r))?;
                recent.push_back(r.outliers);
                if recent.len() > 20 {
                    recent.pop_front();
                }
            }
        }
        let stopping = stopping || sink.stopping;
        sink.take_acks().map_err(WorkerError::from)?;
        if stopping && sink.taken < sink.seq {
            // Queued samples live in this process's shared memory: wait for the replay.
            let deadline = Instant::now() + Duration::from_secs(30);
            while sink.taken < sink.seq && Instant::now() < deadline {
                std::thread::sleep(Duration::from_millis(5));
                sink.take_acks().map_err(WorkerError::from)?;
            }
        }
        let acknowledged = sink.taken;
        if stopping || last_stats.elapsed() >= Duration::from_millis(500) {
            if window.0.elapsed() >= Duration::from_secs(1) {
                rate = (worker.steps() - window.1) as f64 / window.0.elapsed().as_secs_f64();
                window = (Instant::now(), worker.steps());
            }
            last_stats = Instant::now();
            let state = ProcessState::stopping(stopping);
            sink.snapshot = sink.counters(&worker, &recent, rate, state);
            sink.stats.publish(sink.snapshot)?;
        }
        if stopping {
            return Ok(Counters {
                episodes: worker.episodes() - resume.episodes,
                steps: worker.steps() - resume.steps,
                published: sink.seq,
                acknowledged,
                policy_version: worker.policy_version(),
                replay_restarts: sink.replay_restarts,
                resent: sink.resent,
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_ack_lets_an_actor_forget_only_what_the_current_replay_holds() {
        let ack = |incarnation, lowest, durable| Ack {
            stream: 7,
            incarnation,
            lowest,
            durable,
            ..Ack::default()
        };
        // The first replay, seen from the stream's start.
        assert_eq!(durable_claim(&ack(5, 0, 40), 5, 0), Some(40));
        // A restarted replay (6) whose first record was 93, sent before the actor saw it;
        // the actor's resends begin at 58: nothing until the replay has received 58.
        assert_eq!(durable_claim(&ack(6, 93, 94), 6, 58), None);
        assert_eq!(durable_claim(&ack(6, 58, 58), 6, 58), Some(58));
        assert_eq!(durable_claim(&ack(6, 40, 95), 6, 58), Some(95));
        // The dead replay's late ack, and a heartbeat: nothing.
        assert_eq!(durable_claim(&ack(5, 0, 92), 6, 58), None);
        assert_eq!(durable_claim(&Ack::heartbeat(6), 6, 58), None);
    }
}
