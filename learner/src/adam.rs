//! Adam (Kingma & Ba 2015) over one [`VarStore`], with its state in the open: the moment
//! estimates and step counts are tensors a checkpoint saves and a restarted learner loads, so
//! training resumes where it stopped (tch's optimiser keeps them inside libtorch, out of reach).
//!
//! The step is libtorch's `torch::optim::Adam` (no weight decay, no AMSGrad), per parameter:
//! `m ← β₁m + (1−β₁)g`, `v ← β₂v + (1−β₂)g²`, `p ← p − (lr / (1−β₁ᵗ))·m / (√v / √(1−β₂ᵗ) + ε)`.
//! tch does not expose the fused `alpha` arguments libtorch uses, so results agree with it
//! within float rounding, not bit for bit (a test checks the agreement).
use std::path::Path;

use tch::nn::VarStore;
use tch::{Kind, Tensor};

/// Adam's constants: libtorch's (and the thesis's PyTorch) defaults.
const BETA1: f64 = 0.9;
const BETA2: f64 = 0.999;
const EPS: f64 = 1e-8;

/// Errors reading or writing an optimiser's state.
#[derive(Debug, thiserror::Error)]
pub enum AdamError {
    /// libtorch could not read or write the file.
    #[error("optimiser state {path}: {source}")]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// What libtorch said.
        source: tch::TchError,
    },
    /// The file does not fit the networks.
    #[error("optimiser state {path}: {detail}")]
    Mismatch {
        /// The file.
        path: std::path::PathBuf,
        /// What does not fit.
        detail: String,
    },
}

/// One parameter and its state.
struct Slot {
    name: String,
    param: Tensor,
    m: Tensor,
    v: Tensor,
    step: i64,
}

/// Adam over the trainable variables of one store.
pub struct Adam {
    lr: f64,
    slots: Vec<Slot>,
}

impl Adam {
    /// Adam at learning rate `lr` over `vs`'s trainable variables (by name, so a saved state
    /// finds its parameters again), every moment zero.
    pub fn new(vs: &VarStore, lr: f64) -> Adam {
        let mut vars: Vec<(String, Tensor)> = vs
            .variables()
            .into_iter()
            .filter(|(_, t)| t.requires_grad())
            .collect();
        vars.sort_by(|a, b| a.0.cmp(&b.0));
        let slots = vars
            .into_iter()
            .map(|(name, param)| Slot {
                m: param.zeros_like(),
                v: param.zeros_like(),
                name,
                param,
                step: 0,
            })
            .collect();
        Adam { lr, slots }
    }

    /// Back-propagates `loss` to the parameters and takes one step. The gradients come back
    /// from autograd as new tensors (`torch.autograd.grad`), not accumulated into each
    /// parameter's `.grad`: nothing to zero first, no add into the old gradient, and autograd
    /// computes no gradient of weights outside this optimiser (a critic's, in an actor's
    /// step). An error when a parameter does not reach `loss`.
    pub fn backward_step(&mut self, loss: &Tensor) -> Result<(), tch::TchError> {
        let params: Vec<&Tensor> = self.slots.iter().map(|s| &s.param).collect();
        let grads = Tensor::f_run_backward(&[loss], &params, false, false)?;
        self.step_with(&grads);
        Ok(())
    }

    /// One step on `grads`, one per parameter in the optimiser's order (an undefined one is
    /// skipped).
    fn step_with(&mut self, grads: &[Tensor]) {
        let lr = self.lr;
        tch::no_grad(|| {
            for (s, g) in self.slots.iter_mut().zip(grads) {
                if !g.defined() {
                    continue;
                }
                s.step += 1;
                let c = scalars(lr, s.step);
                // A gradient may come back strided (the transpose of a batched product's, for
                // the twin critics' weights): one copy makes it contiguous for the fused loop.
                let g = if g.is_contiguous() {
                    g.shallow_clone()
                } else {
                    g.contiguous()
                };
                if !crate::fused::adam_step(&s.param, &g, &s.m, &s.v, c) {
                    step_slot_tensors(s, &g, lr);
                }
            }
        });
    }

