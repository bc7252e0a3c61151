//! Greedy validation for the learner process and offline training, which step no environment:
//! an evaluator process (Ape-X's), `actor validate`, on a snapshot of the policy. Every
//! `train.validate_every` episodes the actors finished (distributed runs), or every
//! `train.validate_every_s` seconds (offline runs, which have no episodes), the learner saves a
//! snapshot checkpoint (`checkpoints/validating`), starts `actor validate --checkpoint … --json`
//! beside itself and goes on learning; when the evaluator is done,
//! [`Trainer::record_snapshot_validation`] keeps the snapshot as `checkpoints/best` if it beats
//! the best so far. A validation that falls due while the previous one still runs starts as
//! soon as that one is done; validations never queue up.
//!
//! Distributed runs count in episodes, as serial runs do, so a run validates as often per
//! episode whatever the machine's speed: counted in seconds, a faster learner (issue 16) made
//! validations sparser per episode and early stopping (counted in episodes) ended runs two or
//! three validations after their best.
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use pour_common::config::TrainConfig;

use crate::trainer::{Trainer, TrainerError, Validation, ValidationClock};

/// Why a validation run failed.
#[derive(Debug, thiserror::Error)]
pub enum ValidatorError {
    /// The evaluator could not be started or waited on.
    #[error("running the evaluator {exe}")]
    Spawn {
        /// The `actor` binary.
        exe: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// The evaluator failed or printed no summary.
    #[error("the evaluator failed: {0}")]
    Failed(String),
}

/// When the next validation is due.
#[derive(Debug, Clone, Copy)]
enum Due {
    /// At this instant, then every `every`.
    Time { next: Instant, every: Duration },
    /// Once the run has this many finished episodes, then every `every` episodes.
    Episodes { next: u64, every: u64 },
}

/// The evaluator of a run that steps no environment itself.
pub struct ProcessValidator {
    exe: PathBuf,
    snapshot: PathBuf,
    due: Due,
    running: Option<Child>,
    /// Validations that failed (the run goes on; each is reported on stderr).
    pub failures: u64,
}

impl ProcessValidator {
    /// A validator of `run_dir` on the trainer's clock: every `train.validate_every` episodes
    /// after `episodes` (the run's count when it starts or resumes), or every
    /// `train.validate_every_s` seconds; `None` when that is 0. It runs the `actor` binary
    /// found beside the current executable.
    pub fn new(
        run_dir: &Path,
        train: &TrainConfig,
        clock: ValidationClock,
        episodes: u64,
    ) -> Option<ProcessValidator> {
        let due = match clock {
            ValidationClock::Seconds if train.validate_every_s > 0.0 => {
                let every = Duration::from_secs_f64(train.validate_every_s);
                Due::Time {
                    next: Instant::now() + every,
                    every,
                }
            }
            ValidationClock::Episodes if train.validate_every > 0 => Due::Episodes {
                next: next_multiple(episodes, train.validate_every),
                every: train.validate_every,
            },
            _ => return None,
        };
        let exe = std::env::current_exe()
            .ok()
            .and_then(|p| p.parent().map(|d| d.join("actor")))
            .unwrap_or_else(|| PathBuf::from("actor"));
        Some(ProcessValidator {
            exe,
            snapshot: pour_common::RunDir::new(run_dir).validating_checkpoint(),
            due,
            running: None,
            failures: 0,
        })
    }

    /// Takes a finished validation (recording it) and starts the next one when due (once the
    /// trainer has updated). Never blocks on the evaluator.
    pub fn poll(&mut self, trainer: &mut Trainer) -> Result<Option<Validation>, TrainerError> {
        let mut done = None;
        if let Some(child) = self.running.as_mut() {
            match child.try_wait() {
                Ok(None) => return Ok(None),
                Ok(Some(_)) | Err(_) => {
                    let child = self.running.take().expect("running");
                    match self.collect(child) {
                        Ok(v) => {
                            trainer.record_snapshot_validation(v, &self.snapshot)?;
                            // Not the best: the snapshot is not kept.
                            let _ = std::fs::remove_dir_all(&self.snapshot);
                            done = Some(v);
                        }
                        Err(e) => {
                            self.failures += 1;
                            eprintln!("warning: validation {}: {e}", self.failures);
                        }
                    }
                }
            }
        }
        if trainer.agent().updates() > 0 && self.is_due(trainer.state().episodes) {
            trainer.save_snapshot(&self.snapshot)?;
            let mut command = Command::new(&self.exe);
            command
                .arg("validate")
                .arg("--checkpoint")
                .arg(&self.snapshot)
                .arg("--json");
            // The best cannot change while this one runs (validations never overlap), so the
            // evaluator may stop once it cannot beat it. `{}` writes the shortest text that
            // reads back as the same f64.
            if let Some([not_in_box, reward]) = trainer.validation_beat() {
                command
                    .arg(format!("--beat={not_in_box}"))
                    .arg(format!("--beat-reward={reward}"));
            }
            match command
                .stdin(Stdio::null())
                .stdout(Stdio::piped())
                .stderr(Stdio::piped())
                .spawn()
            {
                Ok(c) => self.running = Some(c),
                Err(source) => {
                    self.failures += 1;
                    let e = ValidatorError::Spawn {
                        exe: self.exe.clone(),
                        source,
                    };
                    eprintln!("warning: validation {}: {e}", self.failures);
                }
            }
        }
        Ok(done)
    }

