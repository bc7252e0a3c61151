//! Serial training end to end: `supervisor start --serial --episodes 3` writes a checkpoint that
//! `actor eval --episodes 5 --json` reads; the same seed gives the same episodes and losses;
//! a run resumes from its checkpoint.
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use pour_common::Ending;
use pour_common::RunConfig;
use pour_deploy::serial::{self, Limits};

fn bin(name: &str) -> PathBuf {
    let supervisor = PathBuf::from(env!("CARGO_BIN_EXE_supervisor"));
    let p = supervisor.parent().unwrap().join(name);
    assert!(
        p.exists(),
        "{} is missing: build the workspace's binaries first (`cargo test --workspace` does)",
        p.display()
    );
    p
}

/// Runs a command under a watchdog; returns stdout, failing on a non-zero exit.
fn run(cmd: &mut Command, limit: Duration) -> String {
    let child = cmd
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let pid = child.id();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(child.wait_with_output());
    });
    let out = match rx.recv_timeout(limit) {
        Ok(out) => out.unwrap(),
        Err(_) => {
            let _ = Command::new("kill").args(["-9", &pid.to_string()]).status();
            panic!("watchdog: {cmd:?} still running after {limit:?}; killed");
        }
    };
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{cmd:?} failed: {stderr}");
    String::from_utf8(out.stdout).unwrap()
}

fn last_json(stdout: &str) -> serde_json::Value {
    serde_json::from_str(stdout.lines().last().expect("output")).expect("JSON last line")
}

#[test]
fn serial_start_writes_a_checkpoint_that_eval_reads() {
    let dir = tempfile::tempdir().unwrap();
    let run_dir = dir.path().join("run");
    let out = run(
        Command::new(bin("supervisor"))
            .args([
                "start",
                "--serial",
                "--episodes",
                "3",
                "--json",
                "--run-dir",
            ])
            .arg(&run_dir),
        Duration::from_secs(600),
    );
    let s = last_json(&out);
    // The one run summary: every mode's keys, the same words (distributed_run.rs holds the
    // distributed run to the same list).
    for key in pour_common::RunSummary::KEYS {
        assert!(s.get(key).is_some(), "{key} missing: {s}");
    }
    assert_eq!(
        (&s["mode"], &s["ending"]),
        (&"serial".into(), &"episodes".into())
    );
    assert_eq!(s["transitions_lost"], 0, "{s}");
    assert_eq!(s["episodes"], 3);
    let steps = s["env_steps"].as_u64().unwrap();
    assert!(steps >= 3, "{s}");
    assert_eq!(s["transitions_published"], s["transitions_received"]);
    assert_eq!(s["transitions_dropped"], 0);
    // One update per step once the replay holds a batch (64 transitions).
    assert_eq!(
        s["updates"].as_u64().unwrap(),
        steps.saturating_sub(63),
        "{s}"
    );
    let ckpt = run_dir.join("checkpoints/latest");
    for f in ["policy.safetensors", "agent.toml", "state.json", "run.toml"] {
        assert!(ckpt.join(f).exists(), "{f} missing");
    }
    let metrics = std::fs::read_to_string(run_dir.join("metrics.csv")).unwrap();
    assert_eq!(metrics.lines().count(), 4, "header + one row per episode");
    // Serial runs write the same MCAP transition log as the replay service: every transition
    // the replay took (one per step) and every episode.
    let logs: Vec<PathBuf> = std::fs::read_dir(run_dir.join("log"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
        .collect();
    assert_eq!(logs.len(), 1, "{logs:?}");
    let inspect = last_json(&run(
        Command::new(bin("replay"))
            .args(["inspect", "--json"])
            .arg(&logs[0]),
        Duration::from_secs(120),
    ));
    assert_eq!(inspect["transitions"].as_u64(), Some(steps), "{inspect}");
    assert_eq!(inspect["episodes"], 3, "{inspect}");
    assert_eq!(inspect["obs_mode"], "nonvisual-kappa", "{inspect}");
    let metric_steps: u64 = metrics
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(11).unwrap().parse::<u64>().unwrap())
        .sum();
    assert_eq!(
        metric_steps, steps,
        "metrics.csv's steps column sums to the log's transitions"
    );

    let out = run(
        Command::new(bin("actor"))
            .args(["eval", "--episodes", "5", "--json", "--checkpoint"])
            .arg(&ckpt),
        Duration::from_secs(600),
    );
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines.len(), 6, "5 episode lines and the summary: {out}");
    let e = last_json(&out);
    assert_eq!(e["episodes"], 5);
    assert_eq!(
        (e["algo"].as_str(), e["obs"].as_str()),
        (Some("td3"), Some("nonvisual-kappa"))
    );
    let per: Vec<serde_json::Value> = lines[..5]
        .iter()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let mean = per
        .iter()
        .map(|v| v["outliers"].as_f64().unwrap())
        .sum::<f64>()
        / 5.0;
    assert!((e["mean_outliers"].as_f64().unwrap() - mean).abs() < 1e-9);
    for key in [
        "std_outliers",
        "outlier_fraction",
        "total_successes",
        "acceptable_successes",
        "mean_reward",
    ] {
        assert!(!e[key].is_null(), "{key} missing");
    }

    // A checkpoint that is not one is refused with a clear message.
    let bad = Command::new(bin("actor"))
        .args(["eval", "--episodes", "1", "--checkpoint"])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("agent.toml"));
}

