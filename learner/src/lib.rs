//! The learning side of pour: TD3, DDPG and Double-DQN ([`algo`], one file each), target
//! networks ([`target`]), checkpoints of whole agents ([`checkpoint`]), the learner process
//! ([`service`]) and offline training ([`offline`]), all driving the one learner loop
//! ([`trainer`]) on a batch source ([`source`], or the replay service's client). The networks, the policy and the agent
//! config are `pour_agent`'s.
//!
//! [`selfcheck`] proves that libtorch is wired: tch builds, links and trains.
#![warn(missing_docs)]
pub mod adam;
pub mod algo;
pub mod bench;
pub mod checkpoint;
mod fused;
mod host;
pub mod offline;
pub mod selfcheck;
pub mod service;
pub mod source;
pub mod target;
pub mod trainer;
pub mod twin;
pub mod validator;

pub use algo::{Agent, Losses};
pub use pour_agent::{AgentConfig, AgentError, Decision, Policy, TrainState, nets, params};

/// Errors of the learning side.
#[derive(Debug, thiserror::Error)]
pub enum LearnerError {
    /// The networks, the policy or a checkpoint.
    #[error(transparent)]
    Agent(#[from] AgentError),
    /// The config is out of range.
    #[error(transparent)]
    Config(#[from] pour_common::config::ConfigError),
    /// A batch does not fit the agent.
    #[error("batch does not fit the agent: {0}")]
    BatchShape(String),
    /// NaN or infinity where a number must be finite.
    #[error("non-finite {0}")]
    NonFinite(&'static str),
    /// An optimiser's saved state.
    #[error(transparent)]
    Adam(#[from] adam::AdamError),
    /// libtorch refused something (a shape).
    #[error("libtorch: {0}")]
    Torch(#[from] tch::TchError),
    /// A checkpoint a new run was to start from (`train.init_from`) does not fit it.
    #[error("--init-from: {0}")]
    Init(String),
}

/// Tells glibc's allocator to keep freed memory for reuse instead of handing it back. An
/// update allocates and frees a few hundred tensors, many of them gradients and activations
/// of ~0.5 MB: above glibc's default mmap threshold (128 KiB, raised only as large blocks come
/// back), each was a fresh mapping whose pages the kernel zeroes and faults in, ~7 % of an
/// update's time under `perf`. With the thresholds at 256 MiB the same blocks are reused from
/// the heap; the learner's resident memory then stays at its peak (a few hundred MB), which
/// is flat over a run anyway. Call once, before the first tensor.
pub fn keep_freed_memory() {
    // SAFETY: mallopt only sets allocator parameters; it is called before other threads
    // allocate.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 256 << 20);
        libc::mallopt(libc::M_TRIM_THRESHOLD, 512 << 20);
    }
}
