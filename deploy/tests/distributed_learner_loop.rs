//! A distributed run has what every mode has, because its learner runs the one learner loop:
//! `metrics.csv` (a row per finished episode), `checkpoints/best` (once a score window is
//! full), and early stopping (the learner stops after `train.patience` episodes without a
//! better windowed reward, and the supervisor ends the run in order).
mod support;

use support::{small_config, start_ok, summary};

/// The small config with a score window of 2 episodes and the given patience from the first
/// episode, scored on the training reward (no validation: the thesis's rule).
fn config(dir: &std::path::Path, patience: u64) -> std::path::PathBuf {
    let path = small_config(dir, 1 << 20);
    let text = std::fs::read_to_string(&path)
        .unwrap()
        .replace("score_window = 100", "score_window = 2")
        .replace("validate_every = 10 ", "validate_every = 0 ")
        .replace("patience = 200", &format!("patience = {patience}"))
        .replace("min_episodes = 300", "min_episodes = 0");
    assert!(
        text.contains("validate_every = 0 ") && text.contains("min_episodes = 0"),
        "pour.toml names validate_every and min_episodes"
    );
    std::fs::write(&path, text).unwrap();
    path
}

fn metric_rows(run_dir: &std::path::Path) -> Vec<String> {
    std::fs::read_to_string(run_dir.join("metrics.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(str::to_owned)
        .collect()
}

#[test]
fn a_distributed_run_writes_metrics_and_the_best_checkpoint() {
    let dir = tempfile::tempdir().unwrap();
    let run_dir = dir.path().join("run");
    let cfg = config(dir.path(), 1000);
    let out = start_ok(&run_dir, &cfg, &["--actors", "2", "--episodes", "4"]);
    let s = summary(&out);
    let episodes = s["episodes"].as_u64().unwrap();
    assert!(episodes >= 4, "{s}");
    let rows = metric_rows(&run_dir);
    // Every episode an actor finished reached the learner before it stopped (the actors stop
    // first and the learner drains the episodes stream).
    assert_eq!(rows.len() as u64, episodes, "{s}");
    for (i, r) in rows.iter().enumerate() {
        assert!(r.starts_with(&format!("{},", i + 1)), "row {i}: {r}");
    }
    assert!(run_dir.join("checkpoints/latest/state.json").exists());
    assert!(
        run_dir.join("checkpoints/best/policy.safetensors").exists(),
        "a full window of 2 episodes with updates gives a best checkpoint"
    );
}

#[test]
fn a_distributed_learner_validates_snapshots_and_keeps_the_best() {
    let dir = tempfile::tempdir().unwrap();
    let run_dir = dir.path().join("run");
    let path = small_config(dir.path(), 1 << 20);
    let text = std::fs::read_to_string(&path)
        .unwrap()
        .replace("validate_every = 10 ", "validate_every = 2 ")
        .replace("validation_episodes = 40", "validation_episodes = 1");
    assert!(text.contains("validate_every = 2 ") && text.contains("validation_episodes = 1"));
    std::fs::write(&path, text).unwrap();
    let out = start_ok(&run_dir, &path, &["--actors", "1", "--duration", "25"]);
    let s = summary(&out);
    assert!(s["validation_version"].as_u64().unwrap() > 0, "{s}");
    assert!(s["validation_outliers"].is_number(), "{s}");
    // The validated snapshot became the best checkpoint, and its figures are in metrics.csv.
    let best = run_dir.join("checkpoints/best");
    assert!(best.join("policy.safetensors").exists());
    let state: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(best.join("state.json")).unwrap()).unwrap();
    assert!(state["policy_version"].as_u64().unwrap() > 0, "{state}");
    let validated = metric_rows(&run_dir)
        .iter()
        .filter(|r| !r.ends_with(",,,,"))
        .count();
    assert!(validated >= 1, "a metrics row carries a validation");
    assert!(
        !run_dir.join("checkpoints/validating").exists(),
        "no snapshot is left behind"
    );
}

#[test]
fn a_distributed_run_stops_early_when_the_score_stops_improving() {
    let dir = tempfile::tempdir().unwrap();
    let run_dir = dir.path().join("run");
    // Patience 1: the first episode after a full window that does not improve ends the run.
    let cfg = config(dir.path(), 1);
    let out = start_ok(&run_dir, &cfg, &["--actors", "2", "--episodes", "1000"]);
    let s = summary(&out);
    assert_eq!(s["ending"], "early_stopping", "{s}");
    let state: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(run_dir.join("checkpoints/latest/state.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(state["episodes_since_best"], 1, "{state}");
    assert!(s["episodes"].as_u64().unwrap() < 1000, "{s}");
}
