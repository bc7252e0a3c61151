//! The requested-amount task (issue 35) on the real scene:
//! - an episode meets the same pile and start as the same seed's pour-everything episode, and
//!   draws its request in the documented range;
//! - the observation carries R and the box's count, scaled;
//! - a scripted pour that turns back once the box holds R − lead ends upright, with the step
//!   rewards and the settlement summing to error·(R − |in box − R|) plus the outlier, bonus and
//!   timeout terms;
//! - a request the pile cannot give is refused with a clear error.
use pour_actor::baseline;
use pour_actor::env::reward::{Movement, Rewards};
use pour_actor::env::{EnvError, PourEnv};
use pour_common::config::{EnvConfig, RewardConfig};
use pour_common::{ObsField, ObsMode};

fn amount_config() -> EnvConfig {
    EnvConfig {
        obs: ObsMode::Amount,
        ..EnvConfig::default()
    }
}

/// The amount task's preset environment (`deploy/amount.toml`: objects of friction 0.3).
fn preset() -> EnvConfig {
    pour_common::RunConfig::amount().env_config()
}

/// The amount baseline's ready position (`docs/results.md`, "Requested amount").
const AT: [f32; 2] = [0.0, 0.30];

#[test]
fn an_amount_episode_has_the_pile_of_the_same_seed_and_a_request_in_range() {
    let mut everything = PourEnv::new(EnvConfig::default()).unwrap();
    let mut amount = PourEnv::new(amount_config()).unwrap();
    for seed in [3, 11, 1_000_000] {
        let a = everything.reset(seed).unwrap();
        let b = amount.reset(seed).unwrap();
        assert_eq!(
            everything.joints(),
            amount.joints(),
            "seed {seed}: the start"
        );
        assert_eq!(everything.pile_of(seed), amount.pile_of(seed));
        // The state and κ are the same; R and the load sit between them.
        let layout = ObsMode::Amount.layout();
        assert_eq!(&a[..5], &b[..5]);
        assert_eq!(a[5], b[layout.kappa_offset()]);
        let n = amount.pile_of(seed).amount;
        let r = amount.request().unwrap();
        let c = amount.config().amount;
        assert!(c.request_range(n)[0] <= r && r <= c.request_range(n)[1]);
        let at = |f| layout.offset(f).unwrap();
        assert_eq!(b[at(ObsField::Request)], r as f32 / c.count_scale);
        assert_eq!(b[at(ObsField::Load)], 0.0, "nothing in the box yet");
        assert_eq!(everything.request(), None);
    }
}

#[test]
fn a_scripted_pour_stops_near_the_request_and_its_rewards_add_up() {
    let mut env = PourEnv::new(preset()).unwrap();
    let c = env.config().clone();
    let r = RewardConfig::default();
    let seed = 5;
    let mut obs = env.reset(seed).unwrap();
    let request = env.request().unwrap();
    let mut policy = baseline::amount_scripted(AT, 3, -0.05, 85f32.to_radians(), true, &env);
    let (mut movement, mut total) = (0.0f32, 0.0f32);
    let s = loop {
        let action = policy(&obs, env.cup());
        let before = env.cup();
        let s = env.step(action).unwrap();
        total += s.reward;
        // The movement terms of the step, worked out from what it did (the visual agents').
        let after = s.info.cup;
        movement += c.rewards.movement(
            &Movement {
                beta: s.info.beta,
                displacement: (after[0] - before[0]).hypot(after[1] - before[1]),
                delta_omega: action.domega,
                omega: s.info.omega,
            },
            true,
        );
        if s.terminated || s.truncated {
            break s;
        }
        obs = s.observation;
    };
    eprintln!(
        "{:?} theta {} steps {}",
        s.info.counts, s.info.theta, s.info.steps
    );
    assert!(s.terminated, "ends upright, not by the timeout");
    assert!(s.info.theta > -c.amount.upright_deg.to_radians(), "upright");
    let e = s.episode(seed, total, c.setting);
    assert_eq!(e.request, Some(request));
    let off = e.in_box.abs_diff(request);
    // The scripted pour stops: it pours neither nothing nor everything.
    assert!(e.in_box > 0 && e.in_cup > 0, "{e:?}");
    assert!(off <= 10, "{e:?}");
    // Everything the episode paid: the movement terms, error·(R − |in box − R|) (the step
    // rewards and the settlement together), −20 per outlier, the bonus within one object (with
    // outliers under 5 %).
    let bonus = if off <= 1 && (e.outliers as f32) < 0.05 * e.objects as f32 {
        c.amount.bonus
    } else {
        0.0
    };
    let want = movement + c.amount.error * (request as f32 - off as f32)
        - r.outlier * e.outliers as f32
        + bonus;
    assert!((total - want).abs() < 1e-2, "{total} vs {want}: {e:?}");
}

#[test]
fn a_request_the_pile_cannot_give_is_refused() {
    let mut env = PourEnv::new(EnvConfig {
        amount: pour_common::config::AmountConfig {
            request: 60,
            ..Default::default()
        },
        ..amount_config()
    })
    .unwrap();
    match env.reset(0) {
        Err(EnvError::Request { request, objects }) => {
            assert_eq!(request, 60);
            assert!(objects < 60);
        }
        other => panic!("expected a refused request, got {other:?}"),
    }
    // Asked for what the pile holds, it runs.
    let mut env = PourEnv::new(EnvConfig {
        amount: pour_common::config::AmountConfig {
            request: 12,
            ..Default::default()
        },
        ..amount_config()
    })
    .unwrap();
    env.reset(0).unwrap();
    assert_eq!(env.request(), Some(12));
}
