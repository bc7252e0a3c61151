//! TD3's twin critics as one batched network: every layer's two weight matrices stacked into
//! one tensor, so each layer of both critics is one batched matrix product (`baddbmm`) and one
//! LayerNorm, forward and backward, instead of two of each. Same mathematics as two
//! [`pour_agent::nets::CriticNet`]s (a test compares them); half the libtorch operations,
//! which at batch 64 cost as much as the arithmetic.
//!
//! The stacked weights are kept transposed, `[2, in, out]`, the layout the batched product
//! reads: their gradients then come back contiguous, ready for the fused Adam step (the
//! transpose of a `[2, out, in]` gradient cost a strided copy per layer per update, ~6 % of
//! the update under `perf`).
//!
//! The checkpoint format does not change: the critics' own store (`q1.…`, `q2.…`, each
//! `[out, in]`) is what is saved and loaded. [`TwinCritic::write_to`] copies the twin into it
//! before a save, [`TwinCritic::read_from`] back after a load.
use pour_common::ObsLayout;
use tch::nn::VarStore;
use tch::{Kind, Tensor};

/// tch's LayerNorm default.
const LN_EPS: f64 = 1e-5;

/// One stacked linear layer: weight `[2, in, out]` (transposed), bias `[2, 1, out]` (the
/// shapes `baddbmm` takes as they are). The views a forward needs are made at each forward: a
/// view kept from construction would turn into a generic strided copy in autograd once its
/// base is written in place (a checkpoint load).
struct Linear2 {
    weight_t: Tensor,
    bias: Tensor,
}

impl Linear2 {
    /// `x` `[2, B, in]` (or `[B, in]`, shared by both critics) → `[2, B, out]`.
    fn forward(&self, x: &Tensor) -> Tensor {
        let x = if x.dim() == 2 {
            let s = x.size();
            x.expand([2, s[0], s[1]], false)
        } else {
            x.shallow_clone()
        };
        self.bias.baddbmm(&x, &self.weight_t, 1.0, 1.0)
    }

    /// Critic `k`'s layer alone: `[B, in]` → `[B, out]`.
    fn forward_one(&self, k: i64, x: &Tensor) -> Tensor {
        self.bias.get(k).addmm(x, &self.weight_t.get(k))
    }
}

/// A stacked LayerNorm's affine parameters, `[2, 1, n]` each.
struct Norm2 {
    n: i64,
    gamma: Tensor,
    beta: Tensor,
}

impl Norm2 {
    fn forward(&self, x: &Tensor) -> Tensor {
        let h = x.layer_norm([self.n], None::<&Tensor>, None::<&Tensor>, LN_EPS, false);
        self.beta.addcmul(&h, &self.gamma)
    }

    fn forward_one(&self, k: i64, x: &Tensor) -> Tensor {
        x.layer_norm(
            [self.n],
            Some(&self.gamma.get(k).get(0)),
            Some(&self.beta.get(k).get(0)),
            LN_EPS,
            false,
        )
    }
}

/// One branch (fc1 → LN → ReLU → fc2 → LN) of both critics.
struct Branch2 {
    /// Where the branch reads the observation (the state branch reads its own input).
    input: Option<(i64, i64)>,
    fc1: Linear2,
    ln1: Option<Norm2>,
    fc2: Linear2,
    ln2: Option<Norm2>,
}

impl Branch2 {
    /// Both critics (`k` `None`) or critic `k` alone.
    fn pre(&self, k: Option<i64>, x: &Tensor) -> Tensor {
        let lin = |l: &Linear2, x: &Tensor| match k {
            None => l.forward(x),
            Some(k) => l.forward_one(k, x),
        };
        let norm = |n: &Option<Norm2>, x: Tensor| match (n, k) {
            (None, _) => x,
            (Some(n), None) => n.forward(&x),
            (Some(n), Some(k)) => n.forward_one(k, &x),
        };
        let h = norm(&self.ln1, lin(&self.fc1, x));
        norm(&self.ln2, lin(&self.fc2, &h.relu()))
    }
}

/// Errors building the twin from a critics' store.
#[derive(Debug, thiserror::Error)]
#[error("twin critics: {0}")]
pub struct TwinError(String);

/// Both critics of TD3 as one batched network.
pub struct TwinCritic {
    store: VarStore,
    state_dim: i64,
    kappa: Option<i64>,
    inv_bounds: Tensor,
    branches: Vec<Branch2>,
    head: Linear2,
}

