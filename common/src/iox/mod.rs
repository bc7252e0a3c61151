//! The iceoryx2 services of pour, each created through one function here.
//!
//! Whoever creates an iceoryx2 service fixes its settings, and a second process opening it with
//! other settings fails or, worse, silently inherits lossy defaults (REFERENCE.md §5: safe overflow
//! on, a subscriber buffer of 2). So every process builds a service through the function here, and
//! every run lives under its own [`RunPrefix`], which keeps two runs on a host apart.
use std::fmt::Debug;
use std::time::{Duration, Instant};

use iceoryx2::port::BackpressureAction;
use iceoryx2::port::backpressure_strategy::BackpressureStrategy;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{event, publish_subscribe};

use crate::wire::ProbeRecord;

pub mod run;
pub mod slices;
pub mod stats;
pub mod weights;
pub use slices::{SliceReceiver, SliceSender, SliceService, slice_service};
pub use stats::{Role, StatsPublisher, StatsRecord, StatsService, StatsSubscriber, stats_service};
pub use weights::{WeightsPublisher, WeightsService, WeightsSubscriber, weights_service};

/// The iceoryx2 service flavour for inter-process communication.
pub type Ipc = ipc::Service;

/// Errors of the iceoryx2 layer, one variant per operation, each naming what failed.
#[derive(Debug, thiserror::Error)]
pub enum IoxError {
    /// The run prefix cannot be used in shared-memory file names.
    #[error("invalid run prefix {0:?}: use 1 to 48 ASCII letters, digits, '-' or '_'")]
    InvalidPrefix(String),
    /// A node (a process's handle to iceoryx2) could not be created.
    #[error("cannot create iceoryx2 node {name:?}: {detail}")]
    Node { name: String, detail: String },
    /// A service could not be created or opened, e.g. because another process created it with
    /// incompatible settings or payload type.
    #[error("cannot open or create iceoryx2 service {service:?}: {detail}")]
    Service { service: String, detail: String },
    /// A publisher, subscriber, notifier or listener port could not be created.
    #[error("cannot create a {port} port on service {service:?}: {detail}")]
    Port {
        port: &'static str,
        service: String,
        detail: String,
    },
    /// Sending failed; with backpressure this includes a receiver that stayed full longer than the
    /// allowed wait, in which case the record was not delivered and is counted by the caller.
    #[error("sending on service {service:?} failed: {detail}")]
    Send { service: String, detail: String },
    /// A record was sent while no receiver was connected, so nobody got it.
    #[error("no receiver is connected to service {service:?}: the record was not delivered")]
    NoReceiver { service: String },
    /// Receiving or waiting failed.
    #[error("receiving on service {service:?} failed: {detail}")]
    Receive { service: String, detail: String },
    /// Fewer records than expected arrived before the deadline.
    #[error(
        "timed out on service {service:?}: received {received} of {expected} records in {waited:?}"
    )]
    Timeout {
        service: String,
        received: u64,
        expected: u64,
        waited: Duration,
    },
}

/// A run's namespace in iceoryx2: every shared-memory and discovery file of the run starts with
/// `pour_<name>_`, so runs (and parallel tests) never see each other's services.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunPrefix(String);

impl RunPrefix {
    /// Validates a run name for use as a prefix.
    pub fn new(name: &str) -> Result<Self, IoxError> {
        let ok = !name.is_empty()
            && name.len() <= 48
            && name
                .bytes()
                .all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_');
        if ok {
            Ok(Self(name.to_owned()))
        } else {
            Err(IoxError::InvalidPrefix(name.to_owned()))
        }
    }

    /// A prefix no other live process uses: `tag`, this process id and the time in nanoseconds.
    pub fn unique(tag: &str) -> Self {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos() % 1_000_000_000_000)
            .unwrap_or(0);
        let tag: String = tag
            .chars()
            .filter(|c| c.is_ascii_alphanumeric() || *c == '-' || *c == '_')
            .take(16)
            .collect();
        Self(format!("{tag}_{}_{nanos}", std::process::id()))
    }

    /// The run name.
    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// Removes what iceoryx2 leaves in `/dev/shm` for this prefix after all its nodes are gone
    /// (a small management file per prefix survives even a clean exit). Only call it once no
    /// process of the run is alive; returns how many files were removed.
    pub fn remove_leftovers(&self) -> std::io::Result<usize> {
        let start = format!("pour_{}_", self.0);
        let mut removed = 0;
        for entry in std::fs::read_dir("/dev/shm")? {
            let entry = entry?;
            if entry.file_name().to_string_lossy().starts_with(&start) {
                std::fs::remove_file(entry.path())?;
                removed += 1;
            }
        }
        Ok(removed)
    }

    /// The iceoryx2 configuration of this run: the defaults with the run's file prefix.
    pub fn config(&self) -> Result<Config, IoxError> {
        let mut config = Config::default();
        let prefix = format!("pour_{}_", self.0);
        config.global.prefix = FileName::new(prefix.as_bytes())
            .map_err(|_| IoxError::InvalidPrefix(self.0.clone()))?;
        Ok(config)
    }
}

