//! Learner-only training (`learner --from-dump FILE…`): trains any of the three algorithms on
//! the transitions of one or more logs or dumps (the MCAP format of `pour_replay::log`), with
//! no actors and no replay process, through the same learner loop as serial and distributed
//! runs ([`crate::trainer`]), then leaves `checkpoints/latest` that `actor eval` reads. Every
//! `train.validate_every_s` seconds an `actor validate` evaluator scores a snapshot and keeps
//! the best as `checkpoints/best`. A run directory that already holds `checkpoints/latest`
//! resumes from it.
use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::time::Instant;

use pour_common::RunConfig;
use pour_common::transition::NoActors;
use rand::SeedableRng;
use rand::rngs::StdRng;

use crate::source::{BufferSource, DumpError, load_dumps};
use crate::trainer::{Trainer, TrainerError};
use crate::validator::ProcessValidator;

/// Errors of offline training.
#[derive(Debug, thiserror::Error)]
pub enum OfflineError {
    /// The files do not load or do not fit the agent.
    #[error(transparent)]
    Dump(#[from] DumpError),
    /// Learning.
    #[error(transparent)]
    Trainer(#[from] TrainerError),
    /// The run directory or its config could not be written.
    #[error("writing {path}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
}

/// What an offline run did.
#[derive(Debug, Clone)]
pub struct OfflineSummary {
    /// Transitions loaded.
    pub transitions: u64,
    /// Updates in all (with a resumed checkpoint's).
    pub updates: u64,
    /// The checkpoint written.
    pub checkpoint: PathBuf,
    /// Mean critic loss over the last 1000 updates.
    pub critic_loss_recent: f64,
    /// Wall time, s.
    pub wall_s: f64,
}

/// Trains `updates` updates on the files' transitions in `run_dir`. `config` is the run config
/// to train with; without one, the first file's recorded config.
pub fn train(
    files: &[PathBuf],
    config: Option<RunConfig>,
    updates: u64,
    run_dir: &Path,
    mut progress: impl FnMut(u64, f64),
) -> Result<OfflineSummary, OfflineError> {
    let start = Instant::now();
    let (mut buffer, run) = load_dumps(files, config.as_ref())?;
    tch::set_num_threads(run.train.torch_threads);
    let mut trainer = Trainer::open(&run, run_dir)?;
    trainer.validate_by_time();
    let path = run_dir.join("config.toml");
    std::fs::write(&path, run.to_toml()).map_err(|source| OfflineError::Io { path, source })?;
    // Sampling draws from the agent's seed, as the learner's own noise does.
    let mut rng = StdRng::seed_from_u64(run.agent.seed);
    let transitions = buffer.len() as u64;
    let mut source = BufferSource {
        buffer: &mut buffer,
        rng: &mut rng,
        min_len: run.agent.batch_size,
    };
    let mut recent = VecDeque::with_capacity(1000);
    // Greedy validation by time: an evaluator process on a snapshot, as in distributed runs.
    let mut validator = ProcessValidator::new(
        run_dir,
        &run.train,
        trainer.validation_clock(),
        trainer.state().episodes,
    );
    for u in 1..=updates {
        trainer.learn(&mut source, &mut NoActors)?;
        if let Some(v) = validator.as_mut() {
            v.poll(&mut trainer)?;
        }
        if recent.len() == 1000 {
            recent.pop_front();
        }
        recent.push_back(trainer.last_losses().map_or(f64::NAN, |l| l.critic as f64));
        if u % 1000 == 0 || u == updates {
            progress(u, recent.iter().sum::<f64>() / recent.len() as f64);
        }
    }
    if let Some(v) = validator.as_mut() {
        v.finish();
    }
    let checkpoint = trainer.finish()?;
    Ok(OfflineSummary {
        transitions,
        updates: trainer.agent().updates(),
        checkpoint,
        critic_loss_recent: recent.iter().sum::<f64>() / recent.len().max(1) as f64,
        wall_s: start.elapsed().as_secs_f64(),
    })
}
