//! The one learner loop, behind an Acme-style contract: a [`Trainer`] steps its agent on
//! batches from a [`BatchSource`] (sending priorities back), publishes versioned weights to a
//! [`WeightSink`], takes the episodes its actors finished, and saves and restores itself.
//! Serial training (`supervisor start --serial`), the distributed learner process and offline
//! training (`learner --from-dump`) drive this same loop, so every mode has the same features:
//!
//! - `metrics.csv`, one row per finished episode (the columns of [`METRICS_HEADER`]);
//! - greedy validation every `train.validate_every` episodes (or, in offline runs, which have
//!   no episodes, every `train.validate_every_s` seconds) through a [`Validator`] in serial
//!   runs and an evaluator process otherwise: `checkpoints/best` is the policy
//!   with the fewest objects outside the box in validation (outliers plus objects left in the
//!   cup; the reward breaks ties), and early stopping counts episodes since it improved
//!   (patience 200, thesis Table 3.1). Without validation, both use the mean training reward
//!   of the last `train.score_window` episodes, as the thesis does;
//! - `checkpoints/latest` (networks, optimisers' state, counters; written atomically) every
//!   `train.checkpoint_every` episodes, every `train.checkpoint_every_updates` updates, every
//!   `train.checkpoint_every_s` seconds and at the end; a restarted learner resumes from it;
//! - weights published every `train.weights_every` updates, each with the next version.
//!   Versions never go backwards, even across a crash: the loop reserves them in blocks of
//!   [`VERSION_BLOCK`] in `checkpoints/versions` before it uses them, and a resumed loop
//!   starts after the last reserved one.
//!
//! What differs between modes is only where batches come from (the in-process buffer, the
//! replay service, dump files), where weights go and where episodes come from; the runners
//! supply those.
use std::collections::VecDeque;
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use pour_common::{Batch, Ending, Episode, RunConfig, WeightSink, Weights};
use tch::Device;

use crate::checkpoint::{self, TrainState};
use crate::{Agent, LearnerError, Losses, algo, params};

/// The header of `metrics.csv`.
/// `val_outliers`, `val_in_cup` and `val_reward` are the greedy validation that ran just
/// before the row's episode was counted (empty on other rows), the means of its `val_episodes`
/// episodes (fewer than `train.validation_episodes` when it was cut short: it could no longer
/// beat the best).
pub const METRICS_HEADER: &str = "episode,env_steps,updates,policy_version,seed,objects,side,in_box,in_cup,outliers,reward,steps,truncated,critic_loss,actor_loss,q_mean,wall_s,val_outliers,val_in_cup,val_reward,val_episodes";

/// The name of the agent's random stream in [`TrainState::streams`].
const AGENT_STREAM: &str = "agent";

/// Policy versions reserved at a time (one small file write per block).
pub const VERSION_BLOCK: u64 = 1000;

/// A boxed error of a batch source or weight sink.
pub type BoxError = Box<dyn std::error::Error + Send + Sync + 'static>;

/// Where batches come from: the in-process buffer, the replay service, dump files.
pub trait BatchSource {
    /// Fills `batch` with the next batch of `size` rows if one is ready; `Ok(false)` when none is
    /// (yet): the caller tries again later.
    fn next_batch(&mut self, batch: &mut Batch, size: usize) -> Result<bool, BoxError>;
    /// The TD errors of `batch`'s rows, for prioritized replay (called only when
    /// `replay.prioritized`).
    fn update_priorities(&mut self, batch: &Batch, td_errors: &[f32]) -> Result<(), BoxError>;
}

/// One greedy validation of a policy (no exploration, the nominal start, fixed seeds).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Validation {
    /// Episodes run.
    pub episodes: u32,
    /// Episodes a whole validation has: more than `episodes` when it was cut short because it
    /// could no longer beat the best (`train.validation_cutoff`).
    pub planned: u32,
    /// Mean outliers per episode.
    pub mean_outliers: f64,
    /// Mean objects left in the cup at the end of an episode.
    pub mean_in_cup: f64,
    /// The amount task's mean |in box − R| (`None` pouring everything).
    pub mean_abs_error: Option<f64>,
    /// Mean episode reward.
    pub mean_reward: f64,
    /// Episodes with outliers under 5 % of the objects.
    pub acceptable: u32,
    /// The policy version validated.
    pub policy_version: u64,
}

