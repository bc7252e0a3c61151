//! DDPG, Deep Deterministic Policy Gradient (thesis §3.5.2, Table 3.3; Lillicrap et al. 2016).
//!
//! Per update, on a batch (s, a, r, s', done): the critic regresses to
//! y = r + γ(1 − done)·Q_t(s', π_t(s')); the actor ascends Q(s, π(s)); both targets move by τ
//! (eq. 3.4). Unlike TD3: one critic, no target smoothing, the actor updates every time.
//!
//! This file is the equations, in libtorch operations (what runs on other devices than the
//! CPU, and the reference); `host.rs` is the same update on the host networks, the CPU's fast
//! path, and `tests.rs` holds the two to each other.
use pour_common::Batch;
use tch::nn::VarStore;
use tch::{Device, Kind};

use super::{Agent, BatchTensors, Losses, actor_loss, finite, td_target, to_vec, weighted_mse};
use crate::AgentConfig;
use crate::LearnerError;
use crate::adam::Adam;
use crate::nets::{ActorNet, CriticNet};
use crate::target::{hard_copy, soft_update};

mod host;
use host::HostDdpg;

/// A DDPG agent.
pub struct Ddpg {
    config: AgentConfig,
    device: Device,
    actor_vs: VarStore,
    actor: ActorNet,
    actor_target_vs: VarStore,
    actor_target: ActorNet,
    critic_vs: VarStore,
    critic: CriticNet,
    critic_target_vs: VarStore,
    critic_target: CriticNet,
    actor_opt: Adam,
    critic_opt: Adam,
    updates: u64,
    /// The networks as host computations, when they live on the CPU (what [`Ddpg::update`]
    /// then runs); `None` elsewhere, where the libtorch formulation runs.
    host: Option<Box<HostDdpg>>,
}

impl Ddpg {
    /// A fresh agent; initial weights come from `config.seed`, targets start as copies.
    pub fn new(config: AgentConfig, device: Device) -> Ddpg {
        let mut rng = pour_common::stream::seeded(config.seed);
        let layout = config.obs.layout();
        let bounds = config.bounds();
        let net = &config.net;
        let actor_vs = VarStore::new(device);
        let actor = ActorNet::new(&actor_vs.root(), layout, &bounds, net, &mut rng);
        let actor_target_vs = VarStore::new(device);
        let actor_target = ActorNet::new(&actor_target_vs.root(), layout, &bounds, net, &mut rng);
        hard_copy(&actor_target_vs, &actor_vs);
        let critic_vs = VarStore::new(device);
        let critic = CriticNet::new(&critic_vs.root(), layout, &bounds, net, &mut rng);
        let critic_target_vs = VarStore::new(device);
        let critic_target =
            CriticNet::new(&critic_target_vs.root(), layout, &bounds, net, &mut rng);
        hard_copy(&critic_target_vs, &critic_vs);
        let actor_opt = Adam::new(&actor_vs, config.ddpg.actor_lr);
        let critic_opt = Adam::new(&critic_vs, config.ddpg.critic_lr);
        let mut ddpg = Ddpg {
            config,
            device,
            actor_vs,
            actor,
            actor_target_vs,
            actor_target,
            critic_vs,
            critic,
            critic_target_vs,
            critic_target,
            actor_opt,
            critic_opt,
            updates: 0,
            host: None,
        };
        if device == Device::Cpu {
            let host = HostDdpg::new(&ddpg).expect("the host networks read the stores built above");
            ddpg.host = Some(Box::new(host));
        }
        ddpg
    }

    /// Ends an update: both targets move by τ toward their networks (eq. 3.4), and the update
    /// is counted.
    fn move_targets(&mut self) {
        let tau = self.config.ddpg.tau;
        soft_update(&self.actor_target_vs, &self.actor_vs, tau);
        soft_update(&self.critic_target_vs, &self.critic_vs, tau);
        self.updates += 1;
    }
}

impl Agent for Ddpg {
    fn config(&self) -> &AgentConfig {
        &self.config
    }

    fn update(&mut self, batch: &Batch) -> Result<Losses, LearnerError> {
        if self.host.is_some() {
            return self.update_host(batch);
        }
        let b = BatchTensors::new(batch, &self.config, self.device)?;
        let gamma = self.config.gamma;
        let target = tch::no_grad(|| {
            let a2 = self.actor_target.forward(&b.next_obs);
            let q = self.critic_target.forward(&b.next_obs, &a2);
            td_target(&b.rewards, &b.terminated, &q, gamma)
        });
        let q = self.critic.forward(&b.obs, &b.actions);
        let (critic_loss, err) = weighted_mse(&q, &target, &b.weights);
        let critic = finite(&critic_loss, "critic loss")?;
        self.critic_opt.backward_step(&critic_loss)?;

        // The actor's backward computes no gradient of the critic's weights: the optimiser
        // asks autograd for the actor's parameters' gradients only (`Adam::backward_step`).
        let a = self.actor.forward(&b.obs);
        let q_pi = self.critic.forward(&b.obs, &a);
        let inv: Vec<f32> = self.config.bounds().iter().map(|b| 1.0 / b).collect();
        let actor_loss = actor_loss(&q_pi, &a, &inv, self.config.action_l2);
        let actor = finite(&actor_loss, "actor loss")?;
        self.actor_opt.backward_step(&actor_loss)?;
        self.move_targets();
        Ok(Losses {
            critic,
            actor: Some(actor),
            q_mean: q.detach().mean(Kind::Float).double_value(&[]) as f32,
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

    fn optimizers(&self) -> Vec<(&'static str, &Adam)> {
        vec![("actor", &self.actor_opt), ("critic", &self.critic_opt)]
    }

    fn optimizers_mut(&mut self) -> Vec<(&'static str, &mut Adam)> {
        vec![
            ("actor", &mut self.actor_opt),
            ("critic", &mut self.critic_opt),
        ]
    }

    fn set_updates(&mut self, updates: u64) {
        self.updates = updates;
    }
}

#[cfg(test)]
mod tests;
