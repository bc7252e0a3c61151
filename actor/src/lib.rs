//! The actor side of pour: the pouring environment ([`env`](mod@env)), pictures of episodes
//! ([`render`]), exploration ([`explore`]), the actor component that steps an environment with
//! the latest weights ([`worker`]), the evaluation protocol ([`eval`]) and scripted baselines
//! ([`baseline`]), both run on several threads by [`jobs`]; [`export`] writes a policy as ONNX.
//!
//! [`containment`] measures whether the cup holds its objects (the yardstick of physics
//! changes). [`selfcheck`] proves the physics is wired (used by a test and by `actor selfcheck`).
#![warn(missing_docs)]
pub mod baseline;
pub mod containment;
pub mod env;
pub mod eval;
pub mod explore;
pub mod export;
pub mod foxglove;
pub mod jobs;
pub mod process;
pub mod render;
pub mod selfcheck;
pub mod worker;
