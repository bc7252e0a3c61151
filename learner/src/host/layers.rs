//! The layers of the thesis's networks, forward and backward, on host slices: a linear layer
//! (its products by [`gemm`]) and LayerNorm. Each layer reads its parameters in place from the
//! store's tensors ([`Param`]) and writes its gradients into the optimiser's buffers
//! ([`Grads`]), overwriting them: every parameter is used once per backward pass.
use tch::{Device, Kind, Tensor};

use super::HostError;
use super::gemm::{Op, gemm};
use crate::fused::wide;

/// One gradient buffer per optimiser slot, in the optimiser's order, each the slot's size.
pub(crate) type Grads = [Vec<f32>];

/// Where one parameter's values are: `len` f32 values from element `offset` of a host tensor
/// (a whole variable, or one critic's half of the twin's stacked variable), and the optimiser
/// slot its gradient goes to (at the same offset), when it is trained.
pub(crate) struct Param {
    tensor: Tensor,
    offset: usize,
    len: usize,
    grad: Option<usize>,
}

impl Param {
    /// `len` values from `offset` of `tensor`; an error unless the tensor is a contiguous host
    /// f32 tensor that holds them.
    pub(crate) fn new(
        tensor: &Tensor,
        offset: usize,
        len: usize,
        grad: Option<usize>,
    ) -> Result<Param, HostError> {
        let host = tensor.device() == Device::Cpu
            && tensor.kind() == Kind::Float
            && tensor.is_contiguous();
        if !host || offset + len > tensor.numel() {
            return Err(HostError(format!(
                "a {:?} {:?} tensor of {} values does not hold {len} f32 values from {offset}",
                tensor.device(),
                tensor.kind(),
                tensor.numel()
            )));
        }
        Ok(Param {
            tensor: tensor.shallow_clone(),
            offset,
            len,
            grad,
        })
    }

    /// The parameter's values, read in place.
    pub(crate) fn values(&self) -> &[f32] {
        // SAFETY: checked at construction: a contiguous host f32 tensor with at least
        // offset + len values. Its memory lives as long as `self.tensor` (a reference to the
        // same storage), and nothing writes it while a layer reads it: the optimiser and the
        // soft update write parameters only between passes, never during one.
        unsafe {
            std::slice::from_raw_parts(
                (self.tensor.data_ptr() as *const f32).add(self.offset),
                self.len,
            )
        }
    }

    /// Its part of its gradient buffer (none for a parameter that is not trained).
    fn grad<'g>(&self, grads: &'g mut Grads) -> Option<&'g mut [f32]> {
        let g = grads.get_mut(self.grad?)?;
        g.get_mut(self.offset..self.offset + self.len)
    }
}

/// How a linear layer's weight matrix is stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Stored {
    /// `[out, in]`, libtorch's `nn::Linear`.
    OutIn,
    /// `[in, out]`, the twin critics' transposed stack.
    InOut,
}

/// `y = x·Wᵀ + b`, `x` `[rows, input]`, `y` `[rows, output]`.
pub(crate) struct Linear {
    pub(crate) w: Param,
    pub(crate) b: Param,
    pub(crate) input: usize,
    pub(crate) output: usize,
    pub(crate) stored: Stored,
}

impl Linear {
    /// `y ← x·Wᵀ + b` (the bias first, then the product accumulated onto it, as libtorch's
    /// `addmm` asks MKL for it).
    pub(crate) fn forward(&self, x: &[f32], rows: usize, y: &mut [f32]) {
        let (i, o) = (self.input, self.output);
        let b = self.b.values();
        for row in y[..rows * o].chunks_exact_mut(o) {
            row.copy_from_slice(b);
        }
        let op = match self.stored {
            Stored::OutIn => Op::T,
            Stored::InOut => Op::N,
        };
        gemm(rows, o, i, x, Op::N, self.w.values(), op, 1.0, y);
    }

    /// From `dy` (`[rows, output]`) and the forward's input `x`: the weight and bias
    /// gradients into `grads` (when given, for a trained layer), and `dx` (when asked).
    pub(crate) fn backward(
        &self,
        x: &[f32],
        dy: &[f32],
        rows: usize,
        grads: Option<&mut Grads>,
        dx: Option<&mut [f32]>,
    ) {
        let (i, o) = (self.input, self.output);
        if let Some(grads) = grads {
            if let Some(gw) = self.w.grad(grads) {
                match self.stored {
                    Stored::OutIn => gemm(o, i, rows, dy, Op::T, x, Op::N, 0.0, gw),
                    Stored::InOut => gemm(i, o, rows, x, Op::T, dy, Op::N, 0.0, gw),
                }
            }
            if let Some(gb) = self.b.grad(grads) {
                column_sums(dy, rows, o, gb);
            }
        }
        if let Some(dx) = dx {
            let op = match self.stored {
                Stored::OutIn => Op::N,
                Stored::InOut => Op::T,
            };
            gemm(rows, i, o, dy, Op::N, self.w.values(), op, 0.0, dx);
        }
    }
}

/// `out[j] ← Σ_r m[r, j]` over `rows` rows of `cols`.
fn column_sums(m: &[f32], rows: usize, cols: usize, out: &mut [f32]) {
    out[..cols].fill(0.0);
    wide(
        #[inline(always)]
        || {
            for row in m[..rows * cols].chunks_exact(cols) {
                for (o, x) in out.iter_mut().zip(row) {
                    *o += x;
                }
            }
        },
    );
}

/// tch's LayerNorm epsilon.
const LN_EPS: f64 = 1e-5;

