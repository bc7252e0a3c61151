//! The thesis's networks (figs 3.2, 3.4, 3.5; code `TD3_s_network.py`), for every observation
//! mode.
//!
//! Every branch is two fully connected layers (400 → 300 by default) with LayerNorm; the
//! branches' second layers are *added* before the last ReLU:
//!
//! ```text
//! state (θ, ω, Δy, Δz, s) [+ action for critics] ─ fc 400 ─ LN ─ ReLU ─ fc 300 ─ LN ─┐
//! Cam1 16×16 depths (cam1, cam1-cam2)          ─ fc 400 ─ LN ─ ReLU ─ fc 300 ─ LN ─┼─ + ─ ReLU ─ head
//! Cam2 7 sections (cam2, cam1-cam2, structural) ─ fc 400 ─ LN ─ ReLU ─ fc 300 ─ LN ─┘
//! ```
//!
//! The κ branch (1 → 32 → n, ReLU) is subtracted from the actor's pre-tanh output, or from the
//! Q values of Double-DQN; critics see κ only with `net.critic_kappa` (the thesis's never do).
//! Actor outputs are tanh scaled to the action bounds. Critics read the action divided by its bound, so every input is of order one.
//!
//! Weights are drawn from U(±1/√fan_in) with the agent's own seeded generator (not libtorch's
//! global one), so an agent's initial weights depend on its seed only, whatever else runs. The
//! output layers (the heads and the κ branch's last layer) are drawn from U(±`output_init`)
//! when the config sets it (DDPG's paper: 3e-3), so a new actor starts near the zero action
//! in every state instead of a seed-specific drift of centimetres per step.
// Sums are written `h = h + x` on purpose: `+=` on a Tensor is libtorch's in-place add, and
// out-of-place ops keep the autograd graph simple to reason about.
#![allow(clippy::assign_op_pattern)]
use pour_common::ObsLayout;
use pour_common::stream::Stream;
use rand::Rng;
use tch::{Tensor, nn, nn::Module};

use crate::NetConfig;

/// A linear layer initialised U(±1/√fan_in) from `rng`.
pub fn uniform_linear(p: nn::Path, input: usize, output: usize, rng: &mut Stream) -> nn::Linear {
    uniform_linear_within(p, input, output, None, rng)
}

/// A linear layer initialised U(±bound) from `rng`, U(±1/√fan_in) when `bound` is `None`. The
/// draws are as many either way, so the layers drawn after it do not change with `bound`.
pub fn uniform_linear_within(
    p: nn::Path,
    input: usize,
    output: usize,
    bound: Option<f32>,
    rng: &mut Stream,
) -> nn::Linear {
    let bound = bound.unwrap_or(1.0 / (input as f32).sqrt());
    let mut draw =
        |n: usize| -> Vec<f32> { (0..n).map(|_| rng.random_range(-bound..=bound)).collect() };
    let (i, o) = (input as i64, output as i64);
    let ws = p.var_copy(
        "weight",
        &Tensor::from_slice(&draw(input * output)).view([o, i]),
    );
    let bs = p.var_copy("bias", &Tensor::from_slice(&draw(output)));
    nn::Linear { ws, bs: Some(bs) }
}

/// Two fully connected layers; [`Dense::pre`] returns the second layer's (normalised) output
/// before its ReLU, so branches can be added first.
#[derive(Debug)]
struct Dense {
    fc1: nn::Linear,
    ln1: Option<nn::LayerNorm>,
    fc2: nn::Linear,
    ln2: Option<nn::LayerNorm>,
}

impl Dense {
    fn new(p: &nn::Path, input: usize, cfg: &NetConfig, rng: &mut Stream) -> Dense {
        let [h1, h2] = cfg.hidden;
        let ln = |name: &str, n: usize| {
            cfg.layer_norm
                .then(|| nn::layer_norm(p / name, vec![n as i64], Default::default()))
        };
        Dense {
            fc1: uniform_linear(p / "fc1", input, h1, rng),
            ln1: ln("ln1", h1),
            fc2: uniform_linear(p / "fc2", h1, h2, rng),
            ln2: ln("ln2", h2),
        }
    }

