//! The steps TD3 and DDPG share, on the host networks ([`crate::host`]): the critics' regression
//! to the TD target and the actor's ascent of the critic. Each is the libtorch formulation in
//! [`super::weighted_mse`], [`super::td_target`] and [`super::actor_loss`], written out with its
//! gradient.
use pour_common::Batch;

use crate::LearnerError;
use crate::adam::Adam;
use crate::host::{HostCritic, HostNet};

/// Per-row and per-action buffers of one update, kept from one update to the next.
#[derive(Default)]
pub(crate) struct Scratch {
    /// The TD target.
    pub y: Vec<f32>,
    /// The first critic's error Q − y (the priorities).
    pub err: Vec<f32>,
    /// The loss's gradient in Q.
    pub dq: Vec<f32>,
    /// Actions `[rows, n]`: the target action, then the actor's.
    pub a: Vec<f32>,
    /// The actor loss's gradient in the actor's actions.
    pub da: Vec<f32>,
}

impl Scratch {
    /// Sized for `rows` rows of `n` action components.
    pub fn resize(&mut self, rows: usize, n: usize) {
        for buf in [&mut self.y, &mut self.err, &mut self.dq] {
            buf.resize(rows, 0.0);
        }
        for buf in [&mut self.a, &mut self.da] {
            buf.resize(rows * n, 0.0);
        }
    }
}

/// `y ← r + γ(1 − done)·q_next`, in place over `q_next` (in `y`), with libtorch's f32
/// operations in its order ([`super::td_target`]).
pub(crate) fn td_targets(y: &mut [f32], rewards: &[f32], terminated: &[f32], gamma: f64) {
    let gamma = gamma as f32;
    for ((y, r), d) in y.iter_mut().zip(rewards).zip(terminated) {
        *y = r + (1.0 - d) * *y * gamma;
    }
}

/// The critics regress to `s.y`: loss `Σ_k mean_i w_i·(Q_k − y)²` (TD3's two critics'
/// losses summed, DDPG's one), `∂/∂Q_k = 2w(Q_k − y)/B`; one step of `opt` on the gradients,
/// gathered in `grads`. Returns the loss and the first critic's mean Q, and leaves its errors
/// in `s.err`. A non-finite loss is an error before any weight moves.
pub(crate) fn regress(
    critics: &mut [HostCritic],
    batch: &Batch,
    s: &mut Scratch,
    grads: &mut [Vec<f32>],
    opt: &mut Adam,
) -> Result<(f32, f32), LearnerError> {
    let rows = batch.size;
    let (mut sum, mut q_sum) = (0.0f64, 0.0f64);
    for (k, critic) in critics.iter_mut().enumerate() {
        let q = critic.forward(&batch.obs, &batch.actions, rows);
        for (i, (q, y)) in q.iter().zip(&s.y).enumerate() {
            let e = q - y;
            sum += (e * e * batch.weights[i]) as f64;
            if k == 0 {
                s.err[i] = e;
                q_sum += *q as f64;
            }
        }
    }
    let loss = (sum / rows as f64) as f32;
    if !loss.is_finite() {
        return Err(LearnerError::NonFinite("critic loss"));
    }
    let scale = 2.0 / rows as f32;
    for critic in critics.iter_mut() {
        for (i, q) in critic.last_q().iter().enumerate() {
            s.dq[i] = (q - s.y[i]) * batch.weights[i] * scale;
        }
        critic.backward(&s.dq, Some(grads), None);
    }
    opt.step_host(grads);
    Ok((loss, (q_sum / rows as f64) as f32))
}

/// The actor ascends `critic`'s Q(s, π(s)): loss `−mean Q + l2·mean((π(s)/bound)²)`
/// ([`super::actor_loss`]), one step of `opt` on its gradients (the critic's weights get none).
/// Returns the loss; a non-finite one is an error before any weight moves.
#[allow(clippy::too_many_arguments)]
pub(crate) fn ascend(
    actor: &mut HostNet,
    critic: &mut HostCritic,
    batch: &Batch,
    inv_bounds: &[f32],
    l2: f64,
    s: &mut Scratch,
    grads: &mut [Vec<f32>],
    opt: &mut Adam,
) -> Result<f32, LearnerError> {
    let (rows, n) = (batch.size, inv_bounds.len());
    s.a.copy_from_slice(actor.forward(&batch.obs, rows));
    let q = critic.forward(&batch.obs, &s.a, rows);
    let mean_q = q.iter().map(|&v| v as f64).sum::<f64>() / rows as f64;
    let reg = if l2 == 0.0 {
        0.0
    } else {
        let sq = s.a.iter().enumerate().map(|(i, a)| {
            let x = a * inv_bounds[i % n];
            (x * x) as f64
        });
        l2 * sq.sum::<f64>() / (rows * n) as f64
    };
    let loss = (reg - mean_q) as f32;
    if !loss.is_finite() {
        return Err(LearnerError::NonFinite("actor loss"));
    }
    s.dq.fill(-1.0 / rows as f32);
    critic.backward(&s.dq, None, Some(&mut s.da));
    if l2 != 0.0 {
        let c = (2.0 * l2 / (rows * n) as f64) as f32;
        for (i, (d, a)) in s.da.iter_mut().zip(&s.a).enumerate() {
            let inv = inv_bounds[i % n];
            *d += c * (a * inv) * inv;
        }
    }
    actor.backward(&s.da, grads);
    opt.step_host(grads);
    Ok(loss)
}
