//! TD3's update on the host networks ([`crate::host`]), the CPU's fast path: the same
//! steps as the libtorch formulation in [`super`]'s `Agent::update` (the equations), each written
//! out with its gradient; the tests hold the two to each other.
use pour_common::Batch;

use super::Td3;
use crate::LearnerError;
use crate::algo::host_steps::{Scratch, ascend, regress, td_targets};
use crate::algo::{Losses, check_batch, scaled_rewards};
use crate::host::{HostCritic, HostError, HostNet, Source};

/// TD3's four networks on the host ([`crate::host`]), with the gradient buffers and the
/// scratch of one update, kept from one update to the next.
pub(super) struct HostTd3 {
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
    pub(super) fn new(t: &Td3) -> Result<HostTd3, HostError> {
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
    /// The update on the host networks ([`HostTd3`]): the same steps as the libtorch
    /// formulation in [`Agent::update`], each written out.
    pub(super) fn update_host(&mut self, batch: &Batch) -> Result<Losses, LearnerError> {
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
