//! What acting and learning share: the thesis's networks ([`nets`]), the inference-only policy
//! actors run ([`policy`]), the flat weights the learner publishes ([`params`]), the checkpoint
//! format ([`checkpoint`]) and the agent config (defined with the run config in
//! `pour_common::config`, re-exported here). Actors depend on this crate, never on the learner.
#![warn(missing_docs)]
pub mod checkpoint;
pub mod nets;
pub mod onnx;
pub mod params;
pub mod policy;

pub use checkpoint::TrainState;
pub use policy::{Decision, Policy};
pub use pour_common::config::{
    AgentConfig, ConfigError, DdpgConfig, DdqnConfig, NetConfig, Td3Config,
};

/// Errors of the networks, the policy and checkpoints.
#[derive(Debug, thiserror::Error)]
pub enum AgentError {
    /// The agent config is out of range.
    #[error(transparent)]
    Config(#[from] ConfigError),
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
    /// The policy cannot be written as an ONNX model.
    #[error("ONNX export: {message}")]
    Export {
        /// What is wrong.
        message: String,
    },
    /// A checkpoint file could not be read or written.
    #[error("checkpoint {path}: {message}")]
    Checkpoint {
        /// The file or directory.
        path: std::path::PathBuf,
        /// What went wrong.
        message: String,
    },
}
