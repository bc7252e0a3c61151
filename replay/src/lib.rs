//! The replay side of pour: the replay buffer and service, the rate limiter, and the MCAP
//! transition logs and dumps.
//!
//! - [`buffer`]: the replay buffer, a preallocated ring of transitions sampled uniformly or by
//!   proportional prioritized replay over a [`sumtree`] (the sum tree of priorities).
//! - [`limiter`]: the rate limiter that keeps a distributed run on the thesis's
//!   update-to-data ratio (minimum size, samples per insert with a tolerance).
//! - [`service`]: the replay service process (`replay run`): takes the actors' transitions over
//!   iceoryx2, serves batches to the learner, applies priority updates, acknowledges what is
//!   durable and recovers a restarted replay from its log.
//! - [`refill`]: a resumed run's buffer refilled from the run's own log.
//! - [`logger`]: the service's writer thread that appends every accepted transition and episode
//!   to the run's MCAP log, rotating by size and counting what it had to drop.
//! - [`log`]: the data format (MCAP, JSON Schema messages) of logs, dumps and offline data
//!   sets: writer, reader, recovery of cut-off files and `replay inspect`'s summary.
//! - [`bench`](mod@bench): `replay bench`, insert and sample rates at full capacity.
//! - [`selfcheck`]: the proof that MCAP files are written and read back whole.
#![warn(missing_docs)]
pub mod bench;
pub mod buffer;
pub mod limiter;
pub mod log;
pub mod logger;
pub mod refill;
pub mod selfcheck;
pub mod service;
pub mod sumtree;
