//! The pouring environment (thesis chapter 3): a UR5 arm holding a cup of objects over a target
//! box, in rapier3d, with a small Gymnasium-like API ([`PourEnv::reset`], [`PourEnv::step`]).
//!
//! Rooms: [`physics`] (the rapier world), [`scene`] (cup, box, floor, objects), [`arm`] (UR5
//! kinematics), [`settings`] (object sets and shapes, κ), [`actions`] (continuous bounds and the
//! discrete tables), [`reward`] (the thesis's reward terms), [`reach`] (where the cup may go without touching
//! the scene), [`sensors`] (Cam1, Cam2), and
//! [`episode`] (the MDP that ties them together).
pub mod actions;
pub mod arm;
pub mod episode;
pub mod physics;
pub mod reach;
pub mod reward;
pub mod scene;
pub mod sensors;
pub mod settings;

pub use actions::Action;
pub use episode::{EnvConfig, EnvError, Phase, PourEnv, Step, StepInfo};
pub use settings::{Pile, Setting, Shape};
