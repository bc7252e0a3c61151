//! Double-DQN's update on the host networks ([`crate::host`]), the CPU's fast path: the same
//! steps as the libtorch formulation in [`super`]'s `Agent::update` (the equations), each written
//! out with its gradient; the tests hold the two to each other.
use pour_common::Batch;

use super::Ddqn;
use crate::LearnerError;
use crate::algo::host_steps::td_targets;
use crate::algo::{Losses, check_batch, scaled_rewards};
use crate::host::{HostError, HostNet, Source};

/// Double-DQN's two networks on the host ([`crate::host`]), with the gradient buffers and the
/// scratch of one update.
pub(super) struct HostDdqn {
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
    pub(super) fn new(d: &Ddqn) -> Result<HostDdqn, HostError> {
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
    /// The update on the host networks ([`HostDdqn`]): the same steps as the libtorch
    /// formulation in [`Agent::update`], each written out.
    pub(super) fn update_host(&mut self, batch: &Batch) -> Result<Losses, LearnerError> {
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
}
