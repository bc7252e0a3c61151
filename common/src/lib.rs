//! The shared vocabulary of pour.
//!
//! Everything more than one process must agree on lives here: the one run config
//! ([`config`]), the names of algorithms and
//! observation modes ([`spec`]), each mode's observation layout ([`layout`]), the wire records
//! exchanged over shared memory ([`wire`]), and the one function per iceoryx2 service that
//! creates or opens it ([`iox`]), so that every process builds a service with the same settings.
pub mod cli;
pub mod config;
pub mod iox;
pub mod layout;
pub mod spec;
pub mod transition;
pub mod wire;

pub use config::RunConfig;
pub use layout::{ObsField, ObsLayout};
pub use spec::{Algo, ObsMode};
pub use transition::{
    Batch, EpisodeReport, SinkError, Transition, TransitionSink, WeightSink, WeightSource, Weights,
};
