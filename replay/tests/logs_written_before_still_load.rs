//! A transition log written before the one episode type (commit 9fed983: episodes without
//! `truncated`, `end` and `end_omega`) still loads whole, and rewritten by this version it
//! reads back the same: the format's messages are the project's own types, extended with
//! fields that older files lack and read as their defaults.
use std::path::Path;

use pour_replay::log::{LogWriter, read};

/// `supervisor start --serial --episodes 2 --seed 3` at 9fed983, its `log/serial-*.mcap`.
fn old_log() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/serial-9fed983.mcap")
}

#[test]
fn a_log_from_9fed983_loads_with_its_transitions_and_episodes() {
    let c = read(&old_log(), false).unwrap();
    assert_eq!(
        (c.meta.kind.as_str(), c.meta.obs_mode.as_str()),
        ("log", "nonvisual-kappa")
    );
    assert_eq!((c.meta.obs_dim, c.meta.action_dim), (6, 2));
    assert_eq!(c.episodes.len(), 2);
    let steps: u64 = c.episodes.iter().map(|e| u64::from(e.steps)).sum();
    assert_eq!(c.transitions.len() as u64, steps, "one transition per step");
    for (i, e) in c.episodes.iter().enumerate() {
        assert_eq!((e.actor, e.episode), (0, i as u64));
        assert_eq!(e.objects, e.in_box + e.in_cup + e.outliers);
        assert!(e.objects >= 30 && e.side > 0.0, "{e:?}");
        // Fields the old format did not have read as their defaults.
        assert!(!e.truncated);
        assert!(e.end.iter().all(|x| x.is_nan()) && e.end_omega.is_nan());
    }
    for t in &c.transitions {
        assert_eq!((t.obs.len(), t.next_obs.len(), t.action.len()), (6, 6, 2));
    }
    // The last transition of each episode ends it.
    let ends = c
        .transitions
        .iter()
        .filter(|t| t.terminated || t.truncated)
        .count();
    assert_eq!(ends, 2);

    // Rewritten by this version, it reads back the same.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("rewritten.mcap");
    let mut w = LogWriter::create(&path, &c.meta, 1 << 20).unwrap();
    for t in &c.transitions {
        w.transition(t).unwrap();
    }
    for e in &c.episodes {
        w.episode(e).unwrap();
    }
    w.finish().unwrap();
    let back = read(&path, false).unwrap();
    assert_eq!(back.transitions, c.transitions);
    assert_eq!(back.episodes.len(), c.episodes.len());
    for (a, b) in back.episodes.iter().zip(&c.episodes) {
        // NaN is not equal to itself: compare the finite fields and the NaNs apart.
        assert_eq!(
            (a.seed, a.objects, a.outliers, a.reward.to_bits(), a.steps),
            (b.seed, b.objects, b.outliers, b.reward.to_bits(), b.steps)
        );
        assert!(a.end_omega.is_nan());
    }
}
