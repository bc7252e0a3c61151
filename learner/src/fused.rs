//! Fused element-wise loops over the memory of CPU tensors: Adam's step and the soft target
//! update, each one pass over its tensors instead of a dozen libtorch operations (each of
//! which allocates its result and walks the memory again). They are the bulk of an update's
//! element-wise work: the critics alone hold ~250,000 parameters.
//!
//! Each loop performs the f32 operations, in the same order, that the tensor-op
//! formulation ([`crate::adam::Adam::step_tensors`], [`crate::target::soft_update_tensors`])
//! asks libtorch for: the scalars are rounded to f32 as libtorch rounds a scalar operand of a
//! float tensor, and Rust does not contract `a * b + c` into a fused multiply-add. The one
//! difference: the loop's square root is correctly rounded, libtorch's vectorised one (MKL's) is
//! one unit in the last place off for ~0.6 % of large tensors' elements. So the soft update gives
//! the same bits, Adam the same within float rounding (tests check both); the tensor-op path
//! stays for other devices.
use tch::{Device, Kind, Tensor};

/// The address of a CPU, contiguous, f32 tensor's first element, or `None` (another device,
/// kind or layout: the caller takes the tensor-op path).
fn host_f32(t: &Tensor) -> Option<(*mut f32, usize)> {
    (t.defined() && t.device() == Device::Cpu && t.kind() == Kind::Float && t.is_contiguous())
        .then(|| (t.data_ptr() as *mut f32, t.numel()))
}

/// Whether every tensor is on the host as contiguous f32 with `n` elements, at distinct
/// addresses.
fn all_host(ts: &[&Tensor], n: usize) -> Option<Vec<*mut f32>> {
    let mut ptrs = Vec::with_capacity(ts.len());
    for t in ts {
        let (p, len) = host_f32(t)?;
        if len != n || ptrs.contains(&p) {
            return None;
        }
        ptrs.push(p);
    }
    Some(ptrs)
}

/// Adam's per-step scalars, rounded to f32 as libtorch rounds a scalar operand.
#[derive(Debug, Clone, Copy)]
pub(crate) struct AdamScalars {
    pub beta1: f32,
    pub one_minus_beta1: f32,
    pub beta2: f32,
    pub one_minus_beta2: f32,
    pub sqrt_bias2: f32,
    pub eps: f32,
    pub step_size: f32,
}

/// One Adam step of `param` from `grad`, updating the moments `m` and `v` in place:
/// `m ← m·β₁ + g·(1−β₁)`, `v ← v·β₂ + (g·g)·(1−β₂)`, `p ← p − (m / (√v / √(1−β₂ᵗ) + ε))·(lr/(1−β₁ᵗ))`.
/// Returns false (and touches nothing) when a tensor is not a host f32 tensor of the
/// parameter's size.
pub(crate) fn adam_step(
    param: &Tensor,
    grad: &Tensor,
    m: &Tensor,
    v: &Tensor,
    c: AdamScalars,
) -> bool {
    let n = param.numel();
    let Some((g, len)) = host_f32(grad) else {
        return false;
    };
    if len != n {
        return false;
    }
    // SAFETY: a live, contiguous f32 buffer of n elements (checked above), read only.
    let g = unsafe { std::slice::from_raw_parts(g as *const f32, n) };
    adam_step_host(param, g, m, v, c)
}

/// [`adam_step`] with the gradient in host memory (the host networks' buffers,
/// [`crate::host`]). Returns false (and touches nothing) when a tensor is not a host f32
/// tensor of `grad`'s size.
pub(crate) fn adam_step_host(
    param: &Tensor,
    grad: &[f32],
    m: &Tensor,
    v: &Tensor,
    c: AdamScalars,
) -> bool {
    let n = grad.len();
    let Some(ptrs) = all_host(&[param, m, v], n) else {
        return false;
    };
    if ptrs.contains(&(grad.as_ptr() as *mut f32)) {
        return false;
    }
    // SAFETY: three distinct, live, contiguous f32 buffers of n elements each (checked above),
    // none of them `grad`'s; libtorch does not touch them while this single-threaded loop
    // runs, and no autograd graph holds them (the step runs after backward, before the next
    // forward).
    let (p, m, v) = unsafe {
        (
            std::slice::from_raw_parts_mut(ptrs[0], n),
            std::slice::from_raw_parts_mut(ptrs[1], n),
            std::slice::from_raw_parts_mut(ptrs[2], n),
        )
    };
    wide(|| adam_loop(p, grad, m, v, c));
    true
}

