//! Contract: `--jobs` changes only the speed. Evaluation and the scripted baseline give the
//! same episodes, in the same order, and so the same summary, on one thread as on two.
use std::num::NonZeroUsize;
use std::process::Command;

use pour_actor::baseline::Summary;
use pour_actor::eval::evaluate;
use pour_actor::worker::WorkerError;
use pour_agent::{AgentConfig, Policy};
use pour_common::config::EnvConfig;

/// `actor` with these arguments; its stdout (it must succeed).
fn actor(args: &[&str]) -> String {
    actor_in(args, "off".as_ref())
}

/// `actor` with these arguments and this reach cache (`POUR_CACHE_DIR`); its stdout.
fn actor_in(args: &[&str], cache: &std::ffi::OsStr) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_actor"))
        .args(args)
        .env("POUR_CACHE_DIR", cache)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "actor {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

#[test]
fn baseline_prints_the_same_on_one_and_on_two_jobs() {
    let run = |jobs| {
        actor(&[
            "baseline",
            "--policy",
            "stay",
            "--episodes",
            "4",
            "--seed",
            "7",
            "--json",
            "--jobs",
            jobs,
        ])
    };
    let (one, two) = (run("1"), run("2"));
    assert_eq!(one, two);
    let summary: serde_json::Value = serde_json::from_str(one.lines().last().unwrap()).unwrap();
    assert_eq!(summary["episodes"], 4);
}

#[test]
fn the_grid_map_is_the_same_on_one_and_on_two_jobs() {
    let run = |jobs| {
        actor(&[
            "baseline",
            "--policy",
            "grid",
            "--points",
            "2",
            "--episodes",
            "2",
            "--json",
            "--jobs",
            jobs,
        ])
    };
    let (one, two) = (run("1"), run("2"));
    assert_eq!(one, two);
    let map: serde_json::Value = serde_json::from_str(one.lines().last().unwrap()).unwrap();
    assert!(map["grid"].as_array().unwrap().len() >= 4);
}

#[test]
fn evaluation_gives_the_same_episodes_on_one_and_on_two_jobs() {
    let agent = AgentConfig::default();
    let config = EnvConfig {
        obs: agent.obs,
        ..EnvConfig::default()
    };
    let run = |jobs| {
        let mut order = Vec::new();
        let results = evaluate(
            || Ok::<_, WorkerError>(Policy::new(&agent)?),
            config.clone(),
            3,
            11,
            NonZeroUsize::new(jobs).unwrap(),
            |i, r| order.push((i, r.seed)),
        )
        .unwrap();
        assert_eq!(order, vec![(0, 11), (1, 12), (2, 13)]);
        results
    };
    let (one, two) = (run(1), run(2));
    assert_eq!(one, two);
    assert_eq!(Summary::of(&one), Summary::of(&two));
}

#[test]
fn no_jobs_is_refused() {
    let out = Command::new(env!("CARGO_BIN_EXE_actor"))
        .args(["baseline", "--policy", "stay", "--jobs", "0"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--jobs must be at least 1"), "{err}");
}

/// The reach table read from the cache is the one computed: with the cache off, with an empty
/// cache (computed and written) and with the written one (read back), the same episodes.
#[test]
fn the_cached_reach_table_gives_the_same_episodes() {
    let cache = tempfile::tempdir().unwrap();
    let run = |dir: &std::ffi::OsStr| {
        let args = [
            "baseline",
            "--policy",
            "at",
            "--at",
            "-0.067",
            "0.2",
            "--episodes",
            "2",
        ];
        actor_in(
            &[&args[..], &["--seed", "3", "--json", "--jobs", "1"]].concat(),
            dir,
        )
    };
    let off = run("off".as_ref());
    assert_eq!(std::fs::read_dir(cache.path()).unwrap().count(), 0);
    let written = run(cache.path().as_os_str());
    let files = std::fs::read_dir(cache.path()).unwrap().count();
    assert_eq!(files, 1, "one table written");
    let read = run(cache.path().as_os_str());
    assert_eq!(off, written);
    assert_eq!(off, read);
}
