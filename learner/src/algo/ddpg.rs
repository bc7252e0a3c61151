//! DDPG, Deep Deterministic Policy Gradient (thesis §3.5.2, Table 3.3; Lillicrap et al. 2016).
//!
//! Per update, on a batch (s, a, r, s', done): the critic regresses to
//! y = r + γ(1 − done)·Q_t(s', π_t(s')); the actor ascends Q(s, π(s)); both targets move by τ
//! (eq. 3.4). Unlike TD3: one critic, no target smoothing, the actor updates every time.
use pour_common::Batch;
use rand::SeedableRng;
use rand::rngs::StdRng;
use tch::nn::VarStore;
use tch::{Device, Kind};

use super::host::{Scratch, ascend, regress, td_targets};
use super::{
    Agent, BatchTensors, Losses, actor_loss, check_batch, finite, scaled_rewards, td_target,
    to_vec, weighted_mse,
};
use crate::AgentConfig;
use crate::LearnerError;
use crate::adam::Adam;
use crate::host::{HostCritic, HostError, HostNet, Source};
use crate::nets::{ActorNet, CriticNet};
use crate::target::{hard_copy, soft_update};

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

/// DDPG's four networks on the host ([`crate::host`]), with the gradient buffers and the
/// scratch of one update.
struct HostDdpg {
    actor: HostNet,
    actor_target: HostNet,
    critic: HostCritic,
    critic_target: HostCritic,
    actor_grads: Vec<Vec<f32>>,
    critic_grads: Vec<Vec<f32>>,
    inv_bounds: Vec<f32>,
    scratch: Scratch,
}

impl HostDdpg {
    fn new(d: &Ddpg) -> Result<HostDdpg, HostError> {
        let layout = d.config.obs.layout();
        let bounds = d.config.bounds();
        let kappa = d.config.net.critic_kappa;
        let (actor_names, critic_names) = (d.actor_opt.names(), d.critic_opt.names());
        let actor = |vs, names| HostNet::actor(&Source::plain(vs, names), layout, &bounds);
        let critic = |vs, names| HostCritic::new(&Source::plain(vs, names), layout, &bounds, kappa);
        Ok(HostDdpg {
            actor: actor(&d.actor_vs, Some(&actor_names))?,
            actor_target: actor(&d.actor_target_vs, None)?,
            critic: critic(&d.critic_vs, Some(&critic_names))?,
            critic_target: critic(&d.critic_target_vs, None)?,
            actor_grads: d.actor_opt.host_grads(),
            critic_grads: d.critic_opt.host_grads(),
            inv_bounds: bounds.iter().map(|b| 1.0 / b).collect(),
            scratch: Scratch::default(),
        })
    }
}

impl Ddpg {
    /// A fresh agent; initial weights come from `config.seed`, targets start as copies.
    pub fn new(config: AgentConfig, device: Device) -> Ddpg {
        let mut rng = StdRng::seed_from_u64(config.seed);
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

    /// The update on the host networks ([`HostDdpg`]): the same steps as the libtorch
    /// formulation in [`Agent::update`], each written out.
    fn update_host(&mut self, batch: &Batch) -> Result<Losses, LearnerError> {
        check_batch(batch, &self.config)?;
        let rows = batch.size;
        let rewards = scaled_rewards(batch, &self.config);
        let Some(h) = self.host.as_deref_mut() else {
            unreachable!("update_host runs only with the host networks");
        };
        let s = &mut h.scratch;
        s.resize(rows, h.inv_bounds.len());
        s.a.copy_from_slice(h.actor_target.forward(&batch.next_obs, rows));
        s.y.copy_from_slice(h.critic_target.forward(&batch.next_obs, &s.a, rows));
        td_targets(&mut s.y, &rewards, &batch.terminated, self.config.gamma);
        let (critic, q_mean) = regress(
            std::slice::from_mut(&mut h.critic),
            batch,
            s,
            &mut h.critic_grads,
            &mut self.critic_opt,
        )?;
        let actor = ascend(
            &mut h.actor,
            &mut h.critic,
            batch,
            &h.inv_bounds,
            self.config.action_l2,
            s,
            &mut h.actor_grads,
            &mut self.actor_opt,
        )?;
        let td_errors = s.err.clone();
        self.move_targets();
        Ok(Losses {
            critic,
            actor: Some(actor),
            q_mean,
            td_errors,
        })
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
mod tests {
    use super::*;
    use crate::algo::testing::assert_same_updates;
    use crate::target::soft_update_tensors;

    /// DDPG's update as it was before the speed-ups of issue 16: Adam and the soft update in
    /// libtorch operations, the actor's backward through the critic's weights.
    fn previous_update(d: &mut Ddpg, batch: &Batch) -> Losses {
        let b = BatchTensors::new(batch, &d.config, d.device).unwrap();
        let gamma = d.config.gamma;
        let target = tch::no_grad(|| {
            let a2 = d.actor_target.forward(&b.next_obs);
            let q = d.critic_target.forward(&b.next_obs, &a2);
            td_target(&b.rewards, &b.terminated, &q, gamma)
        });
        let q = d.critic.forward(&b.obs, &b.actions);
        let (critic_loss, err) = weighted_mse(&q, &target, &b.weights);
        let critic = finite(&critic_loss, "critic loss").unwrap();
        d.critic_opt.zero_grad();
        critic_loss.backward();
        d.critic_opt.step_tensors();
        let a = d.actor.forward(&b.obs);
        let q_pi = d.critic.forward(&b.obs, &a);
        let inv: Vec<f32> = d.config.bounds().iter().map(|b| 1.0 / b).collect();
        let loss = actor_loss(&q_pi, &a, &inv, d.config.action_l2);
        let actor = finite(&loss, "actor loss").unwrap();
        d.actor_opt.zero_grad();
        loss.backward();
        d.actor_opt.step_tensors();
        let tau = d.config.ddpg.tau;
        soft_update_tensors(&d.actor_target_vs, &d.actor_vs, tau);
        soft_update_tensors(&d.critic_target_vs, &d.critic_vs, tau);
        d.updates += 1;
        Losses {
            critic,
            actor: Some(actor),
            q_mean: q.detach().mean(Kind::Float).double_value(&[]) as f32,
            td_errors: to_vec(&err),
        }
    }

    /// The fused loops and the frozen critic take the steps the previous formulation takes,
    /// within float rounding.
    #[test]
    fn the_update_is_the_previous_formulation() {
        let config = AgentConfig {
            algo: pour_common::Algo::Ddpg,
            batch_size: 32,
            ..AgentConfig::default()
        };
        let mut new = Ddpg::new(config.clone(), Device::Cpu);
        let mut old = Ddpg::new(config, Device::Cpu);
        assert_same_updates(6, &mut new, &mut old, previous_update);
    }
}