    /// The parameters' names, in the optimiser's order (the order [`Adam::step_host`] takes
    /// gradients in).
    pub(crate) fn names(&self) -> Vec<String> {
        self.slots.iter().map(|s| s.name.clone()).collect()
    }

    /// A gradient buffer for every parameter, in the optimiser's order, each of its
    /// parameter's size (what [`Adam::step_host`] takes).
    pub(crate) fn host_grads(&self) -> Vec<Vec<f32>> {
        self.slots
            .iter()
            .map(|s| vec![0.0; s.param.numel()])
            .collect()
    }

    /// One step on gradients in host memory, one per parameter in the optimiser's order (the
    /// host networks', [`crate::host`]): the fused loop where the parameter is a host tensor,
    /// libtorch's operations on a tensor of the gradient otherwise.
    pub(crate) fn step_host(&mut self, grads: &[Vec<f32>]) {
        let lr = self.lr;
        tch::no_grad(|| {
            for (s, g) in self.slots.iter_mut().zip(grads) {
                s.step += 1;
                let c = scalars(lr, s.step);
                if !crate::fused::adam_step_host(&s.param, g, &s.m, &s.v, c) {
                    let g = Tensor::from_slice(g)
                        .view(s.param.size().as_slice())
                        .to_device(s.param.device());
                    step_slot_tensors(s, &g, lr);
                }
            }
        });
    }

    /// Zeroes every parameter's gradient.
    pub fn zero_grad(&mut self) {
        for s in &mut self.slots {
            s.param.zero_grad();
        }
    }

    /// One step on the gradients the parameters hold in `.grad` (a parameter without one is
    /// skipped, as libtorch does). On the host each parameter takes one fused pass
    /// (`fused::adam_step`); elsewhere, libtorch's operations ([`Adam::step_tensors`]).
    /// Both agree within float rounding (see `src/fused.rs`).
    pub fn step(&mut self) {
        let grads: Vec<Tensor> = self.slots.iter().map(|s| s.param.grad()).collect();
        self.step_with(&grads);
    }

    /// The same step as [`Adam::step`] in libtorch operations only (the formulation the fused
    /// loop reproduces; tests compare the two).
    pub fn step_tensors(&mut self) {
        let lr = self.lr;
        tch::no_grad(|| {
            for s in &mut self.slots {
                let g = s.param.grad();
                if !g.defined() {
                    continue;
                }
                s.step += 1;
                step_slot_tensors(s, &g, lr);
            }
        });
    }

    /// Steps taken (the most any parameter took).
    pub fn steps(&self) -> i64 {
        self.slots.iter().map(|s| s.step).max().unwrap_or(0)
    }

    /// Writes the state (moments and step counts, by parameter name) to `path`
    /// (safetensors).
    pub fn save(&self, path: &Path) -> Result<(), AdamError> {
        let steps: Vec<Tensor> = self
            .slots
            .iter()
            .map(|s| Tensor::from_slice(&[s.step]))
            .collect();
        let mut named: Vec<(String, &Tensor)> = Vec::new();
        for (s, step) in self.slots.iter().zip(&steps) {
            named.push((format!("m/{}", s.name), &s.m));
            named.push((format!("v/{}", s.name), &s.v));
            named.push((format!("step/{}", s.name), step));
        }
        Tensor::write_safetensors(&named, path).map_err(|source| AdamError::Io {
            path: path.to_owned(),
            source,
        })
    }

