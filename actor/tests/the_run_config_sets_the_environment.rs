//! The run config's `[env]` section reaches the environment: changing one reward weight in a
//! config file changes the episode's reward by exactly that term, and nothing else about it.
use std::path::Path;

use pour_actor::env::{Action, PourEnv};
use pour_common::RunConfig;

/// Runs one seeded episode holding the cup still; returns (total reward, outliers, in box).
fn still_episode(config: &RunConfig) -> (f64, u32, u32) {
    let mut env = PourEnv::new(config.env_config()).unwrap();
    env.reset(5).unwrap();
    let mut total = 0.0f64;
    for _ in 0..200 {
        let s = env.step(Action::continuous(&[0.0, 0.0])).unwrap();
        total += s.reward as f64;
        if s.terminated || s.truncated {
            return (total, s.info.counts.outliers, s.info.counts.in_box);
        }
    }
    panic!("the episode did not end in 200 steps");
}

#[test]
fn a_reward_weight_set_in_a_config_file_changes_the_reward() {
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/pour.toml");
    let text = std::fs::read_to_string(&shipped).unwrap();
    let base = RunConfig::parse(&text, &shipped).unwrap();
    assert!(
        text.contains("outlier = 20.0"),
        "pour.toml lists the outlier weight under [env.rewards]"
    );
    let doubled =
        RunConfig::parse(&text.replace("outlier = 20.0", "outlier = 40.0"), &shipped).unwrap();
    assert_eq!(doubled.env.rewards.outlier, 40.0);
    assert_eq!(base.env.rewards.outlier, 20.0);

    let (r1, outliers, in_box) = still_episode(&base);
    let (r2, outliers2, in_box2) = still_episode(&doubled);
    // The physics is the same; only the settlement's −weight·Ω term differs.
    assert_eq!((outliers, in_box), (outliers2, in_box2));
    assert!(
        outliers > 0,
        "a still cup at the start spills (docs/results.md)"
    );
    let expected = -20.0 * outliers as f64;
    assert!(
        (r2 - r1 - expected).abs() < 1e-3,
        "reward {r1} → {r2}: the change should be {expected}"
    );
    // The resolved config records the weight.
    assert!(doubled.to_toml().contains("outlier = 40.0"));
}
