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
//! that already holds `checkpoints/latest` resumes from it.
use std::fs;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use crossbeam::channel;
use pour_actor::baseline::EpisodeResult;
use pour_actor::worker::ActorWorker;
use pour_common::Weights;
use pour_common::transition::channel::{ChannelPublisher, ChannelSink, ChannelWeights};
use pour_learner::Losses;
use pour_learner::source::BufferSource;
use pour_learner::trainer::{BoxError, Trainer, Validation, Validator};
use pour_replay::buffer::ReplayBuffer;
use pour_replay::logger::TransitionLog;
use rand::SeedableRng;
use rand::rngs::StdRng;

use crate::runconfig::RunConfig;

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

pub use pour_learner::trainer::StopReason;

/// What a serial run did.
#[derive(Debug, Clone)]
pub struct Summary {
    /// Episodes in all.
    pub episodes: u64,
    /// Environment steps in all.
    pub env_steps: u64,
    /// Updates in all.
    pub updates: u64,
    /// Transitions the actor handed over in this session.
    pub transitions_published: u64,
    /// Transitions the replay accepted in this session.
    pub transitions_received: u64,
    /// Transitions refused (bad layout or NaN), counted, never silently lost.
    pub transitions_dropped: u64,
    /// Messages (transitions, episodes) the MCAP log could not keep up with (counted).
    pub transitions_not_logged: u64,
    /// Last policy version published.
    pub policy_version: u64,
    /// Mean outliers of the last `score_window` episodes.
    pub mean_outliers_recent: f64,
    /// Mean reward of the last `score_window` episodes.
    pub mean_reward_recent: f64,
    /// Why it stopped.
    pub stop_reason: StopReason,
    /// Wall time of this session, s.
    pub wall_s: f64,
    /// The final checkpoint.
    pub checkpoint: PathBuf,
    /// Episodes the run resumed from (0 for a fresh run).
    pub resumed_from: u64,
}

impl Summary {
    /// The DESIGN.md keys, plus ours.
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "episodes": self.episodes,
            "env_steps": self.env_steps,
            "updates": self.updates,
            "transitions_published": self.transitions_published,
            "transitions_received": self.transitions_received,
            "transitions_dropped": self.transitions_dropped,
            "log_dropped": self.transitions_not_logged,
            "policy_version": self.policy_version,
            "actor_restarts": 0,
            "mean_outliers_recent": self.mean_outliers_recent,
            "mean_reward_recent": self.mean_reward_recent,
            "stop_reason": self.stop_reason.name(),
            "wall_s": self.wall_s,
            "checkpoint": self.checkpoint.display().to_string(),
            "resumed_from_episode": self.resumed_from,
            "mode": "serial",
        })
    }
}

/// One line of progress, for the caller to show.
#[derive(Debug, Clone)]
pub struct Progress<'a> {
    /// The episode just finished.
    pub result: &'a EpisodeResult,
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

/// Greedy validation in the serial process: its own environment of the run's setting.
struct SerialValidator(pour_actor::eval::ValidationRunner);

impl SerialValidator {
    fn new(config: &RunConfig) -> Result<SerialValidator> {
        let t = &config.train;
        Ok(SerialValidator(pour_actor::eval::ValidationRunner::new(
            &config.agent,
            config.env_config(),
            t.validation_episodes,
            t.validation_seed,
            t.validation_piles,
        )?))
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
            mean_reward: s.mean_reward,
            acceptable: s.acceptable_successes as u32,
            policy_version: weights.version,
        })
    }
}

/// Runs serial training in `run_dir` until a limit, early stopping or `train.max_episodes`.
pub fn train(
    config: &RunConfig,
    run_dir: &Path,
    limits: &Limits,
    mut progress: impl FnMut(&Progress),
) -> Result<Summary> {
    config.validate()?;
    tch::set_num_threads(config.train.torch_threads);
    let t = &config.train;
    let mut trainer = Trainer::open(config, run_dir)
        .with_context(|| format!("opening the run {}", run_dir.display()))?;
    fs::write(run_dir.join("config.toml"), config.to_toml()).context("writing config.toml")?;
    let resumed_from = trainer.resumed_from();

    let obs_dim = config.agent.obs.layout().dim();
    let action_dim = config.agent.algo.stored_action_dim(config.agent.obs);
    let mut replay = ReplayBuffer::new(&config.replay, obs_dim, action_dim)
        .map_err(|e| anyhow::anyhow!("replay: {e}"))?;
    let mut worker = ActorWorker::new(0, config)?;
    let (episodes0, steps0) = (trainer.state().episodes, trainer.state().env_steps);
    worker.resume_at(episodes0, steps0);
    // Replay sampling draws from its own stream, seeded by the run seed and the resume point.
    let mut sample_rng = StdRng::seed_from_u64(t.seed ^ steps0.wrapping_mul(0x9E37));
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

    let stop_reason = loop {
        if trainer.state().episodes >= max_episodes {
            break StopReason::Episodes;
        }
        if limits.duration.is_some_and(|d| start.elapsed() >= d) {
            break StopReason::Duration;
        }
        if limits
            .stop
            .as_ref()
            .is_some_and(|s| s.load(Ordering::Relaxed))
        {
            break StopReason::Interrupted;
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

        let report = result.report(0, worker.episodes() - 1, worker.policy_version());
        log.episode(&report, config.env.setting);
        if trainer.validation_due() {
            trainer.validate(&mut validator)?;
        }
        let early = trainer.end_episode(&report)?;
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
    let checkpoint = trainer.finish()?;
    let logged = log.finish()?;
    let window = trainer.window();
    let state = trainer.state();
    Ok(Summary {
        episodes: state.episodes,
        env_steps: state.env_steps,
        updates: state.updates,
        transitions_published: published,
        transitions_received: received,
        transitions_dropped: dropped,
        transitions_not_logged: logged,
        policy_version: state.policy_version,
        mean_outliers_recent: window.mean_outliers,
        mean_reward_recent: window.mean_reward,
        stop_reason,
        wall_s: start.elapsed().as_secs_f64(),
        checkpoint,
        resumed_from,
    })
}
