//! The networks of TD3, DDPG and Double-DQN ([`pour_agent::nets`]) as host computations over
//! their stores' tensors: the same layers, in the same order, with every activation the
//! backward needs kept in buffers reused from one update to the next.
use std::collections::HashMap;

use pour_common::ObsLayout;
use tch::Tensor;
use tch::nn::VarStore;

use super::HostError;
use super::layers::{Grads, Linear, Norm, Param, Stored, relu, relu_backward};

/// Where a network's variables come from.
pub(crate) struct Source<'a> {
    vars: HashMap<String, Tensor>,
    /// Which half of the twin's stacked variables (`[2, …]`, matrices `[in, out]`); `None` for
    /// a plain store (matrices `[out, in]`).
    half: Option<usize>,
    /// The optimiser's parameter names, in its order (`None`: not trained).
    trained: Option<&'a [String]>,
}

impl<'a> Source<'a> {
    /// A plain store: one network, libtorch's layouts.
    pub(crate) fn plain(vs: &VarStore, trained: Option<&'a [String]>) -> Source<'a> {
        Source {
            vars: vs.variables(),
            half: None,
            trained,
        }
    }

    /// Critic `half` (0 or 1) of the twin's stacked store.
    pub(crate) fn twin(vs: &VarStore, half: usize, trained: Option<&'a [String]>) -> Source<'a> {
        Source {
            vars: vs.variables(),
            half: Some(half),
            trained,
        }
    }

    fn has(&self, name: &str) -> bool {
        self.vars.contains_key(name)
    }

    /// Variable `name` (this half of it, for the twin), and its shape without the stack's
    /// leading 2.
    fn param(&self, name: &str) -> Result<(Param, Vec<i64>), HostError> {
        let t = self
            .vars
            .get(name)
            .ok_or_else(|| HostError(format!("no variable {name}")))?;
        let grad = match self.trained {
            None => None,
            Some(names) => Some(
                names
                    .iter()
                    .position(|n| n == name)
                    .ok_or_else(|| HostError(format!("{name} is not in the optimiser")))?,
            ),
        };
        let mut shape = t.size();
        let (offset, len) = match self.half {
            None => (0, t.numel()),
            Some(k) => {
                if shape.first() != Some(&2) {
                    return Err(HostError(format!("{name} is not a stack of two")));
                }
                shape.remove(0);
                (k * t.numel() / 2, t.numel() / 2)
            }
        };
        let p = Param::new(t, offset, len, grad).map_err(|e| HostError(format!("{name}: {e}")))?;
        Ok((p, shape))
    }

    /// Linear layer `prefix` (`prefix.weight`, `prefix.bias`).
    fn linear(&self, prefix: &str) -> Result<Linear, HostError> {
        let (w, shape) = self.param(&format!("{prefix}.weight"))?;
        let (b, _) = self.param(&format!("{prefix}.bias"))?;
        let (stored, input, output) = match (self.half, shape.as_slice()) {
            (None, [o, i]) => (Stored::OutIn, *i as usize, *o as usize),
            (Some(_), [i, o]) => (Stored::InOut, *i as usize, *o as usize),
            _ => return Err(HostError(format!("{prefix}.weight has shape {shape:?}"))),
        };
        if b.values().len() != output {
            return Err(HostError(format!("{prefix}.bias does not fit its weight")));
        }
        Ok(Linear {
            w,
            b,
            input,
            output,
            stored,
        })
    }

    /// LayerNorm `prefix` of `n` values, when the network has it.
    fn norm(&self, prefix: &str, n: usize) -> Result<Option<Norm>, HostError> {
        if !self.has(&format!("{prefix}.weight")) {
            return Ok(None);
        }
        let (gamma, _) = self.param(&format!("{prefix}.weight"))?;
        let (beta, _) = self.param(&format!("{prefix}.bias"))?;
        if gamma.values().len() != n || beta.values().len() != n {
            return Err(HostError(format!("{prefix} does not normalise {n} values")));
        }
        Ok(Some(Norm::new(gamma, beta, n)))
    }
}

/// One branch, fc1 → LN → ReLU → fc2 → LN, with its activations.
struct Branch {
    /// The observation columns it reads; `None` for the state branch (its input is composed by
    /// the network).
    columns: Option<(usize, usize)>,
    fc1: Linear,
    ln1: Option<Norm>,
    fc2: Linear,
    ln2: Option<Norm>,
    x: Vec<f32>,
    z1: Vec<f32>,
    y1: Vec<f32>,
    a1: Vec<f32>,
    z2: Vec<f32>,
    y2: Vec<f32>,
    d1: Vec<f32>,
    d2: Vec<f32>,
}

impl Branch {
    fn new(
        src: &Source,
        name: &str,
        columns: Option<(usize, usize)>,
        input: usize,
    ) -> Result<Branch, HostError> {
        let fc1 = src.linear(&format!("{name}.fc1"))?;
        let fc2 = src.linear(&format!("{name}.fc2"))?;
        if fc1.input != input || fc2.input != fc1.output {
            return Err(HostError(format!(
                "{name}: layers of {}→{} and {}→{}, the branch reads {input}",
                fc1.input, fc1.output, fc2.input, fc2.output
            )));
        }
        Ok(Branch {
            columns,
            ln1: src.norm(&format!("{name}.ln1"), fc1.output)?,
            ln2: src.norm(&format!("{name}.ln2"), fc2.output)?,
            fc1,
            fc2,
            x: Vec::new(),
            z1: Vec::new(),
            y1: Vec::new(),
            a1: Vec::new(),
            z2: Vec::new(),
            y2: Vec::new(),
            d1: Vec::new(),
            d2: Vec::new(),
        })
    }

    fn resize(&mut self, rows: usize) {
        let (i, h1, h2) = (self.fc1.input, self.fc1.output, self.fc2.output);
        for (buf, n) in [
            (&mut self.x, i),
            (&mut self.z1, h1),
            (&mut self.y1, h1),
            (&mut self.a1, h1),
            (&mut self.d1, h1),
            (&mut self.z2, h2),
            (&mut self.y2, h2),
            (&mut self.d2, h2),
        ] {
            buf.resize(rows * n, 0.0);
        }
    }

    /// Copies its observation columns into its input (a camera branch).
    fn read_columns(&mut self, obs: &[f32], obs_dim: usize, rows: usize) {
        if let Some((offset, len)) = self.columns {
            for r in 0..rows {
                let from = &obs[r * obs_dim + offset..r * obs_dim + offset + len];
                self.x[r * len..(r + 1) * len].copy_from_slice(from);
            }
        }
    }

    /// The branch's output (after its second LayerNorm) from its input `x`.
    fn forward(&mut self, rows: usize) {
        self.fc1.forward(&self.x, rows, &mut self.z1);
        match &mut self.ln1 {
            Some(n) => n.forward(&self.z1, rows, &mut self.y1),
            None => self.y1.copy_from_slice(&self.z1),
        }
        relu(&self.y1, &mut self.a1);
        self.fc2.forward(&self.a1, rows, &mut self.z2);
        match &mut self.ln2 {
            Some(n) => n.forward(&self.z2, rows, &mut self.y2),
            None => self.y2.copy_from_slice(&self.z2),
        }
    }

    /// From the gradient of its output: its gradients into `grads` (when given) and its
    /// input's gradient into `dx` (when asked).
    fn backward(
        &mut self,
        dy2: &[f32],
        rows: usize,
        mut grads: Option<&mut Grads>,
        dx: Option<&mut [f32]>,
    ) {
        match &self.ln2 {
            Some(n) => n.backward(dy2, rows, grads.as_deref_mut(), &mut self.d2),
            None => {
                let len = self.d2.len();
                self.d2.copy_from_slice(&dy2[..len]);
            }
        }
        let mut da1 = std::mem::take(&mut self.z1);
        self.fc2.backward(
            &self.a1,
            &self.d2,
            rows,
            grads.as_deref_mut(),
            Some(&mut da1),
        );
        relu_backward(&self.a1, &mut da1);
        match &self.ln1 {
            Some(n) => n.backward(&da1, rows, grads.as_deref_mut(), &mut self.d1),
            None => self.d1.copy_from_slice(&da1),
        }
        // z1 is not needed after the forward (the LayerNorm keeps what it needs): its buffer
        // held da1.
        self.z1 = da1;
        self.fc1.backward(&self.x, &self.d1, rows, grads, dx);
    }
}

/// The branches, summed and rectified: `r = ReLU(Σ branches)`.
struct Trunk {
    branches: Vec<Branch>,
    sum: Vec<f32>,
    r: Vec<f32>,
    width: usize,
}

impl Trunk {
    /// The state branch (reading `state_input` values) and whichever camera branches the
    /// store has.
    fn new(src: &Source, layout: ObsLayout, state_input: usize) -> Result<Trunk, HostError> {
        let mut branches = vec![Branch::new(src, "state", None, state_input)?];
        for (name, offset, len) in [
            ("cam1", layout.cam1_offset(), layout.cam1),
            ("cam2", layout.cam2_offset(), layout.cam2),
        ] {
            if len > 0 {
                branches.push(Branch::new(src, name, Some((offset, len)), len)?);
            }
        }
        let width = branches[0].fc2.output;
        if branches.iter().any(|b| b.fc2.output != width) {
            return Err(HostError("branches of different widths".into()));
        }
        Ok(Trunk {
            branches,
            sum: Vec::new(),
            r: Vec::new(),
            width,
        })
    }

    fn resize(&mut self, rows: usize) {
        for b in &mut self.branches {
            b.resize(rows);
        }
        self.sum.resize(rows * self.width, 0.0);
        self.r.resize(rows * self.width, 0.0);
    }

    /// `r` from the branches' inputs (the state branch's already composed).
    fn forward(&mut self, obs: &[f32], obs_dim: usize, rows: usize) {
        for (i, b) in self.branches.iter_mut().enumerate() {
            b.read_columns(obs, obs_dim, rows);
            b.forward(rows);
            // Summed in branch order, as `h = h + branch` is.
            if i == 0 {
                self.sum.copy_from_slice(&b.y2);
            } else {
                for (s, y) in self.sum.iter_mut().zip(&b.y2) {
                    *s += y;
                }
            }
        }
        relu(&self.sum, &mut self.r);
    }

    /// From `dr` (overwritten: it becomes the sum's gradient): every branch's gradients, and
    /// the state branch's input gradient into `dx` when asked.
    fn backward(
        &mut self,
        dr: &mut [f32],
        rows: usize,
        mut grads: Option<&mut Grads>,
        mut dx: Option<&mut [f32]>,
    ) {
        relu_backward(&self.r, dr);
        for (i, b) in self.branches.iter_mut().enumerate() {
            let dx = if i == 0 { dx.take() } else { None };
            b.backward(dr, rows, grads.as_deref_mut(), dx);
        }
    }

    /// The state branch's input, to compose.
    fn state_input(&mut self) -> &mut [f32] {
        &mut self.branches[0].x
    }
}

/// A critic, (observation, action) → Q, as [`pour_agent::nets::CriticNet::forward`]
/// computes it: the state branch reads the state, κ (with `net.critic_kappa`) and the action
/// over its bound.
pub(crate) struct HostCritic {
    trunk: Trunk,
    head: Linear,
    state: usize,
    kappa: Option<usize>,
    inv_bounds: Vec<f32>,
    obs_dim: usize,
    rows: usize,
    q: Vec<f32>,
    dr: Vec<f32>,
    dx: Vec<f32>,
}

impl HostCritic {
    /// The critic in `src`, for `layout` and actions within `bounds`; `critic_kappa` as the
    /// config says.
    pub(crate) fn new(
        src: &Source,
        layout: ObsLayout,
        bounds: &[f32],
        critic_kappa: bool,
    ) -> Result<HostCritic, HostError> {
        let kappa = (critic_kappa && layout.kappa).then(|| layout.kappa_offset());
        let input = layout.state + usize::from(kappa.is_some()) + bounds.len();
        let trunk = Trunk::new(src, layout, input)?;
        let head = src.linear("head")?;
        if head.input != trunk.width || head.output != 1 {
            return Err(HostError("the critic's head is not width → 1".into()));
        }
        Ok(HostCritic {
            trunk,
            head,
            state: layout.state,
            kappa,
            inv_bounds: bounds.iter().map(|b| 1.0 / b).collect(),
            obs_dim: layout.dim(),
            rows: 0,
            q: Vec::new(),
            dr: Vec::new(),
            dx: Vec::new(),
        })
    }

    fn input_width(&self) -> usize {
        self.state + usize::from(self.kappa.is_some()) + self.inv_bounds.len()
    }

    /// Q for `rows` rows of `obs` `[rows, obs_dim]` and `actions` `[rows, n]` (physical
    /// units), `[rows]`.
    pub(crate) fn forward(&mut self, obs: &[f32], actions: &[f32], rows: usize) -> &[f32] {
        if rows != self.rows {
            self.trunk.resize(rows);
            self.q.resize(rows, 0.0);
            self.dr.resize(rows * self.trunk.width, 0.0);
            self.dx.resize(rows * self.input_width(), 0.0);
            self.rows = rows;
        }
        let (d, s, n, w) = (
            self.obs_dim,
            self.state,
            self.inv_bounds.len(),
            self.input_width(),
        );
        let x = self.trunk.state_input();
        for r in 0..rows {
            let row = &mut x[r * w..(r + 1) * w];
            row[..s].copy_from_slice(&obs[r * d..r * d + s]);
            let mut j = s;
            if let Some(k) = self.kappa {
                row[j] = obs[r * d + k];
                j += 1;
            }
            for (c, inv) in self.inv_bounds.iter().enumerate() {
                row[j + c] = actions[r * n + c] * inv;
            }
        }
        self.trunk.forward(obs, d, rows);
        self.head.forward(&self.trunk.r, rows, &mut self.q);
        &self.q
    }

    /// The last forward's Q.
    pub(crate) fn last_q(&self) -> &[f32] {
        &self.q
    }

    /// From `dq` (`[rows]`, the loss's gradient in the last forward's Q): the critic's
    /// gradients into `grads` (when given) and the actions' gradient into `da` (`[rows, n]`,
    /// when asked).
    pub(crate) fn backward(
        &mut self,
        dq: &[f32],
        mut grads: Option<&mut Grads>,
        da: Option<&mut [f32]>,
    ) {
        let rows = self.rows;
        self.head.backward(
            &self.trunk.r,
            dq,
            rows,
            grads.as_deref_mut(),
            Some(&mut self.dr),
        );
        let want_dx = da.is_some();
        self.trunk.backward(
            &mut self.dr,
            rows,
            grads,
            want_dx.then_some(&mut self.dx[..]),
        );
        if let Some(da) = da {
            let (w, n) = (self.input_width(), self.inv_bounds.len());
            let first = w - n;
            for r in 0..rows {
                for (c, inv) in self.inv_bounds.iter().enumerate() {
                    da[r * n + c] = self.dx[r * w + first + c] * inv;
                }
            }
        }
    }
}

/// The κ branch, κ → 32 → n with a ReLU between.
struct KappaBranch {
    offset: usize,
    fc1: Linear,
    fc2: Linear,
    x: Vec<f32>,
    z1: Vec<f32>,
    a1: Vec<f32>,
    z2: Vec<f32>,
}

/// A network from the observation alone: the deterministic policy of TD3 and DDPG, as
/// [`pour_agent::nets::ActorNet::forward`] computes it (`tanh(head(trunk) − κ branch)·bounds`),
/// or Double-DQN's Q network, as [`pour_agent::nets::QNet::forward`] does (`head(trunk) − κ
/// branch`, one value per discrete action).
pub(crate) struct HostNet {
    trunk: Trunk,
    head: Linear,
    kappa: Option<KappaBranch>,
    /// The actor's bounds (its output is tanh scaled to them); `None`: the Q network's plain
    /// output.
    bounds: Option<Vec<f32>>,
    n: usize,
    state: usize,
    obs_dim: usize,
    rows: usize,
    /// The output before the scaling: tanh's for the actor, the Q values for the Q network.
    tanh: Vec<f32>,
    out: Vec<f32>,
    dpre: Vec<f32>,
    dr: Vec<f32>,
}

impl HostNet {
    /// The actor in `src`, for `layout` and `bounds`.
    pub(crate) fn actor(
        src: &Source,
        layout: ObsLayout,
        bounds: &[f32],
    ) -> Result<HostNet, HostError> {
        HostNet::new(src, layout, bounds.len(), Some(bounds.to_vec()))
    }

    /// The Q network in `src`, for `layout` and `n` discrete actions.
    pub(crate) fn q_net(src: &Source, layout: ObsLayout, n: usize) -> Result<HostNet, HostError> {
        HostNet::new(src, layout, n, None)
    }

    fn new(
        src: &Source,
        layout: ObsLayout,
        n: usize,
        bounds: Option<Vec<f32>>,
    ) -> Result<HostNet, HostError> {
        let trunk = Trunk::new(src, layout, layout.state)?;
        let head = src.linear("head")?;
        if head.input != trunk.width || head.output != n {
            return Err(HostError("the network's head does not fit".into()));
        }
        let kappa = if layout.kappa {
            let (fc1, fc2) = (src.linear("kappa1")?, src.linear("kappa2")?);
            if fc1.input != 1 || fc2.input != fc1.output || fc2.output != n {
                return Err(HostError("the κ branch does not fit".into()));
            }
            Some(KappaBranch {
                offset: layout.kappa_offset(),
                fc1,
                fc2,
                x: Vec::new(),
                z1: Vec::new(),
                a1: Vec::new(),
                z2: Vec::new(),
            })
        } else {
            None
        };
        Ok(HostNet {
            trunk,
            head,
            kappa,
            bounds,
            n,
            state: layout.state,
            obs_dim: layout.dim(),
            rows: 0,
            tanh: Vec::new(),
            out: Vec::new(),
            dpre: Vec::new(),
            dr: Vec::new(),
        })
    }

    /// The outputs for `rows` rows of `obs`, `[rows, n]`: the actions, each within ±its
    /// bound, or the Q values.
    pub(crate) fn forward(&mut self, obs: &[f32], rows: usize) -> &[f32] {
        let (d, s, n) = (self.obs_dim, self.state, self.n);
        if rows != self.rows {
            self.trunk.resize(rows);
            for buf in [&mut self.tanh, &mut self.out, &mut self.dpre] {
                buf.resize(rows * n, 0.0);
            }
            self.dr.resize(rows * self.trunk.width, 0.0);
            if let Some(k) = &mut self.kappa {
                k.x.resize(rows, 0.0);
                k.z1.resize(rows * k.fc1.output, 0.0);
                k.a1.resize(rows * k.fc1.output, 0.0);
                k.z2.resize(rows * n, 0.0);
            }
            self.rows = rows;
        }
        let x = self.trunk.state_input();
        for r in 0..rows {
            x[r * s..(r + 1) * s].copy_from_slice(&obs[r * d..r * d + s]);
        }
        self.trunk.forward(obs, d, rows);
        // The pre-tanh output, kept in `tanh` until the tanh.
        self.head.forward(&self.trunk.r, rows, &mut self.tanh);
        if let Some(k) = &mut self.kappa {
            for r in 0..rows {
                k.x[r] = obs[r * d + k.offset];
            }
            k.fc1.forward(&k.x, rows, &mut k.z1);
            relu(&k.z1, &mut k.a1);
            k.fc2.forward(&k.a1, rows, &mut k.z2);
            for (p, z) in self.tanh.iter_mut().zip(&k.z2) {
                *p -= z;
            }
        }
        let Some(bounds) = &self.bounds else {
            return &self.tanh;
        };
        for (i, t) in self.tanh.iter_mut().enumerate() {
            *t = t.tanh();
            self.out[i] = *t * bounds[i % n];
        }
        &self.out
    }

    /// From `da` (`[rows, n]`, the loss's gradient in the last forward's outputs): the
    /// network's gradients into `grads`.
    pub(crate) fn backward(&mut self, da: &[f32], grads: &mut Grads) {
        let (rows, n) = (self.rows, self.n);
        match &self.bounds {
            Some(bounds) => {
                for (i, d) in self.dpre.iter_mut().enumerate() {
                    let t = self.tanh[i];
                    *d = (da[i] * bounds[i % n]) * (1.0 - t * t);
                }
            }
            None => self.dpre.copy_from_slice(&da[..rows * n]),
        }
        self.head.backward(
            &self.trunk.r,
            &self.dpre,
            rows,
            Some(grads),
            Some(&mut self.dr),
        );
        self.trunk.backward(&mut self.dr, rows, Some(grads), None);
        if let Some(k) = &mut self.kappa {
            // pre = head − κ branch: the branch's output gradient is −dpre (kept in z2, which
            // the backward does not need).
            for (z, d) in k.z2.iter_mut().zip(&self.dpre) {
                *z = -d;
            }
            // z1 becomes a1's gradient, then z1's (ReLU's backward reads a1).
            k.fc2
                .backward(&k.a1, &k.z2, rows, Some(grads), Some(&mut k.z1));
            relu_backward(&k.a1, &mut k.z1);
            k.fc1.backward(&k.x, &k.z1, rows, Some(grads), None);
        }
    }
}
