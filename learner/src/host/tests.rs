//! The host networks against libtorch's: every output, every weight gradient and the actions'
//! gradient, in every observation mode and network option.
use pour_agent::nets::{ActorNet, CriticNet, QNet};
use pour_common::ObsMode;
use pour_common::config::NetConfig;
use tch::nn::VarStore;
use tch::{Device, Kind, Tensor};

use super::*;
use crate::twin::TwinCritic;

const ROWS: i64 = 48;

fn values(t: &Tensor) -> Vec<f32> {
    Vec::<f32>::try_from(t.detach().flatten(0, -1)).unwrap()
}

/// `got` within `tol` of `want`, relative to `want`'s largest magnitude.
fn assert_close(got: &[f32], want: &[f32], tol: f32, what: &str) {
    assert_eq!(got.len(), want.len(), "{what}: lengths");
    let scale = want.iter().fold(0.0f32, |m, x| m.max(x.abs())).max(1e-6);
    let gap = got
        .iter()
        .zip(want)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f32, f32::max);
    assert!(
        gap <= tol * scale,
        "{what}: differs by {gap} (scale {scale})"
    );
}

/// Every observation mode with the default options (so a branch changed for one mode in one of
/// the three definitions fails here), then the options the networks have: κ for the critics,
/// no LayerNorm, no small output initialisation. These tests and `crate::twin`'s hold the
/// three definitions of the networks to each other (`learner/README.md`, "When a network's
/// shape changes").
fn cases() -> Vec<(ObsMode, NetConfig)> {
    let cfg = |critic_kappa, layer_norm, output_init| NetConfig {
        critic_kappa,
        layer_norm,
        output_init,
        ..NetConfig::default()
    };
    let mut cases: Vec<_> = ObsMode::ALL
        .iter()
        .map(|&mode| (mode, NetConfig::default()))
        .collect();
    cases.extend([
        (ObsMode::NonvisualKappa, cfg(false, true, 0.003)),
        (ObsMode::NonvisualKappa, cfg(true, true, 0.0)),
        (ObsMode::Structural, cfg(false, true, 0.003)),
        (ObsMode::Cam1Cam2, cfg(false, true, 0.0)),
        (ObsMode::Nonvisual, cfg(false, false, 0.0)),
    ]);
    cases
}

/// The trainable variables' names, sorted (the optimiser's order).
fn names_of(vs: &VarStore) -> Vec<String> {
    let mut n: Vec<String> = vs.variables().into_keys().collect();
    n.sort();
    n
}

/// Autograd's gradients of `loss` in `vs`'s variables, in `names`' order.
fn autograd(loss: &Tensor, vs: &VarStore, names: &[String]) -> Vec<Vec<f32>> {
    let vars = vs.variables();
    let params: Vec<&Tensor> = names.iter().map(|n| &vars[n]).collect();
    Tensor::run_backward(&[loss], &params, true, false)
        .iter()
        .map(values)
        .collect()
}

fn zero_grads(vs: &VarStore, names: &[String]) -> Vec<Vec<f32>> {
    let vars = vs.variables();
    names
        .iter()
        .map(|n| vec![f32::NAN; vars[n].numel()])
        .collect()
}

fn batch(mode: ObsMode, bounds: &[f32]) -> (Tensor, Tensor) {
    tch::manual_seed(5);
    let dim = mode.layout().dim() as i64;
    let obs = (Tensor::rand([ROWS, dim], (Kind::Float, Device::Cpu)) - 0.5) * 0.6;
    let b = Tensor::from_slice(bounds);
    let act =
        (Tensor::rand([ROWS, bounds.len() as i64], (Kind::Float, Device::Cpu)) * 2.0 - 1.0) * &b;
    (obs, act)
}

#[test]
fn the_host_actor_is_the_actor_net() {
    for (mode, cfg) in cases() {
        let layout = mode.layout();
        let bounds = vec![0.05; mode.action_dim()];
        let vs = VarStore::new(Device::Cpu);
        let net = ActorNet::new(
            &vs.root(),
            layout,
            &bounds,
            &cfg,
            &mut pour_common::stream::seeded(2),
        );
        let names = names_of(&vs);
        let mut host = HostNet::actor(&Source::plain(&vs, Some(&names)), layout, &bounds).unwrap();
        let (obs, _) = batch(mode, &bounds);
        let want = net.forward(&obs);
        assert_same_net(
            &mut host,
            &obs,
            &want,
            &vs,
            &names,
            &format!("{mode:?} actor"),
        );
    }
}

/// `host` computes `want` (libtorch's output for `obs`, still in autograd's graph), and the
/// gradients of Σ c·output in `vs`'s variables that autograd computes, for a random c.
fn assert_same_net(
    host: &mut HostNet,
    obs: &Tensor,
    want: &Tensor,
    vs: &VarStore,
    names: &[String],
    what: &str,
) {
    let got = host.forward(&values(obs), ROWS as usize).to_vec();
    assert_close(&got, &values(want), 1e-5, &format!("{what} outputs"));
    let c = Tensor::randn(want.size(), (Kind::Float, Device::Cpu));
    let want = autograd(&(want * &c).sum(Kind::Float), vs, names);
    let mut got = zero_grads(vs, names);
    host.backward(&values(&c), &mut got);
    for ((name, g), w) in names.iter().zip(&got).zip(&want) {
        assert_close(g, w, 1e-4, &format!("{what} ∂{name}"));
    }
}

