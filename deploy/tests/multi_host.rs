//! Two hosts on one machine, kept apart: the main host runs the replay, the learner, one actor
//! and the bridge hub (`supervisor start --listen tls/127.0.0.1:PORT --tls keys/main`, mutual
//! TLS over zenoh's QUIC link with `supervisor keys` certificates; plain `tcp/` in the opt-in
//! hub-crash case); the joined host runs two
//! actors and its bridge (`supervisor join`) inside its own mount namespace with private
//! tmpfs mounts on `/dev/shm` and `/tmp`, so no shared memory can cross: everything between
//! the two goes over loopback (zenoh). (The build tree, binaries and libtorch, is bound
//! into the namespace at `/mnt/pour`, since it may itself live under `/tmp`.) Mid-run the joined host's bridge is SIGKILLed; its
//! supervisor restarts it and the actors send again what the replay had not made durable.
//! `supervisor stop` on the main host then stops both sides in order. Every wait has a
//! watchdog; nothing asserts a runtime.
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

mod support;
use support::{
    bin, finish, free_port, log_tails, small_config, start, status, stop, summary, wait_status,
};

const LIMIT: Duration = Duration::from_secs(300);

fn n(s: &serde_json::Value, key: &str) -> u64 {
    s[key].as_u64().unwrap_or(0)
}

/// The figures of host `h` in a status or summary.
fn host(s: &serde_json::Value, h: u64) -> serde_json::Value {
    s["hosts"]
        .as_array()
        .and_then(|a| a.iter().find(|x| n(x, "host") == h).cloned())
        .unwrap_or(serde_json::Value::Null)
}

/// Files under the run's prefix left in this host's shared memory and iceoryx2 folders.
fn leftovers(prefix: &str) -> Vec<String> {
    let mut found = Vec::new();
    let mut stack = vec![Path::new("/dev/shm").to_owned(), "/tmp/iceoryx2".into()];
    while let Some(dir) = stack.pop() {
        for e in std::fs::read_dir(&dir).into_iter().flatten().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if p.to_string_lossy().contains(prefix) {
                found.push(p.display().to_string());
            }
        }
    }
    found
}

