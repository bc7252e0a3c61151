//! A policy as an ONNX model with the actor's own meaning of its outputs: for Double-DQN, the
//! discrete action table (index → physical action) goes into the graph, so every exported
//! model gives `action` in physical units (see [`pour_agent::onnx`]).
use pour_agent::{AgentError, Policy};

use crate::env::actions::{DISCRETE_NONVISUAL, DISCRETE_VISUAL};

/// The ONNX model of `policy` (file bytes).
pub fn onnx_model(policy: &Policy) -> Result<Vec<u8>, AgentError> {
    let config = policy.config();
    let table: Vec<Vec<f32>> = if config.obs.visual() {
        DISCRETE_VISUAL.iter().map(|a| a.to_vec()).collect()
    } else {
        DISCRETE_NONVISUAL.iter().map(|a| a.to_vec()).collect()
    };
    pour_agent::onnx::export(policy, config.algo.discrete().then_some(&table[..]))
}

/// What a policy does on a real episode: its observations and, for each, the Rust policy's
/// output (the action in physical units; Double-DQN's Q values and index too). `actor export
/// --samples` writes it beside a model, so another runtime can be checked against it
/// (`benches/onnx_check.py`).
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct Samples {
    /// Observations, in the order the episode met them.
    pub observations: Vec<Vec<f32>>,
    /// The policy's action for each.
    pub actions: Vec<Vec<f32>>,
    /// Double-DQN: the Q values for each (empty otherwise).
    pub q: Vec<Vec<f32>>,
    /// Double-DQN: the greedy index for each (empty otherwise).
    pub index: Vec<usize>,
}

/// Plays one greedy episode (seed `seed`, at most `steps` observations) with `chooser` in
/// `env_config`'s environment and records what its policy outputs on each observation.
pub fn episode_samples(
    env_config: pour_common::config::EnvConfig,
    chooser: &mut crate::worker::Chooser,
    seed: u64,
    steps: usize,
) -> Result<Samples, crate::worker::WorkerError> {
    use pour_agent::Decision;
    let mut env = crate::env::PourEnv::new(env_config)?;
    let visual = chooser.policy.config().obs.visual();
    let mut s = Samples::default();
    let mut obs = env.reset(seed)?;
    loop {
        match chooser.policy.act(&obs)? {
            Decision::Continuous(a) => s.actions.push(a),
            Decision::Discrete { index, q } => {
                let a = if visual {
                    DISCRETE_VISUAL[index].to_vec()
                } else {
                    DISCRETE_NONVISUAL[index].to_vec()
                };
                s.actions.push(a);
                s.q.push(q);
                s.index.push(index);
            }
        }
        s.observations.push(obs.clone());
        if s.observations.len() >= steps {
            return Ok(s);
        }
        let (action, _) = chooser.choose(&obs, u64::MAX)?;
        let step = env.step(action)?;
        if step.terminated || step.truncated {
            return Ok(s);
        }
        obs = step.observation;
    }
}
