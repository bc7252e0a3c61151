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