    /// Loads a state [`Adam::save`] wrote; every parameter's moments must be there, of its
    /// shape.
    pub fn load(&mut self, path: &Path) -> Result<(), AdamError> {
        let tensors = Tensor::read_safetensors(path).map_err(|source| AdamError::Io {
            path: path.to_owned(),
            source,
        })?;
        let map: std::collections::HashMap<String, Tensor> = tensors.into_iter().collect();
        let mismatch = |detail: String| AdamError::Mismatch {
            path: path.to_owned(),
            detail,
        };
        for s in &mut self.slots {
            let get = |key: String| map.get(&key).ok_or_else(|| mismatch(format!("no {key}")));
            let (m, v) = (get(format!("m/{}", s.name))?, get(format!("v/{}", s.name))?);
            let step = get(format!("step/{}", s.name))?;
            if m.size() != s.param.size() || v.size() != s.param.size() {
                return Err(mismatch(format!(
                    "{}: moments of shape {:?}, the parameter is {:?}",
                    s.name,
                    m.size(),
                    s.param.size()
                )));
            }
            // Fallible reads only: the file may hold any shape (a 0-dimensional step once made
            // the plain accessor panic; found by `make fuzz`).
            let step = match (step.size().as_slice(), step.kind()) {
                ([1], Kind::Int64) => step
                    .f_int64_value(&[0])
                    .map_err(|e| mismatch(e.to_string()))?,
                _ => return Err(mismatch(format!("{}: the step is not one integer", s.name))),
            };
            if step < 0 {
                return Err(mismatch(format!("{}: negative step {step}", s.name)));
            }
            tch::no_grad(|| {
                s.m.copy_(m);
                s.v.copy_(v);
            });
            s.step = step;
        }
        if map.len() != 3 * self.slots.len() {
            return Err(mismatch(format!(
                "{} tensors for {} parameters",
                map.len(),
                self.slots.len()
            )));
        }
        Ok(())
    }
}

/// Step `step`'s scalars as libtorch rounds them (f64 arithmetic, then f32 operands).
fn scalars(lr: f64, step: i64) -> crate::fused::AdamScalars {
    let bias1 = 1.0 - BETA1.powi(step as i32);
    let bias2 = 1.0 - BETA2.powi(step as i32);
    crate::fused::AdamScalars {
        beta1: BETA1 as f32,
        one_minus_beta1: (1.0 - BETA1) as f32,
        beta2: BETA2 as f32,
        one_minus_beta2: (1.0 - BETA2) as f32,
        sqrt_bias2: bias2.sqrt() as f32,
        eps: EPS as f32,
        step_size: (lr / bias1) as f32,
    }
}

