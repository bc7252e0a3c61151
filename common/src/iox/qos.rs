//! The quality of service of every iceoryx2 service of pour, in one place.
//!
//! Whoever creates a service fixes its settings, and a process opening it with other settings
//! fails (or, with iceoryx2's lossy defaults, silently loses data: REFERENCE.md §5). So each
//! service has one named setting here, and [`super::Service::open`] is the only place that hands
//! them to iceoryx2.
use std::time::Duration;

/// The event the replay sleeps on: everything it serves wakes it through this one service.
pub const REPLAY_WAKE: &str = "pour/replay/wake";
/// The event the learner sleeps on: the replay's batches wake it.
pub const LEARNER_WAKE: &str = "pour/learner/wake";

/// Most actors a run may have (publisher and subscriber slots of the services actors use).
pub const MAX_ACTORS: usize = 64;

/// How long a sender of a lossless run service waits for a full receiver before the send
/// fails (and the caller reports and retries).
pub const BACKPRESSURE_REPORT: Duration = Duration::from_secs(5);

/// What a full receiver means for a sender.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Delivery {
    /// Nothing is overwritten (safe overflow off): a sender waits for room (backpressure) up to
    /// `backpressure_timeout`, then the send fails; a record that reached no receiver is
    /// retried for as long, then reported.
    Lossless {
        /// The longest a send waits for room or for a receiver.
        backpressure_timeout: Duration,
    },
    /// Latest value (safe overflow on): a full receiver loses its oldest record to the newest,
    /// and a record no receiver takes is simply gone. For snapshots that supersede each other.
    Latest,
}

/// Which event service a publish-subscribe service's senders notify after each send
/// (iceoryx2 publishers wake no one by themselves).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wake {
    /// None: receivers poll.
    None,
    /// The named event service, which several services may share (a process serving several
    /// sleeps on one event).
    Shared(&'static str),
    /// An event service of the service's own, `<name>/wake`.
    Own,
}

/// The settings of a publish-subscribe service.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Qos {
    /// Lossless or latest value.
    pub delivery: Delivery,
    /// Records a subscriber buffers per publisher.
    pub subscriber_buffer: usize,
    /// Records a new subscriber gets from before it connected.
    pub history: usize,
    /// Most publishers.
    pub max_publishers: usize,
    /// Most subscribers.
    pub max_subscribers: usize,
    /// Most nodes that may open the service.
    pub max_nodes: usize,
    /// Samples a subscriber may hold at once; `None`: iceoryx2's default.
    pub max_borrowed: Option<usize>,
    /// The event service senders notify.
    pub wake: Wake,
}

/// The settings of an event service.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EventQos {
    /// Most notifiers.
    pub max_notifiers: usize,
    /// Most listeners.
    pub max_listeners: usize,
    /// Most nodes that may open the service.
    pub max_nodes: usize,
}

/// Every event service (wake-ups, acknowledgements): room for all processes of a run.
pub const EVENTS: EventQos = EventQos {
    max_notifiers: MAX_ACTORS + 8,
    max_listeners: 8,
    max_nodes: MAX_ACTORS + 8,
};

/// Batch requests, learner → replay: lossless, waking the replay. The other lossless run
/// services are this with what they change.
pub const BATCH_REQUESTS: Qos = Qos {
    delivery: Delivery::Lossless {
        backpressure_timeout: BACKPRESSURE_REPORT,
    },
    subscriber_buffer: 64,
    history: 0,
    max_publishers: 2,
    max_subscribers: 4,
    max_nodes: 2 + 8,
    max_borrowed: None,
    wake: Wake::Shared(REPLAY_WAKE),
};

/// Episode summaries, actors → replay: lossless, every actor a publisher.
pub const EPISODES: Qos = Qos {
    max_publishers: MAX_ACTORS,
    max_nodes: MAX_ACTORS + 8,
    ..BATCH_REQUESTS
};

/// Transitions, actors → replay: as the episodes, with a deep buffer.
pub const TRANSITIONS: Qos = Qos {
    subscriber_buffer: 256,
    ..EPISODES
};

/// Priority updates, learner → replay: lossless slices, one subscriber holding one message at
/// a time.
pub const PRIORITIES: Qos = Qos {
    max_subscribers: 1,
    max_borrowed: Some(1),
    ..BATCH_REQUESTS
};

