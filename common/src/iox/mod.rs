//! The iceoryx2 services of pour.
//!
//! Whoever creates an iceoryx2 service fixes its settings, and a second process opening it with
//! other settings fails or, worse, silently inherits lossy defaults (REFERENCE.md §5: safe
//! overflow on, a subscriber buffer of 2). So every service has its settings in [`qos`], is
//! opened through the one generic wrapper [`Service`], and is declared by name, payload and
//! settings in [`run`], [`weights`], [`stats`] or [`probe`]; every run lives under its own
//! [`RunPrefix`], which keeps two runs on a host apart. Each operation has its own error type
//! ([`error`]) that keeps iceoryx2's error as its source.
//!
//! | module | holds |
//! |---|---|
//! | [`qos`] | the settings of every service |
//! | [`service`] | the generic wrapper: [`Service`], [`Sender`], [`Receiver`], [`Event`] |
//! | [`error`] | one error enum per operation |
//! | [`prefix`] | [`RunPrefix`] and [`node`] |
//! | [`run`] | the services of a distributed run and their wire types |
//! | [`weights`], [`stats`], [`probe`] | the weights, stats and probe services |

pub mod error;
pub mod prefix;
pub mod probe;
pub mod qos;
pub mod run;
pub mod service;
pub mod stats;
pub mod weights;

pub use error::{
    IoxError, NodeError, OpenError, PortError, PrefixError, ReceiveError, SendError, WaitError,
};
pub use prefix::{RunPrefix, node};
pub use probe::{ProbeReceiver, ProbeReport, ProbeSender, ProbeService, probe_service};
pub use service::{Event, EventPort, Receiver, Sender, SenderId, Service, Signal, Waiter};
pub use stats::{
    ProcessState, Role, StatsPublisher, StatsRecord, StatsService, StatsSubscriber,
    UnknownWireValue, stats_service,
};
pub use weights::{WeightsPublisher, WeightsService, WeightsSubscriber, weights_service};

/// The iceoryx2 service flavour for inter-process communication.
pub type Ipc = iceoryx2::service::ipc::Service;
