//! The errors of the iceoryx2 layer, one enum per operation in iceoryx2's own style: each
//! variant names what failed, where (the service or node), and keeps iceoryx2's error as its
//! source.
use std::time::Duration;

use iceoryx2::node::NodeCreationFailure;
use iceoryx2::port::listener::{ListenerCreateError, ListenerWaitError};
use iceoryx2::port::notifier::{NotifierCreateError, NotifierNotifyError};
use iceoryx2::port::publisher::PublisherCreateError;
use iceoryx2::port::subscriber::SubscriberCreateError;
use iceoryx2::port::update_connections::ConnectionFailure;
use iceoryx2::prelude::SemanticStringError;
use iceoryx2::service::builder::event::EventOpenOrCreateError;
use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenOrCreateError;
use iceoryx2::service::service_name::ServiceNameError;

/// A run name that cannot be a run prefix.
#[derive(Debug, thiserror::Error)]
pub enum PrefixError {
    /// The name is empty, longer than 48 bytes, or holds other characters than ASCII letters,
    /// digits, '-' and '_'.
    #[error("invalid run prefix {0:?}: use 1 to 48 ASCII letters, digits, '-' or '_'")]
    Invalid(String),
    /// iceoryx2 refused the prefix as the start of its file names.
    #[error("iceoryx2 refuses the file prefix of run {prefix:?}")]
    FileName {
        /// The run name.
        prefix: String,
        /// iceoryx2's reason.
        #[source]
        source: SemanticStringError,
    },
}

/// Creating a process's node failed.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// The run prefix does not make an iceoryx2 configuration.
    #[error(transparent)]
    Prefix(#[from] PrefixError),
    /// The name is not a valid iceoryx2 node name.
    #[error("{name:?} is not a valid iceoryx2 node name")]
    Name {
        /// The name asked for.
        name: String,
        /// iceoryx2's reason.
        #[source]
        source: SemanticStringError,
    },
    /// iceoryx2 could not create the node (e.g. no room for its files).
    #[error("cannot create iceoryx2 node {name:?}")]
    Create {
        /// The node's name.
        name: String,
        /// iceoryx2's reason.
        #[source]
        source: NodeCreationFailure,
    },
}

/// Opening or creating a service failed.
#[derive(Debug, thiserror::Error)]
pub enum OpenError {
    /// The name is not a valid iceoryx2 service name.
    #[error("{service:?} is not a valid iceoryx2 service name")]
    Name {
        /// The name asked for.
        service: String,
        /// iceoryx2's reason.
        #[source]
        source: ServiceNameError,
    },
    /// The publish-subscribe service exists with other settings or another payload type, or
    /// could not be created.
    #[error("cannot open or create publish-subscribe service {service:?}")]
    PublishSubscribe {
        /// The service.
        service: String,
        /// iceoryx2's reason.
        #[source]
        source: PublishSubscribeOpenOrCreateError,
    },
    /// The event service exists with other settings, or could not be created.
    #[error("cannot open or create event service {service:?}")]
    Event {
        /// The service.
        service: String,
        /// iceoryx2's reason.
        #[source]
        source: EventOpenOrCreateError,
    },
}

/// Creating a port (publisher, subscriber, notifier or listener) failed, e.g. because the
/// service already has as many as its settings allow.
#[derive(Debug, thiserror::Error)]
pub enum PortError {
    /// A publisher could not be created.
    #[error("cannot create a publisher on {service:?}")]
    Publisher {
        /// The service.
        service: String,
        /// iceoryx2's reason.
        #[source]
        source: PublisherCreateError,
    },
    /// A subscriber could not be created.
    #[error("cannot create a subscriber on {service:?}")]
    Subscriber {
        /// The service.
        service: String,
        /// iceoryx2's reason.
        #[source]
        source: SubscriberCreateError,
    },
    /// A notifier could not be created.
    #[error("cannot create a notifier on {service:?}")]
    Notifier {
        /// The event service.
        service: String,
        /// iceoryx2's reason.
        #[source]
        source: NotifierCreateError,
    },
    /// A listener could not be created.
    #[error("cannot create a listener on {service:?}")]
    Listener {
        /// The event service.
        service: String,
        /// iceoryx2's reason.
        #[source]
        source: ListenerCreateError,
    },
}