/// The per-critic name of a twin variable and whether it is a weight matrix (stored
/// transposed in the twin).
fn is_matrix(name: &str) -> bool {
    name.ends_with(".weight") && !name.contains(".ln")
}

/// `critics`' variables `q1.<rest>` and `q2.<rest>`, by `rest`, sorted; an error unless the
/// store is two critics of one architecture.
fn pairs(critics: &VarStore) -> Result<Vec<(String, Tensor, Tensor)>, TwinError> {
    let vars = critics.variables();
    let mut names: Vec<&String> = vars.keys().filter(|n| n.starts_with("q1.")).collect();
    names.sort();
    if names.is_empty() || vars.len() != 2 * names.len() {
        return Err(TwinError(format!(
            "{} variables, not two critics' q1.… and q2.…",
            vars.len()
        )));
    }
    names
        .into_iter()
        .map(|name| {
            let rest = name[3..].to_owned();
            let q1 = vars[name].shallow_clone();
            let q2 = vars
                .get(&format!("q2.{rest}"))
                .filter(|q2| q2.size() == q1.size())
                .ok_or_else(|| TwinError(format!("q2.{rest} missing or of another shape")))?
                .shallow_clone();
            Ok((rest, q1, q2))
        })
        .collect()
}

impl TwinCritic {
    /// Stacks the critics `q1.…` and `q2.…` of `critics` (two
    /// [`pour_agent::nets::CriticNet`]s of one architecture) into one network, starting from
    /// their weights. `layout`, `bounds` and `critic_kappa` are the critics' own.
    pub fn stack(
        critics: &VarStore,
        layout: ObsLayout,
        bounds: &[f32],
        critic_kappa: bool,
    ) -> Result<TwinCritic, TwinError> {
        let store = VarStore::new(critics.device());
        let mut stacked = std::collections::HashMap::new();
        for (rest, q1, q2) in pairs(critics)? {
            let both = Tensor::stack(&[q1.detach(), q2.detach()], 0);
            let both = if is_matrix(&rest) {
                both.transpose(1, 2).contiguous()
            } else {
                both.unsqueeze(1)
            };
            let mut parts: Vec<&str> = rest.split('.').collect();
            let leaf = parts.pop().unwrap_or(&rest);
            let path = parts.iter().fold(store.root(), |p, part| p / *part);
            stacked.insert(rest.clone(), path.var_copy(leaf, &both));
        }
        let take = |name: String| -> Result<Tensor, TwinError> {
            stacked
                .get(&name)
                .map(Tensor::shallow_clone)
                .ok_or_else(|| TwinError(format!("no {name}")))
        };
        let linear = |p: &str| -> Result<Linear2, TwinError> {
            Ok(Linear2 {
                weight_t: take(format!("{p}.weight"))?,
                bias: take(format!("{p}.bias"))?,
            })
        };
        let norm = |p: &str| -> Result<Option<Norm2>, TwinError> {
            if !stacked.contains_key(&format!("{p}.weight")) {
                return Ok(None);
            }
            let gamma = take(format!("{p}.weight"))?;
            Ok(Some(Norm2 {
                n: gamma.size()[2],
                gamma,
                beta: take(format!("{p}.bias"))?,
            }))
        };
        let mut branches = Vec::new();
        for (name, input) in [
            ("state", None),
            (
                "cam1",
                Some((layout.cam1_offset() as i64, layout.cam1 as i64)),
            ),
            (
                "cam2",
                Some((layout.cam2_offset() as i64, layout.cam2 as i64)),
            ),
        ] {
            if !stacked.contains_key(&format!("{name}.fc1.weight")) {
                continue;
            }
            branches.push(Branch2 {
                input,
                fc1: linear(&format!("{name}.fc1"))?,
                ln1: norm(&format!("{name}.ln1"))?,
                fc2: linear(&format!("{name}.fc2"))?,
                ln2: norm(&format!("{name}.ln2"))?,
            });
        }
        let inv: Vec<f32> = bounds.iter().map(|b| 1.0 / b).collect();
        Ok(TwinCritic {
            state_dim: layout.state as i64,
            kappa: (critic_kappa && layout.kappa).then(|| layout.kappa_offset() as i64),
            inv_bounds: Tensor::from_slice(&inv).to_device(critics.device()),
            head: linear("head")?,
            branches,
            store,
        })
    }

