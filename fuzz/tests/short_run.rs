//! A short fuzzing pass in the suite: a few thousand mutated inputs over every reader, none of
//! which may make it panic or hang (`make fuzz` runs 10⁶).
use std::time::Duration;

#[test]
fn every_reader_survives_mutated_inputs() {
    let work = tempfile::tempdir().unwrap();
    let mut targets = pour_fuzz::all_targets(work.path()).unwrap();
    let names: Vec<&str> = targets.iter().map(|t| t.name()).collect();
    for expected in [
        "log",
        "config",
        "checkpoint",
        "transition_record",
        "batch",
        "weights",
    ] {
        assert!(names.contains(&expected), "no {expected} target: {names:?}");
    }
    let out = work.path().join("failures");
    let report = pour_fuzz::Runner {
        iterations: 200 * targets.len() as u64,
        seed: 12345,
        hang: Duration::from_secs(10),
        out: Some(out.clone()),
        progress: None,
    }
    .run(&mut targets);
    assert_eq!(report.executions, 200 * targets.len() as u64);
    assert!(
        report.failures == 0 && report.hangs == 0,
        "{}",
        report.to_json()
    );
}

#[test]
fn the_mutator_changes_inputs_and_keeps_some_valid() {
    use rand::SeedableRng;
    let mut rng = rand::rngs::StdRng::seed_from_u64(1);
    let seed = b"[agent]\nalgo = \"td3\"\n".to_vec();
    let mutants: Vec<Vec<u8>> = (0..1000)
        .map(|_| pour_fuzz::mutate(&seed, b"other", &mut rng))
        .collect();
    let changed = mutants.iter().filter(|m| **m != seed).count();
    assert!(changed > 950, "only {changed} of 1000 mutants differ");
    assert!(
        mutants.iter().any(|m| m.len() < seed.len()),
        "no truncation"
    );
    assert!(mutants.iter().any(|m| m.len() > seed.len()), "no growth");
}

/// Every input the fuzzer once found a panic with (`fuzz/regressions/`, named after their
/// target) now only makes its reader return an error.
#[test]
fn the_inputs_that_once_failed_no_longer_do() {
    let work = tempfile::tempdir().unwrap();
    let mut targets = pour_fuzz::all_targets(work.path()).unwrap();
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("regressions");
    assert!(
        std::fs::read_dir(&dir).unwrap().count() > 0,
        "no regression inputs"
    );
    let still = pour_fuzz::replay_failures(&dir, &mut targets);
    assert!(still.is_empty(), "still failing: {still:?}");
}
