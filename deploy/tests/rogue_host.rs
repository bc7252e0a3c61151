//! Only the run's hosts, and only what they may send. On a run listening over mutual TLS
//! (`supervisor keys`, `start --listen tls/… --tls`; TLS 1.3 over zenoh's QUIC link):
//!
//! - a host with a certificate from another `supervisor keys` run is refused at the TLS
//!   handshake (its `supervisor join` fails saying so), also when it holds the run's CA
//!   certificate (no secret); the main host counts the two refusals (`status`,
//!   `bridge-refusals.json`); a join over plain `tcp/` fails clearly (on the port's TCP side
//!   nothing listens, so the hub never sees it);
//! - a host of the run (its certificate is good) that then publishes a transition for the main
//!   host's actor, a record with a non-finite value, or a message over the size limit, and a
//!   host that never joined, are refused by the bridge hub and counted per host; nothing of it
//!   reaches the replay: the run's counts reconcile exactly with only the local actor's
//!   transitions.
//!
//! Every wait has a watchdog; nothing asserts a runtime.
use std::time::{Duration, Instant};

use pour_common::Transition;
use pour_common::wire::TransitionRecord;
use std::process::{Command, Stdio};

use pour_deploy::bridge::admit::{HostRefusals, MAX_MESSAGE_BYTES, RefusalsFile};
use pour_deploy::bridge::wire::Frame;
use pour_deploy::bridge::{Link, join, keys, session, tls};
use zenoh::Wait;

mod support;
use support::{
    bin, finish, free_port, log_tails, small_config, start, status, stop, summary, wait_status,
};

/// `supervisor join` with `args`: its exit code and what it said (a watchdog of 60 s).
fn join_cli(args: &[&str], run_dir: &std::path::Path) -> (Option<i32>, String) {
    let child = Command::new(bin("supervisor"))
        .arg("join")
        .args(args)
        .args(["--actors", "1", "--run-dir"])
        .arg(run_dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let out = finish(child, Duration::from_secs(60));
    let text = String::from_utf8_lossy(&out.stderr).into_owned();
    (out.status.code(), text)
}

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
fn strangers_are_refused_and_what_a_joined_host_may_not_send_is_never_trained_on() {
    let dir = tempfile::tempdir().unwrap();
    let config = small_config(dir.path(), 1 << 20);
    let run_dir = dir.path().join("run");
    let ours = dir.path().join("keys");
    tls::make_keys(&ours, &["main".into(), "rogue".into()]).unwrap();
    let theirs = dir.path().join("other-keys");
    tls::make_keys(&theirs, &["joined".into()]).unwrap();
    let addr = format!("127.0.0.1:{}", free_port());
    let endpoint = format!("tls/{addr}");
    let main_keys = ours.join("main");
    let child = start(
        &run_dir,
        &config,
        &[
            "--actors",
            "1",
            "--duration",
            "600",
            "--listen",
            &endpoint,
            "--tls",
            main_keys.to_str().unwrap(),
        ],
    );
    wait_status(&run_dir, Duration::from_secs(300), "a learning run", |s| {
        s["episodes"].as_u64() > Some(0) && s["updates"].as_u64() > Some(0)
    });

    // A certificate of another run's CA: refused at the handshake, and told so.
    let other = theirs.join("joined");
    let (code, said) = join_cli(
        &[&endpoint, "--tls", other.to_str().unwrap()],
        &dir.path().join("j1"),
    );
    assert_eq!(code, Some(1), "{said}");
    assert!(
        said.contains("refused this host's certificate") && said.contains("supervisor keys"),
        "{said}"
    );
    // The run's CA certificate is no secret (every host's folder holds it): with it, and a
    // certificate of its own, a stranger is still refused (the hub checks who signed it).
    let mixed = dir.path().join("mixed");
    std::fs::create_dir(&mixed).unwrap();
    std::fs::copy(ours.join("rogue/ca.pem"), mixed.join("ca.pem")).unwrap();
    for f in ["cert.pem", "key.pem"] {
        std::fs::copy(other.join(f), mixed.join(f)).unwrap();
    }
    let (code, said) = join_cli(
        &[&endpoint, "--tls", mixed.to_str().unwrap()],
        &dir.path().join("j3"),
    );
    assert_eq!(code, Some(1), "{said}");
    assert!(said.contains("refused this host's certificate"), "{said}");
    // Plain TCP to the TLS endpoint (a UDP port): fails, naming the way that works.
    let (code, said) = join_cli(&[&format!("tcp/{addr}")], &dir.path().join("j2"));
    assert_eq!(code, Some(1), "{said}");
    assert!(
        said.contains("unauthenticated") && said.contains(&format!("join tls/{addr} --tls DIR")),
        "{said}"
    );
    // The main host counted both handshakes.
    let s = wait_status(
        &run_dir,
        Duration::from_secs(60),
        "the TLS refusals counted",
        |s| s["bridge_refusals"]["tls_handshakes"].as_u64() >= Some(2),
    );
    assert_eq!(s["bridge_refusals"]["tls_handshakes"], 2, "{s}");
    let hub_log = std::fs::read_to_string(run_dir.join("logs/bridge.log")).unwrap();
    assert!(hub_log.contains("refused a TLS connection"), "{hub_log}");

    // A host of the run (a good certificate) joins for one actor, then sends what it may not.
    let link = Link::new(&endpoint, Some(&ours.join("rogue"))).unwrap();
    let reply = join::request(&link, "rogue", 1).unwrap();
    // The first host to join: the refused ones never did.
    assert_eq!((reply.host, reply.first_id), (1, 1), "{reply:?}");
    let s = session::connect(&link).unwrap();
    let up = session::publisher(&s, &keys::up(reply.host)).unwrap();
    // As a real bridge does: puts before the hub's subscription is known here go nowhere.
    session::wait_matched(&up, Duration::from_secs(30)).unwrap();
    let mut msg = Vec::new();
    Frame::Hello(1).write(&mut msg);
    // For the main host's actor 0, and one of its own with a NaN reward.
    Frame::Transition(1, record(0, -1.0)).write(&mut msg);
    Frame::Transition(2, record(reply.first_id, f32::NAN)).write(&mut msg);
    up.put(msg).wait().unwrap();
    up.put(vec![0u8; MAX_MESSAGE_BYTES + 1]).wait().unwrap();
    // A host that never joined.
    let stranger = session::publisher(&s, &keys::up(99)).unwrap();
    session::wait_matched(&stranger, Duration::from_secs(30)).unwrap();
    let mut msg = Vec::new();
    Frame::Transition(3, record(reply.first_id, -1.0)).write(&mut msg);
    stranger.put(msg).wait().unwrap();

    let path = run_dir.join("bridge-refusals.json");
    let deadline = Instant::now() + Duration::from_secs(60);
    let refusals = loop {
        let r: std::collections::BTreeMap<u32, HostRefusals> = std::fs::read_to_string(&path)
            .ok()
            .and_then(|t| serde_json::from_str::<RefusalsFile>(&t).ok())
            .unwrap_or_default()
            .hosts;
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
    // The refusals are still there once the run has ended.
    let after = status(&run_dir).unwrap();
    assert_eq!(after["bridge_refusals"]["tls_handshakes"], 2, "{after}");
}