/// Creates this process's node in the run. `name` appears in `iox2 node list` and in logs.
pub fn node(prefix: &RunPrefix, name: &str) -> Result<Node<Ipc>, IoxError> {
    let err = |detail: String| IoxError::Node {
        name: name.to_owned(),
        detail,
    };
    let node_name = NodeName::new(name).map_err(|e| err(format!("{e:?}")))?;
    NodeBuilder::new()
        .name(&node_name)
        .config(&prefix.config()?)
        .create::<Ipc>()
        .map_err(|e| err(e.to_string()))
}

/// Settings of a lossless stream; see [`stream_service`].
#[derive(Debug, Clone, Copy)]
pub struct StreamSettings {
    /// Records a subscriber buffers before the publisher must wait (backpressure).
    pub subscriber_buffer: usize,
    /// How long a publisher waits for a full subscriber before the send fails.
    pub backpressure_timeout: Duration,
    /// Most publishers (senders) the stream accepts.
    pub max_publishers: usize,
}

impl Default for StreamSettings {
    fn default() -> Self {
        Self {
            subscriber_buffer: 16,
            backpressure_timeout: Duration::from_secs(10),
            max_publishers: 8,
        }
    }
}

/// Opens or creates the event service `name`; every event service of a run has room for all its
/// processes (the settings of whoever creates a service are final, so they are the same for all).
pub fn event(node: &Node<Ipc>, name: &str) -> Result<event::PortFactory<Ipc>, IoxError> {
    let err = |detail: String| IoxError::Service {
        service: name.to_owned(),
        detail,
    };
    node.service_builder(&ServiceName::new(name).map_err(|e| err(format!("{e:?}")))?)
        .event()
        .max_notifiers(weights::MAX_ACTORS + 8)
        .max_listeners(8)
        .max_nodes(weights::MAX_ACTORS + 8)
        .open_or_create()
        .map_err(|e| err(e.to_string()))
}

/// Sleeps on an event service until something notifies it (no busy polling).
pub struct Waiter {
    service: String,
    listener: Listener<Ipc>,
}

impl Waiter {
    /// A listener on the event service `name`.
    pub fn new(node: &Node<Ipc>, name: &str) -> Result<Waiter, IoxError> {
        let listener = event(node, name)?
            .listener_builder()
            .create()
            .map_err(|e| IoxError::Port {
                port: "listener",
                service: name.to_owned(),
                detail: e.to_string(),
            })?;
        Ok(Waiter {
            service: name.to_owned(),
            listener,
        })
    }

    /// Sleeps until notified or `timeout` passes; a signal cuts it short.
    pub fn wait(&self, timeout: Duration) -> Result<(), IoxError> {
        match self.listener.timed_wait(|_| {}, timeout) {
            Ok(_) | Err(iceoryx2::port::listener::ListenerWaitError::InterruptSignal) => Ok(()),
            Err(e) => Err(IoxError::Receive {
                service: self.service.clone(),
                detail: e.to_string(),
            }),
        }
    }
}

/// Settings of the probe stream (the name the wiring checks use).
pub type ProbeSettings = StreamSettings;

/// A lossless stream of `T` records: a publish-subscribe service, the event service its
/// publishers use to wake the subscriber (iceoryx2 publishers do not wake anyone), and an event
/// service the subscriber answers on when it has what it expected.
pub struct StreamService<T: Debug + ZeroCopySend + 'static> {
    name: String,
    settings: StreamSettings,
    records: publish_subscribe::PortFactory<Ipc, T, ()>,
    wake: event::PortFactory<Ipc>,
    ack: event::PortFactory<Ipc>,
}

/// The probe stream of the wiring checks.
pub type ProbeService = StreamService<ProbeRecord>;
/// Its sending end.
pub type ProbeSender = StreamSender<ProbeRecord>;
/// Its receiving end.
pub type ProbeReceiver = StreamReceiver<ProbeRecord>;

