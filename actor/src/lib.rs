//! The actor side of pour: the pouring environment ([`env`]), and later the actor process,
//! exploration noise, evaluation and scripted baselines.
//!
//! [`selfcheck`] proves the physics is wired (used by a test and by `actor selfcheck`).
pub mod env;
pub mod selfcheck;
