//! What a joined host may send is bounded: a host that joined the run (`supervisor start
//! --listen`) and then publishes a transition for the main host's actor, a record with a
//! non-finite value, or a message over the size limit, and a host that never joined, are
//! refused by the bridge hub and counted per host (`bridge-refusals.json`, the hub's log);
//! nothing of it reaches the replay: the run's counts still reconcile exactly with only the
//! local actor's transitions. Every wait has a watchdog; nothing asserts a runtime.
use std::time::{Duration, Instant};

use pour_common::Transition;
use pour_common::wire::TransitionRecord;
use pour_deploy::bridge::admit::{HostRefusals, MAX_MESSAGE_BYTES};
use pour_deploy::bridge::wire::Frame;
use pour_deploy::bridge::{join, keys, session};
use zenoh::Wait;

mod support;
use support::{finish, free_port, log_tails, small_config, start, stop, summary, wait_status};

fn record(actor: u32, reward: f32) -> Box<TransitionRecord> {
    let t = Transition {
        obs: vec![0.1; 6],
        next_obs: vec![0.2; 6],
        action: vec![0.0, 0.0],
        reward,
        actor,
        ..Default::default()
    };
    Box::new(TransitionRecord::encode(&t, 1).unwrap())
}

#[test]
fn what_a_joined_host_may_not_send_is_refused_counted_and_never_trained_on() {
    let dir = tempfile::tempdir().unwrap();
    let config = small_config(dir.path(), 1 << 20);
    let run_dir = dir.path().join("run");
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let child = start(
        &run_dir,
        &config,
        &["--actors", "1", "--duration", "600", "--listen", &endpoint],
    );
    wait_status(&run_dir, Duration::from_secs(300), "a learning run", |s| {
        s["episodes"].as_u64() > Some(0) && s["updates"].as_u64() > Some(0)
    });

    // A host joins for one actor, then sends what it may not.
    let reply = join::request(&endpoint, "rogue", 1).unwrap();
    assert!(reply.first_id >= 1, "{reply:?}");
    let s = session::connect(&endpoint).unwrap();
    let up = session::publisher(&s, &keys::up(reply.host)).unwrap();
    let mut msg = Vec::new();
    Frame::Hello(1).write(&mut msg);
    // For the main host's actor 0, and one of its own with a NaN reward.
    Frame::Transition(1, record(0, -1.0)).write(&mut msg);
    Frame::Transition(2, record(reply.first_id, f32::NAN)).write(&mut msg);
    up.put(msg).wait().unwrap();
    up.put(vec![0u8; MAX_MESSAGE_BYTES + 1]).wait().unwrap();
    // A host that never joined.
    let stranger = session::publisher(&s, &keys::up(99)).unwrap();
    let mut msg = Vec::new();
    Frame::Transition(3, record(reply.first_id, -1.0)).write(&mut msg);
    stranger.put(msg).wait().unwrap();

    let path = run_dir.join("bridge-refusals.json");
    let deadline = Instant::now() + Duration::from_secs(60);
    let refusals = loop {
        let r: std::collections::BTreeMap<u32, HostRefusals> = std::fs::read_to_string(&path)
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok())
            .unwrap_or_default();
        let rogue = r.get(&reply.host).copied().unwrap_or_default();
        if rogue.total() >= 3 && r.get(&99).is_some_and(|x| x.total() >= 1) {
            break r;
        }
        assert!(
            Instant::now() < deadline,
            "watchdog: refusals not counted within 60 s: {r:?}{}",
            log_tails(&run_dir)
        );
        std::thread::sleep(Duration::from_millis(100));
    };
    let rogue = refusals[&reply.host];
    assert_eq!(
        (rogue.foreign_actor, rogue.invalid, rogue.oversized),
        (1, 1, 1),
        "{refusals:?}"
    );
    assert_eq!(refusals[&99].unknown_host, 1, "{refusals:?}");
    let _ = s.close().wait();

    stop(&run_dir);
    let out = finish(child, Duration::from_secs(300));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary = summary(&out);
    // Nothing of it reached the replay: it received what the local actor published, exactly.
    let n = |k: &str| {
        summary[k]
            .as_u64()
            .unwrap_or_else(|| panic!("{k}: {summary}"))
    };
    assert_eq!(
        n("transitions_received"),
        n("transitions_published"),
        "{summary}"
    );
    assert_eq!(n("transitions_dropped"), 0, "{summary}");
    assert_eq!(summary["transitions_lost"], 0, "{summary}");
    let hub_log = std::fs::read_to_string(run_dir.join("logs/bridge.log")).unwrap();
    assert!(hub_log.contains("not one of its actors"), "{hub_log}");
}
