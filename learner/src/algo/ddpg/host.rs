//! DDPG's update on the host networks ([`crate::host`]), the CPU's fast path: the same
//! steps as the libtorch formulation in [`super`]'s `Agent::update` (the equations), each written
//! out with its gradient; the tests hold the two to each other.
use pour_common::Batch;

use super::Ddpg;
use crate::LearnerError;
use crate::algo::host_steps::{Scratch, ascend, regress, td_targets};
use crate::algo::{Losses, check_batch, scaled_rewards};
use crate::host::{HostCritic, HostError, HostNet, Source};

/// DDPG's four networks on the host ([`crate::host`]), with the gradient buffers and the
/// scratch of one update.
pub(super) struct HostDdpg {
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
    pub(super) fn new(d: &Ddpg) -> Result<HostDdpg, HostError> {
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
    /// The update on the host networks ([`HostDdpg`]): the same steps as the libtorch
    /// formulation in [`Agent::update`], each written out.
    pub(super) fn update_host(&mut self, batch: &Batch) -> Result<Losses, LearnerError> {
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
