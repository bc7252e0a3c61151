//! The distributed runtime end to end: `supervisor start --actors 2` loses nothing (from the
//! processes' own counters: `published = received + dropped + lost` exactly, with nothing
//! lost), survives a SIGKILLed actor (losing at most the transition it was handing over, and
//! counting it), keeps two runs apart, cleans up after a SIGKILLed process tree, and refuses
//! bad input with a clear error. Every child runs under a watchdog; nothing asserts a runtime.
use std::path::Path;
use std::process::Command;
use std::sync::{RwLock, RwLockReadGuard};
use std::time::{Duration, Instant};

mod support;
use support::{bin, finish, resume, small_config, start, start_ok, stop, summary, wait_status};

/// Every supervisor start cleans the shared memory of dead runs, so a test running beside the
/// clean-up test could remove the leftovers that test means its own next start to find. The
/// clean-up test holds this exclusively; the others share it.
static CLEANUP: RwLock<()> = RwLock::new(());

fn beside_others() -> RwLockReadGuard<'static, ()> {
    CLEANUP.read().unwrap_or_else(|e| e.into_inner())
}

fn supervisor() -> std::path::PathBuf {
    bin("supervisor")
}

/// The transition counts of a summary, `(published, received, dropped, lost)`, checked to
/// reconcile exactly: `published = received + dropped + lost`.
fn reconciled(s: &serde_json::Value) -> (u64, u64, u64, i64) {
    let n = |k: &str| s[k].as_u64().unwrap_or_else(|| panic!("{k} missing: {s}"));
    let (published, received, dropped) = (
        n("transitions_published"),
        n("transitions_received"),
        n("transitions_dropped"),
    );
    let lost = s["transitions_lost"].as_i64().expect("transitions_lost");
    assert_eq!(
        published as i64,
        received as i64 + dropped as i64 + lost,
        "counts do not reconcile: {s}"
    );
    assert!(lost >= 0, "more received than published: {s}");
    (published, received, dropped, lost)
}

#[test]
fn two_actors_publish_exactly_what_the_replay_receives() {
    let _shared = beside_others();
    let dir = tempfile::tempdir().unwrap();
    let config = small_config(dir.path(), 1 << 20);
    let run_dir = dir.path().join("run");
    let out = start_ok(&run_dir, &config, &["--actors", "2", "--episodes", "4"]);
    let s = summary(&out);
    // The one run summary: every mode's keys, the same words (serial_training.rs holds the
    // serial run to the same list).
    for key in pour_common::RunSummary::KEYS {
        assert!(s.get(key).is_some(), "{key} missing: {s}");
    }
    assert_eq!(s["mode"], "distributed");
    assert!(s["episodes"].as_u64().unwrap() >= 4, "{s}");
    let (published, received, dropped, lost) = reconciled(&s);
    assert!(published > 0);
    assert_eq!((received, dropped, lost), (published, 0, 0), "{s}");
    assert_eq!(
        s["env_steps"].as_u64(),
        Some(published),
        "one transition per step"
    );
    assert!(s["updates"].as_u64().unwrap() > 0, "{s}");
    assert!(
        s["actor_policy_min"].as_u64().unwrap() > 0,
        "every actor applied weights: {s}"
    );
    for name in ["actor-0", "actor-1", "learner", "replay"] {
        assert_eq!(
            s["clean_exits"][name], true,
            "{name} did not stop in order: {s}"
        );
    }
    assert_eq!(s["ending"], "episodes");
    // The learner checkpointed on shutdown; `supervisor status` shows the same figures.
    assert!(
        run_dir
            .join("checkpoints/latest/policy.safetensors")
            .exists()
    );
    let st = Command::new(supervisor())
        .args(["status", "--json", "--run-dir"])
        .arg(&run_dir)
        .output()
        .unwrap();
    let st: serde_json::Value = serde_json::from_slice(&st.stdout).unwrap();
    assert_eq!(st["running"], false);
    for key in [
        "episodes",
        "transitions_published",
        "transitions_received",
        "transitions_lost",
        "updates",
    ] {
        assert_eq!(st[key], s[key], "{key}");
    }
}