impl Validation {
    /// Objects per episode that did not end in the box: the outliers and those left in the cup
    /// (in the amount task, the outliers and the box's error |in box − R|: objects not where
    /// they were asked for). Validation ranks policies by it rather than by outliers alone,
    /// because a cup that never pours (a timeout) has no outliers.
    pub fn not_in_box(&self) -> f64 {
        self.mean_outliers + self.mean_abs_error.unwrap_or(self.mean_in_cup)
    }

    /// Whether `self` beats the best so far, `best` = (objects not in the box, reward): fewer
    /// objects outside the box, the higher reward breaking ties.
    pub fn beats(&self, best: Option<[f64; 2]>) -> bool {
        let m = self.not_in_box();
        best.is_none_or(|[o, r]| m < o || (m == o && self.mean_reward > r))
    }

    /// Whether the validation stopped before its planned episodes.
    pub fn cut_short(&self) -> bool {
        self.episodes < self.planned
    }
}

/// Runs greedy validations: serial training steps its own environment, distributed and
/// offline runs an evaluator.
pub trait Validator {
    /// Validates the policy `weights` on the validation episodes. With `beat`, the best
    /// validation's ([`Validation::not_in_box`], mean reward), it may stop once the validation
    /// can no longer beat it ([`Validation::beats`]): a validation cut short must be one that
    /// would not have beaten the best.
    fn validate(
        &mut self,
        weights: &Weights,
        beat: Option<[f64; 2]>,
    ) -> Result<Validation, BoxError>;
}

/// Errors of the learner loop.
#[derive(Debug, thiserror::Error)]
pub enum TrainerError {
    /// The agent, a checkpoint or the config.
    #[error(transparent)]
    Learner(#[from] LearnerError),
    /// The batch source failed.
    #[error("batch source")]
    Source(#[source] BoxError),
    /// Weights could not be published.
    #[error("publishing weights")]
    Publish(#[source] BoxError),
    /// A validation could not run.
    #[error("validation")]
    Validation(#[source] BoxError),
    /// The run directory could not be written.
    #[error("writing {path}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// The newest checkpoint holds another agent than the run's config asks for.
    #[error(
        "{checkpoint} was trained with another agent config than this run asks for ({differences}); use a new run directory, or start this one with the config it was trained with"
    )]
    CheckpointMismatch {
        /// The checkpoint.
        checkpoint: PathBuf,
        /// Every `[agent]` key whose value differs: `key: checkpoint's vs this run's`.
        differences: String,
    },
}

/// What the loop knows after an episode, for progress lines.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Window {
    /// Episodes in the window (at most `train.score_window`).
    pub episodes: usize,
    /// Mean outliers of the window.
    pub mean_outliers: f64,
    /// Mean reward of the window.
    pub mean_reward: f64,
}

/// The learner loop of one run directory.
pub struct Trainer {
    agent: Box<dyn Agent>,
    state: TrainState,
    config: RunConfig,
    config_text: String,
    latest: PathBuf,
    best: PathBuf,
    metrics: fs::File,
    metrics_path: PathBuf,
    recent: VecDeque<(f64, f64)>,
    batch: Batch,
    last_losses: Option<Losses>,
    critic_sum: (f64, u32),
    last_checkpoint_updates: u64,
    last_checkpoint_at: Instant,
    /// Policy versions up to this one are reserved (`checkpoints/versions`).
    versions_reserved: u64,
    versions_path: PathBuf,
    resumed_from: u64,
    start: Instant,
    session_updates: u64,
    pending_validation: Option<Validation>,
    last_validation: Option<Validation>,
    clock: ValidationClock,
}

/// What a run's validations are counted in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ValidationClock {
    /// Finished episodes (`train.validate_every`): serial and distributed runs.
    Episodes,
    /// Seconds (`train.validate_every_s`): offline runs, which step no environment.
    Seconds,
}

