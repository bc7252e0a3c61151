//! Checkpoints of whole agents (every network, to resume training), in the format of
//! [`pour_agent::checkpoint`].
use std::path::Path;

use pour_agent::checkpoint as format;
pub use pour_agent::checkpoint::{TrainState, load_config, load_policy, load_state};
use tch::Device;

use crate::LearnerError;
use crate::algo::{self, Agent};

/// Writes `agent` and `state` (its update counter set from the agent) with the run's resolved
/// config text to the checkpoint directory `dir`, replacing it atomically.
pub fn save(
    dir: &Path,
    agent: &dyn Agent,
    state: &TrainState,
    run_config: &str,
) -> Result<(), LearnerError> {
    let mut state = state.clone();
    state.updates = agent.updates();
    let stores = agent.stores();
    let optimizers = agent.optimizers();
    Ok(format::save_with(
        dir,
        &stores,
        agent.config(),
        &state,
        run_config,
        |tmp| {
            for (name, opt) in &optimizers {
                let file = tmp.join(format!("{name}.adam.safetensors"));
                opt.save(&file)
                    .map_err(|e| pour_agent::AgentError::Checkpoint {
                        path: file.clone(),
                        message: e.to_string(),
                    })?;
            }
            Ok(())
        },
    )?)
}

/// Rebuilds the agent of a checkpoint, every network loaded and, where the checkpoint holds
/// them (written since optimiser state is saved), its optimisers' state, to resume training.
/// Returns the agent, its counters and whether the optimisers' state was there.
pub fn load_agent(
    dir: &Path,
    device: Device,
) -> Result<(Box<dyn Agent>, TrainState, bool), LearnerError> {
    let config = load_config(dir)?;
    let state = load_state(dir)?;
    let mut agent = algo::build(&config, device)?;
    format::load_stores(dir, agent.stores_mut())?;
    agent.stores_loaded();
    let mut all = true;
    for (name, opt) in agent.optimizers_mut() {
        let file = dir.join(format!("{name}.adam.safetensors"));
        if file.exists() {
            opt.load(&file)?;
        } else {
            all = false;
        }
    }
    agent.set_updates(state.updates);
    Ok((agent, state, all))
}
