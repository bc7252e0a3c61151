//! The replay side of pour: the replay buffer and service, the rate limiter, and the MCAP
//! transition logs and dumps (later issues fill these rooms).
//!
//! For now it holds [`selfcheck`], the proof that MCAP files are written and read back whole.
pub mod selfcheck;
