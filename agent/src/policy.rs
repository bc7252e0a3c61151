//! The inference-only policy the actors run: the actor network (TD3, DDPG) or the online Q
//! network (Double-DQN), built from an [`AgentConfig`] and fed flat weights from the learner or
//! a checkpoint. Built from the same seed, it starts with exactly the agent's initial weights.
use pour_common::Weights;
use tch::nn::VarStore;
use tch::{Device, Tensor};

use crate::AgentConfig;
use crate::AgentError;
use crate::nets::{ActorNet, QNet};
use crate::params;

/// What the policy chose.
#[derive(Debug, Clone, PartialEq)]
pub enum Decision {
    /// A continuous action, physical units, within the bounds.
    Continuous(Vec<f32>),
    /// A discrete action index and every action's Q value.
    Discrete {
        /// argmax of `q`.
        index: usize,
        /// Q values.
        q: Vec<f32>,
    },
}

enum Net {
    Actor(ActorNet),
    Q(QNet),
}

/// A policy network for acting.
pub struct Policy {
    config: AgentConfig,
    vs: VarStore,
    net: Net,
    version: u64,
}

impl Policy {
    /// A policy with the initial weights an agent of `config` starts from (version 0).
    pub fn new(config: &AgentConfig) -> Result<Policy, AgentError> {
        config.validate()?;
        let mut rng = pour_common::stream::seeded(config.seed);
        let vs = VarStore::new(Device::Cpu);
        let layout = config.obs.layout();
        let net = if config.algo.discrete() {
            Net::Q(QNet::new(
                &vs.root(),
                layout,
                config.n_actions(),
                &config.net,
                config.still_bias(),
                &mut rng,
            ))
        } else {
            Net::Actor(ActorNet::new(
                &vs.root(),
                layout,
                &config.bounds(),
                &config.net,
                &mut rng,
            ))
        };
        Ok(Policy {
            config: config.clone(),
            vs,
            net,
            version: 0,
        })
    }

    /// The config.
    pub fn config(&self) -> &AgentConfig {
        &self.config
    }

    /// Version of the weights in use (0: initial).
    pub fn version(&self) -> u64 {
        self.version
    }

    /// Number of parameters (the length of a weights message).
    pub fn param_count(&self) -> usize {
        params::count(&self.vs)
    }

    /// The network's variables by name (`state.fc1.weight`, …), for the ONNX export.
    pub fn variables(&self) -> std::collections::HashMap<String, Tensor> {
        self.vs.variables()
    }

    /// The parameters, flattened.
    pub fn flat(&self) -> Vec<f32> {
        params::flatten(&self.vs)
    }

    /// Takes weights from the learner; refuses another algorithm's, mode's or shape's.
    pub fn load_weights(&mut self, w: &Weights) -> Result<(), AgentError> {
        if w.algo != self.config.algo || w.obs != self.config.obs {
            return Err(AgentError::WeightsKind {
                got: format!("{} {}", w.algo, w.obs),
                expected: format!("{} {}", self.config.algo, self.config.obs),
            });
        }
        params::load_flat(&self.vs, &w.data)?;
        self.version = w.version;
        Ok(())
    }

    /// Loads the policy file of a checkpoint (`policy.safetensors`).
    pub fn load_file(&mut self, path: &std::path::Path, version: u64) -> Result<(), AgentError> {
        self.vs.load(path).map_err(|e| AgentError::Checkpoint {
            path: path.to_owned(),
            message: e.to_string(),
        })?;
        self.version = version;
        Ok(())
    }

    /// The greedy decision for one observation (no exploration: that is the actor's).
    pub fn act(&self, obs: &[f32]) -> Result<Decision, AgentError> {
        let layout = self.config.obs.layout();
        if obs.len() != layout.dim() {
            return Err(AgentError::ObsShape {
                got: obs.len(),
                expected: layout.dim(),
                mode: self.config.obs,
            });
        }
        if obs.iter().any(|x| !x.is_finite()) {
            return Err(AgentError::NonFinite("observation"));
        }
        let x = Tensor::from_slice(obs).view([1, obs.len() as i64]);
        let out = tch::no_grad(|| match &self.net {
            Net::Actor(a) => a.forward(&x),
            Net::Q(q) => q.forward(&x),
        });
        let v = params::to_vec(&out);
        Ok(match self.net {
            Net::Actor(_) => Decision::Continuous(v),
            Net::Q(_) => {
                let index = v
                    .iter()
                    .enumerate()
                    .fold((0, f32::NEG_INFINITY), |best, (i, &q)| {
                        if q > best.1 { (i, q) } else { best }
                    })
                    .0;
                Decision::Discrete { index, q: v }
            }
        })
    }
}
