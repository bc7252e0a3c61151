//! The replay benchmark (`replay bench`): insert and sample rates at full capacity, uniform and
//! prioritized, in one run so the ratios are comparable.
use std::time::Instant;

use pour_common::{Batch, Transition};
use rand::SeedableRng;
use rand::rngs::StdRng;

use crate::buffer::{ReplayBuffer, ReplayConfig, ReplayError};

/// Rates of one buffer kind.
#[derive(Debug, Clone, Copy, Default)]
pub struct Rates {
    /// Transitions inserted per second (filling the buffer to capacity and beyond).
    pub inserts_per_s: f64,
    /// Batches sampled per second.
    pub batches_per_s: f64,
    /// Priority updates (one batch's worth) per second; 0 for uniform.
    pub priority_updates_per_s: f64,
    /// Bytes the buffer holds.
    pub bytes: usize,
}

/// Measures a buffer of `capacity` for observations of `obs_dim` and actions of `action_dim`:
/// `capacity + capacity / 10` inserts (so the ring wraps), then `batches` batches of `batch`.
pub fn measure(
    capacity: usize,
    obs_dim: usize,
    action_dim: usize,
    prioritized: bool,
    batches: usize,
    batch: usize,
) -> Result<Rates, ReplayError> {
    let config = ReplayConfig {
        capacity,
        prioritized,
        ..Default::default()
    };
    let mut buffer = ReplayBuffer::new(&config, obs_dim, action_dim)?;
    let mut t = Transition {
        obs: vec![0.5; obs_dim],
        action: vec![0.01; action_dim],
        next_obs: vec![0.25; obs_dim],
        reward: 1.0,
        ..Default::default()
    };
    let inserts = capacity + capacity / 10;
    let start = Instant::now();
    for i in 0..inserts {
        t.step = i as u32;
        buffer.push(&t)?;
    }
    let inserts_per_s = inserts as f64 / start.elapsed().as_secs_f64();
    let mut rng = StdRng::seed_from_u64(1);
    let mut b = Batch::default();
    let start = Instant::now();
    for _ in 0..batches {
        buffer.sample_into(&mut b, batch, &mut rng)?;
    }
    let batches_per_s = batches as f64 / start.elapsed().as_secs_f64();
    let mut priority_updates_per_s = 0.0;
    if prioritized {
        let td: Vec<f32> = (0..batch).map(|i| i as f32 * 0.1).collect();
        let start = Instant::now();
        for _ in 0..batches {
            buffer.sample_into(&mut b, batch, &mut rng)?;
            buffer.update_priorities(&b.indices, &td)?;
        }
        let both = start.elapsed().as_secs_f64() / batches as f64;
        priority_updates_per_s = 1.0 / (both - 1.0 / batches_per_s).max(1e-9);
    }
    Ok(Rates {
        inserts_per_s,
        batches_per_s,
        priority_updates_per_s,
        bytes: buffer.bytes(),
    })
}

/// The transition log's rate (`replay bench --log DIR`): `n` transitions of `obs_dim` and
/// `action_dim` values queued to a [`crate::logger::Logger`] in `dir` and written until every
/// one is durable (the writer thread's JSON, zstd and writes, and with `fsync` the disk's
/// syncs every `flush_every_s`); transitions per second.
pub fn log_rate(
    dir: &std::path::Path,
    obs_dim: usize,
    action_dim: usize,
    n: usize,
    fsync: bool,
    flush_every_s: f64,
) -> Result<f64, crate::log::LogError> {
    let config = crate::logger::LogConfig {
        fsync,
        flush_every_s,
        // Room for every transition: the rate is the writer's, never a dropped message.
        queue: n + 1,
        ..Default::default()
    };
    let meta = crate::log::LogMeta {
        kind: "log".into(),
        obs_mode: "bench".into(),
        algo: "bench".into(),
        obs_dim,
        action_dim,
        config: String::new(),
    };
    let stem = format!("bench-fsync-{fsync}");
    let start = Instant::now();
    let mut logger = crate::logger::Logger::start(dir, &stem, meta, &config)?;
    for i in 0..n {
        let f = |k: usize| ((i * 31 + k) as f32 * 0.001).sin();
        logger.transition(&Transition {
            obs: (0..obs_dim).map(f).collect(),
            action: (0..action_dim).map(f).collect(),
            reward: f(99),
            next_obs: (0..obs_dim).map(|k| f(k + 50)).collect(),
            actor: 0,
            episode: (i / 100) as u64,
            step: (i % 100) as u32,
            ..Default::default()
        });
    }
    let report = logger.finish()?;
    let rate = n as f64 / start.elapsed().as_secs_f64();
    for f in report.files {
        let _ = std::fs::remove_file(f);
    }
    Ok(rate)
}
