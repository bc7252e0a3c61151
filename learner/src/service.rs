//! The learner process of a distributed run (`learner --run-dir D --prefix P`): the one learner
//! loop ([`crate::trainer`]) on batches from the replay service. It keeps batch requests in
//! flight, sends priorities back (prioritized replay), publishes versioned weights every
//! `weights_every` updates, takes the episodes the actors finish (their `metrics.csv` rows,
//! early stopping, `checkpoints/best`), checkpoints as every mode does and on shutdown, and
//! publishes its counters. After early stopping it exits with [`EXIT_EARLY_STOPPING`], and the
//! supervisor ends the run.
use std::collections::VecDeque;
use std::path::Path;
use std::time::{Duration, Instant};

use pour_common::config::ConfigError;
use pour_common::iox::run::{self, Ack, BatchHeader, BatchRequest, PriorityHeader};
use pour_common::iox::service::{Receiver, Sender};
use pour_common::iox::weights::WeightsPublisher;
use pour_common::iox::{self, IoxError, ProcessState, Role, RunPrefix, SendError, StatsRecord};
use pour_common::{Batch, RunConfig, WeightSink, Weights};

use crate::trainer::{BatchSource, BoxError, Trainer, TrainerError};
use crate::validator::ProcessValidator;
use pour_common::Ending;

/// The learner's exit status after early stopping (the run is over, not crashed).
pub const EXIT_EARLY_STOPPING: u8 = 3;

