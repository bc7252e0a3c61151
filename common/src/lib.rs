//! The shared vocabulary of pour.
//!
//! Everything more than one process must agree on lives here, each concept once: the one run
//! config ([`config`]), the names of algorithms and observation modes ([`spec`]), each mode's
//! observation layout ([`layout`]), one transition and the interfaces components exchange it
//! through ([`transition`]), one finished episode ([`episode`]), one run summary and why a run
//! ended ([`summary`]), the run directory's names and its one owner ([`rundir`]), the wire
//! records exchanged over shared memory with their conversions ([`wire`]), and the one function
//! per iceoryx2 service that creates or opens it ([`iox`]), so that every process builds a
//! service with the same settings.
#![warn(missing_docs)]
pub mod cli;
pub mod config;
pub mod episode;
pub mod iox;
pub mod layout;
pub mod rundir;
pub mod spec;
pub mod stream;
pub mod summary;
pub mod transition;
pub mod wire;

pub use config::RunConfig;
pub use episode::Episode;
pub use layout::{ObsField, ObsLayout};
pub use rundir::{RunDir, RunLock};
pub use spec::{Algo, ObsMode};
pub use summary::{BestValidation, Ending, RunMode, RunSummary};
pub use transition::{
    Batch, SinkError, Transition, TransitionSink, WeightSink, WeightSource, Weights,
};
