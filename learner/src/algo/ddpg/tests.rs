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
