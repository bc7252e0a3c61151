//! The run's record as data: a short distributed run's MCAP log holds exactly what the replay
//! received (bit-identical to its dump), `replay inspect --json` agrees with the run's counters,
//! `learner --from-dump` trains a checkpoint `actor eval` accepts, a SIGKILLed replay leaves a
//! log that reads to its last chunk and recovers, and bad files are refused without a panic.
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

mod support;
use support::{bin, finish, small_config, start, start_ok, stop, summary as last_json};

use pour_replay::log;

fn files_in(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|d| {
            d.map(|e| e.unwrap().path())
                .filter(|p| p.extension().is_some_and(|e| e == "mcap"))
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

fn bits(t: &pour_common::Transition) -> Vec<u32> {
    t.obs
        .iter()
        .chain(&t.action)
        .chain(&t.next_obs)
        .chain([&t.reward])
        .map(|x| x.to_bits())
        .collect()
}

#[test]
fn a_runs_log_is_what_the_replay_received_and_trains_an_offline_agent() {
    let dir = tempfile::tempdir().unwrap();
    let config = small_config(dir.path(), 1 << 20);
    let run_dir = dir.path().join("run");
    let out = start_ok(&run_dir, &config, &["--actors", "2", "--episodes", "4"]);
    let s = last_json(&out);
    let received = s["transitions_received"].as_u64().unwrap();

    let logs = files_in(&run_dir.join("log"));
    assert_eq!(logs.len(), 1, "{logs:?}");
    let logged = log::read(&logs[0], false).unwrap();
    assert_eq!(logged.transitions.len() as u64, received);
    assert!(logged.episodes.len() as u64 >= 4);
    assert_eq!(logged.meta.obs_mode, "nonvisual-kappa");
    assert!(logged.meta.config.contains("[agent]"));
    // The dump (the buffer's arrays) and the log (the stream) hold the same bits.
    let dumps = files_in(&run_dir.join("dumps"));
    let dumped = log::read(&dumps[0], false).unwrap();
    assert_eq!(dumped.meta.kind, "dump");
    let key = |t: &pour_common::Transition| (t.actor, t.episode, t.step);
    let mut a = logged.transitions.clone();
    let mut b = dumped.transitions.clone();
    a.sort_by_key(key);
    b.sort_by_key(key);
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(bits(x), bits(y));
        assert_eq!(x, y);
    }

    // `replay inspect --json` agrees with the run's own counters.
    let inspect = Command::new(bin("replay"))
        .args(["inspect", "--json"])
        .arg(&logs[0])
        .output()
        .unwrap();
    assert!(inspect.status.success());
    let i: serde_json::Value = serde_json::from_slice(&inspect.stdout).unwrap();
    assert_eq!(i["transitions"].as_u64(), Some(received));
    assert_eq!(i["actors"], serde_json::json!([0, 1]));
    assert_eq!(i["obs_mode"], "nonvisual-kappa");
    assert!(i["episodes"].as_u64().unwrap() >= 4);
    assert!(i["mean_outliers"].is_number());

    // Learner-only training from the log, then the thesis's evaluation of its checkpoint.
    let offline = dir.path().join("offline");
    let out = Command::new(bin("learner"))
        .args(["--from-dump"])
        .arg(&logs[0])
        .args(["--updates", "300", "--run-dir"])
        .arg(&offline)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let o = last_json(&out);
    assert_eq!(
        (o["transitions"].as_u64(), o["updates"].as_u64()),
        (Some(received), Some(300))
    );
    // The one run summary, in the offline mode's words.
    for key in pour_common::RunSummary::KEYS {
        assert!(o.get(key).is_some(), "{key} missing: {o}");
    }
    assert_eq!(
        (&o["mode"], &o["ending"]),
        (&"offline".into(), &"updates".into())
    );
    let eval = Command::new(bin("actor"))
        .args(["eval", "--episodes", "5", "--json", "--checkpoint"])
        .arg(offline.join("checkpoints/latest"))
        .output()
        .unwrap();
    assert!(
        eval.status.success(),
        "{}",
        String::from_utf8_lossy(&eval.stderr)
    );
    assert_eq!(last_json(&eval)["episodes"], 5);

    // A replay pre-filled from the dump starts with its transitions.
    let prefilled = dir.path().join("prefilled.toml");
    std::fs::write(
        &prefilled,
        std::fs::read_to_string(&config).unwrap().replace(
            "prefill = []",
            &format!("prefill = [{:?}]", dumps[0].display().to_string()),
        ),
    )
    .unwrap();
    let again = dir.path().join("again");
    start_ok(&again, &prefilled, &["--actors", "1", "--episodes", "1"]);
    let replay_log = std::fs::read_to_string(again.join("logs/replay.log")).unwrap();
    assert!(
        replay_log.contains(&format!("{} prefilled", dumped.transitions.len())),
        "{replay_log}"
    );

    // A config of another observation mode is refused with a clear message.
    let cam2 = dir.path().join("cam2.toml");
    std::fs::write(
        &cam2,
        std::fs::read_to_string(&config)
            .unwrap()
            .replace("obs = \"nonvisual-kappa\"", "obs = \"cam2\""),
    )
    .unwrap();
    let out = Command::new(bin("learner"))
        .args(["--from-dump"])
        .arg(&logs[0])
        .args(["--updates", "10", "--config"])
        .arg(&cam2)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("observation mode nonvisual-kappa") && err.contains("cam2"),
        "{err}"
    );
}

