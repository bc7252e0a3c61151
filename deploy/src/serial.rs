//! Serial training (`supervisor start --serial`): the actor, replay and learner components in
//! one process over an in-process transport (crossbeam channels), in the thesis's loop
//! (Algorithm 3.1): one environment step, then one update of a batch of 64 once the replay holds
//! enough samples. Deterministic for a seed: the same config and thread count give the same
//! episodes and losses.
//!
//! The learning is the one learner loop ([`pour_learner::trainer`]) on the in-process buffer, so
//! the run directory gets what every mode writes: `config.toml` (resolved), `metrics.csv` (one
//! row per episode), `checkpoints/latest`, `checkpoints/best` (best early-stopping score) and
//! the MCAP transition log `log/*.mcap` (same format as the replay service's). A run directory
//! that already holds `checkpoints/latest` resumes from it (`supervisor start --resume`): the
//! counters, networks and Adam from the checkpoint, the replay refilled from the run's log
//! (the transitions of the episodes the checkpoint counts), and the exploration, sampling and
//! target-noise streams where the checkpoint left them, so that a run stopped after an episode
//! and resumed draws and learns exactly what the uninterrupted run would have (with uniform
//! replay: prioritized replay's priorities are not logged, and start again at the maximum).
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use crossbeam::channel;
use pour_actor::worker::ActorWorker;
use pour_common::transition::channel::{ChannelPublisher, ChannelSink, ChannelWeights};
use pour_common::{BestValidation, Ending, Episode, RunDir, RunMode, RunSummary, Weights};
use pour_learner::Losses;
use pour_learner::source::BufferSource;
use pour_learner::trainer::{BoxError, Trainer, Validation, Validator};
use pour_replay::buffer::ReplayBuffer;
use pour_replay::logger::TransitionLog;

use pour_common::RunConfig;

/// When a run ends by itself besides the config's episode cap.
#[derive(Debug, Clone, Default)]
pub struct Limits {
    /// Stop after this many episodes in all (counting resumed ones).
    pub episodes: Option<u64>,
    /// Stop after this long.
    pub duration: Option<Duration>,
    /// Set from outside (Ctrl-C) to stop at the next step.
    pub stop: Option<Arc<AtomicBool>>,
}

/// One line of progress, for the caller to show.
#[derive(Debug, Clone)]
pub struct Progress<'a> {
    /// The episode just finished.
    pub result: &'a Episode,
    /// Episodes in all.
    pub episodes: u64,
    /// Cap on episodes.
    pub max_episodes: u64,
    /// Mean outliers of the recent window.
    pub mean_outliers_recent: f64,
    /// Mean reward of the recent window.
    pub mean_reward_recent: f64,
    /// Environment steps per second this session.
    pub steps_per_s: f64,
    /// Updates per second this session.
    pub updates_per_s: f64,
    /// Transitions in the replay.
    pub replay_len: usize,
    /// Last losses.
    pub losses: Option<&'a Losses>,
    /// The last greedy validation.
    pub validation: Option<&'a Validation>,
}

/// The serial run's streams in the checkpoint ([`pour_learner::TrainState::streams`]).
const EXPLORE: &str = "explore";
const SAMPLER: &str = "sampler";

/// Refills a resumed run's replay from its log: the transitions of the `episodes` episodes its
/// checkpoint counts (a killed session's later ones are left out: the resumed run plays them
/// again). Says what it loaded, and warns when the log cannot give the whole buffer.
fn refill_from_log(
    config: &RunConfig,
    run_dir: &Path,
    replay: &mut ReplayBuffer,
    episodes: u64,
) -> Result<()> {
    let log_dir = RunDir::new(run_dir).transition_log();
    let files = pour_replay::refill::log_files(&log_dir, None);
    if files.is_empty() {
        eprintln!(
            "warning: {} holds no transition log ({}): the resumed run's replay starts empty",
            log_dir.display(),
            if config.log.enabled {
                "it was written with log.enabled = false, or removed"
            } else {
                "log.enabled = false"
            }
        );
        return Ok(());
    }
    let layout = pour_replay::refill::Layout {
        obs_mode: config.agent.obs.name(),
        algo: config.agent.algo.name(),
        action_dim: config.agent.algo.stored_action_dim(config.agent.obs),
    };
    let r = pour_replay::refill::refill(replay, &files, layout, |t| t.episode < episodes)
        .with_context(|| format!("refilling the replay from {}", log_dir.display()))?;
    eprintln!(
        "resumed at episode {episodes}: replay refilled with {r} ({} held)",
        replay.len()
    );
    if config.replay.prioritized {
        eprintln!(
            "note: prioritized replay's priorities are not logged: the refilled transitions start at the maximum priority"
        );
    }
    Ok(())
}