impl Trainer {
    /// The loop of `run_dir` for `config`: resumes from `checkpoints/latest` when it exists (its
    /// agent must be the config's), otherwise builds a fresh agent; opens `metrics.csv` for
    /// appending (writing its header when new). The caller owns `run_dir` (its runner holds
    /// its [`pour_common::RunLock`]), has validated `config` where it resolved it, and sets
    /// libtorch's thread count.
    pub fn open(config: &RunConfig, run_dir: &Path) -> Result<Trainer, TrainerError> {
        let io = |path: &Path| {
            let path = path.to_owned();
            move |source| TrainerError::Io { path, source }
        };
        let dir = pour_common::RunDir::new(run_dir);
        let checkpoints = dir.checkpoints();
        fs::create_dir_all(&checkpoints).map_err(io(&checkpoints))?;
        let latest = dir.latest_checkpoint();
        let (agent, mut state) = if let Some(found) = pour_agent::checkpoint::resolve(&latest) {
            let (mut agent, state, optimisers) = checkpoint::load_agent(&found, Device::Cpu)?;
            if let Some(&position) = state.streams.get(AGENT_STREAM) {
                agent.set_stream_position(position);
            }
            if agent.config() != &config.agent {
                return Err(TrainerError::CheckpointMismatch {
                    checkpoint: found,
                    differences: agent_differences(agent.config(), &config.agent),
                });
            }
            if !optimisers {
                eprintln!(
                    "learner: {} holds no optimiser state (an older checkpoint); Adam starts afresh",
                    found.display()
                );
            }
            (agent, state)
        } else {
            let mut agent = algo::build(&config.agent, Device::Cpu)?;
            if let Some(init) = &config.train.init_from {
                let report = checkpoint::init_from(agent.as_mut(), init)?;
                eprintln!(
                    "learner: a new run from the networks of {}: {report}",
                    init.display()
                );
            }
            (agent, TrainState::default())
        };
        // Versions continue after every one reserved before (a crashed learner may have
        // published past its last checkpoint).
        let versions_path = dir.versions();
        if let Some(reserved) = fs::read_to_string(&versions_path)
            .ok()
            .and_then(|t| t.trim().parse::<u64>().ok())
        {
            state.policy_version = state.policy_version.max(reserved);
        }
        let metrics_path = dir.metrics();
        let new_metrics = !metrics_path.exists();
        if !new_metrics {
            upgrade_metrics(&metrics_path)?;
        }
        let mut metrics = fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&metrics_path)
            .map_err(io(&metrics_path))?;
        if new_metrics {
            writeln!(metrics, "{METRICS_HEADER}").map_err(io(&metrics_path))?;
        }
        let recent = state.recent.iter().map(|&[o, r]| (o, r)).collect();
        Ok(Trainer {
            last_checkpoint_updates: agent.updates(),
            last_checkpoint_at: Instant::now(),
            versions_reserved: state.policy_version,
            versions_path,
            resumed_from: state.episodes,
            agent,
            state,
            config: config.clone(),
            config_text: config.to_toml(),
            best: dir.best_checkpoint(),
            latest,
            metrics,
            metrics_path,
            recent,
            batch: Batch::default(),
            last_losses: None,
            critic_sum: (0.0, 0),
            start: Instant::now(),
            session_updates: 0,
            pending_validation: None,
            last_validation: None,
            clock: ValidationClock::Episodes,
        })
    }

    /// The counters (episodes, steps, updates, version, early-stopping state).
    pub fn state(&self) -> &TrainState {
        &self.state
    }

    /// Episodes the run had when this session resumed it (0 for a fresh run).
    pub fn resumed_from(&self) -> u64 {
        self.resumed_from
    }

    /// The agent.
    pub fn agent(&self) -> &dyn Agent {
        self.agent.as_ref()
    }

    /// Validation comes by time (`train.validate_every_s`: offline runs, whose evaluator
    /// process scores snapshots) rather than by finished episodes (`train.validate_every`:
    /// serial and distributed runs, the default).
    pub fn validate_by_time(&mut self) {
        self.clock = ValidationClock::Seconds;
    }

    /// What this run's validations are counted in.
    pub fn validation_clock(&self) -> ValidationClock {
        self.clock
    }

    /// Whether greedy validation decides `checkpoints/best` and early stopping: the config
    /// validates on this run's clock (episodes, or seconds).
    pub fn validates(&self) -> bool {
        let t = &self.config.train;
        match self.clock {
            ValidationClock::Seconds => t.validate_every_s > 0.0,
            ValidationClock::Episodes => t.validate_every > 0,
        }
    }

    /// Whether a validation is due before the next finished episode is counted (every
    /// `train.validate_every` episodes, once learning has started).
    pub fn validation_due(&self) -> bool {
        let every = self.config.train.validate_every;
        self.clock == ValidationClock::Episodes
            && every > 0
            && self.agent.updates() > 0
            && (self.state.episodes + 1).is_multiple_of(every)
    }

    /// Runs `validator` on the current policy and records it ([`Trainer::record_validation`]).
    /// With `train.validation_cutoff`, the validator is told the best so far, to stop once it
    /// cannot beat it.
    pub fn validate(&mut self, validator: &mut dyn Validator) -> Result<Validation, TrainerError> {
        let v = validator
            .validate(&self.weights(), self.validation_beat())
            .map_err(TrainerError::Validation)?;
        self.record_validation(v)?;
        Ok(v)
    }

    /// What a validation must beat to become the best, for a validator that stops once it
    /// cannot (`train.validation_cutoff`) or once its screen is worse
    /// (`train.validation_screen`): the best's objects per episode not in the box and its
    /// mean reward.
    pub fn validation_beat(&self) -> Option<[f64; 2]> {
        let t = &self.config.train;
        let screen = t.validation_screen > 0 && t.validation_screen < t.validation_episodes;
        (t.validation_cutoff || screen)
            .then_some(self.state.best_validation)
            .flatten()
    }

    /// Takes a validation of the current policy: `checkpoints/best` when it beats the best so
    /// far (and early stopping's count starts again); its figures go on the next row of
    /// `metrics.csv`.
    pub fn record_validation(&mut self, v: Validation) -> Result<(), TrainerError> {
        if self.note_validation(v) {
            self.save_best()?;
        }
        Ok(())
    }

    /// Writes `checkpoints/best` from the current agent.
    fn save_best(&mut self) -> Result<(), TrainerError> {
        self.state.updates = self.agent.updates();
        checkpoint::save(
            &self.best,
            self.agent.as_ref(),
            &self.state,
            &self.config_text,
        )?;
        Ok(())
    }

    /// Writes the current agent to `dir` for an evaluator to validate while learning goes on.
    pub fn save_snapshot(&mut self, dir: &Path) -> Result<(), TrainerError> {
        self.state.updates = self.agent.updates();
        checkpoint::save(dir, self.agent.as_ref(), &self.state, &self.config_text)?;
        Ok(())
    }

    /// Takes a validation of the snapshot in `dir` ([`Trainer::save_snapshot`]): the snapshot
    /// becomes `checkpoints/best` when it beats the best so far.
    pub fn record_snapshot_validation(
        &mut self,
        v: Validation,
        dir: &Path,
    ) -> Result<(), TrainerError> {
        if self.note_validation(v) {
            let io = |path: &Path| {
                let path = path.to_owned();
                move |source| TrainerError::Io { path, source }
            };
            let old = self.best.with_extension("old");
            if old.exists() {
                fs::remove_dir_all(&old).map_err(io(&old))?;
            }
            if self.best.exists() {
                fs::rename(&self.best, &old).map_err(io(&self.best))?;
            }
            fs::rename(dir, &self.best).map_err(io(dir))?;
            if old.exists() {
                fs::remove_dir_all(&old).map_err(io(&old))?;
            }
        }
        Ok(())
    }

    /// Counts `v`, keeps it for the next metrics row and returns whether it is the best so far.
    fn note_validation(&mut self, v: Validation) -> bool {
        self.state.validations += 1;
        self.pending_validation = Some(v);
        self.last_validation = Some(v);
        // A validation cut short stopped because it could not beat the best. Its means cover
        // only the episodes it played (the largest piles first, whose rewards are the highest),
        // so they must not be compared: they can show a tie on objects with a higher reward.
        let best = !v.cut_short() && v.beats(self.state.best_validation);
        if best {
            self.state.best_validation = Some([v.not_in_box(), v.mean_reward]);
            self.state.episodes_since_best = 0;
            self.state.validations_since_best = 0;
        } else {
            self.state.validations_since_best += 1;
        }
        best
    }

    /// The last validation, if any ran this session.
    pub fn last_validation(&self) -> Option<&Validation> {
        self.last_validation.as_ref()
    }

    /// The losses of the last update.
    pub fn last_losses(&self) -> Option<&Losses> {
        self.last_losses.as_ref()
    }

    /// Updates in this session.
    pub fn session_updates(&self) -> u64 {
        self.session_updates
    }

    /// Counts environment steps the actors took (serial: each step; distributed: each finished
    /// episode's steps).
    pub fn add_env_steps(&mut self, steps: u64) {
        self.state.env_steps += steps;
    }

    /// The mean outliers and reward of the recent window.
    pub fn window(&self) -> Window {
        let n = self.recent.len().max(1) as f64;
        Window {
            episodes: self.recent.len(),
            mean_outliers: self.recent.iter().map(|r| r.0).sum::<f64>() / n,
            mean_reward: self.recent.iter().map(|r| r.1).sum::<f64>() / n,
        }
    }

    /// The policy's weights with the current version.
    pub fn weights(&self) -> Weights {
        Weights {
            version: self.state.policy_version,
            algo: self.config.agent.algo,
            obs: self.config.agent.obs,
            data: params::flatten(self.agent.policy()),
        }
    }

    /// Publishes the current weights under the current version.
    pub fn publish<W: WeightSink>(&self, sink: &mut W) -> Result<(), TrainerError> {
        sink.publish(self.weights())
            .map_err(|e| TrainerError::Publish(Box::new(e)))
    }

    /// Publishes the current weights under the next version.
    pub fn publish_next<W: WeightSink>(&mut self, sink: &mut W) -> Result<(), TrainerError> {
        self.state.policy_version += 1;
        if self.state.policy_version > self.versions_reserved {
            self.reserve_versions()?;
        }
        self.publish(sink)
    }

    /// Reserves the next [`VERSION_BLOCK`] versions in `checkpoints/versions` (written
    /// atomically) before any of them is published.
    fn reserve_versions(&mut self) -> Result<(), TrainerError> {
        self.write_reserved(self.state.policy_version + VERSION_BLOCK - 1)
    }

    /// Records in `checkpoints/versions` that versions up to `upto` may have been published.
    fn write_reserved(&mut self, upto: u64) -> Result<(), TrainerError> {
        let tmp = self.versions_path.with_extension("tmp");
        let io = |path: &Path| {
            let path = path.to_owned();
            move |source| TrainerError::Io { path, source }
        };
        fs::write(&tmp, upto.to_string()).map_err(io(&tmp))?;
        fs::rename(&tmp, &self.versions_path).map_err(io(&self.versions_path))?;
        self.versions_reserved = upto;
        Ok(())
    }

    /// One update if `source` has a batch ready: learns on it, sends its priorities back
    /// (prioritized replay), publishes weights every `train.weights_every` updates and
    /// checkpoints every `train.checkpoint_every_updates`. Returns whether it updated.
    pub fn learn<W: WeightSink>(
        &mut self,
        source: &mut dyn BatchSource,
        weights: &mut W,
    ) -> Result<bool, TrainerError> {
        let size = self.config.agent.batch_size;
        if !source
            .next_batch(&mut self.batch, size)
            .map_err(TrainerError::Source)?
        {
            return Ok(false);
        }
        let losses = self.agent.update(&self.batch)?;
        if self.config.replay.prioritized {
            source
                .update_priorities(&self.batch, &losses.td_errors)
                .map_err(TrainerError::Source)?;
        }
        self.critic_sum.0 += losses.critic as f64;
        self.critic_sum.1 += 1;
        self.session_updates += 1;
        self.last_losses = Some(losses);
        let (weights_every, checkpoint_every) = (
            self.config.train.weights_every,
            self.config.train.checkpoint_every_updates,
        );
        if self.agent.updates().is_multiple_of(weights_every) {
            self.publish_next(weights)?;
        }
        let every_s = self.config.train.checkpoint_every_s;
        if self.agent.updates() - self.last_checkpoint_updates >= checkpoint_every
            || self.last_checkpoint_at.elapsed().as_secs_f64() >= every_s
        {
            self.save_latest()?;
        }
        Ok(true)
    }

    /// Takes a finished episode: its row of `metrics.csv`, the early-stopping score (and
    /// `checkpoints/best` when it improves), `checkpoints/latest` every
    /// `train.checkpoint_every` episodes. Returns `Some(EarlyStopping)` once the score has not
    /// improved for `train.patience` episodes.
    pub fn end_episode(&mut self, e: &Episode) -> Result<Option<Ending>, TrainerError> {
        self.state.episodes += 1;
        self.state.updates = self.agent.updates();
        let window = self.config.train.score_window;
        self.recent.push_back((e.outliers as f64, e.reward as f64));
        if self.recent.len() > window {
            self.recent.pop_front();
        }
        let mean_reward = self.window().mean_reward;
        let elapsed = self.start.elapsed().as_secs_f64().max(1e-9);
        let critic_mean = if self.critic_sum.1 > 0 {
            self.critic_sum.0 / self.critic_sum.1 as f64
        } else {
            f64::NAN
        };
        self.critic_sum = (0.0, 0);
        let (actor_loss, q_mean) = self.last_losses.as_ref().map_or((f64::NAN, f64::NAN), |l| {
            (l.actor.map_or(f64::NAN, |a| a as f64), l.q_mean as f64)
        });
        let s = &self.state;
        writeln!(
            self.metrics,
            "{},{},{},{},{},{},{},{},{},{},{:.4},{},{},{:.6},{:.6},{:.4},{:.2},{}",
            s.episodes,
            s.env_steps,
            s.updates,
            s.policy_version,
            e.seed,
            e.objects,
            e.side,
            e.in_box,
            e.in_cup,
            e.outliers,
            e.reward,
            e.steps,
            e.truncated,
            critic_mean,
            actor_loss,
            q_mean,
            elapsed,
            self.pending_validation
                .take()
                .map_or(",,,".into(), |v| format!(
                    "{:.4},{:.4},{:.4},{}",
                    v.mean_outliers, v.mean_in_cup, v.mean_reward, v.episodes
                ))
        )
        .map_err(|source| TrainerError::Io {
            path: self.metrics_path.clone(),
            source,
        })?;

        // Early stopping: on validation when the run validates (`record_validation` restarts
        // the count), else on the windowed training reward once a full window exists.
        if self.validates() {
            if self.state.best_validation.is_some() {
                self.state.episodes_since_best += 1;
            }
        } else if self.recent.len() == window && self.agent.updates() > 0 {
            if self.state.best_score.is_none_or(|b| mean_reward > b) {
                self.state.best_score = Some(mean_reward);
                self.state.episodes_since_best = 0;
                self.save_best()?;
            } else {
                self.state.episodes_since_best += 1;
            }
        }
        if self
            .state
            .episodes
            .is_multiple_of(self.config.train.checkpoint_every)
        {
            self.save_latest()?;
        }
        Ok(self.patience_spent().then_some(Ending::EarlyStopping))
    }

    /// Whether early stopping's patience is spent: `train.patience` episodes without a better
    /// score. With validation, also as many validations as come in that span in a serial run,
    /// `(patience − 1) / validate_every` (19 for 200 and 10, 7 for 200 and 25): an evaluator
    /// process that falls behind the actors of a distributed run must not end it on fewer
    /// validations. In serial runs the second condition holds whenever the first does: a best
    /// from the validation before episode k·every is followed, by episode k·every + patience − 1,
    /// by the validations before episodes (k + j)·every for every j·every ≤ patience − 1.
    ///
    /// Never before `train.min_episodes` episodes in all (resumed sessions included).
    fn patience_spent(&self) -> bool {
        let t = &self.config.train;
        if self.state.episodes < t.min_episodes {
            return false;
        }
        let episodes = self.state.episodes_since_best >= t.patience;
        if self.validates() && self.clock == ValidationClock::Episodes {
            let needed = t.patience.saturating_sub(1) / t.validate_every;
            episodes && self.state.validations_since_best >= needed
        } else {
            episodes
        }
    }

    /// Records where a random stream of the run stands (`explore`, `sampler`: the serial
    /// run's), to be saved with the next checkpoint ([`TrainState::streams`]).
    pub fn set_stream(&mut self, name: &str, position: u128) {
        self.state.streams.insert(name.to_owned(), position);
    }

    /// Where the checkpoint this session resumed from left stream `name` (`None` for a fresh
    /// run, or a checkpoint from before streams were kept).
    pub fn stream(&self, name: &str) -> Option<u128> {
        self.state.streams.get(name).copied()
    }

    /// Writes `checkpoints/latest` now.
    pub fn save_latest(&mut self) -> Result<(), TrainerError> {
        self.state.updates = self.agent.updates();
        self.record_resume_state();
        self.last_checkpoint_updates = self.agent.updates();
        self.last_checkpoint_at = Instant::now();
        checkpoint::save(
            &self.latest,
            self.agent.as_ref(),
            &self.state,
            &self.config_text,
        )?;
        Ok(())
    }

    /// What a resumed session needs beside the counters: the recent window and the agent's
    /// stream.
    fn record_resume_state(&mut self) {
        self.state.recent = self.recent.iter().map(|&(o, r)| [o, r]).collect();
        if let Some(position) = self.agent.stream_position() {
            self.state.streams.insert(AGENT_STREAM.to_owned(), position);
        }
    }

    /// Ends the session: the last `checkpoints/latest`, `metrics.csv` flushed. Returns the
    /// checkpoint's path.
    pub fn finish(&mut self) -> Result<PathBuf, TrainerError> {
        self.save_latest()?;
        // Nothing was published past the checkpoint's version: the rest of the reserved
        // block is given back, so a resumed run's versions go on right after it (as the
        // uninterrupted run's would).
        self.write_reserved(self.state.policy_version)?;
        self.metrics.flush().map_err(|source| TrainerError::Io {
            path: self.metrics_path.clone(),
            source,
        })?;
        Ok(self.latest.clone())
    }
}

