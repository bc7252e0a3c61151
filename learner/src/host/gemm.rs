//! Row-major matrix products on host slices, by MKL's `sgemm` (the BLAS libtorch itself calls
//! for `addmm` on the CPU; `libtorch_cpu.so` exports it). Called directly, a product costs the
//! arithmetic and MKL's packing only: none of libtorch's dispatch, output allocation or autograd
//! bookkeeping, which at batch 64 cost as much again.
use std::os::raw::c_char;

unsafe extern "C" {
    /// The Fortran BLAS single-precision product (column-major), LP64: 32-bit integers, every
    /// argument by reference. `C ← α·op(A)·op(B) + β·C`.
    fn sgemm_(
        transa: *const c_char,
        transb: *const c_char,
        m: *const i32,
        n: *const i32,
        k: *const i32,
        alpha: *const f32,
        a: *const f32,
        lda: *const i32,
        b: *const f32,
        ldb: *const i32,
        beta: *const f32,
        c: *mut f32,
        ldc: *const i32,
    );
}

/// Whether an operand is used as stored or transposed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Op {
    /// As stored.
    N,
    /// Transposed.
    T,
}

/// `c[m×n] ← op(a)·op(b) + beta·c`, every matrix row-major and dense: op(a) is m×k (`a` is
/// stored m×k, or k×m when transposed), op(b) is k×n. `beta` 0 ignores what `c` held.
///
/// Panics when a slice is shorter than its shape needs or a dimension exceeds `i32`: both are
/// programming errors of this crate (the shapes come from the networks, never from input).
#[allow(clippy::too_many_arguments)]
pub(crate) fn gemm(
    m: usize,
    n: usize,
    k: usize,
    a: &[f32],
    op_a: Op,
    b: &[f32],
    op_b: Op,
    beta: f32,
    c: &mut [f32],
) {
    assert!(
        a.len() >= m * k && b.len() >= k * n && c.len() >= m * n,
        "gemm {m}×{k}·{k}×{n}: operands of {}, {}, {} values",
        a.len(),
        b.len(),
        c.len()
    );
    if m == 0 || n == 0 {
        return;
    }
    let dim = |x: usize| i32::try_from(x.max(1)).expect("a matrix dimension fits i32");
    // Row-major C = op(A)·op(B) is column-major Cᵀ = op(B)ᵀ·op(A)ᵀ: the operands swap, and
    // each row-major matrix, read column-major, is its own transpose.
    let (lda, ldb) = (
        dim(if op_a == Op::N { k } else { m }),
        dim(if op_b == Op::N { n } else { k }),
    );
    let flag = |op: Op| (if op == Op::N { b'N' } else { b'T' }) as c_char;
    let (ta, tb) = (flag(op_a), flag(op_b));
    let (mi, ni, ki, ldc) = (dim(m), dim(n), dim(k), dim(n));
    let alpha = 1.0f32;
    if k == 0 {
        // sgemm with k = 0 scales c by beta; say so explicitly.
        c[..m * n].iter_mut().for_each(|x| *x *= beta);
        return;
    }
    // SAFETY: the slices hold at least the m×k, k×n and m×n values the leading dimensions
    // describe (asserted above), `c` is exclusively borrowed, and sgemm_ reads or writes
    // nothing else; every scalar is passed by reference as the Fortran interface expects.
    unsafe {
        sgemm_(
            &tb,
            &ta,
            &ni,
            &mi,
            &ki,
            &alpha,
            b.as_ptr(),
            &ldb,
            a.as_ptr(),
            &lda,
            &beta,
            c.as_mut_ptr(),
            &ldc,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::{Device, Kind, Tensor};

    fn values(t: &Tensor) -> Vec<f32> {
        Vec::<f32>::try_from(t.flatten(0, -1)).unwrap()
    }

    /// Every combination of transposes, with and without accumulation, against libtorch's
    /// matmul.
    #[test]
    fn products_are_libtorchs() {
        tch::manual_seed(1);
        let (m, n, k) = (5, 7, 3);
        for op_a in [Op::N, Op::T] {
            for op_b in [Op::N, Op::T] {
                for beta in [0.0f32, 1.0] {
                    let a = Tensor::randn([m, k], (Kind::Float, Device::Cpu));
                    let b = Tensor::randn([k, n], (Kind::Float, Device::Cpu));
                    let c0 = Tensor::randn([m, n], (Kind::Float, Device::Cpu));
                    let stored = |t: &Tensor, op: Op| match op {
                        Op::N => values(t),
                        Op::T => values(&t.tr().contiguous()),
                    };
                    let mut c = values(&c0);
                    gemm(
                        m as usize,
                        n as usize,
                        k as usize,
                        &stored(&a, op_a),
                        op_a,
                        &stored(&b, op_b),
                        op_b,
                        beta,
                        &mut c,
                    );
                    let want = values(&(a.matmul(&b) + &c0 * beta as f64));
                    for (x, y) in c.iter().zip(&want) {
                        assert!(
                            (x - y).abs() < 1e-5,
                            "{op_a:?} {op_b:?} β {beta}: {x} vs {y}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn an_empty_inner_dimension_scales_by_beta() {
        let mut c = vec![2.0f32; 4];
        gemm(2, 2, 0, &[], Op::N, &[], Op::N, 0.5, &mut c);
        assert_eq!(c, [1.0; 4]);
    }
}
