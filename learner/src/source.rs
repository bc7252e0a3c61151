//! Batch sources of the learner loop that live in this process: the replay buffer itself
//! (serial training) and the transitions of dump files loaded into one (offline training). The
//! replay service's client is in [`crate::service`].
use std::path::PathBuf;

use pour_common::stream::Stream;
use pour_common::{Batch, RunConfig};
use pour_replay::buffer::ReplayBuffer;
use pour_replay::log::{self, LogError};

use crate::trainer::{BatchSource, BoxError};

/// Batches sampled from an in-process buffer once it holds `min_len` transitions.
pub struct BufferSource<'a> {
    /// The buffer.
    pub buffer: &'a mut ReplayBuffer,
    /// The sampling stream.
    pub rng: &'a mut Stream,
    /// Transitions needed before the first batch (`train.learning_starts`).
    pub min_len: usize,
}

impl BatchSource for BufferSource<'_> {
    fn next_batch(&mut self, batch: &mut Batch, size: usize) -> Result<bool, BoxError> {
        if self.buffer.len() < self.min_len.max(1) {
            return Ok(false);
        }
        self.buffer.sample_into(batch, size, self.rng)?;
        Ok(true)
    }

    fn update_priorities(&mut self, batch: &Batch, td_errors: &[f32]) -> Result<(), BoxError> {
        Ok(self.buffer.update_priorities(&batch.indices, td_errors)?)
    }
}

/// Why dump files cannot be trained on.
#[derive(Debug, thiserror::Error)]
pub enum DumpError {
    /// A file does not read.
    #[error(transparent)]
    Log(#[from] LogError),
    /// No file was given.
    #[error("no file given")]
    NoFiles,
    /// The files' transitions do not fit the agent, or each other.
    #[error("{file}: {reason}")]
    Mismatch {
        /// The file.
        file: PathBuf,
        /// What does not fit.
        reason: String,
    },
    /// The buffer refused the files' transitions.
    #[error(transparent)]
    Replay(#[from] pour_replay::buffer::ReplayError),
}

/// The transitions of logs or dumps `files`, loaded into a buffer of exactly their size with
/// the run's replay settings (prioritized replay included), and the run config to train with:
/// `config` when given, else the one the first file recorded. The files' observation mode and
/// action width must agree with each other and with that config's agent.
pub fn load_dumps(
    files: &[PathBuf],
    config: Option<&RunConfig>,
) -> Result<(ReplayBuffer, RunConfig), DumpError> {
    let first_file = files.first().ok_or(DumpError::NoFiles)?;
    let contents: Vec<log::LogContents> = files
        .iter()
        .map(|f| log::read(f, false))
        .collect::<Result<_, _>>()?;
    let first = &contents[0].meta;
    let mismatch = |file: &PathBuf, reason: String| DumpError::Mismatch {
        file: file.clone(),
        reason,
    };
    for (c, f) in contents.iter().zip(files).skip(1) {
        if c.meta.obs_mode != first.obs_mode || c.meta.action_dim != first.action_dim {
            return Err(mismatch(
                f,
                format!(
                    "holds {} transitions with actions of width {}, {} holds {} / {}",
                    c.meta.obs_mode,
                    c.meta.action_dim,
                    first_file.display(),
                    first.obs_mode,
                    first.action_dim
                ),
            ));
        }
    }
    let run = match (config, RunConfig::parse(&first.config, first_file)) {
        (Some(c), _) => c.clone(),
        (None, Ok(r)) => r,
        (None, Err(_)) => {
            return Err(mismatch(
                first_file,
                "records no usable run config; pass --config".into(),
            ));
        }
    };
    let agent = &run.agent;
    if agent.obs.name() != first.obs_mode {
        return Err(mismatch(
            first_file,
            format!(
                "was recorded with observation mode {}, the config asks for {}: an agent can only learn from transitions of its own observation mode",
                first.obs_mode, agent.obs
            ),
        ));
    }
    let recorded_algo: Result<pour_common::Algo, _> = first.algo.parse();
    let action_dim = agent.algo.stored_action_dim(agent.obs);
    let same_kind = recorded_algo.is_ok_and(|a| a.discrete() == agent.algo.discrete());
    if action_dim != first.action_dim || !same_kind {
        return Err(mismatch(
            first_file,
            format!(
                "holds {} actions (width {}), a {} agent needs {} actions (width {action_dim})",
                first.algo,
                first.action_dim,
                agent.algo,
                if agent.algo.discrete() {
                    "discrete"
                } else {
                    "continuous"
                }
            ),
        ));
    }
    let total: usize = contents.iter().map(|c| c.transitions.len()).sum();
    if total < agent.batch_size {
        return Err(mismatch(
            first_file,
            format!(
                "{total} transitions in all, fewer than one batch of {}",
                agent.batch_size
            ),
        ));
    }
    let replay = pour_common::config::ReplayConfig {
        capacity: total,
        ..run.replay.clone()
    };
    let mut buffer = ReplayBuffer::new(&replay, agent.obs.layout().dim(), action_dim)?;
    for c in &contents {
        for t in &c.transitions {
            buffer.push(t)?;
        }
    }
    Ok((buffer, run))
}
