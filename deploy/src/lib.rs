//! The supervisor's library: the run config ([`runconfig`]) and serial training ([`serial`]),
//! where the actor, replay and learner components run in one process.
pub mod bench;
pub mod bridge;
pub mod plot;
pub mod runconfig;
pub mod runtime;
pub mod serial;
pub mod transport_bench;