#[test]
fn a_killed_actor_is_restarted_and_a_second_run_is_not_disturbed() {
    let _shared = beside_others();
    let dir = tempfile::tempdir().unwrap();
    let config = small_config(dir.path(), 1 << 20);
    let first = dir.path().join("first");
    let child = start(&first, &config, &["--actors", "2", "--duration", "300"]);
    let s = wait_status(&first, Duration::from_secs(300), "a first episode", |s| {
        s["episodes"].as_u64().unwrap_or(0) >= 1
    });
    let victim = s["pids"]["actor-0"].as_u64().expect("actor-0's pid") as i32;
    // SAFETY: SIGKILL to a process of our own run.
    unsafe { libc::kill(victim, libc::SIGKILL) };
    let after = wait_status(&first, Duration::from_secs(300), "the restart", |s| {
        s["actor_restarts"].as_u64().unwrap_or(0) >= 1
            && s["pids"]["actor-0"]
                .as_u64()
                .is_some_and(|p| p as i32 != victim)
    });

    // A second run beside the first one (its own prefix) runs to its end, losing nothing.
    let second = dir.path().join("second");
    let out = start_ok(&second, &config, &["--actors", "1", "--episodes", "2"]);
    let s2 = summary(&out);
    let (published, received, dropped, lost) = reconciled(&s2);
    assert_eq!((received, dropped, lost), (published, 0, 0), "{s2}");

    // The first run goes on after the restart, then stops in order on request.
    let episodes_then = after["episodes"].as_u64().unwrap();
    wait_status(
        &first,
        Duration::from_secs(300),
        "episodes after the restart",
        |s| s["episodes"].as_u64().unwrap_or(0) > episodes_then,
    );
    stop(&first);
    let out = finish(child, Duration::from_secs(300));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s1 = summary(&out);
    assert_eq!(s1["ending"], "stop_request");
    assert_eq!(s1["actor_restarts"], 1);
    // Exact counts: what the killed actor had queued still reached the replay (iceoryx2 keeps a
    // dead publisher's queued samples readable), and the actor counted each transition before
    // handing it over, so at most the one it was handing over when killed is lost, and counted.
    let (published, received, dropped, lost) = reconciled(&s1);
    assert!(published > 0 && received > 0, "{s1}");
    assert_eq!(dropped, 0, "{s1}");
    assert!(
        lost <= 1,
        "more lost than the one in the killed actor's hands: {s1}"
    );
    // The killed actor did not exit cleanly (its successor did); the others did.
    assert_eq!(s1["clean_exits"]["actor-0"], false, "{s1}");
    for name in ["actor-1", "learner", "replay"] {
        assert_eq!(s1["clean_exits"][name], true, "{name}: {s1}");
    }
}