    /// The stacked parameters (what the optimiser and the soft update work on).
    pub fn store(&self) -> &VarStore {
        &self.store
    }

    /// Copies the twin's weights into `critics` (the per-critic store it was stacked from),
    /// for a checkpoint.
    pub fn write_to(&self, critics: &VarStore) -> Result<(), TwinError> {
        self.copy_halves(critics, false)
    }

    /// Copies `critics`' weights (just loaded from a checkpoint) into the twin.
    pub fn read_from(&self, critics: &VarStore) -> Result<(), TwinError> {
        self.copy_halves(critics, true)
    }

    /// Copies between each per-critic variable and its half of the stack, seen in the
    /// per-critic shape (a view: writing it writes the stack): into the twin, or out of it.
    fn copy_halves(&self, critics: &VarStore, into_twin: bool) -> Result<(), TwinError> {
        let twin = self.store.variables();
        tch::no_grad(|| {
            for (rest, q1, q2) in pairs(critics)? {
                let both = twin
                    .get(&rest)
                    .ok_or_else(|| TwinError(format!("no {rest}")))?;
                for (k, mut per) in [(0, q1), (1, q2)] {
                    let mut half = if is_matrix(&rest) {
                        both.get(k).transpose(0, 1)
                    } else {
                        both.get(k).get(0)
                    };
                    let done = if into_twin {
                        half.f_copy_(&per)
                    } else {
                        per.f_copy_(&half)
                    };
                    done.map_err(|e| TwinError(format!("{rest}: {e}")))?;
                }
            }
            Ok(())
        })
    }

    /// The critics' input: the state, κ where the critics read it, the action over its bound.
    fn input(&self, obs: &Tensor, action: &Tensor) -> Tensor {
        let a = action * &self.inv_bounds;
        let state = obs.narrow(1, 0, self.state_dim);
        match self.kappa {
            Some(k) => Tensor::cat(&[state, obs.narrow(1, k, 1), a], 1),
            None => Tensor::cat(&[state, a], 1),
        }
    }

    /// Both critics (`k` `None`, → `[2, B]`) or critic `k` alone (→ `[B]`).
    fn run(&self, k: Option<i64>, obs: &Tensor, action: &Tensor) -> Tensor {
        let x = self.input(obs, action);
        let mut h: Option<Tensor> = None;
        for b in &self.branches {
            let out = match b.input {
                None => b.pre(k, &x),
                Some((offset, len)) => b.pre(k, &obs.narrow(1, offset, len)),
            };
            h = Some(match h {
                None => out,
                Some(sum) => sum + out,
            });
        }
        let h = h.expect("a critic has a state branch").relu();
        match k {
            None => self.head.forward(&h).squeeze_dim(2),
            Some(k) => self.head.forward_one(k, &h).squeeze_dim(1),
        }
    }

    /// `[B, obs_dim]`, `[B, n]` (physical units) → `[2, B]`: row k is critic k+1's Q, as
    /// [`pour_agent::nets::CriticNet::forward`] computes it.
    pub fn forward(&self, obs: &Tensor, action: &Tensor) -> Tensor {
        self.run(None, obs, action)
    }

    /// The first critic's Q alone, `[B]` (the actor's objective).
    pub fn forward_first(&self, obs: &Tensor, action: &Tensor) -> Tensor {
        self.run(Some(0), obs, action)
    }
}

/// The mean of `q` `[2, B]`'s first row (the first critic's batch mean, as reported).
pub fn first_mean(q: &Tensor) -> f32 {
    q.get(0).detach().mean(Kind::Float).double_value(&[]) as f32
}

#[cfg(test)]
mod tests {
    use super::*;
    use pour_agent::nets::CriticNet;
    use pour_common::ObsMode;
    use pour_common::config::NetConfig;
    use tch::Device;