/// Sending failed; nothing was delivered (a caller that retries counts it).
#[derive(Debug, thiserror::Error)]
pub enum SendError {
    /// No shared-memory sample could be loaned: all are in use, or the payload is longer than
    /// the service was sized for.
    #[error("cannot loan a sample on {service:?}")]
    Loan {
        /// The service.
        service: String,
        /// iceoryx2's reason.
        #[source]
        source: iceoryx2::port::LoanError,
    },
    /// The sample was not delivered; with backpressure this is a receiver that stayed full
    /// longer than the service's backpressure timeout.
    #[error("sending on {service:?} failed")]
    Deliver {
        /// The service.
        service: String,
        /// iceoryx2's reason.
        #[source]
        source: iceoryx2::port::SendError,
    },
    /// The receivers could not be woken.
    #[error("cannot notify the receivers of {service:?}")]
    Notify {
        /// The event service.
        service: String,
        /// iceoryx2's reason.
        #[source]
        source: NotifierNotifyError,
    },
    /// No receiver was connected for the whole backpressure timeout: nobody got the record.
    #[error("no receiver took the record on {service:?} within {waited:?}")]
    NoReceiver {
        /// The service.
        service: String,
        /// How long the sender retried.
        waited: Duration,
    },
    /// Receivers that appeared since the last send could not be connected.
    #[error("cannot connect new receivers of {service:?}")]
    Connect {
        /// The service.
        service: String,
        /// iceoryx2's reason.
        #[source]
        source: ConnectionFailure,
    },
}

/// Receiving failed.
#[derive(Debug, thiserror::Error)]
pub enum ReceiveError {
    /// iceoryx2 could not hand out a waiting sample.
    #[error("receiving on {service:?} failed")]
    Receive {
        /// The service.
        service: String,
        /// iceoryx2's reason.
        #[source]
        source: iceoryx2::port::ReceiveError,
    },
    /// Senders that appeared since the last receive could not be connected.
    #[error("cannot connect new senders of {service:?}")]
    Connect {
        /// The service.
        service: String,
        /// iceoryx2's reason.
        #[source]
        source: ConnectionFailure,
    },
}

/// Waiting for a wake-up or for expected records failed.
#[derive(Debug, thiserror::Error)]
pub enum WaitError {
    /// The listener failed while sleeping.
    #[error("waiting on {service:?} failed")]
    Listen {
        /// The event service.
        service: String,
        /// iceoryx2's reason.
        #[source]
        source: ListenerWaitError,
    },
    /// Receiving failed between two sleeps.
    #[error(transparent)]
    Receive(#[from] ReceiveError),
    /// Fewer records (or acknowledgements) than expected arrived before the deadline.
    #[error("timed out on {service:?}: received {received} of {expected} in {waited:?}")]
    Timeout {
        /// The service.
        service: String,
        /// What arrived.
        received: u64,
        /// What was expected.
        expected: u64,
        /// How long it waited.
        waited: Duration,
    },
}

/// Any operation of the iceoryx2 layer failed: what a process of a run wraps, whichever
/// operation it was. [`iox_error_conversions!`](crate::iox_error_conversions) lets `?` lift
/// each operation's error into a process's own error enum through this one.
#[derive(Debug, thiserror::Error)]
pub enum IoxError {
    /// Joining the run's shared memory.
    #[error(transparent)]
    Node(#[from] NodeError),
    /// Opening a service.
    #[error(transparent)]
    Open(#[from] OpenError),
    /// Creating a port.
    #[error(transparent)]
    Port(#[from] PortError),
    /// Sending.
    #[error(transparent)]
    Send(#[from] SendError),
    /// Receiving.
    #[error(transparent)]
    Receive(#[from] ReceiveError),
    /// Sleeping until woken.
    #[error(transparent)]
    Wait(#[from] WaitError),
}

/// Implements `From<E>` for every per-operation error `E` of the iceoryx2 layer on an error
/// enum whose variant `$variant` wraps an [`IoxError`], so `?` works on each operation.
#[macro_export]
macro_rules! iox_error_conversions {
    ($ty:ty, $variant:path) => {
        $crate::iox_error_conversions!(@each $ty, $variant,
            NodeError, OpenError, PortError, SendError, ReceiveError, WaitError);
    };
    (@each $ty:ty, $variant:path, $($e:ident),+) => {
        $(
            impl From<$crate::iox::$e> for $ty {
                fn from(e: $crate::iox::$e) -> Self {
                    $variant($crate::iox::IoxError::from(e))
                }
            }
        )+
    };
}