/// Polls the main host's status until `pred` holds; fails at once, with the joined side's
/// output, if the joined side has exited (watchdog: [`LIMIT`]).
fn wait_main(
    run_dir: &Path,
    joined: &mut Option<Child>,
    what: &str,
    pred: impl Fn(&serde_json::Value) -> bool,
) -> serde_json::Value {
    let start = Instant::now();
    loop {
        if let Some(s) = status(run_dir)
            && pred(&s)
        {
            return s;
        }
        let exited = joined
            .as_mut()
            .is_some_and(|c| c.try_wait().ok().flatten().is_some());
        if exited || start.elapsed() > LIMIT {
            let c = joined.take().expect("the joined side");
            // SAFETY: SIGKILL to the joined side's process group, which this test made.
            unsafe { libc::kill(-(c.id() as i32), libc::SIGKILL) };
            let out = c.wait_with_output().unwrap();
            panic!(
                "{what} not seen (joined side {}): {:?}\n--- joined side's stderr\n{}{}",
                if exited { "exited" } else { "still running" },
                status(run_dir),
                String::from_utf8_lossy(&out.stderr),
                log_tails(run_dir)
            );
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// Over mutual TLS (`supervisor keys` certificates, zenoh's QUIC link). Not zenoh's TLS-over-TCP link: in
/// zenoh 1.10.2 it reads and writes one rustls connection from two tasks at once through an
/// `UnsafeCell` (eclipse-zenoh/zenoh#2557, open), and under this test's load the hub or the
/// joined bridge died of it in 4 of 13 runs (SIGSEGV in `rustls::Error::clone` inside
/// `ConnectionCommon::write`, from a core dump).
#[test]
fn actors_on_a_joined_host_learn_through_the_bridge_and_survive_its_crash() {
    two_hosts(false, true);
}

/// The same, and then the main host's bridge hub SIGKILLed too: its supervisor restarts it, the
/// joined host sees a new hub (its bridge and actors start new streams) and the run goes on;
/// every count still reconciles per host, but what the restarted joined actors retained is
/// lost (counted, bounded by their retain window; see the assertion). Opt-in (about a minute):
/// `cargo test -p pour-deploy --test multi_host -- --ignored`.
#[test]
#[ignore = "opt-in, about a minute: cargo test -p pour-deploy --test multi_host -- --ignored"]
fn the_bridge_hub_crashes_too_and_the_counts_reconcile() {
    two_hosts(true, false);
}

/// Two hosts, the joined bridge SIGKILLed mid-run, and with `hub_crash` the hub after it;
/// over mutual TLS (QUIC) with `over_tls`, plain TCP otherwise.
fn two_hosts(hub_crash: bool, over_tls: bool) {
    let dir = tempfile::tempdir().unwrap();
    let config = small_config(dir.path(), 1 << 16);
    let run_dir = dir.path().join("main");
    // The default test runs over mutual TLS (`supervisor keys`), the opt-in hub crash over
    // plain TCP, so both transports are run. The keys live in the tree the joined host sees.
    let supervisor = bin("supervisor");
    let root: PathBuf = supervisor.ancestors().nth(3).unwrap().to_owned();
    let outside = tempfile::tempdir_in(env!("CARGO_TARGET_TMPDIR")).unwrap();
    let inside = |p: &Path| Path::new("/mnt/pour").join(p.strip_prefix(&root).unwrap());
    let keys = outside.path().join("keys");
    let scheme = if over_tls { "tls" } else { "tcp" };
    let endpoint = format!("{scheme}/127.0.0.1:{}", free_port());
    let mut args = vec!["--actors", "1", "--duration", "600", "--listen", &endpoint];
    let main_keys = keys.join("main");
    let (main_tls, far_tls);
    if over_tls {
        pour_deploy::bridge::tls::make_keys(&keys, &["main".into(), "far".into()]).unwrap();
        main_tls = main_keys.display().to_string();
        args.extend(["--tls", &main_tls]);
        far_tls = format!("--tls {}", inside(&keys.join("far")).display());
    } else {
        far_tls = String::new();
    }
    let main = start(&run_dir, &config, &args);
    wait_status(&run_dir, LIMIT, "the main host running", |s| {
        n(s, "episodes") > 0
    });

    // The joined host: its own /dev/shm and /tmp. The tree the binaries run from (the folder
    // their libtorch run path is relative to) is bound at /mnt/pour, and the joined run
    // directory lives in it (under the target folder), out of the private /tmp.
    let joined_dir = outside.path().join("joined");
    let left = outside.path().join("left-in-shared-memory.txt");
    let script = format!(
        "mount -t tmpfs none /mnt && mkdir /mnt/pour && mount --bind {root} /mnt/pour && \
         mount -t tmpfs none /dev/shm && mount -t tmpfs none /tmp || exit 90; \
         {sup} join {endpoint} {far_tls} --actors 2 --run-dir {dir} --name far --json; rc=$?; \
         find /dev/shm /tmp -type f > {left}; exit $rc",
        root = root.display(),
        sup = inside(&supervisor).display(),
        dir = inside(&joined_dir).display(),
        left = inside(&left).display(),
    );
    let joined = Command::new("unshare")
        .args(["--user", "--map-root-user", "--mount", "sh", "-c", &script])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .process_group(0)
        .spawn()
        .expect("this test needs `unshare` (util-linux) to give the joined host its own /dev/shm");
    let mut joined = Some(joined);

    // Both sides produce and the joined actors' policy advances.
    let s = wait_main(
        &run_dir,
        &mut joined,
        "transitions from the joined host",
        |s| n(&host(s, 1), "transitions_received") > 200 && n(&host(s, 1), "actors") == 2,
    );
    let version = n(&host(&s, 1), "actor_policy_min");
    wait_main(
        &run_dir,
        &mut joined,
        "the joined actors' policy advancing",
        |s| {
            n(&host(s, 1), "actor_policy_min") > version
                && n(&host(s, 0), "transitions_received") > 0
        },
    );

    // SIGKILL the joined host's bridge: restarted; the joined actors keep producing.
    let js = wait_status(&joined_dir, LIMIT, "the joined host's status", |s| {
        s["pids"]["bridge"].as_u64().is_some()
    });
    let before = status(&run_dir).unwrap();
    let pid = js["pids"]["bridge"].as_u64().unwrap() as i32;
    // SAFETY: SIGKILL to a process of our own run.
    unsafe { libc::kill(pid, libc::SIGKILL) };
    wait_status(&joined_dir, LIMIT, "the joined bridge's restart", |s| {
        n(s, "bridge_restarts") == 1
    });
    let published = n(&host(&before, 1), "transitions_received");
    wait_main(
        &run_dir,
        &mut joined,
        "the joined actors producing again",
        |s| n(&host(s, 1), "transitions_received") > published + 200,
    );
    if hub_crash {
        let ms = status(&run_dir).unwrap();
        let hub = ms["pids"]["bridge"].as_u64().expect("the hub's pid") as i32;
        let received = n(&host(&ms, 1), "transitions_received");
        // SAFETY: SIGKILL to a process of our own run.
        unsafe { libc::kill(hub, libc::SIGKILL) };
        wait_main(&run_dir, &mut joined, "the hub's restart", |s| {
            n(s, "bridge_restarts") == 1
        });
        wait_main(
            &run_dir,
            &mut joined,
            "the joined actors producing after the hub's restart",
            |s| n(&host(s, 1), "transitions_received") > received + 200,
        );
    }
    // A run of a minute at least.
    wait_main(&run_dir, &mut joined, "a minute of running", |s| {
        s["elapsed_s"].as_f64().unwrap_or(0.0) >= 60.0
    });

    stop(&run_dir);
    let out = finish(main, LIMIT);
    let joined_out = finish(joined.take().expect("the joined side"), LIMIT);
    let joined_err = String::from_utf8_lossy(&joined_out.stderr);
    assert_ne!(
        joined_out.status.code(),
        Some(90),
        "unshare could not give the joined host its own tmpfs: {joined_err}"
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(joined_out.status.success(), "{joined_err}");
    let s = summary(&out);
    let j = summary(&joined_out);

    // Every count reconciles, per host and in total, and nothing was lost to the crash.
    let hosts = s["hosts"].as_array().expect("hosts");
    assert_eq!(hosts.len(), 2, "{s}");
    for h in hosts.iter().chain([&s]) {
        let lost = h["transitions_lost"].as_i64().expect("transitions_lost");
        assert_eq!(
            n(h, "transitions_published") as i64,
            n(h, "transitions_received") as i64 + n(h, "transitions_dropped") as i64 + lost,
            "{h}"
        );
        if hub_crash {
            // Measured (2026-12-24, twice): 127 of the joined host's ~8,000 transitions lost,
            // and counted (about its two actors' windows of 64). A new hub makes the joined
            // host restart its actors, which drop what they held instead of sending it again:
            // bounded by their `limiter.actor_retain` each; not fixed yet (issue 37).
            let bound = 2 * pour_common::config::LimiterConfig::default().actor_retain as i64;
            assert!((0..=bound).contains(&lost), "lost {lost} > {bound}: {h}");
            assert_eq!(n(h, "transitions_dropped"), 0, "{h}");
        } else {
            assert_eq!(
                (lost, n(h, "transitions_dropped")),
                (0, 0),
                "{h}{}{}",
                log_tails(&run_dir),
                log_tails(&joined_dir)
            );
        }
    }
    let sum: u64 = hosts.iter().map(|h| n(h, "transitions_received")).sum();
    assert_eq!(sum, n(&s, "transitions_received"), "{s}");
    let far = host(&s, 1);
    assert_eq!(
        n(&far, "transitions_published"),
        n(&j, "transitions_published"),
        "{s} {j}"
    );
    assert!(
        n(&far, "transitions_duplicate") > 0,
        "the actors sent again after the crash: {s}"
    );
    if hub_crash {
        assert_eq!(n(&s, "bridge_restarts"), 1, "{s}");
        assert!(n(&j, "bridge_restarts") >= 1, "{j}");
    } else {
        assert_eq!(
            n(&j, "bridge_restarts"),
            1,
            "{j}\njoined supervisor:\n{joined_err}{}",
            log_tails(&joined_dir)
        );
    }

    // In order on both sides, and nothing left in either side's shared memory.
    for (side, v) in [("main", &s), ("joined", &j)] {
        let exits = v["clean_exits"].as_object().expect("clean_exits");
        for (name, ok) in exits {
            // The killed bridges did not exit cleanly; everything else did. After a hub crash
            // the joined host restarts its bridge and actors on purpose (new streams), so only
            // the main host's own processes are held to it then.
            let killed = name == "bridge" && (side == "joined" || hub_crash);
            let remote = side == "joined" || (name.starts_with("actor-") && name != "actor-0");
            if hub_crash && remote {
                continue;
            }
            assert_eq!(ok.as_bool(), Some(!killed), "{side} {name}: {v}");
        }
    }
    assert!(
        s["clean_exits"]
            .as_object()
            .unwrap()
            .contains_key("actor-2"),
        "the main host knew the joined actors: {s}"
    );
    let left_joined = std::fs::read_to_string(&left).expect("the joined side's leftovers list");
    assert!(
        left_joined.trim().is_empty(),
        "left on the joined side: {left_joined}"
    );
    let prefix = std::fs::read_to_string(run_dir.join("prefix")).unwrap();
    assert!(
        leftovers(prefix.trim()).is_empty(),
        "{:?}",
        leftovers(prefix.trim())
    );

    // The log holds both sides' actors.
    let logs: Vec<_> = std::fs::read_dir(run_dir.join("log"))
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
        .collect();
    let inspect = Command::new(bin("replay"))
        .arg("inspect")
        .args(&logs)
        .arg("--json")
        .output()
        .unwrap();
    let v = summary(&inspect);
    let actors: Vec<u64> = v["actors"]
        .as_array()
        .expect("actors")
        .iter()
        .filter_map(|a| a.as_u64())
        .collect();
    assert_eq!(actors, vec![0, 1, 2], "{v}");
}
