//! The stats service, every process → supervisor: each process publishes a cumulative
//! [`StatsRecord`] about once a second (and when it becomes ready or stops). Records are
//! snapshots of counters, so a newer one supersedes an older one: the service keeps the latest
//! (safe overflow on), and the supervisor never needs the ones in between.
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe;

use super::weights::MAX_ACTORS;
use super::{IoxError, Ipc};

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
}

impl Role {
    /// From the wire value.
    pub fn from_u32(v: u32) -> Option<Role> {
        match v {
            1 => Some(Role::Replay),
            2 => Some(Role::Learner),
            3 => Some(Role::Actor),
            _ => None,
        }
    }
}

/// A process's counters (cumulative since it started).
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("pour::StatsRecord.v1")]
#[repr(C)]
pub struct StatsRecord {
    /// [`Role`] as u32.
    pub role: u32,
    /// Actor id (0 for the others).
    pub id: u32,
    /// Process id.
    pub pid: u32,
    /// 1 once the process is ready, 2 when it has stopped in order.
    pub state: u32,
    /// Sequence number of this record from this process.
    pub seq: u64,
    /// Episodes finished (actors).
    pub episodes: u64,
    /// Environment steps (actors).
    pub env_steps: u64,
    /// Transitions published (actors) or received (replay).
    pub transitions: u64,
    /// Transitions refused or lost (actors: not delivered; replay: refused records).
    pub dropped: u64,
    /// Updates (learner) or batches served (replay).
    pub updates: u64,
    /// Policy version applied (actors) or published (learner).
    pub policy_version: u64,
    /// Transitions held (replay).
    pub replay_len: u64,
    /// Outliers summed over the recent episodes (actors; see `recent_episodes`).
    pub recent_outliers: u64,
    /// Episodes the recent sum covers.
    pub recent_episodes: u64,
    /// Steps or updates per second over the last interval.
    pub rate: f64,
    /// A loss or other role-specific figure (learner: last critic loss).
    pub value: f64,
}

/// The stats service of a run.
pub struct StatsService {
    name: String,
    factory: publish_subscribe::PortFactory<Ipc, StatsRecord, ()>,
}

/// Opens or creates the stats service.
pub fn stats_service(node: &Node<Ipc>) -> Result<StatsService, IoxError> {
    let name = "pour/stats".to_owned();
    let err = |detail: String| IoxError::Service {
        service: name.clone(),
        detail,
    };
    let factory = node
        .service_builder(&ServiceName::new(&name).map_err(|e| err(format!("{e:?}")))?)
        .publish_subscribe::<StatsRecord>()
        .enable_safe_overflow(true)
        .subscriber_max_buffer_size(4 * MAX_ACTORS)
        .history_size(0)
        .max_publishers(MAX_ACTORS + 4)
        .max_subscribers(4)
        .max_nodes(MAX_ACTORS + 8)
        .open_or_create()
        .map_err(|e| err(e.to_string()))?;
    Ok(StatsService { name, factory })
}

/// A process's stats publisher.
pub struct StatsPublisher {
    service: String,
    publisher: Publisher<Ipc, StatsRecord, ()>,
    seq: u64,
}

/// The supervisor's stats subscriber.
pub struct StatsSubscriber {
    service: String,
    subscriber: Subscriber<Ipc, StatsRecord, ()>,
}

impl StatsService {
    /// A publisher for one process.
    pub fn publisher(&self) -> Result<StatsPublisher, IoxError> {
        let publisher = self
            .factory
            .publisher_builder()
            .create()
            .map_err(|e| IoxError::Port {
                port: "publisher",
                service: self.name.clone(),
                detail: e.to_string(),
            })?;
        Ok(StatsPublisher {
            service: self.name.clone(),
            publisher,
            seq: 0,
        })
    }

    /// The supervisor's subscriber.
    pub fn subscriber(&self) -> Result<StatsSubscriber, IoxError> {
        let subscriber =
            self.factory
                .subscriber_builder()
                .create()
                .map_err(|e| IoxError::Port {
                    port: "subscriber",
                    service: self.name.clone(),
                    detail: e.to_string(),
                })?;
        Ok(StatsSubscriber {
            service: self.name.clone(),
            subscriber,
        })
    }
}

impl StatsPublisher {
    /// Publishes a snapshot (its `seq` is set here).
    pub fn publish(&mut self, mut record: StatsRecord) -> Result<(), IoxError> {
        self.seq += 1;
        record.seq = self.seq;
        record.pid = std::process::id();
        let sample = self.publisher.loan_uninit().map_err(|e| IoxError::Send {
            service: self.service.clone(),
            detail: e.to_string(),
        })?;
        sample
            .write_payload(record)
            .send()
            .map(|_| ())
            .map_err(|e| IoxError::Send {
                service: self.service.clone(),
                detail: e.to_string(),
            })
    }
}

impl StatsSubscriber {
    /// Every record waiting.
    pub fn drain(&self) -> Result<Vec<StatsRecord>, IoxError> {
        let mut out = Vec::new();
        while let Some(s) = self.subscriber.receive().map_err(|e| IoxError::Receive {
            service: self.service.clone(),
            detail: e.to_string(),
        })? {
            out.push(*s.payload());
        }
        Ok(out)
    }
}
