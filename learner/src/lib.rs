//! The learning side of pour: networks with the thesis's architectures, TD3, DDPG and Double-DQN,
//! target networks, checkpoints, and the learner process (later issues fill these rooms).
//!
//! For now it holds [`selfcheck`], the proof that libtorch is wired: tch builds, links through
//! the project-local libtorch and trains.
pub mod selfcheck;
