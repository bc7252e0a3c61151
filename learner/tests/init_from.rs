//! Fine-tuning (`train.init_from`, `supervisor start --init-from`): a new run's learner starts
//! from a checkpoint's networks — the shipped `models/td3-nonvisual-kappa`, which holds only its
//! policy: the actor and its target come from it, the critics start fresh — and a checkpoint
//! of another observation mode is refused with what differs.
use std::collections::HashMap;
use std::path::Path;

use pour_common::RunConfig;
use pour_learner::trainer::Trainer;
use tch::Tensor;

fn model() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/td3-nonvisual-kappa")
}

fn store(vs: &tch::nn::VarStore) -> HashMap<String, Vec<f32>> {
    vs.variables()
        .into_iter()
        .map(|(k, t)| (k, Vec::<f32>::try_from(t.flatten(0, -1)).unwrap()))
        .collect()
}

#[test]
fn a_new_run_starts_from_the_checkpoints_policy() {
    let mut config = RunConfig::load(&model().join("run.toml")).unwrap();
    config.train.init_from = Some(model());
    let dir = tempfile::tempdir().unwrap();
    let trainer = Trainer::open(&config, dir.path()).unwrap();
    let saved: HashMap<String, Vec<f32>> =
        Tensor::read_safetensors(model().join("policy.safetensors"))
            .unwrap()
            .into_iter()
            .map(|(k, t)| (k, Vec::<f32>::try_from(t.flatten(0, -1)).unwrap()))
            .collect();
    let stores: HashMap<&str, &tch::nn::VarStore> = trainer.agent().stores().into_iter().collect();
    assert_eq!(
        store(trainer.agent().policy()),
        saved,
        "the actor is the model's"
    );
    assert_eq!(
        store(stores["actor_target"]),
        saved,
        "its target starts as a copy"
    );
    assert_eq!(trainer.state().episodes, 0, "a new run's counters");
    // Without it, the same config builds other (fresh) networks.
    config.train.init_from = None;
    let fresh = Trainer::open(&config, tempfile::tempdir().unwrap().path()).unwrap();
    assert_ne!(store(fresh.agent().policy()), saved);
}

#[test]
fn a_checkpoint_of_another_agent_is_refused_with_what_differs() {
    let mut config = RunConfig::load(&model().join("run.toml")).unwrap();
    config.agent.obs = pour_common::ObsMode::Nonvisual;
    config.train.init_from = Some(model());
    let dir = tempfile::tempdir().unwrap();
    let err = Trainer::open(&config, dir.path())
        .err()
        .unwrap()
        .to_string();
    assert!(
        err.contains("nonvisual-kappa") && err.contains("the networks must match"),
        "{err}"
    );
}
