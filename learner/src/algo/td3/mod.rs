//! TD3, Twin Delayed DDPG (thesis §3.5.1, eqs. 3.1–3.4, Table 3.2; Fujimoto et al. 2018).
//!
//! Per update, on a batch (s, a, r, s', done):
//! 1. target policy smoothing: a' = clip(π_t(s') + clip(ε, ±c), ±bound), ε ~ N(0, σ²);
//! 2. twin target: y = r + γ(1 − done)·min(Q1_t(s', a'), Q2_t(s', a'))  (eq. 3.1);
//! 3. both critics regress to y;
//! 4. every `policy_delay` updates: the actor ascends Q1(s, π(s)), and every target network
//!    moves by τ toward its online network (eq. 3.4).
//!
//! This file is the equations, in libtorch operations (what runs on other devices than the
//! CPU, and the reference); `host.rs` is the same update on the host networks, the CPU's fast
//! path, and `tests.rs` holds the two to each other.
use pour_common::Batch;
use pour_common::stream::Stream;
use tch::nn::VarStore;
use tch::{Device, Tensor};

use super::{Agent, BatchTensors, Losses, actor_loss, finite, td3_target, to_vec, weighted_mse};
use crate::AgentConfig;
use crate::LearnerError;
use crate::adam::Adam;
use crate::nets::{ActorNet, CriticNet};
use crate::target::{hard_copy, normals, soft_update};
use crate::twin::{TwinCritic, first_mean};

mod host;
use host::HostTd3;

/// A TD3 agent: actor, twin critics, their targets and optimisers.
pub struct Td3 {
    config: AgentConfig,
    device: Device,
    actor_vs: VarStore,
    actor: ActorNet,
    actor_target_vs: VarStore,
    actor_target: ActorNet,
    /// The critics as checkpointed (`q1.…`, `q2.…`): `twin` writes into them before a save and
    /// reads them after a load. Not trained themselves.
    critic_vs: VarStore,
    critic_target_vs: VarStore,
    /// Both critics as one batched network (what the critic step trains).
    twin: TwinCritic,
    twin_target: TwinCritic,
    actor_opt: Adam,
    critic_opt: Adam,
    bounds: Tensor,
    neg_bounds: Tensor,
    rng: Stream,
    updates: u64,
    inv_bounds: Vec<f32>,
    /// The networks as host computations, when they live on the CPU (what [`Td3::update`]
    /// then runs); `None` elsewhere, where the libtorch formulation runs.
    host: Option<Box<HostTd3>>,
}

impl Td3 {
    /// A fresh agent; every initial weight and noise draw comes from `config.seed`. Each network
    /// gets its own initial weights (thesis: "each network has different initial weights");
    /// targets start as copies.
    pub fn new(config: AgentConfig, device: Device) -> Td3 {
        let mut rng = pour_common::stream::seeded(config.seed);
        let layout = config.obs.layout();
        let bounds = config.bounds();
        let net = &config.net;
        let actor_vs = VarStore::new(device);
        let actor = ActorNet::new(&actor_vs.root(), layout, &bounds, net, &mut rng);
        let actor_target_vs = VarStore::new(device);
        let actor_target = ActorNet::new(&actor_target_vs.root(), layout, &bounds, net, &mut rng);
        hard_copy(&actor_target_vs, &actor_vs);
        // The critics are drawn one by one into their stores (`q1.…`, `q2.…`, the checkpoint's
        // names), then stacked into the twin that trains; the one-by-one modules are not kept.
        let critic_vs = VarStore::new(device);
        let critic_target_vs = VarStore::new(device);
        for vs in [&critic_vs, &critic_target_vs] {
            for name in ["q1", "q2"] {
                CriticNet::new(&(vs.root() / name), layout, &bounds, net, &mut rng);
            }
        }
        hard_copy(&critic_target_vs, &critic_vs);
        let stack = |vs: &VarStore| {
            TwinCritic::stack(vs, layout, &bounds, net.critic_kappa)
                .expect("two critics built just above stack")
        };
        let (twin, twin_target) = (stack(&critic_vs), stack(&critic_target_vs));
        let actor_opt = Adam::new(&actor_vs, config.td3.actor_lr);
        let critic_opt = Adam::new(twin.store(), config.td3.critic_lr);
        let mut td3 = Td3 {
            inv_bounds: bounds.iter().map(|b| 1.0 / b).collect(),
            bounds: Tensor::from_slice(&bounds).to_device(device),
            neg_bounds: -Tensor::from_slice(&bounds).to_device(device),
            config,
            device,
            actor_vs,
            actor,
            actor_target_vs,
            actor_target,
            critic_vs,
            critic_target_vs,
            twin,
            twin_target,
            actor_opt,
            critic_opt,
            rng,
            updates: 0,
            host: None,
        };
        if device == Device::Cpu {
            let host = HostTd3::new(&td3).expect("the host networks read the stores built above");
            td3.host = Some(Box::new(host));
        }
        td3
    }

    /// The actor's actions for a batch of observations (tests, diagnostics).
    pub fn act(&self, obs: &Tensor) -> Tensor {
        tch::no_grad(|| self.actor.forward(obs))
    }