/// Errors of the learner process.
#[derive(Debug, thiserror::Error)]
pub enum ServiceError {
    /// Shared memory (iceoryx2): joining the run, a service, a port, a send, a receive, a
    /// wait.
    #[error(transparent)]
    Iox(#[from] IoxError),
    /// The learner loop.
    #[error(transparent)]
    Trainer(#[from] TrainerError),
    /// The run's config.
    #[error(transparent)]
    Config(#[from] ConfigError),
}

pour_common::iox_error_conversions!(ServiceError, ServiceError::Iox);

/// The replay service as a batch source: keeps `in_flight` requests open, decodes the batches
/// that arrive, sends priorities back.
struct ReplayClient {
    batches: Receiver<[f32], BatchHeader>,
    requests: Sender<BatchRequest>,
    priorities: Sender<[f32], PriorityHeader>,
    arrived: VecDeque<(BatchHeader, Vec<f32>)>,
    seq: u64,
    size: u32,
    /// Batches refused (wrong layout).
    refused: u64,
    payload: Vec<f32>,
    /// The replay's heartbeats (and acks, ignored).
    acks: Receiver<Ack>,
    /// The replay process serving it (0 before its first heartbeat).
    incarnation: u64,
    /// Requests kept open.
    in_flight: u64,
    /// Replay restarts seen.
    replay_restarts: u64,
}

impl ReplayClient {
    fn request(&mut self) -> Result<(), SendError> {
        self.requests.send(BatchRequest {
            seq: self.seq,
            size: self.size,
            _pad: 0,
        })?;
        self.seq += 1;
        Ok(())
    }
}

impl ReplayClient {
    /// Watches the replay's heartbeat: a new replay process knows none of the requests the
    /// old one held, so they are sent again.
    fn follow_replay(&mut self) -> Result<(), BoxError> {
        let mut newest: Option<u64> = None;
        self.acks
            .drain(|a| newest = Some(newest.map_or(a.incarnation, |n| n.max(a.incarnation))))?;
        // Incarnations are start times: only a newer one is a restart (a dead replay's last
        // heartbeat may arrive after its successor's first).
        if let Some(i) = newest
            && i > self.incarnation
        {
            if self.incarnation != 0 {
                self.replay_restarts += 1;
                eprintln!(
                    "learner: the replay restarted; asking it for {} batches again",
                    self.in_flight
                );
                for _ in 0..self.in_flight {
                    self.request()?;
                }
            }
            self.incarnation = i;
        }
        Ok(())
    }
}

impl BatchSource for ReplayClient {
    fn next_batch(&mut self, batch: &mut Batch, _size: usize) -> Result<bool, BoxError> {
        if self.arrived.is_empty() {
            let arrived = &mut self.arrived;
            self.batches
                .drain_with(|h, data| arrived.push_back((*h, data.to_vec())))?;
        }
        while let Some((h, data)) = self.arrived.pop_front() {
            // Every batch taken (good or refused) frees a request slot: ask for the next one.
            self.request()?;
            if run::decode_batch(&h, &data, batch).is_ok() {
                return Ok(true);
            }
            self.refused += 1;
        }
        Ok(false)
    }

    fn update_priorities(&mut self, batch: &Batch, td_errors: &[f32]) -> Result<(), BoxError> {
        self.payload.clear();
        self.payload
            .extend(batch.indices.iter().map(|i| f32::from_bits(*i as u32)));
        self.payload.extend_from_slice(td_errors);
        self.priorities.send_with(
            PriorityHeader {
                count: batch.size as u32,
                _pad: 0,
            },
            &self.payload,
        )?;
        Ok(())
    }
}

/// The actors' weights service as the loop's weight sink.
struct IoxWeights(WeightsPublisher);

impl WeightSink for IoxWeights {
    type Error = SendError;
    fn publish(&mut self, w: Weights) -> Result<(), SendError> {
        self.0.publish(&w)
    }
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
    /// Whether it stopped early (no improvement for `train.patience` episodes).
    pub early_stopped: bool,
}

/// Runs the learner of `prefix` until a termination signal or early stopping.
pub fn serve(run_dir: &Path, prefix: &RunPrefix) -> Result<Counters, ServiceError> {
    let config = RunConfig::load_run(run_dir)?;
    tch::set_num_threads(config.train.torch_threads);
    let mut trainer = Trainer::open(&config, run_dir)?;
    if trainer.agent().updates() > 0 {
        eprintln!(
            "learner: resumed from checkpoints/latest at {} updates and {} episodes; policy versions go on after v{}",
            trainer.agent().updates(),
            trainer.resumed_from(),
            trainer.state().policy_version
        );
    }

    let node = iox::node(prefix, "learner")?;
    let _ = node.wait(Duration::ZERO);
    let mut replay = ReplayClient {
        batches: run::batches(&node)?.receiver()?,
        requests: run::batch_requests(&node)?.sender()?,
        priorities: run::priorities(&node)?.sender()?,
        arrived: VecDeque::new(),
        seq: 0,
        size: config.agent.batch_size as u32,
        refused: 0,
        payload: Vec::new(),
        acks: run::acks(&node)?.receiver()?,
        incarnation: 0,
        in_flight: config.train.requests_in_flight,
        replay_restarts: 0,
    };
    let episodes = run::episodes(&node)?.receiver()?;
    let policy_len = pour_agent::params::count(trainer.agent().policy());
    let mut weights = IoxWeights(iox::weights_service(&node, policy_len)?.publisher()?);
    let mut stats = iox::stats_service(&node)?.publisher()?;

    // Validation every `train.validate_every` episodes the actors finished, by an evaluator.
    let mut validator = ProcessValidator::new(
        run_dir,
        &config.train,
        trainer.validation_clock(),
        trainer.state().episodes,
    );
    trainer.publish_next(&mut weights)?;
    for _ in 0..config.train.requests_in_flight {
        replay.request()?;
    }
    let mut last_stats = Instant::now() - Duration::from_secs(10);
    let mut window = (Instant::now(), trainer.agent().updates());
    let mut rate = 0.0;
    let mut early_stopped = false;
    // Episode records that do not decode (wire data is never trusted): counted and reported.
    let mut episodes_refused = pour_common::wire::Refusals::default();
    loop {
        let stopping = early_stopped || node.wait(Duration::ZERO).is_err();
        replay.follow_replay().map_err(TrainerError::Source)?;
        if !stopping {
            // At most a few rounds of requests per wake-up, so stats and signals are seen.
            for _ in 0..4 * config.train.requests_in_flight {
                if !trainer.learn(&mut replay, &mut weights)? {
                    break;
                }
            }
        }
        if !early_stopped {
            // Also on the way out: the actors stop first, so their last episodes are queued.
            let mut finished = Vec::new();
            episodes.drain(|r| match r.episode() {
                Ok(e) => finished.push(e),
                Err(err) => episodes_refused.note("learner", "an episode record", &err),
            })?;
            for e in &finished {
                trainer.add_env_steps(e.steps as u64);
                if trainer.end_episode(e)? == Some(Ending::EarlyStopping) {
                    // The run is over: episodes finished after this one are not scored.
                    early_stopped = true;
                    break;
                }
            }
        }
        if let Some(v) = validator.as_mut() {
            if stopping {
                v.finish();
            } else if let Some(done) = v.poll(&mut trainer)? {
                eprintln!(
                    "validation of v{}: {:.2} outliers, reward {:.1} over {} episodes",
                    done.policy_version, done.mean_outliers, done.mean_reward, done.episodes
                );
            }
        }
        let updates = trainer.agent().updates();
        if stopping || last_stats.elapsed() >= Duration::from_millis(500) {
            if window.0.elapsed() >= Duration::from_secs(1) {
                rate = (updates - window.1) as f64 / window.0.elapsed().as_secs_f64();
                window = (Instant::now(), updates);
            }
            last_stats = Instant::now();
            weights.0.update_connections()?;
            if stopping {
                trainer.finish()?;
            }
            stats.publish(StatsRecord {
                updates,
                batches_refused: replay.refused,
                policy_published: trainer.state().policy_version,
                updates_per_s: rate,
                critic_loss: trainer.last_losses().map_or(f64::NAN, |l| l.critic as f64),
                validation_outliers: trainer
                    .last_validation()
                    .map_or(f64::NAN, |v| v.mean_outliers),
                validation_version: trainer.last_validation().map_or(0, |v| v.policy_version),
                ..StatsRecord::new(Role::Learner, 0, ProcessState::stopping(stopping))
            })?;
        }
        if stopping {
            return Ok(Counters {
                updates,
                policy_version: trainer.state().policy_version,
                refused: replay.refused,
                early_stopped,
            });
        }
        replay.batches.wait(Duration::from_millis(50))?;
    }
}
