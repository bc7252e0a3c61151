//! Double-DQN (thesis §3.5.3, Table 3.4; van Hasselt et al. 2016) over the discrete actions
//! of Appendix A.
//!
//! Per update, on a batch (s, a, r, s', done): the online network picks a* = argmax_a Q(s', a),
//! the target network values it: y = r + γ(1 − done)·Q_t(s', a*); Q(s, a) regresses to y. The
//! target network is a copy of the online one, refreshed every `target_update_every` updates.
//! Exploration (ε-greedy) is the actor's job; the schedule is [`pour_common::config::ExploreConfig::epsilon`].
//!
//! This file is the equations, in libtorch operations (what runs on other devices than the
//! CPU, and the reference); `host.rs` is the same update on the host networks, the CPU's fast
//! path, and `tests.rs` holds the two to each other.
use pour_common::Batch;
use tch::nn::VarStore;
use tch::{Device, Kind, Tensor};

use super::{Agent, BatchTensors, Losses, ddqn_target, finite, to_vec, weighted_mse};
use crate::AgentConfig;
use crate::LearnerError;
use crate::adam::Adam;
use crate::nets::QNet;
use crate::target::hard_copy;

mod host;
use host::HostDdqn;

/// A Double-DQN agent.
pub struct Ddqn {
    config: AgentConfig,
    device: Device,
    online_vs: VarStore,
    online: QNet,
    target_vs: VarStore,
    target: QNet,
    opt: Adam,
    n_actions: i64,
    updates: u64,
    /// The networks as host computations, when they live on the CPU (what [`Ddqn::update`]
    /// then runs); `None` elsewhere, where the libtorch formulation runs.
    host: Option<Box<HostDdqn>>,
}

impl Ddqn {
    /// A fresh agent; initial weights come from `config.seed`, the target starts as a copy.
    pub fn new(config: AgentConfig, device: Device) -> Ddqn {
        let mut rng = pour_common::stream::seeded(config.seed);
        let layout = config.obs.layout();
        let n = config.n_actions();
        let online_vs = VarStore::new(device);
        let still = config.still_bias();
        let online = QNet::new(&online_vs.root(), layout, n, &config.net, still, &mut rng);
        let target_vs = VarStore::new(device);
        let target = QNet::new(&target_vs.root(), layout, n, &config.net, still, &mut rng);
        hard_copy(&target_vs, &online_vs);
        let opt = Adam::new(&online_vs, config.ddqn.lr);
        let mut ddqn = Ddqn {
            config,
            device,
            online_vs,
            online,
            target_vs,
            target,
            opt,
            n_actions: n as i64,
            updates: 0,
            host: None,
        };
        if device == Device::Cpu {
            let host = HostDdqn::new(&ddqn).expect("the host networks read the stores built above");
            ddqn.host = Some(Box::new(host));
        }
        ddqn
    }

    /// Counts an update; the target network becomes a copy of the online one every
    /// `target_update_every` updates.
    fn count_update(&mut self) {
        self.updates += 1;
        if self
            .updates
            .is_multiple_of(self.config.ddqn.target_update_every)
        {
            hard_copy(&self.target_vs, &self.online_vs);
        }
    }

    /// Q values of a batch of observations, `[B, n]` (tests, diagnostics).
    pub fn q_values(&self, obs: &Tensor) -> Tensor {
        tch::no_grad(|| self.online.forward(obs))
    }
}

impl Agent for Ddqn {
    fn config(&self) -> &AgentConfig {
        &self.config
    }

    fn update(&mut self, batch: &Batch) -> Result<Losses, LearnerError> {
        if self.host.is_some() {
            return self.update_host(batch);
        }
        let b = BatchTensors::new(batch, &self.config, self.device)?;
        let index = b.actions.squeeze_dim(1).round().to_kind(Kind::Int64);
        let (lo, hi) = (index.min().int64_value(&[]), index.max().int64_value(&[]));
        if lo < 0 || hi >= self.n_actions {
            return Err(LearnerError::BatchShape(format!(
                "discrete action index {} outside 0..{}",
                if lo < 0 { lo } else { hi },
                self.n_actions
            )));
        }
        let gamma = self.config.gamma;
        let y = tch::no_grad(|| {
            let online_next = self.online.forward(&b.next_obs);
            let target_next = self.target.forward(&b.next_obs);
            ddqn_target(&b.rewards, &b.terminated, &online_next, &target_next, gamma)
        });
        let q = self
            .online
            .forward(&b.obs)
            .gather(1, &index.unsqueeze(1), false)
            .squeeze_dim(1);
        let (loss, err) = weighted_mse(&q, &y, &b.weights);
        let critic = finite(&loss, "Q loss")?;
        self.opt.backward_step(&loss)?;
        self.count_update();
        Ok(Losses {
            critic,
            actor: None,
            q_mean: q.detach().mean(Kind::Float).double_value(&[]) as f32,
            td_errors: to_vec(&err),
        })
    }

    fn updates(&self) -> u64 {
        self.updates
    }

    fn policy(&self) -> &VarStore {
        &self.online_vs
    }

    fn stores(&self) -> Vec<(&'static str, &VarStore)> {
        vec![("policy", &self.online_vs), ("target", &self.target_vs)]
    }

    fn stores_mut(&mut self) -> Vec<(&'static str, &mut VarStore)> {
        vec![
            ("policy", &mut self.online_vs),
            ("target", &mut self.target_vs),
        ]
    }

    fn optimizers(&self) -> Vec<(&'static str, &Adam)> {
        vec![("policy", &self.opt)]
    }

    fn optimizers_mut(&mut self) -> Vec<(&'static str, &mut Adam)> {
        vec![("policy", &mut self.opt)]
    }

    fn set_updates(&mut self, updates: u64) {
        self.updates = updates;
    }
}

#[cfg(test)]
mod tests;