/// Opens or creates the probe stream `stream` of the node's run (see [`stream_service`]).
pub fn probe_service(
    node: &Node<Ipc>,
    stream: &str,
    settings: StreamSettings,
) -> Result<ProbeService, IoxError> {
    stream_service(node, &format!("pour/probe/{stream}"), settings)
}

/// Opens or creates the lossless stream `name` of the node's run: safe overflow off (a full
/// subscriber is never overwritten), publishers wait for room (backpressure, bounded by the
/// settings' timeout), no history. Every process opens a stream through here, so all agree on
/// its settings.
pub fn stream_service<T: Debug + ZeroCopySend + 'static>(
    node: &Node<Ipc>,
    name: &str,
    settings: StreamSettings,
) -> Result<StreamService<T>, IoxError> {
    stream_service_waking(node, name, &format!("{name}/wake"), settings)
}

/// Like [`stream_service`], but senders wake the receiver through the event service `wake`,
/// which several streams may share (a process that serves several streams sleeps on one event).
pub fn stream_service_waking<T: Debug + ZeroCopySend + 'static>(
    node: &Node<Ipc>,
    name: &str,
    wake: &str,
    settings: StreamSettings,
) -> Result<StreamService<T>, IoxError> {
    let name = name.to_owned();
    let err = |detail: String| IoxError::Service {
        service: name.clone(),
        detail,
    };
    let records = node
        .service_builder(&ServiceName::new(&name).map_err(|e| err(format!("{e:?}")))?)
        .publish_subscribe::<T>()
        .enable_safe_overflow(false)
        .subscriber_max_buffer_size(settings.subscriber_buffer)
        .history_size(0)
        .max_publishers(settings.max_publishers)
        .max_subscribers(4)
        .max_nodes(settings.max_publishers + 8)
        .open_or_create()
        .map_err(|e| err(e.to_string()))?;
    let wake = event(node, wake)?;
    let ack = event(node, &format!("{name}/ack"))?;
    Ok(StreamService {
        name,
        settings,
        records,
        wake,
        ack,
    })
}

/// The sending end of a stream.
pub struct StreamSender<T: Debug + ZeroCopySend + 'static> {
    service: String,
    backpressure_timeout: Duration,
    publisher: Publisher<Ipc, T, ()>,
    notifier: Notifier<Ipc>,
    ack: Listener<Ipc>,
}

/// The receiving end of a stream.
pub struct StreamReceiver<T: Debug + ZeroCopySend + 'static> {
    service: String,
    subscriber: Subscriber<Ipc, T, ()>,
    listener: Listener<Ipc>,
    ack: Notifier<Ipc>,
}

impl<T: Debug + ZeroCopySend + 'static> StreamService<T> {
    /// A publisher that waits (up to the backpressure timeout) for a full subscriber, never
    /// overwriting or silently discarding a record.
    pub fn sender(&self) -> Result<StreamSender<T>, IoxError> {
        let port_err = |port, detail: String| IoxError::Port {
            port,
            service: self.name.clone(),
            detail,
        };
        let timeout = self.settings.backpressure_timeout;
        let publisher = self
            .records
            .publisher_builder()
            .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
            .set_backpressure_handler(move |info: &iceoryx2::port::BackpressureInfo| {
                if info.elapsed_time < timeout {
                    // Give the receiver the core instead of spinning on it.
                    std::thread::yield_now();
                    BackpressureAction::Retry
                } else {
                    BackpressureAction::DiscardDataAndFail
                }
            })
            .create()
            .map_err(|e| port_err("publisher", e.to_string()))?;
        let notifier = self
            .wake
            .notifier_builder()
            .create()
            .map_err(|e| port_err("notifier", e.to_string()))?;
        let ack = self
            .ack
            .listener_builder()
            .create()
            .map_err(|e| port_err("listener", e.to_string()))?;
        Ok(StreamSender {
            service: self.name.clone(),
            backpressure_timeout: timeout,
            publisher,
            notifier,
            ack,
        })
    }

    /// A subscriber and the listener that wakes it.
    pub fn receiver(&self) -> Result<StreamReceiver<T>, IoxError> {
        let port_err = |port, detail: String| IoxError::Port {
            port,
            service: self.name.clone(),
            detail,
        };
        let subscriber = self
            .records
            .subscriber_builder()
            .create()
            .map_err(|e| port_err("subscriber", e.to_string()))?;
        let listener = self
            .wake
            .listener_builder()
            .create()
            .map_err(|e| port_err("listener", e.to_string()))?;
        let ack = self
            .ack
            .notifier_builder()
            .create()
            .map_err(|e| port_err("notifier", e.to_string()))?;
        Ok(StreamReceiver {
            service: self.name.clone(),
            subscriber,
            listener,
            ack,
        })
    }
}

