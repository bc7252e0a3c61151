//! The replay side of pour: the replay buffer and service, the rate limiter, and the MCAP
//! transition logs and dumps (later issues fill these rooms).
//!
//! [`buffer`] holds the replay buffer (a preallocated ring, sampled uniformly or by proportional
//! prioritized replay over a [`sumtree`]); [`selfcheck`] is the proof that MCAP files are written
//! and read back whole.
#![warn(missing_docs)]
pub mod bench;
pub mod buffer;
pub mod limiter;
pub mod log;
pub mod logger;
pub mod selfcheck;
pub mod service;
pub mod sumtree;
