//! `supervisor start --init-from`: a path that is not a checkpoint, and a run directory that
//! already holds a run (resuming it would ignore the checkpoint), are refused with what to do;
//! a serial run from the shipped policy says where its networks came from.
use std::path::Path;
use std::process::Command;

fn start(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_supervisor"))
        .args(["start", "--serial"])
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn init_from_is_refused_where_it_cannot_start_a_new_run() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/td3-nonvisual-kappa");
    let run_s = run.to_str().unwrap();
    let out = start(&[
        "--init-from",
        dir.path().to_str().unwrap(),
        "--run-dir",
        run_s,
    ]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("not a checkpoint"));

    // One episode from the shipped policy (its own config), then the same again: refused.
    let config = model.join("run.toml");
    let args = [
        "--init-from",
        model.to_str().unwrap(),
        "--config",
        config.to_str().unwrap(),
        "--episodes",
        "1",
        "--run-dir",
        run_s,
    ];
    let out = start(&args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("a new run from the networks of") && err.contains("critics from fresh"),
        "{err}"
    );
    let again = start(&args);
    assert!(!again.status.success());
    assert!(
        String::from_utf8_lossy(&again.stderr)
            .contains("--init-from starts a new run: give a new --run-dir"),
        "{}",
        String::from_utf8_lossy(&again.stderr)
    );
}

#[test]
fn a_run_from_a_model_validates_first_as_the_model_itself() {
    use pour_learner::Policy;
    let model =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/td3-nonvisual-kappa");
    let mut c = pour_common::RunConfig::default();
    c.train.init_from = Some(model.clone());
    let dir = tempfile::tempdir().unwrap();
    let trainer = pour_learner::trainer::Trainer::open(&c, dir.path()).unwrap();
    let t = &c.train;
    let runner = || {
        pour_actor::eval::ValidationRunner::new(
            &c.agent,
            c.env_config(),
            4,
            t.validation_seed,
            t.validation_piles,
        )
        .unwrap()
    };
    // The new run's validation before any update, and the model's own, as `actor eval` loads it.
    let first = runner().run(&trainer.weights(), None).unwrap();
    let mut policy = Policy::new(&c.agent).unwrap();
    policy
        .load_file(&model.join("policy.safetensors"), 0)
        .unwrap();
    let own = pour_common::Weights {
        data: policy.flat(),
        ..trainer.weights()
    };
    let model_run = runner().run(&own, None).unwrap();
    assert_eq!(first.results.len(), 4);
    assert_eq!(
        format!("{:?}", first.results),
        format!("{:?}", model_run.results)
    );
    // And a fresh run's is another policy's.
    let fresh_dir = tempfile::tempdir().unwrap();
    let mut fresh = c.clone();
    fresh.train.init_from = None;
    let fresh = pour_learner::trainer::Trainer::open(&fresh, fresh_dir.path()).unwrap();
    let other = runner().run(&fresh.weights(), None).unwrap();
    assert_ne!(
        format!("{:?}", other.results),
        format!("{:?}", model_run.results)
    );
}