/// Batches, replay → learner: as the priorities, with a shallower buffer, waking the learner.
pub const BATCHES: Qos = Qos {
    subscriber_buffer: 16,
    wake: Wake::Shared(LEARNER_WAKE),
    ..PRIORITIES
};

/// The probe stream of the wiring checks (`supervisor selfcheck`, the cross-process test):
/// lossless with a longer timeout, its own wake-up event, a buffer far smaller than the
/// checks' streams so they run into backpressure many times.
pub const PROBE: Qos = Qos {
    delivery: Delivery::Lossless {
        backpressure_timeout: Duration::from_secs(30),
    },
    max_publishers: 8,
    max_nodes: 8 + 8,
    wake: Wake::Own,
    ..BATCH_REQUESTS
};

/// Counters, every process → supervisor: latest value (records are cumulative snapshots),
/// every process a publisher. The other latest-value services are this with what they change.
pub const STATS: Qos = Qos {
    delivery: Delivery::Latest,
    subscriber_buffer: 4 * MAX_ACTORS,
    history: 0,
    max_publishers: MAX_ACTORS + 4,
    max_subscribers: 4,
    max_nodes: MAX_ACTORS + 8,
    max_borrowed: None,
    wake: Wake::None,
};

/// The replay's acknowledgements, replay → actors: latest value (each supersedes the last),
/// one publisher, every actor a subscriber.
pub const ACKS: Qos = Qos {
    max_publishers: 1,
    max_subscribers: MAX_ACTORS + 2,
    ..STATS
};

/// Weights, learner → actors: latest value with history 1, so a late or restarted actor gets
/// the newest weights at once; one publisher, every actor a subscriber holding one message.
pub const WEIGHTS: Qos = Qos {
    subscriber_buffer: 1,
    history: 1,
    max_publishers: 1,
    max_subscribers: MAX_ACTORS,
    max_borrowed: Some(1),
    ..STATS
};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_service_keeps_its_settings() {
        // (service, lossless timeout s, buffer, history, publishers, subscribers, nodes,
        // borrowed, wake): the settings the services were created with before they moved here.
        let lossless = |q: &Qos| match q.delivery {
            Delivery::Lossless {
                backpressure_timeout,
            } => Some(backpressure_timeout.as_secs()),
            Delivery::Latest => None,
        };
        let table = [
            (
                TRANSITIONS,
                Some(5),
                256,
                0,
                64,
                4,
                72,
                None,
                Wake::Shared(REPLAY_WAKE),
            ),
            (
                BATCH_REQUESTS,
                Some(5),
                64,
                0,
                2,
                4,
                10,
                None,
                Wake::Shared(REPLAY_WAKE),
            ),
            (
                EPISODES,
                Some(5),
                64,
                0,
                64,
                4,
                72,
                None,
                Wake::Shared(REPLAY_WAKE),
            ),
            (
                PRIORITIES,
                Some(5),
                64,
                0,
                2,
                1,
                10,
                Some(1),
                Wake::Shared(REPLAY_WAKE),
            ),
            (
                BATCHES,
                Some(5),
                16,
                0,
                2,
                1,
                10,
                Some(1),
                Wake::Shared(LEARNER_WAKE),
            ),
            (PROBE, Some(30), 64, 0, 8, 4, 16, None, Wake::Own),
            (STATS, None, 256, 0, 68, 4, 72, None, Wake::None),
            (ACKS, None, 256, 0, 1, 66, 72, None, Wake::None),
            (WEIGHTS, None, 1, 1, 1, 64, 72, Some(1), Wake::None),
        ];
        for (q, timeout, buffer, history, publishers, subscribers, nodes, borrowed, wake) in table {
            let got = (
                lossless(&q),
                q.subscriber_buffer,
                q.history,
                q.max_publishers,
                q.max_subscribers,
                q.max_nodes,
                q.max_borrowed,
                q.wake,
            );
            let want = (
                timeout,
                buffer,
                history,
                publishers,
                subscribers,
                nodes,
                borrowed,
                wake,
            );
            assert_eq!(got, want, "{q:?}");
        }
    }
}
