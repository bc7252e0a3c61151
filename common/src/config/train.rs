//! The training loop's section of the run config (`[train]`; thesis Algorithm 3.1, Table 3.1):
//! how long, when to stop early, when to learn, checkpoint and publish weights. Serial,
//! distributed and offline training read the same section.
use serde::{Deserialize, Serialize};

use super::ConfigError;

/// The piles of the validation episodes, all of the run's own (training) setting.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ValidationPiles {
    /// Episode i is the setting's episode of seed `validation_seed + i`: sizes and amounts
    /// drawn as in training.
    Drawn,
    /// Only the setting's largest objects, each amount in turn: episode i is the first seed
    /// after episode i − 1's (from `validation_seed`) whose pile has the largest size and the
    /// (i mod amounts)-th amount. The smaller training objects pour without an outlier from
    /// any sensible spot, so their episodes cannot rank two policies.
    #[default]
    Largest,
}

/// Training loop settings (thesis Algorithm 3.1, Table 3.1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    /// Most episodes in all ("epoch" 1000, Table 3.1).
    pub max_episodes: u64,
    /// Early stopping: stop when the score has not improved for this many episodes (200). With
    /// validation, also only after `(patience − 1) / validate_every` validations without a
    /// better one (19 for 200 and 10), the validations a serial run has in that span: a
    /// distributed run's evaluator may fall behind its actors.
    pub patience: u64,
    /// Early stopping never ends a run before this many episodes (ours: 300; 0: from the
    /// start). With patience alone, a lucky validation 20–30 episodes into a run was the best
    /// for 200 episodes and ended it at ~220 episodes with an early policy (seeds 5 and 6 of
    /// 2026-12-21, docs/results.md "Selection and stopping"; they still keep those policies,
    /// which also hold over 40 validation episodes, but train to the end). Ours: the
    /// benchmark's 300.
    pub min_episodes: u64,
    /// Episodes averaged into the early-stopping score (mean training reward); ours: 100. (With
    /// 20 the score is so noisy that a lucky early window stops runs after 350–400 episodes.)
    pub score_window: usize,
    /// Greedy validation: episodes between validations in serial and distributed training (0:
    /// no validation; then `checkpoints/best` and early stopping use the training reward as the
    /// thesis does). Distributed runs count the episodes their actors finished, and an
    /// evaluator process validates a snapshot beside the learner. Ours: 10, with 40 episodes of
    /// the largest objects behind a 20-episode screen (25 used to be the default with 10 drawn episodes; the largest-object
    /// validation every 10 keeps better policies in serial and distributed runs:
    /// docs/results.md, "Validation on the largest training objects"). Each validation runs the
    /// current policy without exploration on the same `validation_episodes` episodes of the
    /// run's setting (`validation_piles`, seeds from `validation_seed`, never the testing seeds)
    /// from the nominal start; `checkpoints/best` is the policy with the fewest validation
    /// outliers (the higher reward breaks ties), and early stopping counts episodes (and
    /// validations, see `patience`) since that improved.
    pub validate_every: u64,
    /// Offline runs (`learner --from-dump`, which have no episodes): seconds between
    /// validations (ours: 30; 0: none). Until 2026-12-20 distributed runs validated by time
    /// too; a faster learner then made validations sparser per episode.
    pub validate_every_s: f64,
    /// Episodes per validation (ours: 40, eight piles of each training amount with
    /// `largest`; it was 20, whose mean ranked noise: docs/results.md "Selection and
    /// stopping"). The best is the fewest objects outside the box over all of them.
    pub validation_episodes: u32,
    /// The screen (ours: 20; 0: none): a validation plays these first episodes first, and
    /// goes on to the others only if their mean objects outside the box do not exceed the
    /// best's mean over a whole validation. A policy has to hold its screen's level over all
    /// `validation_episodes` to become the best; one already worse on the screen costs no
    /// more. Unlike the cutoff, the screen can reject a policy that would have won on the
    /// whole validation (one worse on its first 20 than on the rest). A screen as long as the
    /// validation, or longer, is none.
    pub validation_screen: u32,
    /// Seed of the first validation episode (ours: 2,000,000; the benchmark's testing episodes
    /// use 1,000,000 + i and training episodes a splitmix hash of (seed, actor, episode)).
    pub validation_seed: u64,
    /// Which piles the validation episodes pour (see [`ValidationPiles`]; ours: `largest`).
    pub validation_piles: ValidationPiles,
    /// End a validation as soon as it can no longer become the best (ours: on): its objects
    /// outside the box so far, counted over all `validation_episodes`, already exceed the
    /// best's (the episodes left can only add to them), or it can at most tie them and its
    /// reward could not win even if every episode left earned the most an episode can
    /// (non-visual runs, whose rewards have that bound). `checkpoints/best`, early stopping and
    /// training are the same either way (the validator draws from no stream of training's);
    /// such a validation's row in `metrics.csv` gives the means of the episodes it ran, with
    /// `val_episodes` fewer than `validation_episodes`, and the curves mark it. Off: every
    /// validation runs all its episodes. Validation is half the wall time of a cylinder run.
    pub validation_cutoff: bool,
    /// Transitions in the replay before the first update ("enough samples", Algorithm 3.1,
    /// line 11); ours: one batch, 64.
    pub learning_starts: usize,
    /// Updates per environment step once learning started (Algorithm 3.1: 1).
    pub updates_per_step: u32,
    /// Updates between weight publications to the actor(s); serial mode: 1 (the thesis's loop
    /// acts with the network it trains).
    pub weights_every: u64,
    /// Episodes between `checkpoints/latest` writes (ours: 50; also written at the end).
    pub checkpoint_every: u64,
    /// Distributed runs: updates between the learner's checkpoints (ours: 5000; also on
    /// shutdown).
    pub checkpoint_every_updates: u64,
    /// Seconds between the learner's checkpoints, whatever the update count (ours: 30): what
    /// a crashed learner can lose. Every mode.
    pub checkpoint_every_s: f64,
    /// Distributed runs: batch requests the learner keeps in flight, so it never waits on one
    /// batch at a time (ours: 4).
    pub requests_in_flight: u64,
    /// Seed of the run: actors' episodes (with their id), replay sampling (Table 3.1: 0).
    pub seed: u64,
    /// libtorch intra-op threads (1: deterministic and lets runs go side by side).
    pub torch_threads: i32,
    /// A checkpoint whose networks a new run starts from (fine-tuning; `supervisor start
    /// --init-from DIR`): its policy, and its critics and targets where it holds them (a
    /// target it lacks starts as a copy of its network; a `models/*` policy has no critics,
    /// which then start fresh). Its algorithm, observations and layer sizes must be the run's.
    /// Adam and every counter start afresh. A run that resumes from its own checkpoint ignores
    /// it. Absent (the default): fresh networks.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub init_from: Option<std::path::PathBuf>,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            init_from: None,
            max_episodes: 1000,
            patience: 200,
            min_episodes: 300,
            score_window: 100,
            validate_every: 10,
            validate_every_s: 30.0,
            validation_episodes: 40,
            validation_screen: 20,
            validation_seed: 2_000_000,
            validation_piles: ValidationPiles::Largest,
            validation_cutoff: true,
            learning_starts: 64,
            updates_per_step: 1,
            weights_every: 1,
            checkpoint_every: 50,
            checkpoint_every_updates: 5000,
            checkpoint_every_s: 30.0,
            requests_in_flight: 4,
            seed: 0,
            torch_threads: 1,
        }
    }
}