impl<T: Debug + ZeroCopySend + 'static> StreamSender<T> {
    /// Sends one record (written straight into shared memory) and wakes the receiver.
    ///
    /// A subscriber attaches to a new publisher only on its next receive, and until then a full
    /// buffer reports "delivered to nobody". iceoryx2 calls that success; on a lossless stream it
    /// is a record not yet delivered, so the send is retried (the receiver woken each time) until
    /// the backpressure timeout, then reported as [`IoxError::NoReceiver`].
    pub fn send(&self, record: T) -> Result<(), IoxError>
    where
        T: Copy,
    {
        let err = |detail: String| IoxError::Send {
            service: self.service.clone(),
            detail,
        };
        let start = Instant::now();
        loop {
            let sample = self
                .publisher
                .loan_uninit()
                .map_err(|e| err(e.to_string()))?;
            let delivered_to = sample
                .write_payload(record)
                .send()
                .map_err(|e| err(e.to_string()))?;
            self.notifier.notify().map_err(|e| err(e.to_string()))?;
            if delivered_to > 0 {
                return Ok(());
            }
            if start.elapsed() >= self.backpressure_timeout {
                return Err(IoxError::NoReceiver {
                    service: self.service.clone(),
                });
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    /// Waits until the receiver acknowledges the stream (see [`ProbeReceiver::acknowledge`]).
    /// A sender must not exit before: samples still queued live in its shared memory.
    pub fn wait_for_ack(&self, deadline: Duration) -> Result<(), IoxError> {
        let start = Instant::now();
        while start.elapsed() < deadline {
            let got = self
                .ack
                .timed_wait(
                    |_| {},
                    (deadline - start.elapsed()).min(Duration::from_millis(200)),
                )
                .map_err(|e| IoxError::Receive {
                    service: format!("{}/ack", self.service),
                    detail: e.to_string(),
                })?;
            if got > 0 {
                return Ok(());
            }
        }
        Err(IoxError::Timeout {
            service: format!("{}/ack", self.service),
            received: 0,
            expected: 1,
            waited: start.elapsed(),
        })
    }
}

impl StreamSender<ProbeRecord> {
    /// Sends records `0..count` stamped with this process's id; stops at the first failure.
    pub fn send_sequence(&self, count: u64) -> Result<u64, IoxError> {
        let pid = std::process::id();
        for seq in 0..count {
            self.send(ProbeRecord::new(seq, pid))?;
        }
        Ok(count)
    }
}

/// What a receiver saw of a probe stream.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct ProbeReport {
    /// Records received.
    pub received: u64,
    /// Records whose checksum and payload matched their sequence number.
    pub intact: u64,
    /// Records that arrived with the sequence number expected next from their sender.
    pub in_order: u64,
    /// Distinct sender process ids seen.
    pub senders: Vec<u32>,
}

impl<T: Debug + ZeroCopySend + Copy + 'static> StreamReceiver<T> {
    /// Takes every record waiting, in order, handing each to `f`; returns how many.
    pub fn drain(&self, mut f: impl FnMut(&T)) -> Result<u64, IoxError> {
        let mut n = 0;
        while let Some(sample) = self.subscriber.receive().map_err(|e| IoxError::Receive {
            service: self.service.clone(),
            detail: e.to_string(),
        })? {
            f(sample.payload());
            n += 1;
        }
        Ok(n)
    }

    /// Takes the oldest waiting record, if any (a copy; the shared-memory slot is released).
    pub fn try_take(&self) -> Result<Option<T>, IoxError> {
        Ok(self
            .subscriber
            .receive()
            .map_err(|e| IoxError::Receive {
                service: self.service.clone(),
                detail: e.to_string(),
            })?
            .map(|s| *s.payload()))
    }

    /// Sleeps until a sender wakes this receiver or `timeout` passes (no busy polling). A
    /// signal cuts the sleep short (the caller then checks for a termination request).
    pub fn wait(&self, timeout: Duration) -> Result<(), IoxError> {
        match self.listener.timed_wait(|_| {}, timeout) {
            Ok(_) | Err(iceoryx2::port::listener::ListenerWaitError::InterruptSignal) => Ok(()),
            Err(e) => Err(IoxError::Receive {
                service: self.service.clone(),
                detail: e.to_string(),
            }),
        }
    }

    /// Whether records are waiting.
    pub fn has_records(&self) -> Result<bool, IoxError> {
        self.subscriber
            .has_samples()
            .map_err(|e| IoxError::Receive {
                service: self.service.clone(),
                detail: e.to_string(),
            })
    }

    /// Tells the senders that everything expected arrived, so they may exit.
    pub fn acknowledge(&self) -> Result<(), IoxError> {
        self.ack.notify().map(|_| ()).map_err(|e| IoxError::Send {
            service: format!("{}/ack", self.service),
            detail: e.to_string(),
        })
    }
}