/// Double-DQN's Q network: one value per discrete action, the κ branch subtracted.
#[test]
fn the_host_q_net_is_the_q_net() {
    for (mode, cfg) in cases() {
        let layout = mode.layout();
        let n = 9;
        let vs = VarStore::new(Device::Cpu);
        let net = QNet::new(
            &vs.root(),
            layout,
            n,
            &cfg,
            None,
            &mut pour_common::stream::seeded(4),
        );
        let names = names_of(&vs);
        let mut host = HostNet::q_net(&Source::plain(&vs, Some(&names)), layout, n).unwrap();
        let (obs, _) = batch(mode, &[0.05, 0.05]);
        let want = net.forward(&obs);
        assert_same_net(
            &mut host,
            &obs,
            &want,
            &vs,
            &names,
            &format!("{mode:?} Q net"),
        );
    }
}

/// The twin's halves (TD3) and a plain critic (DDPG) alike.
#[test]
fn the_host_critics_are_the_critic_nets() {
    for (mode, cfg) in cases() {
        let layout = mode.layout();
        let bounds = vec![0.05; mode.action_dim()];
        let mut rng = pour_common::stream::seeded(3);
        let vs = VarStore::new(Device::Cpu);
        // Two critics as TD3 builds them (their variables are what the twin stacks).
        for name in ["q1", "q2"] {
            let _ = CriticNet::new(&(vs.root() / name), layout, &bounds, &cfg, &mut rng);
        }
        let twin = TwinCritic::stack(&vs, layout, &bounds, cfg.critic_kappa).unwrap();
        let (obs, act) = batch(mode, &bounds);
        let act = act.set_requires_grad(true);
        let c = Tensor::randn([2, ROWS], (Kind::Float, Device::Cpu));

        // The twin: both halves write their halves of the stacked gradients.
        let names = names_of(twin.store());
        let q = twin.forward(&obs, &act);
        let loss = (&q * &c).sum(Kind::Float);
        let want = autograd(&loss, twin.store(), &names);
        let want_da = values(&Tensor::run_backward(&[&loss], &[&act], false, false)[0]);
        let mut got = zero_grads(twin.store(), &names);
        let mut da = vec![0.0f32; values(&act).len()];
        for k in 0..2 {
            let src = Source::twin(twin.store(), k, Some(&names));
            let mut host = HostCritic::new(&src, layout, &bounds, cfg.critic_kappa).unwrap();
            let got_q = host
                .forward(&values(&obs), &values(&act), ROWS as usize)
                .to_vec();
            assert_close(
                &got_q,
                &values(&q.get(k as i64)),
                1e-5,
                &format!("{mode:?} Q{k}"),
            );
            let mut dak = vec![0.0f32; da.len()];
            host.backward(&values(&c.get(k as i64)), Some(&mut got), Some(&mut dak));
            da.iter_mut().zip(&dak).for_each(|(a, b)| *a += b);
        }
        for ((name, g), w) in names.iter().zip(&got).zip(&want) {
            assert_close(g, w, 1e-4, &format!("{mode:?} twin ∂{name}"));
        }
        assert_close(&da, &want_da, 1e-4, &format!("{mode:?} twin ∂a"));

        // A plain critic's store, the first critic alone (DDPG's layout).
        let plain = VarStore::new(Device::Cpu);
        let net = CriticNet::new(&plain.root(), layout, &bounds, &cfg, &mut rng);
        let names = names_of(&plain);
        let q = net.forward(&obs, &act);
        let loss = (&q * &c.get(0)).sum(Kind::Float);
        let want = autograd(&loss, &plain, &names);
        let want_da = values(&Tensor::run_backward(&[&loss], &[&act], false, false)[0]);
        let src = Source::plain(&plain, Some(&names));
        let mut host = HostCritic::new(&src, layout, &bounds, cfg.critic_kappa).unwrap();
        let got_q = host
            .forward(&values(&obs), &values(&act), ROWS as usize)
            .to_vec();
        assert_close(&got_q, &values(&q), 1e-5, &format!("{mode:?} plain Q"));
        let mut got = zero_grads(&plain, &names);
        host.backward(&values(&c.get(0)), Some(&mut got), Some(&mut da));
        for ((name, g), w) in names.iter().zip(&got).zip(&want) {
            assert_close(g, w, 1e-4, &format!("{mode:?} plain ∂{name}"));
        }
        assert_close(&da, &want_da, 1e-4, &format!("{mode:?} plain ∂a"));
    }
}

#[test]
fn a_store_on_another_layout_is_refused() {
    let layout = ObsMode::NonvisualKappa.layout();
    let vs = VarStore::new(Device::Cpu);
    let _ = ActorNet::new(
        &vs.root(),
        layout,
        &[0.05, 0.05],
        &NetConfig::default(),
        &mut pour_common::stream::seeded(1),
    );
    // An actor's store read as a twin, and as a critic, and for another mode.
    assert!(HostCritic::new(&Source::twin(&vs, 0, None), layout, &[0.05, 0.05], false).is_err());
    assert!(HostCritic::new(&Source::plain(&vs, None), layout, &[0.05, 0.05], false).is_err());
    let other = ObsMode::Structural.layout();
    assert!(HostNet::actor(&Source::plain(&vs, None), other, &[0.05, 0.05]).is_err());
    let names = vec!["head.weight".to_owned()];
    let err = HostNet::actor(&Source::plain(&vs, Some(&names)), layout, &[0.05, 0.05])
        .err()
        .unwrap();
    assert!(err.to_string().contains("not in the optimiser"), "{err}");
}
