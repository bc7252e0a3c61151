//! Kill anything, lose nothing: one run whose replay (twice, the second time right after its
//! restart), then learner, then an actor are SIGKILLed. After each kill the supervisor restarts the process and learning resumes (the
//! replay recovers its log and the actors send again what it had not made durable; the learner
//! resumes from its checkpoint with versions that never go back); at the end the counts
//! reconcile exactly, at most the one transition the killed actor was handing over is lost, and
//! the replay holds everything else. Every wait has a watchdog; nothing asserts a runtime.
use std::path::Path;
use std::time::Duration;

mod support;
use support::{finish, small_config, start, status, stop, summary, wait_status};

const LIMIT: Duration = Duration::from_secs(300);

fn n(s: &serde_json::Value, key: &str) -> u64 {
    s[key].as_u64().unwrap_or(0)
}

/// Polls the run's status until `pred` holds (watchdog: [`LIMIT`]).
fn wait(
    run_dir: &Path,
    what: &str,
    pred: impl Fn(&serde_json::Value) -> bool,
) -> serde_json::Value {
    wait_status(run_dir, LIMIT, what, pred)
}

/// SIGKILLs the run's process `name`; returns the status just before.
fn kill(run_dir: &Path, name: &str) -> serde_json::Value {
    let s = status(run_dir).expect("status");
    let pid = s["pids"][name]
        .as_u64()
        .unwrap_or_else(|| panic!("no pid of {name}: {s}")) as i32;
    // SAFETY: SIGKILL to a process of our own run.
    unsafe { libc::kill(pid, libc::SIGKILL) };
    s
}

#[test]
fn the_replay_the_learner_and_an_actor_are_killed_and_nothing_is_lost() {
    let dir = tempfile::tempdir().unwrap();
    let config = small_config(dir.path(), 1 << 16);
    // Frequent learner checkpoints, so the learner's restart resumes from one.
    let text = std::fs::read_to_string(&config)
        .unwrap()
        .replace("checkpoint_every_s = 30.0", "checkpoint_every_s = 1.0");
    std::fs::write(&config, text).unwrap();
    let run_dir = dir.path().join("run");
    let child = start(&run_dir, &config, &["--actors", "2", "--duration", "600"]);
    let learning = |s: &serde_json::Value| n(s, "updates") > 200;
    wait(&run_dir, "learning", learning);

    // The replay, twice: restarted with its log recovered, then killed again at once (within
    // a flush of its restart, while the actors' resends are not all durable yet), restarted
    // again; the learner asks it for batches again.
    let before = kill(&run_dir, "replay");
    wait(&run_dir, "the replay's restart", |s| {
        n(s, "replay_restarts") == 1 && s["pids"]["replay"] != before["pids"]["replay"]
    });
    kill(&run_dir, "replay");
    let after = wait(&run_dir, "the replay's second restart", |s| {
        n(s, "replay_restarts") == 2
    });
    let updates = n(&after, "updates");
    wait(&run_dir, "updates after the replay's restart", |s| {
        n(s, "updates") > updates + 50 && n(s, "replay_size") >= n(&before, "replay_size")
    });

    // The learner: resumed from its checkpoint; policy versions go on above the last one.
    let before = kill(&run_dir, "learner");
    let version = n(&before, "policy_version");
    let after = wait(&run_dir, "the learner's restart", |s| {
        n(s, "learner_restarts") == 1
    });
    let updates = n(&after, "updates");
    let s = wait(&run_dir, "updates after the learner's restart", |s| {
        n(s, "updates") > updates + 50 && n(s, "actor_policy_min") > version
    });
    assert!(n(&s, "policy_version") > version, "{s}");

    // An actor: restarted; episodes go on.
    kill(&run_dir, "actor-1");
    let after = wait(&run_dir, "the actor's restart", |s| {
        n(s, "actor_restarts") == 1
    });
    let (episodes, updates) = (n(&after, "episodes"), n(&after, "updates"));
    wait(
        &run_dir,
        "episodes and updates after the actor's restart",
        |s| n(s, "episodes") > episodes && n(s, "updates") > updates + 50,
    );

    stop(&run_dir);
    let out = finish(child, LIMIT);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s = summary(&out);
    let (published, received, dropped) = (
        n(&s, "transitions_published"),
        n(&s, "transitions_received"),
        n(&s, "transitions_dropped"),
    );
    let lost = s["transitions_lost"].as_i64().expect("transitions_lost");
    assert_eq!(
        published as i64,
        received as i64 + dropped as i64 + lost,
        "{s}"
    );
    assert_eq!(dropped, 0, "{s}");
    assert!(
        (0..=1).contains(&lost),
        "more lost than the killed actor's one in hand: {s}"
    );
    assert!(
        n(&s, "replay_size") as i64 >= published as i64 - lost,
        "the replay does not hold what it received: {s}"
    );
    for (kind, restarts) in [
        ("replay_restarts", 2),
        ("learner_restarts", 1),
        ("actor_restarts", 1),
    ] {
        assert_eq!(n(&s, kind), restarts, "{kind}: {s}");
    }
    for (name, clean) in [
        ("replay", false),
        ("learner", false),
        ("actor-1", false),
        ("actor-0", true),
    ] {
        assert_eq!(s["clean_exits"][name], clean, "{name}: {s}");
    }
    // The learner resumed from a checkpoint (not from scratch): its optimisers' state was in it.
    let learner_log = std::fs::read_to_string(run_dir.join("logs/learner.log")).unwrap();
    assert!(learner_log.contains("resumed from"), "{learner_log}");
}

#[test]
fn the_supervisors_death_stops_its_processes() {
    let dir = tempfile::tempdir().unwrap();
    let config = small_config(dir.path(), 1 << 16);
    let run_dir = dir.path().join("run");
    let child = start(&run_dir, &config, &["--actors", "1", "--duration", "600"]);
    let s = wait(&run_dir, "a running run", |s| n(s, "episodes") > 0);
    let pids: Vec<i32> = s["pids"]
        .as_object()
        .expect("pids")
        .values()
        .map(|p| p.as_u64().unwrap() as i32)
        .collect();
    assert!(pids.len() >= 3, "{s}");
    // SAFETY: SIGKILL to the supervisor we started.
    unsafe { libc::kill(child.id() as i32, libc::SIGKILL) };
    let out = finish(child, LIMIT);
    assert_eq!(
        std::os::unix::process::ExitStatusExt::signal(&out.status),
        Some(9)
    );
    // Each of its processes gets SIGTERM and stops (a zombie no longer counts: it has ended).
    let alive = |pid: i32| pour_deploy::runtime::pid_alive(pid as u32);
    let since = std::time::Instant::now();
    while pids.iter().any(|&p| alive(p)) {
        assert!(
            since.elapsed() < LIMIT,
            "watchdog: processes {:?} still alive after the supervisor's death",
            pids.iter().filter(|&&p| alive(p)).collect::<Vec<_>>()
        );
        std::thread::sleep(Duration::from_millis(100));
    }
}
