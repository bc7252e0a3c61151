//! Serial training (`supervisor start --serial`): the actor, replay and learner components in
//! one process over an in-process transport (crossbeam channels), in the thesis's loop
//! (Algorithm 3.1): one environment step, then one update of a batch of 64 once the replay holds
//! enough samples. Deterministic for a seed: the same config and thread count give the same
//! episodes and losses.
//!
//! The run directory gets `config.toml` (resolved), `metrics.csv` (one row per episode),
//! `checkpoints/latest` (every `checkpoint_every` episodes and at the end) and
//! `checkpoints/best` (best early-stopping score). A run directory that already holds
//! `checkpoints/latest` resumes from it.
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use crossbeam::channel;
use pour_actor::baseline::EpisodeResult;
use pour_actor::worker::ActorWorker;
use pour_common::transition::channel::{ChannelSink, ChannelWeights};
use pour_common::{Batch, Weights};
use pour_learner::checkpoint::{self, TrainState};
use pour_learner::{Agent, Losses, algo, params};
use pour_replay::buffer::ReplayBuffer;
use rand::SeedableRng;
use rand::rngs::StdRng;
use tch::Device;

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

/// Why a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopReason {
    /// `--episodes` or `train.max_episodes` reached.
    Episodes,
    /// `--duration` elapsed.
    Duration,
    /// No improvement for `train.patience` episodes.
    EarlyStopping,
    /// Interrupted.
    Interrupted,
}

