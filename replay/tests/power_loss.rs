//! `log.fsync`: a transition the log calls durable survives a power cut. The log is written
//! with small chunks and frequent flushes; after each durable point the writer reports
//! (transitions durable, the file's synced length), and a power cut is simulated at ≥ 100 of
//! them by cutting the file anywhere at or past that length (what the disk held, plus any part
//! of what the page cache had not written). Every cut file must read back (up to its cut)
//! every transition durable at that point, bit for bit and in order.
use std::time::{Duration, Instant};

use pour_common::Transition;
use pour_replay::log::{self, LogMeta};
use pour_replay::logger::{DurablePoint, LogConfig, Logger};
use rand::{Rng, SeedableRng};

fn meta() -> LogMeta {
    LogMeta {
        kind: "log".into(),
        obs_mode: "nonvisual-kappa".into(),
        algo: "td3".into(),
        obs_dim: 6,
        action_dim: 2,
        config: String::new(),
    }
}

fn transition(i: u32) -> Transition {
    let f = |k: u32| (i as f32 * 0.37 + k as f32).sin();
    Transition {
        obs: (0..6).map(f).collect(),
        action: vec![f(7), f(8)],
        reward: f(9),
        next_obs: (10..16).map(f).collect(),
        terminated: false,
        truncated: false,
        actor: 0,
        episode: u64::from(i / 50),
        step: i % 50,
        policy_version: u64::from(i),
    }
}

#[test]
fn every_durable_transition_survives_a_cut_at_or_past_its_durable_point() {
    let dir = tempfile::tempdir().unwrap();
    let config = LogConfig {
        chunk_bytes: 4096,
        flush_every_s: 0.002,
        fsync: true,
        rotate_bytes: u64::MAX,
        ..Default::default()
    };
    let mut logger = Logger::start(dir.path(), "cut", meta(), &config).unwrap();
    let sent: Vec<Transition> = (0..6000).map(transition).collect();
    let mut points: Vec<DurablePoint> = Vec::new();
    let mut queued = 0usize;
    for burst in sent.chunks(40) {
        for t in burst {
            assert!(logger.transition(t), "the queue took it");
        }
        queued += burst.len();
        // Wait (watchdog) for the writer to make this burst durable: one durable point each.
        let deadline = Instant::now() + Duration::from_secs(60);
        loop {
            let p = logger.durable_point();
            if p.transitions as usize >= queued {
                if points.last() != Some(&p) {
                    points.push(p);
                }
                break;
            }
            assert!(
                Instant::now() < deadline,
                "watchdog: no durable point after {queued}"
            );
            std::thread::sleep(Duration::from_millis(1));
        }
    }
    let report = logger.finish().unwrap();
    assert_eq!(report.files.len(), 1);
    let whole = std::fs::read(&report.files[0]).unwrap();
    assert!(points.len() >= 100, "{} durable points", points.len());

    let mut rng = rand::rngs::StdRng::seed_from_u64(7);
    let cut_path = dir.path().join("after-the-cut.mcap");
    for p in &points {
        assert_eq!(p.file, 0);
        assert!(p.bytes as usize <= whole.len());
        // What the disk held, and a random part of what came after it.
        let keep = rng.random_range(p.bytes as usize..=whole.len());
        std::fs::write(&cut_path, &whole[..keep]).unwrap();
        let c = log::read(&cut_path, true).unwrap();
        let durable = p.transitions as usize;
        assert!(
            c.transitions.len() >= durable,
            "cut at {keep} of {} bytes: {} transitions read, {durable} were durable",
            whole.len(),
            c.transitions.len()
        );
        assert!(
            c.transitions[..durable] == sent[..durable],
            "cut at {keep}: the durable transitions differ"
        );
    }
}
