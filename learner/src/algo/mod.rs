//! The three algorithms behind one small interface, [`Agent`]: take a batch, update, hand out
//! the policy's weights. One file each: [`td3`], [`ddpg`], [`ddqn`]. The TD targets are free
//! functions here so they can be tested on hand-made batches.
use pour_common::{Algo, Batch};
use tch::nn::VarStore;
use tch::{Device, Tensor};

use crate::AgentConfig;
use crate::LearnerError;

pub mod ddpg;
pub mod ddqn;
mod host_steps;
pub mod td3;

/// What one update measured.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Losses {
    /// Critic (or Q) loss: mean squared TD error (summed over TD3's twin critics).
    pub critic: f32,
    /// Actor loss −Q(s, π(s)) when the actor was updated this time.
    pub actor: Option<f32>,
    /// Mean Q of the batch's (s, a).
    pub q_mean: f32,
    /// Per-row TD error of the (first) critic, for prioritized replay.
    pub td_errors: Vec<f32>,
}

/// A learning agent.
pub trait Agent: Send {
    /// Its config.
    fn config(&self) -> &AgentConfig;
    /// One gradient update on `batch`.
    fn update(&mut self, batch: &Batch) -> Result<Losses, LearnerError>;
    /// Updates done so far.
    fn updates(&self) -> u64;
    /// The policy network's store (actor for TD3/DDPG, online Q network for Double-DQN): what
    /// actors run.
    fn policy(&self) -> &VarStore;
    /// Every store to checkpoint, by file stem (policy first).
    fn stores(&self) -> Vec<(&'static str, &VarStore)>;
    /// The same, mutably, for loading a checkpoint.
    fn stores_mut(&mut self) -> Vec<(&'static str, &mut VarStore)>;
    /// Called once `stores_mut()`'s stores are loaded: an agent that computes with another
    /// form of its weights (TD3's twin critics) takes them from the stores here.
    fn stores_loaded(&mut self) {}
    /// Every optimiser, by name (its state is checkpointed beside the stores).
    fn optimizers(&self) -> Vec<(&'static str, &crate::adam::Adam)>;
    /// The same, mutably, for loading a checkpoint.
    fn optimizers_mut(&mut self) -> Vec<(&'static str, &mut crate::adam::Adam)>;
    /// Sets the update counter (when resuming).
    fn set_updates(&mut self, updates: u64);
    /// Where the agent's own random stream stands (TD3's target policy noise), for the
    /// checkpoint; `None` for agents that draw nothing once built.
    fn stream_position(&self) -> Option<u128> {
        None
    }
    /// Puts the agent's random stream back at `position` (when resuming).
    fn set_stream_position(&mut self, _position: u128) {}
}

/// Builds the agent `config.algo` describes.
pub fn build(config: &AgentConfig, device: Device) -> Result<Box<dyn Agent>, LearnerError> {
    config.validate()?;
    Ok(match config.algo {
        Algo::Td3 => Box::new(td3::Td3::new(config.clone(), device)),
        Algo::Ddpg => Box::new(ddpg::Ddpg::new(config.clone(), device)),
        Algo::Ddqn => Box::new(ddqn::Ddqn::new(config.clone(), device)),
    })
}

/// A batch as tensors: obs `[B, D]`, actions `[B, A]`, rewards `[B]`, next obs `[B, D]`,
/// terminated `[B]` (1 = bootstrap cut), importance weights `[B]`.
pub struct BatchTensors {
    /// Observations.
    pub obs: Tensor,
    /// Actions (physical units, or the discrete index as f32).
    pub actions: Tensor,
    /// Rewards.
    pub rewards: Tensor,
    /// Next observations.
    pub next_obs: Tensor,
    /// 1.0 where terminated.
    pub terminated: Tensor,
    /// Importance-sampling weights.
    pub weights: Tensor,
}

impl BatchTensors {
    /// Checks `batch` against the agent's layout and makes tensors on `device`.
    pub fn new(batch: &Batch, config: &AgentConfig, device: Device) -> Result<Self, LearnerError> {
        check_batch(batch, config)?;
        let (b, d) = (batch.size, config.obs.layout().dim());
        let a = config.algo.stored_action_dim(config.obs);
        let t = |v: &[f32], shape: &[i64]| Tensor::from_slice(v).view(shape).to_device(device);
        let (bi, di, ai) = (b as i64, d as i64, a as i64);
        let rewards = scaled_rewards(batch, config);
        Ok(BatchTensors {
            obs: t(&batch.obs, &[bi, di]),
            actions: t(&batch.actions, &[bi, ai]),
            rewards: t(&rewards, &[bi]),
            next_obs: t(&batch.next_obs, &[bi, di]),
            terminated: t(&batch.terminated, &[bi]),
            weights: t(&batch.weights, &[bi]),
        })
    }
}

/// An error unless `batch` has rows and fits the agent's observation and action sizes.
pub(crate) fn check_batch(batch: &Batch, config: &AgentConfig) -> Result<(), LearnerError> {
    let (b, d) = (batch.size, config.obs.layout().dim());
    let a = config.algo.stored_action_dim(config.obs);
    let ok = batch.obs_dim == d
        && batch.action_dim == a
        && batch.obs.len() == b * d
        && batch.next_obs.len() == b * d
        && batch.actions.len() == b * a
        && batch.rewards.len() == b
        && batch.terminated.len() == b
        && batch.weights.len() == b;
    if b == 0 || !ok {
        return Err(LearnerError::BatchShape(format!(
            "{b} rows of obs {} / action {}; the agent needs obs {d} / action {a}",
            batch.obs_dim, batch.action_dim
        )));
    }
    Ok(())
}

/// The batch's rewards times `agent.reward_scale`, scaled on the host: the f32 product
/// libtorch computed, one operation fewer.
pub(crate) fn scaled_rewards(batch: &Batch, config: &AgentConfig) -> Vec<f32> {
    let scale = config.reward_scale;
    batch.rewards.iter().map(|r| r * scale).collect()
}

/// The actor's loss of TD3 and DDPG: −mean Q(s, π(s)), plus `l2`·mean((π(s)/bound)²) when
/// `agent.action_l2` is set (HER's actor regulariser, Andrychowicz et al. 2017): actions the
/// critic does not ask for decay toward zero instead of saturating the tanh at the plane's
/// edges.
pub fn actor_loss(q: &Tensor, action: &Tensor, inv_bounds: &[f32], l2: f64) -> Tensor {
    let loss = -q.mean(tch::Kind::Float);
    if l2 == 0.0 {
        return loss;
    }
    let inv = Tensor::from_slice(inv_bounds).to_device(action.device());
    loss + (action * inv).square().mean(tch::Kind::Float) * l2
}

/// One-step TD target y = r + γ(1 − done)·q_next. Terminal transitions cut the bootstrap;
/// truncated ones (timeouts) are not marked done and keep it.
pub fn td_target(rewards: &Tensor, terminated: &Tensor, q_next: &Tensor, gamma: f64) -> Tensor {
    rewards + (1.0 - terminated) * q_next * gamma
}

/// TD3's target (thesis eq. 3.1): the smaller of the twin target critics.
pub fn td3_target(
    rewards: &Tensor,
    terminated: &Tensor,
    q1: &Tensor,
    q2: &Tensor,
    gamma: f64,
) -> Tensor {
    td_target(rewards, terminated, &q1.minimum(q2), gamma)
}

/// Double-DQN's target: the online network picks the next action, the target network values
/// it. `q_online_next` and `q_target_next` are `[B, n]`.
pub fn ddqn_target(
    rewards: &Tensor,
    terminated: &Tensor,
    q_online_next: &Tensor,
    q_target_next: &Tensor,
    gamma: f64,
) -> Tensor {
    let best = q_online_next.argmax(1, true);
    let value = q_target_next.gather(1, &best, false).squeeze_dim(1);
    td_target(rewards, terminated, &value, gamma)
}

/// Importance-weighted mean of squared errors; returns the loss and the detached errors.
pub(crate) fn weighted_mse(q: &Tensor, target: &Tensor, weights: &Tensor) -> (Tensor, Tensor) {
    let err = q - target;
    let loss = (&err * &err * weights).mean(tch::Kind::Float);
    (loss, err.detach())
}

pub(crate) use pour_agent::params::to_vec;

/// A scalar tensor's value; NaN or infinity is an error (a diverged update must not go on
/// silently).
pub(crate) fn finite(t: &Tensor, what: &'static str) -> Result<f32, LearnerError> {
    let v = t.double_value(&[]) as f32;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(LearnerError::NonFinite(what))
    }
}

/// What the tests comparing an update with its previous formulation share.
#[cfg(test)]
pub(crate) mod testing {
    use super::*;
    use rand::SeedableRng;

    /// `n` batches of the bench's kind for `config`.
    pub(crate) fn batches(config: &AgentConfig, n: usize) -> Vec<Batch> {
        let run = pour_common::RunConfig {
            agent: config.clone(),
            ..Default::default()
        };
        let mut rng = rand::rngs::StdRng::seed_from_u64(21);
        (0..n)
            .map(|_| crate::bench::synthetic(&run, &mut rng))
            .collect()
    }

    /// Every store's weights, by name.
    fn weights(agent: &dyn Agent) -> Vec<(String, Vec<f32>)> {
        agent
            .stores()
            .into_iter()
            .map(|(name, vs)| (name.to_owned(), pour_agent::params::flatten(vs)))
            .collect()
    }

    /// Runs `updates` updates of `new` (the agent's update) and of `reference` (the previous
    /// formulation) on the same batches, from agents built alike, and checks that every
    /// weight of every store and every loss agree: each weight within 2 % of how far the
    /// updates moved that store's weights at most (one flipped Adam step of a near-zero
    /// gradient is ±lr, so rounding may do that much to a single weight, and no more).
    pub(crate) fn assert_same_updates<A: Agent>(
        updates: usize,
        new: &mut A,
        old: &mut A,
        mut old_update: impl FnMut(&mut A, &Batch) -> Losses,
    ) {
        let config = new.config().clone();
        let start = weights(new);
        assert_eq!(start, weights(old), "the two agents start alike");
        for (i, b) in batches(&config, updates).iter().enumerate() {
            let (x, y) = (new.update(b).unwrap(), old_update(old, b));
            let close = |a: f32, b: f32| (a - b).abs() <= 1e-4 * a.abs().max(b.abs()).max(1e-6);
            assert!(
                close(x.critic, y.critic),
                "update {i}: critic loss {x:?} vs {y:?}"
            );
            assert!(
                close(x.q_mean, y.q_mean),
                "update {i}: mean Q {x:?} vs {y:?}"
            );
            assert_eq!(
                x.actor.is_some(),
                y.actor.is_some(),
                "update {i}: actor step"
            );
            if let (Some(a), Some(b)) = (x.actor, y.actor) {
                assert!(close(a, b), "update {i}: actor loss {a} vs {b}");
            }
            assert_eq!(x.td_errors.len(), y.td_errors.len());
        }
        let (after_new, after_ref) = (weights(new), weights(old));
        for (((name, a), (_, b)), (_, s)) in after_new.iter().zip(&after_ref).zip(&start) {
            let moved = a
                .iter()
                .zip(s)
                .map(|(a, s)| (a - s).abs())
                .fold(0.0, f32::max);
            let gap = a
                .iter()
                .zip(b)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f32::max);
            assert!(moved > 0.0, "{name}: the updates did not move it");
            assert!(
                gap <= 0.02 * moved,
                "{name}: differs by {gap}, moved {moved}"
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t(v: &[f32]) -> Tensor {
        Tensor::from_slice(v)
    }

    #[test]
    fn the_action_regulariser_adds_the_mean_squared_normalised_action() {
        let q = t(&[1.0, 3.0]);
        let a = t(&[0.1, -0.05, 0.0, 0.1]).view([2, 2]);
        let plain = actor_loss(&q, &a, &[10.0, 20.0], 0.0).double_value(&[]);
        assert_eq!(plain, -2.0);
        // (a/bound)² = 1, 1, 0, 4 → mean 1.5; × 0.1.
        let reg = actor_loss(&q, &a, &[10.0, 20.0], 0.1).double_value(&[]);
        assert!((reg - (-2.0 + 0.15)).abs() < 1e-6, "{reg}");
    }

    #[test]
    fn terminal_rows_cut_the_bootstrap() {
        let y = td_target(&t(&[1.0, 1.0]), &t(&[0.0, 1.0]), &t(&[10.0, 10.0]), 0.99);
        assert_eq!(to_vec(&y), [1.0 + 9.9, 1.0]);
    }

    #[test]
    fn td3_uses_the_smaller_twin() {
        let y = td3_target(
            &t(&[0.0, -1.0, 2.0]),
            &t(&[0.0, 0.0, 1.0]),
            &t(&[5.0, -3.0, 100.0]),
            &t(&[4.0, -2.0, -100.0]),
            0.5,
        );
        assert_eq!(to_vec(&y), [2.0, -2.5, 2.0]);
    }

    #[test]
    fn double_q_picks_with_online_and_values_with_target() {
        // Online prefers action 2 in row 0 and action 0 in row 1; the target network's own
        // argmax differs, and must not be used.
        let online = t(&[0.0, 1.0, 3.0, 9.0, 1.0, 2.0]).view([2, 3]);
        let target = t(&[7.0, 8.0, 0.5, -1.0, 6.0, 5.0]).view([2, 3]);
        let y = ddqn_target(&t(&[1.0, 1.0]), &t(&[0.0, 0.0]), &online, &target, 1.0);
        assert_eq!(to_vec(&y), [1.5, 0.0]);
        let done = ddqn_target(&t(&[1.0, 1.0]), &t(&[1.0, 0.0]), &online, &target, 1.0);
        assert_eq!(to_vec(&done), [1.0, 0.0]);
    }
}
