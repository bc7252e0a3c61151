//! TD3, Twin Delayed DDPG (thesis §3.5.1, eqs. 3.1–3.4, Table 3.2; Fujimoto et al. 2018).
//!
//! Per update, on a batch (s, a, r, s', done):
//! 1. target policy smoothing: a' = clip(π_t(s') + clip(ε, ±c), ±bound), ε ~ N(0, σ²);
//! 2. twin target: y = r + γ(1 − done)·min(Q1_t(s', a'), Q2_t(s', a'))  (eq. 3.1);
//! 3. both critics regress to y;
//! 4. every `policy_delay` updates: the actor ascends Q1(s, π(s)), and every target network
//!    moves by τ toward its online network (eq. 3.4).
use pour_common::Batch;
use rand::SeedableRng;
use rand::rngs::StdRng;
use tch::nn::VarStore;
use tch::{Device, Tensor};

use super::host::{Scratch, ascend, regress, td_targets};
use super::{
    Agent, BatchTensors, Losses, actor_loss, check_batch, finite, scaled_rewards, td3_target,
    to_vec, weighted_mse,
};
use crate::AgentConfig;
use crate::LearnerError;
use crate::adam::Adam;
use crate::host::{HostCritic, HostError, HostNet, Source};
use crate::nets::{ActorNet, CriticNet};
use crate::target::{hard_copy, normals, soft_update};
use crate::twin::{TwinCritic, first_mean};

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
    /// The critics one by one (the tests' reference update reads them).
    #[cfg_attr(not(test), allow(dead_code))]
    critics: [CriticNet; 2],
    critic_target_vs: VarStore,
    /// The target critics one by one (the tests' reference update reads them).
    #[cfg_attr(not(test), allow(dead_code))]
    critic_targets: [CriticNet; 2],
    /// Both critics as one batched network (what the critic step trains).
    twin: TwinCritic,
    twin_target: TwinCritic,
    actor_opt: Adam,
    critic_opt: Adam,
    bounds: Tensor,
    neg_bounds: Tensor,
    rng: StdRng,
    updates: u64,
    inv_bounds: Vec<f32>,
    /// The networks as host computations, when they live on the CPU (what [`Td3::update`]
    /// then runs); `None` elsewhere, where the libtorch formulation runs.
    host: Option<Box<HostTd3>>,
}

/// TD3's four networks on the host ([`crate::host`]), with the gradient buffers and the
/// scratch of one update, kept from one update to the next.
struct HostTd3 {
    actor: HostNet,
    actor_target: HostNet,
    critics: [HostCritic; 2],
    targets: [HostCritic; 2],
    actor_grads: Vec<Vec<f32>>,
    critic_grads: Vec<Vec<f32>>,
    bounds: Vec<f32>,
    scratch: Scratch,
}

impl HostTd3 {
    fn new(t: &Td3) -> Result<HostTd3, HostError> {
        let layout = t.config.obs.layout();
        let bounds = t.config.bounds();
        let kappa = t.config.net.critic_kappa;
        let (actor_names, critic_names) = (t.actor_opt.names(), t.critic_opt.names());
        let actor = |vs, names| HostNet::actor(&Source::plain(vs, names), layout, &bounds);
        let critic =
            |vs, k, names| HostCritic::new(&Source::twin(vs, k, names), layout, &bounds, kappa);
        let (twin, twin_target) = (t.twin.store(), t.twin_target.store());
        Ok(HostTd3 {
            actor: actor(&t.actor_vs, Some(&actor_names))?,
            actor_target: actor(&t.actor_target_vs, None)?,
            critics: [
                critic(twin, 0, Some(&critic_names))?,
                critic(twin, 1, Some(&critic_names))?,
            ],
            targets: [critic(twin_target, 0, None)?, critic(twin_target, 1, None)?],
            actor_grads: t.actor_opt.host_grads(),
            critic_grads: t.critic_opt.host_grads(),
            bounds,
            scratch: Scratch::default(),
        })
    }
}

