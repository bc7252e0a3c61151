//! `learner bench`: the real update code ([`crate::algo`]) timed on synthetic batches of the
//! right shapes, so the learner's throughput is measured without actors, replay or disk.
//! Batches are drawn once up front (a ring of [`RING`]) from a fixed seed: the figure is the
//! update alone, the batch decode into tensors included (as the learner loop does it).
use std::time::Instant;

use pour_common::{Algo, Batch, ObsMode, RunConfig};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use tch::Device;

use crate::{LearnerError, algo};

/// Distinct synthetic batches cycled through.
pub const RING: usize = 16;

/// What to time.
#[derive(Debug, Clone)]
pub struct BenchConfig {
    /// The algorithm.
    pub algo: Algo,
    /// The observation mode (the network's input width and κ branch).
    pub obs: ObsMode,
    /// Rows per batch (the thesis: 64).
    pub batch: usize,
    /// libtorch threads.
    pub threads: usize,
    /// Updates timed.
    pub updates: u64,
    /// Updates run first, not timed (allocator and caches warm).
    pub warmup: u64,
    /// Where the networks live.
    pub device: Device,
}

/// What a bench measured.
#[derive(Debug, Clone)]
pub struct BenchReport {
    /// Updates per second over the timed updates.
    pub updates_per_second: f64,
    /// Wall time of the timed updates, s.
    pub wall_s: f64,
    /// The last update's critic loss (finite: the update did real work).
    pub last_critic_loss: f32,
}

/// A synthetic batch: observations and rewards of plausible scale, actions within the bounds
/// (the discrete index for Double-DQN), a terminal now and then.
pub(crate) fn synthetic(config: &RunConfig, rng: &mut StdRng) -> Batch {
    let agent = &config.agent;
    let obs_dim = agent.obs.layout().dim();
    let action_dim = agent.algo.stored_action_dim(agent.obs);
    let n = agent.batch_size;
    let mut b = Batch::with_capacity(n, obs_dim, action_dim);
    b.size = n;
    let discrete = agent.obs.discrete_actions();
    for _ in 0..n {
        b.obs
            .extend((0..obs_dim).map(|_| rng.random_range(-0.3..0.3f32)));
        b.next_obs
            .extend((0..obs_dim).map(|_| rng.random_range(-0.3..0.3f32)));
        if agent.algo.discrete() {
            b.actions.push(rng.random_range(0..discrete) as f32);
        } else {
            let bound = agent.action_bound;
            b.actions
                .extend((0..action_dim).map(|_| rng.random_range(-bound..bound)));
        }
        b.rewards.push(rng.random_range(-2.0..4.0f32));
        b.terminated
            .push(if rng.random::<f32>() < 0.03 { 1.0 } else { 0.0 });
        b.weights.push(1.0);
        b.indices.push(0);
    }
    b
}

/// Runs the bench.
pub fn run(c: &BenchConfig) -> Result<BenchReport, LearnerError> {
    tch::set_num_threads(c.threads.max(1) as i32);
    let mut config = RunConfig::default();
    config.agent.algo = c.algo;
    config.agent.obs = c.obs;
    config.agent.batch_size = c.batch;
    config.validate()?;
    let mut agent = algo::build(&config.agent, c.device)?;
    let mut rng = StdRng::seed_from_u64(7);
    let batches: Vec<Batch> = (0..RING).map(|_| synthetic(&config, &mut rng)).collect();
    let mut last = 0.0;
    for i in 0..c.warmup {
        last = agent.update(&batches[i as usize % RING])?.critic;
    }
    let start = Instant::now();
    for i in 0..c.updates {
        last = agent.update(&batches[i as usize % RING])?.critic;
    }
    let wall_s = start.elapsed().as_secs_f64();
    Ok(BenchReport {
        updates_per_second: c.updates as f64 / wall_s.max(1e-9),
        wall_s,
        last_critic_loss: last,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each algorithm's real update runs on the synthetic batches and learns something
    /// finite (the figure is of real work).
    #[test]
    fn every_algorithm_updates_on_synthetic_batches() {
        for algo in [Algo::Td3, Algo::Ddpg, Algo::Ddqn] {
            let r = run(&BenchConfig {
                algo,
                obs: ObsMode::NonvisualKappa,
                batch: 16,
                threads: 1,
                updates: 10,
                warmup: 2,
                device: Device::Cpu,
            })
            .unwrap();
            assert!(
                r.last_critic_loss.is_finite() && r.last_critic_loss > 0.0,
                "{algo}: {r:?}"
            );
            assert!(r.updates_per_second > 0.0 && r.wall_s > 0.0);
        }
    }

    #[test]
    fn synthetic_batches_fit_the_agent() {
        let mut config = RunConfig::default();
        config.agent.algo = Algo::Ddqn;
        let b = synthetic(&config, &mut StdRng::seed_from_u64(1));
        let n = config.agent.obs.discrete_actions() as f32;
        assert_eq!(b.size, config.agent.batch_size);
        assert!(
            b.actions
                .iter()
                .all(|a| *a >= 0.0 && *a < n && a.fract() == 0.0)
        );
        assert_eq!(b.obs.len(), b.size * b.obs_dim);
    }
}
