//! The stats service, every process → supervisor: each process publishes a cumulative
//! [`StatsRecord`] about twice a second, when it becomes ready or stops, and (actors) before
//! each transition it hands to the replay, so the supervisor's count of what an actor
//! published is exact even when the actor is killed. Records are snapshots of counters, so a
//! newer one supersedes an older one: the service keeps the latest ([`qos::STATS`]), and the
//! supervisor never needs the ones in between.
use iceoryx2::prelude::*;

use super::error::{OpenError, PortError, ReceiveError, SendError};
use super::service::{Receiver, Sender, Service};
use super::{Ipc, qos};

/// A wire value that names no variant of the enum it encodes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("{value} is not a valid {field} on the wire")]
pub struct UnknownWireValue {
    /// The field.
    pub field: &'static str,
    /// The value received.
    pub value: u32,
}

/// Which process a record is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum Role {
    /// The replay service.
    Replay = 1,
    /// The learner.
    Learner = 2,
    /// An actor.
    Actor = 3,
    /// A multi-host bridge (`supervisor bridge`): the main host's hub (id 0) or a joined
    /// host's end (id: the host's number).
    Bridge = 4,
}

impl Role {
    /// Every role.
    pub const ALL: [Role; 4] = [Role::Replay, Role::Learner, Role::Actor, Role::Bridge];
}

impl TryFrom<u32> for Role {
    type Error = UnknownWireValue;

    fn try_from(value: u32) -> Result<Role, UnknownWireValue> {
        from_wire("role", value, &Role::ALL, |r| r as u32)
    }
}

/// Where a process is in its life.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum ProcessState {
    /// Ready and working (its first record says so).
    Running = 1,
    /// Stopped in order: its counters are final.
    Stopped = 2,
}

impl ProcessState {
    /// Every state.
    pub const ALL: [ProcessState; 2] = [ProcessState::Running, ProcessState::Stopped];

    /// [`ProcessState::Stopped`] for a process that is stopping, else
    /// [`ProcessState::Running`].
    pub fn stopping(stopping: bool) -> ProcessState {
        if stopping {
            ProcessState::Stopped
        } else {
            ProcessState::Running
        }
    }
}

impl TryFrom<u32> for ProcessState {
    type Error = UnknownWireValue;

    fn try_from(value: u32) -> Result<ProcessState, UnknownWireValue> {
        from_wire("process state", value, &ProcessState::ALL, |s| s as u32)
    }
}

/// The variant of `all` whose wire value is `value`.
fn from_wire<E: Copy>(
    field: &'static str,
    value: u32,
    all: &[E],
    wire: fn(E) -> u32,
) -> Result<E, UnknownWireValue> {
    all.iter()
        .copied()
        .find(|e| wire(*e) == value)
        .ok_or(UnknownWireValue { field, value })
}

/// A process's counters, cumulative since it started. Every field means one thing; a field
/// that is not about the record's role stays 0.
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("pour::StatsRecord.v4")]
#[repr(C)]
pub struct StatsRecord {
    /// [`Role`] as u32.
    pub role: u32,
    /// Actor id (0 for the others).
    pub id: u32,
    /// Process id (set by [`StatsPublisher::publish`]).
    pub pid: u32,
    /// [`ProcessState`] as u32.
    pub state: u32,
    /// Sequence number of this record from this process (set by [`StatsPublisher::publish`]).
    pub seq: u64,
    /// Actor: episodes finished.
    pub episodes: u64,
    /// Actor: environment steps taken.
    pub env_steps: u64,
    /// Actor: transitions handed to the replay's stream (counted as each is handed over).
    pub transitions_published: u64,
    /// Actor: times it waited for the replay (a full stream, or the rate limiter's window).
    pub sink_waits: u64,
    /// Actor: the policy version it acts with.
    pub policy_applied: u64,
    /// Actor: outliers summed over its recent episodes (see `recent_episodes`).
    pub recent_outliers: u64,
    /// Actor: episodes the recent sum covers.
    pub recent_episodes: u64,
    /// Actor: environment steps per second over the last interval.
    pub env_steps_per_s: f64,
    /// Replay: transitions taken from the actors' streams.
    pub transitions_received: u64,
    /// Replay: of those, refused (bad record, wrong layout, NaN): counted, never stored.
    pub transitions_refused: u64,
    /// Replay: records missing inside an actor's stream (a sequence number skipped).
    pub sequence_gaps: u64,
    /// Replay: transitions the rate limiter has admitted into the buffer.
    pub transitions_inserted: u64,
    /// Replay: transitions held.
    pub replay_len: u64,
    /// Replay: batches served.
    pub batches_served: u64,
    /// Replay: priority updates refused (wrong length or slots).
    pub priorities_refused: u64,
    /// Replay: messages the transition log could not take (writer behind).
    pub log_dropped: u64,
    /// Learner: updates, with those of a resumed checkpoint.
    pub updates: u64,
    /// Learner: batches refused (wrong layout).
    pub batches_refused: u64,
    /// Learner: the latest policy version published.
    pub policy_published: u64,
    /// Learner: updates per second over the last interval.
    pub updates_per_s: f64,
    /// Learner: the last update's critic loss (NaN before the first).
    pub critic_loss: f64,
    /// Learner: mean outliers of the last greedy validation (NaN before the first).
    pub validation_outliers: f64,
    /// Learner: the policy version of the last greedy validation (0 before the first).
    pub validation_version: u64,
    /// Replay: transitions recovered from the run's log at a restart (counted in
    /// `transitions_received`, which then covers every incarnation).
    pub transitions_recovered: u64,
    /// Replay: records sent again after a replay restart that its log already held (not
    /// counted in `transitions_received`).
    pub transitions_duplicate: u64,
}

