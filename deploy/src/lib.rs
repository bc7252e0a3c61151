//! The supervisor's library: the distributed runtime ([`runtime`]), serial training
//! ([`serial`]), where the actor, replay and learner components run in one process, the
//! multi-host bridge ([`bridge`]), the benchmarks ([`bench`](mod@bench), [`transport_bench`]) and the
//! learning curves ([`plot`]). The run config is `pour_common::RunConfig`.
#![warn(missing_docs)]
pub mod bench;
pub mod bridge;
pub mod plot;
pub mod runtime;
pub mod serial;
pub mod transport_bench;