#[test]
fn a_killed_replay_leaves_a_log_that_reads_to_its_last_chunk_and_recovers() {
    let dir = tempfile::tempdir().unwrap();
    // Small chunks, so the killed writer has finished several.
    let config = small_config(dir.path(), 8192);
    let run_dir = dir.path().join("run");
    let child = start(&run_dir, &config, &["--actors", "2", "--duration", "300"]);
    let since = Instant::now();
    let replay_pid = loop {
        let status: Option<serde_json::Value> =
            std::fs::read_to_string(run_dir.join("status.json"))
                .ok()
                .and_then(|t| serde_json::from_str(&t).ok());
        // The replay's buffer, not what it has received: received transitions wait for the
        // rate limiter before they are inserted (and dumped).
        if let Some(s) = status
            && s["replay_size"].as_u64().unwrap_or(0) >= 400
        {
            break s["pids"]["replay"].as_u64().unwrap() as i32;
        }
        assert!(
            since.elapsed() < Duration::from_secs(300),
            "watchdog: the replay did not hold 400 transitions in 300 s"
        );
        std::thread::sleep(Duration::from_millis(100));
    };
    // A dump on request, while the run goes on.
    let out = Command::new(bin("supervisor"))
        .args(["dump", "--run-dir"])
        .arg(&run_dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let dump = PathBuf::from(String::from_utf8_lossy(&out.stdout).trim());
    let dumped = log::read(&dump, false).unwrap();
    assert_eq!(dumped.meta.kind, "dump");
    assert!(
        dumped.transitions.len() >= 400,
        "{}",
        dumped.transitions.len()
    );

    let logs_before = files_in(&run_dir.join("log"));
    // SAFETY: SIGKILL to our run's replay.
    unsafe { libc::kill(replay_pid, libc::SIGKILL) };
    std::thread::sleep(Duration::from_millis(300));
    let cut = logs_before.last().unwrap().clone();
    let err = log::read(&cut, false).unwrap_err();
    assert!(matches!(err, log::LogError::Truncated { .. }), "{err}");
    let partial = log::read(&cut, true).unwrap();
    assert!(
        partial.transitions.len() > 100,
        "{} transitions readable",
        partial.transitions.len()
    );
    let fixed = dir.path().join("fixed.mcap");
    let out = Command::new(bin("replay"))
        .args(["recover"])
        .arg(&cut)
        .arg(&fixed)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let recovered = log::read(&fixed, false).unwrap();
    assert_eq!(recovered.transitions, partial.transitions);

    stop(&run_dir);
    let out = finish(child, Duration::from_secs(300));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn bad_files_get_clear_errors_from_the_tools() {
    let dir = tempfile::tempdir().unwrap();
    let junk = dir.path().join("junk.mcap");
    std::fs::write(&junk, b"\x89MCAP0\r\nthen garbage").unwrap();
    for (tool, args) in [
        ("replay", vec!["inspect"]),
        ("learner", vec!["--from-dump"]),
        ("replay", vec!["recover"]),
    ] {
        let mut cmd = Command::new(bin(tool));
        // In the temporary folder: nothing a tool makes for junk lands in the source tree.
        cmd.current_dir(dir.path()).args(&args).arg(&junk);
        if args[0] == "recover" {
            cmd.arg(dir.path().join("out.mcap"));
        }
        let out = cmd.output().unwrap();
        assert!(!out.status.success(), "{tool} {args:?} accepted junk");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.contains("junk.mcap") && !err.contains("panicked"),
            "{tool}: {err}"
        );
    }
    // `learner --from-dump` made no run directory (`runs/offline`) for files it refused.
    assert!(
        !dir.path().join("runs").exists(),
        "a run directory for junk"
    );
}