    /// Two critics built the TD3 way, two other ones (another seed), and a batch.
    fn critics(
        mode: ObsMode,
        cfg: &NetConfig,
    ) -> (VarStore, VarStore, [CriticNet; 2], Tensor, Tensor) {
        let layout = mode.layout();
        let bounds = vec![0.1; mode.action_dim()];
        let mut rng = pour_common::stream::seeded(3);
        let vs = VarStore::new(Device::Cpu);
        let nets = [
            CriticNet::new(&(vs.root() / "q1"), layout, &bounds, cfg, &mut rng),
            CriticNet::new(&(vs.root() / "q2"), layout, &bounds, cfg, &mut rng),
        ];
        let other = VarStore::new(Device::Cpu);
        let mut rng = pour_common::stream::seeded(4);
        let _ = [
            CriticNet::new(&(other.root() / "q1"), layout, &bounds, cfg, &mut rng),
            CriticNet::new(&(other.root() / "q2"), layout, &bounds, cfg, &mut rng),
        ];
        tch::manual_seed(4);
        let obs = Tensor::rand([64, layout.dim() as i64], (Kind::Float, Device::Cpu)) - 0.5;
        let act = (Tensor::rand([64, bounds.len() as i64], (Kind::Float, Device::Cpu)) - 0.5) * 0.2;
        (vs, other, nets, obs, act)
    }

    /// The batched twin computes both critics' Q values, in every observation mode (camera
    /// branches, κ for the critics, no LayerNorm), within float rounding: the twin is one of
    /// the three definitions of the networks (`learner/README.md`).
    #[test]
    fn the_twin_computes_both_critics() {
        // Every mode with the default options, then κ for the critics and no LayerNorm.
        let defaults = ObsMode::ALL.iter().map(|&mode| (mode, false, true));
        for (mode, critic_kappa, layer_norm) in defaults.chain([
            (ObsMode::NonvisualKappa, true, true),
            (ObsMode::Nonvisual, false, false),
        ]) {
            let cfg = NetConfig {
                critic_kappa,
                layer_norm,
                output_init: 0.0,
                ..NetConfig::default()
            };
            let (vs, _, nets, obs, act) = critics(mode, &cfg);
            let want = Tensor::stack(
                &[nets[0].forward(&obs, &act), nets[1].forward(&obs, &act)],
                0,
            );
            let bounds = vec![0.1; mode.action_dim()];
            let twin = TwinCritic::stack(&vs, mode.layout(), &bounds, critic_kappa).unwrap();
            let got = twin.forward(&obs, &act);
            let diff = (&got - &want).abs().max().double_value(&[]);
            assert!(
                diff < 1e-5,
                "{mode:?} κ {critic_kappa} LN {layer_norm}: {diff}"
            );
            let first = twin.forward_first(&obs, &act);
            let diff = (&first - &want.get(0)).abs().max().double_value(&[]);
            assert!(
                diff < 1e-5,
                "{mode:?} κ {critic_kappa} LN {layer_norm}: Q1 {diff}"
            );
        }
    }

    /// The twin writes its weights into the per-critic store (a save reads that) and reads
    /// them back from it (a load writes that), transposing the matrices both ways.
    #[test]
    fn the_twin_round_trips_through_the_critics_store() {
        let cfg = NetConfig::default();
        let (vs, other, _, obs, act) = critics(ObsMode::NonvisualKappa, &cfg);
        let layout = ObsMode::NonvisualKappa.layout();
        let twin = TwinCritic::stack(&vs, layout, &[0.1, 0.1], false).unwrap();
        let w = &twin.store().variables()["head.weight"];
        assert_eq!(w.size(), [2, 300, 1], "matrices are stored transposed");
        tch::no_grad(|| {
            let _ = w.shallow_clone().fill_(0.25);
        });
        twin.write_to(&vs).unwrap();
        let per = vs.variables();
        assert_eq!(per["q2.head.weight"].size(), [1, 300]);
        assert_eq!(per["q2.head.weight"].min().double_value(&[]), 0.25);
        // Reading another critics' weights in makes the twin compute those critics.
        let before = twin.forward(&obs, &act);
        twin.read_from(&other).unwrap();
        let fresh = TwinCritic::stack(&other, layout, &[0.1, 0.1], false).unwrap();
        assert!(twin.forward(&obs, &act).equal(&fresh.forward(&obs, &act)));
        assert!(!twin.forward(&obs, &act).equal(&before));
    }

    #[test]
    fn a_store_that_is_not_two_critics_is_refused() {
        let vs = VarStore::new(Device::Cpu);
        let _ = tch::nn::linear(vs.root() / "q1" / "head", 3, 1, Default::default());
        let err = TwinCritic::stack(&vs, ObsMode::Nonvisual.layout(), &[0.1, 0.1], false)
            .err()
            .unwrap();
        assert!(err.to_string().contains("not two critics"), "{err}");
    }
}
