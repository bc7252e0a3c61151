//! Target networks (thesis eq. 3.4): soft and hard updates; and a seeded normal generator for
//! TD3's target policy smoothing. Flattening a store lives in `pour_agent::params`.
use pour_common::stream::Stream;
use rand::Rng;
use rand_distr::StandardNormal;
use tch::nn::VarStore;

/// θᵗ ← τθ + (1 − τ)θᵗ for every variable (thesis eq. 3.4). Both stores must have the same
/// architecture (same names). Host tensors take one fused pass each
/// (`fused::lerp_toward`), others libtorch's operations; the bits are the same.
pub fn soft_update(target: &VarStore, source: &VarStore, tau: f64) {
    let src = source.variables();
    tch::no_grad(|| {
        for (name, mut t) in target.variables() {
            let s = &src[&name];
            if !crate::fused::lerp_toward(&t, s, tau) {
                t.copy_(&(s * tau + &t * (1.0 - tau)));
            }
        }
    });
}

/// [`soft_update`] in libtorch operations only (the formulation the fused loop reproduces).
pub fn soft_update_tensors(target: &VarStore, source: &VarStore, tau: f64) {
    let src = source.variables();
    tch::no_grad(|| {
        for (name, mut t) in target.variables() {
            t.copy_(&(&src[&name] * tau + &t * (1.0 - tau)));
        }
    });
}

/// θᵗ ← θ.
pub fn hard_copy(target: &VarStore, source: &VarStore) {
    soft_update(target, source, 1.0);
}

/// `n` draws of N(0, 1) from `rng` (`rand_distr`'s ziggurat sampler), so noise depends only
/// on the agent's seed.
pub fn normals(rng: &mut Stream, n: usize) -> Vec<f32> {
    (0..n).map(|_| rng.sample(StandardNormal)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use pour_agent::params::flatten;
    use tch::Device;

    /// A store of one 2×3 variable whose row r holds `value · (r + 1)`.
    fn rows(value: f64) -> VarStore {
        let vs = VarStore::new(Device::Cpu);
        let w = vs.root().var("w", &[2, 3], tch::nn::Init::Const(0.0));
        tch::no_grad(|| {
            let mut w = w;
            w.copy_(
                &(tch::Tensor::from_slice(&[1.0f32, 1.0, 1.0, 2.0, 2.0, 2.0]).view([2, 3]) * value),
            );
        });
        vs
    }

    #[test]
    fn soft_update_moves_the_target_by_tau() {
        let target = rows(1.0);
        let source = rows(3.0);
        soft_update(&target, &source, 0.01);
        // row 0: 0.01·3 + 0.99·1 = 1.02; row 1: 0.01·6 + 0.99·2 = 2.04.
        let f = flatten(&target);
        let want = [1.02, 1.02, 1.02, 2.04, 2.04, 2.04];
        for (v, w) in f.iter().zip(want) {
            assert!((v - w).abs() < 1e-6, "{f:?} vs {want:?}");
        }
        hard_copy(&target, &source);
        assert_eq!(flatten(&target), flatten(&source));
    }

    #[test]
    fn the_fused_soft_update_gives_the_tensor_ops_bits() {
        tch::manual_seed(5);
        let make = || {
            let vs = VarStore::new(Device::Cpu);
            let _ = tch::nn::linear(vs.root() / "l", 300, 400, Default::default());
            vs
        };
        let (a, b, source) = (make(), make(), make());
        let mut b = b;
        b.copy(&a).unwrap();
        for tau in [0.01, 0.005, 0.3] {
            soft_update(&a, &source, tau);
            soft_update_tensors(&b, &source, tau);
        }
        assert_ne!(flatten(&a), flatten(&make()), "it moved");
        assert_eq!(flatten(&a), flatten(&b));
    }

    #[test]
    fn normals_have_unit_variance() {
        let mut rng = pour_common::stream::seeded(1);
        let x = normals(&mut rng, 20_000);
        let mean = x.iter().sum::<f32>() / x.len() as f32;
        let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f32>() / x.len() as f32;
        assert!(
            mean.abs() < 0.03 && (var - 1.0).abs() < 0.05,
            "{mean} {var}"
        );
    }
}
