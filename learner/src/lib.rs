//! The learning side of pour: the thesis's networks ([`nets`]), TD3, DDPG and Double-DQN
//! ([`algo`], one file each), their hyperparameters ([`config`]), the inference-only policy the
//! actors run ([`policy`]) and checkpoints ([`checkpoint`]).
//!
//! [`selfcheck`] proves that libtorch is wired: tch builds, links and trains.
pub mod algo;
pub mod checkpoint;
pub mod config;
pub mod nets;
pub mod offline;
pub mod params;
pub mod policy;
pub mod selfcheck;
pub mod service;

pub use algo::{Agent, Losses};
pub use config::AgentConfig;
pub use policy::{Decision, Policy};

/// Errors of the learning side.
#[derive(Debug, thiserror::Error)]
pub enum LearnerError {
    /// The config is out of range.
    #[error(transparent)]
    Config(#[from] config::ConfigError),
    /// A batch does not fit the agent.
    #[error("batch does not fit the agent: {0}")]
    BatchShape(String),
    /// A weights vector has the wrong length.
    #[error("weights have {got} values, the network has {expected}")]
    WeightsShape {
        /// Values received.
        got: usize,
        /// Parameters of the network.
        expected: usize,
    },
    /// Weights meant for another algorithm or observation mode.
    #[error("weights are for {got}, this policy is {expected}")]
    WeightsKind {
        /// What the message says.
        got: String,
        /// What the policy is.
        expected: String,
    },
    /// An observation of the wrong length.
    #[error("observation has {got} values, the {mode} layout has {expected}")]
    ObsShape {
        /// Values given.
        got: usize,
        /// The layout's dimension.
        expected: usize,
        /// The mode.
        mode: pour_common::ObsMode,
    },
    /// NaN or infinity where a number must be finite.
    #[error("non-finite {0}")]
    NonFinite(&'static str),
    /// libtorch refused something (loading a file, a shape).
    #[error("libtorch: {0}")]
    Torch(#[from] tch::TchError),
    /// A checkpoint file could not be read or written.
    #[error("checkpoint {path}: {message}")]
    Checkpoint {
        /// The file or directory.
        path: std::path::PathBuf,
        /// What went wrong.
        message: String,
    },
}
