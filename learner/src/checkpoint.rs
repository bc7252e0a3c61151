//! Checkpoints of whole agents (every network, to resume training), in the format of
//! [`pour_agent::checkpoint`].
use std::path::Path;

use pour_agent::checkpoint as format;
pub use pour_agent::checkpoint::{TrainState, load_config, load_policy, load_state, resolve};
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

/// What [`init_from`] did with each of the agent's networks.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct InitReport {
    /// Each store's name and where its weights came from: `<stem>.safetensors` of the
    /// checkpoint, another of its files (a target from its network), or `fresh`.
    pub stores: Vec<(String, String)>,
}

impl std::fmt::Display for InitReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let parts: Vec<String> = self
            .stores
            .iter()
            .map(|(s, from)| format!("{s} from {from}"))
            .collect();
        f.write_str(&parts.join(", "))
    }
}

/// Loads into a new `agent` the networks of the checkpoint `dir` (fine-tuning,
/// `train.init_from`): every store from its own file where the checkpoint has it, a target from
/// its network's file where only that is there, the rest left as built. The checkpoint's
/// algorithm, observations and layer sizes must be the agent's; its policy must be there.
pub fn init_from(agent: &mut dyn Agent, dir: &Path) -> Result<InitReport, LearnerError> {
    let theirs = load_config(dir)?;
    let ours = agent.config();
    if (theirs.algo, theirs.obs, &theirs.net) != (ours.algo, ours.obs, &ours.net) {
        return Err(LearnerError::Init(format!(
            "{} holds a {} {} agent with layers {:?} (layer norm {}, κ {}); this run builds a {} {} agent with layers {:?} (layer norm {}, κ {}): the networks must match",
            dir.display(),
            theirs.algo,
            theirs.obs,
            theirs.net.hidden,
            theirs.net.layer_norm,
            theirs.net.kappa_hidden,
            ours.algo,
            ours.obs,
            ours.net.hidden,
            ours.net.layer_norm,
            ours.net.kappa_hidden
        )));
    }
    // A target a checkpoint lacks starts as a copy of its network.
    let source = |stem: &str| match stem {
        "actor_target" | "target" => Some("policy"),
        "critic_targets" => Some("critics"),
        _ => None,
    };
    let mut report = InitReport { stores: Vec::new() };
    for (stem, vs) in agent.stores_mut() {
        let own = dir.join(format!("{stem}.safetensors"));
        let from = if own.exists() {
            Some(own)
        } else {
            source(stem)
                .map(|s| dir.join(format!("{s}.safetensors")))
                .filter(|f| f.exists())
        };
        match from {
            Some(file) => {
                vs.load(&file)
                    .map_err(|e| LearnerError::Init(format!("loading {}: {e}", file.display())))?;
                let name = file
                    .file_name()
                    .map_or(String::new(), |n| n.to_string_lossy().into());
                report.stores.push((stem.to_owned(), name));
            }
            None if stem == "policy" => {
                return Err(LearnerError::Init(format!(
                    "{} has no policy.safetensors",
                    dir.display()
                )));
            }
            None => report.stores.push((stem.to_owned(), "fresh".into())),
        }
    }
    agent.stores_loaded();
    Ok(report)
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