    fn pre(&self, x: &Tensor) -> Tensor {
        let mut h = self.fc1.forward(x);
        if let Some(ln) = &self.ln1 {
            h = ln.forward(&h);
        }
        h = self.fc2.forward(&h.relu());
        if let Some(ln) = &self.ln2 {
            h = ln.forward(&h);
        }
        h
    }
}

/// The state branch plus whichever camera branches the layout has, summed and rectified.
#[derive(Debug)]
struct Trunk {
    layout: ObsLayout,
    state: Dense,
    cam1: Option<Dense>,
    cam2: Option<Dense>,
}

impl Trunk {
    fn new(
        p: &nn::Path,
        layout: ObsLayout,
        extra: usize,
        cfg: &NetConfig,
        rng: &mut Stream,
    ) -> Trunk {
        Trunk {
            layout,
            state: Dense::new(&(p / "state"), layout.state + extra, cfg, rng),
            cam1: (layout.cam1 > 0).then(|| Dense::new(&(p / "cam1"), layout.cam1, cfg, rng)),
            cam2: (layout.cam2 > 0).then(|| Dense::new(&(p / "cam2"), layout.cam2, cfg, rng)),
        }
    }

    fn forward(&self, obs: &Tensor, extra: Option<&Tensor>) -> Tensor {
        let l = &self.layout;
        let state = obs.narrow(1, 0, l.state as i64);
        let x = match extra {
            Some(a) => Tensor::cat(&[state, a.shallow_clone()], 1),
            None => state,
        };
        let mut h = self.state.pre(&x);
        if let Some(b) = &self.cam1 {
            h = h + b.pre(&obs.narrow(1, l.cam1_offset() as i64, l.cam1 as i64));
        }
        if let Some(b) = &self.cam2 {
            h = h + b.pre(&obs.narrow(1, l.cam2_offset() as i64, l.cam2 as i64));
        }
        h.relu()
    }
}

/// κ → 32 → n (ReLU between), the structural hint of the non-visual and structural models.
#[derive(Debug)]
struct KappaBranch {
    offset: i64,
    fc1: nn::Linear,
    fc2: nn::Linear,
}

impl KappaBranch {
    fn new(
        p: &nn::Path,
        layout: ObsLayout,
        out: usize,
        cfg: &NetConfig,
        rng: &mut Stream,
    ) -> Option<Self> {
        layout.kappa.then(|| KappaBranch {
            offset: layout.kappa_offset() as i64,
            fc1: uniform_linear(p / "kappa1", 1, cfg.kappa_hidden, rng),
            fc2: uniform_linear_within(
                p / "kappa2",
                cfg.kappa_hidden,
                out,
                (cfg.output_init > 0.0).then_some(cfg.output_init),
                rng,
            ),
        })
    }

    fn forward(&self, obs: &Tensor) -> Tensor {
        let k = obs.narrow(1, self.offset, 1);
        self.fc2.forward(&self.fc1.forward(&k).relu())
    }
}

/// The deterministic policy of TD3 and DDPG: observation → action in physical units.
#[derive(Debug)]
pub struct ActorNet {
    trunk: Trunk,
    head: nn::Linear,
    kappa: Option<KappaBranch>,
    bounds: Tensor,
}

impl ActorNet {
    /// Builds the actor under `p` for `bounds.len()` action components.
    pub fn new(
        p: &nn::Path,
        layout: ObsLayout,
        bounds: &[f32],
        cfg: &NetConfig,
        rng: &mut Stream,
    ) -> Self {
        let n = bounds.len();
        ActorNet {
            trunk: Trunk::new(p, layout, 0, cfg, rng),
            head: uniform_linear_within(
                p / "head",
                cfg.hidden[1],
                n,
                (cfg.output_init > 0.0).then_some(cfg.output_init),
                rng,
            ),
            kappa: KappaBranch::new(p, layout, n, cfg, rng),
            bounds: Tensor::from_slice(bounds).to_device(p.device()),
        }
    }

