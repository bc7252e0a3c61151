//! Double-DQN (thesis §3.5.3, Table 3.4; van Hasselt et al. 2016) over the discrete actions
//! of Appendix A.
//!
//! Per update, on a batch (s, a, r, s', done): the online network picks a* = argmax_a Q(s', a),
//! the target network values it: y = r + γ(1 − done)·Q_t(s', a*); Q(s, a) regresses to y. The
//! target network is a copy of the online one, refreshed every `target_update_every` updates.
//! Exploration (ε-greedy) is the actor's job; the schedule is [`crate::config::DdqnConfig::epsilon`].
use pour_common::Batch;
use rand::SeedableRng;
use rand::rngs::StdRng;
use tch::nn::VarStore;
use tch::{Device, Kind, Tensor};

use super::host::td_targets;
use super::{
    Agent, BatchTensors, Losses, check_batch, ddqn_target, finite, scaled_rewards, to_vec,
    weighted_mse,
};
use crate::AgentConfig;
use crate::LearnerError;
use crate::adam::Adam;
use crate::host::{HostError, HostNet, Source};
use crate::nets::QNet;
use crate::target::hard_copy;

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

/// Double-DQN's two networks on the host ([`crate::host`]), with the gradient buffers and the
/// scratch of one update.
struct HostDdqn {
    online: HostNet,
    target: HostNet,
    grads: Vec<Vec<f32>>,
    /// The online network's Q values of s', `[rows, n]`.
    next: Vec<f32>,
    /// Per row: the action taken, the TD target, the error Q − y.
    index: Vec<usize>,
    y: Vec<f32>,
    err: Vec<f32>,
    /// The loss's gradient in the Q values, `[rows, n]`.
    dq: Vec<f32>,
}

impl HostDdqn {
    fn new(d: &Ddqn) -> Result<HostDdqn, HostError> {
        let layout = d.config.obs.layout();
        let n = d.n_actions as usize;
        let names = d.opt.names();
        Ok(HostDdqn {
            online: HostNet::q_net(&Source::plain(&d.online_vs, Some(&names)), layout, n)?,
            target: HostNet::q_net(&Source::plain(&d.target_vs, None), layout, n)?,
            grads: d.opt.host_grads(),
            next: Vec::new(),
            index: Vec::new(),
            y: Vec::new(),
            err: Vec::new(),
            dq: Vec::new(),
        })
    }
}

impl Ddqn {
    /// A fresh agent; initial weights come from `config.seed`, the target starts as a copy.
    pub fn new(config: AgentConfig, device: Device) -> Ddqn {
        let mut rng = StdRng::seed_from_u64(config.seed);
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

    /// The update on the host networks ([`HostDdqn`]): the same steps as the libtorch
    /// formulation in [`Agent::update`], each written out.
    fn update_host(&mut self, batch: &Batch) -> Result<Losses, LearnerError> {
        check_batch(batch, &self.config)?;
        let (rows, n) = (batch.size, self.n_actions as usize);
        let Some(h) = self.host.as_deref_mut() else {
            unreachable!("update_host runs only with the host networks");
        };
        h.index.clear();
        for a in &batch.actions {
            let r = a.round();
            if !(r >= 0.0 && r < n as f32) {
                return Err(LearnerError::BatchShape(format!(
                    "discrete action index {r} outside 0..{n}"
                )));
            }
            h.index.push(r as usize);
        }
        let rewards = scaled_rewards(batch, &self.config);
        for buf in [&mut h.y, &mut h.err] {
            buf.resize(rows, 0.0);
        }
        h.dq.resize(rows * n, 0.0);

        // The online network picks a* = argmax Q(s', ·) (as torch.argmax does: the first of
        // equal maxima, a NaN before any number), the target network values it.
        h.next.clear();
        h.next
            .extend_from_slice(h.online.forward(&batch.next_obs, rows));
        let values = h.target.forward(&batch.next_obs, rows);
        for (i, y) in h.y.iter_mut().enumerate() {
            let row = &h.next[i * n..(i + 1) * n];
            let best = (1..n).fold(0, |b, j| {
                let better = row[j] > row[b] || (row[j].is_nan() && !row[b].is_nan());
                if better { j } else { b }
            });
            *y = values[i * n + best];
        }
        td_targets(&mut h.y, &rewards, &batch.terminated, self.config.gamma);

        // Q(s, a) regresses to y: loss mean_i w_i·(Q − y)², ∂/∂Q(s_i, a_i) = 2w(Q − y)/B.
        let q = h.online.forward(&batch.obs, rows);
        let (mut sum, mut q_sum) = (0.0f64, 0.0f64);
        for (i, (e, y)) in h.err.iter_mut().zip(&h.y).enumerate() {
            let qi = q[i * n + h.index[i]];
            *e = qi - y;
            sum += (*e * *e * batch.weights[i]) as f64;
            q_sum += qi as f64;
        }
        let critic = (sum / rows as f64) as f32;
        if !critic.is_finite() {
            return Err(LearnerError::NonFinite("Q loss"));
        }
        let scale = 2.0 / rows as f32;
        h.dq.fill(0.0);
        for (i, e) in h.err.iter().enumerate() {
            h.dq[i * n + h.index[i]] = e * batch.weights[i] * scale;
        }
        h.online.backward(&h.dq, &mut h.grads);
        self.opt.step_host(&h.grads);
        let td_errors = h.err.clone();
        self.count_update();
        Ok(Losses {
            critic,
            actor: None,
            q_mean: (q_sum / rows as f64) as f32,
            td_errors,
        })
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
mod tests {
    use super::*;
    use crate::algo::testing::assert_same_updates;
    use crate::target::soft_update_tensors;

    /// Double-DQN's update as it was before the speed-ups of issue 16: Adam and the target
    /// copy in libtorch operations.
    fn previous_update(d: &mut Ddqn, batch: &Batch) -> Losses {
        let b = BatchTensors::new(batch, &d.config, d.device).unwrap();
        let index = b.actions.squeeze_dim(1).round().to_kind(Kind::Int64);
        let gamma = d.config.gamma;
        let y = tch::no_grad(|| {
            let online_next = d.online.forward(&b.next_obs);
            let target_next = d.target.forward(&b.next_obs);
            ddqn_target(&b.rewards, &b.terminated, &online_next, &target_next, gamma)
        });
        let q = d
            .online
            .forward(&b.obs)
            .gather(1, &index.unsqueeze(1), false)
            .squeeze_dim(1);
        let (loss, err) = weighted_mse(&q, &y, &b.weights);
        let critic = finite(&loss, "Q loss").unwrap();
        d.opt.zero_grad();
        loss.backward();
        d.opt.step_tensors();
        d.updates += 1;
        if d.updates.is_multiple_of(d.config.ddqn.target_update_every) {
            soft_update_tensors(&d.target_vs, &d.online_vs, 1.0);
        }
        Losses {
            critic,
            actor: None,
            q_mean: q.detach().mean(Kind::Float).double_value(&[]) as f32,
            td_errors: to_vec(&err),
        }
    }

    /// The fused loops take the steps the previous formulation takes, within float rounding.
    #[test]
    fn the_update_is_the_previous_formulation() {
        let mut config = AgentConfig {
            algo: pour_common::Algo::Ddqn,
            batch_size: 32,
            ..AgentConfig::default()
        };
        // Six updates must copy the target too (the default copies it every 100).
        config.ddqn.target_update_every = 2;
        let mut new = Ddqn::new(config.clone(), Device::Cpu);
        let mut old = Ddqn::new(config, Device::Cpu);
        assert_same_updates(6, &mut new, &mut old, previous_update);
    }
}
