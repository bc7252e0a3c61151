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

use pour_common::transition::NoActors;
use pour_common::{BestValidation, Ending, RunConfig, RunDir, RunMode, RunSummary};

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
    /// The run directory is another live run's, or its lock could not be taken.
    #[error(transparent)]
    Lock(#[from] pour_common::rundir::LockError),
    /// The run's config could not be written.
    #[error(transparent)]
    RunDir(#[from] pour_common::rundir::RunDirError),
}

/// Trains `updates` updates on the files' transitions in `run_dir`. `config` is the run config
/// to train with; without one, the first file's recorded config.
pub fn train(
    files: &[PathBuf],
    config: Option<RunConfig>,
    updates: u64,
    run_dir: &Path,
    mut progress: impl FnMut(u64, f64),
) -> Result<RunSummary, OfflineError> {
    let start = Instant::now();
    let dir = RunDir::new(run_dir);
    // The lock first, so that a live run's directory is refused before any file is read; a
    // directory it made for files that then do not load goes again.
    let made = run_dir
        .ancestors()
        .take_while(|a| !a.as_os_str().is_empty() && !a.exists())
        .last()
        .map(Path::to_path_buf);
    let lock = dir.lock("learner --from-dump")?;
    if let Some(old) = lock.took_over() {
        eprintln!("warning: took over the stale lock of {old}, which is gone");
    }
    let (mut buffer, run) = match load_dumps(files, config.as_ref()) {
        Ok(loaded) => loaded,
        Err(e) => {
            drop(lock);
            if let Some(made) = made {
                let _ = std::fs::remove_dir_all(made);
            }
            return Err(e.into());
        }
    };
    tch::set_num_threads(run.train.torch_threads);
    let mut trainer = Trainer::open(&run, run_dir)?;
    trainer.validate_by_time();
    dir.write_config(&run)?;
    // Sampling draws from the agent's seed, as the learner's own noise does.
    let mut rng = pour_common::stream::seeded(run.agent.seed);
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
    let state = trainer.state();
    let mut s = RunSummary::new(RunMode::Offline, Ending::Updates);
    s.wall_s = start.elapsed().as_secs_f64();
    s.episodes = state.episodes;
    s.env_steps = state.env_steps;
    s.updates = Some(trainer.agent().updates());
    s.policy_version = state.policy_version;
    s.best_validation = state
        .best_validation
        .map(|[not_in_box, reward]| BestValidation { not_in_box, reward });
    s.checkpoint = Some(checkpoint);
    s.resumed_from_episode = Some(trainer.resumed_from());
    s.extra.extend([
        ("transitions".to_owned(), transitions.into()),
        (
            "critic_loss_recent".to_owned(),
            (recent.iter().sum::<f64>() / recent.len().max(1) as f64).into(),
        ),
    ]);
    Ok(s)
}