impl StreamReceiver<ProbeRecord> {
    /// Receives until `expected` records have arrived, sleeping on the wake-up event between
    /// bursts (no busy polling); fails with [`IoxError::Timeout`] after `deadline`.
    pub fn receive(&self, expected: u64, deadline: Duration) -> Result<ProbeReport, IoxError> {
        let err = |detail: String| IoxError::Receive {
            service: self.service.clone(),
            detail,
        };
        let start = Instant::now();
        let mut report = ProbeReport::default();
        let mut next_seq: Vec<(u32, u64)> = Vec::new();
        loop {
            while let Some(sample) = self.subscriber.receive().map_err(|e| err(e.to_string()))? {
                let r = *sample.payload();
                report.received += 1;
                if r.is_intact() {
                    report.intact += 1;
                }
                match next_seq.iter_mut().find(|(pid, _)| *pid == r.sender_pid) {
                    Some((_, next)) => {
                        if r.seq == *next {
                            report.in_order += 1;
                        }
                        *next = r.seq + 1;
                    }
                    None => {
                        if r.seq == 0 {
                            report.in_order += 1;
                        }
                        next_seq.push((r.sender_pid, r.seq + 1));
                        report.senders.push(r.sender_pid);
                    }
                }
            }
            if report.received >= expected {
                return Ok(report);
            }
            let waited = start.elapsed();
            if waited >= deadline {
                return Err(IoxError::Timeout {
                    service: self.service.clone(),
                    received: report.received,
                    expected,
                    waited,
                });
            }
            // A notification sent between the drain above and this wait is kept by the listener,
            // so the wait returns at once and nothing is missed.
            let slice = (deadline - waited).min(Duration::from_millis(200));
            self.listener
                .timed_wait(|_| {}, slice)
                .map_err(|e| err(e.to_string()))?;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn run_prefixes_are_validated() {
        assert!(RunPrefix::new("run-1_a").is_ok());
        for bad in ["", "a/b", "a b", "ü", &"x".repeat(49)] {
            assert!(
                matches!(RunPrefix::new(bad), Err(IoxError::InvalidPrefix(_))),
                "{bad:?} accepted"
            );
        }
        let u = RunPrefix::unique("t/e s");
        assert!(RunPrefix::new(u.as_str()).is_ok(), "{u:?}");
        assert_ne!(RunPrefix::unique("t"), RunPrefix::unique("t"));
    }

    #[test]
    fn in_process_round_trip_keeps_every_record_in_order() {
        // A subscriber buffer of 4 with 200 records forces the sender through backpressure.
        let prefix = RunPrefix::unique("unit");
        let settings = ProbeSettings {
            subscriber_buffer: 4,
            backpressure_timeout: Duration::from_secs(20),
            max_publishers: 8,
        };
        let node = node(&prefix, "receiver").unwrap();
        let service = probe_service(&node, "unit", settings).unwrap();
        let receiver = service.receiver().unwrap();
        let p2 = prefix.clone();
        let sender = std::thread::spawn(move || {
            let node = super::node(&p2, "sender").unwrap();
            let service = probe_service(&node, "unit", settings).unwrap();
            let sender = service.sender().unwrap();
            let sent = sender.send_sequence(200).unwrap();
            sender.wait_for_ack(Duration::from_secs(30)).unwrap();
            sent
        });
        let report = receiver.receive(200, Duration::from_secs(30)).unwrap();
        receiver.acknowledge().unwrap();
        assert_eq!(sender.join().unwrap(), 200);

        assert_eq!(report.received, 200);
        assert_eq!(report.intact, 200);
        assert_eq!(report.in_order, 200);
        assert_eq!(report.senders, vec![std::process::id()]);
        drop((receiver, service, node));
        prefix.remove_leftovers().unwrap();
    }
}