/// A small, fast config (the same code paths as the default).
fn small() -> RunConfig {
    let mut c = RunConfig::default();
    c.agent.net.hidden = [64, 48];
    c.agent.batch_size = 16;
    c.train.learning_starts = 16;
    c.replay.capacity = 10_000;
    c
}

/// `metrics.csv` without its `wall_s` column (the only one that differs between equal runs).
fn metrics_without_time(dir: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    let wall = text
        .lines()
        .next()
        .unwrap()
        .split(',')
        .position(|h| h == "wall_s")
        .expect("a wall_s column");
    text.lines()
        .map(|l| {
            let mut f: Vec<&str> = l.split(',').collect();
            f.remove(wall);
            f.join(",")
        })
        .collect()
}

#[test]
fn the_same_seed_gives_the_same_episodes_and_losses() {
    let dir = tempfile::tempdir().unwrap();
    let limits = Limits {
        episodes: Some(2),
        ..Default::default()
    };
    for algo in [pour_common::Algo::Td3, pour_common::Algo::Ddqn] {
        let mut c = small();
        c.agent.algo = algo;
        let a = dir.path().join(format!("{algo}-a"));
        let b = dir.path().join(format!("{algo}-b"));
        serial::train(&c, &a, &limits, |_| {}).unwrap();
        serial::train(&c, &b, &limits, |_| {}).unwrap();
        let (ma, mb) = (metrics_without_time(&a), metrics_without_time(&b));
        assert_eq!(ma.len(), 3);
        assert_eq!(ma, mb, "{algo}: same seed, different runs");
        c.train.seed = 1;
        c.agent.seed = 1;
        let other = dir.path().join(format!("{algo}-c"));
        serial::train(&c, &other, &limits, |_| {}).unwrap();
        assert_ne!(metrics_without_time(&other), ma, "{algo}: the seed matters");
    }
}

#[test]
fn a_run_resumes_from_its_checkpoint() {
    let dir = tempfile::tempdir().unwrap();
    let run_dir = dir.path().join("run");
    let c = small();
    let first = serial::train(
        &c,
        &run_dir,
        &Limits {
            episodes: Some(2),
            ..Default::default()
        },
        |_| {},
    )
    .unwrap();
    assert_eq!((first.episodes, first.ending), (2, Ending::Episodes));
    let second = serial::train(
        &c,
        &run_dir,
        &Limits {
            episodes: Some(3),
            ..Default::default()
        },
        |_| {},
    )
    .unwrap();
    assert_eq!(second.resumed_from_episode, Some(2));
    assert_eq!(second.episodes, 3);
    assert!(second.env_steps > first.env_steps);
    assert!(second.updates > first.updates);
    assert!(second.policy_version > first.policy_version);
    // metrics.csv continues: header + 3 episodes, numbered 1..3.
    let m = metrics_without_time(&run_dir);
    assert_eq!(m.len(), 4);
    assert!(m[3].starts_with("3,"), "{}", m[3]);
    // Another agent config in the same run directory is refused.
    let mut other = small();
    other.agent.td3.tau = 0.5;
    let err = serial::train(&other, &run_dir, &Limits::default(), |_| {}).unwrap_err();
    // The refusal names what differs, the checkpoint's value first.
    let text = format!("{err:#}");
    assert!(text.contains("another agent config"), "{text}");
    assert!(text.contains("td3.tau: 0.01 vs 0.5"), "{text}");
}

