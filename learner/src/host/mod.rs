//! The update's networks forward and backward written out on the host, without autograd: what
//! TD3, DDPG and Double-DQN run when their networks live on the CPU ([`crate::algo::td3`],
//! [`crate::algo::ddpg`], [`crate::algo::ddqn`]). Same mathematics as the libtorch formulation (tests compare every
//! output and every gradient), a fraction of its cost at batch 64:
//!
//! - the matrix products go straight to MKL's `sgemm` ([`gemm`]), the BLAS libtorch calls
//!   itself, so they cost what they cost there;
//! - what libtorch adds around ~250 small operations an update is gone: dispatch, an output
//!   tensor allocated per operation, autograd's graph, its saved tensors and its engine;
//! - the element-wise work (bias, LayerNorm, ReLU, tanh) is plain loops over buffers kept from
//!   one update to the next, and gradients land in buffers the optimiser reads in place.
//!
//! The weights stay in the agents' stores (checkpoints, the published policy and the tensor
//! path on other devices read them there): every layer reads its parameters in place through
//! [`layers::Param`]. Other devices keep the libtorch path.
mod gemm;
mod layers;
mod nets;

pub(crate) use nets::{HostCritic, HostNet, Source};

/// Why a store cannot be run on the host (another device or kind, or a layout the host
/// networks do not know): the agent then takes the libtorch path.
#[derive(Debug, thiserror::Error)]
#[error("host networks: {0}")]
pub struct HostError(pub(crate) String);

#[cfg(test)]
mod tests;