/// LayerNorm over each row of `n` values, with its affine parameters: `y = x̂·γ + β`,
/// `x̂ = (x − mean)/√(var + ε)` (biased variance). Keeps x̂ and 1/√(var + ε) for the backward.
pub(crate) struct Norm {
    pub(crate) gamma: Param,
    pub(crate) beta: Param,
    pub(crate) n: usize,
    xhat: Vec<f32>,
    rstd: Vec<f32>,
}

impl Norm {
    pub(crate) fn new(gamma: Param, beta: Param, n: usize) -> Norm {
        Norm {
            gamma,
            beta,
            n,
            xhat: Vec::new(),
            rstd: Vec::new(),
        }
    }

    /// `y ← LN(x)` for `rows` rows. The moments are summed in eight f32 lanes (vectorised;
    /// at these lengths as exact as libtorch's cascade sum), 1/σ computed in f32 as libtorch
    /// does.
    pub(crate) fn forward(&mut self, x: &[f32], rows: usize, y: &mut [f32]) {
        let n = self.n;
        self.xhat.resize(rows * n, 0.0);
        self.rstd.resize(rows, 0.0);
        let (g, b) = (self.gamma.values(), self.beta.values());
        let (xhat, rstds) = (&mut self.xhat, &mut self.rstd);
        wide(
            #[inline(always)]
            || {
                for r in 0..rows {
                    let row = &x[r * n..(r + 1) * n];
                    let mean = lanes(row, row, row, |v, _, _| v) / n as f32;
                    let var = lanes(row, row, row, |v, _, _| (v - mean) * (v - mean)) / n as f32;
                    let rstd = 1.0 / (var + LN_EPS as f32).sqrt();
                    rstds[r] = rstd;
                    let xhat = &mut xhat[r * n..(r + 1) * n];
                    let out = &mut y[r * n..(r + 1) * n];
                    for ((o, h), ((v, g), b)) in out
                        .iter_mut()
                        .zip(xhat.iter_mut())
                        .zip(row.iter().zip(g).zip(b))
                    {
                        *h = (v - mean) * rstd;
                        *o = *h * g + b;
                    }
                }
            },
        );
    }

    /// From `dy`: γ's and β's gradients into `grads` (when given) and `dx`:
    /// `dx = (1/σ)·(g − mean(g) − x̂·mean(g·x̂))` with `g = dy·γ`.
    pub(crate) fn backward(
        &self,
        dy: &[f32],
        rows: usize,
        grads: Option<&mut Grads>,
        dx: &mut [f32],
    ) {
        let n = self.n;
        if let Some(grads) = grads {
            if let Some(gg) = self.gamma.grad(grads) {
                gg.fill(0.0);
                wide(
                    #[inline(always)]
                    || {
                        for (d, h) in dy[..rows * n]
                            .chunks_exact(n)
                            .zip(self.xhat.chunks_exact(n))
                        {
                            for ((g, d), h) in gg.iter_mut().zip(d).zip(h) {
                                *g += d * h;
                            }
                        }
                    },
                );
            }
            if let Some(gb) = self.beta.grad(grads) {
                column_sums(dy, rows, n, gb);
            }
        }
        let gamma = self.gamma.values();
        wide(
            #[inline(always)]
            || {
                for r in 0..rows {
                    let (d, h) = (&dy[r * n..(r + 1) * n], &self.xhat[r * n..(r + 1) * n]);
                    let m1 = lanes(d, gamma, h, |d, g, _| d * g) / n as f32;
                    let m2 = lanes(d, gamma, h, |d, g, h| d * g * h) / n as f32;
                    let rstd = self.rstd[r];
                    let out = &mut dx[r * n..(r + 1) * n];
                    for ((o, h), (d, g)) in out.iter_mut().zip(h).zip(d.iter().zip(gamma)) {
                        *o = rstd * (d * g - m1 - h * m2);
                    }
                }
            },
        );
    }
}

/// `Σ_j f(a_j, b_j, c_j)` in eight interleaved f32 lanes, then the lanes pairwise: a shape the
/// compiler vectorises (a single running sum must stay sequential). At a few hundred values
/// as exact as libtorch's cascade sum.
#[inline(always)]
fn lanes(a: &[f32], b: &[f32], c: &[f32], f: impl Fn(f32, f32, f32) -> f32) -> f32 {
    let n = a.len().min(b.len()).min(c.len());
    let (a, b, c) = (&a[..n], &b[..n], &c[..n]);
    let mut acc = [0.0f32; 8];
    for ((x, y), z) in a
        .chunks_exact(8)
        .zip(b.chunks_exact(8))
        .zip(c.chunks_exact(8))
    {
        for l in 0..8 {
            acc[l] += f(x[l], y[l], z[l]);
        }
    }
    let mut tail = 0.0;
    for j in n / 8 * 8..n {
        tail += f(a[j], b[j], c[j]);
    }
    ((acc[0] + acc[4]) + (acc[2] + acc[6])) + ((acc[1] + acc[5]) + (acc[3] + acc[7])) + tail
}

/// `y ← max(x, 0)`, NaN staying NaN as in libtorch (`f32::max` would turn it into 0 and hide
/// a diverged network from the loss's finiteness check).
pub(crate) fn relu(x: &[f32], y: &mut [f32]) {
    wide(
        #[inline(always)]
        || {
            for (y, x) in y.iter_mut().zip(x) {
                *y = if *x < 0.0 { 0.0 } else { *x };
            }
        },
    );
}

/// `d ← 0` where `y ≤ 0`, else `d` (ReLU's backward from its output, libtorch's
/// `threshold_backward`). Written as a select, not a conditional store, so it vectorises.
pub(crate) fn relu_backward(y: &[f32], d: &mut [f32]) {
    wide(
        #[inline(always)]
        || {
            for (d, y) in d.iter_mut().zip(y) {
                *d = if *y <= 0.0 { 0.0 } else { *d };
            }
        },
    );
}
