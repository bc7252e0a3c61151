//! The actor side of pour: the pouring environment ([`env`]), pictures of episodes
//! ([`render`]), and later the actor process, exploration noise, evaluation and baselines.
//!
//! [`selfcheck`] proves the physics is wired (used by a test and by `actor selfcheck`).
pub mod baseline;
pub mod env;
pub mod render;
pub mod selfcheck;