    /// The clipped smoothing noise for `shape`, from the agent's generator.
    fn smoothing_noise(&mut self, rows: i64, cols: i64) -> Tensor {
        let noise = self.smoothing_noise_values((rows * cols) as usize);
        Tensor::from_slice(&noise)
            .view([rows, cols])
            .to_device(self.device)
    }

    /// `n` values of the clipped smoothing noise, scaled and clipped on the host (the f32
    /// operations libtorch did).
    fn smoothing_noise_values(&mut self, n: usize) -> Vec<f32> {
        let c = &self.config.td3;
        let (sigma, clip) = (c.target_noise, c.target_noise_clip);
        normals(&mut self.rng, n)
            .into_iter()
            .map(|z| (z * sigma).clamp(-clip, clip))
            .collect()
    }

    /// Every target network moves by τ toward its online network (eq. 3.4).
    fn move_targets(&self) {
        let tau = self.config.td3.tau;
        soft_update(&self.actor_target_vs, &self.actor_vs, tau);
        soft_update(self.twin_target.store(), self.twin.store(), tau);
    }
}

impl Agent for Td3 {
    fn config(&self) -> &AgentConfig {
        &self.config
    }

    fn update(&mut self, batch: &Batch) -> Result<Losses, LearnerError> {
        if self.host.is_some() {
            return self.update_host(batch);
        }
        let b = BatchTensors::new(batch, &self.config, self.device)?;
        let size = b.actions.size();
        let noise = self.smoothing_noise(size[0], size[1]);
        let gamma = self.config.gamma;
        let target = tch::no_grad(|| {
            let a2 = self.actor_target.forward(&b.next_obs) + noise;
            let a2 = a2.clamp_tensor(Some(&self.neg_bounds), Some(&self.bounds));
            let q = self.twin_target.forward(&b.next_obs, &a2);
            td3_target(&b.rewards, &b.terminated, &q.get(0), &q.get(1), gamma)
        });
        let q = self.twin.forward(&b.obs, &b.actions);
        // Both critics' losses at once: mean over `[2, B]` of w·(Q − y)², twice, is the sum
        // of the two batch means.
        let (loss, err) = weighted_mse(&q, &target, &b.weights);
        let critic_loss = loss * 2.0;
        let err = err.get(0);
        let critic = finite(&critic_loss, "critic loss")?;
        self.critic_opt.backward_step(&critic_loss)?;
        self.updates += 1;

        let mut actor = None;
        if self.updates.is_multiple_of(self.config.td3.policy_delay) {
            // Q1 alone, from the twin's first half. The actor's optimiser asks autograd for
            // the actor's gradients only, so the critic's weight gradients (half its backward
            // work) are not computed.
            let a = self.actor.forward(&b.obs);
            let q = self.twin.forward_first(&b.obs, &a);
            let actor_loss = actor_loss(&q, &a, &self.inv_bounds, self.config.action_l2);
            actor = Some(finite(&actor_loss, "actor loss")?);
            self.actor_opt.backward_step(&actor_loss)?;
            self.move_targets();
        }
        Ok(Losses {
            critic,
            actor,
            q_mean: first_mean(&q),
            td_errors: to_vec(&err),
        })
    }

    fn updates(&self) -> u64 {
        self.updates
    }

    fn policy(&self) -> &VarStore {
        &self.actor_vs
    }

    fn stores(&self) -> Vec<(&'static str, &VarStore)> {
        let sync = |twin: &TwinCritic, critics| {
            twin.write_to(critics)
                .expect("the twin was stacked from these critics");
        };
        sync(&self.twin, &self.critic_vs);
        sync(&self.twin_target, &self.critic_target_vs);
        vec![
            ("policy", &self.actor_vs),
            ("actor_target", &self.actor_target_vs),
            ("critics", &self.critic_vs),
            ("critic_targets", &self.critic_target_vs),
        ]
    }

    fn stores_mut(&mut self) -> Vec<(&'static str, &mut VarStore)> {
        vec![
            ("policy", &mut self.actor_vs),
            ("actor_target", &mut self.actor_target_vs),
            ("critics", &mut self.critic_vs),
            ("critic_targets", &mut self.critic_target_vs),
        ]
    }

    fn stores_loaded(&mut self) {
        let sync = |twin: &TwinCritic, critics| {
            twin.read_from(critics)
                .expect("the twin was stacked from these critics");
        };
        sync(&self.twin, &self.critic_vs);
        sync(&self.twin_target, &self.critic_target_vs);
    }

    fn optimizers(&self) -> Vec<(&'static str, &Adam)> {
        // "twin_critics": the critics' moments are stacked like their weights (a checkpoint
        // from before the stacking has `critic.adam.safetensors` instead, and resumes with
        // fresh critic moments, as one from before saved optimisers does).
        vec![
            ("actor", &self.actor_opt),
            ("twin_critics", &self.critic_opt),
        ]
    }

    fn optimizers_mut(&mut self) -> Vec<(&'static str, &mut Adam)> {
        vec![
            ("actor", &mut self.actor_opt),
            ("twin_critics", &mut self.critic_opt),
        ]
    }

    fn set_updates(&mut self, updates: u64) {
        self.updates = updates;
    }

    fn stream_position(&self) -> Option<u128> {
        Some(pour_common::stream::position(&self.rng))
    }

    fn set_stream_position(&mut self, position: u128) {
        self.rng.set_word_pos(position);
    }
}

#[cfg(test)]
mod tests;
