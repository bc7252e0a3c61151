//! The trained policy in `models/td3-nonvisual-kappa` loads as `actor eval` loads it and acts:
//! within the bounds, and with the forward pass the README writes out for PyTorch (checked here
//! by recomputing it from the safetensors with plain arithmetic).
use std::path::Path;

use pour_agent::Decision;
use pour_agent::checkpoint::load_policy;
use tch::Tensor;

fn dir() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/td3-nonvisual-kappa")
}

type Named = std::collections::HashMap<String, Tensor>;

fn tensor(t: &Named, name: &str) -> Vec<f32> {
    let x = t.get(name).unwrap_or_else(|| panic!("{name} missing"));
    Vec::<f32>::try_from(x.flatten(0, -1)).unwrap()
}

fn linear(w: &[f32], b: &[f32], x: &[f32]) -> Vec<f32> {
    let n = x.len();
    b.iter()
        .enumerate()
        .map(|(o, bo)| bo + (0..n).map(|i| w[o * n + i] * x[i]).sum::<f32>())
        .collect()
}

fn layer_norm(x: &[f32], g: &[f32], b: &[f32]) -> Vec<f32> {
    let n = x.len() as f32;
    let mean = x.iter().sum::<f32>() / n;
    let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f32>() / n;
    x.iter()
        .zip(g.iter().zip(b))
        .map(|(v, (g, b))| (v - mean) / (var + 1e-5).sqrt() * g + b)
        .collect()
}

#[test]
fn the_shipped_policy_loads_acts_within_bounds_and_follows_the_documented_forward_pass() {
    let policy = load_policy(&dir()).expect("models/td3-nonvisual-kappa loads");
    assert_eq!(policy.config().obs, pour_common::ObsMode::NonvisualKappa);
    // The same file as plain named tensors, as PyTorch's safetensors loader sees it.
    let vs: Named = Tensor::read_safetensors(dir().join("policy.safetensors"))
        .unwrap()
        .into_iter()
        .collect();
    let relu = |v: Vec<f32>| v.into_iter().map(|x| x.max(0.0)).collect::<Vec<_>>();
    // θ, ω, Δy, Δz, distance, κ: the start of an episode with 2 cm cubes (κ = 6/0.02/500).
    for obs in [
        [0.0f32, -0.4, -0.2, 0.45, 0.49, 0.6],
        [-0.5, -0.4, -0.25, 0.3, 0.39, 0.4],
    ] {
        let Decision::Continuous(a) = policy.act(&obs).unwrap() else {
            panic!("TD3 acts continuously")
        };
        assert!(a.iter().all(|x| x.abs() <= 0.1 + 1e-6), "{a:?}");
        let h = linear(
            &tensor(&vs, "state.fc1.weight"),
            &tensor(&vs, "state.fc1.bias"),
            &obs[..5],
        );
        let h = relu(layer_norm(
            &h,
            &tensor(&vs, "state.ln1.weight"),
            &tensor(&vs, "state.ln1.bias"),
        ));
        let h = linear(
            &tensor(&vs, "state.fc2.weight"),
            &tensor(&vs, "state.fc2.bias"),
            &h,
        );
        let h = relu(layer_norm(
            &h,
            &tensor(&vs, "state.ln2.weight"),
            &tensor(&vs, "state.ln2.bias"),
        ));
        let pre = linear(&tensor(&vs, "head.weight"), &tensor(&vs, "head.bias"), &h);
        let k = relu(linear(
            &tensor(&vs, "kappa1.weight"),
            &tensor(&vs, "kappa1.bias"),
            &obs[5..],
        ));
        let k = linear(
            &tensor(&vs, "kappa2.weight"),
            &tensor(&vs, "kappa2.bias"),
            &k,
        );
        for i in 0..2 {
            let want = (pre[i] - k[i]).tanh() * 0.1;
            assert!(
                (a[i] - want).abs() < 1e-5,
                "component {i}: {} vs {want}",
                a[i]
            );
        }
    }
}