#[test]
fn after_a_killed_process_tree_the_next_start_cleans_up_and_runs() {
    let _alone = CLEANUP.write().unwrap_or_else(|e| e.into_inner());
    let dir = tempfile::tempdir().unwrap();
    let config = small_config(dir.path(), 1 << 20);
    let run_dir = dir.path().join("run");
    let child = start(&run_dir, &config, &["--actors", "1", "--duration", "300"]);
    wait_status(&run_dir, Duration::from_secs(300), "a first episode", |s| {
        s["episodes"].as_u64().unwrap_or(0) >= 1
    });
    let prefix = std::fs::read_to_string(run_dir.join("prefix")).unwrap();
    // SAFETY: SIGKILL to the process group we created (the supervisor and its children).
    unsafe { libc::kill(-(child.id() as i32), libc::SIGKILL) };
    let _ = finish(child, Duration::from_secs(60));
    // Give the kernel a moment to reap the children (they are in the killed group).
    let since = Instant::now();
    while std::fs::read_dir("/proc").unwrap().any(|e| {
        std::fs::read_to_string(e.unwrap().path().join("cmdline"))
            .is_ok_and(|c| c.contains(&prefix))
    }) {
        assert!(
            since.elapsed() < Duration::from_secs(30),
            "children of the killed run still alive"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    let leftovers = |p: &str| {
        std::fs::read_dir("/dev/shm")
            .unwrap()
            .filter(|e| {
                e.as_ref()
                    .unwrap()
                    .file_name()
                    .to_string_lossy()
                    .starts_with(&format!("pour_{p}_"))
            })
            .count()
    };
    assert!(
        leftovers(&prefix) > 0,
        "a SIGKILLed run leaves shared memory behind"
    );

    let again = dir.path().join("again");
    let out = start_ok(&again, &config, &["--actors", "1", "--episodes", "1"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("cleaned the shared memory of"));
    assert_eq!(
        leftovers(&prefix),
        0,
        "the dead run's shared memory was removed"
    );
    let s = summary(&out);
    let (published, received, dropped, lost) = reconciled(&s);
    assert_eq!((received, dropped, lost), (published, 0, 0), "{s}");
}

#[test]
fn bad_input_is_refused_with_a_clear_error() {
    let _shared = beside_others();
    let dir = tempfile::tempdir().unwrap();
    let config = small_config(dir.path(), 1 << 20);
    let run = |args: &[&str]| {
        let out = Command::new(supervisor())
            .args(["start"])
            .args(args)
            .arg("--run-dir")
            .arg(dir.path().join("bad"))
            .output()
            .unwrap();
        assert!(!out.status.success(), "{args:?} was accepted");
        let err = String::from_utf8_lossy(&out.stderr).to_string();
        assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
        err
    };
    assert!(run(&["--actors", "0"]).contains("--actors must be at least 1"));
    assert!(run(&["--algo", "td4"]).contains("td4"));
    assert!(run(&["--obs", "cam3"]).contains("cam3"));
    assert!(run(&["--config", "/nonexistent/pour.toml"]).contains("/nonexistent/pour.toml"));
    let invalid = dir.path().join("invalid.toml");
    std::fs::write(&invalid, "[train]\npatients = 1\n").unwrap();
    assert!(run(&["--config", invalid.to_str().unwrap()]).contains("patients"));

    // A run directory whose checkpoint has another observation mode than the config asks for.
    let run_dir = dir.path().join("resumed");
    start_ok(
        &run_dir,
        &config,
        &["--actors", "1", "--episodes", "1", "--obs", "nonvisual"],
    );
    // Started into again without --resume: refused before anything starts, naming what
    // differs and what to do.
    let out = finish(
        start(&run_dir, &config, &["--actors", "1", "--episodes", "1"]),
        Duration::from_secs(600),
    );
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("already holds a run"), "{err}");
    assert!(
        err.contains("agent.obs: \"nonvisual\" vs \"nonvisual-kappa\""),
        "{err}"
    );
    assert!(err.contains("supervisor start --resume"), "{err}");
    // A learner given a run directory whose checkpoint has another agent config (its
    // config.toml edited behind the supervisor's back) refuses it, naming the keys. (Another
    // observation mode there would be refused first by the replay, whose log it cannot
    // refill from.)
    let cfg = run_dir.join("config.toml");
    let text = std::fs::read_to_string(&cfg).unwrap();
    std::fs::write(&cfg, text.replacen("tau = 0.01", "tau = 0.02", 1)).unwrap();
    let out = finish(
        resume(&run_dir, &["--actors", "1", "--episodes", "2"]),
        Duration::from_secs(600),
    );
    assert!(!out.status.success());
    let log = std::fs::read_to_string(run_dir.join("logs/learner.log")).unwrap();
    assert!(log.contains("another agent config"), "{log}");
    assert!(log.contains("td3.tau: 0.01 vs 0.02"), "{log}");
    assert!(String::from_utf8_lossy(&out.stderr).contains("learner exited while starting"));
}

#[test]
fn a_runs_files_and_shared_memory_are_the_users_alone() {
    use std::os::unix::fs::PermissionsExt;
    let _shared = beside_others();
    let dir = tempfile::tempdir().unwrap();
    let config = small_config(dir.path(), 1 << 20);
    let run_dir = dir.path().join("run");
    let child = start(&run_dir, &config, &["--actors", "1", "--duration", "300"]);
    wait_status(&run_dir, Duration::from_secs(300), "updates", |s| {
        s["updates"].as_u64().unwrap_or(0) > 0
    });
    let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode(&run_dir), 0o700, "the run directory");
    let mut checked = 0;
    let mut stack = vec![run_dir.clone()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let p = e.path();
            // A file may be replaced (renamed over) while we look; what exists is checked.
            let Ok(meta) = std::fs::metadata(&p) else {
                continue;
            };
            assert_eq!(
                meta.permissions().mode() & 0o077,
                0,
                "{} is open to others",
                p.display()
            );
            checked += 1;
            if meta.is_dir() {
                stack.push(p);
            }
        }
    }
    assert!(checked > 5, "only {checked} files in the run directory");
    let prefix = std::fs::read_to_string(run_dir.join("prefix")).unwrap();
    let start = format!("pour_{}_", prefix.trim());
    let shm: Vec<_> = std::fs::read_dir("/dev/shm")
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with(&start))
        .collect();
    assert!(shm.len() > 3, "the run has shared memory");
    for e in &shm {
        assert_eq!(
            mode(&e.path()) & 0o077,
            0,
            "{:?} is open to others",
            e.file_name()
        );
    }
    stop(&run_dir);
    let out = finish(child, Duration::from_secs(300));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// `metrics.csv`'s rows as (episode, policy_version).
