//! `actor validate`, the evaluator of distributed and offline runs: it plays the checkpoint's
//! own validation episodes and prints a JSON summary with the episodes played and planned.
//! Told a best it can only tie (`--beat`, `--beat-reward` at its own figures), it plays them
//! all and gives the same figures; told one it cannot beat, it stops. Bad values are refused.
//! (Where a validation stops is tested on the runner, in `pour_actor::eval`.)
use std::path::Path;
use std::process::{Command, Output};

/// `actor validate --checkpoint DIR --json` with `extra` arguments.
fn validate(dir: &Path, extra: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_actor"))
        .args(["validate", "--json", "--checkpoint"])
        .arg(dir)
        .args(extra)
        .output()
        .unwrap()
}

fn summary(out: &Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    serde_json::from_str(text.lines().last().unwrap()).unwrap()
}

#[test]
fn a_validation_told_a_best_it_can_only_tie_plays_every_episode() {
    // The shipped policy, its validation cut to 5 episodes to keep the test short.
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/td3-nonvisual-kappa");
    let dir = tempfile::tempdir().unwrap();
    for f in ["agent.toml", "policy.safetensors", "run.toml", "state.json"] {
        std::fs::copy(model.join(f), dir.path().join(f)).unwrap();
    }
    let run = dir.path().join("run.toml");
    let text = std::fs::read_to_string(&run).unwrap();
    assert!(text.contains("validation_episodes = 20"));
    std::fs::write(
        &run,
        text.replace("validation_episodes = 20", "validation_episodes = 5"),
    )
    .unwrap();

    let whole = summary(&validate(dir.path(), &[]));
    assert_eq!(
        (whole["episodes"].as_u64(), whole["planned"].as_u64()),
        (Some(5), Some(5))
    );
    let score = whole["mean_outliers"].as_f64().unwrap() + whole["mean_in_cup"].as_f64().unwrap();
    let reward = whole["mean_reward"].as_f64().unwrap();
    let tie = summary(&validate(
        dir.path(),
        &[
            &format!("--beat={score}"),
            &format!("--beat-reward={reward}"),
        ],
    ));
    assert_eq!(tie, whole);
    // A best no validation can beat (no episode earns a million): one episode, then it stops.
    let hopeless = summary(&validate(
        dir.path(),
        &["--beat=0", "--beat-reward=1000000"],
    ));
    assert_eq!(
        (hopeless["episodes"].as_u64(), hopeless["planned"].as_u64()),
        (Some(1), Some(5))
    );

    let refused = [
        vec!["--beat=-1".to_string()],
        vec!["--beat=NaN".into()],
        vec!["--beat=inf".into()],
        vec!["--beat=0".into(), "--beat-reward=NaN".into()],
        // The reward alone means nothing.
        vec!["--beat-reward=300".into()],
    ];
    for args in refused {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let out = validate(dir.path(), &args);
        assert!(!out.status.success(), "{args:?} was accepted");
        assert!(
            String::from_utf8_lossy(&out.stderr).contains("--beat"),
            "the error for {args:?} names the flag"
        );
    }
}
