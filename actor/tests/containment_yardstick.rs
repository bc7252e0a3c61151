//! The containment yardstick (`pour_actor::containment`): a short run reports sane numbers, the
//! over-the-rim rule classifies hand-placed exits, and observing a step does not change it.
use pour_actor::containment::{self, Policy, over_the_rim};
use pour_actor::env::scene::{SceneConfig, SceneGeometry};
use pour_actor::env::{Action, PourEnv};
use pour_common::ObsMode;
use pour_common::config::EnvConfig;
use rapier3d::prelude::Vector;

#[test]
fn a_short_run_reports_sane_numbers() {
    for policy in [Policy::Stay, Policy::Shake] {
        let mut done = Vec::new();
        let base = EnvConfig {
            obs: ObsMode::Nonvisual,
            ..EnvConfig::default()
        };
        let r = containment::run(policy, 2, &base, Some(20), |s| done.push(s)).unwrap();
        assert_eq!(done, [0, 1], "{policy:?}: progress after each seed");
        assert_eq!(r.policy, policy);
        assert_eq!(r.seeds, 2);
        assert_eq!(r.objects, 40, "{policy:?}: 2 episodes of 20");
        assert!(r.escaped <= r.objects, "{r:?}");
        assert_eq!(r.escape_seeds.is_empty(), r.escaped == 0, "{r:?}");
        assert!(
            r.max_penetration_mm.is_finite() && r.max_penetration_mm >= 0.0,
            "{r:?}"
        );
        // Objects rest on the cup's bottom and walls: contacts are seen (how deep is what the
        // yardstick measures, not asserted here).
        assert!(r.max_penetration_mm > 0.0, "{policy:?}: no contact seen");
        let json = r.to_json();
        for key in ["escaped", "max_penetration_mm", "seeds", "policy"] {
            assert!(json.get(key).is_some(), "{key} missing from {json}");
        }
        assert_eq!(json["policy"], policy.name());
    }
}

#[test]
fn leaving_at_the_rim_is_over_it_and_lower_down_is_through_the_cup() {
    let c = SceneConfig::default();
    let top = c.cup_height / 2.0;
    let margin = 0.01;
    // Just above the rim, leaving upward or sideways past it: over the rim.
    let above = Vector::new(0.0, 0.0, top + 0.001);
    assert!(!c.in_cup_local(above, 0.0));
    assert!(over_the_rim(&c, above, margin));
    // Leaving sideways within the margin below the rim: an object tipping over it.
    let r_near_top = c.cup_radius_at(c.cup_height - 0.005);
    let tipping = Vector::new(0.0, r_near_top + 0.002, top - 0.005);
    assert!(!c.in_cup_local(tipping, 0.0));
    assert!(over_the_rim(&c, tipping, margin));
    // Through the side wall half way down, or through the bottom: escaped.
    let wall = Vector::new(c.cup_radius_at(c.cup_height / 2.0) + 0.002, 0.0, 0.0);
    assert!(!c.in_cup_local(wall, 0.0));
    assert!(!over_the_rim(&c, wall, margin));
    let bottom = Vector::new(0.0, 0.0, -top - 0.002);
    assert!(!c.in_cup_local(bottom, 0.0));
    assert!(!over_the_rim(&c, bottom, margin));
    // A point inside the cup is inside (the rule is only asked about points that left).
    assert!(c.in_cup_local(Vector::new(0.0, 0.0, 0.0), 0.0));
}

#[test]
fn observing_a_step_leaves_the_episode_unchanged() {
    let config = EnvConfig {
        obs: ObsMode::Nonvisual,
        ..EnvConfig::default()
    };
    let mut plain = PourEnv::new(config.clone()).unwrap();
    let mut watched = PourEnv::new(config).unwrap();
    plain.reset_with_amount(5, 20).unwrap();
    watched.reset_with_amount(5, 20).unwrap();
    let mut calls = 0u32;
    let mut frames = 0u32;
    for i in 0..6 {
        let a = Action::continuous(&[0.1 * (i as f32).sin(), -0.05]);
        let p = plain.step(a).unwrap();
        let w = watched.step_observed(a, &mut |_| calls += 1).unwrap();
        assert_eq!(p, w, "step {i}");
        frames += w.info.frames;
        if p.terminated || p.truncated {
            break;
        }
    }
    // At least one call per frame (more when a moving frame is split into substeps).
    assert!(calls >= frames, "{calls} calls for {frames} frames");
}