fn episodes_and_versions(run_dir: &Path) -> Vec<(u64, u64)> {
    let text = std::fs::read_to_string(run_dir.join("metrics.csv")).unwrap();
    text.lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[0].parse().unwrap(), f[3].parse().unwrap())
        })
        .collect()
}

/// Per actor, the episode numbers of the transitions in the run's log files `files`.
fn logged_episodes(files: &[std::path::PathBuf]) -> std::collections::BTreeMap<u32, Vec<u64>> {
    let mut out = std::collections::BTreeMap::<u32, Vec<u64>>::new();
    for f in files {
        for t in pour_replay::log::read(f, true).unwrap().transitions {
            let e = out.entry(t.actor).or_default();
            if e.last() != Some(&t.episode) {
                e.push(t.episode);
            }
        }
    }
    out
}

#[test]
fn a_stopped_run_resumed_continues_its_episodes_versions_and_replay() {
    let _shared = beside_others();
    let dir = tempfile::tempdir().unwrap();
    let config = small_config(dir.path(), 1 << 20);
    let run_dir = dir.path().join("run");
    let child = start(&run_dir, &config, &["--actors", "2", "--duration", "600"]);
    wait_status(&run_dir, Duration::from_secs(300), "3 episodes", |s| {
        s["episodes"].as_u64().unwrap_or(0) >= 3 && s["updates"].as_u64().unwrap_or(0) > 0
    });
    stop(&run_dir);
    let first = summary(&finish(child, Duration::from_secs(300)));
    reconciled(&first);
    let rows = episodes_and_versions(&run_dir);
    let (done, v1) = (rows.len() as u64, first["policy_version"].as_u64().unwrap());
    let log_dir = run_dir.join("log");
    let first_files = pour_replay::refill::log_files(&log_dir, None);
    let before = logged_episodes(&first_files);
    let logged: usize = first_files
        .iter()
        .map(|f| pour_replay::log::read(f, true).unwrap().transitions.len())
        .sum();

    let out = finish(
        resume(
            &run_dir,
            &["--actors", "2", "--episodes", &(done + 3).to_string()],
        ),
        Duration::from_secs(600),
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains(&format!("after {done} episodes")), "{err}");
    let second = summary(&out);
    let (published, ..) = reconciled(&second);
    assert!(published > 0, "{second}");
    // The summary counts the run in all, and says where this session resumed it.
    assert_eq!(second["resumed_from_episode"], done, "{second}");
    assert!(second["episodes"].as_u64().unwrap() >= done + 3, "{second}");
    assert!(
        second["env_steps"].as_u64().unwrap() as usize >= logged + published as usize,
        "{second}"
    );
    // The replay took the first session's transitions back from the log.
    let replay_log = std::fs::read_to_string(run_dir.join("logs/replay.log")).unwrap();
    assert!(
        replay_log.contains(&format!("refilled {logged} transitions")),
        "{logged} logged: {replay_log}"
    );
    // metrics.csv goes on numbering episodes, and the policy versions go on right after the
    // first session's (not after the rest of the block it had reserved).
    let rows = episodes_and_versions(&run_dir);
    let numbers: Vec<u64> = rows.iter().map(|r| r.0).collect();
    assert_eq!(numbers, (1..=rows.len() as u64).collect::<Vec<_>>());
    assert!(rows.len() as u64 >= done + 3, "{rows:?}");
    assert!(rows[done as usize..].iter().all(|r| r.1 > v1), "{rows:?}");
    let learner_log = std::fs::read_to_string(run_dir.join("logs/learner.log")).unwrap();
    assert!(
        learner_log.contains(&format!("policy versions go on after v{v1}")),
        "{learner_log}"
    );
    assert!(second["policy_version"].as_u64().unwrap() > v1, "{second}");
    // Each actor's episodes in the second session come after its first-session ones.
    let new_files: Vec<_> = pour_replay::refill::log_files(&log_dir, None)
        .into_iter()
        .filter(|f| !first_files.contains(f))
        .collect();
    let after = logged_episodes(&new_files);
    for (actor, eps) in &after {
        let last = before.get(actor).and_then(|e| e.last()).copied();
        if let Some(last) = last {
            assert!(eps[0] > last, "actor {actor}: {eps:?} after {last}");
        }
    }
    assert!(!after.is_empty());
}