impl StatsRecord {
    /// The record's role; an unknown wire value is refused.
    pub fn role(&self) -> Result<Role, UnknownWireValue> {
        Role::try_from(self.role)
    }

    /// The record's process state; an unknown wire value is refused.
    pub fn state(&self) -> Result<ProcessState, UnknownWireValue> {
        ProcessState::try_from(self.state)
    }

    /// A record of `role` (actor `id`) in `state`, every counter 0.
    pub fn new(role: Role, id: u32, state: ProcessState) -> StatsRecord {
        StatsRecord {
            role: role as u32,
            id,
            state: state as u32,
            ..Default::default()
        }
    }
}

/// The stats service of a run.
pub struct StatsService(Service<StatsRecord>);

/// Opens or creates the stats service.
pub fn stats_service(node: &Node<Ipc>) -> Result<StatsService, OpenError> {
    Ok(StatsService(Service::open(
        node,
        "pour/stats",
        &qos::STATS,
        0,
    )?))
}

impl StatsService {
    /// A publisher for one process.
    pub fn publisher(&self) -> Result<StatsPublisher, PortError> {
        Ok(StatsPublisher {
            sender: self.0.sender()?,
            seq: 0,
        })
    }

    /// The supervisor's subscriber.
    pub fn subscriber(&self) -> Result<StatsSubscriber, PortError> {
        Ok(StatsSubscriber(self.0.receiver()?))
    }
}

/// A process's stats publisher.
pub struct StatsPublisher {
    sender: Sender<StatsRecord>,
    seq: u64,
}

impl StatsPublisher {
    /// Publishes a snapshot (its `seq` and `pid` are set here).
    pub fn publish(&mut self, mut record: StatsRecord) -> Result<(), SendError> {
        self.seq += 1;
        record.seq = self.seq;
        record.pid = std::process::id();
        self.sender.send(record)
    }

    /// Publishes a record another process made, as it is (its `pid` and `seq` kept): the
    /// multi-host bridge hands a remote actor's records to this host's supervisor.
    pub fn forward(&mut self, record: StatsRecord) -> Result<(), SendError> {
        self.sender.send(record)
    }
}

/// The supervisor's stats subscriber.
pub struct StatsSubscriber(Receiver<StatsRecord>);

impl StatsSubscriber {
    /// Every record waiting.
    pub fn drain(&self) -> Result<Vec<StatsRecord>, ReceiveError> {
        let mut out = Vec::new();
        self.0.drain(|r| out.push(*r))?;
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wire_values_convert_both_ways_and_unknown_ones_are_refused() {
        for s in ProcessState::ALL {
            assert_eq!(ProcessState::try_from(s as u32), Ok(s));
        }
        for r in Role::ALL {
            assert_eq!(Role::try_from(r as u32), Ok(r));
        }
        assert_eq!(
            (
                Role::Replay as u32,
                Role::Learner as u32,
                Role::Actor as u32,
                Role::Bridge as u32
            ),
            (1, 2, 3, 4)
        );
        assert_eq!(
            (ProcessState::Running as u32, ProcessState::Stopped as u32),
            (1, 2)
        );
        assert!(ProcessState::try_from(0).is_err(), "an all-zero record");
        assert!(ProcessState::try_from(3).is_err());
        assert!(Role::try_from(0).is_err());
        assert!(Role::try_from(5).is_err());
        let r = StatsRecord::new(Role::Actor, 4, ProcessState::Stopped);
        assert_eq!(
            (r.role(), r.state(), r.id),
            (Ok(Role::Actor), Ok(ProcessState::Stopped), 4)
        );
        assert!(StatsRecord::default().state().is_err());
    }
}
