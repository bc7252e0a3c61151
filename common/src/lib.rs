//! The shared vocabulary of pour.
//!
//! Everything more than one process must agree on lives here: the names of algorithms and
//! observation modes ([`spec`]), each mode's observation layout ([`layout`]), the wire records
//! exchanged over shared memory ([`wire`]), and the one function per iceoryx2 service that
//! creates or opens it ([`iox`]), so that every process builds a service with the same settings.
pub mod cli;
pub mod iox;
pub mod layout;
pub mod spec;
pub mod transition;
pub mod wire;

pub use layout::{ObsField, ObsLayout};
pub use spec::{Algo, ObsMode};
pub use transition::{Batch, SinkError, Transition, TransitionSink, WeightSource, Weights};