impl StopReason {
    /// Its name in summaries.
    pub fn name(self) -> &'static str {
        match self {
            StopReason::Episodes => "episodes",
            StopReason::Duration => "duration",
            StopReason::EarlyStopping => "early_stopping",
            StopReason::Interrupted => "interrupted",
        }
    }
}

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
    fs::create_dir_all(run_dir.join("checkpoints"))
        .with_context(|| format!("creating {}", run_dir.display()))?;
    let config_text = config.to_toml();
    let latest = run_dir.join("checkpoints/latest");
    let best = run_dir.join("checkpoints/best");

    let (mut agent, mut state): (Box<dyn Agent>, TrainState) = if latest.exists() {
        let (agent, state) = checkpoint::load_agent(&latest, Device::Cpu)
            .with_context(|| format!("resuming from {}", latest.display()))?;
        if agent.config() != &config.agent {
            bail!(
                "{} was trained with another agent config than this run asks for; \
                 use a new --run-dir",
                latest.display()
            );
        }
        (agent, state)
    } else {
        (
            algo::build(&config.agent, Device::Cpu)?,
            TrainState::default(),
        )
    };
    fs::write(run_dir.join("config.toml"), &config_text).context("writing config.toml")?;
    let resumed_from = state.episodes;

    let obs_dim = config.agent.obs.layout().dim();
    let action_dim = config.agent.algo.stored_action_dim(config.agent.obs);
    let mut replay = ReplayBuffer::new(&config.replay, obs_dim, action_dim)
        .map_err(|e| anyhow::anyhow!("replay: {e}"))?;
    let mut worker = ActorWorker::new(0, t.seed, config.env_config()?, &config.agent)?;
    worker.resume_at(state.episodes, state.env_steps);
    // Replay sampling draws from its own stream, seeded by the run seed and the resume point.
    let mut sample_rng = StdRng::seed_from_u64(t.seed ^ state.env_steps.wrapping_mul(0x9E37));

    let (tx_t, rx_t) = channel::unbounded();
    let (tx_w, rx_w) = channel::unbounded();
    let mut sink = ChannelSink(tx_t);
    let mut weights = ChannelWeights(rx_w);
    let publish = |agent: &dyn Agent, version: u64| Weights {
        version,
        algo: config.agent.algo,
        obs: config.agent.obs,
        data: params::flatten(agent.policy()),
    };
    tx_w.send(publish(agent.as_ref(), state.policy_version))
        .expect("receiver alive");
    worker.sync(&mut weights)?;

    let metrics_path = run_dir.join("metrics.csv");
    let new_metrics = !metrics_path.exists();
    let mut metrics = fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&metrics_path)
        .with_context(|| format!("opening {}", metrics_path.display()))?;
    if new_metrics {
        writeln!(
            metrics,
            "episode,env_steps,updates,policy_version,seed,objects,side,in_box,in_cup,outliers,reward,steps,truncated,critic_loss,actor_loss,q_mean,wall_s"
        )?;
    }

    let max_episodes = limits.episodes.unwrap_or(t.max_episodes);
    let start = Instant::now();
    let (mut published, mut received, mut dropped) = (0u64, 0u64, 0u64);
    let mut session_steps = 0u64;
    let mut session_updates = 0u64;
    let mut recent: std::collections::VecDeque<(f64, f64)> = Default::default();
    let mut batch = Batch::default();
    let mut last_losses: Option<Losses> = None;
    let mut critic_sum = (0.0f64, 0u32);

    let stop_reason = loop {
        if state.episodes >= max_episodes {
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
        state.env_steps += 1;
        session_steps += 1;
        for tr in rx_t.try_iter() {
            match replay.push(&tr) {
                Ok(_) => received += 1,
                Err(e) => {
                    dropped += 1;
                    eprintln!(
                        "warning: replay refused a transition ({e}); {dropped} refused so far"
                    );
                }
            }
        }
        if replay.len() >= t.learning_starts {
            for _ in 0..t.updates_per_step {
                replay
                    .sample_into(&mut batch, config.agent.batch_size, &mut sample_rng)
                    .map_err(|e| anyhow::anyhow!("replay: {e}"))?;
                let losses = agent.update(&batch)?;
                if config.replay.prioritized {
                    replay
                        .update_priorities(&batch.indices, &losses.td_errors)
                        .map_err(|e| anyhow::anyhow!("replay: {e}"))?;
                }
                critic_sum.0 += losses.critic as f64;
                critic_sum.1 += 1;
                session_updates += 1;
                last_losses = Some(losses);
                if agent.updates().is_multiple_of(t.weights_every) {
                    state.policy_version += 1;
                    tx_w.send(publish(agent.as_ref(), state.policy_version))
                        .expect("receiver alive");
                }
            }
            worker.sync(&mut weights)?;
        }
        let Some(result) = ended else { continue };

        state.episodes += 1;
        state.updates = agent.updates();
        recent.push_back((result.outliers as f64, result.reward as f64));
        if recent.len() > t.score_window {
            recent.pop_front();
        }
        let n = recent.len() as f64;
        let mean_outliers = recent.iter().map(|r| r.0).sum::<f64>() / n;
        let mean_reward = recent.iter().map(|r| r.1).sum::<f64>() / n;
        let elapsed = start.elapsed().as_secs_f64().max(1e-9);
        let critic_mean = if critic_sum.1 > 0 {
            critic_sum.0 / critic_sum.1 as f64
        } else {
            f64::NAN
        };
        critic_sum = (0.0, 0);
        let (actor_loss, q_mean) = last_losses.as_ref().map_or((f64::NAN, f64::NAN), |l| {
            (l.actor.map_or(f64::NAN, |a| a as f64), l.q_mean as f64)
        });
        writeln!(
            metrics,
            "{},{},{},{},{},{},{},{},{},{},{:.4},{},{},{:.6},{:.6},{:.4},{:.2}",
            state.episodes,
            state.env_steps,
            state.updates,
            state.policy_version,
            result.seed,
            result.total,
            result.side,
            result.in_box,
            result.in_cup,
            result.outliers,
            result.reward,
            result.steps,
            result.truncated,
            critic_mean,
            actor_loss,
            q_mean,
            elapsed
        )?;
        progress(&Progress {
            result: &result,
            episodes: state.episodes,
            max_episodes,
            mean_outliers_recent: mean_outliers,
            mean_reward_recent: mean_reward,
            steps_per_s: session_steps as f64 / elapsed,
            updates_per_s: session_updates as f64 / elapsed,
            replay_len: replay.len(),
            losses: last_losses.as_ref(),
        });

        // Early stopping on the windowed training reward, once a full window exists.
        if recent.len() == t.score_window && agent.updates() > 0 {
            if state.best_score.is_none_or(|b| mean_reward > b) {
                state.best_score = Some(mean_reward);
                state.episodes_since_best = 0;
                checkpoint::save(&best, agent.as_ref(), &state, Some(&config_text))?;
            } else {
                state.episodes_since_best += 1;
            }
        }
        if state.episodes.is_multiple_of(t.checkpoint_every) {
            checkpoint::save(&latest, agent.as_ref(), &state, Some(&config_text))?;
        }
        if state.episodes_since_best >= t.patience {
            break StopReason::EarlyStopping;
        }
    };
    state.updates = agent.updates();
    checkpoint::save(&latest, agent.as_ref(), &state, Some(&config_text))?;
    metrics.flush()?;
    let n = recent.len().max(1) as f64;
    Ok(Summary {
        episodes: state.episodes,
        env_steps: state.env_steps,
        updates: state.updates,
        transitions_published: published,
        transitions_received: received,
        transitions_dropped: dropped,
        policy_version: state.policy_version,
        mean_outliers_recent: recent.iter().map(|r| r.0).sum::<f64>() / n,
        mean_reward_recent: recent.iter().map(|r| r.1).sum::<f64>() / n,
        stop_reason,
        wall_s: start.elapsed().as_secs_f64(),
        checkpoint: latest,
        resumed_from,
    })
}
