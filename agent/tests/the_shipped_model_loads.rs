//! The trained policies in `models/td3-nonvisual-kappa` and `models/td3-amount` load as `actor eval` loads it and acts:
//! within the bounds, and with the forward pass the README writes out for PyTorch (checked here
//! by recomputing it from the safetensors with plain arithmetic).
use std::path::Path;

use pour_agent::Decision;
use pour_agent::checkpoint::load_policy;
use tch::Tensor;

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

/// The README's forward pass for `obs` with the state branch reading its first `state` values
/// and the κ branch the last, the outputs scaled by `bounds`.
fn documented_forward(vs: &Named, obs: &[f32], state: usize, bounds: &[f32]) -> Vec<f32> {
    let relu = |v: Vec<f32>| v.into_iter().map(|x| x.max(0.0)).collect::<Vec<_>>();
    let h = linear(
        &tensor(vs, "state.fc1.weight"),
        &tensor(vs, "state.fc1.bias"),
        &obs[..state],
    );
    let h = relu(layer_norm(
        &h,
        &tensor(vs, "state.ln1.weight"),
        &tensor(vs, "state.ln1.bias"),
    ));
    let h = linear(
        &tensor(vs, "state.fc2.weight"),
        &tensor(vs, "state.fc2.bias"),
        &h,
    );
    let h = relu(layer_norm(
        &h,
        &tensor(vs, "state.ln2.weight"),
        &tensor(vs, "state.ln2.bias"),
    ));
    let pre = linear(&tensor(vs, "head.weight"), &tensor(vs, "head.bias"), &h);
    let k = relu(linear(
        &tensor(vs, "kappa1.weight"),
        &tensor(vs, "kappa1.bias"),
        &obs[state..],
    ));
    let k = linear(&tensor(vs, "kappa2.weight"), &tensor(vs, "kappa2.bias"), &k);
    bounds
        .iter()
        .enumerate()
        .map(|(i, b)| (pre[i] - k[i]).tanh() * b)
        .collect()
}

fn check_model(name: &str, mode: pour_common::ObsMode, observations: &[Vec<f32>], bounds: &[f32]) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../models")
        .join(name);
    let policy = load_policy(&dir).unwrap_or_else(|e| panic!("models/{name} loads: {e}"));
    assert_eq!(policy.config().obs, mode);
    // The same file as plain named tensors, as PyTorch's safetensors loader sees it.
    let vs: Named = Tensor::read_safetensors(dir.join("policy.safetensors"))
        .unwrap()
        .into_iter()
        .collect();
    let state = mode.layout().state;
    for obs in observations {
        let Decision::Continuous(a) = policy.act(obs).unwrap() else {
            panic!("TD3 acts continuously")
        };
        assert_eq!(a.len(), bounds.len());
        let want = documented_forward(&vs, obs, state, bounds);
        for i in 0..bounds.len() {
            assert!(a[i].abs() <= bounds[i] + 1e-6, "{a:?}");
            assert!(
                (a[i] - want[i]).abs() < 1e-5 * bounds[i] / 0.1,
                "{name} component {i}: {} vs {}",
                a[i],
                want[i]
            );
        }
    }
}

#[test]
fn the_shipped_policy_loads_acts_within_bounds_and_follows_the_documented_forward_pass() {
    // θ, ω, Δy, Δz, distance, κ: the start of an episode with 2 cm cubes (κ = 6/0.02/500).
    check_model(
        "td3-nonvisual-kappa",
        pour_common::ObsMode::NonvisualKappa,
        &[
            vec![0.0f32, -0.4, -0.2, 0.45, 0.49, 0.6],
            vec![-0.5, -0.4, -0.25, 0.3, 0.39, 0.4],
        ],
        &[0.1, 0.1],
    );
}

#[test]
fn the_shipped_amount_policy_follows_the_documented_forward_pass() {
    // θ, ω, Δy, Δz, s, R/40, box/40, cup/40, κ/500: asked for 12 of 40, before and mid-pour.
    check_model(
        "td3-amount",
        pour_common::ObsMode::Amount,
        &[
            vec![0.0f32, -0.4, -0.2, 0.45, 0.49, 0.3, 0.0, 1.0, 0.6],
            vec![-1.6, -0.2, 0.0, 0.3, 0.3, 0.3, 0.2, 0.7, 0.48],
        ],
        &[0.1, 0.1, 1.0],
    );
}