    /// `[B, obs_dim]` → `[B, n]`, each component within ±its bound.
    pub fn forward(&self, obs: &Tensor) -> Tensor {
        let mut pre = self.head.forward(&self.trunk.forward(obs, None));
        if let Some(k) = &self.kappa {
            pre = pre - k.forward(obs);
        }
        pre.tanh() * &self.bounds
    }
}

/// A critic: (observation, action) → Q. Sees κ (beside the action) only when
/// `net.critic_kappa` is set; the thesis's critics never do.
#[derive(Debug)]
pub struct CriticNet {
    trunk: Trunk,
    head: nn::Linear,
    inv_bounds: Tensor,
    /// Where κ is in the observation, when the critic reads it (`net.critic_kappa`).
    kappa: Option<i64>,
}

impl CriticNet {
    /// Builds the critic under `p`.
    pub fn new(
        p: &nn::Path,
        layout: ObsLayout,
        bounds: &[f32],
        cfg: &NetConfig,
        rng: &mut Stream,
    ) -> Self {
        let inv: Vec<f32> = bounds.iter().map(|b| 1.0 / b).collect();
        let kappa = (cfg.critic_kappa && layout.kappa).then(|| layout.kappa_offset() as i64);
        let extra = bounds.len() + usize::from(kappa.is_some());
        CriticNet {
            trunk: Trunk::new(p, layout, extra, cfg, rng),
            head: uniform_linear_within(
                p / "head",
                cfg.hidden[1],
                1,
                (cfg.output_init > 0.0).then_some(cfg.output_init),
                rng,
            ),
            inv_bounds: Tensor::from_slice(&inv).to_device(p.device()),
            kappa,
        }
    }

    /// `[B, obs_dim]`, `[B, n]` (physical units) → `[B]`.
    pub fn forward(&self, obs: &Tensor, action: &Tensor) -> Tensor {
        let a = action * &self.inv_bounds;
        let extra = match self.kappa {
            Some(k) => Tensor::cat(&[obs.narrow(1, k, 1), a], 1),
            None => a,
        };
        self.head
            .forward(&self.trunk.forward(obs, Some(&extra)))
            .squeeze_dim(1)
    }
}

/// The Q network of Double-DQN: observation → one value per discrete action.
#[derive(Debug)]
pub struct QNet {
    trunk: Trunk,
    head: nn::Linear,
    kappa: Option<KappaBranch>,
}

impl QNet {
    /// Builds the Q network under `p` for `n` actions. `still` = (index, bias) adds `bias` to
    /// that action's initial output bias (`AgentConfig::still_bias`); the draws are the same
    /// with or without it.
    pub fn new(
        p: &nn::Path,
        layout: ObsLayout,
        n: usize,
        cfg: &NetConfig,
        still: Option<(usize, f32)>,
        rng: &mut Stream,
    ) -> Self {
        // Drawn in the order trunk, head, κ branch, as always.
        let trunk = Trunk::new(p, layout, 0, cfg, rng);
        let head = uniform_linear_within(
            p / "head",
            cfg.hidden[1],
            n,
            (cfg.output_init > 0.0).then_some(cfg.output_init),
            rng,
        );
        if let (Some((index, bias)), Some(bs)) = (still, head.bs.as_ref()) {
            let mut slot = bs.narrow(0, index as i64, 1);
            tch::no_grad(|| {
                let _ = slot.g_add_scalar_(f64::from(bias));
            });
        }
        QNet {
            trunk,
            head,
            kappa: KappaBranch::new(p, layout, n, cfg, rng),
        }
    }

