//! One owner per run directory: while a run is live, a second `supervisor start` (distributed
//! or serial) into its directory, `learner --from-dump --run-dir` and `actor eval --record`
//! into it are refused with a message naming the owner's pid, and the live run's files, counts
//! and checkpoints are untouched: it ends in order with every transition accounted for.
//! Every child runs under a watchdog; nothing asserts a runtime.
use std::collections::BTreeMap;
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::Duration;

mod support;
use support::{bin, finish, small_config, start, stop, summary, wait_status};

/// The files a second command could disturb, with their bytes.
fn snapshot(run_dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut files = BTreeMap::new();
    for name in ["config.toml", "prefix", "supervisor.pid", "lock"] {
        files.insert(
            name.to_owned(),
            std::fs::read(run_dir.join(name)).unwrap_or_default(),
        );
    }
    files
}

fn refused(out: &Output, pid: u32, what: &str) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{what} was accepted: {stderr}");
    assert!(
        stderr.contains(&format!("pid {pid}")),
        "{what}: the refusal does not name the owner's pid {pid}: {stderr}"
    );
}

fn run(cmd: &mut Command, limit: Duration) -> Output {
    finish(
        cmd.stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
        limit,
    )
}

#[test]
fn a_second_owner_is_refused_and_the_live_run_is_untouched() {
    let dir = tempfile::tempdir().unwrap();
    let config = small_config(dir.path(), 1 << 20);
    let run_dir = dir.path().join("run");
    let first = start(
        &run_dir,
        &config,
        &["--actors", "1", "--episodes", "100000"],
    );
    let pid = first.id();
    // Live and learning: episodes counted and the learner updating.
    wait_status(&run_dir, Duration::from_secs(300), "a learning run", |s| {
        s["episodes"].as_u64() > Some(0) && s["updates"].as_u64() > Some(0)
    });
    let before = snapshot(&run_dir);
    assert!(
        String::from_utf8_lossy(&before["lock"]).contains(&format!("pid = {pid}")),
        "the lock names its owner: {:?}",
        String::from_utf8_lossy(&before["lock"])
    );
    let checkpoints = std::fs::read_dir(run_dir.join("checkpoints"))
        .unwrap()
        .count();

    let limit = Duration::from_secs(60);
    let second = run(
        Command::new(bin("supervisor"))
            .args(["start", "--json", "--actors", "1", "--duration", "5"])
            .arg("--config")
            .arg(&config)
            .arg("--run-dir")
            .arg(&run_dir),
        limit,
    );
    refused(&second, pid, "a second distributed start");
    let serial = run(
        Command::new(bin("supervisor"))
            .args(["start", "--serial", "--episodes", "1", "--config"])
            .arg(&config)
            .arg("--run-dir")
            .arg(&run_dir),
        limit,
    );
    refused(&serial, pid, "a serial start");
    let offline = run(
        Command::new(bin("learner"))
            .args([
                "--from-dump",
                "no-such.mcap",
                "--updates",
                "10",
                "--run-dir",
            ])
            .arg(&run_dir),
        limit,
    );
    refused(&offline, pid, "learner --from-dump");
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/td3-nonvisual-kappa");
    let eval = run(
        Command::new(bin("actor"))
            .args(["eval", "--episodes", "1", "--checkpoint"])
            .arg(&model)
            .arg("--record")
            .arg(run_dir.join("logs/scenes.mcap")),
        limit,
    );
    refused(&eval, pid, "actor eval --record");
    assert!(!run_dir.join("logs/scenes.mcap").exists());

    assert_eq!(
        snapshot(&run_dir),
        before,
        "a refused command changed the run's files"
    );
    assert!(
        std::fs::read_dir(run_dir.join("checkpoints"))
            .unwrap()
            .count()
            >= checkpoints,
        "checkpoints removed"
    );
    // The first run goes on and ends in order, every transition accounted for.
    stop(&run_dir);
    let out = finish(first, Duration::from_secs(300));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s = summary(&out);
    assert_eq!(s["ending"], "stop_request", "{s}");
    assert_eq!(s["transitions_lost"], 0, "{s}");
    assert_eq!(s["transitions_published"], s["transitions_received"], "{s}");
    for (name, clean) in s["clean_exits"].as_object().unwrap() {
        assert_eq!(clean, true, "{name} did not stop in order: {s}");
    }
    // Released with the run: the directory is free again (a fresh start would resume it).
    let lock = std::fs::read_to_string(run_dir.join("lock")).unwrap();
    assert!(
        lock.is_empty(),
        "an owner that ended in order leaves no stale lock: {lock}"
    );
}