    /// Whether a validation is due; if so, the next one is scheduled (validations missed while
    /// one ran are not made up: the next is the next multiple, or `every` from now).
    fn is_due(&mut self, episodes: u64) -> bool {
        match &mut self.due {
            Due::Time { next, every } => {
                let now = Instant::now();
                if now < *next {
                    return false;
                }
                *next = now + *every;
            }
            Due::Episodes { next, every } => {
                if episodes < *next {
                    return false;
                }
                *next = next_multiple(episodes, *every);
            }
        }
        true
    }

    /// Ends validation at the end of a run: a validation still running is stopped and not
    /// counted (the run's shutdown does not wait for it; the message says so), its snapshot
    /// removed. Returns whether one was stopped.
    pub fn finish(&mut self) -> bool {
        let Some(mut child) = self.running.take() else {
            let _ = std::fs::remove_dir_all(&self.snapshot);
            return false;
        };
        let _ = child.kill();
        let _ = child.wait();
        let _ = std::fs::remove_dir_all(&self.snapshot);
        eprintln!("a validation was still running at shutdown: stopped, not counted");
        true
    }

    fn collect(&self, mut child: Child) -> Result<Validation, ValidatorError> {
        let mut out = String::new();
        let mut err = String::new();
        if let Some(mut s) = child.stdout.take() {
            let _ = s.read_to_string(&mut out);
        }
        if let Some(mut s) = child.stderr.take() {
            let _ = s.read_to_string(&mut err);
        }
        let status = child.wait().map_err(|source| ValidatorError::Spawn {
            exe: self.exe.clone(),
            source,
        })?;
        if !status.success() {
            return Err(ValidatorError::Failed(format!("{status}: {}", err.trim())));
        }
        parse_summary(&out)
    }
}

/// The first multiple of `every` above `n`.
fn next_multiple(n: u64, every: u64) -> u64 {
    (n / every + 1) * every
}

/// The `actor validate --json` summary on the last line of `out`.
fn parse_summary(out: &str) -> Result<Validation, ValidatorError> {
    let line = out
        .lines()
        .rev()
        .find(|l| !l.trim().is_empty())
        .unwrap_or("");
    let v: serde_json::Value = serde_json::from_str(line)
        .map_err(|e| ValidatorError::Failed(format!("no JSON summary ({e}): {line:?}")))?;
    let num = |k: &str| {
        v[k].as_f64()
            .ok_or_else(|| ValidatorError::Failed(format!("the summary has no {k}: {line}")))
    };
    let episodes = num("episodes")? as u32;
    Ok(Validation {
        episodes,
        // An evaluator that does not say ran them all.
        planned: v["planned"].as_f64().map_or(episodes, |p| p as u32),
        mean_outliers: num("mean_outliers")?,
        mean_in_cup: num("mean_in_cup")?,
        mean_abs_error: v["mean_abs_error"].as_f64(),
        mean_reward: num("mean_reward")?,
        acceptable: num("acceptable_successes")? as u32,
        policy_version: num("policy_version")? as u64,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn episode_validations_fall_on_multiples_and_are_not_made_up() {
        let train = TrainConfig {
            validate_every: 25,
            ..TrainConfig::default()
        };
        let mut v = ProcessValidator::new(
            Path::new("/nonexistent"),
            &train,
            ValidationClock::Episodes,
            0,
        )
        .unwrap();
        assert!(!v.is_due(24));
        assert!(v.is_due(25));
        assert!(!v.is_due(26), "one validation per 25 episodes");
        // A validation that ran while 60 more episodes finished: one is due, the next at 100.
        assert!(v.is_due(87));
        assert!(!v.is_due(99));
        assert!(v.is_due(100));
        // A resumed run at episode 130 validates first at 150.
        let mut r = ProcessValidator::new(
            Path::new("/nonexistent"),
            &train,
            ValidationClock::Episodes,
            130,
        )
        .unwrap();
        assert!(!r.is_due(149));
        assert!(r.is_due(150));
        // Off on either clock when its period is 0.
        let off = TrainConfig {
            validate_every: 0,
            validate_every_s: 0.0,
            ..TrainConfig::default()
        };
        for clock in [ValidationClock::Episodes, ValidationClock::Seconds] {
            assert!(ProcessValidator::new(Path::new("/x"), &off, clock, 0).is_none());
        }
    }

    #[test]
    fn the_summary_is_read_from_the_last_line_and_bad_output_is_an_error() {
        let out = "noise\n{\"episodes\":10,\"mean_outliers\":1.5,\"mean_in_cup\":0.5,\"mean_reward\":200.0,\"acceptable_successes\":7,\"policy_version\":42}\n";
        let v = parse_summary(out).unwrap();
        assert_eq!((v.episodes, v.acceptable, v.policy_version), (10, 7, 42));
        assert_eq!((v.mean_outliers, v.mean_reward), (1.5, 200.0));
        assert!(parse_summary("").is_err());
        assert!(parse_summary("{\"episodes\":10}").is_err());
        assert!(parse_summary("not json").is_err());
    }
}
