//! The pouring environment. [`physics`] is the rapier3d world every scene is built in.
pub mod physics;