/// The `[agent]` keys whose values differ between a checkpoint's config and a run's, as
/// `key: the checkpoint's vs the run's`, joined by "; " (dotted paths for nested tables).
pub fn agent_differences(
    checkpoint: &pour_common::config::AgentConfig,
    run: &pour_common::config::AgentConfig,
) -> String {
    let out = pour_common::config::differences(checkpoint, run);
    if out.is_empty() {
        "no key differs in its written form".into()
    } else {
        format!("the checkpoint's vs this run's: {}", out.join("; "))
    }
}

/// Brings the `metrics.csv` of a run written by an older version up to [`METRICS_HEADER`]
/// before a resumed run appends to it: when its header is a prefix of today's (columns were
/// added at the end), every row gets the new columns, empty. Any other header is an error
/// rather than a file whose rows no longer match it.
fn upgrade_metrics(path: &Path) -> Result<(), TrainerError> {
    let io = |source| TrainerError::Io {
        path: path.to_owned(),
        source,
    };
    let text = fs::read_to_string(path).map_err(io)?;
    let header = text.lines().next().unwrap_or("");
    if header == METRICS_HEADER || text.is_empty() {
        return Ok(());
    }
    let added = METRICS_HEADER
        .strip_prefix(header)
        .filter(|rest| !header.is_empty() && rest.starts_with(','))
        .ok_or_else(|| {
            io(std::io::Error::other(format!(
                "its header is not one this version can extend: {header:?}"
            )))
        })?;
    let pad = ",".repeat(added.matches(',').count());
    let mut out = String::with_capacity(text.len() + text.lines().count() * pad.len());
    out.push_str(METRICS_HEADER);
    out.push('\n');
    for row in text.lines().skip(1).filter(|r| !r.is_empty()) {
        out.push_str(row);
        out.push_str(&pad);
        out.push('\n');
    }
    let tmp = path.with_extension("csv.tmp");
    fs::write(&tmp, out).map_err(io)?;
    fs::rename(&tmp, path).map_err(io)
}