impl Td3 {
    /// A fresh agent; every initial weight and noise draw comes from `config.seed`. Each network
    /// gets its own initial weights (thesis: "each network has different initial weights");
    /// targets start as copies.
    pub fn new(config: AgentConfig, device: Device) -> Td3 {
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
        let critics = [
            CriticNet::new(&(critic_vs.root() / "q1"), layout, &bounds, net, &mut rng),
            CriticNet::new(&(critic_vs.root() / "q2"), layout, &bounds, net, &mut rng),
        ];
        let critic_target_vs = VarStore::new(device);
        let critic_targets = [
            CriticNet::new(
                &(critic_target_vs.root() / "q1"),
                layout,
                &bounds,
                net,
                &mut rng,
            ),
            CriticNet::new(
                &(critic_target_vs.root() / "q2"),
                layout,
                &bounds,
                net,
                &mut rng,
            ),
        ];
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
            critics,
            critic_target_vs,
            critic_targets,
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

    /// The update on the host networks ([`HostTd3`]): the same steps as the libtorch
    /// formulation in [`Agent::update`], each written out.
    fn update_host(&mut self, batch: &Batch) -> Result<Losses, LearnerError> {
        check_batch(batch, &self.config)?;
        let (rows, n) = (batch.size, self.inv_bounds.len());
        let noise = self.smoothing_noise_values(rows * n);
        let rewards = scaled_rewards(batch, &self.config);
        let Some(h) = self.host.as_deref_mut() else {
            unreachable!("update_host runs only with the host networks");
        };
        let s = &mut h.scratch;
        s.resize(rows, n);

        // 1–2. The smoothed target action and the twin target.
        let a2 = h.actor_target.forward(&batch.next_obs, rows);
        for (i, (a, (t, z))) in s.a.iter_mut().zip(a2.iter().zip(&noise)).enumerate() {
            let b = h.bounds[i % n];
            *a = (t + z).clamp(-b, b);
        }
        s.y.copy_from_slice(h.targets[0].forward(&batch.next_obs, &s.a, rows));
        let q2 = h.targets[1].forward(&batch.next_obs, &s.a, rows);
        for (y, q2) in s.y.iter_mut().zip(q2) {
            // torch.minimum: NaN if either is (f32::min would drop it).
            *y = if q2.is_nan() { *q2 } else { y.min(*q2) };
        }
        td_targets(&mut s.y, &rewards, &batch.terminated, self.config.gamma);

        // 3. Both critics regress to y.
        let (critic, q_mean) = regress(
            &mut h.critics,
            batch,
            s,
            &mut h.critic_grads,
            &mut self.critic_opt,
        )?;
        self.updates += 1;

        // 4. The actor ascends Q1(s, π(s)), then the targets move.
        let mut actor = None;
        if self.updates.is_multiple_of(self.config.td3.policy_delay) {
            actor = Some(ascend(
                &mut h.actor,
                &mut h.critics[0],
                batch,
                &self.inv_bounds,
                self.config.action_l2,
                s,
                &mut h.actor_grads,
                &mut self.actor_opt,
            )?);
        }
        let td_errors = s.err.clone();
        if actor.is_some() {
            self.move_targets();
        }
        Ok(Losses {
            critic,
            actor,
            q_mean,
            td_errors,
        })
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
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::algo::testing::assert_same_updates;
    use crate::target::soft_update_tensors;

    /// TD3's update as it was before the speed-ups of issue 16: the critics one at a time,
    /// Adam and the soft update in libtorch operations, the actor's backward through the
    /// critic's weights. `opts` are its own optimisers over the per-critic variables.
    fn previous_update(t: &mut Td3, opts: &mut (Adam, Adam), batch: &Batch) -> Losses {
        let b = BatchTensors::new(batch, &t.config, t.device).unwrap();
        let size = b.actions.size();
        let c = &t.config.td3;
        let raw = crate::target::normals(&mut t.rng, (size[0] * size[1]) as usize);
        let clip = c.target_noise_clip as f64;
        let noise = (Tensor::from_slice(&raw).view([size[0], size[1]]) * c.target_noise as f64)
            .clamp(-clip, clip);
        let gamma = t.config.gamma;
        let target = tch::no_grad(|| {
            let a2 = t.actor_target.forward(&b.next_obs) + noise;
            let a2 = a2.maximum(&-&t.bounds).minimum(&t.bounds);
            let q1 = t.critic_targets[0].forward(&b.next_obs, &a2);
            let q2 = t.critic_targets[1].forward(&b.next_obs, &a2);
            td3_target(&b.rewards, &b.terminated, &q1, &q2, gamma)
        });
        let q1 = t.critics[0].forward(&b.obs, &b.actions);
        let q2 = t.critics[1].forward(&b.obs, &b.actions);
        let (l1, err) = weighted_mse(&q1, &target, &b.weights);
        let (l2, _) = weighted_mse(&q2, &target, &b.weights);
        let critic_loss = l1 + l2;
        let critic = finite(&critic_loss, "critic loss").unwrap();
        opts.1.zero_grad();
        critic_loss.backward();
        opts.1.step_tensors();
        t.updates += 1;
        let mut actor = None;
        if t.updates.is_multiple_of(t.config.td3.policy_delay) {
            let a = t.actor.forward(&b.obs);
            let q = t.critics[0].forward(&b.obs, &a);
            let loss = actor_loss(&q, &a, &t.inv_bounds, t.config.action_l2);
            actor = Some(finite(&loss, "actor loss").unwrap());
            opts.0.zero_grad();
            loss.backward();
            opts.0.step_tensors();
            let tau = t.config.td3.tau;
            soft_update_tensors(&t.actor_target_vs, &t.actor_vs, tau);
            soft_update_tensors(&t.critic_target_vs, &t.critic_vs, tau);
        }
        Losses {
            critic,
            actor,
            q_mean: q1.detach().mean(tch::Kind::Float).double_value(&[]) as f32,
            td_errors: to_vec(&err),
        }
    }

    /// A network with a NaN weight fails the update with a non-finite loss (as libtorch's
    /// does), instead of training on silently: NaN must survive every host layer, ReLU's
    /// included.
    #[test]
    fn a_diverged_critic_is_an_error_not_a_silent_update() {
        let config = AgentConfig {
            batch_size: 16,
            ..AgentConfig::default()
        };
        let batch = &crate::algo::testing::batches(&config, 1)[0];
        for var in ["state.fc2.weight", "state.ln2.bias", "head.bias"] {
            let mut t = Td3::new(config.clone(), Device::Cpu);
            tch::no_grad(|| {
                let _ = t.twin.store().variables()[var].get(1).fill_(f64::NAN);
            });
            let err = t.update(batch).unwrap_err();
            assert!(
                matches!(err, LearnerError::NonFinite("critic loss")),
                "{var}: {err}"
            );
        }
    }

    /// The host networks (on the CPU) take the steps the previous formulation takes, within
    /// float rounding: in the κ mode and a camera mode, and with κ for the critics, no
    /// LayerNorm and no action regulariser.
    #[test]
    fn the_update_is_the_previous_formulation() {
        let plain = AgentConfig {
            obs: pour_common::ObsMode::NonvisualKappa,
            action_l2: 0.0,
            net: pour_common::config::NetConfig {
                critic_kappa: true,
                layer_norm: false,
                ..Default::default()
            },
            ..AgentConfig::default()
        };
        for config in [
            AgentConfig::default(),
            AgentConfig {
                obs: pour_common::ObsMode::Structural,
                ..AgentConfig::default()
            },
            plain,
        ] {
            let config = AgentConfig {
                batch_size: 32,
                ..config
            };
            let mut new = Td3::new(config.clone(), Device::Cpu);
            assert!(new.host.is_some(), "the CPU runs the host networks");
            let mut old = Td3::new(config.clone(), Device::Cpu);
            // The previous formulation trains the per-critic variables themselves; its twin
            // follows them, so that `stores()` (which writes the twin into them) reads them.
            let mut opts = (
                Adam::new(&old.actor_vs, config.td3.actor_lr),
                Adam::new(&old.critic_vs, config.td3.critic_lr),
            );
            assert_same_updates(6, &mut new, &mut old, |t, b| {
                let losses = previous_update(t, &mut opts, b);
                t.stores_loaded();
                losses
            });
        }
    }
}