/// The Adam loop's body; [`wide`] compiles it for the widest vectors the CPU has.
#[inline(always)]
fn adam_loop(p: &mut [f32], g: &[f32], m: &mut [f32], v: &mut [f32], c: AdamScalars) {
    let n = p.len().min(g.len()).min(m.len()).min(v.len());
    let (p, g, m, v) = (&mut p[..n], &g[..n], &mut m[..n], &mut v[..n]);
    for i in 0..n {
        let gi = g[i];
        let mi = m[i] * c.beta1 + gi * c.one_minus_beta1;
        let vi = v[i] * c.beta2 + (gi * gi) * c.one_minus_beta2;
        let denom = vi.sqrt() / c.sqrt_bias2 + c.eps;
        p[i] -= (mi / denom) * c.step_size;
        m[i] = mi;
        v[i] = vi;
    }
}

/// Runs `f` (a loop marked `#[inline(always)]`) compiled for AVX-512 or AVX2 where the CPU
/// has them, else for the baseline (SSE2). The square roots and divisions dominate Adam's
/// loop; SSE2 does four per instruction, AVX-512 sixteen. Every width computes the same
/// correctly rounded IEEE operations, and none contracts a multiply and an add (Rust never
/// does unasked), so the results do not depend on the CPU.
#[inline(always)]
pub(crate) fn wide<F: FnOnce()>(f: F) {
    #[cfg(target_arch = "x86_64")]
    {
        #[target_feature(enable = "avx512f")]
        unsafe fn avx512<F: FnOnce()>(f: F) {
            f()
        }
        #[target_feature(enable = "avx2")]
        unsafe fn avx2<F: FnOnce()>(f: F) {
            f()
        }
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU has the feature (checked just above).
            return unsafe { avx512(f) };
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: as above.
            return unsafe { avx2(f) };
        }
    }
    f()
}

/// `target ← source·τ + target·(1−τ)`, the scalars rounded to f32. Returns false (and touches
/// nothing) when either is not a host f32 tensor of the other's size.
pub(crate) fn lerp_toward(target: &Tensor, source: &Tensor, tau: f64) -> bool {
    let n = target.numel();
    let Some(ptrs) = all_host(&[target, source], n) else {
        return false;
    };
    let (a, b) = (tau as f32, (1.0 - tau) as f32);
    // SAFETY: two distinct, live, contiguous f32 buffers of n elements (checked above), used
    // by nothing else while the loop runs.
    let (t, s) = unsafe {
        (
            std::slice::from_raw_parts_mut(ptrs[0], n),
            std::slice::from_raw_parts(ptrs[1], n),
        )
    };
    wide(|| {
        for (t, s) in t.iter_mut().zip(s) {
            *t = *s * a + *t * b;
        }
    });
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tensors_off_the_host_or_of_other_sizes_are_refused() {
        let a = Tensor::ones([4], (Kind::Float, Device::Cpu));
        let b = Tensor::ones([5], (Kind::Float, Device::Cpu));
        assert!(!lerp_toward(&a, &b, 0.5), "sizes differ");
        let d = Tensor::ones([4], (Kind::Double, Device::Cpu));
        assert!(!lerp_toward(&a, &d, 0.5), "f64");
        let strided = Tensor::ones([4, 2], (Kind::Float, Device::Cpu)).select(1, 0);
        assert!(!lerp_toward(&a, &strided, 0.5), "not contiguous");
        assert!(!lerp_toward(&a, &a, 0.5), "aliased");
        assert_eq!(a.sum(Kind::Float).double_value(&[]), 4.0, "untouched");
        let c = Tensor::from_slice(&[3.0f32, 3.0, 3.0, 3.0]);
        assert!(lerp_toward(&a, &c, 0.5));
        assert_eq!(a.sum(Kind::Float).double_value(&[]), 8.0);
    }
}