    /// `[B, obs_dim]` → `[B, n]`.
    pub fn forward(&self, obs: &Tensor) -> Tensor {
        let mut q = self.head.forward(&self.trunk.forward(obs, None));
        if let Some(k) = &self.kappa {
            q = q - k.forward(obs);
        }
        q
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The largest |action| / bound of a fresh actor over a spread of observations.
    fn largest_initial_action(output_init: f32) -> f64 {
        let layout = pour_common::ObsMode::NonvisualKappa.layout();
        let cfg = NetConfig {
            output_init,
            ..NetConfig::default()
        };
        let vs = nn::VarStore::new(tch::Device::Cpu);
        let actor = ActorNet::new(
            &vs.root(),
            layout,
            &[0.1, 0.1],
            &cfg,
            &mut pour_common::stream::seeded(0),
        );
        let obs = Tensor::rand(
            [256, layout.dim() as i64],
            (tch::Kind::Float, tch::Device::Cpu),
        ) * 0.4
            - 0.2;
        (actor.forward(&obs).abs().max().double_value(&[])) / 0.1
    }

    #[test]
    fn a_small_output_init_starts_the_actor_near_the_zero_action() {
        let small = largest_initial_action(3e-3);
        let fan_in = largest_initial_action(0.0);
        assert!(
            small < 0.05,
            "U(±3e-3): at most 5 % of the bound, got {small}"
        );
        assert!(
            fan_in > 0.2,
            "U(±1/√fan_in): a drift of a fifth of the bound or more, got {fan_in}"
        );
    }

    #[test]
    fn a_still_bias_makes_the_still_action_greedy_and_changes_nothing_else() {
        let layout = pour_common::ObsMode::NonvisualKappa.layout();
        let obs = Tensor::rand(
            [256, layout.dim() as i64],
            (tch::Kind::Float, tch::Device::Cpu),
        ) * 0.4
            - 0.2;
        let q_of = |still| {
            let vs = nn::VarStore::new(tch::Device::Cpu);
            let q = QNet::new(
                &vs.root(),
                layout,
                9,
                &NetConfig::default(),
                still,
                &mut pour_common::stream::seeded(0),
            );
            tch::no_grad(|| q.forward(&obs))
        };
        let (plain, biased) = (q_of(None), q_of(Some((5, 0.5))));
        let diff = &biased - &plain;
        // +0.5 on action 5 in every state, and the same draws everywhere else.
        let expected = Tensor::zeros([1, 9], (tch::Kind::Float, tch::Device::Cpu));
        let _ = expected.narrow(1, 5, 1).fill_(0.5);
        assert!(diff.allclose(&expected.expand_as(&diff), 1e-6, 1e-6, false));
        let greedy = biased.argmax(1, false);
        assert_eq!(
            greedy.eq(5).all().int64_value(&[]),
            1,
            "the still action in every state"
        );
        assert_eq!(plain.argmax(1, false).eq(5).all().int64_value(&[]), 0);
    }

    #[test]
    fn a_critic_reads_kappa_only_when_asked() {
        let layout = pour_common::ObsMode::NonvisualKappa.layout();
        let q_of = |critic_kappa: bool, kappa: f64| {
            let cfg = NetConfig {
                critic_kappa,
                output_init: 0.0,
                ..NetConfig::default()
            };
            let vs = nn::VarStore::new(tch::Device::Cpu);
            let c = CriticNet::new(
                &vs.root(),
                layout,
                &[0.1, 0.1],
                &cfg,
                &mut pour_common::stream::seeded(0),
            );
            let mut obs = vec![0.1f32; layout.dim()];
            obs[layout.kappa_offset()] = kappa as f32;
            let obs = Tensor::from_slice(&obs).view([1, -1]);
            let a = Tensor::from_slice(&[0.01f32, -0.02]).view([1, 2]);
            c.forward(&obs, &a).double_value(&[0])
        };
        assert_eq!(
            q_of(false, 0.3),
            q_of(false, 0.6),
            "the thesis's critic ignores κ"
        );
        assert_ne!(
            q_of(true, 0.3),
            q_of(true, 0.6),
            "with critic_kappa it reads κ"
        );
    }
}
