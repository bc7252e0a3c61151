//! Parameter plumbing shared by acting and learning: a store's variables in a fixed order, and
//! flattening them for the weights channel and back.
use tch::nn::VarStore;
use tch::{Kind, Tensor};

use crate::AgentError;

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
pub fn load_flat(vs: &VarStore, data: &[f32]) -> Result<(), AgentError> {
    let expected = count(vs);
    if data.len() != expected {
        return Err(AgentError::WeightsShape {
            got: data.len(),
            expected,
        });
    }
    if data.iter().any(|x| !x.is_finite()) {
        return Err(AgentError::NonFinite("weights"));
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

/// A tensor's values as a Vec (any shape, flattened; copied to the CPU).
pub fn to_vec(t: &Tensor) -> Vec<f32> {
    let t = t.detach().to_device(tch::Device::Cpu).flatten(0, -1);
    let n = t.numel();
    let mut v = vec![0.0f32; n];
    t.copy_data(&mut v, n);
    v
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::Device;

    fn store(value: f64) -> VarStore {
        let vs = VarStore::new(Device::Cpu);
        let root = vs.root();
        let _ = root.var("b", &[3], tch::nn::Init::Const(value));
        let _ = root.var("a", &[2, 2], tch::nn::Init::Const(value * 2.0));
        vs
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
}