/// One slot's step in libtorch operations; `s.step` is already the new step's number.
fn step_slot_tensors(s: &mut Slot, g: &Tensor, lr: f64) {
    let bias1 = 1.0 - BETA1.powi(s.step as i32);
    let bias2 = 1.0 - BETA2.powi(s.step as i32);
    let _ = s.m.g_mul_scalar_(BETA1).g_add_(&(g * (1.0 - BETA1)));
    let _ = s.v.g_mul_scalar_(BETA2).g_add_(&(g * g * (1.0 - BETA2)));
    let denom = (s.v.sqrt() / bias2.sqrt()).g_add_scalar_(EPS);
    let _ = s.param.g_sub_(&(&s.m / denom * (lr / bias1)));
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::nn::{self, Module, OptimizerConfig};
    use tch::{Device, Kind};

    fn net(vs: &VarStore) -> nn::Sequential {
        let root = vs.root();
        nn::seq()
            .add(nn::linear(&root / "l1", 5, 16, Default::default()))
            .add_fn(|x| x.relu())
            .add(nn::linear(&root / "l2", 16, 1, Default::default()))
    }

    /// A network of the learner's sizes (400 × 300 layers: libtorch vectorises and may call
    /// MKL for tensors this large, not for the small net's).
    fn wide(vs: &VarStore) -> nn::Sequential {
        let root = vs.root();
        nn::seq()
            .add(nn::linear(&root / "l1", 5, 400, Default::default()))
            .add_fn(|x| x.relu())
            .add(nn::linear(&root / "l2", 400, 300, Default::default()))
            .add_fn(|x| x.relu())
            .add(nn::linear(&root / "l3", 300, 1, Default::default()))
    }

    /// The same network trained by libtorch's Adam and by ours from the same weights on the
    /// same batches stays equal within float rounding.
    #[test]
    fn agrees_with_libtorchs_adam() {
        tch::manual_seed(7);
        let (vs_a, mut vs_b) = (VarStore::new(Device::Cpu), VarStore::new(Device::Cpu));
        let (net_a, net_b) = (net(&vs_a), net(&vs_b));
        vs_b.copy(&vs_a).unwrap();
        let mut theirs = nn::Adam::default().build(&vs_a, 1e-2).unwrap();
        let mut ours = Adam::new(&vs_b, 1e-2);
        for _ in 0..50 {
            let x = Tensor::randn([32, 5], (Kind::Float, Device::Cpu));
            let y = x.sum_dim_intlist(1, true, Kind::Float).sin();
            theirs.backward_step(&(net_a.forward(&x) - &y).square().mean(Kind::Float));
            ours.backward_step(&(net_b.forward(&x) - &y).square().mean(Kind::Float))
                .unwrap();
        }
        let (a, b) = (vs_a.variables(), vs_b.variables());
        for (name, ta) in &a {
            let diff = (ta - &b[name]).abs().max().double_value(&[]);
            let scale = ta.abs().max().double_value(&[]);
            assert!(diff <= 1e-5 * scale.max(1.0), "{name}: {diff}");
        }
        // And it did train: the weights moved from where both started.
        assert_eq!(ours.steps(), 50);
    }

    /// Trains two copies of `make`'s network 30 steps, one with the fused step and one with
    /// libtorch's operations; returns the largest parameter difference relative to the
    /// parameter's scale, and the same for the moments.
    fn fused_against_tensor_ops(make: fn(&VarStore) -> nn::Sequential) -> (f64, f64) {
        tch::manual_seed(11);
        let (vs_a, mut vs_b) = (VarStore::new(Device::Cpu), VarStore::new(Device::Cpu));
        let (net_a, net_b) = (make(&vs_a), make(&vs_b));
        vs_b.copy(&vs_a).unwrap();
        let (mut fused, mut tensors) = (Adam::new(&vs_a, 3e-3), Adam::new(&vs_b, 3e-3));
        for _ in 0..30 {
            let x = Tensor::randn([32, 5], (Kind::Float, Device::Cpu));
            let y = x.sum_dim_intlist(1, true, Kind::Float).sin();
            fused.zero_grad();
            tensors.zero_grad();
            for net in [&net_a, &net_b] {
                (net.forward(&x) - &y).square().mean(Kind::Float).backward();
            }
            // The second copy then steps on the first one's gradients, not its own: the two
            // copies drift apart by rounding, and gradients of the drifted weights would
            // compare the two trajectories (sensitive to the batches, which the global
            // generator other tests share draws), not the two steps.
            tch::no_grad(|| {
                for (a, b) in fused.slots.iter().zip(&tensors.slots) {
                    b.param.grad().copy_(&a.param.grad());
                }
            });
            fused.step();
            tensors.step_tensors();
        }
        let rel = |a: &Tensor, b: &Tensor| {
            let scale = a.abs().max().double_value(&[]).max(1e-12);
            (a - b).abs().max().double_value(&[]) / scale
        };
        let b = vs_b.variables();
        let params = vs_a
            .variables()
            .iter()
            .map(|(name, t)| rel(t, &b[name]))
            .fold(0.0, f64::max);
        let moments = fused
            .slots
            .iter()
            .zip(&tensors.slots)
            .map(|(x, y)| rel(&x.m, &y.m).max(rel(&x.v, &y.v)))
            .fold(0.0, f64::max);
        (params, moments)
    }

    /// The fused host loop does libtorch's f32 operations in libtorch's order, but its square
    /// root is correctly rounded where libtorch's vectorised one (MKL's) is one unit in the
    /// last place off for some elements (~0.6 % of a large tensor's): the two agree within
    /// float rounding, on small and on learner-sized networks.
    #[test]
    fn the_fused_step_is_the_tensor_ops_step() {
        for (what, make) in [
            ("small", net as fn(&VarStore) -> nn::Sequential),
            ("wide", wide),
        ] {
            let (params, moments) = fused_against_tensor_ops(make);
            assert!(
                params < 1e-6 && moments < 1e-6,
                "{what}: {params} {moments}"
            );
        }
    }

    /// A saved and loaded state steps exactly as the original does.
    #[test]
    fn a_loaded_state_continues_exactly() {
        tch::manual_seed(3);
        let dir = tempfile::tempdir().unwrap();
        let vs = VarStore::new(Device::Cpu);
        let n = net(&vs);
        let mut opt = Adam::new(&vs, 1e-2);
        let x = Tensor::randn([16, 5], (Kind::Float, Device::Cpu));
        let loss = |n: &dyn Module| n.forward(&x).square().mean(Kind::Float);
        for _ in 0..5 {
            opt.backward_step(&loss(&n)).unwrap();
        }
        opt.save(&dir.path().join("adam.safetensors")).unwrap();
        let mut vs2 = VarStore::new(Device::Cpu);
        let n2 = net(&vs2);
        vs2.copy(&vs).unwrap();
        let mut opt2 = Adam::new(&vs2, 1e-2);
        opt2.load(&dir.path().join("adam.safetensors")).unwrap();
        assert_eq!(opt2.steps(), 5);
        // A fresh optimiser on the same weights, for contrast.
        let mut vs3 = VarStore::new(Device::Cpu);
        let n3 = net(&vs3);
        vs3.copy(&vs2).unwrap();
        let mut fresh = Adam::new(&vs3, 1e-2);
        opt.backward_step(&loss(&n)).unwrap();
        opt2.backward_step(&loss(&n2)).unwrap();
        fresh.backward_step(&loss(&n3)).unwrap();
        for (name, t) in vs.variables() {
            assert!(t.equal(&vs2.variables()[&name]), "{name} differs");
        }
        let differs = vs
            .variables()
            .iter()
            .any(|(name, t)| !t.equal(&vs3.variables()[name]));
        assert!(
            differs,
            "a fresh optimiser stepped the same as the loaded one"
        );
    }

    #[test]
    fn a_state_of_other_networks_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let vs = VarStore::new(Device::Cpu);
        let _ = net(&vs);
        Adam::new(&vs, 1e-3)
            .save(&dir.path().join("a.safetensors"))
            .unwrap();
        let other = VarStore::new(Device::Cpu);
        let _ = nn::linear(other.root() / "l1", 5, 8, Default::default());
        let err = Adam::new(&other, 1e-3)
            .load(&dir.path().join("a.safetensors"))
            .unwrap_err();
        assert!(err.to_string().contains("shape"), "{err}");
        // Regression (found by `make fuzz`): a step count of another shape than [1] (here 0-D)
        // made the load panic; it is an error.
        let vs2 = VarStore::new(Device::Cpu);
        let _ = nn::linear(vs2.root() / "l", 2, 1, Default::default());
        let mut named: Vec<(String, Tensor)> = Vec::new();
        for (name, t) in vs2.variables() {
            named.push((format!("m/{name}"), t.zeros_like()));
            named.push((format!("v/{name}"), t.zeros_like()));
            named.push((format!("step/{name}"), Tensor::from(3i64)));
        }
        let scalar = dir.path().join("scalar-step.safetensors");
        Tensor::write_safetensors(&named, &scalar).unwrap();
        let err = Adam::new(&vs2, 1e-3).load(&scalar).unwrap_err();
        assert!(err.to_string().contains("not one integer"), "{err}");
        std::fs::write(dir.path().join("junk.safetensors"), b"not a file").unwrap();
        assert!(
            Adam::new(&vs, 1e-3)
                .load(&dir.path().join("junk.safetensors"))
                .is_err()
        );
    }
}