/// Every file of a checkpoint directory, by name, with its bytes.
fn checkpoint_files(dir: &Path) -> std::collections::BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .map(|p| {
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            (name, std::fs::read(&p).unwrap())
        })
        .collect()
}

/// `supervisor start --serial ARGS` under a watchdog; returns stderr, failing on a non-zero
/// exit.
fn serial_start(args: &[&str]) -> String {
    let mut cmd = Command::new(bin("supervisor"));
    cmd.args(["start", "--serial"]).args(args);
    let out = cmd
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    let pid = out.id();
    std::thread::spawn(move || {
        let _ = tx.send(out.wait_with_output());
    });
    let out = match rx.recv_timeout(Duration::from_secs(600)) {
        Ok(out) => out.unwrap(),
        Err(_) => {
            let _ = Command::new("kill").args(["-9", &pid.to_string()]).status();
            panic!("watchdog: {args:?} still running after 600 s; killed");
        }
    };
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{args:?}: {stderr}");
    stderr
}

/// `supervisor start ARGS` that must fail; returns stderr.
fn refused(args: &[&str]) -> String {
    let out = Command::new(bin("supervisor"))
        .arg("start")
        .args(args)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!out.status.success(), "{args:?} was not refused: {stderr}");
    stderr
}

#[test]
fn a_run_stopped_and_resumed_equals_the_uninterrupted_one() {
    let dir = tempfile::tempdir().unwrap();
    // Validation every 2 episodes, so the validation state crosses the stop too; learning
    // starts within the first episode, so the replay, the sampler, the exploration and TD3's
    // target noise all carry state across it.
    let mut c = small();
    c.train.validate_every = 2;
    c.train.validation_episodes = 2;
    let config = dir.path().join("small.toml");
    std::fs::write(&config, c.to_toml()).unwrap();
    let config = config.to_str().unwrap();
    let (whole, parts) = (dir.path().join("whole"), dir.path().join("parts"));
    let (w, p) = (whole.to_str().unwrap(), parts.to_str().unwrap());
    serial_start(&["--config", config, "--episodes", "6", "--run-dir", w]);
    serial_start(&["--config", config, "--episodes", "3", "--run-dir", p]);

    // Starting into it again without --resume is refused, saying what to do; with another
    // seed, it says what differs too.
    let text = refused(&["--serial", "--config", config, "--run-dir", p]);
    assert!(text.contains("already holds a run"), "{text}");
    assert!(
        text.contains("this start asks for the same config"),
        "{text}"
    );
    assert!(text.contains(&format!("--resume {p}")), "{text}");
    let text = refused(&[
        "--serial",
        "--config",
        config,
        "--seed",
        "9",
        "--run-dir",
        p,
    ]);
    assert!(text.contains("train.seed: 0 vs 9"), "{text}");
    // --resume takes the run's own config: a config or a seed beside it is refused.
    refused(&["--serial", "--resume", p, "--config", config]);
    let text = refused(&["--serial", "--resume", dir.path().to_str().unwrap()]);
    assert!(text.contains("no run there"), "{text}");

    let said = serial_start(&["--resume", p, "--episodes", "6"]);
    assert!(said.contains("after 3 episodes"), "{said}");
    assert!(said.contains("replay refilled with"), "{said}");
    assert_eq!(metrics_without_time(&parts), metrics_without_time(&whole));
    for ckpt in ["latest", "best"] {
        let (a, b) = (
            checkpoint_files(&whole.join("checkpoints").join(ckpt)),
            checkpoint_files(&parts.join("checkpoints").join(ckpt)),
        );
        assert_eq!(
            a.keys().collect::<Vec<_>>(),
            b.keys().collect::<Vec<_>>(),
            "{ckpt}"
        );
        for (name, bytes) in &a {
            assert!(
                bytes == &b[name],
                "checkpoints/{ckpt}/{name} differs{}",
                if name.ends_with(".json") {
                    format!(
                        ": {} vs {}",
                        String::from_utf8_lossy(bytes),
                        String::from_utf8_lossy(&b[name])
                    )
                } else {
                    String::new()
                }
            );
        }
    }
    // At its cap already: nothing to train, said, and a success.
    let said = serial_start(&["--resume", p, "--episodes", "6"]);
    assert!(said.contains("nothing to train"), "{said}");
}
