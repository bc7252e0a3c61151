//! The learner process of a distributed run (`learner --run-dir D --prefix P`): keeps batch
//! requests in flight to the replay, updates the agent on each batch, sends priorities back
//! (prioritized replay), publishes versioned weights every `weights_every` updates, writes
//! checkpoints every `checkpoint_every_updates` and on shutdown, and publishes its counters.
use std::path::Path;
use std::time::{Duration, Instant};

use pour_common::iox::run::{self, BatchRequest, PriorityHeader};
use pour_common::iox::{
    self, NodeError, OpenError, PortError, ProcessState, ReceiveError, Role, RunPrefix, SendError,
    StatsRecord, WaitError,
};
use pour_common::{Batch, Weights};
use serde::Deserialize;
use tch::Device;

use crate::checkpoint::{self, TrainState};
use crate::{AgentConfig, LearnerError, algo, params};

/// Errors of the learner process.
#[derive(Debug, thiserror::Error)]
pub enum ServiceError {
    /// Joining the run's shared memory.
    #[error(transparent)]
    Node(#[from] NodeError),
    /// Opening a service.
    #[error(transparent)]
    Open(#[from] OpenError),
    /// Creating a port.
    #[error(transparent)]
    Port(#[from] PortError),
    /// Sending (requests, priorities, weights, stats).
    #[error(transparent)]
    Send(#[from] SendError),
    /// Receiving batches.
    #[error(transparent)]
    Receive(#[from] ReceiveError),
    /// Sleeping until woken.
    #[error(transparent)]
    Wait(#[from] WaitError),
    /// Learning.
    #[error(transparent)]
    Learner(#[from] LearnerError),
    /// The run's config or checkpoint.
    #[error("{0}")]
    Config(String),
}

/// The parts of the run config the learner reads.
#[derive(Debug, Clone, Deserialize)]
pub struct LearnerSide {
    /// The agent.
    pub agent: AgentConfig,
    /// Loop settings.
    pub train: TrainView,
    /// Replay settings.
    pub replay: ReplayView,
}

/// Loop keys.
#[derive(Debug, Clone, Deserialize)]
pub struct TrainView {
    /// Updates between weight publications.
    pub weights_every: u64,
    /// Updates between checkpoints.
    pub checkpoint_every_updates: u64,
    /// Batch requests kept in flight.
    pub requests_in_flight: u64,
    /// libtorch threads.
    pub torch_threads: i32,
}

/// Replay keys.
#[derive(Debug, Clone, Deserialize)]
pub struct ReplayView {
    /// Whether priorities are sent back.
    pub prioritized: bool,
}

/// What the learner did.
#[derive(Debug, Clone, Copy, Default)]
pub struct Counters {
    /// Updates in all (with a resumed checkpoint's).
    pub updates: u64,
    /// Last policy version published.
    pub policy_version: u64,
    /// Batches refused (wrong layout).
    pub refused: u64,
}

/// Runs the learner of `prefix` until a termination signal.
pub fn serve(run_dir: &Path, prefix: &RunPrefix) -> Result<Counters, ServiceError> {
    let path = run_dir.join("config.toml");
    let text = std::fs::read_to_string(&path)
        .map_err(|e| ServiceError::Config(format!("{}: {e}", path.display())))?;
    let side: LearnerSide = toml::from_str(&text)
        .map_err(|e| ServiceError::Config(format!("{}: {e}", path.display())))?;
    side.agent.validate().map_err(LearnerError::from)?;
    tch::set_num_threads(side.train.torch_threads.max(1));
    let latest = run_dir.join("checkpoints/latest");
    let (mut agent, mut state) = if latest.exists() {
        let (a, s) = checkpoint::load_agent(&latest, Device::Cpu)?;
        if a.config() != &side.agent {
            return Err(ServiceError::Config(format!(
                "{} holds an agent of another config ({} {}) than config.toml asks for ({} {})",
                latest.display(),
                a.config().algo,
                a.config().obs,
                side.agent.algo,
                side.agent.obs
            )));
        }
        (a, s)
    } else {
        (
            algo::build(&side.agent, Device::Cpu)?,
            TrainState::default(),
        )
    };

    let node = iox::node(prefix, "learner")?;
    let _ = node.wait(Duration::ZERO);
    let batches = run::batches(&node)?.receiver()?;
    let requests = run::batch_requests(&node)?.sender()?;
    let priorities = run::priorities(&node)?.sender()?;
    let policy_len = params::count(agent.policy());
    let weights = iox::weights_service(&node, policy_len)?.publisher()?;
    let mut stats = iox::stats_service(&node)?.publisher()?;
    let config_text = text.clone();

    let publish = |agent: &dyn crate::Agent, version: u64| -> Result<(), SendError> {
        weights.publish(&Weights {
            version,
            algo: side.agent.algo,
            obs: side.agent.obs,
            data: params::flatten(agent.policy()),
        })
    };
    state.policy_version += 1;
    publish(agent.as_ref(), state.policy_version)?;

    let mut request_seq = 0u64;
    for _ in 0..side.train.requests_in_flight.max(1) {
        requests.send(BatchRequest {
            seq: request_seq,
            size: side.agent.batch_size as u32,
            _pad: 0,
        })?;
        request_seq += 1;
    }
    let mut counters = Counters::default();
    let mut batch = Batch::default();
    let mut last_stats = Instant::now() - Duration::from_secs(10);
    let mut window = (Instant::now(), agent.updates());
    let mut last_loss = f64::NAN;
    let mut rate = 0.0;
    let mut last_checkpoint = agent.updates();
    loop {
        let stopping = node.wait(Duration::ZERO).is_err();
        if !stopping {
            let mut got: Vec<(run::BatchHeader, Vec<f32>)> = Vec::new();
            batches.drain_with(|h, data| got.push((*h, data.to_vec())))?;
            for (h, data) in got {
                if run::decode_batch(&h, &data, &mut batch).is_err() {
                    counters.refused += 1;
                    continue;
                }
                let losses = agent.update(&batch)?;
                last_loss = losses.critic as f64;
                if side.replay.prioritized {
                    let mut payload: Vec<f32> = batch
                        .indices
                        .iter()
                        .map(|i| f32::from_bits(*i as u32))
                        .collect();
                    payload.extend_from_slice(&losses.td_errors);
                    priorities.send_with(
                        PriorityHeader {
                            count: batch.size as u32,
                            _pad: 0,
                        },
                        &payload,
                    )?;
                }
                requests.send(BatchRequest {
                    seq: request_seq,
                    size: side.agent.batch_size as u32,
                    _pad: 0,
                })?;
                request_seq += 1;
                if agent
                    .updates()
                    .is_multiple_of(side.train.weights_every.max(1))
                {
                    state.policy_version += 1;
                    publish(agent.as_ref(), state.policy_version)?;
                }
                if agent.updates() - last_checkpoint >= side.train.checkpoint_every_updates.max(1) {
                    last_checkpoint = agent.updates();
                    checkpoint::save(&latest, agent.as_ref(), &state, Some(&config_text))?;
                }
            }
        }
        if stopping || last_stats.elapsed() >= Duration::from_millis(500) {
            if window.0.elapsed() >= Duration::from_secs(1) {
                rate = (agent.updates() - window.1) as f64 / window.0.elapsed().as_secs_f64();
                window = (Instant::now(), agent.updates());
            }
            last_stats = Instant::now();
            weights.update_connections()?;
            if stopping {
                state.updates = agent.updates();
                checkpoint::save(&latest, agent.as_ref(), &state, Some(&config_text))?;
            }
            stats.publish(StatsRecord {
                updates: agent.updates(),
                batches_refused: counters.refused,
                policy_published: state.policy_version,
                updates_per_s: rate,
                critic_loss: last_loss,
                ..StatsRecord::new(Role::Learner, 0, ProcessState::stopping(stopping))
            })?;
        }
        if stopping {
            counters.updates = agent.updates();
            counters.policy_version = state.policy_version;
            return Ok(counters);
        }
        batches.wait(Duration::from_millis(50))?;
    }
}
