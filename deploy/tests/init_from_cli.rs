//! `supervisor start --init-from`: a path that is not a checkpoint, and a run directory that
//! already holds a run (it would resume and ignore the checkpoint), are refused with what to do;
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
        String::from_utf8_lossy(&again.stderr).contains("already holds one"),
        "{}",
        String::from_utf8_lossy(&again.stderr)
    );
}
