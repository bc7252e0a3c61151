//! The ONNX export (`actor export`, `pour_actor::export`) computes what the Rust policy computes:
//! every algorithm and observation mode, run through ONNX Runtime (the reference runtime, from
//! Rust with `ort`; the library comes from `deploy/onnxruntime.sh`) on observations of a real
//! episode, batched, matches the policy's own actions (and Double-DQN's Q values, arg-max and
//! table action) within 1e-5; so do the shipped models, and the file `actor export` writes.

use std::sync::OnceLock;

use ort::environment::Environment;
use ort::session::Session;
use ort::value::Tensor;
use pour_actor::export::episode_samples;
use pour_actor::worker::Chooser;
use pour_agent::Policy;
use pour_common::{Algo, ObsMode, RunConfig};

mod support;
use support::model;

/// ONNX Runtime, opened once per test binary from the library `deploy/onnxruntime.sh`
/// installs (`POUR_ONNXRUNTIME`, set by `.cargo/config.toml`).
fn runtime() -> &'static Environment {
    static ENV: OnceLock<Environment> = OnceLock::new();
    ENV.get_or_init(|| {
        let lib = std::env::var("POUR_ONNXRUNTIME").unwrap_or_else(|_| {
            concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../onnxruntime/lib/libonnxruntime.so"
            )
            .into()
        });
        ort::init_from(&lib)
            .unwrap_or_else(|e| panic!("ONNX Runtime at {lib}: {e} (run deploy/onnxruntime.sh)"))
            .build()
            .unwrap()
    })
}

/// The model's outputs on `batch` (one row per observation), each flattened, integers as f32.
fn run_onnx(model: &[u8], batch: &[Vec<f32>]) -> Vec<Vec<f32>> {
    let (n, dim) = (batch.len(), batch[0].len());
    let mut session = Session::builder(runtime())
        .unwrap()
        .commit_from_memory(model)
        .unwrap();
    let data: Vec<f32> = batch.iter().flatten().copied().collect();
    let input = Tensor::from_array(([n, dim], data)).unwrap();
    let out = session.run(ort::inputs!["observation" => input]).unwrap();
    out.values()
        .map(|v| match v.try_extract_tensor::<f32>() {
            Ok((_, x)) => x.to_vec(),
            Err(_) => {
                let (_, x) = v.try_extract_tensor::<i64>().unwrap();
                x.iter().map(|&i| i as f32).collect()
            }
        })
        .collect()
}

fn close(what: &str, a: &[f32], b: &[f32]) {
    assert_eq!(a.len(), b.len(), "{what}: lengths");
    let worst = a
        .iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0f32, f32::max);
    assert!(worst <= 1e-5, "{what}: ONNX and Rust differ by {worst}");
}

/// Exports `policy`, plays an episode with it in `config`'s environment, and checks the model
/// against the policy on every observation of it.
fn check(config: &RunConfig, policy: Policy, steps: usize) -> usize {
    let what = format!("{} {}", config.agent.algo, config.agent.obs);
    let model = pour_actor::export::onnx_model(&policy).unwrap();
    let mut chooser = Chooser::greedy(policy);
    let s = episode_samples(config.env_config(), &mut chooser, 1_000_003, steps).unwrap();
    let outputs = run_onnx(&model, &s.observations);
    let flat = |v: &[Vec<f32>]| v.iter().flatten().copied().collect::<Vec<f32>>();
    if config.agent.algo.discrete() {
        assert_eq!(outputs.len(), 3, "{what}: q, index, action");
        close(&format!("{what} q"), &outputs[0], &flat(&s.q));
        let index: Vec<f32> = s.index.iter().map(|&i| i as f32).collect();
        assert_eq!(outputs[1], index, "{what}: arg-max");
        close(&format!("{what} action"), &outputs[2], &flat(&s.actions));
    } else {
        assert_eq!(outputs.len(), 1, "{what}: action");
        close(&format!("{what} action"), &outputs[0], &flat(&s.actions));
    }
    s.observations.len()
}

#[test]
fn every_algorithm_and_observation_mode_exports_what_the_policy_computes() {
    let mut checked = Vec::new();
    for algo in [Algo::Td3, Algo::Ddpg, Algo::Ddqn] {
        for obs in [
            ObsMode::Nonvisual,
            ObsMode::NonvisualKappa,
            ObsMode::Cam1,
            ObsMode::Cam2,
            ObsMode::Cam1Cam2,
            ObsMode::Structural,
            ObsMode::Amount,
        ] {
            let mut c = if obs == ObsMode::Amount {
                RunConfig::amount()
            } else {
                RunConfig::default()
            };
            c.agent.algo = algo;
            c.agent.obs = obs;
            if c.validate().is_err() {
                continue; // a combination the project does not train
            }
            // A policy of initial weights (seeded), on an episode it plays itself.
            let n = check(&c, Policy::new(&c.agent).unwrap(), 12);
            assert!(n >= 2, "{algo} {obs}: {n} observations");
            checked.push(format!("{algo} {obs}"));
        }
    }
    // Every mode with every algorithm.
    assert_eq!(checked.len(), 21, "{checked:?}");
}

#[test]
fn the_shipped_models_export_what_they_compute() {
    for name in ["td3-nonvisual-kappa", "td3-amount"] {
        let dir = model(name);
        let config = RunConfig::load(&dir.join("run.toml")).unwrap();
        let policy = pour_agent::checkpoint::load_policy(&dir).unwrap();
        let n = check(&config, policy, 200);
        assert!(n >= 10, "{name}: {n} observations");
        // The shipped file is this export, byte for byte.
        let shipped = std::fs::read(dir.join("policy.onnx")).unwrap();
        let policy = pour_agent::checkpoint::load_policy(&dir).unwrap();
        assert!(
            shipped == pour_actor::export::onnx_model(&policy).unwrap(),
            "models/{name}/policy.onnx is not the export of its policy: rerun `actor export`"
        );
    }
}

#[test]
fn actor_export_writes_the_model_and_refuses_what_is_not_a_checkpoint() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("p.onnx");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_actor"))
        .args(["export", "--checkpoint"])
        .arg(model("td3-nonvisual-kappa"))
        .arg("--onnx")
        .arg(&file)
        .arg("--samples")
        .arg(dir.path().join("s.json"))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("input observation N × 6"), "{stdout}");
    let samples: pour_actor::export::Samples =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("s.json")).unwrap()).unwrap();
    assert!(samples.observations.len() >= 20);
    assert_eq!(samples.observations.len(), samples.actions.len());
    assert_eq!(
        std::fs::read(&file).unwrap(),
        std::fs::read(model("td3-nonvisual-kappa").join("policy.onnx")).unwrap()
    );
    let bad = std::process::Command::new(env!("CARGO_BIN_EXE_actor"))
        .args(["export", "--checkpoint"])
        .arg(dir.path())
        .arg("--onnx")
        .arg(&file)
        .output()
        .unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("not a checkpoint"));
}
