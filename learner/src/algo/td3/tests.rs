use super::*;
use crate::algo::testing::assert_same_updates;
use crate::target::soft_update_tensors;

/// TD3's critics one at a time over variables of their own, what the previous formulation
/// trained (the agent keeps only the twin and the stores it writes into).
struct Critics {
    vs: VarStore,
    nets: [CriticNet; 2],
    target_vs: VarStore,
    targets: [CriticNet; 2],
}

impl Critics {
    /// The critics and target critics of `t`, copied out of its stores.
    fn of(t: &Td3) -> Critics {
        let (layout, bounds) = (t.config.obs.layout(), t.config.bounds());
        let mut rng = pour_common::stream::seeded(0);
        let mut build = |from: &VarStore| {
            let mut vs = VarStore::new(t.device);
            let nets = ["q1", "q2"].map(|q| {
                CriticNet::new(&(vs.root() / q), layout, &bounds, &t.config.net, &mut rng)
            });
            vs.copy(from).unwrap();
            (vs, nets)
        };
        let (vs, nets) = build(&t.critic_vs);
        let (target_vs, targets) = build(&t.critic_target_vs);
        Critics {
            vs,
            nets,
            target_vs,
            targets,
        }
    }

    /// `t`'s critics become these (its twin reads them).
    fn write_into(&self, t: &mut Td3) {
        t.critic_vs.copy(&self.vs).unwrap();
        t.critic_target_vs.copy(&self.target_vs).unwrap();
        t.stores_loaded();
    }
}

/// TD3's update as it was before the speed-ups of issue 16: the critics one at a time,
/// Adam and the soft update in libtorch operations, the actor's backward through the
/// critic's weights. `opts` are its own optimisers over the per-critic variables.
fn previous_update(
    t: &mut Td3,
    critics: &Critics,
    opts: &mut (Adam, Adam),
    batch: &Batch,
) -> Losses {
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
        let q1 = critics.targets[0].forward(&b.next_obs, &a2);
        let q2 = critics.targets[1].forward(&b.next_obs, &a2);
        td3_target(&b.rewards, &b.terminated, &q1, &q2, gamma)
    });
    let q1 = critics.nets[0].forward(&b.obs, &b.actions);
    let q2 = critics.nets[1].forward(&b.obs, &b.actions);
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
        let q = critics.nets[0].forward(&b.obs, &a);
        let loss = actor_loss(&q, &a, &t.inv_bounds, t.config.action_l2);
        actor = Some(finite(&loss, "actor loss").unwrap());
        opts.0.zero_grad();
        loss.backward();
        opts.0.step_tensors();
        let tau = t.config.td3.tau;
        soft_update_tensors(&t.actor_target_vs, &t.actor_vs, tau);
        soft_update_tensors(&critics.target_vs, &critics.vs, tau);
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
        // The previous formulation trains the per-critic variables themselves; the agent's
        // twin follows them, so that `stores()` (which writes the twin out) reads them.
        let critics = Critics::of(&old);
        let mut opts = (
            Adam::new(&old.actor_vs, config.td3.actor_lr),
            Adam::new(&critics.vs, config.td3.critic_lr),
        );
        assert_same_updates(6, &mut new, &mut old, |t, b| {
            let losses = previous_update(t, &critics, &mut opts, b);
            critics.write_into(t);
            losses
        });
    }
}
