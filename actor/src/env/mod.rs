//! The pouring environment (thesis chapter 3): a UR5 arm holding a cup of objects over a target
//! box, in rapier3d, with a small Gymnasium-like API ([`PourEnv::reset`], [`PourEnv::step`]).
//!
//! Rooms: [`physics`] (the rapier world), [`scene`] (cup, box, floor, objects), [`arm`] (UR5
//! kinematics), [`settings`] (object sets and shapes, κ), [`actions`] (continuous bounds and the
//! discrete tables), [`reward`] (the thesis's reward terms), [`amount`] (the requested-amount task), [`reach`] (where the cup may go
//! without touching the scene), [`sensors`] (Cam1, Cam2), and the MDP that ties them together:
//! its config (every number of the environment: `[env]` of the one run config,
//! [`pour_common::config::EnvConfig`]), [`observation`] (written in the layout of
//! `pour_common::layout`), [`step`] (a step's phases and physics substeps) and [`episode`]
//! ([`PourEnv`]: reset and step).
pub mod actions;
pub mod amount;
pub mod arm;
pub mod episode;
pub mod motion;
pub mod observation;
pub mod physics;
pub mod reach;
mod reach_cache;
pub mod reward;
pub mod scene;
pub mod sensors;
pub mod settings;
pub mod step;

pub use actions::Action;
pub use episode::{EnvError, PourEnv};
pub use settings::{Pile, Setting, Shape};
pub use step::{Phase, Step, StepInfo};