impl TrainConfig {
    /// Checks ranges (`batch_size` is the agent's).
    pub fn validate(&self, batch_size: usize) -> Result<(), ConfigError> {
        if self.score_window == 0 || self.weights_every == 0 || self.checkpoint_every == 0 {
            return Err(ConfigError::invalid(
                "train",
                "score_window, weights_every and checkpoint_every must be at least 1",
            ));
        }
        if !(self.checkpoint_every_s.is_finite() && self.checkpoint_every_s > 0.0) {
            return Err(ConfigError::invalid(
                "train",
                format!(
                    "checkpoint_every_s must be positive seconds, got {}",
                    self.checkpoint_every_s
                ),
            ));
        }
        if self.checkpoint_every_updates == 0 || self.requests_in_flight == 0 {
            return Err(ConfigError::invalid(
                "train",
                "checkpoint_every_updates and requests_in_flight must be at least 1",
            ));
        }
        if self.learning_starts < batch_size {
            return Err(ConfigError::invalid(
                "train",
                format!(
                    "learning_starts ({}) must be at least the batch size ({batch_size})",
                    self.learning_starts
                ),
            ));
        }
        if !(self.validate_every_s >= 0.0 && self.validate_every_s.is_finite()) {
            return Err(ConfigError::invalid(
                "train",
                "validate_every_s must be finite and ≥ 0",
            ));
        }
        if (self.validate_every > 0 || self.validate_every_s > 0.0) && self.validation_episodes == 0
        {
            return Err(ConfigError::invalid(
                "train",
                "validation_episodes must be at least 1 when validation is on",
            ));
        }
        if self.torch_threads < 1 {
            return Err(ConfigError::invalid(
                "train",
                "torch_threads must be at least 1",
            ));
        }
        Ok(())
    }
}