/// Greedy validation in the serial process: its own environment of the run's setting.
struct SerialValidator(pour_actor::eval::ValidationRunner);

impl SerialValidator {
    fn new(config: &RunConfig) -> Result<SerialValidator> {
        let t = &config.train;
        Ok(SerialValidator(
            pour_actor::eval::ValidationRunner::new(
                &config.agent,
                config.env_config(),
                t.validation_episodes,
                t.validation_seed,
                t.validation_piles,
            )?
            .screened(t.validation_screen, t.validation_cutoff),
        ))
    }
}

impl Validator for SerialValidator {
    fn validate(
        &mut self,
        weights: &Weights,
        beat: Option<[f64; 2]>,
    ) -> Result<Validation, BoxError> {
        let run = self.0.run(weights, beat)?;
        let s = run.summary();
        Ok(Validation {
            episodes: s.episodes as u32,
            planned: run.planned as u32,
            mean_outliers: s.mean_outliers,
            mean_in_cup: run.mean_in_cup(),
            mean_abs_error: run.mean_abs_error(),
            mean_reward: s.mean_reward,
            acceptable: s.acceptable_successes as u32,
            policy_version: weights.version,
        })
    }
}

/// Runs serial training in `run_dir` until a limit, early stopping or `train.max_episodes`,
/// owning the directory for the run's life ([`RunDir::lock`]; `config` is resolved and
/// validated by its caller: [`RunConfig::load`], [`RunConfig::parse`]);
/// returns the run's summary, with the serial run's own `log_dropped` (messages the MCAP log
/// could not keep up with, counted) and `mean_reward_recent` among its extra keys.
pub fn train(
    config: &RunConfig,
    run_dir: &Path,
    limits: &Limits,
    mut progress: impl FnMut(&Progress),
) -> Result<RunSummary> {
    let dir = RunDir::new(run_dir);
    let lock = dir.lock("supervisor start --serial")?;
    let resuming = pour_learner::checkpoint::resolve(&dir.latest_checkpoint()).is_some();
    if let Some(old) = lock.took_over() {
        eprintln!("warning: took over the stale lock of {old}, which is gone");
    }
    tch::set_num_threads(config.train.torch_threads);
    let t = &config.train;
    let mut trainer = Trainer::open(config, run_dir)
        .with_context(|| format!("opening the run {}", run_dir.display()))?;
    dir.write_config(config)?;
    let resumed_from = trainer.resumed_from();

    let obs_dim = config.agent.obs.layout().dim();
    let action_dim = config.agent.algo.stored_action_dim(config.agent.obs);
    let mut replay = ReplayBuffer::new(&config.replay, obs_dim, action_dim)
        .map_err(|e| anyhow::anyhow!("replay: {e}"))?;
    let mut worker = ActorWorker::new(0, config)?;
    let (episodes0, steps0) = (trainer.state().episodes, trainer.state().env_steps);
    worker.resume_at(episodes0, steps0);
    // Replay sampling draws from its own stream, seeded by the run seed; a resumed run's goes
    // on where the checkpoint left it (an older checkpoint's: seeded by the resume point).
    let mut sample_rng = match trainer.stream(SAMPLER) {
        Some(position) => pour_common::stream::at(t.seed, position),
        None => pour_common::stream::seeded(t.seed ^ steps0.wrapping_mul(0x9E37)),
    };
    if let Some(position) = trainer.stream(EXPLORE) {
        worker.set_stream_position(position);
    }
    if resuming {
        refill_from_log(config, run_dir, &mut replay, episodes0)?;
    }
    let mut log = TransitionLog::start(config, run_dir)?;
    let mut validator = SerialValidator::new(config)?;

    let (tx_t, rx_t) = channel::unbounded();
    let (tx_w, rx_w) = channel::unbounded();
    let mut sink = ChannelSink(tx_t);
    let mut weights = ChannelWeights(rx_w);
    let mut publisher = ChannelPublisher(tx_w);
    trainer.publish(&mut publisher)?;
    worker.sync(&mut weights)?;

    let max_episodes = limits.episodes.unwrap_or(t.max_episodes);
    let start = Instant::now();
    let (mut published, mut received, mut dropped) = (0u64, 0u64, 0u64);
    let mut session_steps = 0u64;

    let ending = loop {
        if trainer.state().episodes >= max_episodes {
            break Ending::Episodes;
        }
        if limits.duration.is_some_and(|d| start.elapsed() >= d) {
            break Ending::Duration;
        }
        if limits
            .stop
            .as_ref()
            .is_some_and(|s| s.load(Ordering::Relaxed))
        {
            break Ending::Signal;
        }
        let ended = worker.step(&mut sink)?;
        published += 1;
        trainer.add_env_steps(1);
        session_steps += 1;
        for tr in rx_t.try_iter() {
            match replay.push(&tr) {
                Ok(_) => {
                    received += 1;
                    log.transition(&tr);
                }
                Err(e) => {
                    dropped += 1;
                    eprintln!(
                        "warning: replay refused a transition ({e}); {dropped} refused so far"
                    );
                }
            }
        }
        if replay.len() >= t.learning_starts {
            let mut source = BufferSource {
                buffer: &mut replay,
                rng: &mut sample_rng,
                min_len: t.learning_starts,
            };
            for _ in 0..t.updates_per_step {
                trainer.learn(&mut source, &mut publisher)?;
            }
            worker.sync(&mut weights)?;
        }
        let Some(result) = ended else { continue };

        log.episode(&result);
        // Saved with any checkpoint this episode's end writes.
        trainer.set_stream(EXPLORE, worker.stream_position());
        trainer.set_stream(SAMPLER, pour_common::stream::position(&sample_rng));
        if trainer.validation_due() {
            trainer.validate(&mut validator)?;
        }
        let early = trainer.end_episode(&result)?;
        let window = trainer.window();
        let elapsed = start.elapsed().as_secs_f64().max(1e-9);
        progress(&Progress {
            result: &result,
            episodes: trainer.state().episodes,
            max_episodes,
            mean_outliers_recent: window.mean_outliers,
            mean_reward_recent: window.mean_reward,
            steps_per_s: session_steps as f64 / elapsed,
            updates_per_s: trainer.session_updates() as f64 / elapsed,
            replay_len: replay.len(),
            losses: trainer.last_losses(),
            validation: trainer.last_validation(),
        });
        if let Some(reason) = early {
            break reason;
        }
    };
    trainer.set_stream(EXPLORE, worker.stream_position());
    trainer.set_stream(SAMPLER, pour_common::stream::position(&sample_rng));
    let checkpoint = trainer.finish()?;
    let not_logged = log.finish()?;
    let window = trainer.window();
    let state = trainer.state();
    let mut summary = RunSummary::new(RunMode::Serial, ending);
    summary.wall_s = start.elapsed().as_secs_f64();
    summary.episodes = state.episodes;
    summary.env_steps = state.env_steps;
    summary.updates = Some(state.updates);
    summary.policy_version = state.policy_version;
    summary.transitions_published = Some(published);
    summary.transitions_received = Some(received);
    summary.transitions_dropped = Some(dropped);
    summary.transitions_lost = Some(published as i64 - received as i64 - dropped as i64);
    summary.mean_outliers_recent = window.mean_outliers;
    summary.best_validation = state
        .best_validation
        .map(|[not_in_box, reward]| BestValidation { not_in_box, reward });
    summary.checkpoint = Some(checkpoint);
    summary.resumed_from_episode = Some(resumed_from);
    summary.extra.extend([
        ("log_dropped".to_owned(), not_logged.into()),
        ("mean_reward_recent".to_owned(), window.mean_reward.into()),
    ]);
    Ok(summary)
}
