//! Parameter plumbing shared by the algorithms: flattening for the weights channel, soft and
//! hard target updates (thesis eq. 3.4), and a seeded normal generator.
use rand::Rng;
use rand::rngs::StdRng;
use tch::nn::VarStore;
use tch::{Kind, Tensor};

use crate::LearnerError;

/// The store's variables sorted by name (a `HashMap` underneath: never zip it unsorted).
pub fn sorted(vs: &VarStore) -> Vec<(String, Tensor)> {
    let mut v: Vec<(String, Tensor)> = vs.variables().into_iter().collect();
    v.sort_by(|a, b| a.0.cmp(&b.0));
    v
}

/// Number of scalar parameters.
pub fn count(vs: &VarStore) -> usize {
    sorted(vs).iter().map(|(_, t)| t.numel()).sum()
}

/// Every parameter, in name order, as one f32 vector (the weights message's payload).
pub fn flatten(vs: &VarStore) -> Vec<f32> {
    let mut out = Vec::with_capacity(count(vs));
    for (_, t) in sorted(vs) {
        let flat = t
            .detach()
            .to_kind(Kind::Float)
            .to_device(tch::Device::Cpu)
            .flatten(0, -1);
        let n = flat.numel();
        let start = out.len();
        out.resize(start + n, 0.0);
        flat.copy_data(&mut out[start..], n);
    }
    out
}

/// Loads a vector made by [`flatten`] on a store of the same architecture.
pub fn load_flat(vs: &VarStore, data: &[f32]) -> Result<(), LearnerError> {
    let expected = count(vs);
    if data.len() != expected {
        return Err(LearnerError::WeightsShape {
            got: data.len(),
            expected,
        });
    }
    if data.iter().any(|x| !x.is_finite()) {
        return Err(LearnerError::NonFinite("weights"));
    }
    let mut offset = 0;
    tch::no_grad(|| {
        for (_, mut t) in sorted(vs) {
            let n = t.numel();
            let src = Tensor::from_slice(&data[offset..offset + n])
                .view(t.size().as_slice())
                .to_device(t.device());
            t.copy_(&src);
            offset += n;
        }
    });
    Ok(())
}

/// θᵗ ← τθ + (1 − τ)θᵗ for every variable (thesis eq. 3.4). Both stores must have the same
/// architecture (same names).
pub fn soft_update(target: &VarStore, source: &VarStore, tau: f64) {
    let src = source.variables();
    tch::no_grad(|| {
        for (name, mut t) in target.variables() {
            let s = &src[&name];
            t.copy_(&(s * tau + &t * (1.0 - tau)));
        }
    });
}

/// θᵗ ← θ.
pub fn hard_copy(target: &VarStore, source: &VarStore) {
    soft_update(target, source, 1.0);
}

/// `n` draws of N(0, 1) from `rng` (Box–Muller), so noise depends only on the agent's seed.
pub fn normals(rng: &mut StdRng, n: usize) -> Vec<f32> {
    (0..n)
        .map(|_| {
            let u1: f64 = rng.random_range(f64::MIN_POSITIVE..1.0);
            let u2: f64 = rng.random();
            ((-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()) as f32
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use tch::Device;

    fn store(value: f64) -> VarStore {
        let vs = VarStore::new(Device::Cpu);
        let root = vs.root();
        let _ = root.var("b", &[3], tch::nn::Init::Const(value));
        let _ = root.var("a", &[2, 2], tch::nn::Init::Const(value * 2.0));
        vs
    }

    #[test]
    fn soft_update_moves_the_target_by_tau() {
        let target = store(1.0);
        let source = store(3.0);
        soft_update(&target, &source, 0.01);
        // b: 0.01·3 + 0.99·1 = 1.02; a: 0.01·6 + 0.99·2 = 2.04.
        let f = flatten(&target);
        assert_eq!(f.len(), 7);
        for (i, v) in f.iter().enumerate() {
            let want = if i < 4 { 2.04 } else { 1.02 };
            assert!((v - want).abs() < 1e-6, "{i}: {v} vs {want}");
        }
        hard_copy(&target, &source);
        assert_eq!(flatten(&target), flatten(&source));
    }

    #[test]
    fn flatten_and_load_round_trip_and_check_the_shape() {
        let a = store(0.5);
        let b = store(0.0);
        load_flat(&b, &flatten(&a)).unwrap();
        assert_eq!(flatten(&b), flatten(&a));
        let err = load_flat(&b, &[0.0; 6]).unwrap_err();
        assert!(err.to_string().contains("6"), "{err}");
        assert!(load_flat(&b, &[f32::NAN; 7]).is_err());
    }

    #[test]
    fn normals_have_unit_variance() {
        let mut rng = StdRng::seed_from_u64(1);
        let x = normals(&mut rng, 20_000);
        let mean = x.iter().sum::<f32>() / x.len() as f32;
        let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f32>() / x.len() as f32;
        assert!(
            mean.abs() < 0.03 && (var - 1.0).abs() < 0.05,
            "{mean} {var}"
        );
    }
}
